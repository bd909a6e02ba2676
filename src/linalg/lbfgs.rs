//! L-BFGS over point vectors (`[Vec3]`): inner products and updates in a fixed summation order, and
//! the history of curvature pairs with its two-loop recursion (Nocedal & Wright Alg. 7.4).
//!
//! The history keeps its vectors in storage allocated once by [`History::chunked`] or
//! [`History::serial`] and owned by the caller's `History`: an iteration allocates nothing. The
//! ARAP solver's L-BFGS (`crate::arap`) and the fitter's (`crate::fit::lbfgs`) both run on it.

use rayon::prelude::*;

use crate::math::Vec3;

/// Vectors this long or longer are reduced and updated on the rayon pool.
pub(crate) const PARALLEL_LEN: usize = 1 << 14;
/// Points per partial sum of [`Summation::Chunked`].
const CHUNK: usize = PARALLEL_LEN / 4;

/// The order in which a sum over the points of a vector is taken. Both are fixed for a given length,
/// so results never depend on the thread pool.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Summation {
    /// One running sum over the whole vector in index order, as a plain loop or `Iterator::sum`.
    Serial,
    /// Sums over fixed chunks of `PARALLEL_LEN / 4` points, then the chunk sums in chunk order
    /// (long vectors on the rayon pool). [`Summation::dot`] of vectors shorter than `PARALLEL_LEN`
    /// is one serial sum.
    Chunked,
}

impl Summation {
    /// Points per partial sum in the history's fused passes.
    fn chunk(self) -> usize {
        match self {
            Self::Serial => usize::MAX,
            Self::Chunked => CHUNK,
        }
    }

    /// Start of the fused passes' running sums (`Iterator::sum` starts at `-0.0`).
    fn zero(self) -> f64 {
        match self {
            Self::Serial => -0.0,
            Self::Chunked => 0.0,
        }
    }

    /// `sum_i a_i . b_i` in this order.
    pub(crate) fn dot(self, a: &[Vec3], b: &[Vec3]) -> f64 {
        if self == Self::Serial || a.len() < PARALLEL_LEN {
            return serial_dot(a, b);
        }
        let mut partials = vec![0.0; a.len().div_ceil(CHUNK)];
        chunked_dot(a, b, &mut partials)
    }

    /// [`Summation::dot`] with `partials` (at least one per chunk) as scratch.
    fn dot_in(self, a: &[Vec3], b: &[Vec3], partials: &mut [f64]) -> f64 {
        if self == Self::Serial || a.len() < PARALLEL_LEN {
            serial_dot(a, b)
        } else {
            chunked_dot(a, b, partials)
        }
    }
}

fn serial_dot(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x.dot(y)).sum()
}

/// Serial sums over chunks of [`CHUNK`] points (in parallel), then added in chunk order.
fn chunked_dot(a: &[Vec3], b: &[Vec3], partials: &mut [f64]) -> f64 {
    a.par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .zip(partials.par_iter_mut())
        .for_each(|((x, y), p)| *p = serial_dot(x, y));
    partials[..a.len().div_ceil(CHUNK)].iter().sum()
}

/// `y += alpha x`.
pub(crate) fn axpy(alpha: f64, x: &[Vec3], y: &mut [Vec3]) {
    if y.len() < PARALLEL_LEN {
        y.iter_mut().zip(x).for_each(|(yi, xi)| *yi += alpha * xi);
    } else {
        y.par_iter_mut()
            .zip(x.par_iter())
            .for_each(|(yi, xi)| *yi += alpha * xi);
    }
}

/// `out = a + alpha b`.
pub(crate) fn combine(a: &[Vec3], alpha: f64, b: &[Vec3], out: &mut [Vec3]) {
    out.par_iter_mut()
        .zip(a.par_iter().zip(b.par_iter()))
        .with_min_len(PARALLEL_LEN / 4)
        .for_each(|(o, (x, y))| *o = x + alpha * y);
}

/// Sums of a staged pair `(s, y)`: `s . y`, `s . s` and `y . y`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Curvature {
    /// `s . y` (positive for a pair that keeps the estimate positive definite).
    pub sy: f64,
    /// `s . s`.
    pub ss: f64,
    /// `y . y`.
    pub yy: f64,
}

/// The last `m` pairs `(s, y)` (step, gradient change) in a ring of preallocated slots.
///
/// A pair is first staged ([`History::stage`] writes it into the next slot and returns its sums),
/// then kept or not ([`History::commit`]), so the caller chooses the curvature test.
pub(crate) struct History {
    s: Vec<Vec<Vec3>>,
    y: Vec<Vec<Vec3>>,
    rho: Vec<f64>,
    alpha: Vec<f64>,
    /// Pairs kept at most (`m`); the ring has `m` slots, or `m + 1` with a spare for staging.
    memory: usize,
    /// Pairs stored (at most `memory`) and the slot the next one goes to.
    stored: usize,
    next: usize,
    /// `s . y` of the staged pair, until it is committed.
    staged: Option<f64>,
    summation: Summation,
    /// One partial sum per chunk.
    partials: Vec<f64>,
    partials3: Vec<[f64; 3]>,
}

