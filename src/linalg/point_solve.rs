//! Triangular solves of a Cholesky factor for right-hand sides of 3D points (the three coordinates
//! together), walking faer's factor in place.
//!
//! A supernodal factor is solved supernode by supernode: its block is read once per sweep and its
//! off-diagonal rows are gathered or scattered once. On two or more threads, the supernodal
//! elimination tree is split in two: the subtree of one supernode (a contiguous range, faer's
//! supernodes being in postorder), and the rest less the path from that supernode to its root
//! (the spine). The two halves touch disjoint rows except the spine's, so they run side by side,
//! the first half's updates of spine rows going to a private buffer; the spine runs alone.

use faer::sparse::linalg::cholesky::{SymbolicCholesky, SymbolicCholeskyRaw};

use crate::mesh::Vec3;

/// Factors with less work than this (values in the factor) are solved on one thread.
const PARALLEL_MIN_WORK: usize = 200_000;

/// One supernode: columns `start..start + ncols`, a column-major `(ncols + rows) x ncols` block of
/// values at `val` (diagonal block on top), its off-diagonal rows at `pattern[pat..pat + rows]`.
#[derive(Clone, Copy, Debug)]
struct Supernode {
    start: usize,
    ncols: usize,
    rows: usize,
    pat: usize,
    val: usize,
}

/// The two-way split of the supernodal tree (see the module docs).
#[derive(Debug)]
struct Split {
    /// Supernodes of the first half: a contiguous range; its columns `cols.0..cols.1`.
    first: std::ops::Range<usize>,
    cols: (usize, usize),
    /// Supernodes of the second half, ascending (all columns outside `cols`).
    second: Vec<usize>,
    /// The spine's supernodes, ascending (columns `>= cols.1`), and their rows.
    spine: Vec<usize>,
    spine_rows: Vec<usize>,
}

/// Rows of `y` seen through two slices: `lo` holds rows `lo_start..`, `hi` rows `hi_start..`.
struct Rows<'a> {
    lo: &'a mut [Vec3],
    lo_start: usize,
    hi: &'a mut [Vec3],
    hi_start: usize,
}

impl Rows<'_> {
    #[inline(always)]
    fn at(&mut self, r: usize) -> &mut Vec3 {
        if r >= self.hi_start {
            &mut self.hi[r - self.hi_start]
        } else {
            &mut self.lo[r - self.lo_start]
        }
    }

    /// The rows of columns `start..start + n` (all in one slice).
    #[inline(always)]
    fn own(&mut self, start: usize, n: usize) -> &mut [Vec3] {
        if start >= self.hi_start {
            &mut self.hi[start - self.hi_start..][..n]
        } else {
            &mut self.lo[start - self.lo_start..][..n]
        }
    }
}

/// A factor's layout for point solves, with its scratch.
pub(crate) struct PointSolver {
    /// `(P b)[i] = b[fwd[i]]`.
    fwd: Vec<u32>,
    supernodes: Vec<Supernode>,
    /// The supernodes' off-diagonal row indices.
    pattern: Vec<u32>,
    split: Option<Split>,
    /// Simplicial factors: compressed columns with the diagonal first (empty when supernodal).
    ptr: Vec<usize>,
    row: Vec<u32>,
    val: Vec<f64>,
    /// Scratch: the permuted right-hand side, two gather buffers, the first half's spine rows.
    work: Vec<Vec3>,
    gathered: [Vec<Vec3>; 2],
    spine_buffer: Vec<Vec3>,
}

