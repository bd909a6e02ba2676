//! The `anim` module, as a specification: rigs, poses and skinning against the bundled T-pose body,
//! BVH parsing and its errors, retargeting, weight transfer and glTF export.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use darts::anim::*;
use darts::math::Vec3;
use darts::mesh::{submesh::extract_faces, FaceId, SurfacePoint, TriMesh};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn data(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data").join(p)
}
fn bad_bvh(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/bvh")
        .join(name)
}

/// The A-pose body, loaded once.
fn body() -> &'static TriMesh {
    static BODY: OnceLock<TriMesh> = OnceLock::new();
    BODY.get_or_init(|| {
        darts::io::read_trimesh(&data("makehuman/body_apose.obj")).expect("bundled body")
    })
}

/// A rig and its weights on the body: "default" or "cmu_mb".
fn rig_and_weights(name: &str) -> (Rig, SkinWeights) {
    let rig = Rig::from_json_file(
        &data(&format!("makehuman/rig.{name}.json")),
        JointSource::DefaultPositions,
    )
    .expect("bundled rig");
    let (w, report) = SkinWeights::from_json_file(
        &data(&format!("makehuman/weights.{name}.json")),
        &rig,
        body().n_vertices(),
    )
    .expect("bundled weights");
    // Entries for helper geometry of the full MakeHuman base mesh (ids >= 13380) are dropped.
    assert!(report.dropped_entries > 0);
    (rig, w)
}

fn max_vertex_error(a: &TriMesh, b: &TriMesh) -> f64 {
    a.positions
        .as_slice()
        .iter()
        .zip(b.positions.as_slice())
        .map(|(p, q)| (p - q).amax())
        .fold(0.0, f64::max)
}

/// The default rig with every joint where the generator put it (joint cubes and helper vertices of
/// the base mesh, `data/makehuman/rig_joints.json`).
fn base_rig(name: &str) -> Rig {
    let joints =
        darts::anim::RigJoints::from_json_file(&data("makehuman/rig_joints.json")).unwrap();
    Rig::from_json_file(
        &data(&format!("makehuman/rig.{name}.json")),
        JointSource::Base {
            body: body().positions.as_slice(),
            joints: &joints,
        },
    )
    .unwrap()
}

fn tpose_error(rig: &Rig) -> f64 {
    let (_, w) = rig_and_weights("default");
    let pose = Pose::from_json_file(&data("makehuman/t-pose.json"), rig).unwrap();
    let posed = pose_mesh(body(), rig, &w, &pose, SkinningMethod::Linear).unwrap();
    let tpose = darts::io::read_trimesh(&data("makehuman/body_tpose.obj")).unwrap();
    max_vertex_error(&posed, &tpose)
}

/// With `CUBE` joints at `default_position` (MPFB's default human, not this body) the pivots differ
/// from the generator's: a T-pose within 0.2 dm only.
#[test]
fn with_default_joint_positions_the_t_pose_is_only_close() {
    let (rig, _) = rig_and_weights("default");
    let err = tpose_error(&rig);
    println!("T-pose max vertex error, default positions: {err:.6} dm");
    assert!(err < 0.2, "max vertex error {err} dm");
}

/// The acceptance check: with the base mesh's joints, posing the A-pose body with `t-pose.json`
/// reproduces `body_tpose.obj` to its printed precision (4 decimals: 5e-5 dm, plus margin).
#[test]
fn a_pose_with_t_pose_json_reproduces_body_tpose() {
    let err = tpose_error(&base_rig("default"));
    println!("T-pose max vertex error, base-mesh joints: {err:.6} dm");
    assert!(err < 6e-5, "max vertex error {err} dm");
}

