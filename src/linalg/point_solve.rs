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

use super::supernodes::{split, Layout, Split, Supernode, Windows};
use crate::math::Vec3;

/// The rows of `y` a half of the split may touch.
type Rows<'a> = Windows<'a, Vec3>;

/// Factors with less work than this (values in the factor) are solved on one thread.
const PARALLEL_MIN_WORK: usize = 200_000;

/// A factor's layout for point solves, with its scratch.
pub(crate) struct PointSolver {
    /// `(P b)[i] = b[fwd[i]]`.
    fwd: Vec<u32>,
    /// The supernodes (empty when simplicial).
    layout: Layout,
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
            layout: Layout::default(),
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
                this.layout = Layout::of(sn);
                let widest = this.layout.widest;
                this.gathered = [vec![Vec3::zeros(); widest], vec![Vec3::zeros(); widest]];
                let work = this.layout.supernodes.iter().map(Supernode::len).collect();
                this.split = split(&this.layout, n, work, PARALLEL_MIN_WORK);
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

    /// The copy of a simplicial factor's values the solves read (empty when supernodal): the
    /// diagonal first in each column, then the other rows in faer's order, so faer's own layout
    /// entry for entry when faer stores each column's diagonal first.
    pub fn simplicial_values_mut(&mut self) -> &mut [f64] {
        &mut self.val
    }

    /// Solves `A X = B` in place, `b` one point per row; `values` the factor's (faer's layout).
    pub fn solve(&mut self, values: &[f64], b: &mut [Vec3]) {
        debug_assert_eq!(b.len(), self.work.len());
        for (y, &f) in self.work.iter_mut().zip(&self.fwd) {
            *y = b[f as usize];
        }
        if !self.layout.supernodes.is_empty() {
            if self.split.is_some() && rayon::current_num_threads() > 1 {
                self.split_solve(values);
            } else {
                let mut rows = Rows::whole(&mut self.work);
                let g = &mut self.gathered[0];
                for s in &self.layout.supernodes {
                    forward(s, values, &self.layout.pattern, &mut rows, g);
                }
                for s in self.layout.supernodes.iter().rev() {
                    backward(s, values, &self.layout.pattern, &mut rows, g);
                }
            }
        } else {
            self.simplicial_solve();
        }
        for (y, &f) in self.work.iter().zip(&self.fwd) {
            b[f as usize] = *y;
        }
    }

    /// The supernodes of a supernodal factor (none for a simplicial one).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Whether the supernodal tree is split for two threads.
    #[cfg(test)]
    pub fn is_split(&self) -> bool {
        self.split.is_some()
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        let split = self.split.as_ref().map_or(0, |s| {
            (s.second.capacity() + s.spine.capacity() + s.spine_rows.capacity()) * 8
        });
        self.ptr.capacity() * 8
            + (self.row.capacity() + self.layout.pattern.capacity() + self.fwd.capacity()) * 4
            + self.val.capacity() * 8
            + self.layout.supernodes.capacity() * std::mem::size_of::<Supernode>()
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
        let pattern = &self.layout.pattern;
        let sns = &self.layout.supernodes;
        let [g0, g1] = &mut self.gathered;
        let buffer = &mut self.spine_buffer;
        for &r in &sp.spine_rows {
            buffer[r - a1] = Vec3::zeros();
        }
        {
            let (mut first, mut second) = Rows::halves(&mut self.work, sp.cols, buffer);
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
            let mut all = Rows::whole(y);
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
        let (mut first, mut second) = Rows::halves(y, sp.cols, buffer);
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
    let own = y.range(s.start, k);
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
            let own = y.range(s.start, k);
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
                let own = y.range(s.start, k);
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
    let own = y.range(s.start, k);
    for c in (0..k).rev() {
        let col = &block[c * nr..c * nr + k];
        let mut acc = own[c];
        for r in c + 1..k {
            acc -= own[r] * col[r];
        }
        own[c] = acc / col[c];
    }
}
