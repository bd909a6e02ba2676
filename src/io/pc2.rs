//! The `.pc2` point cache (Blender's Mesh Cache modifier, Maya and 3ds Max read it): a 32-byte
//! header (`"POINTCACHE2\0"`, `int32` version 1, `int32` points, `float32` start frame, `float32`
//! sample rate, `int32` samples), then every sample's points as little-endian `float32` xyz.
//! darts writes positions in the mesh's own units and frame (the body frame: decimetres, Y up).

use std::io::Write;
use std::path::Path;

use super::FileError;
use crate::math::Vec3;

const MAGIC: &[u8; 12] = b"POINTCACHE2\0";
const HEADER: usize = 32;

/// A point cache: `frames[s][p]` is point `p` of sample `s`.
#[derive(Clone, Debug, PartialEq)]
pub struct PointCache {
    /// The first sample's frame number.
    pub start_frame: f32,
    /// Frames between samples (1: one sample per frame).
    pub sample_rate: f32,
    /// The samples.
    pub frames: Vec<Vec<Vec3>>,
}

/// Writes `frames` (each with the same number of points) as a `.pc2` stream, from frame
/// `start_frame` one sample per frame.
///
/// # Errors
/// An I/O error; [`std::io::ErrorKind::InvalidInput`] when the frames differ in length, a count
/// exceeds `i32`, or a coordinate is not finite in `f32`.
pub fn encode_pc2<F: AsRef<[Vec3]>>(
    w: &mut dyn Write,
    frames: &[F],
    start_frame: f32,
) -> std::io::Result<()> {
    let invalid = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
    let points = frames.first().map_or(0, |f| f.as_ref().len());
    if frames.iter().any(|f| f.as_ref().len() != points) {
        return Err(invalid(
            "every point-cache sample must have the same points".into(),
        ));
    }
    let count = |n: usize, what: &str| {
        i32::try_from(n).map_err(|_| invalid(format!("{n} {what} exceed the .pc2 format's int32")))
    };
    let mut header = Vec::with_capacity(HEADER);
    header.extend_from_slice(MAGIC);
    header.extend_from_slice(&1i32.to_le_bytes());
    header.extend_from_slice(&count(points, "points")?.to_le_bytes());
    header.extend_from_slice(&start_frame.to_le_bytes());
    header.extend_from_slice(&1f32.to_le_bytes());
    header.extend_from_slice(&count(frames.len(), "samples")?.to_le_bytes());
    w.write_all(&header)?;
    let mut buf = Vec::with_capacity(12 * points);
    for (s, frame) in frames.iter().enumerate() {
        buf.clear();
        for (p, q) in frame.as_ref().iter().enumerate() {
            for k in 0..3 {
                let x = q[k] as f32;
                if !x.is_finite() {
                    return Err(invalid(format!(
                        "sample {s}, point {p} is not finite in f32"
                    )));
                }
                buf.extend_from_slice(&x.to_le_bytes());
            }
        }
        w.write_all(&buf)?;
    }
    Ok(())
}

/// Parses a `.pc2` file's bytes (`path` names it in errors). The header's counts are checked
/// against the file's length before anything is allocated.
///
/// # Errors
/// [`FileError::Parse`] for a bad magic, version, negative count, samples of no points, or a length
/// that does not match the header.
pub fn parse_pc2(path: &Path, bytes: &[u8]) -> Result<PointCache, FileError> {
    // A binary file has no lines: errors name line 0.
    let bad = |message: String| FileError::parse(path, 0, message);
    if bytes.len() < HEADER || &bytes[..12] != MAGIC {
        return Err(bad("not a .pc2 point cache (no POINTCACHE2 header)".into()));
    }
    let i32_at =
        |o: usize| i32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let f32_at =
        |o: usize| f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let version = i32_at(12);
    if version != 1 {
        return Err(bad(format!(
            "unsupported .pc2 version {version} (expected 1)"
        )));
    }
    let (points, samples) = (i32_at(16), i32_at(28));
    let (Ok(points), Ok(samples)) = (usize::try_from(points), usize::try_from(samples)) else {
        return Err(bad(format!(
            "negative .pc2 counts: {points} points, {samples} samples"
        )));
    };
    if points == 0 && samples > 0 {
        // No points: the length check below cannot bound the sample count.
        return Err(bad(format!("{samples} samples of no points")));
    }
    let expected = points
        .checked_mul(samples)
        .and_then(|n| n.checked_mul(12))
        .and_then(|n| n.checked_add(HEADER));
    if expected != Some(bytes.len()) {
        return Err(bad(format!(
            "the header says {samples} samples of {points} points, which is not the file's {} bytes",
            bytes.len()
        )));
    }
    let mut frames = Vec::with_capacity(samples);
    let mut o = HEADER;
    for _ in 0..samples {
        let mut f = Vec::with_capacity(points);
        for _ in 0..points {
            f.push(Vec3::new(
                f32_at(o) as f64,
                f32_at(o + 4) as f64,
                f32_at(o + 8) as f64,
            ));
            o += 12;
        }
        frames.push(f);
    }
    Ok(PointCache {
        start_frame: f32_at(20),
        sample_rate: f32_at(24),
        frames,
    })
}

/// Reads a `.pc2` file.
///
/// # Errors
/// [`FileError::Io`] when it cannot be read, else those of [`parse_pc2`].
pub fn read_pc2(path: &Path) -> Result<PointCache, FileError> {
    let bytes = std::fs::read(path).map_err(|e| FileError::io(path, e))?;
    parse_pc2(path, &bytes)
}
