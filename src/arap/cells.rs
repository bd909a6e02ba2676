//! Rest-pose data of the ARAP cells, computed once, in a per-vertex form shared by both energies.
//!
//! Both energies are sums over cells `i` of weighted squared differences `|e' - R_i e|^2` of
//! deformed and rotated rest edges, so everything an iteration needs is linear in the deformed
//! edges `x_j - x_i` of the one-ring and in the neighbours' rotations:
//!
//! - covariance `S_i = sum_j k_ij (x_j - x_i)^T`,
//! - Dirichlet energy `D(x) = sum_i sum_j w_ij |x_j - x_i|^2` with `w_ij = L_ij / 2`,
//! - global right-hand side `b_i = R_i g_ii + sum_j R_j g_ij`,
//!
//! `j` running over the one-ring of `i`. For spokes (Sorkine & Alexa 2007),
//! `k_ij = L_ij (p_j - p_i)` and `g_ij = L_ij (p_i - p_j) / 2`. For spokes-and-rims (libigl's
//! default), a face `f` counts in the cells of its three corners with `d_fm = c_{m+2} e_{m+2} -
//! c_{m+1} e_{m+1}` (`c_k` the half cotangent at corner `k`, `e_k` the rest edge opposite it):
//! `k_ij = sum_{f ∋ i,j} d_{f,j}`, `g_ij = sum_{f ∋ i,j} d_{f,i} / 3`. `g_ii` sums the `g_ij`'s terms
//! over the cell. One pass over a vertex's ring gives its covariance (no per-face intermediate),
//! and the differences keep the round-off relative to the edges, not to the coordinates.

use rayon::prelude::*;

use super::ArapEnergy;
use crate::linalg::SparseMatrix;
use crate::math::Vec3;
use crate::mesh::half_cotan_at;
use crate::mesh::{TriMesh, VertexId};

/// Vertices per parallel task when building the rings.
const BLOCK: usize = 2048;

/// The coefficients of one ring entry `(i, j)` used by the local step.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CovarianceTerm {
    /// `k_ij`.
    pub k: Vec3,
    /// `w_ij`, the Dirichlet weight.
    pub w: f64,
}

/// Precomputed rest-pose quantities (see the module docs).
pub(crate) struct Cells {
    pub energy: ArapEnergy,
    /// Ring of vertex `i`: entries `ptr[i]..ptr[i + 1]` (neighbours ascending).
    pub ptr: Vec<usize>,
    /// Neighbour `j` of each entry.
    pub nb: Vec<u32>,
    /// `k_ij`, `w_ij` of each entry.
    pub cov: Vec<CovarianceTerm>,
    /// `g_ij` of each entry.
    pub rhs: Vec<Vec3>,
    /// `g_ii` of each vertex.
    pub rhs_self: Vec<Vec3>,
    /// Rest Dirichlet energy of each cell: the sum over its weighted edges of `w |e|^2` (for the
    /// as-similar-as-possible scales).
    pub rest_cell: Vec<f64>,
    /// Rest Dirichlet energy `D(p)`.
    pub rest_dirichlet: f64,
}

/// The spokes-and-rims rest terms of the triangle with corners `t`: `d_fm` of each corner (see the
/// module docs) and `sum_k c_k |e_k|^2`, the face's rest Dirichlet energy. O(1).
#[inline]
fn face_terms(p: &[Vec3], t: [u32; 3]) -> ([Vec3; 3], f64) {
    let pt = |k: usize| p[t[k % 3] as usize];
    // Half-edge k runs corner k -> k+1, opposite corner k+2: the Laplacian's formula on the same
    // corners, so these weights equal its weights bit for bit.
    let mut cot = [0.0; 3];
    for k in 0..3 {
        cot[(k + 2) % 3] = half_cotan_at(pt(k), pt(k + 1), pt(k + 2));
    }
    let edge = [0, 1, 2].map(|k| pt(k + 1) - pt(k + 2));
    let d = [0, 1, 2]
        .map(|m| cot[(m + 2) % 3] * edge[(m + 2) % 3] - cot[(m + 1) % 3] * edge[(m + 1) % 3]);
    (d, (0..3).map(|k| cot[k] * edge[k].norm_squared()).sum())
}