impl PointSolver {
    /// The layout of the factor `symbolic` describes.
    pub fn new(symbolic: &SymbolicCholesky<usize>) -> Self {
        let n = symbolic.nrows();
        let fwd = match symbolic.perm() {
            Some(p) => p.arrays().0.iter().map(|&f| f as u32).collect(),
            None => (0..n as u32).collect(),
        };
        let mut this = Self {
            fwd,
            supernodes: Vec::new(),
            pattern: Vec::new(),
            split: None,
            ptr: Vec::new(),
            row: Vec::new(),
            val: Vec::new(),
            work: vec![Vec3::zeros(); n],
            gathered: [Vec::new(), Vec::new()],
            spine_buffer: Vec::new(),
        };
        match symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(sn) => {
                let (begin, end) = (sn.supernode_begin(), sn.supernode_end());
                let (rp, vp) = (sn.col_ptr_for_row_idx(), sn.col_ptr_for_val());
                let mut widest = 0;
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
                    widest = widest.max(rows);
                }
                this.gathered = [vec![Vec3::zeros(); widest], vec![Vec3::zeros(); widest]];
                this.split = split(&this.supernodes, &this.pattern, n);
                if let Some(s) = &this.split {
                    this.spine_buffer = vec![Vec3::zeros(); n - s.cols.1];
                }
            }
            SymbolicCholeskyRaw::Simplicial(sp) => {
                let (cp, ri) = (sp.col_ptr(), sp.row_idx());
                this.ptr.push(0);
                for j in 0..n {
                    this.row.push(j as u32);
                    this.row.extend(
                        ri[cp[j]..cp[j + 1]]
                            .iter()
                            .filter(|&&i| i != j)
                            .map(|&i| i as u32),
                    );
                    this.ptr.push(this.row.len());
                }
                this.val = vec![0.0; this.row.len()];
            }
        }
        this
    }

    /// Takes new numeric values (faer's layout): copied for a simplicial factor, nothing to do for
    /// a supernodal one, which is read in place.
    pub fn fill(&mut self, symbolic: &SymbolicCholesky<usize>, values: &[f64]) {
        if let SymbolicCholeskyRaw::Simplicial(sp) = symbolic.raw() {
            let (cp, ri) = (sp.col_ptr(), sp.row_idx());
            let mut k = 0;
            for j in 0..sp.nrows() {
                let range = cp[j]..cp[j + 1];
                let diag = range.clone().find(|&q| ri[q] == j);
                self.val[k] = diag.map_or(0.0, |q| values[q]);
                k += 1;
                for q in range.filter(|&q| ri[q] != j) {
                    self.val[k] = values[q];
                    k += 1;
                }
            }
        }
    }

    /// Solves `A X = B` in place, `b` one point per row; `values` the factor's (faer's layout).
    pub fn solve(&mut self, values: &[f64], b: &mut [Vec3]) {
        debug_assert_eq!(b.len(), self.work.len());
        for (y, &f) in self.work.iter_mut().zip(&self.fwd) {
            *y = b[f as usize];
        }
        if !self.supernodes.is_empty() {
            if self.split.is_some() && rayon::current_num_threads() > 1 {
                self.split_solve(values);
            } else {
                let n = self.work.len();
                let mut rows = Rows {
                    lo: &mut self.work,
                    lo_start: 0,
                    hi: &mut [],
                    hi_start: n,
                };
                let g = &mut self.gathered[0];
                for s in &self.supernodes {
                    forward(s, values, &self.pattern, &mut rows, g);
                }
                for s in self.supernodes.iter().rev() {
                    backward(s, values, &self.pattern, &mut rows, g);
                }
            }
        } else {
            self.simplicial_solve();
        }
        for (y, &f) in self.work.iter().zip(&self.fwd) {
            b[f as usize] = *y;
        }
    }

    /// Whether the supernodal tree is split for two threads.
    pub fn is_split(&self) -> bool {
        self.split.is_some()
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        let split = self.split.as_ref().map_or(0, |s| {
            (s.second.capacity() + s.spine.capacity() + s.spine_rows.capacity()) * 8
        });
        self.ptr.capacity() * 8
            + (self.row.capacity() + self.pattern.capacity() + self.fwd.capacity()) * 4
            + self.val.capacity() * 8
            + self.supernodes.capacity() * std::mem::size_of::<Supernode>()
            + (self.work.capacity()
                + self.gathered[0].capacity()
                + self.gathered[1].capacity()
                + self.spine_buffer.capacity())
                * 24
            + split
    }

    /// The two-thread supernodal solve (see the module docs).
    fn split_solve(&mut self, lv: &[f64]) {
        let Some(sp) = &self.split else { return };
        let a1 = sp.cols.1;
        let n = self.work.len();
        let pattern = &self.pattern;
        let sns = &self.supernodes;
        let [g0, g1] = &mut self.gathered;
        let buffer = &mut self.spine_buffer;
        for &r in &sp.spine_rows {
            buffer[r - a1] = Vec3::zeros();
        }
        {
            let (mut first, mut second) = halves(&mut self.work, buffer, sp.cols);
            rayon::join(
                || {
                    for s in &sns[sp.first.clone()] {
                        forward(s, lv, pattern, &mut first, g0);
                    }
                },
                || {
                    for &s in &sp.second {
                        forward(&sns[s], lv, pattern, &mut second, g1);
                    }
                },
            );
        }
        let y = &mut self.work;
        for &r in &sp.spine_rows {
            y[r] += buffer[r - a1];
        }
        {
            let mut all = Rows {
                lo: y,
                lo_start: 0,
                hi: &mut [],
                hi_start: n,
            };
            for &s in &sp.spine {
                forward(&sns[s], lv, pattern, &mut all, g0);
            }
            for &s in sp.spine.iter().rev() {
                backward(&sns[s], lv, pattern, &mut all, g0);
            }
        }
        for &r in &sp.spine_rows {
            buffer[r - a1] = y[r];
        }
        let (mut first, mut second) = halves(y, buffer, sp.cols);
        rayon::join(
            || {
                for s in sns[sp.first.clone()].iter().rev() {
                    backward(s, lv, pattern, &mut first, g0);
                }
            },
            || {
                for &s in sp.second.iter().rev() {
                    backward(&sns[s], lv, pattern, &mut second, g1);
                }
            },
        );
    }

    /// `y <- L^-T L^-1 y` for a simplicial factor.
    fn simplicial_solve(&mut self) {
        let y = &mut self.work;
        let n = y.len();
        for j in 0..n {
            let (a, e) = (self.ptr[j], self.ptr[j + 1]);
            let yj = y[j] / self.val[a];
            y[j] = yj;
            for (&r, &v) in self.row[a + 1..e].iter().zip(&self.val[a + 1..e]) {
                y[r as usize] -= yj * v;
            }
        }
        for j in (0..n).rev() {
            let (a, e) = (self.ptr[j], self.ptr[j + 1]);
            let mut acc = y[j];
            for (&r, &v) in self.row[a + 1..e].iter().zip(&self.val[a + 1..e]) {
                acc -= y[r as usize] * v;
            }
            y[j] = acc / self.val[a];
        }
    }
}