#[test]
fn cmu_mb_t_pose_raises_the_arms_like_the_default_t_pose() {
    let (rig, w) = rig_and_weights("cmu_mb");
    let pose = Pose::from_json_file(&data("makehuman/t-pose.cmu_mb.json"), &rig).unwrap();
    let posed = pose_mesh(body(), &rig, &w, &pose, SkinningMethod::Linear).unwrap();
    let tpose = darts::io::read_trimesh(&data("makehuman/body_tpose.obj")).unwrap();
    // A different rig, weights and pose: the same kind of T-pose, not the same vertices.
    let err = max_vertex_error(&posed, &tpose);
    println!("cmu_mb T-pose vs body_tpose.obj: max vertex error {err:.4} dm");
    let span = |m: &TriMesh| {
        let xs = m.positions.as_slice().iter().map(|p| p.x);
        xs.clone().fold(f64::MIN, f64::max) - xs.fold(f64::MAX, f64::min)
    };
    let (a, b) = (span(&posed), span(&tpose));
    assert!((a - b).abs() / b < 0.1, "arm spans {a} and {b} dm");
    assert!(span(&posed) > span(body()) * 1.3);
}

#[test]
fn rest_pose_leaves_every_vertex_in_place_and_weights_sum_to_one() {
    for name in ["default", "cmu_mb"] {
        let (rig, w) = rig_and_weights(name);
        assert_eq!(w.n_vertices(), body().n_vertices());
        for v in 0..w.n_vertices() {
            let s: f64 = w.influences(v).map(|(_, x)| x).sum();
            assert!((s - 1.0).abs() < 1e-12 && w.influences(v).all(|(_, x)| x > 0.0));
        }
        for method in [SkinningMethod::Linear, SkinningMethod::DualQuaternion] {
            let posed = pose_mesh(body(), &rig, &w, &Pose::rest(rig.len()), method).unwrap();
            assert!(
                max_vertex_error(&posed, body()) < 1e-12,
                "{name} {method:?}"
            );
        }
    }
}

#[test]
fn dual_quaternion_equals_linear_blend_for_a_rigid_motion() {
    // Rotating and moving only the root bone moves every bone rigidly with it.
    let (rig, w) = rig_and_weights("default");
    let mut pose = Pose::rest(rig.len());
    let root = rig.bones.iter().position(|b| b.parent.is_none()).unwrap();
    pose.rotations[root] = euler_xyz([0.4, -1.1, 2.5]);
    pose.translations[root] = Vec3::new(0.3, -2.0, 1.0);
    let lbs = pose_mesh(body(), &rig, &w, &pose, SkinningMethod::Linear).unwrap();
    let dqs = pose_mesh(body(), &rig, &w, &pose, SkinningMethod::DualQuaternion).unwrap();
    assert!(max_vertex_error(&lbs, &dqs) < 1e-10);
    assert!(max_vertex_error(&lbs, body()) > 1.0);
}

#[test]
fn dual_quaternion_skinning_handles_antipodal_quaternions() {
    // Two bones with the same rotation written as q and -q: the blend must not cancel out.
    let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.0);
    let minus_q = UnitQuaternion::new_unchecked(-q.into_inner());
    let t = Translation3::new(1.0, 2.0, 3.0);
    let transforms = [
        Isometry3::from_parts(t, q),
        Isometry3::from_parts(t, minus_q),
    ];
    let w = SkinWeights::from_lists(vec![vec![(0, 0.5), (1, 0.5)]], 2).unwrap();
    let p = [Vec3::new(1.0, 0.0, 0.0)];
    let dqs = skin_positions(&p, &w, &transforms, SkinningMethod::DualQuaternion).unwrap();
    let expected = transforms[0] * nalgebra::Point3::from(p[0]);
    assert!((dqs[0] - expected.coords).norm() < 1e-12);
}

