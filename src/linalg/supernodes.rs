//! The layout of faer's supernodal Cholesky factor, read once, and the two-way split of its
//! elimination tree that lets two threads work on it side by side.
//!
//! faer numbers supernodes in a postorder of the supernodal elimination tree, so the subtree of
//! a supernode is a contiguous range of supernodes (and of columns, and of values). The split
//! takes one such subtree as the first half; the second half is every other supernode except the
//! path from that subtree's root to the root of the tree (the spine). The halves share no
//! column, and a supernode's descendants are all in its own half, so factorizations and solves
//! run the halves side by side and the spine after both.

use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;

/// One supernode: columns `start..start + ncols`, a column-major `(ncols + rows) x ncols` block of
/// values at `val` (diagonal block on top), its off-diagonal rows at `pattern[pat..pat + rows]`
/// (ascending, all `>= start + ncols`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Supernode {
    pub start: usize,
    pub ncols: usize,
    pub rows: usize,
    pub pat: usize,
    pub val: usize,
}

impl Supernode {
    /// Rows of the value block (its leading dimension).
    pub fn nrows(&self) -> usize {
        self.ncols + self.rows
    }

    /// Number of values of the block.
    pub fn len(&self) -> usize {
        self.nrows() * self.ncols
    }

    /// One past the last column.
    pub fn end(&self) -> usize {
        self.start + self.ncols
    }
}

/// The supernodes of a factor and their off-diagonal row indices.
#[derive(Debug, Default)]
pub(crate) struct Layout {
    pub supernodes: Vec<Supernode>,
    pub pattern: Vec<u32>,
    /// The largest number of off-diagonal rows of a supernode.
    pub widest: usize,
}

impl Layout {
    /// Reads faer's supernodal structure. O(supernodes + pattern).
    pub fn of(sn: &SymbolicSupernodalCholesky<usize>) -> Self {
        let (begin, end) = (sn.supernode_begin(), sn.supernode_end());
        let (rp, vp) = (sn.col_ptr_for_row_idx(), sn.col_ptr_for_val());
        let mut this = Self::default();
        for s in 0..sn.n_supernodes() {
            let ncols = end[s] - begin[s];
            let rows = (vp[s + 1] - vp[s]) / ncols - ncols;
            let pat = this.pattern.len();
            this.pattern
                .extend(sn.row_idx()[rp[s]..][..rows].iter().map(|&i| i as u32));
            this.supernodes.push(Supernode {
                start: begin[s],
                ncols,
                rows,
                pat,
                val: vp[s],
            });
            this.widest = this.widest.max(rows);
        }
        this
    }

    /// The supernode of each column.
    pub fn supernode_of_column(&self, n: usize) -> Vec<u32> {
        let mut of_col = vec![0u32; n];
        for (k, s) in self.supernodes.iter().enumerate() {
            of_col[s.start..s.end()]
                .iter_mut()
                .for_each(|c| *c = k as u32);
        }
        of_col
    }

    /// The parent of each supernode: the supernode of its first off-diagonal row (`None` at a root).
    pub fn parents(&self, of_col: &[u32]) -> Vec<Option<usize>> {
        self.supernodes
            .iter()
            .map(|s| (s.rows > 0).then(|| of_col[self.pattern[s.pat] as usize] as usize))
            .collect()
    }
}

/// The two-way split of the supernodal tree (see the module docs).
#[derive(Debug)]
pub(crate) struct Split {
    /// Supernodes of the first half: a contiguous range; its columns `cols.0..cols.1`.
    pub first: std::ops::Range<usize>,
    pub cols: (usize, usize),
    /// Supernodes of the second half, ascending (all columns outside `cols`).
    pub second: Vec<usize>,
    /// The spine's supernodes, ascending (columns `>= cols.1`), and their rows.
    pub spine: Vec<usize>,
    pub spine_rows: Vec<usize>,
}

