//! LZF (liblzf) compression as used by PCD `DATA binary_compressed`.
//!
//! Stream format: a control byte `c`. If `c < 32`, `c + 1` literal bytes follow. Otherwise it is a
//! back-reference of length `(c >> 5) + 2` (when `c >> 5 == 7`, the next byte is added to the
//! length), at distance `((c & 0x1f) << 8 | next byte) + 1` before the current output position.

use crate::FormatError;

const MAX_LITERAL: usize = 32;
const MAX_OFFSET: usize = 1 << 13;
const MAX_MATCH: usize = 7 + 255 + 2;
const HASH_LOG: u32 = 14;

/// Decompresses `input`, which must expand to exactly `expected_len` bytes.
pub(crate) fn decompress(input: &[u8], expected_len: usize) -> Result<Vec<u8>, FormatError> {
    let err = |at: usize, what: &str| FormatError::Decompress {
        reason: format!("LZF: {what} at compressed byte {at}"),
    };
    // LZF expands at most ~88x, so a lying size cannot make us reserve absurd memory.
    let mut out = Vec::with_capacity(expected_len.min(input.len().saturating_mul(90)));
    let mut i = 0;
    while let Some(&ctrl) = input.get(i) {
        let start = i;
        i += 1;
        let ctrl = usize::from(ctrl);
        if ctrl < MAX_LITERAL {
            let lit = input
                .get(i..i + ctrl + 1)
                .ok_or_else(|| err(start, "literal run past end of input"))?;
            if out.len() + lit.len() > expected_len {
                return Err(err(start, "output larger than declared size"));
            }
            out.extend_from_slice(lit);
            i += ctrl + 1;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                len += usize::from(*input.get(i).ok_or_else(|| err(start, "truncated length"))?);
                i += 1;
            }
            let low = usize::from(*input.get(i).ok_or_else(|| err(start, "truncated offset"))?);
            i += 1;
            let dist = ((ctrl & 0x1f) << 8 | low) + 1;
            let len = len + 2;
            let from = out
                .len()
                .checked_sub(dist)
                .ok_or_else(|| err(start, "back-reference before start of output"))?;
            if out.len() + len > expected_len {
                return Err(err(start, "output larger than declared size"));
            }
            for k in from..from + len {
                let b = out[k]; // k < out.len(): the copy source always trails the write position
                out.push(b);
            }
        }
    }
    if out.len() != expected_len {
        return Err(FormatError::Decompress {
            reason: format!(
                "LZF: expanded to {} bytes, header declares {expected_len}",
                out.len()
            ),
        });
    }
    Ok(out)
}

/// Compresses `input` into an LZF stream that [`decompress`] (and liblzf) can read.
pub(crate) fn compress(input: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(input.len() / 2 + 16);
    let mut table = vec![usize::MAX; 1 << HASH_LOG];
    let hash = |p: usize| {
        let v = u32::from(input[p]) << 16 | u32::from(input[p + 1]) << 8 | u32::from(input[p + 2]);
        (v.wrapping_mul(2_654_435_761) >> (32 - HASH_LOG)) as usize
    };
    let mut lit_start = 0;
    let mut i = 0;
    while i + 2 < input.len() {
        let h = hash(i);
        let r = table[h];
        table[h] = i;
        if r != usize::MAX && i - r <= MAX_OFFSET && input[r..r + 3] == input[i..i + 3] {
            let max = MAX_MATCH.min(input.len() - i);
            let mut len = 3;
            while len < max && input[r + len] == input[i + len] {
                len += 1;
            }
            flush_literals(&mut out, &input[lit_start..i]);
            let off = i - r - 1;
            let code = len - 2;
            if code < 7 {
                out.push(((code << 5) | (off >> 8)) as u8);
            } else {
                out.push(((7 << 5) | (off >> 8)) as u8);
                out.push((code - 7) as u8);
            }
            out.push((off & 0xff) as u8);
            i += len;
            lit_start = i;
        } else {
            i += 1;
        }
    }
    flush_literals(&mut out, &input[lit_start..]);
    out
}

fn flush_literals(out: &mut Vec<u8>, mut lit: &[u8]) {
    while !lit.is_empty() {
        let n = lit.len().min(MAX_LITERAL);
        out.push((n - 1) as u8);
        out.extend_from_slice(&lit[..n]);
        lit = &lit[n..];
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_mixed_data() {
        let mut data: Vec<u8> = (0..5000u32).map(|i| (i * 7 % 13) as u8).collect();
        data.extend(std::iter::repeat_n(42u8, 3000));
        data.extend((0..3000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8));
        let packed = compress(&data);
        assert!(packed.len() < data.len());
        assert_eq!(decompress(&packed, data.len()).unwrap(), data);
        for small in [&[][..], &[1][..], &[1, 2][..], &[9, 9, 9, 9][..]] {
            assert_eq!(decompress(&compress(small), small.len()).unwrap(), small);
        }
    }

    #[test]
    fn corrupt_streams_are_errors() {
        // Back-reference before any output.
        assert!(matches!(
            decompress(&[0x20, 0x00], 3),
            Err(FormatError::Decompress { .. })
        ));
        // Literal run longer than the input.
        assert!(matches!(
            decompress(&[5, 1, 2], 6),
            Err(FormatError::Decompress { .. })
        ));
        // Wrong declared size, both directions.
        let packed = compress(b"hello hello hello");
        assert!(decompress(&packed, 16).is_err());
        assert!(decompress(&packed, 18).is_err());
    }
}