#[test]
fn vec_roll_to_mat3_follows_blender() {
    // +Y gives the identity; the Y column is the bone direction; the result is a rotation.
    assert!((vec_roll_to_mat3(&Vector3::y(), 0.0) - nalgebra::Matrix3::identity()).amax() < 1e-15);
    // Exactly -Y: Blender's special case diag(-1, -1, 1).
    let m = vec_roll_to_mat3(&-Vector3::y(), 0.0);
    assert!((m - nalgebra::Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0))).amax() < 1e-15);
    // Just off -Y (inside SAFE_THRESHOLD, outside the critical one): still a rotation near it.
    for d in [
        Vector3::new(0.01, -1.0, 0.0),
        Vector3::new(0.3, 0.5, -0.8),
        Vector3::new(-1e-3, -1.0, 2e-3),
    ] {
        let d = d.normalize();
        let m = vec_roll_to_mat3(&d, 0.7);
        assert!((m.column(1) - d).amax() < 1e-12);
        // Blender's series for `1 + y` near -Y is exact only to ~1e-9 (it was made for f32).
        assert!((m.transpose() * m - nalgebra::Matrix3::identity()).amax() < 1e-8);
        assert!((m.determinant() - 1.0).abs() < 1e-8);
    }
    // Roll turns the X axis about the bone.
    let m0 = vec_roll_to_mat3(&Vector3::y(), 0.0);
    let m1 = vec_roll_to_mat3(&Vector3::y(), std::f64::consts::FRAC_PI_2);
    assert!((m1.column(0) - m0.column(0).cross(&Vector3::y()) * -1.0).amax() < 1e-12);
}

fn clip() -> &'static Bvh {
    static CLIP: OnceLock<Bvh> = OnceLock::new();
    CLIP.get_or_init(|| Bvh::from_file(&data("motion/01_01.bvh")).expect("bundled clip"))
}

#[test]
fn bundled_cmu_clip_parses_and_its_skeleton_is_plausible() {
    let bvh = clip();
    assert_eq!(bvh.joints.len(), 31);
    assert_eq!(bvh.n_frames(), 2752);
    assert_eq!(bvh.n_channels(), 6 + 30 * 3);
    assert!((bvh.frame_time - 1.0 / 120.0).abs() < 1e-6);
    let g = bvh.frame_global_transforms(0).unwrap();
    let y = |name: &str| g[bvh.joint_index(name).unwrap()].translation.y;
    let x = |name: &str| g[bvh.joint_index(name).unwrap()].translation.x;
    // Head above the hips above the knees above the feet; about 17 units of hip height.
    assert!(y("Head") > y("Hips") && y("Hips") > y("LeftLeg") && y("LeftLeg") > y("LeftFoot"));
    assert!((10.0..25.0).contains(&(y("Hips") - y("LeftToeBase"))));
    let height = y("Head") - y("LeftToeBase");
    assert!((20.0..40.0).contains(&height), "height {height}");
    // Bone lengths are the offsets, whatever the rotations.
    let l = bvh.joint_index("LeftLeg").unwrap();
    let p = bvh.joints[l].parent.unwrap();
    let d = (g[l].translation.vector - g[p].translation.vector).norm();
    assert!((d - bvh.joints[l].offset.norm()).abs() < 1e-9);
    assert!((x("LeftHand") - x("RightHand")).abs() > 1.0);
}

fn expect_bvh_error(name: &str, line: usize, check: impl Fn(&BvhErrorKind) -> bool) {
    match Bvh::from_file(&bad_bvh(name)) {
        Err(AnimError::Bvh(e)) => {
            assert_eq!(e.line, line, "{name}: {e}");
            assert!(check(&e.kind), "{name}: {e}");
        }
        other => panic!("{name}: expected a BVH error, got {other:?}"),
    }
}

#[test]
fn malformed_bvh_files_give_typed_errors_with_their_line() {
    assert!(Bvh::from_file(&bad_bvh("good.bvh")).is_ok());
    expect_bvh_error(
        "missing_channels.bvh",
        6,
        |k| matches!(k, BvhErrorKind::MissingChannels { joint } if joint == "Spine"),
    );
    expect_bvh_error("wrong_frame_count.bvh", 17, |k| {
        matches!(
            k,
            BvhErrorKind::WrongFrameCount {
                declared: 3,
                found: 2
            }
        )
    });
    expect_bvh_error("wrong_value_count.bvh", 20, |k| {
        matches!(
            k,
            BvhErrorKind::WrongValueCount {
                expected: 9,
                found: 8
            }
        )
    });
    expect_bvh_error("non_finite.bvh", 20, |k| {
        matches!(k, BvhErrorKind::NonFinite { .. })
    });
    expect_bvh_error(
        "unknown_channel.bvh",
        9,
        |k| matches!(k, BvhErrorKind::UnknownChannel { name } if name == "Wrotation"),
    );
    expect_bvh_error("unbalanced_braces.bvh", 15, |k| {
        matches!(k, BvhErrorKind::UnbalancedBraces)
    });
}

