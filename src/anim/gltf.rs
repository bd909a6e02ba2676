//! glTF 2.0 binary (`.glb`) export of a skinned, animated mesh.
//!
//! **What is written.** One mesh (POSITION, NORMAL, JOINTS_0, WEIGHTS_0 with the 4 largest
//! influences per vertex renormalised, `u32` indices), one skin (a node per bone, inverse bind
//! matrices `Rest(b)^-1`), and, when a [`Motion`] is given, one animation with a LINEAR rotation
//! channel per bone and a translation channel per bone that ever moves (the root), keyed at
//! `k * frame_time` seconds.
//!
//! **Units and frame.** glTF is metres, Y up, looking +Z: the body frame scaled by
//! [`GLTF_METRES_PER_BODY_UNIT`] (decimetres to metres); no axis change is needed.
//!
//! **Layout.** 12-byte header, a JSON chunk padded with spaces and a BIN chunk padded with zeros to
//! 4 bytes; every buffer view starts on a 4-byte boundary; accessors carry `min`/`max` where the
//! spec requires them (POSITION and animation inputs).

use std::io::Write;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde_json::{json, Value};

use super::error::AnimError;
use super::retarget::Motion;
use super::rig::Rig;
use super::weights::SkinWeights;
use crate::io::atomic::write_atomic;
use crate::mesh::geometry::{vertex_normals, NormalWeighting};
use crate::mesh::TriMesh;

/// Metres per body unit (the body is in decimetres).
pub const GLTF_METRES_PER_BODY_UNIT: f64 = 0.1;

const FLOAT: u32 = 5126;
const UNSIGNED_BYTE: u32 = 5121;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;

/// What [`write_glb`] exports.
#[derive(Clone, Copy, Debug)]
pub struct GlbScene<'a> {
    /// Name of the mesh and its node.
    pub name: &'a str,
    /// The mesh in the rig's rest (bind) pose, body frame (decimetres, Y up).
    pub mesh: &'a TriMesh,
    /// The rig the weights and the motion refer to.
    pub rig: &'a Rig,
    /// The mesh's skin weights (any number of influences; the 4 largest are written).
    pub weights: &'a SkinWeights,
    /// The animation, if any.
    pub motion: Option<&'a Motion>,
}

#[derive(Default)]
struct Bin {
    data: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Bin {
    /// Appends a 4-byte-aligned buffer view and an accessor over it; returns the accessor index.
    fn add(
        &mut self,
        bytes: &[u8],
        target: Option<u32>,
        component_type: u32,
        count: usize,
        kind: &str,
        min_max: Option<(Vec<f32>, Vec<f32>)>,
    ) -> usize {
        while self.data.len() % 4 != 0 {
            self.data.push(0);
        }
        let mut view =
            json!({"buffer": 0, "byteOffset": self.data.len(), "byteLength": bytes.len()});
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.data.extend_from_slice(bytes);
        self.views.push(view);
        let mut acc = json!({
            "bufferView": self.views.len() - 1,
            "componentType": component_type,
            "count": count,
            "type": kind,
        });
        if let Some((min, max)) = min_max {
            acc["min"] = json!(min);
            acc["max"] = json!(max);
        }
        self.accessors.push(acc);
        self.accessors.len() - 1
    }

    fn add_f32(
        &mut self,
        values: &[f32],
        width: usize,
        kind: &str,
        target: Option<u32>,
        bounds: bool,
    ) -> usize {
        let count = values.len() / width;
        let min_max = bounds.then(|| {
            let mut min = vec![f32::INFINITY; width];
            let mut max = vec![f32::NEG_INFINITY; width];
            for chunk in values.chunks(width) {
                for (k, &x) in chunk.iter().enumerate() {
                    min[k] = min[k].min(x);
                    max[k] = max[k].max(x);
                }
            }
            (min, max)
        });
        let bytes: Vec<u8> = values.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.add(&bytes, target, FLOAT, count, kind, min_max)
    }
}

impl Bin {
    /// Appends `u32` triangle indices as an element-array accessor; returns its index.
    fn add_indices(&mut self, triangles: &[[u32; 3]]) -> usize {
        let bytes: Vec<u8> = triangles
            .iter()
            .flatten()
            .flat_map(|i| i.to_le_bytes())
            .collect();
        self.add(
            &bytes,
            Some(ELEMENT_ARRAY_BUFFER),
            UNSIGNED_INT,
            3 * triangles.len(),
            "SCALAR",
            None,
        )
    }
}

/// Scales a rigid transform's translation from body units to metres.
fn to_metres(t: &Isometry3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(t.translation.vector * GLTF_METRES_PER_BODY_UNIT),
        t.rotation,
    )
}

