//! Quad-mesh connectivity for cutting templates: straight edge loops, face regions bounded by cut
//! loops, and quad subdivision.
//!
//! Garment templates are cut from quad-dominant meshes (the MakeHuman body and its garment proxies),
//! whose limbs and torso are wrapped by rings of quads. An *edge loop* is traced by continuing
//! straight through every valence-4 vertex (leaving by the edge that shares no quad with the edge it
//! arrived on); a loop that returns to its first edge is a closed ring, which is a clean cut line.

use std::collections::{HashMap, HashSet};

use super::TemplateError;
use crate::math::Vec3;
use crate::mesh::Polygons;

/// A pure-quad mesh: positions, quads (counter-clockwise seen from outside) and per-vertex adjacency.
#[derive(Clone, Debug)]
pub struct QuadMesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Quads as vertex index quadruples.
    pub quads: Vec<[u32; 4]>,
    /// For each vertex, the quads around it.
    vertex_quads: Vec<Vec<u32>>,
    /// For each vertex, its quad-edge neighbours (sorted, no duplicates).
    neighbours: Vec<Vec<u32>>,
}

/// An undirected edge key (smaller index first).
pub fn edge_key(a: u32, b: u32) -> (u32, u32) {
    if a < b {
        (a, b)
    } else {
        (b, a)
    }
}

impl QuadMesh {
    /// Builds the adjacency. Every face must have four corners with in-range indices.
    /// O(V + F).
    ///
    /// # Errors
    ///
    /// [`TemplateError::NotQuads`] for a face with other than four corners,
    /// [`TemplateError::Invalid`] for a corner that is not a vertex index (`what` names the
    /// surface in both).
    pub fn new(positions: Vec<Vec3>, faces: &Polygons, what: &str) -> Result<Self, TemplateError> {
        let mut quads = Vec::with_capacity(faces.len());
        for (i, f) in faces.iter().enumerate() {
            let q: [u32; 4] = f.try_into().map_err(|_| TemplateError::NotQuads {
                what: what.to_string(),
                face: i,
                corners: f.len(),
            })?;
            if let Some(&bad) = q.iter().find(|&&v| v as usize >= positions.len()) {
                return Err(TemplateError::Invalid(format!(
                    "{what}: face {i} names vertex {bad}, but there are {} vertices",
                    positions.len()
                )));
            }
            quads.push(q);
        }
        Ok(Self::from_quads(positions, quads))
    }