impl Cells {
    /// From the rest mesh and its cotangent Laplacian (`+1/2 (cot a + cot b)` off the diagonal,
    /// sorted columns). O(V + F), parallel over vertices.
    pub fn new(mesh: &TriMesh, laplacian: &SparseMatrix, energy: ArapEnergy) -> Self {
        let p = mesh.positions.as_slice();
        let n = mesh.n_vertices();
        let (sym, val) = laplacian.parts();
        let (cp, ri) = (sym.col_ptr(), sym.row_idx());
        // The ring is the Laplacian's pattern less the diagonal.
        let ptr: Vec<usize> = (0..=n).map(|i| cp[i] - i).collect();
        let len = ptr[n];
        let mut nb = vec![0u32; len];
        let mut cov = vec![
            CovarianceTerm {
                k: Vec3::zeros(),
                w: 0.0
            };
            len
        ];
        let mut rhs = vec![Vec3::zeros(); len];
        let mut rhs_self = vec![Vec3::zeros(); n];
        let mut rest_cell = vec![0.0; n];
        let c = &mesh.connectivity;

        // Per-block slices of the outputs, filled in parallel.
        let mut tasks = Vec::with_capacity(n.div_ceil(BLOCK));
        let (mut nb_rest, mut cov_rest, mut rhs_rest) = (&mut nb[..], &mut cov[..], &mut rhs[..]);
        let (mut self_rest, mut cell_rest) = (&mut rhs_self[..], &mut rest_cell[..]);
        for start in (0..n).step_by(BLOCK) {
            let end = (start + BLOCK).min(n);
            let m = ptr[end] - ptr[start];
            let (a, ar) = nb_rest.split_at_mut(m);
            let (b, br) = cov_rest.split_at_mut(m);
            let (c, cr) = rhs_rest.split_at_mut(m);
            let (d, dr) = self_rest.split_at_mut(end - start);
            let (e, er) = cell_rest.split_at_mut(end - start);
            (nb_rest, cov_rest, rhs_rest, self_rest, cell_rest) = (ar, br, cr, dr, er);
            tasks.push((start, end, a, b, c, d, e));
        }
        tasks
            .into_par_iter()
            .for_each(|(start, end, nb, cov, rhs, rhs_self, rest_cell)| {
                let base = ptr[start];
                for i in start..end {
                    let (lo, hi) = (ptr[i] - base, ptr[i + 1] - base);
                    let mut e = lo;
                    for q in cp[i]..cp[i + 1] {
                        let j = ri[q];
                        if j == i {
                            continue;
                        }
                        nb[e] = j as u32;
                        cov[e].w = 0.5 * val[q];
                        if energy == ArapEnergy::Spokes {
                            let edge = p[i] - p[j];
                            cov[e].k = -val[q] * edge;
                            rhs[e] = (0.5 * val[q]) * edge;
                            rhs_self[i - start] += rhs[e];
                            rest_cell[i - start] += val[q] * edge.norm_squared();
                        }
                        e += 1;
                    }
                    if energy != ArapEnergy::SpokesAndRims {
                        continue;
                    }
                    // Each face around i, its terms computed here (once per corner: no per-face
                    // arrays to allocate).
                    let ring = &nb[lo..hi];
                    for f in c.vertex_faces(VertexId::from_idx(i)) {
                        let t = c.face_vertices(f).map(|v| v.0);
                        let Some(m) = t.iter().position(|&v| v as usize == i) else {
                            continue;
                        };
                        let (d, dirichlet) = face_terms(p, t);
                        let g = d[m] / 3.0;
                        rhs_self[i - start] += g;
                        rest_cell[i - start] += dirichlet;
                        for o in [(m + 1) % 3, (m + 2) % 3] {
                            // The other corners of a face around i are in its ring (the
                            // Laplacian's pattern is the mesh adjacency).
                            if let Ok(pos) = ring.binary_search(&t[o]) {
                                cov[lo + pos].k += d[o];
                                rhs[lo + pos] += g;
                            }
                        }
                    }
                }
            });
        // Each face (spokes-and-rims) or edge (spokes) counts in kappa cells.
        let rest_dirichlet = rest_cell.iter().sum::<f64>() / Self::kappa_of(energy);
        Self {
            energy,
            ptr,
            nb,
            cov,
            rhs,
            rhs_self,
            rest_cell,
            rest_dirichlet,
        }
    }

    /// Energy multiplier relative to the Dirichlet form `x^T (-L) x`: 3 for spokes-and-rims (each
    /// face edge counts in the three cells of its face), 2 for spokes (each edge in two cells).
    pub fn kappa(&self) -> f64 {
        Self::kappa_of(self.energy)
    }

    /// [`Cells::kappa`] for an energy kind.
    pub fn kappa_of(energy: ArapEnergy) -> f64 {
        match energy {
            ArapEnergy::SpokesAndRims => 3.0,
            ArapEnergy::Spokes => 2.0,
        }
    }

    /// The covariance `S_i` of cell `i` at `positions` and the cell's share of the Dirichlet
    /// energy, `sum_j w_ij |x_j - x_i|^2`. O(degree).
    #[inline]
    pub fn covariance(&self, positions: &[Vec3], i: usize) -> (nalgebra::Matrix3<f64>, f64) {
        let xi = positions[i];
        let mut s = nalgebra::Matrix3::zeros();
        let mut d = 0.0;
        let range = self.ptr[i]..self.ptr[i + 1];
        for (&j, t) in self.nb[range.clone()].iter().zip(&self.cov[range]) {
            let dx = positions[j as usize] - xi;
            s.ger(1.0, &t.k, &dx, 1.0);
            d += t.w * dx.norm_squared();
        }
        (s, d)
    }

    /// The rotation part of the global right-hand side at vertex `i`, `b_i = sum_j R_j g_ij`
    /// (the cell itself included), with each rotation scaled by its cell's scale. O(degree).
    #[inline]
    pub fn rotated_rhs(
        &self,
        rotations: &[nalgebra::Matrix3<f64>],
        scales: &[f64],
        i: usize,
    ) -> Vec3 {
        let mut b = rotations[i] * (self.rhs_self[i] * scales[i]);
        let range = self.ptr[i]..self.ptr[i + 1];
        for (&j, g) in self.nb[range.clone()].iter().zip(&self.rhs[range]) {
            let j = j as usize;
            b += rotations[j] * (g * scales[j]);
        }
        b
    }

    /// `((-L) x)_i = sum_j 2 w_ij (x_i - x_j)`. O(degree).
    #[inline]
    pub fn dirichlet_gradient(&self, positions: &[Vec3], i: usize) -> Vec3 {
        let xi = positions[i];
        let range = self.ptr[i]..self.ptr[i + 1];
        let mut g = Vec3::zeros();
        for (&j, t) in self.nb[range.clone()].iter().zip(&self.cov[range]) {
            g += (2.0 * t.w) * (xi - positions[j as usize]);
        }
        g
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        self.ptr.capacity() * 8
            + self.nb.capacity() * 4
            + self.cov.capacity() * std::mem::size_of::<CovarianceTerm>()
            + (self.rhs.capacity() + self.rhs_self.capacity()) * 24
            + self.rest_cell.capacity() * 8
    }
}