fn finite_f32(x: f64, what: &str) -> Result<f32, AnimError> {
    let y = x as f32;
    if y.is_finite() {
        Ok(y)
    } else {
        Err(AnimError::NonFinite(format!("{what} for glTF")))
    }
}

/// The GLB file's bytes (see the module docs). O(V + F + frames * bones).
///
/// # Errors
///
/// [`AnimError::LengthMismatch`] when the weights do not have the mesh's vertex count or the rig's
/// bone count, the rig is empty or has more than 65 536 bones, or a motion pose does not have one
/// rotation and translation per bone; [`AnimError::NonFinite`] for a position, normal, matrix,
/// key time or key value that is not finite in `f32`; [`AnimError::InvalidOption`] when the file
/// would exceed 4 GiB.
pub fn glb_bytes(scene: &GlbScene<'_>) -> Result<Vec<u8>, AnimError> {
    let (mesh, rig) = (scene.mesh, scene.rig);
    let n = mesh.n_vertices();
    if scene.weights.n_vertices() != n {
        return Err(AnimError::LengthMismatch {
            what: "skin weights (vertices)",
            expected: n,
            got: scene.weights.n_vertices(),
        });
    }
    if scene.weights.n_bones() != rig.len() || rig.is_empty() || rig.len() > 65_536 {
        return Err(AnimError::LengthMismatch {
            what: "skin weights (bones)",
            expected: rig.len(),
            got: scene.weights.n_bones(),
        });
    }
    let s = GLTF_METRES_PER_BODY_UNIT;
    let mut bin = Bin::default();

    let mut pos = Vec::with_capacity(3 * n);
    for p in mesh.positions.as_slice() {
        for k in 0..3 {
            pos.push(finite_f32(p[k] * s, "vertex position")?);
        }
    }
    let normals = vertex_normals(mesh, NormalWeighting::Area);
    let mut nrm = Vec::with_capacity(3 * n);
    for v in normals.as_slice() {
        let v = if v.iter().all(|x| x.is_finite()) {
            *v
        } else {
            nalgebra::Vector3::y()
        };
        nrm.extend(v.iter().map(|&x| x as f32));
    }
    let top4 = scene.weights.top_k(4)?;
    let mut joints = Vec::with_capacity(4 * n);
    let mut wts = Vec::with_capacity(4 * n);
    for v in 0..n {
        let infl: Vec<(usize, f64)> = top4.influences(v).collect();
        for k in 0..4 {
            let (b, w) = infl.get(k).copied().unwrap_or((0, 0.0));
            joints.push(b as u16);
            wts.push(w as f32);
        }
    }
    let pos_acc = bin.add_f32(&pos, 3, "VEC3", Some(ARRAY_BUFFER), true);
    let nrm_acc = bin.add_f32(&nrm, 3, "VEC3", Some(ARRAY_BUFFER), false);
    let joint_acc = if rig.len() <= 256 {
        let bytes: Vec<u8> = joints.iter().map(|&j| j as u8).collect();
        bin.add(&bytes, Some(ARRAY_BUFFER), UNSIGNED_BYTE, n, "VEC4", None)
    } else {
        let bytes: Vec<u8> = joints.iter().flat_map(|j| j.to_le_bytes()).collect();
        bin.add(&bytes, Some(ARRAY_BUFFER), UNSIGNED_SHORT, n, "VEC4", None)
    };
    let wts_acc = bin.add_f32(&wts, 4, "VEC4", Some(ARRAY_BUFFER), false);
    let idx_acc = bin.add_indices(&mesh.triangle_indices());

    // Skeleton: node b = bone b, with its rest transform relative to its parent.
    let rest_local: Vec<Isometry3<f64>> = rig
        .bones
        .iter()
        .map(|b| match b.parent {
            Some(p) => to_metres(&(rig.bones[p].rest.inverse() * b.rest)),
            None => to_metres(&b.rest),
        })
        .collect();
    let children = rig.children();
    let mut nodes = Vec::with_capacity(rig.len() + 1);
    let mut ibm = Vec::with_capacity(16 * rig.len());
    for (b, bone) in rig.bones.iter().enumerate() {
        let t = rest_local[b].translation.vector;
        let q = rest_local[b].rotation;
        let mut node = json!({
            "name": bone.name,
            "translation": [t.x, t.y, t.z],
            "rotation": [q.i, q.j, q.k, q.w],
        });
        if !children[b].is_empty() {
            node["children"] = json!(children[b]);
        }
        nodes.push(node);
        let inv = to_metres(&bone.rest).inverse().to_homogeneous();
        for x in inv.as_slice() {
            // nalgebra stores column-major, as glTF wants.
            ibm.push(finite_f32(*x, "inverse bind matrix")?);
        }
    }
    let ibm_acc = bin.add_f32(&ibm, 16, "MAT4", None, false);
    let roots: Vec<usize> = (0..rig.len())
        .filter(|&b| rig.bones[b].parent.is_none())
        .collect();
    let mesh_node = nodes.len();
    nodes.push(json!({"name": scene.name, "mesh": 0, "skin": 0}));
    let mut scene_nodes = vec![mesh_node];
    scene_nodes.extend(&roots);
    let mut skin =
        json!({"inverseBindMatrices": ibm_acc, "joints": (0..rig.len()).collect::<Vec<_>>()});
    if let [root] = roots.as_slice() {
        skin["skeleton"] = json!(root);
    }

    let mut doc = json!({
        "asset": {"version": "2.0", "generator": "darts"},
        "scene": 0,
        "scenes": [{"nodes": scene_nodes}],
        "nodes": nodes,
        "meshes": [{"name": scene.name, "primitives": [{
            "attributes": {"POSITION": pos_acc, "NORMAL": nrm_acc, "JOINTS_0": joint_acc, "WEIGHTS_0": wts_acc},
            "indices": idx_acc,
            "mode": 4
        }]}],
        "skins": [skin],
    });

    if let Some(motion) = scene.motion.filter(|m| !m.poses.is_empty()) {
        let frames = motion.poses.len();
        for p in &motion.poses {
            if p.rotations.len() != rig.len() || p.translations.len() != rig.len() {
                return Err(AnimError::LengthMismatch {
                    what: "motion pose bones",
                    expected: rig.len(),
                    got: p.rotations.len(),
                });
            }
        }
        let times: Vec<f32> = (0..frames)
            .map(|k| finite_f32(k as f64 * motion.frame_time, "key time"))
            .collect::<Result<_, _>>()?;
        let input = bin.add_f32(&times, 1, "SCALAR", None, true);
        let mut samplers = Vec::new();
        let mut channels = Vec::new();
        for (b, rest) in rest_local.iter().enumerate() {
            let mut rot = Vec::with_capacity(4 * frames);
            let mut previous: Option<UnitQuaternion<f64>> = None;
            for p in &motion.poses {
                let mut q = rest.rotation * p.rotations[b];
                if previous.is_some_and(|prev| prev.coords.dot(&q.coords) < 0.0) {
                    // Same rotation, nearer hemisphere: keeps LINEAR (slerp) keys on the short arc.
                    q = UnitQuaternion::new_unchecked(-q.into_inner());
                }
                previous = Some(q);
                for x in [q.i, q.j, q.k, q.w] {
                    rot.push(finite_f32(x, "key rotation")?);
                }
            }
            let out = bin.add_f32(&rot, 4, "VEC4", None, false);
            samplers.push(json!({"input": input, "output": out, "interpolation": "LINEAR"}));
            channels.push(
                json!({"sampler": samplers.len() - 1, "target": {"node": b, "path": "rotation"}}),
            );
            if motion
                .poses
                .iter()
                .any(|p| p.translations[b] != nalgebra::Vector3::zeros())
            {
                let mut tr = Vec::with_capacity(3 * frames);
                for p in &motion.poses {
                    let t = rest.translation.vector + rest.rotation * (p.translations[b] * s);
                    for k in 0..3 {
                        tr.push(finite_f32(t[k], "key translation")?);
                    }
                }
                let out = bin.add_f32(&tr, 3, "VEC3", None, false);
                samplers.push(json!({"input": input, "output": out, "interpolation": "LINEAR"}));
                channels.push(json!({"sampler": samplers.len() - 1, "target": {"node": b, "path": "translation"}}));
            }
        }
        doc["animations"] = json!([{"name": "motion", "samplers": samplers, "channels": channels}]);
    }

    assemble(doc, bin)
}

