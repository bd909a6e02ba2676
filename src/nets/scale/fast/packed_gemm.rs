//! Dense `f32` products for inference on the CPU: `out = x w (+ bias | + out)` with `x` row-major
//! and `w` packed once into panels of [`PANEL`] columns, by a 6 x 16 register-blocked kernel (AVX2
//! and FMA when the CPU has them, a portable loop of the same shape otherwise).
//!
//! The decoder's layers are small (256 x 256) and their inputs tall (thousands of rows): the
//! kernel keeps a 6 x 16 tile of `out` in registers while it walks the whole `k` of one panel,
//! which stays in the first-level cache; callers run it on blocks of rows that stay in the
//! second-level cache, one block per thread.

/// Output columns per packed panel.
pub const PANEL: usize = 16;
/// Rows of the register tile.
pub const TILE_ROWS: usize = 6;

/// What `out` starts from before the product is added to it.
#[derive(Clone, Copy, Debug)]
pub enum Start<'a> {
    /// `out = x w + bias` (`bias` one entry per output column).
    Bias(&'a [f32]),
    /// `out += x w`.
    Accumulate,
}

/// A `[k, n]` weight matrix packed for [`matmul`]: panel `j` holds columns `16 j .. 16 j + 16`
/// row by row (16 contiguous values per row of `w`), the columns past `n` zero.
#[derive(Clone, Debug)]
pub struct PackedWeights {
    k: usize,
    n: usize,
    panels: Vec<f32>,
}

impl PackedWeights {
    /// Packs the row-major `[k, n]` matrix `w`.
    ///
    /// # Panics
    /// When `w.len() != k * n`.
    pub fn new(w: &[f32], k: usize, n: usize) -> Self {
        assert_eq!(w.len(), k * n, "a [{k}, {n}] matrix has {} entries", k * n);
        let n_panels = n.div_ceil(PANEL);
        let mut panels = vec![0f32; n_panels * k * PANEL];
        for (j, panel) in panels.chunks_exact_mut(k * PANEL).enumerate() {
            let cols = (n - j * PANEL).min(PANEL);
            for (p, row) in panel.chunks_exact_mut(PANEL).enumerate() {
                row[..cols].copy_from_slice(&w[p * n + j * PANEL..p * n + j * PANEL + cols]);
            }
        }
        Self { k, n, panels }
    }

    /// Rows of `w` (the length of an input row).
    pub fn k(&self) -> usize {
        self.k
    }

    /// Columns of `w` (the length of an output row).
    pub fn n(&self) -> usize {
        self.n
    }
}

/// `out[i, ..n] = start + x[i, ..k] w` for the `rows` rows of `x` (row stride `ldx`) and of `out`
/// (row stride `ldo`), `w` `[k, n]` packed.
///
/// # Panics
/// When a slice is shorter than its rows and strides say, when `ldx < k` or `ldo < n`, or when a
/// bias does not have `n` entries.
pub fn matmul(
    x: &[f32],
    ldx: usize,
    rows: usize,
    w: &PackedWeights,
    out: &mut [f32],
    ldo: usize,
    start: Start<'_>,
) {
    let (k, n) = (w.k, w.n);
    assert!(
        ldx >= k && ldo >= n,
        "strides {ldx}, {ldo} below [{k}, {n}]"
    );
    if rows == 0 {
        return;
    }
    assert!(
        x.len() >= (rows - 1) * ldx + k,
        "x is shorter than {rows} rows"
    );
    assert!(
        out.len() >= (rows - 1) * ldo + n,
        "out is shorter than {rows} rows"
    );
    if let Start::Bias(b) = start {
        assert_eq!(
            b.len(),
            n,
            "the bias has {} entries for {n} columns",
            b.len()
        );
    }
    let full = rows / TILE_ROWS * TILE_ROWS;
    let simd = has_avx2_fma();
    for (j, panel) in w.panels.chunks_exact(k * PANEL).enumerate() {
        let c0 = j * PANEL;
        let cols = (n - c0).min(PANEL);
        let mut bias = [0f32; PANEL];
        let accumulate = match start {
            Start::Bias(b) => {
                bias[..cols].copy_from_slice(&b[c0..c0 + cols]);
                false
            }
            Start::Accumulate => true,
        };
        for r0 in (0..full).step_by(TILE_ROWS) {
            let tile = Tile {
                k,
                x: &x[r0 * ldx..],
                ldx,
                panel,
                bias: &bias,
                accumulate,
                cols,
            };
            tile.run(&mut out[r0 * ldo + c0..], ldo, simd);
        }
        for r in full..rows {
            edge_row(
                &x[r * ldx..r * ldx + k],
                panel,
                &bias,
                accumulate,
                &mut out[r * ldo + c0..r * ldo + c0 + cols],
            );
        }
    }
}

/// Whether the CPU has AVX2 and FMA (the fast kernel).
fn has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// One output row (of a last, partial tile) for one panel.
fn edge_row(x: &[f32], panel: &[f32], bias: &[f32; PANEL], accumulate: bool, out: &mut [f32]) {
    let mut acc = *bias;
    if accumulate {
        acc[..out.len()].copy_from_slice(out);
    }
    for (&a, b) in x.iter().zip(panel.chunks_exact(PANEL)) {
        for c in 0..PANEL {
            acc[c] += a * b[c];
        }
    }
    out.copy_from_slice(&acc[..out.len()]);
}

/// One 6 x 16 tile: its 6 input rows, its panel and how it starts.
struct Tile<'a> {
    k: usize,
    /// From the tile's first input row on (at least `5 ldx + k` values).
    x: &'a [f32],
    ldx: usize,
    panel: &'a [f32],
    bias: &'a [f32; PANEL],
    accumulate: bool,
    /// Output columns to store (the panel's columns inside `n`).
    cols: usize,
}

