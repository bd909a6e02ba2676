//! Half-edge connectivity of a manifold, consistently oriented triangle mesh.
//!
//! Layout (after geometry-central): half-edges come in pairs, so `twin(h) = h ^ 1` and
//! `edge(h) = h / 2` are implicit. Each half-edge stores its tail vertex, the next half-edge around
//! its face (or around its boundary loop) and its face; a boundary half-edge has no face. Each vertex
//! stores one outgoing half-edge, and for a boundary vertex it is the outgoing *boundary* half-edge, so
//! one-rings of boundary vertices start and end at the boundary. Each face stores one of its half-edges.
//!
//! Memory: 4 bytes per vertex, 12 per half-edge and 4 per face, about 84 bytes per vertex on a
//! typical closed mesh (positions are kept apart, in [`crate::mesh::TriMesh`]).

use super::ids::{EdgeId, FaceId, HalfedgeId, VertexId};

pub(crate) const NONE: u32 = u32::MAX;

/// Connectivity only: no positions. Built by [`crate::mesh::build()`], immutable afterwards.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HalfedgeMesh {
    pub(crate) he_next: Vec<u32>,
    pub(crate) he_vertex: Vec<u32>,
    pub(crate) he_face: Vec<u32>,
    pub(crate) v_halfedge: Vec<u32>,
    pub(crate) f_halfedge: Vec<u32>,
}

impl HalfedgeMesh {
    /// Number of vertices.
    #[inline]
    pub fn n_vertices(&self) -> usize {
        self.v_halfedge.len()
    }
    /// Number of triangles.
    #[inline]
    pub fn n_faces(&self) -> usize {
        self.f_halfedge.len()
    }
    /// Number of half-edges (twice the number of edges).
    #[inline]
    pub fn n_halfedges(&self) -> usize {
        self.he_next.len()
    }
    /// Number of undirected edges.
    #[inline]
    pub fn n_edges(&self) -> usize {
        self.he_next.len() / 2
    }

    /// All vertex ids.
    pub fn vertices(&self) -> impl ExactSizeIterator<Item = VertexId> {
        (0..self.n_vertices() as u32).map(VertexId)
    }
    /// All face ids.
    pub fn faces(&self) -> impl ExactSizeIterator<Item = FaceId> {
        (0..self.n_faces() as u32).map(FaceId)
    }
    /// All edge ids.
    pub fn edges(&self) -> impl ExactSizeIterator<Item = EdgeId> {
        (0..self.n_edges() as u32).map(EdgeId)
    }
    /// All half-edge ids.
    pub fn halfedges(&self) -> impl ExactSizeIterator<Item = HalfedgeId> {
        (0..self.n_halfedges() as u32).map(HalfedgeId)
    }

    /// The next half-edge around the face (or boundary loop) of `h`.
    #[inline(always)]
    pub fn next(&self, h: HalfedgeId) -> HalfedgeId {
        HalfedgeId(self.he_next[h.idx()])
    }
    /// The tail (origin) vertex of `h`.
    #[inline(always)]
    pub fn tail(&self, h: HalfedgeId) -> VertexId {
        VertexId(self.he_vertex[h.idx()])
    }
    /// The head (target) vertex of `h`.
    #[inline(always)]
    pub fn head(&self, h: HalfedgeId) -> VertexId {
        VertexId(self.he_vertex[h.idx() ^ 1])
    }
    /// The face of `h`, or `None` for a boundary half-edge.
    #[inline(always)]
    pub fn face(&self, h: HalfedgeId) -> Option<FaceId> {
        let f = self.he_face[h.idx()];
        (f != NONE).then_some(FaceId(f))
    }
    /// True when `h` has no face.
    #[inline(always)]
    pub fn is_boundary_halfedge(&self, h: HalfedgeId) -> bool {
        self.he_face[h.idx()] == NONE
    }
    /// True when one side of edge `e` has no face.
    #[inline]
    pub fn is_boundary_edge(&self, e: EdgeId) -> bool {
        let h = e.halfedge();
        self.is_boundary_halfedge(h) || self.is_boundary_halfedge(h.twin())
    }
    /// The two end vertices of edge `e` (tail and head of its first half-edge).
    #[inline]
    pub fn edge_vertices(&self, e: EdgeId) -> [VertexId; 2] {
        let h = e.halfedge();
        [self.tail(h), self.head(h)]
    }

