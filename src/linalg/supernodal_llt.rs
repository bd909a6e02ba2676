//! The numeric supernodal Cholesky factorization `P A P^T = L L^T` on faer's symbolic structure
//! and value layout, left-looking, on two threads.
//!
//! Supernode `s` is computed from `A`'s entries in its columns minus the updates of its
//! descendants `d` (each `L_d[rows >= s, :] L_d[rows in s, :]^T`, gathered into `s`'s block by
//! relative row indices), then its diagonal block is factored and its off-diagonal block solved.
//! A supernode's descendants are all in its own subtree, so the two halves of the tree's
//! [`Split`] are factored side by side and the spine after both, its widest supernodes with both
//! threads in their dense kernels. Everything that depends only on the pattern (where each entry
//! of `A` goes, which descendants update which supernode, the split) is computed once, with the
//! symbolic analysis; a numeric factorization allocates nothing.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::{
    cholesky_in_place, cholesky_in_place_scratch, LltRegularization,
};
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::sparse::SymbolicSparseColMatRef;
use faer::{Accum, MatMut, MatRef, Par};

use super::supernodes::{split, Layout, Split, Supernode, Windows};
use super::CholeskyError;

/// Factorizations with fewer multiply-adds than this (estimated) run on one thread.
const PARALLEL_MIN_FLOPS: usize = 50_000_000;
/// Update products with at least this many multiply-adds use faer's matrix product; smaller
/// ones are summed column by column.
const GEMM_MIN: usize = 2048;
/// Spine supernodes with at least this many columns use two threads in their dense kernels.
const WIDE_SUPERNODE: usize = 128;

/// Lists of items per supernode, compressed: supernode `s`'s are `items[ptr[s]..ptr[s + 1]]`,
/// as `(ptr, items)`.
type PerSupernode<T> = (Vec<usize>, Vec<T>);

/// An update of a supernode by its descendant `d`: `d`'s off-diagonal rows from position `p`
/// on are at or below the supernode's first column.
#[derive(Clone, Copy, Debug)]
struct Update {
    d: u32,
    p: u32,
}

/// The pattern-only part of the factorization.
#[derive(Debug)]
struct Plan {
    /// Updates of supernode `s`: `updates[update_ptr[s]..update_ptr[s + 1]]`, by ascending `d`.
    update_ptr: Vec<usize>,
    updates: Vec<Update>,
    /// `A`'s lower-triangle values in supernode `s`'s block:
    /// `entries[entry_ptr[s]..entry_ptr[s + 1]]` as (index in `A`'s values, offset in the block).
    entry_ptr: Vec<usize>,
    entries: Vec<(u32, u32)>,
    /// Number of stored values of `A` and of the factor.
    a_len: usize,
    l_len: usize,
}

/// Per-thread scratch (the second thread's is empty when the factorization is not split).
struct Scratch {
    /// Row of the current supernode's block holding each of its off-diagonal rows.
    local: Vec<u32>,
    /// An update product (column-major).
    product: Vec<f64>,
    stack: MemBuffer,
    stack_bytes: usize,
}

/// A numeric supernodal factorization, ready to run (see the module docs).
pub(crate) struct SupernodalLlt {
    plan: Plan,
    split: Option<Split>,
    scratch: [Scratch; 2],
}