#[test]
fn retargeting_a_joint_the_rig_lacks_names_the_joint_and_its_line() {
    let (rig, _) = rig_and_weights("cmu_mb");
    let bvh = Bvh::from_file(&bad_bvh("unknown_joint.bvh")).unwrap();
    match retarget(&bvh, &rig, &RetargetOptions::default()) {
        Err(AnimError::UnmappedJoint { joint, line }) => {
            assert_eq!((joint.as_str(), line), ("Tail", 6))
        }
        other => panic!("expected UnmappedJoint, got {other:?}"),
    }
}

#[test]
fn retargeted_motion_keeps_the_body_finite_and_the_bones_rigid() {
    let (rig, w) = rig_and_weights("cmu_mb");
    let bvh = clip();
    let options = RetargetOptions {
        frames: Some(0..240),
        fps: Some(30.0),
        ..RetargetOptions::default()
    };
    let motion = retarget(bvh, &rig, &options).unwrap();
    assert_eq!(motion.poses.len(), 60);
    assert!((motion.frame_time - 1.0 / 30.0).abs() < 1e-15);
    let rest = Pose::rest(rig.len()).joint_positions(&rig).unwrap();
    for (k, pose) in motion.poses.iter().enumerate().step_by(10) {
        let joints = pose.joint_positions(&rig).unwrap();
        for (b, bone) in rig.bones.iter().enumerate() {
            let (h, t) = joints[b];
            let l = (t - h).norm();
            assert!(
                (l - bone.length()).abs() < 1e-9,
                "bone {} frame {k}: {l} vs {}",
                bone.name,
                bone.length()
            );
            // Joint offsets to the parent's head are kept too.
            if let Some(p) = bone.parent {
                let d0 = (rest[b].0 - rest[p].0).norm();
                let d = (h - joints[p].0).norm();
                assert!(
                    (d - d0).abs() < 1e-9,
                    "{}: {d} vs {d0} at frame {k}",
                    bone.name
                );
            }
        }
        let posed = pose_mesh(body(), &rig, &w, pose, SkinningMethod::Linear).unwrap();
        assert!(posed
            .positions
            .as_slice()
            .iter()
            .all(|p| p.iter().all(|x| x.is_finite())));
        // The body stays about its size (no explosion): within 3 dm of the rig's root.
        let root = joints[0].0;
        assert!(posed
            .positions
            .as_slice()
            .iter()
            .all(|p| (p - root).norm() < 12.0));
    }
    // Rig bones point along the mocap's segments (output frame 30 is source frame 120.0005: the
    // file's frame time 0.0083333 is not exactly 1/120, hence the tolerance).
    let g = bvh.frame_global_transforms(120).unwrap();
    let joints = motion.poses[30].joint_positions(&rig).unwrap();
    for (joint, child) in [
        ("LeftUpLeg", "LeftLeg"),
        ("RightArm", "RightForeArm"),
        ("Spine", "Spine1"),
    ] {
        let (j, c) = (
            bvh.joint_index(joint).unwrap(),
            bvh.joint_index(child).unwrap(),
        );
        let mocap = (g[c].translation.vector - g[j].translation.vector).normalize();
        let (h, t) = joints[rig.bone_index(joint).unwrap()];
        let angle = (t - h).normalize().dot(&mocap).clamp(-1.0, 1.0).acos();
        assert!(angle < 1e-4, "{joint}: {angle} rad off the mocap");
    }
}

