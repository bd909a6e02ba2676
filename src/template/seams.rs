//! Seams (vertex paths on a template) and spring constraints for simulation; the triangle strip
//! that bridges two loops.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

use super::garment::{Seam, Spring, SpringKind};
use super::TemplateError;
use crate::lines::FeatureLine;
use crate::math::Vec3;
use crate::mesh::{HalfedgeId, TriMesh, VertexData, VertexId};

/// The shortest vertex path from `from` to `to` along mesh edges, each edge costing its length times
/// `1 + 20 d / L`, where `d` is the distance of the edge midpoint from the plane through `from`
/// with unit normal `normal` and `L = |to - from|`: the path follows the plane. Dijkstra, O(E log V),
/// deterministic (ties broken by vertex id).
///
/// # Errors
///
/// [`TemplateError::Invalid`] when no edge path joins `from` and `to`.
///
/// # Panics
///
/// If `from` or `to` is not a vertex of `mesh`.
pub fn plane_path(
    mesh: &TriMesh,
    from: VertexId,
    to: VertexId,
    normal: Vec3,
) -> Result<Vec<VertexId>, TemplateError> {
    let c = &mesh.connectivity;
    let origin = mesh.position(from);
    let scale = (mesh.position(to) - origin).norm().max(1e-12);
    let n = mesh.n_vertices();
    let mut dist = VertexData::new(vec![f64::INFINITY; n]);
    let mut prev: VertexData<Option<VertexId>> = VertexData::new(vec![None; n]);
    let mut heap = BinaryHeap::new();
    dist[from] = 0.0;
    heap.push(Entry(0.0, from));
    while let Some(Entry(d, v)) = heap.pop() {
        if d > dist[v] {
            continue;
        }
        if v == to {
            break;
        }
        for w in c.one_ring(v) {
            let (pv, pw) = (mesh.position(v), mesh.position(w));
            let off = normal.dot(&((pv + pw) * 0.5 - origin)).abs();
            let nd = d + (pw - pv).norm() * (1.0 + 20.0 * off / scale);
            if nd < dist[w] {
                dist[w] = nd;
                prev[w] = Some(v);
                heap.push(Entry(nd, w));
            }
        }
    }
    if !dist[to].is_finite() {
        return Err(TemplateError::Invalid(format!(
            "no path from vertex {from} to vertex {to}"
        )));
    }
    let mut path = vec![to];
    let mut v = to;
    while let Some(p) = prev[v] {
        path.push(p);
        v = p;
    }
    path.reverse();
    Ok(path)
}

/// A min-heap entry (cost, vertex), ordered by cost then vertex id.
#[derive(PartialEq)]
struct Entry(f64, VertexId);
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .0
            .total_cmp(&self.0)
            .then_with(|| other.1.cmp(&self.1))
    }
}

/// The spring constraints of a template: along and across every seam edge, and along every feature
/// line. Rest lengths are measured on `mesh`. Duplicates (same pair and kind) are removed; the
/// order is deterministic.
pub fn springs(mesh: &TriMesh, seams: &[Seam], lines: &[FeatureLine]) -> Vec<Spring> {
    let c = &mesh.connectivity;
    let mut halfedge_of: HashMap<(VertexId, VertexId), HalfedgeId> = HashMap::new();
    for h in c.halfedges() {
        if c.face(h).is_some() {
            halfedge_of.insert((c.tail(h), c.head(h)), h);
        }
    }
    let mut out = Vec::new();
    let mut seen = std::collections::HashSet::new();
    let mut push = |a: VertexId, b: VertexId, kind: SpringKind| {
        let key = (a.min(b), a.max(b), kind);
        if a != b && seen.insert(key) {
            out.push(Spring {
                a: key.0,
                b: key.1,
                rest_length: (mesh.position(a) - mesh.position(b)).norm(),
                kind,
            });
        }
    };
    // The vertex opposite the directed edge a -> b in its face, if that face exists.
    let opposite = |a: VertexId, b: VertexId| halfedge_of.get(&(a, b)).map(|&h| c.head(c.next(h)));
    for seam in seams {
        let v = &seam.vertices;
        let pairs = v.len() - usize::from(!seam.closed);
        for k in 0..pairs {
            let (a, b) = (v[k], v[(k + 1) % v.len()]);
            push(a, b, SpringKind::AlongSeam);
            if let (Some(x), Some(y)) = (opposite(a, b), opposite(b, a)) {
                push(x, y, SpringKind::AcrossSeam);
            }
        }
    }
    for line in lines {
        if let Some(ids) = &line.vertices {
            for k in 0..ids.len() {
                push(ids[k], ids[(k + 1) % ids.len()], SpringKind::AlongLine);
            }
        }
    }
    out
}

/// Triangles joining two closed loops of different vertex counts (a "zipper"): `a` and `b` run the
/// same way around; each step advances the loop whose next vertex makes the shorter new edge. The
/// strip contains every edge `a[i+1] -> a[i]` and `b[j] -> b[j+1]`, so `a` must run along the
/// boundary direction of the surface on its side and `b` against it on its side. `b` is first
/// rotated to start at the vertex nearest `a[0]`. O(|a| + |b|).
pub fn bridge(a: &[u32], b: &[u32], positions: &[Vec3]) -> Vec<[u32; 3]> {
    let p = |v: u32| positions[v as usize];
    let start = (0..b.len())
        .min_by(|&i, &j| {
            (p(b[i]) - p(a[0]))
                .norm()
                .total_cmp(&(p(b[j]) - p(a[0])).norm())
        })
        .unwrap_or(0);
    let b: Vec<u32> = (0..b.len()).map(|k| b[(start + k) % b.len()]).collect();
    let (n, m) = (a.len(), b.len());
    let (mut i, mut j) = (0usize, 0usize);
    let mut tris = Vec::with_capacity(n + m);
    while i < n || j < m {
        let ai = a[i % n];
        let an = a[(i + 1) % n];
        let bj = b[j % m];
        let bn = b[(j + 1) % m];
        let advance_a = j == m || (i < n && (p(an) - p(bj)).norm() <= (p(ai) - p(bn)).norm());
        if advance_a {
            tris.push([an, ai, bj]);
            i += 1;
        } else {
            tris.push([bj, bn, ai]);
            j += 1;
        }
    }
    tris
}
