//! Range checks of the numeric options, as clap value parsers: a value out of range is refused
//! before any work, with clap's message naming the option, e.g. `invalid value '99999999999' for
//! '--anderson <ANDERSON>': out of range: use 1 to 64`.

use darts::arap::Acceleration;

/// The largest iteration cap an option accepts.
pub const MAX_ITERATIONS: usize = 1_000_000;

/// The largest sample count an option accepts.
pub const MAX_SAMPLES: usize = 10_000_000;

/// The largest count of scan views or collar rows an option accepts.
pub const MAX_PARTS: usize = 10_000;

/// `s` as an integer in `lo..=hi`.
fn integer_in(s: &str, lo: usize, hi: usize) -> Result<usize, String> {
    let v: u128 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a non-negative integer"))?;
    match usize::try_from(v) {
        Ok(v) if (lo..=hi).contains(&v) => Ok(v),
        _ => Err(format!("out of range: use {lo} to {hi}")),
    }
}

/// `s` as a finite number that `ok` accepts (`what` says which).
fn number(s: &str, what: &str, ok: impl Fn(f64) -> bool) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() && ok(v) {
        Ok(v)
    } else {
        Err(format!("out of range: must be {what}"))
    }
}

/// An iteration cap: `0..=`[`MAX_ITERATIONS`].
pub fn iterations(s: &str) -> Result<usize, String> {
    integer_in(s, 0, MAX_ITERATIONS)
}

/// An acceleration history (Anderson window, L-BFGS memory): `1..=`[`Acceleration::MAX_HISTORY`].
pub fn history(s: &str) -> Result<usize, String> {
    integer_in(s, 1, Acceleration::MAX_HISTORY)
}

/// An acceleration history where 0 turns acceleration off.
pub fn history_or_off(s: &str) -> Result<usize, String> {
    integer_in(s, 0, Acceleration::MAX_HISTORY)
}

/// A sample count: `1..=`[`MAX_SAMPLES`].
pub fn samples(s: &str) -> Result<usize, String> {
    integer_in(s, 1, MAX_SAMPLES)
}

/// A count of scan views or collar rows: `1..=`[`MAX_PARTS`].
pub fn parts(s: &str) -> Result<usize, String> {
    integer_in(s, 1, MAX_PARTS)
}

/// A count where 0 means none or off: `0..=`[`MAX_PARTS`].
pub fn parts_or_none(s: &str) -> Result<usize, String> {
    integer_in(s, 0, MAX_PARTS)
}

/// A line upsampling factor: `1..=64`.
pub fn upsampling(s: &str) -> Result<usize, String> {
    integer_in(s, 1, 64)
}

/// A dataset's sample count: `1..=`[`darts::nets::regress::dataset::MAX_SAMPLES`].
#[cfg(feature = "nets")]
pub fn dataset_count(s: &str) -> Result<usize, String> {
    integer_in(s, 1, darts::nets::regress::dataset::MAX_SAMPLES)
}

/// A rendered image's side: `8..=`[`darts::nets::regress::dataset::MAX_SIDE`] pixels.
#[cfg(feature = "nets")]
pub fn image_side(s: &str) -> Result<u32, String> {
    let side = darts::nets::regress::dataset::MAX_SIDE;
    integer_in(s, 8, side as usize).map(|v| v as u32)
}

/// Points per frame of a SCALE dataset: `1..=`[`darts::nets::scale::DatasetOptions::MAX_POINTS`].
#[cfg(feature = "nets")]
pub fn scale_points(s: &str) -> Result<usize, String> {
    integer_in(s, 1, darts::nets::scale::DatasetOptions::MAX_POINTS)
}

/// Source frames `A..B` of a SCALE dataset ([`darts::anim::parse_frame_range`]), `B` at most
/// [`darts::nets::scale::DatasetOptions::MAX_FRAMES`].
#[cfg(feature = "nets")]
pub fn scale_frames(s: &str) -> Result<std::ops::Range<usize>, String> {
    let r = darts::anim::parse_frame_range(s)?;
    let max = darts::nets::scale::DatasetOptions::MAX_FRAMES;
    if r.end > max {
        return Err(format!("out of range: frames end at most at {max}"));
    }
    Ok(r)
}

/// A weight, tolerance, distance or noise level: finite and `>= 0`.
pub fn non_negative(s: &str) -> Result<f64, String> {
    number(s, "finite and >= 0", |v| v >= 0.0)
}

/// A rate, spacing or weight that must be finite and `> 0`.
pub fn positive(s: &str) -> Result<f64, String> {
    number(s, "finite and > 0", |v| v > 0.0)
}

/// An elevation angle in degrees: finite, in `[-90, 90]`.
pub fn elevation(s: &str) -> Result<f64, String> {
    number(s, "finite, in [-90, 90] degrees", |v| v.abs() <= 90.0)
}

/// Substeps per frame: 1 to 1000.
pub fn substeps(s: &str) -> Result<usize, String> {
    integer_in(s, 1, 1000)
}