/// The rows each half of a split may touch: the first half its columns `cols.0..cols.1` and the
/// spine rows through `buffer` (row `r` at `r - cols.1`), the second half every other row of `y`.
fn halves<'a>(
    y: &'a mut [Vec3],
    buffer: &'a mut [Vec3],
    cols: (usize, usize),
) -> (Rows<'a>, Rows<'a>) {
    let (a0, a1) = cols;
    let (left, rest) = y.split_at_mut(a0);
    let (mid, right) = rest.split_at_mut(a1 - a0);
    (
        Rows {
            lo: mid,
            lo_start: a0,
            hi: buffer,
            hi_start: a1,
        },
        Rows {
            lo: left,
            lo_start: 0,
            hi: right,
            hi_start: a1,
        },
    )
}

/// Columns of a supernode's off-diagonal block processed together: each pass over the rows reads
/// and writes a row's point once for this many columns.
const BLOCK: usize = 4;

/// `sum_c y[c] * l[c][r]` over the columns of a block.
#[inline(always)]
fn combine<const B: usize>(ys: &[Vec3; B], ls: &[&[f64]; B], r: usize) -> Vec3 {
    let mut acc = ys[0] * ls[0][r];
    for c in 1..B {
        acc += ys[c] * ls[c][r];
    }
    acc
}

/// The off-diagonal parts of columns `c0..c0 + B` of a supernode's block.
#[inline(always)]
fn off_columns<const B: usize>(block: &[f64], nr: usize, ncols: usize, c0: usize) -> [&[f64]; B] {
    std::array::from_fn(|c| &block[(c0 + c) * nr + ncols..(c0 + c + 1) * nr])
}

/// Forward step of one supernode: solve its diagonal block, then subtract its contribution from
/// its off-diagonal rows, [`BLOCK`] columns per pass over them (a narrow supernode scatters
/// directly, a wide one accumulates in `g` and scatters once).
#[inline]
fn forward(s: &Supernode, lv: &[f64], pattern: &[u32], y: &mut Rows<'_>, g: &mut [Vec3]) {
    let (k, m) = (s.ncols, s.rows);
    let nr = k + m;
    let block = &lv[s.val..s.val + nr * k];
    let pat = &pattern[s.pat..s.pat + m];
    let own = y.own(s.start, k);
    for c in 0..k {
        let col = &block[c * nr..c * nr + k];
        let yc = own[c] / col[c];
        own[c] = yc;
        for r in c + 1..k {
            own[r] -= yc * col[r];
        }
    }
    if m == 0 {
        return;
    }
    macro_rules! narrow {
        ($b:literal) => {{
            let ys: [Vec3; $b] = std::array::from_fn(|c| own[c]);
            let ls = off_columns::<$b>(block, nr, k, 0);
            for (r, &i) in pat.iter().enumerate() {
                *y.at(i as usize) -= combine(&ys, &ls, r);
            }
        }};
    }
    match k {
        1 => narrow!(1),
        2 => narrow!(2),
        3 => narrow!(3),
        4 => narrow!(4),
        _ => {
            let g = &mut g[..m];
            g.fill(Vec3::zeros());
            let full = k / BLOCK * BLOCK;
            for c0 in (0..full).step_by(BLOCK) {
                let ys: [Vec3; BLOCK] = std::array::from_fn(|c| own[c0 + c]);
                let ls = off_columns::<BLOCK>(block, nr, k, c0);
                for (r, gv) in g.iter_mut().enumerate() {
                    *gv += combine(&ys, &ls, r);
                }
            }
            for c in full..k {
                let (yc, l) = (own[c], &block[c * nr + k..(c + 1) * nr]);
                for (gv, &v) in g.iter_mut().zip(l) {
                    *gv += yc * v;
                }
            }
            for (&i, gv) in pat.iter().zip(g.iter()) {
                *y.at(i as usize) -= gv;
            }
        }
    }
}

