//! Decoding of the three PCD data layouts into xyz and optional intensity.

use super::{Field, Slot};
use crate::scalar::{bounded_capacity, next_line, parse_ascii, Scalar};
use crate::{lzf, FormatError};

/// Decoded positions and optional intensity.
type Values = (Vec<[f32; 3]>, Option<Vec<f32>>);

/// Decodes `DATA binary_compressed`: `u32` compressed size, `u32` uncompressed size, LZF bytes
/// that expand to the fields one after another (field-major).
pub(super) fn read_compressed(
    body: &[u8],
    fields: &[Field],
    slots: &[Slot; 4],
    n: usize,
) -> Result<Values, FormatError> {
    let word = |at: usize| {
        body.get(at..at + 4)
            .and_then(|b| b.try_into().ok())
            .map(u32::from_le_bytes)
    };
    let (Some(packed), Some(unpacked)) = (word(0), word(4)) else {
        return Err(FormatError::Truncated {
            expected_bytes: 8,
            got_bytes: body.len() as u64,
        });
    };
    let packed_end = (packed as usize).saturating_add(8);
    let src = body.get(8..packed_end).ok_or(FormatError::Truncated {
        expected_bytes: packed_end as u64,
        got_bytes: body.len() as u64,
    })?;
    let row: usize = fields.iter().map(|f| f.size * f.count).sum();
    if n.checked_mul(row) != Some(unpacked as usize) {
        return Err(FormatError::Decompress {
            reason: format!("uncompressed size {unpacked} ≠ {n} points × {row} bytes"),
        });
    }
    let unpacked = lzf::decompress(src, unpacked as usize)?;
    read_binary(&unpacked, fields, slots, n, true)
}

