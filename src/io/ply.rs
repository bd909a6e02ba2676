//! Stanford PLY writer: `double` vertex coordinates (full precision, unlike libigl's float32) and
//! `uchar`/`int` face lists, ASCII or binary little-endian.

use std::io::Write;
use std::path::Path;

use super::atomic::write_atomic;
use super::text::{write_point_line, write_triangle_lines};
use super::FileError;
use crate::math::Vec3;

/// PLY body encoding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlyEncoding {
    /// Human-readable text.
    Ascii,
    /// Little-endian binary (compact, exact).
    BinaryLittleEndian,
}

/// Writes vertices and triangles as PLY, atomically.
///
/// # Errors
///
/// [`FileError::Io`] when the file cannot be written (the target is then left as it was).
pub fn write_ply(
    path: &Path,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    encoding: PlyEncoding,
) -> Result<(), FileError> {
    write_atomic(path, |w| encode_ply(w, positions, triangles, encoding))
}

/// Encodes what [`write_ply`] writes into `w` (for callers that stage several files).
///
/// # Errors
///
/// Any error of `w`.
pub fn encode_ply(
    w: &mut impl Write,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    encoding: PlyEncoding,
) -> std::io::Result<()> {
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
                write_point_line(w, p)?;
            }
            write_triangle_lines(w, triangles)?;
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
}

/// Writes an oriented, colored point set as binary little-endian PLY, atomically: vertex
/// properties `x y z` (`double`), `nx ny nz` (`float`), `red green blue` (`uchar`, from colors in
/// `[0, 1]`, clamped; NaN counts as 0), and a `face` element with `triangles` (indices into the
/// points; none is allowed). darts' reader ([`super::read_mesh_file`]) reads the positions and the
/// faces back.
///
/// # Errors
///
/// [`FileError::Io`] naming `path` when `normals` or `colors` do not have one entry per point, when
/// a triangle names a point that does not exist, or when the file cannot be written (the target is
/// then left as it was).
pub fn write_oriented_ply(
    path: &Path,
    points: &[Vec3],
    normals: &[Vec3],
    colors: &[[f32; 3]],
    triangles: &[[usize; 3]],
) -> Result<(), FileError> {
    write_atomic(path, |w| {
        encode_oriented_ply(w, points, normals, colors, triangles)
    })
}

/// Encodes what [`write_oriented_ply`] writes into `w` (for callers that stage several files).
///
/// # Errors
///
/// [`std::io::ErrorKind::InvalidInput`] when `normals` or `colors` do not have one entry per point
/// or a triangle names a point that does not exist; any error of `w`.
pub fn encode_oriented_ply(
    w: &mut impl Write,
    points: &[Vec3],
    normals: &[Vec3],
    colors: &[[f32; 3]],
    triangles: &[[usize; 3]],
) -> std::io::Result<()> {
    let invalid = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
    let n = points.len();
    if normals.len() != n || colors.len() != n {
        return Err(invalid(format!(
            "{n} points, {} normals and {} colors: expected one of each per point",
            normals.len(),
            colors.len()
        )));
    }
    if let Some(t) = triangles.iter().find(|t| t.iter().any(|&i| i >= n)) {
        return Err(invalid(format!(
            "triangle {t:?} names a point beyond the {n} points"
        )));
    }
    if n > i32::MAX as usize {
        return Err(invalid(format!("{n} points do not fit PLY int indices")));
    }
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment written by darts\nelement vertex {n}\nproperty double x\nproperty double y\nproperty double z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        triangles.len()
    )?;
    let byte = |c: f32| (c.clamp(0.0, 1.0) * 255.0).round() as u8;
    for ((p, nv), c) in points.iter().zip(normals).zip(colors) {
        for x in [p.x, p.y, p.z] {
            w.write_all(&x.to_le_bytes())?;
        }
        for x in [nv.x, nv.y, nv.z] {
            w.write_all(&(x as f32).to_le_bytes())?;
        }
        w.write_all(&c.map(byte))?;
    }
    for t in triangles {
        w.write_all(&[3u8])?;
        for &i in t {
            // Checked above: every index is below n <= i32::MAX.
            w.write_all(&(i as i32).to_le_bytes())?;
        }
    }
    Ok(())
}

