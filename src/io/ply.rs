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
    })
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
            ["element", name, count] => elements.push(Element {
                name: name.to_string(),
                count: count
                    .parse()
                    .map_err(|_| bad(n, format!("invalid element count '{count}'")))?,
                properties: Vec::new(),
            }),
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
    let body = &bytes[pos..];
    let mut out = super::MeshFile::default();
    // A reader of values, ASCII (tokens with lines) or binary.
    let mut tokens = match format {
        None => Some(
            std::str::from_utf8(body)
                .map_err(|e| bad(header_end + 1, format!("not UTF-8 text: {e}")))?
                .lines()
                .enumerate()
                .flat_map(|(i, l)| l.split_whitespace().map(move |t| (header_end + 1 + i, t)))
                .collect::<Vec<_>>()
                .into_iter(),
        ),
        Some(_) => None,
    };
    let mut offset = 0usize;
    let mut read = |kind: Scalar| -> Result<(f64, usize), FileError> {
        match (&mut tokens, format) {
            (Some(toks), _) => {
                let (line, t) = toks
                    .next()
                    .ok_or_else(|| bad(0, "the file ends before all elements are read".into()))?;
                let v: f64 = t
                    .parse()
                    .map_err(|_| bad(line, format!("invalid number '{t}'")))?;
                Ok((v, line))
            }
            (None, Some(little)) => {
                let size = kind.size();
                let b = body.get(offset..offset + size).ok_or_else(|| {
                    bad(
                        header_end,
                        "the binary body ends before all elements are read".into(),
                    )
                })?;
                offset += size;
                Ok((kind.decode(b, little), header_end))
            }
            (None, None) => unreachable!("ASCII bodies always have tokens"),
        }
    };
    for e in &elements {
        let is_vertex = e.name == "vertex";
        let is_face = e.name == "face";
        let axis = |name: &str| e.properties.iter().position(|p| p.name == name);
        let xyz = [axis("x"), axis("y"), axis("z")];
        if is_vertex && xyz.iter().any(Option::is_none) {
            return Err(bad(header_end, "the vertex element lacks x, y or z".into()));
        }
        for _ in 0..e.count {
            let mut p = [0.0; 3];
            let mut first_line = 0;
            for (k, prop) in e.properties.iter().enumerate() {
                match prop.list {
                    None => {
                        let (v, line) = read(prop.kind)?;
                        if k == 0 {
                            first_line = line;
                        }
                        if is_vertex {
                            if let Some(a) = xyz.iter().position(|&i| i == Some(k)) {
                                p[a] = v;
                            }
                        }
                    }
                    Some(ct) => {
                        let (c, line) = read(ct)?;
                        if k == 0 {
                            first_line = line;
                        }
                        if !(c >= 0.0 && c.fract() == 0.0) {
                            return Err(bad(line, format!("invalid list length {c}")));
                        }
                        let mut items = Vec::with_capacity(c as usize);
                        for _ in 0..c as usize {
                            let (v, line) = read(prop.kind)?;
                            if !(v >= 0.0 && v.fract() == 0.0 && v <= u32::MAX as f64) {
                                return Err(bad(line, format!("invalid vertex index {v}")));
                            }
                            items.push(v as u32);
                        }
                        if is_face && (prop.name == "vertex_indices" || prop.name == "vertex_index")
                        {
                            out.faces.push(&items);
                            out.face_line.push(first_line as u32);
                        }
                    }
                }
            }
            if is_vertex {
                out.positions.push(Vec3::new(p[0], p[1], p[2]));
                out.vertex_line.push(first_line as u32);
            }
        }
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