    fn from_quads(positions: Vec<Vec3>, quads: Vec<[u32; 4]>) -> Self {
        let n = positions.len();
        let mut vertex_quads = vec![Vec::new(); n];
        let mut neighbours = vec![Vec::new(); n];
        for (qi, q) in quads.iter().enumerate() {
            for k in 0..4 {
                let v = q[k] as usize;
                vertex_quads[v].push(qi as u32);
                neighbours[v].push(q[(k + 1) % 4]);
                neighbours[v].push(q[(k + 3) % 4]);
            }
        }
        for nb in &mut neighbours {
            nb.sort_unstable();
            nb.dedup();
        }
        Self {
            positions,
            quads,
            vertex_quads,
            neighbours,
        }
    }

    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.positions.len()
    }

    /// The quad-edge neighbours of `v`.
    pub fn neighbours(&self, v: u32) -> &[u32] {
        &self.neighbours[v as usize]
    }

    /// Whether `a` and `b` are both corners of one quad and adjacent in it (a quad edge).
    fn is_quad_edge(&self, a: u32, b: u32) -> bool {
        self.neighbours[a as usize].binary_search(&b).is_ok()
    }

    /// The edge that continues `u -> v` straight through `v`: `v`'s neighbour sharing no quad with
    /// `u` around `v`. `None` unless `v` is a regular interior vertex (4 quads, 4 neighbours).
    pub fn straight_next(&self, u: u32, v: u32) -> Option<u32> {
        let vi = v as usize;
        if self.vertex_quads[vi].len() != 4 || self.neighbours[vi].len() != 4 {
            return None;
        }
        // Neighbours of v that share a quad with u (as v's two quad-edge neighbours in that quad).
        let mut beside = HashSet::new();
        for &qi in &self.vertex_quads[vi] {
            let q = self.quads[qi as usize];
            let k = q.iter().position(|&x| x == v)?;
            let (prev, next) = (q[(k + 3) % 4], q[(k + 1) % 4]);
            if prev == u {
                beside.insert(next);
            } else if next == u {
                beside.insert(prev);
            }
        }
        let mut candidates = self.neighbours[vi]
            .iter()
            .copied()
            .filter(|&w| w != u && !beside.contains(&w));
        let w = candidates.next()?;
        candidates.next().is_none().then_some(w)
    }

    /// Traces the edge loop through the quad edge `u -> v` for at most `max_len` edges. Returns the
    /// vertex cycle `[u, v, ...]` if it closes (back to `u` arriving so that it continues to `v`).
    /// O(loop length).
    pub fn edge_loop(&self, u: u32, v: u32, max_len: usize) -> Option<Vec<u32>> {
        if !self.is_quad_edge(u, v) {
            return None;
        }
        let mut cycle = vec![u, v];
        let (mut a, mut b) = (u, v);
        for _ in 0..max_len {
            let c = self.straight_next(a, b)?;
            if c == u && self.straight_next(b, c) == Some(v) {
                return Some(cycle);
            }
            cycle.push(c);
            a = b;
            b = c;
        }
        None
    }

    /// The quads reachable from `seed` without crossing an edge of `cuts` (edge keys). O(F).
    pub fn region(&self, seed: u32, cuts: &HashSet<(u32, u32)>) -> Vec<u32> {
        let mut edge_quads: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
        for (qi, q) in self.quads.iter().enumerate() {
            for k in 0..4 {
                edge_quads
                    .entry(edge_key(q[k], q[(k + 1) % 4]))
                    .or_default()
                    .push(qi as u32);
            }
        }
        let mut seen = vec![false; self.quads.len()];
        let mut stack = vec![seed];
        seen[seed as usize] = true;
        let mut out = Vec::new();
        while let Some(qi) = stack.pop() {
            out.push(qi);
            let q = self.quads[qi as usize];
            for k in 0..4 {
                let e = edge_key(q[k], q[(k + 1) % 4]);
                if cuts.contains(&e) {
                    continue;
                }
                for &other in &edge_quads[&e] {
                    if !seen[other as usize] {
                        seen[other as usize] = true;
                        stack.push(other);
                    }
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// A quad containing vertex `v`, if any.
    pub fn quad_of_vertex(&self, v: u32) -> Option<u32> {
        self.vertex_quads.get(v as usize)?.first().copied()
    }

    /// One level of quad subdivision with linear (midpoint) positions: every quad becomes four,
    /// new vertices at edge midpoints and quad centroids, appended after the old vertices in a
    /// deterministic order (edges in order of first appearance, then quads). Straight edge loops of
    /// the input stay straight edge loops. O(V + F).
    pub fn subdivide(&self) -> QuadMesh {
        let mut positions = self.positions.clone();
        let mut edge_mid: HashMap<(u32, u32), u32> = HashMap::new();
        for q in &self.quads {
            for k in 0..4 {
                let (a, b) = (q[k], q[(k + 1) % 4]);
                edge_mid.entry(edge_key(a, b)).or_insert_with(|| {
                    positions.push((self.positions[a as usize] + self.positions[b as usize]) * 0.5);
                    (positions.len() - 1) as u32
                });
            }
        }
        let mut quads = Vec::with_capacity(4 * self.quads.len());
        for q in &self.quads {
            let c = q.iter().map(|&v| self.positions[v as usize]).sum::<Vec3>() / 4.0;
            positions.push(c);
            let ci = (positions.len() - 1) as u32;
            let m = |k: usize| edge_mid[&edge_key(q[k], q[(k + 1) % 4])];
            for (k, &corner) in q.iter().enumerate() {
                quads.push([corner, m(k), ci, m((k + 3) % 4)]);
            }
        }
        QuadMesh::from_quads(positions, quads)
    }

    /// The quads as a [`Polygons`] list.
    pub fn polygons(&self) -> Polygons {
        let mut p = Polygons::with_capacity(self.quads.len(), 4 * self.quads.len());
        for q in &self.quads {
            p.push(q);
        }
        p
    }

    /// Directed boundary edges `a -> b` (in face order) of the quads `subset`.
    pub fn boundary_edges(&self, subset: &[u32]) -> Vec<(u32, u32)> {
        let mut directed = HashSet::new();
        for &qi in subset {
            let q = self.quads[qi as usize];
            for k in 0..4 {
                directed.insert((q[k], q[(k + 1) % 4]));
            }
        }
        let mut out: Vec<(u32, u32)> = directed
            .iter()
            .copied()
            .filter(|&(a, b)| !directed.contains(&(b, a)))
            .collect();
        out.sort_unstable();
        out
    }
}