impl SupernodalLlt {
    /// The plan for factoring matrices with the lower-triangle pattern `a` (sorted CSC, in the
    /// original numbering) permuted by `inv` (`inv[i]` the position of unknown `i`; `None` for
    /// the identity) into the supernodal structure `layout` of dimension `n`.
    /// O(nnz(A) log + supernodal pattern).
    ///
    /// # Errors
    ///
    /// [`CholeskyError::Symbolic`] when `a` or a supernode block has more entries than 32-bit
    /// offsets can address, [`CholeskyError::Pattern`] if an entry of `a` has no place in the
    /// factor.
    pub fn new(
        layout: &Layout,
        a: SymbolicSparseColMatRef<'_, usize>,
        inv: Option<&[usize]>,
    ) -> Result<Self, CholeskyError> {
        let n = a.nrows();
        let sns = &layout.supernodes;
        let widest_block = sns.iter().map(Supernode::len).max().unwrap_or(0);
        let a_len = a.compute_nnz();
        if a_len.max(widest_block) > u32::MAX as usize {
            return Err(CholeskyError::Symbolic(
                "too many entries for 32-bit offsets".into(),
            ));
        }
        let of_col = layout.supernode_of_column(n);
        let (placed, ((update_ptr, updates), flops, widest_product)) = rayon::join(
            || placed_entries(layout, &of_col, a, inv),
            || descendant_updates(layout, &of_col),
        );
        let (entry_ptr, entries) = placed?;
        let split = split(layout, n, flops, PARALLEL_MIN_FLOPS);
        let widest_ncols = sns.iter().map(|s| s.ncols).max().unwrap_or(0);
        let stack_req =
            cholesky_in_place_scratch::<f64>(widest_ncols, Par::Seq, Default::default()).or(
                cholesky_in_place_scratch::<f64>(widest_ncols, Par::rayon(2), Default::default()),
            );
        let scratch = |used: bool| {
            let (n, widest_product) = if used { (n, widest_product) } else { (0, 0) };
            let stack_req = if used { stack_req } else { StackReq::EMPTY };
            Scratch {
                local: vec![0; n],
                product: vec![0.0; widest_product],
                stack: MemBuffer::new(stack_req),
                stack_bytes: stack_req.unaligned_bytes_required(),
            }
        };
        Ok(Self {
            plan: Plan {
                update_ptr,
                updates,
                entry_ptr,
                entries,
                a_len,
                l_len: sns.iter().map(Supernode::len).sum(),
            },
            scratch: [scratch(true), scratch(split.is_some())],
            split,
        })
    }

    /// Whether the factorization is split over two threads.
    #[cfg(test)]
    pub fn is_split(&self) -> bool {
        self.split.is_some()
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        let p = &self.plan;
        (p.update_ptr.capacity() + p.entry_ptr.capacity()) * 8
            + (p.updates.capacity() + p.entries.capacity()) * 8
            + self
                .scratch
                .iter()
                .map(|s| s.local.capacity() * 4 + s.product.capacity() * 8 + s.stack_bytes)
                .sum::<usize>()
    }

    /// Factors the matrix with values `a` (the analysed pattern's) into `l` (faer's layout of
    /// `layout`).
    ///
    /// # Errors
    ///
    /// [`CholeskyError::NotPositiveDefinite`] on a pivot that is not positive,
    /// [`CholeskyError::Pattern`] if `a` or `l` has the wrong length.
    pub fn factor(
        &mut self,
        layout: &Layout,
        a: &[f64],
        l: &mut [f64],
    ) -> Result<(), CholeskyError> {
        if a.len() != self.plan.a_len || l.len() != self.plan.l_len {
            return Err(CholeskyError::Pattern);
        }
        let Self {
            plan,
            split,
            scratch: [s1, s2],
        } = self;
        let sns = &layout.supernodes;
        let split = split.as_ref().filter(|_| rayon::current_num_threads() > 1);
        let Some(sp) = split else {
            let mut all = Windows::whole(l);
            return (0..sns.len())
                .try_for_each(|s| factor_supernode(s, layout, plan, a, &mut all, s1, Par::Seq));
        };
        let a0 = sns[sp.first.start].val;
        let a1 = sns[sp.first.end - 1].val + sns[sp.first.end - 1].len();
        {
            let (mut first, mut second) = Windows::halves(l, (a0, a1), &mut []);
            let (r1, r2) = rayon::join(
                || {
                    sp.first.clone().try_for_each(|s| {
                        factor_supernode(s, layout, plan, a, &mut first, s1, Par::Seq)
                    })
                },
                || {
                    sp.second.iter().try_for_each(|&s| {
                        factor_supernode(s, layout, plan, a, &mut second, s2, Par::Seq)
                    })
                },
            );
            r1?;
            r2?;
        }
        let mut all = Windows::whole(l);
        sp.spine.iter().try_for_each(|&s| {
            let par = if sns[s].ncols >= WIDE_SUPERNODE {
                Par::rayon(2)
            } else {
                Par::Seq
            };
            factor_supernode(s, layout, plan, a, &mut all, s1, par)
        })
    }
}