/// The GLB container of `doc` and its binary chunk: the buffer, views and accessors set in `doc`,
/// both chunks padded to 4 bytes.
fn assemble(mut doc: Value, mut bin: Bin) -> Result<Vec<u8>, AnimError> {
    while bin.data.len() % 4 != 0 {
        bin.data.push(0);
    }
    doc["buffers"] = json!([{"byteLength": bin.data.len()}]);
    doc["bufferViews"] = json!(bin.views);
    doc["accessors"] = json!(bin.accessors);
    let mut text = serde_json::to_vec(&doc).map_err(|e| AnimError::NonFinite(e.to_string()))?;
    while text.len() % 4 != 0 {
        text.push(b' ');
    }
    let total = 12 + 8 + text.len() + 8 + bin.data.len();
    let total = u32::try_from(total).map_err(|_| {
        AnimError::InvalidOption(format!(
            "a GLB is limited to 4 GiB, this one has {total} bytes"
        ))
    })?;
    let mut out = Vec::with_capacity(total as usize);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total.to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    out.extend_from_slice(&(bin.data.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin.data);
    Ok(out)
}

/// The GLB of a mesh whose frames are morph targets: the base mesh is `frames[0]` (body units,
/// written in metres), target `k - 1` is `frames[k] - frames[0]` (a POSITION displacement), and
/// an animation on the node's `weights` sets target `k - 1` to 1 (the others 0) at `k *
/// frame_time` seconds, LINEAR between keys, so a reader that plays it moves the vertices exactly
/// through the frames (Blender imports the targets as shape keys with keyframes). `triangles`
/// index the positions.
///
/// # Errors
///
/// [`AnimError::LengthMismatch`] when a frame does not have the first frame's vertex count or a
/// triangle index is out of range, [`AnimError::InvalidOption`] for no frames or a file over 4
/// GiB, [`AnimError::NonFinite`] for a position or time not finite in `f32`.
pub fn morph_glb_bytes<F: AsRef<[crate::math::Vec3]>>(
    name: &str,
    frames: &[F],
    triangles: &[[u32; 3]],
    frame_time: f64,
) -> Result<Vec<u8>, AnimError> {
    let Some(base) = frames.first().map(AsRef::as_ref) else {
        return Err(AnimError::InvalidOption(
            "a morph-target glTF needs a frame".into(),
        ));
    };
    let n = base.len();
    if let Some(bad) = frames.iter().find(|f| f.as_ref().len() != n) {
        return Err(AnimError::LengthMismatch {
            what: "morph-target frame vertices",
            expected: n,
            got: bad.as_ref().len(),
        });
    }
    if let Some(&i) = triangles.iter().flatten().find(|&&i| i as usize >= n) {
        return Err(AnimError::LengthMismatch {
            what: "triangle index (vertices)",
            expected: n,
            got: i as usize,
        });
    }
    let s = GLTF_METRES_PER_BODY_UNIT;
    let mut bin = Bin::default();
    let mut pos = Vec::with_capacity(3 * n);
    for p in base {
        for k in 0..3 {
            pos.push(finite_f32(p[k] * s, "vertex position")?);
        }
    }
    let pos_acc = bin.add_f32(&pos, 3, "VEC3", Some(ARRAY_BUFFER), true);
    let idx_acc = bin.add_indices(triangles);
    let mut targets = Vec::with_capacity(frames.len().saturating_sub(1));
    for frame in &frames[1..] {
        let mut d = Vec::with_capacity(3 * n);
        for (p, q) in frame.as_ref().iter().zip(base) {
            for k in 0..3 {
                // The displacement of the f32 positions, so base + target is the frame's f32.
                let a = finite_f32(q[k] * s, "vertex position")?;
                let b = finite_f32(p[k] * s, "vertex position")?;
                d.push(b - a);
            }
        }
        targets.push(json!({"POSITION": bin.add_f32(&d, 3, "VEC3", Some(ARRAY_BUFFER), true)}));
    }
    let t = targets.len();
    let names: Vec<String> = (1..frames.len()).map(|k| format!("frame_{k:04}")).collect();
    let mut primitive = json!({"attributes": {"POSITION": pos_acc}, "indices": idx_acc, "mode": 4});
    let mut mesh = json!({"name": name, "primitives": [], "extras": {"targetNames": names}});
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": "darts"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": name, "mesh": 0}],
    });
    if t > 0 {
        primitive["targets"] = json!(targets);
        mesh["weights"] = json!(vec![0.0; t]);
        let times: Vec<f32> = (0..frames.len())
            .map(|k| finite_f32(k as f64 * frame_time, "key time"))
            .collect::<Result<_, _>>()?;
        let mut weights = vec![0f32; frames.len() * t];
        for k in 1..frames.len() {
            weights[k * t + (k - 1)] = 1.0;
        }
        let input = bin.add_f32(&times, 1, "SCALAR", None, true);
        let output = bin.add_f32(&weights, 1, "SCALAR", None, false);
        doc["animations"] = json!([{
            "name": "frames",
            "samplers": [{"input": input, "output": output, "interpolation": "LINEAR"}],
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
        }]);
    }
    mesh["primitives"] = json!([primitive]);
    doc["meshes"] = json!([mesh]);
    assemble(doc, bin)
}

/// Writes [`glb_bytes`] to `path` atomically.
///
/// # Errors
///
/// The errors of [`glb_bytes`], and [`AnimError::File`] when the file cannot be written.
pub fn write_glb(path: &Path, scene: &GlbScene<'_>) -> Result<(), AnimError> {
    let bytes = glb_bytes(scene)?;
    write_atomic(path, |w| w.write_all(&bytes))?;
    Ok(())
}
