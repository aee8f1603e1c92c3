//! PLY (Stanford polygon format) reader, vertices only, plus the writer [`write_ply_binary`]
//! (re-exported).
//!
//! Reads `format ascii 1.0`, `binary_little_endian 1.0` and `binary_big_endian 1.0`. The `vertex`
//! element must have scalar properties only (a list property on it is
//! [`FormatError::UnsupportedType`]); `x`, `y`, `z` and `intensity`/`scalar_intensity` are
//! extracted. Elements after `vertex` (faces, …) are ignored; elements before it are skipped when
//! their size is known (always in ascii, scalar-only in binary).

mod decode;

use crate::scalar::{next_line, Scalar};
use crate::{Format, FormatError, LoadedCloud};
use decode::Vertex;

pub use crate::write::write_ply_binary;

#[derive(Clone, Copy, PartialEq, Eq)]
enum Encoding {
    Ascii,
    Little,
    Big,
}

/// One `element` block: name, count, and its properties (`None` type = list property).
struct Element {
    name: String,
    count: usize,
    props: Vec<(String, Option<Scalar>, String)>,
}

fn scalar_named(ty: &str) -> Option<Scalar> {
    Some(match ty {
        "char" | "int8" => Scalar::I8,
        "uchar" | "uint8" => Scalar::U8,
        "short" | "int16" => Scalar::I16,
        "ushort" | "uint16" => Scalar::U16,
        "int" | "int32" => Scalar::I32,
        "uint" | "uint32" => Scalar::U32,
        "float" | "float32" => Scalar::F32,
        "double" | "float64" => Scalar::F64,
        _ => return None,
    })
}

