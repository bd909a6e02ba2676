//! Skin-weight transfer from a body to a garment fitted on it.

use rayon::prelude::*;

use super::error::AnimError;
use super::weights::SkinWeights;
use crate::mesh::halfedge_cotan_weight;
use crate::mesh::{SurfacePoint, TriMesh, VertexId};

/// Edge weights of the smoothing operator.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SmoothingWeights {
    /// Cotangent weights of the garment (libigl's `1/2 (cot a + cot b)`), negative ones clamped to
    /// 0 so that every step stays a convex average.
    #[default]
    Cotan,
    /// Every neighbour counts the same.
    Uniform,
}

/// Options of [`transfer_weights`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TransferOptions {
    /// Explicit smoothing steps (0: pure barycentric interpolation).
    pub smoothing_iterations: usize,
    /// Step size `lambda` in `[0, 1]`: each step replaces a vertex's weights by
    /// `(1 - lambda) w_i + lambda * sum_j c_ij w_j / sum_j c_ij` over its one ring.
    pub smoothing_strength: f64,
    /// Edge weights `c_ij` of the smoothing.
    pub smoothing_weights: SmoothingWeights,
    /// Influences kept per vertex (the largest ones), at least 1.
    pub top_k: usize,
}

impl Default for TransferOptions {
    fn default() -> Self {
        Self {
            smoothing_iterations: 3,
            smoothing_strength: 0.5,
            smoothing_weights: SmoothingWeights::Cotan,
            top_k: 4,
        }
    }
}

/// Transfers `body_weights` to `garment`, whose vertex `i` sits on the body at `map[i]`.
///
/// 1. Barycentric interpolation of the body's weights at each garment vertex's body point.
/// 2. `smoothing_iterations` explicit steps of Laplacian smoothing on the garment (see
///    [`TransferOptions::smoothing_strength`]); the graph Laplacian is the garment's own, so weights
///    blur along the cloth, not across gaps. Explicit steps with `lambda <= 1` and non-negative
///    edge weights are convex averages: they never create negative weights or overshoot.
/// 3. Clamping to `>= 0`, keeping the `top_k` largest influences, renormalising to sum 1.
///
/// O((V_g + E_g) * bones_used * iterations).
///
/// # Errors
///
/// [`AnimError::LengthMismatch`] unless `map` has one entry per garment vertex and `body_weights`
/// one per body vertex, [`AnimError::InvalidOption`] for a `smoothing_strength` outside `[0, 1]`
/// or a `top_k` of 0, [`AnimError::IndexOutOfRange`] for a map face that is not a body face,
/// [`AnimError::BadValue`] for a non-finite barycentric coordinate, and
/// [`AnimError::UnweightedVertex`] for a garment vertex left with no positive weight.
pub fn transfer_weights(
    body: &TriMesh,
    body_weights: &SkinWeights,
    garment: &TriMesh,
    map: &[SurfacePoint],
    options: &TransferOptions,
) -> Result<SkinWeights, AnimError> {
    let n = garment.n_vertices();
    if map.len() != n {
        return Err(AnimError::LengthMismatch {
            what: "garment-to-body map",
            expected: n,
            got: map.len(),
        });
    }
    if body_weights.n_vertices() != body.n_vertices() {
        return Err(AnimError::LengthMismatch {
            what: "body skin weights (vertices)",
            expected: body.n_vertices(),
            got: body_weights.n_vertices(),
        });
    }
    let lambda = options.smoothing_strength;
    if !(0.0..=1.0).contains(&lambda) {
        return Err(AnimError::InvalidOption(format!(
            "smoothing_strength must be in [0, 1], got {lambda}"
        )));
    }
    if options.top_k == 0 {
        return Err(AnimError::InvalidOption("top_k must be at least 1".into()));
    }
    for (i, sp) in map.iter().enumerate() {
        if sp.face.idx() >= body.n_faces() {
            return Err(AnimError::IndexOutOfRange {
                what: "body face",
                index: sp.face.idx(),
                count: body.n_faces(),
            });
        }
        if let Some(&value) = sp.bary.iter().find(|x| !x.is_finite()) {
            return Err(AnimError::BadValue {
                context: format!("barycentric coordinate of garment vertex {i}"),
                value,
            });
        }
    }
    // Dense columns over the bones that occur at all.
    let n_bones = body_weights.n_bones();
    let mut column = vec![usize::MAX; n_bones];
    let mut bones_used = Vec::new();
    for sp in map {
        for v in body.connectivity.face_vertices(sp.face) {
            for (b, _) in body_weights.influences(v.idx()) {
                if column[b] == usize::MAX {
                    column[b] = bones_used.len();
                    bones_used.push(b);
                }
            }
        }
    }
    let m = bones_used.len();
    let mut w = vec![0.0f64; n * m];
    w.par_chunks_mut(m.max(1)).zip(map).for_each(|(row, sp)| {
        let corners = body.connectivity.face_vertices(sp.face);
        for (c, v) in corners.iter().enumerate() {
            for (b, x) in body_weights.influences(v.idx()) {
                row[column[b]] += sp.bary[c] * x;
            }
        }
    });
    if options.smoothing_iterations > 0 && lambda > 0.0 {
        let c = &garment.connectivity;
        let positions = garment.positions.as_slice();
        let rings: Vec<Vec<(usize, f64)>> = (0..n)
            .into_par_iter()
            .map(|v| {
                c.outgoing(VertexId::from_idx(v))
                    .map(|h| {
                        let cw = match options.smoothing_weights {
                            SmoothingWeights::Cotan => {
                                halfedge_cotan_weight(c, positions, h).max(0.0)
                            }
                            SmoothingWeights::Uniform => 1.0,
                        };
                        (c.head(h).idx(), cw)
                    })
                    .collect()
            })
            .collect();
        let mut next = vec![0.0f64; n * m];
        for _ in 0..options.smoothing_iterations {
            next.par_chunks_mut(m.max(1))
                .enumerate()
                .for_each(|(v, out)| {
                    let own = &w[v * m..(v + 1) * m];
                    let total: f64 = rings[v].iter().map(|&(_, cw)| cw).sum();
                    if total.is_nan() || total <= 0.0 {
                        out.copy_from_slice(own);
                        return;
                    }
                    for (o, &x) in out.iter_mut().zip(own) {
                        *o = (1.0 - lambda) * x;
                    }
                    for &(u, cw) in &rings[v] {
                        let f = lambda * cw / total;
                        for (o, &x) in out.iter_mut().zip(&w[u * m..(u + 1) * m]) {
                            *o += f * x;
                        }
                    }
                });
            std::mem::swap(&mut w, &mut next);
        }
    }
    let lists: Vec<Vec<(usize, f64)>> = (0..n)
        .into_par_iter()
        .map(|v| {
            let mut row: Vec<(usize, f64)> = w[v * m..(v + 1) * m]
                .iter()
                .enumerate()
                .filter(|&(_, &x)| x > 0.0)
                .map(|(k, &x)| (bones_used[k], x))
                .collect();
            row.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            row.truncate(options.top_k);
            row
        })
        .collect();
    SkinWeights::from_lists(lists, n_bones)
}