/// A scalar type of a PLY property.
#[derive(Clone, Copy, Debug)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }
    /// Decodes one value from `b` (exactly `size()` bytes).
    fn decode(self, b: &[u8], little: bool) -> f64 {
        macro_rules! num {
            ($t:ty) => {{
                let a = b
                    .try_into()
                    .expect("the caller slices exactly size() bytes");
                (if little {
                    <$t>::from_le_bytes(a)
                } else {
                    <$t>::from_be_bytes(a)
                }) as f64
            }};
        }
        match self {
            Self::I8 => b[0] as i8 as f64,
            Self::U8 => b[0] as f64,
            Self::I16 => num!(i16),
            Self::U16 => num!(u16),
            Self::I32 => num!(i32),
            Self::U32 => num!(u32),
            Self::F32 => num!(f32),
            Self::F64 => num!(f64),
        }
    }
}

/// A PLY property: a scalar, or a list with its count and item types.
#[derive(Clone, Debug)]
struct Property {
    name: String,
    list: Option<Scalar>,
    kind: Scalar,
}

/// A PLY element and its properties.
#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

/// Reads a PLY file (ASCII, binary little- or big-endian): the `vertex` element's `x`, `y`, `z`
/// (any scalar type; other properties skipped) and the `face` element's `vertex_indices` (or
/// `vertex_index`) lists; other elements are skipped. Errors name the 1-based line (for binary
/// bodies, the `end_header` line).
///
/// # Errors
///
/// [`FileError::Parse`] with the 1-based line (for a binary body the `end_header` line) of a
/// malformed header, an unsupported property type or a body that ends early or does not parse.
pub fn parse_ply(path: &Path, bytes: &[u8]) -> Result<super::MeshFile, FileError> {
    let bad = |line: usize, m: String| FileError::parse(path, line, m);
    // Header: text lines up to end_header.
    let mut pos = 0usize;
    let mut line_no = 0usize;
    let mut next_line = || -> Option<(usize, String)> {
        if pos >= bytes.len() {
            return None;
        }
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |k| pos + k);
        let text = String::from_utf8_lossy(&bytes[pos..end])
            .trim_end_matches('\r')
            .to_string();
        pos = (end + 1).min(bytes.len());
        line_no += 1;
        Some((line_no, text))
    };
    match next_line() {
        Some((_, l)) if l.trim() == "ply" => {}
        _ => {
            return Err(bad(
                1,
                "not a PLY file: the first line must be 'ply'".into(),
            ))
        }
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut element_lines: Vec<usize> = Vec::new();
    let header_end;
    loop {
        let (n, l) = next_line().ok_or_else(|| bad(0, "the header has no end_header".into()))?;
        let t: Vec<&str> = l.split_whitespace().collect();
        match t.as_slice() {
            ["format", f, _] => {
                format = Some(match *f {
                    "ascii" => None,
                    "binary_little_endian" => Some(true),
                    "binary_big_endian" => Some(false),
                    other => return Err(bad(n, format!("unknown PLY format '{other}'"))),
                })
            }
            ["comment", ..] | ["obj_info", ..] | [] => {}
            ["element", name, count] => {
                elements.push(Element {
                    name: name.to_string(),
                    count: count
                        .parse()
                        .map_err(|_| bad(n, format!("invalid element count '{count}'")))?,
                    properties: Vec::new(),
                });
                element_lines.push(n);
            }
            ["property", "list", c, k, name] => {
                let e = elements
                    .last_mut()
                    .ok_or_else(|| bad(n, "a property before any element".into()))?;
                let (Some(c), Some(k)) = (Scalar::parse(c), Scalar::parse(k)) else {
                    return Err(bad(n, format!("unknown list types '{c} {k}'")));
                };
                e.properties.push(Property {
                    name: name.to_string(),
                    list: Some(c),
                    kind: k,
                });
            }
            ["property", k, name] => {
                let e = elements
                    .last_mut()
                    .ok_or_else(|| bad(n, "a property before any element".into()))?;
                let kind = Scalar::parse(k).ok_or_else(|| bad(n, format!("unknown type '{k}'")))?;
                e.properties.push(Property {
                    name: name.to_string(),
                    list: None,
                    kind,
                });
            }
            ["end_header"] => {
                header_end = n;
                break;
            }
            _ => return Err(bad(n, format!("unexpected header line '{l}'"))),
        }
    }
    let format = format.ok_or_else(|| bad(header_end, "the header has no format line".into()))?;
    let counts = elements
        .iter()
        .map(|e| format!("{} {}", e.name, e.count))
        .collect::<Vec<_>>()
        .join(", ");
    let hint = format!("do the header's element counts ({counts}) match the body?");
    let body = &bytes[pos..];
    let mut body = match format {
        None => Body::ascii(
            std::str::from_utf8(body)
                .map_err(|e| bad(header_end + 1, format!("not UTF-8 text: {e}")))?,
            header_end,
        ),
        Some(little) => Body::Binary {
            bytes: body,
            at: 0,
            little,
            header_end,
        },
    };
    let mut out = super::MeshFile::default();
    for (e, &line) in elements.iter().zip(&element_lines) {
        if e.name == "vertex" {
            let axis = |name: &str| e.properties.iter().position(|p| p.name == name);
            if [axis("x"), axis("y"), axis("z")]
                .iter()
                .any(Option::is_none)
            {
                return Err(bad(line, "the vertex element lacks x, y or z".into()));
            }
        }
    }
    // Every count bounded by what the body can still hold, before anything is reserved.
    let mut needed = 0usize;
    for (e, &line) in elements.iter().zip(&element_lines) {
        let per_item: usize = e
            .properties
            .iter()
            .map(|p| body.min_size(p.list.unwrap_or(p.kind)))
            .sum();
        needed = e
            .count
            .checked_mul(per_item)
            .and_then(|n| n.checked_add(needed))
            .filter(|&n| n <= body.capacity())
            .ok_or_else(|| {
                bad(
                    line,
                    format!(
                        "the body ends before element '{}' can hold the {} items the header declares ({} {} of data remain at most)",
                        e.name,
                        e.count,
                        body.capacity(),
                        body.unit()
                    ),
                )
            })?;
    }
    for e in &elements {
        read_element(e, &mut body, &mut out, &hint).map_err(|m| bad(m.0, m.1))?;
    }
    if let Some(extra) = body.extra() {
        return Err(bad(
            extra.0,
            format!("{} after the last element: {hint}", extra.1),
        ));
    }
    if out.faces.len()
        != elements
            .iter()
            .find(|e| e.name == "face")
            .map_or(0, |e| e.count)
    {
        return Err(bad(
            header_end,
            "the face element has no vertex_indices list".into(),
        ));
    }
    out.groups.push("default".into());
    out.face_group = vec![0; out.faces.len()];
    Ok(out)
}