    /// One outgoing half-edge of `v`; the boundary one when `v` is on the boundary.
    #[inline(always)]
    pub fn vertex_halfedge(&self, v: VertexId) -> HalfedgeId {
        HalfedgeId(self.v_halfedge[v.idx()])
    }
    /// True when `v` lies on a boundary loop.
    #[inline]
    pub fn is_boundary_vertex(&self, v: VertexId) -> bool {
        self.is_boundary_halfedge(self.vertex_halfedge(v))
    }
    /// One half-edge of face `f` (the one from its first corner).
    #[inline(always)]
    pub fn face_halfedge(&self, f: FaceId) -> HalfedgeId {
        HalfedgeId(self.f_halfedge[f.idx()])
    }
    /// The three corners of `f` in counter-clockwise order, starting at its first input corner.
    #[inline]
    pub fn face_vertices(&self, f: FaceId) -> [VertexId; 3] {
        let h0 = self.face_halfedge(f);
        let h1 = self.next(h0);
        let h2 = self.next(h1);
        [self.tail(h0), self.tail(h1), self.tail(h2)]
    }
    /// The three half-edges of `f`, `h0` from corner 0 to corner 1 and so on.
    #[inline]
    pub fn face_halfedges(&self, f: FaceId) -> [HalfedgeId; 3] {
        let h0 = self.face_halfedge(f);
        let h1 = self.next(h0);
        [h0, h1, self.next(h1)]
    }
    /// All triangles as vertex triples, in face order.
    pub fn triangles(&self) -> Vec<[VertexId; 3]> {
        self.faces().map(|f| self.face_vertices(f)).collect()
    }

    /// The outgoing half-edge after `h` around its tail vertex (`next(twin(h))`): clockwise when seen
    /// from outside a counter-clockwise mesh.
    #[inline(always)]
    pub fn rotate(&self, h: HalfedgeId) -> HalfedgeId {
        self.next(h.twin())
    }

    /// The outgoing half-edges of `v` in rotation order, starting at [`Self::vertex_halfedge`].
    pub fn outgoing(&self, v: VertexId) -> Outgoing<'_> {
        let start = self.vertex_halfedge(v);
        Outgoing {
            mesh: self,
            start,
            current: Some(start),
        }
    }

    /// The ordered one-ring of `v`: its neighbours in rotation order; for a boundary vertex the ring
    /// starts and ends at its two boundary neighbours.
    pub fn one_ring(&self, v: VertexId) -> impl Iterator<Item = VertexId> + '_ {
        self.outgoing(v).map(move |h| self.head(h))
    }

    /// The faces around `v` in rotation order.
    pub fn vertex_faces(&self, v: VertexId) -> impl Iterator<Item = FaceId> + '_ {
        self.outgoing(v).filter_map(move |h| self.face(h))
    }

    /// Number of edges at `v`.
    pub fn degree(&self, v: VertexId) -> usize {
        self.outgoing(v).count()
    }

    /// All half-edges without a face.
    pub fn boundary_halfedges(&self) -> impl Iterator<Item = HalfedgeId> + '_ {
        self.halfedges()
            .filter(move |&h| self.is_boundary_halfedge(h))
    }

    /// Heap memory held by the connectivity, in bytes.
    pub fn heap_bytes(&self) -> usize {
        4 * (self.he_next.capacity()
            + self.he_vertex.capacity()
            + self.he_face.capacity()
            + self.v_halfedge.capacity()
            + self.f_halfedge.capacity())
    }
}

/// Iterator over the outgoing half-edges of a vertex; see [`HalfedgeMesh::outgoing`].
pub struct Outgoing<'a> {
    mesh: &'a HalfedgeMesh,
    start: HalfedgeId,
    current: Option<HalfedgeId>,
}

impl Iterator for Outgoing<'_> {
    type Item = HalfedgeId;
    #[inline]
    fn next(&mut self) -> Option<HalfedgeId> {
        let h = self.current?;
        let n = self.mesh.rotate(h);
        self.current = (n != self.start).then_some(n);
        Some(h)
    }
}

impl HalfedgeMesh {
    /// The same connectivity with vertices and faces renumbered: old vertex `v` becomes
    /// `vertex_rank[v]` and old face `f` becomes `face_rank[f]` (both permutations). Half-edge and
    /// edge ids are kept; every face keeps its corner order. O(V + F + H), no validation needed.
    ///
    /// Returns `None` when a rank array has the wrong length or is not a permutation.
    pub fn renumbered(&self, vertex_rank: &[u32], face_rank: &[u32]) -> Option<Self> {
        let is_perm = |rank: &[u32], n: usize| {
            let mut seen = vec![false; n];
            rank.len() == n
                && rank
                    .iter()
                    .all(|&r| (r as usize) < n && !std::mem::replace(&mut seen[r as usize], true))
        };
        if !is_perm(vertex_rank, self.n_vertices()) || !is_perm(face_rank, self.n_faces()) {
            return None;
        }
        let mut v_halfedge = vec![0u32; self.n_vertices()];
        for (v, &h) in self.v_halfedge.iter().enumerate() {
            v_halfedge[vertex_rank[v] as usize] = h;
        }
        let mut f_halfedge = vec![0u32; self.n_faces()];
        for (f, &h) in self.f_halfedge.iter().enumerate() {
            f_halfedge[face_rank[f] as usize] = h;
        }
        Some(Self {
            he_next: self.he_next.clone(),
            he_vertex: self
                .he_vertex
                .iter()
                .map(|&v| vertex_rank[v as usize])
                .collect(),
            he_face: self
                .he_face
                .iter()
                .map(|&f| {
                    if f == NONE {
                        NONE
                    } else {
                        face_rank[f as usize]
                    }
                })
                .collect(),
            v_halfedge,
            f_halfedge,
        })
    }
}