impl History {
    /// The ARAP solver's history: room for `m >= 1` pairs of `dim`-point vectors (`2 m dim`
    /// points), [`Summation::Chunked`]. A pair is staged into the oldest pair's slot when the
    /// history is full, so the oldest pair holds the staged vectors (with its own `rho`) until the
    /// next commit even if the staged pair is not committed: kept so that the solver's iterates stay
    /// as they were.
    pub fn chunked(m: usize, dim: usize) -> Self {
        Self::with_slots(m, m, dim, Summation::Chunked)
    }

    /// A history of `m >= 1` pairs with [`Summation::Serial`] and a spare slot to stage into, so a
    /// staged pair that is not committed leaves the history as it was (`2 (m + 1) dim` points).
    pub fn serial(m: usize, dim: usize) -> Self {
        Self::with_slots(m, m + 1, dim, Summation::Serial)
    }

    fn with_slots(memory: usize, slots: usize, dim: usize, summation: Summation) -> Self {
        let chunks = dim.div_ceil(summation.chunk()).max(dim.div_ceil(CHUNK));
        Self {
            s: vec![vec![Vec3::zeros(); dim]; slots],
            y: vec![vec![Vec3::zeros(); dim]; slots],
            rho: vec![0.0; slots],
            alpha: vec![0.0; slots],
            memory,
            stored: 0,
            next: 0,
            staged: None,
            summation,
            partials: vec![0.0; chunks],
            partials3: vec![[0.0; 3]; chunks],
        }
    }

    /// Forgets every pair (the next direction is the initial inverse Hessian times the gradient).
    pub fn clear(&mut self) {
        self.stored = 0;
        self.next = 0;
        self.staged = None;
    }

    /// The newest pair `(s, y)`, if any.
    pub fn newest(&self) -> Option<(&[Vec3], &[Vec3])> {
        (self.stored > 0).then(|| {
            let k = self.slot(0);
            (self.s[k].as_slice(), self.y[k].as_slice())
        })
    }

    /// The slot of the pair of age `age` (0: newest).
    fn slot(&self, age: usize) -> usize {
        let slots = self.s.len();
        (self.next + slots - 1 - age) % slots
    }

    /// Writes the step `s = x_new - x_old` and gradient change `y = g_new - g_old` into the next
    /// slot, in one pass, and returns their sums (in this history's summation order). The pair
    /// counts only once [`History::commit`]ted: a pair without positive curvature (`s . y <= 0`)
    /// would make the inverse-Hessian estimate indefinite.
    pub fn stage(
        &mut self,
        x_new: &[Vec3],
        x_old: &[Vec3],
        g_new: &[Vec3],
        g_old: &[Vec3],
    ) -> Curvature {
        let slot = self.next;
        let chunk = self.summation.chunk();
        let zero = self.summation.zero();
        self.s[slot]
            .par_chunks_mut(chunk)
            .zip(self.y[slot].par_chunks_mut(chunk))
            .zip(self.partials3.par_iter_mut())
            .enumerate()
            .for_each(|(k, ((sc, yc), acc))| {
                let start = k * chunk;
                let r = start..start + sc.len();
                let (xn, xo, gn, go) = (
                    &x_new[r.clone()],
                    &x_old[r.clone()],
                    &g_new[r.clone()],
                    &g_old[r],
                );
                *acc = [zero; 3];
                for i in 0..sc.len() {
                    let (si, yi) = (xn[i] - xo[i], gn[i] - go[i]);
                    acc[0] += si.dot(&yi);
                    acc[1] += si.norm_squared();
                    acc[2] += yi.norm_squared();
                    sc[i] = si;
                    yc[i] = yi;
                }
            });
        let chunks = x_new.len().div_ceil(chunk);
        let [sy, ss, yy] = self.partials3[..chunks]
            .iter()
            .fold([0.0; 3], |a, b| [a[0] + b[0], a[1] + b[1], a[2] + b[2]]);
        self.staged = Some(sy);
        Curvature { sy, ss, yy }
    }

    /// Keeps the staged pair as the newest (dropping the oldest when `m` are stored); nothing
    /// without a staged pair.
    pub fn commit(&mut self) {
        if let Some(sy) = self.staged.take() {
            self.rho[self.next] = 1.0 / sy;
            self.next = (self.next + 1) % self.s.len();
            self.stored = (self.stored + 1).min(self.memory);
        }
    }