/// A located parse problem: the 1-based line and the message.
type Located = (usize, String);

/// Reads the `e.count` items of element `e` from `body` into `out` (vertices and faces; other
/// elements are read and dropped).
fn read_element(
    e: &Element,
    body: &mut Body<'_>,
    out: &mut super::MeshFile,
    hint: &str,
) -> Result<(), Located> {
    let is_vertex = e.name == "vertex";
    let is_face = e.name == "face";
    let axis = |name: &str| e.properties.iter().position(|p| p.name == name);
    let xyz = [axis("x"), axis("y"), axis("z")];
    if e.properties.is_empty() {
        return Ok(());
    }
    if is_vertex {
        // Bounded by the header check against the body's size.
        out.positions.reserve(e.count);
        out.vertex_line.reserve(e.count);
    }
    let mut items = Vec::new();
    for item in 0..e.count {
        let eof = |line: usize| {
            (
                line,
                format!("the file ends in {} {item} of {}: {hint}", e.name, e.count),
            )
        };
        let mut p = [0.0; 3];
        let first_line = body.line();
        for (k, prop) in e.properties.iter().enumerate() {
            match prop.list {
                None => {
                    let line = body.line();
                    let v = body.read(prop.kind)?.ok_or_else(|| eof(line))?;
                    if let Some(a) = xyz.iter().position(|&i| i == Some(k)) {
                        p[a] = v;
                    }
                }
                Some(ct) => {
                    let line = body.line();
                    let c = body.read(ct)?.ok_or_else(|| eof(line))?;
                    let room = body.capacity() / body.min_size(prop.kind);
                    if !(c >= 0.0 && c.fract() == 0.0) {
                        return Err((
                            line,
                            format!("{} {item}: invalid list length {c}: {hint}", e.name),
                        ));
                    }
                    if c > room as f64 {
                        return Err((
                            line,
                            format!(
                                "{} {item}: list '{}' declares {c} items, but the file holds at most {room} more values",
                                e.name, prop.name
                            ),
                        ));
                    }
                    items.clear();
                    items.reserve(c as usize);
                    for _ in 0..c as usize {
                        let line = body.line();
                        let v = body.read(prop.kind)?.ok_or_else(|| eof(line))?;
                        if !(v >= 0.0 && v.fract() == 0.0 && v <= u32::MAX as f64) {
                            return Err((line, format!("invalid vertex index {v}")));
                        }
                        items.push(v as u32);
                    }
                    if is_face && (prop.name == "vertex_indices" || prop.name == "vertex_index") {
                        out.faces.push(&items);
                        out.face_line.push(first_line as u32);
                    }
                }
            }
        }
        body.end_item(first_line).map_err(|(line, what)| {
            (
                line,
                format!("{} {item} of {} {what}: {hint}", e.name, e.count),
            )
        })?;
        if is_vertex {
            out.positions.push(Vec3::new(p[0], p[1], p[2]));
            out.vertex_line.push(first_line as u32);
        }
    }
    Ok(())
}

