//! PCD v0.7 (Point Cloud Library) reader, plus the writers [`write_pcd_binary`] and
//! [`write_pcd_binary_compressed`] (re-exported).
//!
//! Reads `DATA ascii`, `binary` (point-major records) and `binary_compressed` (LZF, field-major
//! after decompression). Fields may have any SIZE/TYPE/COUNT; only `x`, `y`, `z` and an
//! intensity field (`intensity`, `reflectivity` or `i`) are extracted, taking the first element
//! when COUNT > 1. Other fields, including `_` padding, are skipped by size.

mod decode;

use crate::scalar::{next_line, Scalar};
pub use crate::write::{write_pcd_binary, write_pcd_binary_compressed};
use crate::{Format, FormatError, LoadedCloud};

/// One declared PCD field.
struct Field {
    name: String,
    size: usize,
    ty: String,
    count: usize,
}

/// Which of the needed fields sit where: field index and decoded type.
type Slot = Option<(usize, Scalar)>;

fn scalar_of(f: &Field) -> Result<Scalar, FormatError> {
    let s = match (f.ty.as_str(), f.size) {
        ("F", 4) => Scalar::F32,
        ("F", 8) => Scalar::F64,
        ("U", 1) => Scalar::U8,
        ("U", 2) => Scalar::U16,
        ("U", 4) => Scalar::U32,
        ("I", 1) => Scalar::I8,
        ("I", 2) => Scalar::I16,
        ("I", 4) => Scalar::I32,
        _ => {
            return Err(FormatError::UnsupportedType {
                field: f.name.clone(),
                ty: format!("{}{}", f.ty, f.size),
            })
        }
    };
    Ok(s)
}

