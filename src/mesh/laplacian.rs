//! The cotangent Laplacian, in libigl's convention.
//!
//! **Convention** (libigl `cotmatrix`): `L[i][j] = 1/2 (cot a_ij + cot b_ij)` for every edge `ij`, where
//! `a_ij`, `b_ij` are the angles opposite the edge (one on a boundary edge), and `L[i][i] = -sum_j
//! L[i][j]`. `L` is symmetric and negative semidefinite, `L * 1 = 0`, and it is scale-invariant.
//! Cotangents are computed as `u . v / |u x v|`, without clamping: obtuse angles give negative weights,
//! as in libigl.

use rayon::prelude::*;

use super::halfedge::HalfedgeMesh;
use super::ids::{HalfedgeId, VertexId};
use super::TriMesh;
use crate::linalg::{from_csc_parts, SparseMatrix};
use crate::math::Vec3;

/// Half the cotangent of the angle opposite half-edge `h` in its face, or 0 for a boundary half-edge.
#[inline(always)]
pub fn halfedge_half_cotan(c: &HalfedgeMesh, positions: &[Vec3], h: HalfedgeId) -> f64 {
    if c.is_boundary_halfedge(h) {
        return 0.0;
    }
    half_cotan_at(
        positions[c.tail(h).idx()],
        positions[c.head(h).idx()],
        positions[c.head(c.next(h)).idx()],
    )
}

/// Half the cotangent of the angle at corner `o` of the triangle `(a, b, o)`: `u . v / (2 |u x v|)`
/// with `u = a - o`, `v = b - o` (the one formula of every cotangent weight in the library).
#[inline(always)]
///
/// The cotangent is scale-invariant: where the products of very large or very small coordinates
/// would overflow or underflow, it is computed on a power-of-two rescaling of `u`, `v` (exact), so
/// it stays finite on any non-degenerate triangle.
pub fn half_cotan_at(a: Vec3, b: Vec3, o: Vec3) -> f64 {
    let u = a - o;
    let v = b - o;
    match super::geometry::rescaled_pair(u, v) {
        None => 0.5 * u.dot(&v) / u.cross(&v).norm(),
        Some((u, v, _)) => 0.5 * u.dot(&v) / u.cross(&v).norm(),
    }
}

/// The cotangent weight `1/2 (cot a + cot b)` of the edge of `h`.
#[inline(always)]
pub fn halfedge_cotan_weight(c: &HalfedgeMesh, positions: &[Vec3], h: HalfedgeId) -> f64 {
    halfedge_half_cotan(c, positions, h) + halfedge_half_cotan(c, positions, h.twin())
}

/// Vertices per parallel task when assembling.
const BLOCK: usize = 2048;

/// The `V x V` cotangent Laplacian of `mesh` (see the module docs for the convention).
///
/// Assembled column by column in parallel, directly in CSC form with sorted row indices and the
/// diagonal stored: `nnz = V + 2E`. O(V + E) time.
pub fn cotan_laplacian(mesh: &TriMesh) -> SparseMatrix {
    let c = &mesh.connectivity;
    let positions = mesh.positions.as_slice();
    let n = c.n_vertices();
    let mut col_ptr = Vec::with_capacity(n + 1);
    col_ptr.push(0usize);
    let mut degrees = vec![0usize; n];
    degrees
        .par_iter_mut()
        .enumerate()
        .for_each(|(v, d)| *d = c.degree(VertexId::from_idx(v)) + 1);
    for d in &degrees {
        col_ptr.push(col_ptr.last().copied().unwrap_or(0) + d);
    }
    let nnz = col_ptr[n];
    let mut rows = vec![0usize; nnz];
    let mut vals = vec![0.0f64; nnz];

    // Split the outputs into per-block slices, then fill the blocks in parallel.
    let mut tasks = Vec::with_capacity(n.div_ceil(BLOCK));
    let (mut rest_r, mut rest_v) = (&mut rows[..], &mut vals[..]);
    for start in (0..n).step_by(BLOCK) {
        let end = (start + BLOCK).min(n);
        let len = col_ptr[end] - col_ptr[start];
        let (r, rr) = rest_r.split_at_mut(len);
        let (v, rv) = rest_v.split_at_mut(len);
        rest_r = rr;
        rest_v = rv;
        tasks.push((start, end, r, v));
    }
    tasks.into_par_iter().for_each(|(start, end, r, v)| {
        let mut entries: Vec<(usize, f64)> = Vec::with_capacity(32);
        let mut offset = 0;
        for vi in start..end {
            let vid = VertexId::from_idx(vi);
            entries.clear();
            let mut diag = 0.0;
            for h in c.outgoing(vid) {
                let w = halfedge_cotan_weight(c, positions, h);
                diag -= w;
                entries.push((c.head(h).idx(), w));
            }
            entries.push((vi, diag));
            entries.sort_unstable_by_key(|e| e.0);
            for (k, &(row, val)) in entries.iter().enumerate() {
                r[offset + k] = row;
                v[offset + k] = val;
            }
            offset += entries.len();
        }
    });
    from_csc_parts(n, n, col_ptr, rows, vals)
}
