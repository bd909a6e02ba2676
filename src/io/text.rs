//! The text forms the mesh writers share: floats that parse back to the same `f64`, a point's
//! coordinates on one line, triangles as face lines of OFF and ASCII PLY.

use std::io::Write;

use crate::math::Vec3;

/// Formats a float so that parsing it back gives the same `f64` (shortest round-trip form), in
/// positional notation for ordinary magnitudes and scientific notation otherwise.
///
/// # Errors
///
/// Any error of `w`.
pub fn write_f64(w: &mut impl Write, x: f64) -> std::io::Result<()> {
    let a = x.abs();
    if a == 0.0 || (1e-5..1e15).contains(&a) {
        write!(w, "{x}")
    } else {
        write!(w, "{x:e}")
    }
}

/// Writes `x y z` of `p` (each with [`write_f64`]) and a newline: a vertex line of OFF and ASCII
/// PLY, the rest of an OBJ `v` line.
///
/// # Errors
///
/// Any error of `w`.
pub fn write_point_line(w: &mut impl Write, p: &Vec3) -> std::io::Result<()> {
    write_f64(w, p.x)?;
    w.write_all(b" ")?;
    write_f64(w, p.y)?;
    w.write_all(b" ")?;
    write_f64(w, p.z)?;
    w.write_all(b"\n")
}

/// Writes one `3 a b c` line (0-based indices) per triangle: the face lines of OFF and ASCII PLY.
///
/// # Errors
///
/// Any error of `w`.
pub fn write_triangle_lines(w: &mut impl Write, triangles: &[[u32; 3]]) -> std::io::Result<()> {
    for t in triangles {
        writeln!(w, "3 {} {} {}", t[0], t[1], t[2])?;
    }
    Ok(())
}