    /// Overwrites `q` (in: the gradient `g`) with `H g`, `H` the L-BFGS inverse-Hessian estimate
    /// whose initial matrix is `gamma H0`, `H0` applied in place by `apply_h0` (the two-loop
    /// recursion), and returns `g . H g`. O(m dim) plus one `apply_h0`: each update of `q` is fused
    /// with the next inner product, so `2 m + 1` passes over memory.
    pub fn apply(
        &mut self,
        q: &mut [Vec3],
        g: &[Vec3],
        gamma: f64,
        apply_h0: impl FnOnce(&mut [Vec3]),
    ) -> f64 {
        let n = self.stored;
        let (next, slots) = (self.next, self.s.len());
        let slot = |age: usize| (next + slots - 1 - age) % slots;
        let summation = self.summation;
        let (chunk, zero) = (summation.chunk(), summation.zero());
        let Self {
            s,
            y,
            rho,
            alpha,
            partials,
            ..
        } = self;
        // First loop, newest to oldest: alpha_k = rho_k s_k . q, q -= alpha_k y_k.
        let mut next_dot = if n > 0 {
            summation.dot_in(&s[slot(0)], q, partials)
        } else {
            0.0
        };
        for age in 0..n {
            let k = slot(age);
            let a = rho[k] * next_dot;
            alpha[k] = a;
            let following = (age + 1 < n).then(|| s[slot(age + 1)].as_slice());
            next_dot = axpy_dot(-a, &y[k], q, following, chunk, zero, partials);
        }
        apply_h0(q);
        // Second loop, oldest to newest: beta = rho_k y_k . q, q += (alpha_k - beta) s_k; the last
        // update also gives g . q.
        let mut next_dot = if n > 0 {
            scale_dot(gamma, q, &y[slot(n - 1)], chunk, zero, partials)
        } else {
            return scale_dot(gamma, q, g, chunk, zero, partials);
        };
        for age in (0..n).rev() {
            let k = slot(age);
            let beta = rho[k] * next_dot;
            let following = if age > 0 {
                y[slot(age - 1)].as_slice()
            } else {
                g
            };
            next_dot = axpy_dot(
                alpha[k] - beta,
                &s[k],
                q,
                Some(following),
                chunk,
                zero,
                partials,
            );
        }
        next_dot
    }
}

/// `y += alpha x`, then `z . y` (0 without `z`), in one pass over chunks of `chunk` points, each
/// summed from `zero` into `partials`, then added in chunk order.
fn axpy_dot(
    alpha: f64,
    x: &[Vec3],
    y: &mut [Vec3],
    z: Option<&[Vec3]>,
    chunk: usize,
    zero: f64,
    partials: &mut [f64],
) -> f64 {
    let part = |(k, (yc, acc)): (usize, (&mut [Vec3], &mut f64))| {
        let r = k * chunk..k * chunk + yc.len();
        let (xc, zc) = (&x[r.clone()], z.map(|z| &z[r]));
        *acc = zero;
        for (i, (yi, xi)) in yc.iter_mut().zip(xc).enumerate() {
            *yi += alpha * xi;
            if let Some(zc) = zc {
                *acc += zc[i].dot(yi);
            }
        }
    };
    let chunks = y.len().div_ceil(chunk);
    if y.len() < PARALLEL_LEN {
        y.chunks_mut(chunk)
            .zip(partials.iter_mut())
            .enumerate()
            .for_each(part);
    } else {
        y.par_chunks_mut(chunk)
            .zip(partials.par_iter_mut())
            .enumerate()
            .for_each(part);
    }
    partials[..chunks].iter().sum()
}

/// `q *= alpha`, then `z . q`, in one pass, summed as in [`axpy_dot`].
fn scale_dot(
    alpha: f64,
    q: &mut [Vec3],
    z: &[Vec3],
    chunk: usize,
    zero: f64,
    partials: &mut [f64],
) -> f64 {
    let part = |((qc, zc), acc): ((&mut [Vec3], &[Vec3]), &mut f64)| {
        *acc = zero;
        for (qi, zi) in qc.iter_mut().zip(zc) {
            *qi *= alpha;
            *acc += zi.dot(qi);
        }
    };
    let chunks = q.len().div_ceil(chunk);
    if q.len() < PARALLEL_LEN {
        q.chunks_mut(chunk)
            .zip(z.chunks(chunk))
            .zip(partials.iter_mut())
            .for_each(part);
    } else {
        q.par_chunks_mut(chunk)
            .zip(z.par_chunks(chunk))
            .zip(partials.par_iter_mut())
            .for_each(part);
    }
    partials[..chunks].iter().sum()
}
