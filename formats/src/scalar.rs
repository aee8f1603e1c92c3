//! Scalar field types shared by the PCD and PLY readers, and helpers for reading header lines.

use crate::FormatError;

/// A fixed-size numeric type a point field can be stored as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Scalar {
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
    /// Size of one value in bytes.
    pub(crate) fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    /// Decodes one value from the start of `b`; `None` if `b` is too short.
    pub(crate) fn read(self, b: &[u8], big_endian: bool) -> Option<f64> {
        fn arr<const N: usize>(b: &[u8], big_endian: bool) -> Option<[u8; N]> {
            let mut a: [u8; N] = b.get(..N)?.try_into().ok()?;
            if big_endian {
                a.reverse();
            }
            Some(a)
        }
        Some(match self {
            Scalar::I8 => f64::from(i8::from_le_bytes(arr(b, big_endian)?)),
            Scalar::U8 => f64::from(*b.first()?),
            Scalar::I16 => f64::from(i16::from_le_bytes(arr(b, big_endian)?)),
            Scalar::U16 => f64::from(u16::from_le_bytes(arr(b, big_endian)?)),
            Scalar::I32 => f64::from(i32::from_le_bytes(arr(b, big_endian)?)),
            Scalar::U32 => f64::from(u32::from_le_bytes(arr(b, big_endian)?)),
            Scalar::F32 => f64::from(f32::from_le_bytes(arr(b, big_endian)?)),
            Scalar::F64 => f64::from_le_bytes(arr(b, big_endian)?),
        })
    }
}

/// Splits the next `\n`-terminated line off `bytes` starting at `*pos`, advancing `*pos` past it.
///
/// Returns `None` at the end of input. A trailing `\r` is removed; invalid UTF-8 becomes an error
/// naming `line`.
pub(crate) fn next_line<'a>(
    bytes: &'a [u8],
    pos: &mut usize,
    line: usize,
) -> Option<Result<&'a str, FormatError>> {
    let rest = bytes.get(*pos..).filter(|r| !r.is_empty())?;
    let len = rest.iter().position(|&b| b == b'\n');
    let raw = &rest[..len.unwrap_or(rest.len())];
    *pos += len.map_or(rest.len(), |l| l + 1);
    let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
    Some(
        std::str::from_utf8(raw).map_err(|_| FormatError::BadHeader {
            line,
            reason: "header line is not valid UTF-8 text".into(),
        }),
    )
}

/// Parses one ASCII number of a data row, naming the line and field on failure.
pub(crate) fn parse_ascii(
    token: Option<&str>,
    line: usize,
    field: &str,
) -> Result<f64, FormatError> {
    let token = token.ok_or_else(|| FormatError::BadValue {
        line,
        field: field.to_string(),
        reason: "row has too few values".into(),
    })?;
    token.parse::<f64>().map_err(|_| FormatError::BadValue {
        line,
        field: field.to_string(),
        reason: format!("`{token}` is not a number"),
    })
}

/// Capacity to reserve for `declared` points when the input holds `available` bytes, so that a
/// lying header cannot make us allocate far more than the file could contain.
pub(crate) fn bounded_capacity(declared: usize, available: usize) -> usize {
    declared.min(available / 2 + 1)
}