/// Chooses the split of the supernodal tree: the supernode whose subtree, run beside the rest of
/// the tree with the spine after both, finishes first (`work[s]` of each supernode summed), if the
/// tree is in postorder there, the total work is at least `min_work`, and the split takes at most
/// 80% of the sequential work. O(supernodes).
pub(crate) fn split(layout: &Layout, n: usize, work: Vec<usize>, min_work: usize) -> Option<Split> {
    let sns = &layout.supernodes;
    let m = sns.len();
    let parent = layout.parents(&layout.supernode_of_column(n));
    if parent
        .iter()
        .enumerate()
        .any(|(k, p)| p.is_some_and(|p| p <= k))
    {
        return None;
    }
    let total: usize = work.iter().sum();
    if total < min_work {
        return None;
    }
    let (mut sub, mut first, mut size) = (work.clone(), (0..m).collect::<Vec<_>>(), vec![1; m]);
    for k in 0..m {
        if let Some(p) = parent[k] {
            sub[p] += sub[k];
            first[p] = first[p].min(first[k]);
            size[p] += size[k];
        }
    }
    // Work on the path above each supernode (parents come later, so fill from the top).
    let mut above = vec![0usize; m];
    for k in (0..m).rev() {
        if let Some(p) = parent[k] {
            above[k] = above[p] + work[p];
        }
    }
    // The subtree whose split finishes first: both halves side by side, then the spine alone.
    let cost = |k: usize| sub[k].max(total - sub[k] - above[k]) + above[k];
    let v = (0..m).min_by_key(|&k| cost(k))?;
    if v + 1 - first[v] != size[v] || cost(v) * 100 > 80 * total {
        return None;
    }
    let mut spine = Vec::new();
    let mut p = parent[v];
    while let Some(q) = p {
        spine.push(q);
        p = parent[q];
    }
    let on_spine = {
        let mut f = vec![false; m];
        spine.iter().for_each(|&q| f[q] = true);
        f
    };
    let first_range = first[v]..v + 1;
    let second = (0..m)
        .filter(|&k| !first_range.contains(&k) && !on_spine[k])
        .collect();
    let cols = (sns[first[v]].start, sns[v].end());
    let spine_rows = spine
        .iter()
        .flat_map(|&q| sns[q].start..sns[q].end())
        .collect();
    Some(Split {
        first: first_range,
        cols,
        second,
        spine,
        spine_rows,
    })
}

/// A vector seen through two disjoint windows, as one half of a [`Split`] sees it: `lo` holds
/// entries `lo_start..`, `hi` entries `hi_start..` (all of `hi` after all of `lo`). A range asked
/// for lies within one window: the halves' supernode blocks and columns never straddle them.
pub(crate) struct Windows<'a, T> {
    lo: &'a mut [T],
    lo_start: usize,
    hi: &'a mut [T],
    hi_start: usize,
}

/// Read access to the entries of [`Windows`] before a range.
pub(crate) struct Before<'a, T> {
    lo: &'a [T],
    lo_start: usize,
    hi: &'a [T],
    hi_start: usize,
}

impl<'a, T> Windows<'a, T> {
    /// The two halves' views of `v` for a split whose first half holds entries `a0..a1`: the
    /// first sees those through `lo` and `beyond` (its entries from `a1` on, e.g. a private buffer
    /// of the spine's rows, or nothing) through `hi`; the second sees every entry outside
    /// `a0..a1`.
    pub fn halves(v: &'a mut [T], (a0, a1): (usize, usize), beyond: &'a mut [T]) -> (Self, Self) {
        let (left, rest) = v.split_at_mut(a0);
        let (mid, right) = rest.split_at_mut(a1 - a0);
        (
            Self {
                lo: mid,
                lo_start: a0,
                hi: beyond,
                hi_start: a1,
            },
            Self {
                lo: left,
                lo_start: 0,
                hi: right,
                hi_start: a1,
            },
        )
    }

    /// The whole vector, through `lo`.
    pub fn whole(v: &'a mut [T]) -> Self {
        let n = v.len();
        Self {
            lo: v,
            lo_start: 0,
            hi: &mut [],
            hi_start: n,
        }
    }

    /// Entry `i`.
    #[inline(always)]
    pub fn at(&mut self, i: usize) -> &mut T {
        if i >= self.hi_start {
            &mut self.hi[i - self.hi_start]
        } else {
            &mut self.lo[i - self.lo_start]
        }
    }

    /// Entries `start..start + n`.
    #[inline(always)]
    pub fn range(&mut self, start: usize, n: usize) -> &mut [T] {
        if start >= self.hi_start {
            &mut self.hi[start - self.hi_start..][..n]
        } else {
            &mut self.lo[start - self.lo_start..][..n]
        }
    }

    /// Entries `start..start + n`, and read access to the entries before `start`.
    pub fn with_before(&mut self, start: usize, n: usize) -> (Before<'_, T>, &mut [T]) {
        if start >= self.hi_start {
            let (head, tail) = self.hi.split_at_mut(start - self.hi_start);
            let before = Before {
                lo: &*self.lo,
                lo_start: self.lo_start,
                hi: head,
                hi_start: self.hi_start,
            };
            (before, &mut tail[..n])
        } else {
            let (head, tail) = self.lo.split_at_mut(start - self.lo_start);
            let before = Before {
                lo: head,
                lo_start: self.lo_start,
                hi: &[],
                hi_start: usize::MAX,
            };
            (before, &mut tail[..n])
        }
    }
}

impl<T> Before<'_, T> {
    /// Entries `start..start + n` (all before the range the access was made for).
    pub fn range(&self, start: usize, n: usize) -> &[T] {
        if start >= self.hi_start {
            &self.hi[start - self.hi_start..][..n]
        } else {
            &self.lo[start - self.lo_start..][..n]
        }
    }
}