/// The body of a PLY file: whitespace-separated tokens with their lines (ASCII) or raw bytes.
enum Body<'a> {
    Ascii {
        tokens: Vec<(usize, &'a str)>,
        at: usize,
        /// The last line of the file (where an early end is reported).
        last_line: usize,
    },
    Binary {
        bytes: &'a [u8],
        at: usize,
        little: bool,
        /// The `end_header` line (binary errors are reported there, with a byte offset).
        header_end: usize,
    },
}

impl<'a> Body<'a> {
    fn ascii(text: &'a str, header_end: usize) -> Self {
        let tokens: Vec<(usize, &str)> = text
            .lines()
            .enumerate()
            .flat_map(|(i, l)| l.split_whitespace().map(move |t| (header_end + 1 + i, t)))
            .collect();
        let last_line = tokens.last().map_or(header_end, |t| t.0);
        Self::Ascii {
            tokens,
            at: 0,
            last_line,
        }
    }
    /// The least room one value of `kind` takes: a token, or its size in bytes.
    fn min_size(&self, kind: Scalar) -> usize {
        match self {
            Self::Ascii { .. } => 1,
            Self::Binary { .. } => kind.size(),
        }
    }
    /// What is left: tokens, or bytes.
    fn capacity(&self) -> usize {
        match self {
            Self::Ascii { tokens, at, .. } => tokens.len() - at,
            Self::Binary { bytes, at, .. } => bytes.len() - at,
        }
    }
    fn unit(&self) -> &'static str {
        match self {
            Self::Ascii { .. } => "values",
            Self::Binary { .. } => "bytes",
        }
    }
    /// The line of the next value (the last line at the end; `end_header` for binary).
    fn line(&self) -> usize {
        match self {
            Self::Ascii {
                tokens,
                at,
                last_line,
            } => tokens.get(*at).map_or(*last_line, |t| t.0),
            Self::Binary { header_end, .. } => *header_end,
        }
    }
    /// The next value: `Ok(None)` at the end of the body, an error for a token that is no number.
    fn read(&mut self, kind: Scalar) -> Result<Option<f64>, Located> {
        match self {
            Self::Ascii { tokens, at, .. } => {
                let Some(&(line, t)) = tokens.get(*at) else {
                    return Ok(None);
                };
                *at += 1;
                t.parse()
                    .map(Some)
                    .map_err(|_| (line, format!("invalid number '{t}'")))
            }
            Self::Binary {
                bytes, at, little, ..
            } => {
                let Some(b) = bytes.get(*at..*at + kind.size()) else {
                    return Ok(None);
                };
                *at += kind.size();
                Ok(Some(kind.decode(b, *little)))
            }
        }
    }
    /// Checks that an ASCII item started at `first_line` ends there and nothing else follows on it
    /// (one item per line, as every writer does: a count that does not match the body shows here).
    fn end_item(&self, first_line: usize) -> Result<(), (usize, &'static str)> {
        let Self::Ascii { tokens, at, .. } = self else {
            return Ok(());
        };
        let last = tokens[*at - 1].0;
        if last != first_line {
            return Err((first_line, "continues on the next line"));
        }
        match tokens.get(*at) {
            Some(&(line, _)) if line == last => {
                Err((line, "is followed by more values on its line"))
            }
            _ => Ok(()),
        }
    }
    /// Data left after the last element: its line and a description.
    fn extra(&self) -> Option<(usize, String)> {
        match self {
            Self::Ascii { tokens, at, .. } => tokens
                .get(*at)
                .map(|&(line, t)| (line, format!("extra data '{t}'"))),
            Self::Binary {
                bytes,
                at,
                header_end,
                ..
            } => (*at < bytes.len()).then(|| {
                (
                    *header_end,
                    format!("{} bytes of extra data", bytes.len() - at),
                )
            }),
        }
    }
}