/// Backward step of one supernode: the off-diagonal rows' contributions to its columns
/// (`L_off^T y_off`, [`BLOCK`] columns per pass over the rows; a wide supernode gathers the rows
/// into `g` first), then its diagonal block solved transposed.
#[inline]
fn backward(s: &Supernode, lv: &[f64], pattern: &[u32], y: &mut Rows<'_>, g: &mut [Vec3]) {
    let (k, m) = (s.ncols, s.rows);
    let nr = k + m;
    let block = &lv[s.val..s.val + nr * k];
    let pat = &pattern[s.pat..s.pat + m];
    // acc[c] -= sum_r y_off[r] * L[k + r, c], accumulated into the own rows.
    macro_rules! narrow {
        ($b:literal) => {{
            let ls = off_columns::<$b>(block, nr, k, 0);
            let mut acc = [Vec3::zeros(); $b];
            for (r, &i) in pat.iter().enumerate() {
                let gv = *y.at(i as usize);
                for c in 0..$b {
                    acc[c] += gv * ls[c][r];
                }
            }
            let own = y.own(s.start, k);
            for c in 0..$b {
                own[c] -= acc[c];
            }
        }};
    }
    if m > 0 {
        match k {
            1 => narrow!(1),
            2 => narrow!(2),
            3 => narrow!(3),
            4 => narrow!(4),
            _ => {
                let g = &mut g[..m];
                for (gv, &i) in g.iter_mut().zip(pat) {
                    *gv = *y.at(i as usize);
                }
                let own = y.own(s.start, k);
                let full = k / BLOCK * BLOCK;
                for c0 in (0..full).step_by(BLOCK) {
                    let ls = off_columns::<BLOCK>(block, nr, k, c0);
                    let mut acc = [Vec3::zeros(); BLOCK];
                    for (r, gv) in g.iter().enumerate() {
                        for c in 0..BLOCK {
                            acc[c] += gv * ls[c][r];
                        }
                    }
                    for c in 0..BLOCK {
                        own[c0 + c] -= acc[c];
                    }
                }
                for c in full..k {
                    let l = &block[c * nr + k..(c + 1) * nr];
                    let mut acc = Vec3::zeros();
                    for (gv, &v) in g.iter().zip(l) {
                        acc += gv * v;
                    }
                    own[c] -= acc;
                }
            }
        }
    }
    let own = y.own(s.start, k);
    for c in (0..k).rev() {
        let col = &block[c * nr..c * nr + k];
        let mut acc = own[c];
        for r in c + 1..k {
            acc -= own[r] * col[r];
        }
        own[c] = acc / col[c];
    }
}

/// Chooses the split of the supernodal tree: the supernode whose subtree, run beside the rest of
/// the tree with the spine after both, finishes first (work counted as values of the factor), if
/// the tree is in postorder there and that takes at most 80% of the sequential work.
fn split(sns: &[Supernode], pattern: &[u32], n: usize) -> Option<Split> {
    let m = sns.len();
    let mut of_col = vec![0usize; n];
    for (k, s) in sns.iter().enumerate() {
        of_col[s.start..s.start + s.ncols]
            .iter_mut()
            .for_each(|c| *c = k);
    }
    // Parent: the supernode of the first off-diagonal row (rows are ascending).
    let parent: Vec<Option<usize>> = sns
        .iter()
        .map(|s| (s.rows > 0).then(|| of_col[pattern[s.pat] as usize]))
        .collect();
    if parent
        .iter()
        .enumerate()
        .any(|(k, p)| p.is_some_and(|p| p <= k))
    {
        return None;
    }
    let work: Vec<usize> = sns.iter().map(|s| (s.ncols + s.rows) * s.ncols).collect();
    let total: usize = work.iter().sum();
    if total < PARALLEL_MIN_WORK {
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
    let cols = (sns[first[v]].start, sns[v].start + sns[v].ncols);
    let spine_rows = spine
        .iter()
        .flat_map(|&q| sns[q].start..sns[q].start + sns[q].ncols)
        .collect();
    Some(Split {
        first: first_range,
        cols,
        second,
        spine,
        spine_rows,
    })
}
