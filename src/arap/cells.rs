//! Rest-pose data of the ARAP cells, computed once: cotangent weights, rest edges, the per-corner
//! right-hand-side vectors, and vertex-to-face adjacency.

use nalgebra::Matrix3;
use rayon::prelude::*;

use super::ArapEnergy;
use crate::linalg::SparseMatrix;
use crate::mesh::laplacian::half_cotan_at;
use crate::mesh::{FaceId, TriMesh, Vec3};

/// Precomputed rest-pose quantities.
pub(crate) struct Cells {
    pub energy: ArapEnergy,
    /// Corners of each face.
    pub faces: Vec<[u32; 3]>,
    /// Half cotangent of the angle at corner k of each face (weight of the edge opposite corner k).
    pub half_cot: Vec<[f64; 3]>,
    /// Rest edge opposite corner k: `p[k+1] - p[k+2]`.
    pub rest_edge: Vec<[Vec3; 3]>,
    /// Spokes-and-rims: `d[f][m] = sum over the two edges of f at corner m of c (p_m - p_other)`.
    pub corner_rhs: Vec<[Vec3; 3]>,
    /// Vertex -> (face, corner) adjacency in CSR form.
    pub vf_ptr: Vec<u32>,
    pub vf: Vec<(u32, u8)>,
    /// Spokes: the off-diagonal of the Laplacian (neighbour, weight w_ij) in CSR form.
    pub nb_ptr: Vec<usize>,
    pub nb: Vec<(u32, f64)>,
    /// Rest Dirichlet energy `D = sum_f sum_k c_k |e_k|^2`.
    pub rest_dirichlet: f64,
}

impl Cells {
    pub fn new(mesh: &TriMesh, laplacian: &SparseMatrix, energy: ArapEnergy) -> Self {
        let c = &mesh.connectivity;
        let p = mesh.positions.as_slice();
        let nf = c.n_faces();
        let mut faces = vec![[0u32; 3]; nf];
        faces
            .par_iter_mut()
            .enumerate()
            .for_each(|(f, t)| *t = c.face_vertices(FaceId::from_idx(f)).map(|v| v.0));
        let sr = energy == ArapEnergy::SpokesAndRims;
        let mut half_cot = vec![[0.0; 3]; nf];
        let mut rest_edge = vec![[Vec3::zeros(); 3]; nf];
        let mut corner_rhs = vec![[Vec3::zeros(); 3]; if sr { nf } else { 0 }];
        let fill = |((t, cot), edge): ((&[u32; 3], &mut [f64; 3]), &mut [Vec3; 3])| {
            let pt = |k: usize| p[t[k % 3] as usize];
            // Half-edge k runs corner k -> k+1, opposite corner k+2: the Laplacian's formula on the
            // same corners, so these weights equal its weights bit for bit.
            for k in 0..3 {
                cot[(k + 2) % 3] = half_cotan_at(pt(k), pt(k + 1), pt(k + 2));
            }
            *edge = [0, 1, 2].map(|k| pt(k + 1) - pt(k + 2));
        };
        faces
            .par_iter()
            .zip(half_cot.par_iter_mut())
            .zip(rest_edge.par_iter_mut())
            .for_each(fill);
        if sr {
            corner_rhs
                .par_iter_mut()
                .zip(half_cot.par_iter().zip(rest_edge.par_iter()))
                .for_each(|(rhs, (cot, edge))| {
                    *rhs = [0, 1, 2].map(|m| {
                        cot[(m + 2) % 3] * edge[(m + 2) % 3] - cot[(m + 1) % 3] * edge[(m + 1) % 3]
                    });
                });
        }
        let rest_dirichlet = half_cot
            .iter()
            .zip(&rest_edge)
            .map(|(c, e)| (0..3).map(|k| c[k] * e[k].norm_squared()).sum::<f64>())
            .sum();

        let n = c.n_vertices();
        let mut vf_ptr = vec![0u32; n + 1];
        for t in &faces {
            for &v in t {
                vf_ptr[v as usize + 1] += 1;
            }
        }
        for i in 0..n {
            vf_ptr[i + 1] += vf_ptr[i];
        }
        let mut fill = vf_ptr.clone();
        let mut vf = vec![(0u32, 0u8); 3 * nf];
        for (f, t) in faces.iter().enumerate() {
            for (k, &v) in t.iter().enumerate() {
                vf[fill[v as usize] as usize] = (f as u32, k as u8);
                fill[v as usize] += 1;
            }
        }

        let (nb_ptr, nb) = match energy {
            ArapEnergy::Spokes => {
                let (sym, val) = laplacian.parts();
                let (cp, ri) = (sym.col_ptr(), sym.row_idx());
                let mut ptr = Vec::with_capacity(n + 1);
                let mut nb = Vec::with_capacity(val.len() - n);
                ptr.push(0);
                for j in 0..n {
                    for k in cp[j]..cp[j + 1] {
                        if ri[k] != j {
                            nb.push((ri[k] as u32, val[k]));
                        }
                    }
                    ptr.push(nb.len());
                }
                (ptr, nb)
            }
            ArapEnergy::SpokesAndRims => (Vec::new(), Vec::new()),
        };
        Self {
            energy,
            faces,
            half_cot,
            rest_edge,
            corner_rhs,
            vf_ptr,
            vf,
            nb_ptr,
            nb,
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

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        self.faces.capacity() * 12
            + self.half_cot.capacity() * 24
            + self.rest_edge.capacity() * 72
            + self.corner_rhs.capacity() * 72
            + self.vf_ptr.capacity() * 4
            + self.vf.capacity() * std::mem::size_of::<(u32, u8)>()
            + self.nb_ptr.capacity() * 8
            + self.nb.capacity() * 16
    }
}

/// Outer product `a b^T`.
#[inline(always)]
pub(crate) fn outer(a: &Vec3, b: &Vec3) -> Matrix3<f64> {
    a * b.transpose()
}
