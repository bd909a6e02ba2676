//! Building a [`TriMesh`] from positions and polygons, with validation.
//!
//! Construction checks, in this order: the mesh is not empty; every coordinate is finite; every face
//! has at least three corners, indices in range and no repeated vertex; after triangulation (see
//! [`triangulate_polygon`]) no triangle has zero area; every vertex is used; every edge has at most two
//! faces which traverse it in opposite directions; the faces around every vertex form one fan. The
//! first problem is returned as a [`MeshError`]; [`diagnose`] lists all of them instead.
//!
//! Cost: O(V + F) time and memory, no hashing: directed edges are bucketed by their lower vertex.

use super::error::MeshError;
use super::geometry::{pow2, rescaled_triangle, times_pow4};
use super::halfedge::{HalfedgeMesh, NONE};
use super::ids::{FaceData, FaceId, VertexData, VertexId};
use super::polygons::{triangulate_polygon, Polygons};
use super::TriMesh;
use crate::math::Vec3;

/// What to do with an element that is legal to drop but would harm later computations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Policy {
    /// Refuse the mesh with an error (the default).
    #[default]
    Refuse,
    /// Drop the element, report it in [`Built::dropped`] and return the id map.
    Drop,
}

/// Options of [`build`].
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct BuildOptions {
    /// Vertices that no face uses.
    pub unreferenced_vertices: Policy,
    /// Triangles whose double area is below `1e-12` times their longest edge squared.
    pub zero_area_faces: Policy,
}

impl BuildOptions {
    /// Drop unreferenced vertices and zero-area triangles instead of refusing them.
    pub fn lenient() -> Self {
        Self {
            unreferenced_vertices: Policy::Drop,
            zero_area_faces: Policy::Drop,
        }
    }
}

/// A built mesh and what construction did to the input.
#[derive(Clone, Debug)]
pub struct Built {
    /// The mesh.
    pub mesh: TriMesh,
    /// For each triangle, the input polygon it comes from.
    pub triangle_source: FaceData<FaceId>,
    /// For each mesh vertex, its input vertex index. `None` when no vertex was dropped (identity).
    pub vertex_source: Option<VertexData<VertexId>>,
    /// Problems that were dropped rather than refused, by [`Policy::Drop`].
    pub dropped: Vec<MeshError>,
}

/// Largest twice-area of a face: `2^990`, leaving room for the sums of up to `2^32` faces' areas
/// (masses, totals) below `f64::MAX`.
const MAX_DOUBLE_AREA: f64 = 1.0463951242053392e298;
/// Smallest twice-area of a non-degenerate face: `2^-990`, so that masses (a twelfth of it) stay
/// normal numbers.
const MIN_DOUBLE_AREA: f64 = 9.556619453472961e-299;

/// Relative area threshold of a zero-area triangle: `2A <= ZERO_AREA_RATIO * l_max^2`.
pub const ZERO_AREA_RATIO: f64 = 1e-12;

/// Builds a validated triangle mesh from positions and polygon faces. Quads and n-gons are split by
/// the rule of [`triangulate_polygon`].
///
/// ```
/// use darts::math::Vec3;
/// use darts::mesh::{build, BuildOptions, Polygons};
/// let p = vec![Vec3::new(0., 0., 0.), Vec3::new(1., 0., 0.), Vec3::new(1., 1., 0.), Vec3::new(0., 1., 0.)];
/// let mut f = Polygons::new();
/// f.push(&[0, 1, 2, 3]);
/// let built = build(p, &f, BuildOptions::default()).unwrap();
/// assert_eq!(built.mesh.n_faces(), 2);
/// ```
///
/// # Errors
///
/// The first [`MeshError`] found that `options` do not drop: an empty or too large mesh, a face
/// with fewer than three corners, an index out of range or repeated, a non-finite coordinate, a
/// non-manifold edge or vertex, inconsistent orientation, a zero-area face or an unreferenced
/// vertex ([`diagnose`] lists all of them).
pub fn build(
    positions: Vec<Vec3>,
    faces: &Polygons,
    options: BuildOptions,
) -> Result<Built, MeshError> {
    let mut sink = Sink::first();
    match run(positions, faces, options, &mut sink) {
        Some(b) => Ok(b),
        None => Err(sink.found.swap_remove(0)),
    }
}

