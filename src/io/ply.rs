//! Stanford PLY writer: `double` vertex coordinates (full precision, unlike libigl's float32) and
//! `uchar`/`int` face lists, ASCII or binary little-endian.

use std::io::Write;
use std::path::Path;

use super::atomic::{write_atomic, write_f64};
use crate::error::FileError;
use crate::mesh::Vec3;

/// PLY body encoding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlyEncoding {
    /// Human-readable text.
    Ascii,
    /// Little-endian binary (compact, exact).
    BinaryLittleEndian,
}

/// Writes vertices and triangles as PLY, atomically.
pub fn write_ply(
    path: &Path,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    encoding: PlyEncoding,
) -> Result<(), FileError> {
    write_atomic(path, |w| {
        let format = match encoding {
            PlyEncoding::Ascii => "ascii",
            PlyEncoding::BinaryLittleEndian => "binary_little_endian",
        };
        write!(
            w,
            "ply\nformat {format} 1.0\ncomment written by darts\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
            positions.len(),
            triangles.len()
        )?;
        match encoding {
            PlyEncoding::Ascii => {
                for p in positions {
                    write_f64(w, p.x)?;
                    w.write_all(b" ")?;
                    write_f64(w, p.y)?;
                    w.write_all(b" ")?;
                    write_f64(w, p.z)?;
                    w.write_all(b"\n")?;
                }
                for t in triangles {
                    writeln!(w, "3 {} {} {}", t[0], t[1], t[2])?;
                }
            }
            PlyEncoding::BinaryLittleEndian => {
                for p in positions {
                    for x in [p.x, p.y, p.z] {
                        w.write_all(&x.to_le_bytes())?;
                    }
                }
                for t in triangles {
                    w.write_all(&[3u8])?;
                    for &i in t {
                        w.write_all(&(i as i32).to_le_bytes())?;
                    }
                }
            }
        }
        Ok(())
    })
}