/// A band of the body (the torso and arms between two heights) as a garment, with its identity map.
fn body_band() -> (TriMesh, Vec<SurfacePoint>, Vec<usize>) {
    let b = body();
    let faces: Vec<FaceId> = b
        .connectivity
        .faces()
        .filter(|&f| b.face_points(f).iter().all(|p| (0.5..2.5).contains(&p.y)))
        .collect();
    let sub = extract_faces(b, &faces).unwrap();
    let mut map = Vec::with_capacity(sub.mesh.n_vertices());
    for v in sub.vertex_parent.as_slice() {
        let f = b.connectivity.vertex_faces(*v).next().unwrap();
        let corner = b
            .connectivity
            .face_vertices(f)
            .iter()
            .position(|u| u == v)
            .unwrap();
        let mut bary = [0.0; 3];
        bary[corner] = 1.0;
        map.push(SurfacePoint { face: f, bary });
    }
    let parents = sub
        .vertex_parent
        .as_slice()
        .iter()
        .map(|v| v.idx())
        .collect();
    (sub.mesh, map, parents)
}

#[test]
fn weight_transfer_copies_the_body_weights_then_smooths_them() {
    let (rig, w) = rig_and_weights("default");
    let (garment, map, parents) = body_band();
    assert!(garment.n_vertices() > 500);
    let exact = TransferOptions {
        smoothing_iterations: 0,
        top_k: rig.len(),
        ..TransferOptions::default()
    };
    let copied = transfer_weights(body(), &w, &garment, &map, &exact).unwrap();
    for (g, &v) in parents.iter().enumerate() {
        let a: Vec<_> = copied.influences(g).collect();
        let b: Vec<_> = w.influences(v).collect();
        assert_eq!(a.len(), b.len());
        for ((ba, xa), (bb, xb)) in a.iter().zip(&b) {
            assert_eq!(ba, bb);
            assert!((xa - xb).abs() < 1e-12);
        }
    }
    for weights in [SmoothingWeights::Cotan, SmoothingWeights::Uniform] {
        let options = TransferOptions {
            smoothing_iterations: 5,
            smoothing_strength: 0.5,
            smoothing_weights: weights,
            top_k: 4,
        };
        let smoothed = transfer_weights(body(), &w, &garment, &map, &options).unwrap();
        assert_eq!(smoothed.n_vertices(), garment.n_vertices());
        assert!(smoothed.max_influences() <= 4);
        for v in 0..smoothed.n_vertices() {
            let s: f64 = smoothed.influences(v).map(|(_, x)| x).sum();
            assert!((s - 1.0).abs() < 1e-12);
            assert!(smoothed.influences(v).all(|(_, x)| x > 0.0));
        }
    }
    // A map of the wrong length is refused.
    assert!(matches!(
        transfer_weights(body(), &w, &garment, &map[1..], &exact),
        Err(AnimError::LengthMismatch { .. })
    ));
}

#[test]
fn glb_export_loads_with_the_gltf_crate() {
    let (rig, w) = rig_and_weights("cmu_mb");
    let options = RetargetOptions {
        frames: Some(0..120),
        fps: Some(24.0),
        ..RetargetOptions::default()
    };
    let motion = retarget(clip(), &rig, &options).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("body.glb");
    let scene = GlbScene {
        name: "body",
        mesh: body(),
        rig: &rig,
        weights: &w,
        motion: Some(&motion),
    };
    write_glb(&path, &scene).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(bytes.len() % 4, 0);
    let ::gltf::Gltf {
        document: doc,
        blob,
    } = ::gltf::Gltf::from_slice(&bytes).unwrap();
    let buffers = ::gltf::import_buffers(&doc, None, blob).unwrap();
    let skin = doc.skins().next().unwrap();
    assert_eq!(skin.joints().count(), 31);
    let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
    let reader = prim.reader(|b| Some(&buffers[b.index()]));
    assert_eq!(
        reader.read_positions().unwrap().count(),
        body().n_vertices()
    );
    let weights: Vec<[f32; 4]> = reader.read_weights(0).unwrap().into_f32().collect();
    assert!(weights
        .iter()
        .all(|w| (w.iter().sum::<f32>() - 1.0).abs() < 1e-5));
    let anim = doc.animations().next().unwrap();
    for channel in anim.channels() {
        let r = channel.reader(|b| Some(&buffers[b.index()]));
        assert_eq!(r.read_inputs().unwrap().count(), motion.poses.len());
    }
    assert_eq!(motion.poses.len(), 24 * 119 / 120 + 1);
    assert!(anim.channels().count() >= 31);
}