/// Decodes `DATA ascii` rows; `header_lines` is the line number of the DATA line.
pub(super) fn read_ascii(
    body: &[u8],
    fields: &[Field],
    slots: &[Slot; 4],
    n: usize,
    header_lines: usize,
) -> Result<Values, FormatError> {
    // Token column of each field's first element.
    let columns: Vec<usize> = fields
        .iter()
        .scan(0, |c, f| {
            let first = *c;
            *c += f.count;
            Some(first)
        })
        .collect();
    let mut xyz = Vec::with_capacity(bounded_capacity(n, body.len()));
    let mut intensity = slots[3].map(|_| Vec::with_capacity(bounded_capacity(n, body.len())));
    let (mut pos, mut line_no) = (0, header_lines);
    while xyz.len() < n {
        line_no += 1;
        let Some(line) = next_line(body, &mut pos, line_no) else {
            break;
        };
        let tokens: Vec<&str> = line?.split_ascii_whitespace().collect();
        if tokens.is_empty() {
            continue;
        }
        let get = |slot: (usize, Scalar)| {
            parse_ascii(
                tokens.get(columns[slot.0]).copied(),
                line_no,
                &fields[slot.0].name,
            )
        };
        let mut p = [0f32; 3];
        for (k, c) in p.iter_mut().enumerate() {
            *c = slots[k].map_or(Ok(0.0), get)? as f32;
        }
        xyz.push(p);
        if let (Some(v), Some(slot)) = (intensity.as_mut(), slots[3]) {
            v.push(get(slot)? as f32);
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

/// Decodes point-major (`field_major == false`) or field-major binary data.
pub(super) fn read_binary(
    body: &[u8],
    fields: &[Field],
    slots: &[Slot; 4],
    n: usize,
    field_major: bool,
) -> Result<Values, FormatError> {
    let row: usize = fields.iter().map(|f| f.size * f.count).sum();
    let expected = n.saturating_mul(row);
    if body.len() < expected {
        return Err(FormatError::Truncated {
            expected_bytes: expected as u64,
            got_bytes: body.len() as u64,
        });
    }
    let offsets: Vec<usize> = fields
        .iter()
        .scan(0, |o, f| {
            let first = *o;
            *o += f.size * f.count;
            Some(first)
        })
        .collect();
    // Byte position of point `i`'s value of field `k`.
    let at = |k: usize, i: usize| match field_major {
        false => i * row + offsets[k],
        true => offsets[k] * n + i * fields[k].size * fields[k].count,
    };
    let get = |slot: Slot, i: usize| {
        slot.and_then(|(k, s)| body.get(at(k, i)..).and_then(|b| s.read(b, false)))
            .unwrap_or(0.0)
    };
    let xyz = (0..n)
        .map(|i| [0, 1, 2].map(|k| get(slots[k], i) as f32))
        .collect();
    let intensity = slots[3].map(|_| (0..n).map(|i| get(slots[3], i) as f32).collect());
    Ok((xyz, intensity))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use crate::pcd::read_pcd;
    use crate::pcd::tests::{err, livox, pcd};
    use crate::{read_cloud_bytes, Format, FormatError};
    use sitetwin_core::PointCloud;

    #[test]
    fn ascii_with_counts_padding_and_reflectivity() {
        let text = "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z normal _ reflectivity\n\
                    SIZE 8 4 4 4 1 2\nTYPE F F F F U U\nCOUNT 1 1 1 3 1 1\nWIDTH 2\nHEIGHT 1\n\
                    VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n\
                    1.5 2 3 0 0 1 0 7\r\n\n nan -4 5.25 1 1 1 9 65535\n";
        let l = read_pcd(text.as_bytes()).unwrap();
        assert_eq!(l.cloud.xyz[0], [1.5, 2.0, 3.0]);
        assert!(l.cloud.xyz[1][0].is_nan() && !l.cloud.is_valid(1));
        assert_eq!(&l.cloud.xyz[1][1..], &[-4.0, 5.25]);
        assert_eq!(l.cloud.intensity, Some(vec![7.0, 65535.0]));
    }

    #[test]
    fn binary_with_mixed_types_in_an_organized_cloud() {
        // Fields: 2-byte padding, x F8, y F4, z I2, i U1, rgb U4 (skipped); 2 × 2 organized, no POINTS.
        let mut bytes = b"FIELDS _ x y z i rgb\nSIZE 2 8 4 2 1 4\nTYPE U F F I U U\n\
                          COUNT 1 1 1 1 1 1\nWIDTH 2\nHEIGHT 2\nDATA binary\n"
            .to_vec();
        for p in 0..4u8 {
            bytes.extend_from_slice(&[0xee, 0xee]);
            bytes.extend_from_slice(&(f64::from(p) + 0.5).to_le_bytes());
            bytes.extend_from_slice(&(-f32::from(p)).to_le_bytes());
            bytes.extend_from_slice(&(-300i16 * i16::from(p)).to_le_bytes());
            bytes.push(200 + p);
            bytes.extend_from_slice(&[1, 2, 3, 4]);
        }
        let l = read_pcd(&bytes).unwrap();
        assert_eq!(l.source_point_count, 4);
        for p in 0..4u8 {
            let (f, i) = (f32::from(p), usize::from(p));
            assert_eq!(l.cloud.xyz[i], [f + 0.5, -f, -300.0 * f]);
        }
        assert_eq!(l.cloud.intensity, Some(vec![200.0, 201.0, 202.0, 203.0]));
    }

    #[test]
    fn wrong_counts_bad_values_and_short_data() {
        let e = err(&pcd(
            "x y z",
            "4 4 4",
            "F F F",
            "3",
            "ascii",
            "1 2 3\n4 5 6\n",
        ));
        assert!(matches!(
            e,
            FormatError::CountMismatch {
                expected: 3,
                got: 2
            }
        ));
        let e = err(&pcd("x y z", "4 4 4", "F F F", "1", "ascii", "1 2 abc\n"));
        assert!(matches!(e, FormatError::BadValue { line: 8, field, .. } if field == "z"));
        let e = err(&pcd("x y z", "4 4 4", "F F F", "1", "ascii", "1 2\n"));
        assert!(matches!(e, FormatError::BadValue { line: 8, .. }));
        // A header promising a billion points over 12 bytes must fail fast, not allocate.
        let e = err(&pcd(
            "x y z",
            "4 4 4",
            "F F F",
            "1000000000",
            "binary",
            "123456789012",
        ));
        assert!(matches!(
            e,
            FormatError::Truncated {
                expected_bytes: 12_000_000_000,
                got_bytes: 12
            }
        ));
        let e = err(&pcd(
            "x y z",
            "4 4 4",
            "F F F",
            "2",
            "binary_compressed",
            "\x01\x00",
        ));
        assert!(matches!(
            e,
            FormatError::Truncated {
                expected_bytes: 8,
                ..
            }
        ));
        let compressed =
            crate::write_pcd_binary_compressed(&PointCloud::from_xyz(vec![[1.0; 3]; 4]));
        let mut wrong_size = compressed.clone();
        let body = compressed
            .windows(18)
            .position(|w| w == b"binary_compressed\n");
        let at = body.unwrap() + 18 + 4;
        wrong_size[at] ^= 1; // uncompressed size no longer 4 × 12
        assert!(matches!(err(&wrong_size), FormatError::Decompress { .. }));
        let mut corrupt = compressed.clone();
        let last = corrupt.len() - 1;
        corrupt[last - 1] = 0xff; // a back-reference far before the start
        assert!(matches!(
            err(&corrupt),
            FormatError::Decompress { .. } | FormatError::Truncated { .. }
        ));
    }

    #[test]
    fn truncated_livox_never_panics() {
        let bytes = std::fs::read(livox()).unwrap();
        let header_len = bytes
            .windows(12)
            .position(|w| w == b"DATA binary\n")
            .unwrap()
            + 12;
        let data_end = header_len + 115_385 * 16;
        for cut in (0..header_len + 64).chain((header_len..bytes.len()).step_by(4999)) {
            match read_cloud_bytes(&bytes[..cut], Format::Pcd) {
                Ok(l) => assert!(cut >= data_end && l.cloud.len() == 115_385, "cut {cut}"),
                Err(FormatError::BadHeader { .. }) => assert!(cut < header_len, "cut {cut}"),
                Err(FormatError::Truncated {
                    expected_bytes,
                    got_bytes,
                }) => {
                    assert_eq!(
                        (expected_bytes, got_bytes),
                        (115_385 * 16, cut.saturating_sub(header_len) as u64)
                    )
                }
                Err(e) => panic!("cut {cut}: unexpected {e:?}"),
            }
        }
        // The same for the compressed encoding, plus flipped bytes in its LZF stream.
        let cloud = read_pcd(&bytes).unwrap().cloud;
        let packed = crate::write_pcd_binary_compressed(&cloud);
        for cut in (0..packed.len()).step_by(3001) {
            assert!(read_pcd(&packed[..cut]).is_err(), "cut {cut}");
        }
        for at in (header_len + 8..packed.len()).step_by(7919) {
            let mut bad = packed.clone();
            bad[at] ^= 0x5a;
            let _ = read_pcd(&bad); // any result but a panic
        }
    }
}