/// Where each entry of `a`'s lower triangle goes: per supernode (CSR), the entry's index in `a`'s
/// values and its offset in the supernode's block (see [`SupernodalLlt::new`]).
fn placed_entries(
    layout: &Layout,
    of_col: &[u32],
    a: SymbolicSparseColMatRef<'_, usize>,
    inv: Option<&[usize]>,
) -> Result<PerSupernode<(u32, u32)>, CholeskyError> {
    let sns = &layout.supernodes;
    let pos = |i: usize| inv.map_or(i, |inv| inv[i]);
    let (cp, ri) = (a.col_ptr(), a.row_idx());
    let mut entry_ptr = vec![0usize; sns.len() + 1];
    // (supernode, index in `a`, offset in the block), in `a`'s order.
    let mut placed = Vec::with_capacity(a.compute_nnz());
    for j in 0..a.ncols() {
        for (q, &i) in (cp[j]..cp[j + 1]).zip(&ri[cp[j]..cp[j + 1]]) {
            if i < j {
                continue;
            }
            let (pi, pj) = (pos(i), pos(j));
            let (r, c) = (pi.max(pj), pi.min(pj));
            let s = of_col[c] as usize;
            let sn = &sns[s];
            let lr = if r < sn.end() {
                r - sn.start
            } else {
                let rows = &layout.pattern[sn.pat..sn.pat + sn.rows];
                sn.ncols
                    + rows
                        .binary_search(&(r as u32))
                        .map_err(|_| CholeskyError::Pattern)?
            };
            let off = (c - sn.start) * sn.nrows() + lr;
            placed.push((s as u32, q as u32, off as u32));
            entry_ptr[s + 1] += 1;
        }
    }
    for s in 0..sns.len() {
        entry_ptr[s + 1] += entry_ptr[s];
    }
    let mut entries = vec![(0u32, 0u32); placed.len()];
    let mut next = entry_ptr.clone();
    for &(s, q, off) in &placed {
        entries[next[s as usize]] = (q, off);
        next[s as usize] += 1;
    }
    Ok((entry_ptr, entries))
}

/// The updates of each supernode by its descendants (CSR, by ascending descendant), the
/// multiply-adds of each supernode's step, and the largest update product.
fn descendant_updates(
    layout: &Layout,
    of_col: &[u32],
) -> (PerSupernode<Update>, Vec<usize>, usize) {
    let sns = &layout.supernodes;
    let m = sns.len();
    // Updates: each supernode's rows, cut by the supernodes that own them.
    let mut update_ptr = vec![0usize; m + 1];
    for d in sns {
        for_each_run(layout, d, of_col, |s, _, _| update_ptr[s + 1] += 1);
    }
    for s in 0..m {
        update_ptr[s + 1] += update_ptr[s];
    }
    let mut updates = vec![Update { d: 0, p: 0 }; update_ptr[m]];
    let mut next = update_ptr.clone();
    // Multiply-adds done while factoring each supernode, and the largest update product.
    let mut flops: Vec<usize> = sns
        .iter()
        .map(|s| s.ncols * s.ncols * s.ncols / 3 + s.ncols * s.ncols * s.rows)
        .collect();
    let mut widest_product = 0usize;
    for (d, dn) in sns.iter().enumerate() {
        for_each_run(layout, dn, of_col, |s, p, q| {
            updates[next[s]] = Update {
                d: d as u32,
                p: p as u32,
            };
            next[s] += 1;
            let below = dn.rows - p;
            flops[s] += dn.ncols * below * (q - p);
            widest_product = widest_product.max(below * (q - p));
        });
    }
    ((update_ptr, updates), flops, widest_product)
}