/// Every problem of the input at once (with [`BuildOptions::default`], nothing dropped). Connectivity
/// problems (non-manifold edges, orientation, bow-ties) are looked for only when all indices are valid,
/// and bow-ties only when all edges are manifold. Empty when [`build`] would succeed.
pub fn diagnose(positions: &[Vec3], faces: &Polygons) -> Vec<MeshError> {
    let mut sink = Sink {
        all: true,
        found: Vec::new(),
    };
    run(
        positions.to_vec(),
        faces,
        BuildOptions::default(),
        &mut sink,
    );
    sink.found
}

/// Collects problems: either stops at the first one, or records all.
struct Sink {
    all: bool,
    found: Vec<MeshError>,
}

impl Sink {
    fn first() -> Self {
        Self {
            all: false,
            found: Vec::new(),
        }
    }
    /// Records `e`; returns false when the caller must stop.
    fn report(&mut self, e: MeshError) -> bool {
        self.found.push(e);
        self.all
    }
    fn clean(&self) -> bool {
        self.found.is_empty()
    }
}

macro_rules! report {
    ($sink:expr, $e:expr) => {
        if !$sink.report($e) {
            return None;
        }
    };
}

fn run(
    positions: Vec<Vec3>,
    faces: &Polygons,
    options: BuildOptions,
    sink: &mut Sink,
) -> Option<Built> {
    let n = positions.len();
    if n == 0 || faces.is_empty() {
        report!(
            sink,
            MeshError::Empty {
                vertices: n,
                faces: faces.len()
            }
        );
        return None;
    }
    let max = NONE as usize / 4;
    for (what, count) in [
        ("vertices", n),
        ("faces", faces.len()),
        ("triangles", faces.triangle_count()),
    ] {
        if count > max {
            report!(sink, MeshError::TooLarge { what, count, max });
            return None;
        }
    }
    for (i, p) in positions.iter().enumerate() {
        for axis in 0..3 {
            if !p[axis].is_finite() {
                report!(
                    sink,
                    MeshError::NonFiniteCoordinate {
                        vertex: VertexId::from_idx(i),
                        axis,
                        value: p[axis]
                    }
                );
            }
        }
    }
    let finite = sink.clean();
    let mut indices_ok = true;
    for (i, face) in faces.iter().enumerate() {
        let face_id = FaceId::from_idx(i);
        if face.len() < 3 {
            indices_ok = false;
            report!(
                sink,
                MeshError::TooFewCorners {
                    face: face_id,
                    corners: face.len()
                }
            );
            continue;
        }
        for (corner, &index) in face.iter().enumerate() {
            if index as usize >= n {
                indices_ok = false;
                report!(
                    sink,
                    MeshError::IndexOutOfRange {
                        face: face_id,
                        corner,
                        index: i64::from(index),
                        vertex_count: n,
                        one_based: false,
                    }
                );
            } else if face[..corner].contains(&index) {
                indices_ok = false;
                report!(
                    sink,
                    MeshError::RepeatedVertex {
                        face: face_id,
                        vertex: VertexId(index)
                    }
                );
            }
        }
    }
    if !indices_ok {
        return None;
    }

    // Triangulate, then drop or refuse zero-area triangles.
    let mut triangles = Vec::with_capacity(faces.triangle_count());
    let mut source = Vec::with_capacity(triangles.capacity());
    for (i, face) in faces.iter().enumerate() {
        triangulate_polygon(
            face,
            FaceId::from_idx(i),
            &positions,
            &mut triangles,
            &mut source,
        );
    }
    let mut dropped = Vec::new();
    if finite {
        let mut keep = 0;
        for t in 0..triangles.len() {
            let p = triangles[t].map(|v| positions[v.idx()]);
            // Very large or small triangles are measured on an exact power-of-two rescaling (the
            // zero-area test is scale-invariant), then refused if their area leaves f64's range.
            let (q, k) = rescaled_triangle(&p).unwrap_or((p, 0));
            let [a, b, c] = q;
            let double_area = (b - a).cross(&(c - a)).norm();
            let longest_edge = (b - a)
                .norm_squared()
                .max((c - b).norm_squared())
                .max((a - c).norm_squared())
                .sqrt();
            let zero_area = double_area <= ZERO_AREA_RATIO * longest_edge * longest_edge;
            if k != 0 && !zero_area {
                let span = (p[1] - p[0]).amax().max((p[2] - p[0]).amax());
                let face = source[t];
                let true_double_area = times_pow4(double_area, k);
                if true_double_area > MAX_DOUBLE_AREA {
                    report!(sink, MeshError::GeometryOverflow { face, span });
                } else if true_double_area < MIN_DOUBLE_AREA {
                    report!(sink, MeshError::GeometryUnderflow { face, span });
                }
            }
            let (double_area, longest_edge) = (times_pow4(double_area, k), longest_edge * pow2(k));
            if zero_area {
                let e = MeshError::ZeroAreaFace {
                    face: source[t],
                    double_area,
                    longest_edge,
                };
                if options.zero_area_faces == Policy::Drop {
                    dropped.push(e);
                    continue;
                }
                report!(sink, e);
            }
            triangles[keep] = triangles[t];
            source[keep] = source[t];
            keep += 1;
        }
        triangles.truncate(keep);
        source.truncate(keep);
        if triangles.is_empty() {
            report!(
                sink,
                MeshError::Empty {
                    vertices: n,
                    faces: 0
                }
            );
            return None;
        }
    }

    // Unreferenced vertices.
    let mut used = vec![false; n];
    for t in &triangles {
        for v in t {
            used[v.idx()] = true;
        }
    }
    let mut positions = positions;
    let mut vertex_source = None;
    if used.iter().any(|u| !u) {
        let unused = used.iter().enumerate().filter(|(_, u)| !**u).map(|(i, _)| {
            MeshError::UnreferencedVertex {
                vertex: VertexId::from_idx(i),
            }
        });
        if options.unreferenced_vertices == Policy::Drop {
            dropped.extend(unused);
            let mut new_id = vec![NONE; n];
            let mut src = Vec::with_capacity(n);
            for (i, _) in used.iter().enumerate().filter(|(_, u)| **u) {
                new_id[i] = src.len() as u32;
                src.push(VertexId::from_idx(i));
            }
            for t in &mut triangles {
                for v in t.iter_mut() {
                    *v = VertexId(new_id[v.idx()]);
                }
            }
            positions = src.iter().map(|v| positions[v.idx()]).collect();
            vertex_source = Some(VertexData::new(src));
        } else {
            for e in unused {
                report!(sink, e);
            }
        }
    }

    let mark = sink.found.len();
    let connectivity = connect(positions.len(), &triangles, &source, sink);
    if let Some(src) = &vertex_source {
        // Name the caller's vertices, not the compacted ones.
        for e in &mut sink.found[mark..] {
            e.map_vertices(|v| src[v]);
        }
    }
    let connectivity = connectivity?;
    if !sink.clean() {
        return None;
    }
    Some(Built {
        mesh: TriMesh {
            connectivity,
            positions: VertexData::new(positions),
        },
        triangle_source: FaceData::new(source),
        vertex_source,
        dropped,
    })
}