impl Tile<'_> {
    /// Writes the tile into `out` (from its first element on, row stride `ldo`); `simd` when the
    /// CPU has AVX2 and FMA ([`has_avx2_fma`]).
    #[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
    fn run(&self, out: &mut [f32], ldo: usize, simd: bool) {
        let mut acc = [[0f32; PANEL]; TILE_ROWS];
        for (i, row) in acc.iter_mut().enumerate() {
            *row = *self.bias;
            if self.accumulate {
                row[..self.cols].copy_from_slice(&out[i * ldo..i * ldo + self.cols]);
            }
        }
        #[cfg(target_arch = "x86_64")]
        if simd {
            // SAFETY: the CPU has the features the function is compiled for (`simd`);
            // `x` holds the tile's 6 rows of `k` values (checked by `matmul` before the call)
            // and the panel `k` rows of 16.
            unsafe { self.accumulate_avx2(&mut acc) };
            self.store(&acc, out, ldo);
            return;
        }
        self.accumulate_portable(&mut acc);
        self.store(&acc, out, ldo);
    }

    fn store(&self, acc: &[[f32; PANEL]; TILE_ROWS], out: &mut [f32], ldo: usize) {
        for (i, row) in acc.iter().enumerate() {
            out[i * ldo..i * ldo + self.cols].copy_from_slice(&row[..self.cols]);
        }
    }

    fn accumulate_portable(&self, acc: &mut [[f32; PANEL]; TILE_ROWS]) {
        for (p, b) in self.panel.chunks_exact(PANEL).take(self.k).enumerate() {
            for (i, row) in acc.iter_mut().enumerate() {
                let a = self.x[i * self.ldx + p];
                for c in 0..PANEL {
                    row[c] += a * b[c];
                }
            }
        }
    }

    /// # Safety
    /// The CPU must have AVX2 and FMA; `self.x` must hold `5 ldx + k` values and `self.panel`
    /// `16 k`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn accumulate_avx2(&self, acc: &mut [[f32; PANEL]; TILE_ROWS]) {
        use std::arch::x86_64::{
            _mm256_broadcast_ss, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_storeu_ps,
        };
        let (k, ldx) = (self.k, self.ldx);
        debug_assert!(self.x.len() >= (TILE_ROWS - 1) * ldx + k && self.panel.len() >= PANEL * k);
        let a = self.x.as_ptr();
        let b = self.panel.as_ptr();
        // SAFETY (every pointer read below): row `i < 6`, `p < k` stays within `x` (5 ldx + k
        // values) and `p * 16 + 15 < 16 k` within the panel, as the caller guarantees.
        let mut c00 = _mm256_loadu_ps(acc[0].as_ptr());
        let mut c01 = _mm256_loadu_ps(acc[0].as_ptr().add(8));
        let mut c10 = _mm256_loadu_ps(acc[1].as_ptr());
        let mut c11 = _mm256_loadu_ps(acc[1].as_ptr().add(8));
        let mut c20 = _mm256_loadu_ps(acc[2].as_ptr());
        let mut c21 = _mm256_loadu_ps(acc[2].as_ptr().add(8));
        let mut c30 = _mm256_loadu_ps(acc[3].as_ptr());
        let mut c31 = _mm256_loadu_ps(acc[3].as_ptr().add(8));
        let mut c40 = _mm256_loadu_ps(acc[4].as_ptr());
        let mut c41 = _mm256_loadu_ps(acc[4].as_ptr().add(8));
        let mut c50 = _mm256_loadu_ps(acc[5].as_ptr());
        let mut c51 = _mm256_loadu_ps(acc[5].as_ptr().add(8));
        for p in 0..k {
            let b0 = _mm256_loadu_ps(b.add(p * PANEL));
            let b1 = _mm256_loadu_ps(b.add(p * PANEL + 8));
            let a0 = _mm256_broadcast_ss(&*a.add(p));
            c00 = _mm256_fmadd_ps(a0, b0, c00);
            c01 = _mm256_fmadd_ps(a0, b1, c01);
            let a1 = _mm256_broadcast_ss(&*a.add(ldx + p));
            c10 = _mm256_fmadd_ps(a1, b0, c10);
            c11 = _mm256_fmadd_ps(a1, b1, c11);
            let a2 = _mm256_broadcast_ss(&*a.add(2 * ldx + p));
            c20 = _mm256_fmadd_ps(a2, b0, c20);
            c21 = _mm256_fmadd_ps(a2, b1, c21);
            let a3 = _mm256_broadcast_ss(&*a.add(3 * ldx + p));
            c30 = _mm256_fmadd_ps(a3, b0, c30);
            c31 = _mm256_fmadd_ps(a3, b1, c31);
            let a4 = _mm256_broadcast_ss(&*a.add(4 * ldx + p));
            c40 = _mm256_fmadd_ps(a4, b0, c40);
            c41 = _mm256_fmadd_ps(a4, b1, c41);
            let a5 = _mm256_broadcast_ss(&*a.add(5 * ldx + p));
            c50 = _mm256_fmadd_ps(a5, b0, c50);
            c51 = _mm256_fmadd_ps(a5, b1, c51);
        }
        for (row, (lo, hi)) in acc.iter_mut().zip([
            (c00, c01),
            (c10, c11),
            (c20, c21),
            (c30, c31),
            (c40, c41),
            (c50, c51),
        ]) {
            _mm256_storeu_ps(row.as_mut_ptr(), lo);
            _mm256_storeu_ps(row.as_mut_ptr().add(8), hi);
        }
    }
}