/// Computes supernode `s`'s block (see the module docs).
fn factor_supernode(
    s: usize,
    layout: &Layout,
    plan: &Plan,
    a: &[f64],
    values: &mut Windows<'_, f64>,
    scratch: &mut Scratch,
    par: Par,
) -> Result<(), CholeskyError> {
    let sn = layout.supernodes[s];
    let (k, nr) = (sn.ncols, sn.nrows());
    for (i, &r) in layout.pattern[sn.pat..sn.pat + sn.rows].iter().enumerate() {
        scratch.local[r as usize] = (k + i) as u32;
    }
    let (before, block) = values.with_before(sn.val, sn.len());
    block.fill(0.0);
    for &(q, off) in &plan.entries[plan.entry_ptr[s]..plan.entry_ptr[s + 1]] {
        block[off as usize] += a[q as usize];
    }
    for u in &plan.updates[plan.update_ptr[s]..plan.update_ptr[s + 1]] {
        let dn = layout.supernodes[u.d as usize];
        let (kd, ldd, p) = (dn.ncols, dn.nrows(), u.p as usize);
        let ld = before.range(dn.val, dn.len());
        let below = &layout.pattern[dn.pat + p..dn.pat + dn.rows];
        let m = below.len();
        let mid = below.partition_point(|&r| (r as usize) < sn.end());
        let w = &mut scratch.product[..m * mid];
        if kd * m * mid >= GEMM_MIN {
            let lhs = MatRef::from_column_major_slice_with_stride(&ld[kd + p..], m, kd, ldd);
            matmul(
                MatMut::from_column_major_slice_mut(w, m, mid),
                Accum::Replace,
                lhs,
                lhs.subrows(0, mid).transpose(),
                1.0,
                par,
            );
        } else {
            for jj in 0..mid {
                let col = &mut w[jj * m + jj..(jj + 1) * m];
                col.fill(0.0);
                for t in 0..kd {
                    let lt = &ld[t * ldd + kd + p + jj..t * ldd + kd + p + m];
                    let c = lt[0];
                    col.iter_mut().zip(lt).for_each(|(x, &y)| *x += c * y);
                }
            }
        }
        for jj in 0..mid {
            let lc = below[jj] as usize - sn.start;
            let col = &mut block[lc * nr..(lc + 1) * nr];
            let wc = &w[jj * m..(jj + 1) * m];
            for ii in jj..mid {
                col[below[ii] as usize - sn.start] -= wc[ii];
            }
            for ii in mid..m {
                col[scratch.local[below[ii] as usize] as usize] -= wc[ii];
            }
        }
    }
    if k == 1 {
        let (d, bot) = block.split_first_mut().ok_or(CholeskyError::Pattern)?;
        if d.is_nan() || *d <= 0.0 {
            return Err(CholeskyError::NotPositiveDefinite);
        }
        *d = d.sqrt();
        let inv = 1.0 / *d;
        bot.iter_mut().for_each(|x| *x *= inv);
        return Ok(());
    }
    let lmat = MatMut::from_column_major_slice_mut(block, nr, k);
    let (mut top, bot) = lmat.split_at_row_mut(k);
    cholesky_in_place(
        top.rb_mut(),
        LltRegularization::default(),
        par,
        MemStack::new(&mut scratch.stack),
        Default::default(),
    )
    .map_err(|_| CholeskyError::NotPositiveDefinite)?;
    solve_lower_triangular_in_place(top.rb(), bot.transpose_mut(), par);
    Ok(())
}

/// Calls `f(s, p, q)` for each run `p..q` of `d`'s off-diagonal rows owned by one supernode `s`.
fn for_each_run(
    layout: &Layout,
    d: &Supernode,
    of_col: &[u32],
    mut f: impl FnMut(usize, usize, usize),
) {
    let rows = &layout.pattern[d.pat..d.pat + d.rows];
    let mut p = 0;
    while p < rows.len() {
        let s = of_col[rows[p] as usize] as usize;
        let end = layout.supernodes[s].end();
        let q = p + rows[p..].partition_point(|&r| (r as usize) < end);
        f(s, p, q);
        p = q;
    }
}