/// Builds half-edge connectivity from valid triangles, reporting non-manifold edges, inconsistent
/// orientation and bow-tie vertices.
fn connect(
    n: usize,
    triangles: &[[VertexId; 3]],
    source: &[FaceId],
    sink: &mut Sink,
) -> Option<HalfedgeMesh> {
    let m = triangles.len();
    let slots = 3 * m;
    let tail = |s: usize| triangles[s / 3][s % 3].0;
    let head = |s: usize| triangles[s / 3][(s % 3 + 1) % 3].0;

    // Bucket directed edges (slots) by their lower vertex.
    let mut start = vec![0u32; n + 1];
    for s in 0..slots {
        start[tail(s).min(head(s)) as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut bucket = vec![0u32; slots];
    for s in 0..slots {
        let lo = tail(s).min(head(s)) as usize;
        bucket[fill[lo] as usize] = s as u32;
        fill[lo] += 1;
    }
    drop(fill);

    // Pair slots into edges, in (lo, hi) order.
    let mut slot_he = vec![NONE; slots];
    let mut he_vertex: Vec<u32> = Vec::with_capacity(slots + slots / 8);
    let mut he_face: Vec<u32> = Vec::with_capacity(slots + slots / 8);
    let mut edge_ok = true;
    for lo in 0..n {
        let b = &mut bucket[start[lo] as usize..start[lo + 1] as usize];
        b.sort_unstable_by_key(|&s| (tail(s as usize).max(head(s as usize)), s));
        let mut i = 0;
        while i < b.len() {
            let s0 = b[i] as usize;
            let hi = tail(s0).max(head(s0));
            let mut j = i + 1;
            while j < b.len() && tail(b[j] as usize).max(head(b[j] as usize)) == hi {
                j += 1;
            }
            let group = &b[i..j];
            let face = |s: u32| source[s as usize / 3];
            if group.len() > 2 {
                edge_ok = false;
                report!(
                    sink,
                    MeshError::NonManifoldEdge {
                        a: VertexId(lo as u32),
                        b: VertexId(hi),
                        count: group.len(),
                        first: face(group[0]),
                        second: face(group[1]),
                    }
                );
            } else if group.len() == 2 && tail(group[0] as usize) == tail(group[1] as usize) {
                edge_ok = false;
                report!(
                    sink,
                    MeshError::InconsistentOrientation {
                        a: VertexId(tail(group[0] as usize)),
                        b: VertexId(head(group[0] as usize)),
                        first: face(group[0]),
                        second: face(group[1]),
                    }
                );
            } else if edge_ok {
                // Half-edge 2e runs lo -> hi, 2e + 1 runs hi -> lo.
                let h = he_vertex.len() as u32;
                he_vertex.push(lo as u32);
                he_vertex.push(hi);
                he_face.push(NONE);
                he_face.push(NONE);
                for &s in group {
                    let he = if tail(s as usize) == lo as u32 {
                        h
                    } else {
                        h + 1
                    };
                    slot_he[s as usize] = he;
                    he_face[he as usize] = s / 3;
                }
            }
            i = j;
        }
    }
    if !edge_ok {
        return None;
    }
    drop(bucket);
    drop(start);

    let nh = he_vertex.len();
    let mut he_next = vec![NONE; nh];
    for t in 0..m {
        for k in 0..3 {
            he_next[slot_he[3 * t + k] as usize] = slot_he[3 * t + (k + 1) % 3];
        }
    }
    let f_halfedge: Vec<u32> = (0..m).map(|t| slot_he[3 * t]).collect();
    drop(slot_he);

    // Vertex half-edges: the outgoing boundary half-edge if any, else the first outgoing one.
    let mut v_halfedge = vec![NONE; n];
    let mut boundary_out = vec![0u8; n];
    for h in 0..nh {
        let v = he_vertex[h] as usize;
        if he_face[h] == NONE {
            boundary_out[v] += 1;
            v_halfedge[v] = h as u32;
        } else if v_halfedge[v] == NONE {
            v_halfedge[v] = h as u32;
        }
    }
    // Boundary next: a boundary half-edge a -> b continues with the boundary half-edge out of b.
    let mut vertex_ok = true;
    for h in 0..nh {
        if he_face[h] == NONE {
            let b = he_vertex[h ^ 1] as usize;
            if boundary_out[b] > 1 {
                continue;
            }
            he_next[h] = v_halfedge[b];
        }
    }
    for (v, &count) in boundary_out.iter().enumerate() {
        if count > 1 {
            vertex_ok = false;
            report!(
                sink,
                MeshError::NonManifoldVertex {
                    vertex: VertexId(v as u32),
                    fans: count as usize
                }
            );
        }
    }
    if !vertex_ok {
        return None;
    }
    he_vertex.shrink_to_fit();
    he_face.shrink_to_fit();
    let mesh = HalfedgeMesh {
        he_next,
        he_vertex,
        he_face,
        v_halfedge,
        f_halfedge,
    };

    // One fan per vertex: the rotation orbit from the vertex half-edge must reach every outgoing one.
    let mut out_degree = vec![0u32; n];
    for h in 0..nh {
        out_degree[mesh.he_vertex[h] as usize] += 1;
    }
    for v in mesh.vertices() {
        if mesh.v_halfedge[v.idx()] == NONE {
            continue; // unreferenced (reported already, in diagnose mode)
        }
        let orbit = mesh
            .outgoing(v)
            .take(out_degree[v.idx()] as usize + 1)
            .count();
        if orbit != out_degree[v.idx()] as usize {
            report!(
                sink,
                MeshError::NonManifoldVertex {
                    vertex: v,
                    fans: count_fans(&mesh, v, &out_degree)
                }
            );
        }
    }
    Some(mesh)
}

/// Number of rotation orbits among the outgoing half-edges of `v` (error path only).
fn count_fans(mesh: &HalfedgeMesh, v: VertexId, out_degree: &[u32]) -> usize {
    let outgoing: Vec<u32> = (0..mesh.n_halfedges() as u32)
        .filter(|&h| mesh.he_vertex[h as usize] == v.0)
        .collect();
    debug_assert_eq!(outgoing.len(), out_degree[v.idx()] as usize);
    let mut seen = vec![false; outgoing.len()];
    let mut fans = 0;
    for i in 0..outgoing.len() {
        if seen[i] {
            continue;
        }
        fans += 1;
        let start = super::ids::HalfedgeId(outgoing[i]);
        let mut h = start;
        loop {
            if let Ok(k) = outgoing.binary_search(&h.0) {
                seen[k] = true;
            }
            h = mesh.rotate(h);
            if h == start {
                break;
            }
        }
    }
    fans
}