/// Reads the vertices of a whole PLY file held in memory.
pub fn read_ply(bytes: &[u8]) -> Result<LoadedCloud, FormatError> {
    let (mut pos, mut line_no) = (0, 0);
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        line_no += 1;
        let bad = |reason: String| FormatError::BadHeader {
            line: line_no,
            reason,
        };
        let line =
            next_line(bytes, &mut pos, line_no).ok_or_else(|| bad("no end_header".into()))??;
        let words: Vec<&str> = line.split_ascii_whitespace().collect();
        match words.as_slice() {
            ["ply"] if line_no == 1 => {}
            _ if line_no == 1 => return Err(bad("file does not start with `ply`".into())),
            ["end_header"] => break,
            ["comment" | "obj_info", ..] | [] => {}
            ["format", f, "1.0"] => {
                encoding = Some(match *f {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::Little,
                    "binary_big_endian" => Encoding::Big,
                    _ => return Err(bad(format!("unknown format `{f}`"))),
                })
            }
            ["element", name, count] => elements.push(Element {
                name: name.to_string(),
                count: count
                    .parse()
                    .map_err(|_| bad(format!("bad element count `{count}`")))?,
                props: Vec::new(),
            }),
            ["property", rest @ .., name] if !rest.is_empty() => {
                let el = elements
                    .last_mut()
                    .ok_or_else(|| bad("property before any element".into()))?;
                let scalar = match rest {
                    [ty] => scalar_named(ty),
                    _ => None, // `list <count type> <item type>` or unknown
                };
                el.props.push((name.to_string(), scalar, rest.join(" ")));
            }
            _ => return Err(bad(format!("unrecognised header line `{line}`"))),
        }
    }
    let bad = |reason: &str| FormatError::BadHeader {
        line: line_no,
        reason: reason.into(),
    };
    let encoding = encoding.ok_or_else(|| bad("no format line"))?;
    let v = elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or_else(|| bad("no vertex element"))?;
    let vertex = &elements[v];
    let mut types = Vec::with_capacity(vertex.props.len());
    for (name, scalar, ty) in &vertex.props {
        types.push(scalar.ok_or_else(|| FormatError::UnsupportedType {
            field: name.clone(),
            ty: ty.clone(),
        })?);
    }
    let find = |names: &[&str]| {
        vertex
            .props
            .iter()
            .position(|(n, ..)| names.iter().any(|w| n.eq_ignore_ascii_case(w)))
    };
    let mut xyz = [0; 3];
    for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
        xyz[k] = find(&[axis]).ok_or_else(|| FormatError::MissingField { field: axis.into() })?;
    }
    let names = vertex.props.iter().map(|p| p.0.as_str()).collect();
    let intensity = find(&["intensity", "scalar_intensity"]);
    let n = vertex.count;
    let layout = Vertex {
        names,
        types,
        xyz,
        intensity,
        count: n,
    };
    let body = bytes.get(pos..).unwrap_or_default();
    let values = if encoding == Encoding::Ascii {
        // Earlier elements take one line per row.
        let rows = elements[..v]
            .iter()
            .fold(0usize, |r, e| r.saturating_add(e.count));
        decode::read_ascii(body, &layout, rows, line_no)?
    } else {
        let mut start = 0usize;
        for e in &elements[..v] {
            let size: Option<usize> = e.props.iter().map(|(_, s, _)| s.map(Scalar::size)).sum();
            let size = size.ok_or_else(|| FormatError::UnsupportedType {
                field: e.name.clone(),
                ty: "property of unknown size before vertex in binary PLY".into(),
            })?;
            start = e
                .count
                .checked_mul(size)
                .and_then(|b| b.checked_add(start))
                .unwrap_or(usize::MAX);
        }
        decode::read_binary(body, &layout, start, encoding == Encoding::Big)?
    };
    Ok(LoadedCloud::plain(values, Format::Ply, n))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::read_cloud;

    pub(super) fn source() -> std::path::PathBuf {
        crate::test_data::real_data("small_gicp_source.ply")
    }
    fn target() -> std::path::PathBuf {
        crate::test_data::real_data("small_gicp_target.ply")
    }

    pub(super) fn err(text: &str) -> FormatError {
        read_ply(text.as_bytes()).unwrap_err()
    }

    /// The vertex count as written in the header, found without the reader.
    pub(super) fn declared_vertices(bytes: &[u8]) -> usize {
        let head = String::from_utf8_lossy(&bytes[..512]);
        let line = head
            .lines()
            .find(|l| l.starts_with("element vertex "))
            .unwrap();
        line["element vertex ".len()..].trim().parse().unwrap()
    }

    #[test]
    fn small_gicp_scans_read_their_declared_vertices() {
        for path in [source(), target()] {
            let declared = declared_vertices(&std::fs::read(&path).unwrap());
            let l = read_cloud(&path).unwrap();
            assert!(declared > 10_000, "{}", path.display());
            assert_eq!(
                (l.format, l.cloud.len(), l.source_point_count),
                (Format::Ply, declared, declared)
            );
            assert_eq!(l.cloud.intensity.as_ref().map(Vec::len), Some(declared)); // scalar_intensity
            assert_eq!(l.cloud.valid_count(), declared);
            let (lo, hi) = l.cloud.bounds().unwrap();
            assert!(
                (0..3).all(|k| hi[k] - lo[k] > 1.0 && hi[k] - lo[k] < 1000.0),
                "{lo:?} {hi:?}"
            );
        }
    }

    #[test]
    fn bad_headers_lists_and_missing_fields() {
        let v = "element vertex 1\nproperty float x\nproperty float y\n";
        for text in [
            String::new(),
            "plyx\n".to_string(),
            format!("ply\nformat ascii 1.0\n{v}property float z\n"), // no end_header
            format!("ply\n{v}property float z\nend_header\n"),       // no format
            format!("ply\nformat ascii 2.0\n{v}end_header\n"),
            "ply\nformat ascii 1.0\nelement vertex many\nend_header\n".to_string(),
            "ply\nformat ascii 1.0\nproperty float x\nend_header\n".to_string(),
            "ply\nformat ascii 1.0\nelement face 1\nend_header\n".to_string(),
        ] {
            assert!(
                matches!(err(&text), FormatError::BadHeader { .. }),
                "{text:?}: {:?}",
                err(&text)
            );
        }
        let list = format!("ply\nformat ascii 1.0\n{v}property list uchar float z\nend_header\n");
        assert!(
            matches!(err(&list), FormatError::UnsupportedType { field, ty } if field == "z" && ty == "list uchar float")
        );
        let half = format!("ply\nformat ascii 1.0\n{v}property half z\nend_header\n1 2 3\n");
        assert!(matches!(err(&half), FormatError::UnsupportedType { field, .. } if field == "z"));
        let no_z = format!("ply\nformat ascii 1.0\n{v}end_header\n1 2\n");
        assert!(matches!(err(&no_z), FormatError::MissingField { field } if field == "z"));
    }
}