/// Reads a whole PCD file held in memory.
pub fn read_pcd(bytes: &[u8]) -> Result<LoadedCloud, FormatError> {
    let (mut names, mut sizes, mut types, mut counts) = (None, None, None, None);
    let (mut width, mut height, mut points) = (None, 1usize, None);
    let mut pos = 0;
    let mut line_no = 0;
    let data = loop {
        line_no += 1;
        let bad = |reason: String| FormatError::BadHeader {
            line: line_no,
            reason,
        };
        let line = next_line(bytes, &mut pos, line_no)
            .ok_or_else(|| bad("end of file before the DATA line".into()))??;
        let mut words = line.split_ascii_whitespace();
        let Some(key) = words.next().filter(|k| !k.starts_with('#')) else {
            continue;
        };
        let rest: Vec<&str> = words.collect();
        let num = |w: &str| {
            w.parse::<usize>()
                .map_err(|_| bad(format!("{key}: `{w}` is not a count")))
        };
        let one = || match rest.as_slice() {
            [w] => num(w),
            _ => Err(bad(format!("{key} needs exactly one value"))),
        };
        match key.to_ascii_uppercase().as_str() {
            "VERSION" | "VIEWPOINT" => {}
            "FIELDS" | "COLUMNS" => {
                names = Some(rest.iter().map(|s| s.to_string()).collect::<Vec<_>>())
            }
            "SIZE" => sizes = Some(rest.iter().map(|w| num(w)).collect::<Result<Vec<_>, _>>()?),
            "TYPE" => {
                types = Some(
                    rest.iter()
                        .map(|s| s.to_ascii_uppercase())
                        .collect::<Vec<_>>(),
                )
            }
            "COUNT" => counts = Some(rest.iter().map(|w| num(w)).collect::<Result<Vec<_>, _>>()?),
            "WIDTH" => width = Some(one()?),
            "HEIGHT" => height = one()?,
            "POINTS" => points = Some(one()?),
            "DATA" => match rest.as_slice() {
                [d] => break d.to_ascii_lowercase(),
                _ => {
                    return Err(bad(
                        "DATA needs one of ascii, binary, binary_compressed".into()
                    ))
                }
            },
            other => return Err(bad(format!("unknown header key `{other}`"))),
        }
    };
    let bad = |reason: &str| FormatError::BadHeader {
        line: line_no,
        reason: reason.into(),
    };
    let names = names.ok_or_else(|| bad("no FIELDS line"))?;
    let sizes = sizes.ok_or_else(|| bad("no SIZE line"))?;
    let types = types.ok_or_else(|| bad("no TYPE line"))?;
    let counts = counts.unwrap_or_else(|| vec![1; names.len()]);
    if sizes.len() != names.len() || types.len() != names.len() || counts.len() != names.len() {
        return Err(bad("FIELDS, SIZE, TYPE and COUNT have different lengths"));
    }
    let width = width.ok_or_else(|| bad("no WIDTH line"))?;
    let n = width
        .checked_mul(height)
        .ok_or_else(|| bad("WIDTH × HEIGHT overflows"))?;
    if points.is_some_and(|p| p != n) {
        return Err(bad("POINTS differs from WIDTH × HEIGHT"));
    }
    let fields: Vec<Field> = (0..names.len())
        .map(|k| Field {
            name: names[k].clone(),
            size: sizes[k],
            ty: types[k].clone(),
            count: counts[k],
        })
        .collect();
    if fields
        .iter()
        .any(|f| !matches!(f.size, 1 | 2 | 4 | 8) || f.count == 0)
    {
        return Err(bad("SIZE must be 1, 2, 4 or 8 and COUNT positive"));
    }
    // Record size must fit in usize; the decoders rely on it.
    let row = fields.iter().try_fold(0usize, |acc, f| {
        f.size.checked_mul(f.count)?.checked_add(acc)
    });
    if row.is_none() {
        return Err(bad("COUNT too large: record size overflows"));
    }
    let find = |wanted: &[&str]| -> Result<Slot, FormatError> {
        for w in wanted {
            if let Some(k) = fields.iter().position(|f| f.name.eq_ignore_ascii_case(w)) {
                return Ok(Some((k, scalar_of(&fields[k])?)));
            }
        }
        Ok(None)
    };
    let mut slots = [None; 4];
    for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
        slots[k] =
            Some(find(&[axis])?.ok_or_else(|| FormatError::MissingField { field: axis.into() })?);
    }
    slots[3] = find(&["intensity", "reflectivity", "i"])?;
    let body = bytes.get(pos..).unwrap_or_default();
    let values = match data.as_str() {
        "ascii" => decode::read_ascii(body, &fields, &slots, n, line_no)?,
        "binary" => decode::read_binary(body, &fields, &slots, n, false)?,
        "binary_compressed" => decode::read_compressed(body, &fields, &slots, n)?,
        other => return Err(bad(&format!("unknown DATA kind `{other}`"))),
    };
    Ok(LoadedCloud::plain(values, Format::Pcd, n))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::read_cloud;

    pub(super) fn livox() -> std::path::PathBuf {
        crate::test_data::real_data("livox_frame.pcd")
    }

    pub(super) fn pcd(
        fields: &str,
        size: &str,
        ty: &str,
        width: &str,
        data: &str,
        body: &str,
    ) -> Vec<u8> {
        format!(
            "VERSION 0.7\nFIELDS {fields}\nSIZE {size}\nTYPE {ty}\nWIDTH {width}\nHEIGHT 1\n\
             DATA {data}\n{body}"
        )
        .into_bytes()
    }

    pub(super) fn err(bytes: &[u8]) -> FormatError {
        read_pcd(bytes).unwrap_err()
    }

    #[test]
    fn livox_frame_count_intensity_and_bbox() {
        let l = read_cloud(&livox()).unwrap();
        assert_eq!(
            (l.format, l.cloud.len(), l.source_point_count),
            (Format::Pcd, 115_385, 115_385)
        );
        let intensity = l.cloud.intensity.as_ref().unwrap();
        assert_eq!(intensity.len(), 115_385);
        assert!(intensity.iter().all(|v| (0.0..=1.0).contains(v)));
        let (lo, hi) = l.cloud.bounds().unwrap();
        for (k, want) in [144.0f32, 75.0, 8.0].into_iter().enumerate() {
            let got = hi[k] - lo[k];
            assert!(
                (got - want).abs() < 0.05 * want,
                "axis {k}: extent {got}, want ≈{want}"
            );
        }
        assert_eq!((l.crs, l.origin, l.units), (None, [0.0; 3], None));
    }

    #[test]
    fn garbage_and_inconsistent_headers_are_bad_header() {
        let cases: Vec<Vec<u8>> = vec![
            b"".to_vec(),
            b"\xff\xfe garbage\n".to_vec(),
            b"hello world\n".to_vec(),
            pcd("x y z", "4 4 4", "F F F", "1", "ascii", "")[..40].to_vec(), // no DATA line
            pcd("x y z", "4 4", "F F F", "1", "ascii", "1 2 3\n"),
            pcd("x y z", "4 4 4", "F F F", "one", "ascii", "1 2 3\n"),
            pcd("x y z", "4 4 4", "F F F", "1", "json", "1 2 3\n"),
            pcd("x y z", "4 0 4", "F F F", "1", "ascii", "1 2 3\n"),
            pcd("x y z", "4 3 4", "F F F", "1", "ascii", "1 2 3\n"),
            b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 9223372036854775807 3\nWIDTH 1\nDATA binary\n".to_vec(),
            b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nPOINTS 3\nDATA ascii\n".to_vec(),
        ];
        for (i, bytes) in cases.iter().enumerate() {
            assert!(
                matches!(err(bytes), FormatError::BadHeader { .. }),
                "case {i}: {:?}",
                err(bytes)
            );
        }
        match err(b"VERSION 0.7\nFIELDS x y z\nBOGUS 1\n") {
            FormatError::BadHeader { line, .. } => assert_eq!(line, 3),
            e => panic!("{e:?}"),
        }
    }

    #[test]
    fn missing_and_unsupported_fields() {
        let e = err(&pcd(
            "x y intensity",
            "4 4 4",
            "F F F",
            "1",
            "ascii",
            "1 2 3\n",
        ));
        assert!(matches!(e, FormatError::MissingField { field } if field == "z"));
        let e = err(&pcd("x y z", "2 4 4", "F F F", "1", "ascii", "1 2 3\n"));
        assert!(
            matches!(e, FormatError::UnsupportedType { field, ty } if field == "x" && ty == "F2")
        );
        // An unsupported type on a field we do not use is fine.
        let ok = read_pcd(&pcd(
            "x y z rgb",
            "4 4 4 2",
            "F F F F",
            "1",
            "ascii",
            "1 2 3 4\n",
        ))
        .unwrap();
        assert_eq!(ok.cloud.xyz, vec![[1.0, 2.0, 3.0]]);
    }
}
