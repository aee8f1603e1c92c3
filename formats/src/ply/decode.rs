//! Decoding of PLY vertex rows, ascii or binary, into xyz and optional intensity.

use crate::scalar::{bounded_capacity, next_line, parse_ascii, Scalar};
use crate::FormatError;

/// Decoded positions and optional intensity.
type Values = (Vec<[f32; 3]>, Option<Vec<f32>>);

/// The layout of the `vertex` element: property names and types, and which ones we extract.
pub(super) struct Vertex<'a> {
    pub(super) names: Vec<&'a str>,
    pub(super) types: Vec<Scalar>,
    pub(super) xyz: [usize; 3],
    pub(super) intensity: Option<usize>,
    pub(super) count: usize,
}

/// Decodes ascii vertex rows after skipping `skip_rows` non-empty lines of earlier elements;
/// `header_lines` is the line number of `end_header`.
pub(super) fn read_ascii(
    body: &[u8],
    v: &Vertex<'_>,
    mut skip_rows: usize,
    header_lines: usize,
) -> Result<Values, FormatError> {
    let n = v.count;
    let (mut at, mut line_no) = (0, header_lines);
    let mut xyz = Vec::with_capacity(bounded_capacity(n, body.len()));
    let mut intensity = v
        .intensity
        .map(|_| Vec::with_capacity(bounded_capacity(n, body.len())));
    while xyz.len() < n {
        line_no += 1;
        let Some(line) = next_line(body, &mut at, line_no) else {
            break;
        };
        let tokens: Vec<&str> = line?.split_ascii_whitespace().collect();
        if tokens.is_empty() || skip_rows > 0 {
            skip_rows = skip_rows.saturating_sub(usize::from(!tokens.is_empty()));
            continue;
        }
        if tokens.len() != v.types.len() {
            return Err(FormatError::BadValue {
                line: line_no,
                field: "vertex".into(),
                reason: format!(
                    "row has {} values, header declares {}",
                    tokens.len(),
                    v.types.len()
                ),
            });
        }
        let get = |k: usize| parse_ascii(tokens.get(k).copied(), line_no, v.names[k]);
        let p = [get(v.xyz[0])?, get(v.xyz[1])?, get(v.xyz[2])?];
        xyz.push(p.map(|c| c as f32));
        if let (Some(vals), Some(k)) = (intensity.as_mut(), v.intensity) {
            vals.push(get(k)? as f32);
        }
    }
    if xyz.len() < n {
        return Err(FormatError::CountMismatch {
            expected: n,
            got: xyz.len(),
        });
    }
    Ok((xyz, intensity))
}

/// Decodes binary vertex records starting `start` bytes into `body`.
pub(super) fn read_binary(
    body: &[u8],
    v: &Vertex<'_>,
    start: usize,
    big_endian: bool,
) -> Result<Values, FormatError> {
    let n = v.count;
    let row: usize = v.types.iter().map(|s| s.size()).sum();
    let offsets: Vec<usize> = v
        .types
        .iter()
        .scan(0, |o, s| {
            let first = *o;
            *o += s.size();
            Some(first)
        })
        .collect();
    let end = n
        .checked_mul(row)
        .and_then(|b| b.checked_add(start))
        .unwrap_or(usize::MAX);
    if body.len() < end {
        return Err(FormatError::Truncated {
            expected_bytes: end as u64,
            got_bytes: body.len() as u64,
        });
    }
    let get = |k: usize, i: usize| {
        let at = start + i * row + offsets[k];
        body.get(at..)
            .and_then(|b| v.types[k].read(b, big_endian))
            .unwrap_or(0.0)
    };
    let xyz = (0..n).map(|i| v.xyz.map(|k| get(k, i) as f32)).collect();
    let intensity = v
        .intensity
        .map(|k| (0..n).map(|i| get(k, i) as f32).collect());
    Ok((xyz, intensity))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use crate::ply::read_ply;
    use crate::ply::tests::{declared_vertices, err, source};
    use crate::FormatError;

    #[test]
    fn big_endian_aliases_and_elements_before_vertex() {
        let mut bytes = b"ply\nformat binary_big_endian 1.0\nelement camera 2\nproperty uint8 id\n\
                          property float64 t\nelement vertex 2\nproperty int16 x\nproperty uint y\n\
                          property double z\nproperty uchar intensity\nend_header\n"
            .to_vec();
        bytes.extend_from_slice(&[0; 18]); // two camera rows of 9 bytes
        for p in [(-3i16, 70_000u32, 0.25f64, 9u8), (12, 1, -1.5, 255)] {
            bytes.extend_from_slice(&p.0.to_be_bytes());
            bytes.extend_from_slice(&p.1.to_be_bytes());
            bytes.extend_from_slice(&p.2.to_be_bytes());
            bytes.push(p.3);
        }
        let l = read_ply(&bytes).unwrap();
        assert_eq!(l.cloud.xyz, vec![[-3.0, 70_000.0, 0.25], [12.0, 1.0, -1.5]]);
        assert_eq!(l.cloud.intensity, Some(vec![9.0, 255.0]));
        let ascii = "ply\nformat ascii 1.0\nelement camera 1\nproperty list uchar float k\n\
                     element vertex 1\nproperty char x\nproperty short y\nproperty float32 z\n\
                     end_header\n3 1 2 3\n-1 2 3.5\n";
        assert_eq!(
            read_ply(ascii.as_bytes()).unwrap().cloud.xyz,
            vec![[-1.0, 2.0, 3.5]]
        );
    }

    #[test]
    fn wrong_counts_and_truncation_are_errors() {
        let head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
                    property float z\nend_header\n";
        let e = err(&format!("{head}1 2 3\n4 5 6\n"));
        assert!(matches!(
            e,
            FormatError::CountMismatch {
                expected: 3,
                got: 2
            }
        ));
        let e = err(&format!("{head}1 2 3\n4 5\n"));
        assert!(matches!(e, FormatError::BadValue { line: 9, .. }));
        let e = err(&format!("{head}1 2 3\n4 5 x\n"));
        assert!(matches!(e, FormatError::BadValue { line: 9, field, .. } if field == "z"));
        let huge = "ply\nformat ascii 1.0\nelement a 18446744073709551615\nproperty int k\n\
                    element b 18446744073709551615\nproperty int k\nelement vertex 1\nproperty int x\n\
                    property int y\nproperty int z\nend_header\n1 2 3\n";
        assert!(matches!(
            err(huge),
            FormatError::CountMismatch {
                expected: 1,
                got: 0
            }
        ));
        let bytes = std::fs::read(source()).unwrap();
        let data_start = bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .unwrap()
            + 11;
        let n = declared_vertices(&bytes);
        for cut in (0..data_start + 32).chain((data_start..bytes.len()).step_by(9973)) {
            match read_ply(&bytes[..cut]) {
                Err(FormatError::BadHeader { .. }) => assert!(cut < data_start),
                Err(FormatError::Truncated { expected_bytes, .. }) => {
                    assert_eq!(expected_bytes, n as u64 * 16)
                }
                other => panic!("cut {cut}: {other:?}"),
            }
        }
    }
}
