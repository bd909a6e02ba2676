//! The global matrix of projective dynamics for one cloth and one substep length: assembled once
//! over the free vertices (pinned ones are eliminated: their positions enter the right-hand side),
//! factored once, and changed on its diagonal only as contacts come and go.

use faer::sparse::{SparseColMat, Triplet};

use super::elements::{Hinge, Link, Strain};
use super::SimError;
use crate::linalg::cholesky::Cholesky;
use crate::linalg::SparseMatrix;

/// Where a garment vertex sits in the unknowns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Slot {
    /// Unknown `i` of the global solve.
    Free(u32),
    /// Pinned vertex `j` (its position is prescribed).
    Pinned(u32),
}

/// The factored global matrix and what changes it.
pub(crate) struct System {
    /// Lower triangle over the free vertices, holding the current contacts.
    pub lower: SparseMatrix,
    /// The values without contacts.
    base: Vec<f64>,
    /// Index of each free unknown's diagonal in the values.
    diag_at: Vec<usize>,
    /// `(free unknown, pinned vertex, A entry)`: the coupling moved to the right-hand side.
    pub coupling: Vec<(u32, u32, f64)>,
    /// The factor of `lower`.
    pub factor: Cholesky,
    /// The contact weight on each free unknown's diagonal.
    pub contact: Vec<f64>,
    /// Refactorizations after the first (a contact released).
    pub refactors: usize,
}

/// Everything that adds to the matrix: the inertia diagonal and the elements.
pub(crate) struct Terms<'a> {
    /// `m_i / h²` per vertex.
    pub inertia: &'a [f64],
    /// Strain elements, and the factor on their weight (1 + damping / h).
    pub strains: &'a [Strain],
    pub strain_scale: f64,
    pub hinges: &'a [Hinge],
    pub links: &'a [Link],
}

impl System {
    /// Assembles and factors the matrix of `terms` over the free vertices of `slot`.
    ///
    /// # Errors
    /// [`SimError::Factor`] when the matrix cannot be factored (no free vertex is also refused
    /// there).
    pub fn new(slot: &[Slot], n_free: usize, terms: &Terms<'_>) -> Result<Self, SimError> {
        let mut entries: Vec<(u32, u32, f64)> = Vec::new();
        for (i, &m) in terms.inertia.iter().enumerate() {
            entries.push((i as u32, i as u32, m));
        }
        for e in terms.strains {
            let w = e.weight * terms.strain_scale;
            push_block(&mut entries, &e.v, |a, b| {
                w * (e.coef[a][0] * e.coef[b][0] + e.coef[a][1] * e.coef[b][1])
            });
        }
        for h in terms.hinges {
            push_block(&mut entries, &h.v, |a, b| h.weight * h.k[a] * h.k[b]);
        }
        for l in terms.links {
            let w = l.weight;
            push_block(
                &mut entries,
                &[l.a, l.b],
                |a, b| if a == b { w } else { -w },
            );
        }
        let mut free_entries: Vec<Triplet<usize, usize, f64>> = Vec::with_capacity(entries.len());
        let mut coupling: Vec<(u32, u32, f64)> = Vec::new();
        for (i, j, w) in entries {
            match (slot[i as usize], slot[j as usize]) {
                (Slot::Free(a), Slot::Free(b)) => {
                    let (r, c) = (a.max(b) as usize, a.min(b) as usize);
                    free_entries.push(Triplet::new(r, c, w));
                }
                (Slot::Free(a), Slot::Pinned(p)) | (Slot::Pinned(p), Slot::Free(a)) => {
                    coupling.push((a, p, w));
                }
                (Slot::Pinned(_), Slot::Pinned(_)) => {}
            }
        }
        coupling.sort_by_key(|&(a, p, _)| (a, p));
        coupling.dedup_by(|later, first| {
            if (later.0, later.1) == (first.0, first.1) {
                first.2 += later.2;
                true
            } else {
                false
            }
        });
        // Duplicates are summed by faer.
        let lower = SparseColMat::try_new_from_triplets(n_free, n_free, &free_entries)
            .map_err(|e| SimError::InvalidOption(format!("system matrix: {e:?}")))?;
        let (sym, _) = lower.parts();
        let (cp, ri) = (sym.col_ptr(), sym.row_idx());
        let diag_at: Vec<usize> = (0..n_free)
            .map(|j| {
                // Every free unknown has its inertia on the diagonal, and rows are sorted.
                let range = cp[j]..cp[j + 1];
                range.start + ri[range].partition_point(|&r| r < j)
            })
            .collect();
        let factor = Cholesky::new(&lower, 3)?;
        Ok(Self {
            base: lower.val().to_vec(),
            lower,
            diag_at,
            coupling,
            factor,
            contact: vec![0.0; n_free],
            refactors: 0,
        })
    }

    /// Sets the contact weights to `weights` (per free unknown): rank-one updates of the factor
    /// where weights only grow, one refactorization when one shrinks.
    ///
    /// # Errors
    /// [`SimError::Factor`] when a refactorization fails.
    pub fn set_contacts(&mut self, weights: &[f64]) -> Result<(), SimError> {
        let shrinks = weights.iter().zip(&self.contact).any(|(w, c)| w < c);
        if shrinks {
            let val = self.lower.val_mut();
            val.copy_from_slice(&self.base);
            for (&at, &w) in self.diag_at.iter().zip(weights) {
                val[at] += w;
            }
            self.contact.copy_from_slice(weights);
            self.factor.refactor(&self.lower)?;
            self.refactors += 1;
            return Ok(());
        }
        let changes: Vec<(usize, f64)> = weights
            .iter()
            .zip(&self.contact)
            .enumerate()
            .filter(|(_, (w, c))| w > c)
            .map(|(i, (w, c))| (i, w - c))
            .collect();
        if changes.is_empty() {
            return Ok(());
        }
        let val = self.lower.val_mut();
        for &(i, d) in &changes {
            val[self.diag_at[i]] += d;
        }
        self.contact.copy_from_slice(weights);
        self.factor
            .add_to_diagonal(&self.lower, changes.iter().copied())?;
        Ok(())
    }
}

/// Appends the lower-triangle entries `(max, min, w(a, b))` of the block of vertices `vs`
/// (`b <= a`; zero weights skipped).
fn push_block(entries: &mut Vec<(u32, u32, f64)>, vs: &[u32], w: impl Fn(usize, usize) -> f64) {
    for a in 0..vs.len() {
        for b in 0..=a {
            let value = w(a, b);
            if value != 0.0 {
                entries.push((vs[a].max(vs[b]), vs[a].min(vs[b]), value));
            }
        }
    }
}
