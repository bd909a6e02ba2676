//! Global topology: boundary loops, connected components, Euler characteristic and genus.

use super::halfedge::HalfedgeMesh;
use super::ids::{VertexData, VertexId};

/// The boundary loops of the mesh as ordered vertex cycles.
///
/// Convention (libigl's `boundary_loop_all`): each loop runs in the direction of its faces, so
/// consecutive vertices `(a, b)` are an edge `a -> b` of a face; each loop starts at its smallest vertex
/// id, and loops are sorted by that id. The closing edge (last to first) is implied. O(V + E).
pub fn boundary_loops(mesh: &HalfedgeMesh) -> Vec<Vec<VertexId>> {
    let mut seen = vec![false; mesh.n_halfedges()];
    let mut loops = Vec::new();
    for h in mesh.halfedges() {
        if seen[h.idx()] || !mesh.is_boundary_halfedge(h) {
            continue;
        }
        // Boundary half-edges run against the faces: collect heads, then reverse.
        let mut cycle = Vec::new();
        let mut g = h;
        loop {
            seen[g.idx()] = true;
            cycle.push(mesh.tail(g));
            g = mesh.next(g);
            if g == h {
                break;
            }
        }
        cycle.reverse();
        let start = (0..cycle.len()).min_by_key(|&i| cycle[i]).unwrap_or(0);
        cycle.rotate_left(start);
        loops.push(cycle);
    }
    loops.sort_by_key(|l| l[0]);
    loops
}

/// Connected components (through shared edges).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Components {
    /// Component of each vertex, `0..count`, numbered by their smallest vertex id.
    pub vertex_component: VertexData<u32>,
    /// Number of components.
    pub count: usize,
}

impl Components {
    /// The vertices of each component, each list in increasing id order.
    pub fn vertex_lists(&self) -> Vec<Vec<VertexId>> {
        let mut lists = vec![Vec::new(); self.count];
        for (v, &c) in self.vertex_component.iter() {
            lists[c as usize].push(v);
        }
        lists
    }
}

/// Labels the classes of `0..n` that the pairs join, by union-find: each element's class,
/// `0..count`, numbered by their smallest element, and `count`. O(P α(n)).
///
/// # Panics
///
/// When a pair holds an element not below `n`.
pub fn union_labels(n: usize, pairs: impl IntoIterator<Item = (u32, u32)>) -> (Vec<u32>, usize) {
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            let p = parent[x as usize];
            parent[x as usize] = parent[p as usize];
            x = p;
        }
        x
    }
    for (a, b) in pairs {
        let ra = find(&mut parent, a);
        let rb = find(&mut parent, b);
        if ra != rb {
            // The lower root wins, so a class's root is its smallest element.
            let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
            parent[hi as usize] = lo;
        }
    }
    let mut label = vec![u32::MAX; n];
    let mut out = vec![0u32; n];
    let mut count = 0u32;
    for (v, slot) in out.iter_mut().enumerate() {
        let r = find(&mut parent, v as u32) as usize;
        if label[r] == u32::MAX {
            label[r] = count;
            count += 1;
        }
        *slot = label[r];
    }
    (out, count as usize)
}

/// Labels the connected components by union-find over the edges. O(E α(V)).
pub fn connected_components(mesh: &HalfedgeMesh) -> Components {
    let (comp, count) = union_labels(
        mesh.n_vertices(),
        mesh.edges().map(|e| {
            let [a, b] = mesh.edge_vertices(e);
            (a.0, b.0)
        }),
    );
    Components {
        vertex_component: VertexData::new(comp),
        count,
    }
}

/// Euler characteristic `V - E + F`.
pub fn euler_characteristic(mesh: &HalfedgeMesh) -> i64 {
    mesh.n_vertices() as i64 - mesh.n_edges() as i64 + mesh.n_faces() as i64
}

/// The genus summed over components: for each component, `(2 - chi - b) / 2` with `chi` its Euler
/// characteristic and `b` its number of boundary loops (all meshes here are orientable).
pub fn genus(mesh: &HalfedgeMesh) -> i64 {
    let comps = connected_components(mesh);
    let c = comps.count;
    let cv = comps.vertex_component.as_slice();
    let mut chi = vec![0i64; c];
    let mut loops = vec![0i64; c];
    for v in mesh.vertices() {
        chi[cv[v.idx()] as usize] += 1;
    }
    for e in mesh.edges() {
        chi[cv[mesh.edge_vertices(e)[0].idx()] as usize] -= 1;
    }
    for f in mesh.faces() {
        chi[cv[mesh.face_vertices(f)[0].idx()] as usize] += 1;
    }
    for l in boundary_loops(mesh) {
        loops[cv[l[0].idx()] as usize] += 1;
    }
    (0..c).map(|i| (2 - chi[i] - loops[i]) / 2).sum()
}
