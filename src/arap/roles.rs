//! Vertex roles (free, handle, soft target), the internal renumbering of the mesh for locality,
//! and the check that every component is anchored.

use super::ArapError;
use crate::mesh::topology::connected_components;
use crate::mesh::{HalfedgeMesh, TriMesh, VertexId};

/// What a vertex is to the problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub(super) enum VertexRole {
    /// Moved by the solve.
    #[default]
    Free,
    /// Fixed at its target.
    Handle,
    /// Free, pulled toward a soft target.
    Soft,
}

impl VertexRole {
    /// Whether the vertex is a handle or a soft target (what keeps its component in place).
    pub(super) fn anchors(self) -> bool {
        self != Self::Free
    }
}

/// Checks handles and soft targets (the caller's vertex ids) on a mesh of `n` vertices. Returns
/// each vertex's role in the caller's numbering.
pub(super) fn roles(
    n: usize,
    handles: &[VertexId],
    soft: &[(VertexId, f64)],
) -> Result<Vec<VertexRole>, ArapError> {
    let in_range = |role, position, vertex: VertexId| {
        if vertex.idx() < n {
            Ok(())
        } else {
            Err(ArapError::VertexOutOfRange {
                role,
                position,
                vertex,
                vertex_count: n,
            })
        }
    };
    let mut role = vec![VertexRole::Free; n];
    for (position, &vertex) in handles.iter().enumerate() {
        in_range("handle", position, vertex)?;
        if role[vertex.idx()] != VertexRole::Free {
            return Err(ArapError::RepeatedVertex {
                role: "handle",
                vertex,
            });
        }
        role[vertex.idx()] = VertexRole::Handle;
    }
    for (position, &(vertex, weight)) in soft.iter().enumerate() {
        in_range("soft target", position, vertex)?;
        match role[vertex.idx()] {
            VertexRole::Handle => return Err(ArapError::SoftTargetOnHandle { vertex }),
            VertexRole::Soft => {
                return Err(ArapError::RepeatedVertex {
                    role: "soft target",
                    vertex,
                })
            }
            VertexRole::Free => {}
        }
        if !(weight.is_finite() && weight > 0.0) {
            return Err(ArapError::BadWeight { vertex, weight });
        }
        role[vertex.idx()] = VertexRole::Soft;
    }
    Ok(role)
}

/// How a mesh's vertex ids relate to the caller's: `order[k]` is the caller's id of mesh vertex
/// `k` and `rank` the inverse ([`Numbering::IDENTITY`]: the mesh is the caller's).
#[derive(Clone, Copy, Debug)]
pub(super) struct Numbering<'a> {
    permutation: Option<(&'a [u32], &'a [u32])>,
}

impl<'a> Numbering<'a> {
    /// The mesh numbers its vertices as the caller does.
    pub(super) const IDENTITY: Self = Self { permutation: None };

    /// Mesh vertex `k` is the caller's `order[k]`; `rank` is the inverse permutation.
    pub(super) fn permuted(order: &'a [u32], rank: &'a [u32]) -> Self {
        Self {
            permutation: Some((order, rank)),
        }
    }

    /// The caller's id of mesh vertex `v`.
    pub(super) fn caller_of(self, v: usize) -> usize {
        self.permutation.map_or(v, |(order, _)| order[v] as usize)
    }

    /// The mesh's vertex of caller id `c`.
    pub(super) fn vertex_of(self, c: usize) -> VertexId {
        VertexId(self.permutation.map_or(c as u32, |(_, rank)| rank[c]))
    }
}

/// Every connected component must hold a handle or a soft target (`role` in the caller's ids),
/// else the system is singular: [`ArapError::FreeComponent`], with components numbered as
/// [`connected_components`] numbers them on the caller's mesh (by smallest vertex id).
pub(super) fn check_anchored(
    connectivity: &HalfedgeMesh,
    numbering: Numbering<'_>,
    role: &[VertexRole],
) -> Result<(), ArapError> {
    let comps = connected_components(connectivity);
    let mut anchored = vec![false; comps.count];
    let mut size = vec![0usize; comps.count];
    let mut first = vec![usize::MAX; comps.count];
    for (v, &c) in comps.vertex_component.iter() {
        let (c, caller) = (c as usize, numbering.caller_of(v.idx()));
        anchored[c] |= role[caller].anchors();
        size[c] += 1;
        first[c] = first[c].min(caller);
    }
    let mut by_first: Vec<usize> = (0..comps.count).collect();
    by_first.sort_by_key(|&c| first[c]);
    match by_first.iter().enumerate().find(|(_, &c)| !anchored[c]) {
        Some((number, &c)) => Err(ArapError::FreeComponent {
            component: number,
            vertex: VertexId::from_idx(first[c]),
            vertices: size[c],
        }),
        None => Ok(()),
    }
}

/// Handles and soft targets in internal ids.
pub(super) fn internal_ids(
    rank: &[u32],
    handles: &[VertexId],
    soft: &[(VertexId, f64)],
) -> (Vec<VertexId>, Vec<(VertexId, f64)>) {
    (
        handles.iter().map(|h| VertexId(rank[h.idx()])).collect(),
        soft.iter()
            .map(|&(v, w)| (VertexId(rank[v.idx()]), w))
            .collect(),
    )
}

/// A vertex order with locality: breadth-first from the smallest unvisited vertex, neighbours in
/// one-ring order (Cuthill-McKee without the degree sort). Returns `order[k]` = original id of
/// internal vertex `k`. O(V + E).
pub(super) fn locality_order(mesh: &TriMesh) -> Vec<u32> {
    let c = &mesh.connectivity;
    let n = c.n_vertices();
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut head = 0;
    for s in 0..n {
        if seen[s] {
            continue;
        }
        seen[s] = true;
        order.push(s as u32);
        while head < order.len() {
            let v = VertexId(order[head]);
            head += 1;
            for u in c.one_ring(v) {
                if !std::mem::replace(&mut seen[u.idx()], true) {
                    order.push(u.0);
                }
            }
        }
    }
    order
}

/// The mesh renumbered by `order` (vertex `k` is `mesh`'s `order[k]`), faces ordered by their
/// smallest new vertex id (a stable counting sort), each keeping its corner order and orientation.
pub(super) fn reordered(mesh: &TriMesh, order: &[u32], rank: &[u32]) -> TriMesh {
    let c = &mesh.connectivity;
    let n = c.n_vertices();
    let key: Vec<u32> = c
        .faces()
        .map(|f| {
            c.face_vertices(f)
                .iter()
                .map(|v| rank[v.idx()])
                .min()
                .unwrap_or(0)
        })
        .collect();
    let mut start = vec![0u32; n + 1];
    for &k in &key {
        start[k as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let face_rank: Vec<u32> = key
        .iter()
        .map(|&k| {
            let r = start[k as usize];
            start[k as usize] += 1;
            r
        })
        .collect();
    let connectivity = c.renumbered(rank, &face_rank).expect(
        "`rank` inverts the breadth-first order, which visits every vertex once, and the counting \
         sort gives every face one rank: both are permutations",
    );
    let positions = order
        .iter()
        .map(|&o| mesh.positions.as_slice()[o as usize])
        .collect();
    TriMesh {
        connectivity,
        positions: crate::mesh::VertexData::new(positions),
    }
}
