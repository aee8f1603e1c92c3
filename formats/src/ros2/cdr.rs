//! Little-endian plain CDR (XCDR1), the wire format of ROS 2 messages in rosbag2.
//!
//! A message is the 4-byte encapsulation header `00 01 00 00` (CDR, little endian, no options)
//! followed by its fields in declaration order. Every primitive is aligned to its own size (8 at
//! most), counted from the first byte after the header. Strings are a `u32` length that includes
//! the terminating NUL, the UTF-8 bytes and the NUL; sequences are a `u32` element count and the
//! elements; fixed arrays are the elements alone.

/// The encapsulation header of little-endian plain CDR.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The encapsulation header of big-endian plain CDR (read, never written).
pub const CDR_BE_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// Why CDR bytes could not be decoded. Offsets count from the start of the buffer, header
/// included.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// The first four bytes are neither `00 01 00 00` nor `00 00 00 00` (or there are fewer).
    #[error("not plain CDR: encapsulation header {got:02x?}")]
    BadEncapsulation {
        /// The header bytes found.
        got: Vec<u8>,
    },
    /// The buffer ends before a value does.
    #[error("CDR truncated at byte {offset}: need {needed} more bytes, {available} left")]
    Truncated {
        /// Where the value (or its alignment padding) starts.
        offset: usize,
        /// Bytes the value needs.
        needed: usize,
        /// Bytes left in the buffer.
        available: usize,
    },
    /// A string lacks its NUL, has length zero, or is not UTF-8.
    #[error("bad CDR string at byte {offset}: {reason}")]
    BadString {
        /// Where the string's length prefix starts.
        offset: usize,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A sequence count promises more elements than the remaining bytes can hold.
    #[error(
        "CDR sequence at byte {offset} claims {count} elements but only {available} bytes remain"
    )]
    SequenceTooLong {
        /// Where the count starts.
        offset: usize,
        /// The count read.
        count: u32,
        /// Bytes left after the count.
        available: usize,
    },
    /// A `bool` byte other than 0 or 1.
    #[error("bad CDR bool {value} at byte {offset}")]
    BadBool {
        /// Where the byte is.
        offset: usize,
        /// The byte found.
        value: u8,
    },
}

/// Builds one CDR message: header first, then values with their alignment padding.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

macro_rules! put {
    ($($name:ident: $ty:ty),* $(,)?) => {$(
        #[doc = concat!("Writes a `", stringify!($ty), "`, aligned to its size.")]
        pub fn $name(&mut self, value: $ty) {
            self.align(std::mem::size_of::<$ty>());
            self.buf.extend_from_slice(&value.to_le_bytes());
        }
    )*};
}

impl CdrWriter {
    /// A writer holding just the encapsulation header.
    pub fn new() -> Self {
        CdrWriter {
            buf: CDR_LE_HEADER.to_vec(),
        }
    }

    /// Pads with zeros until the position after the header is a multiple of `n`.
    pub fn align(&mut self, n: usize) {
        while !(self.buf.len() - CDR_LE_HEADER.len()).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    put!(u8: u8, i8: i8, u16: u16, i16: i16, u32: u32, i32: i32);
    put!(u64: u64, i64: i64, f32: f32, f64: f64);

    /// Writes a `bool` as one byte, 0 or 1.
    pub fn bool(&mut self, value: bool) {
        self.buf.push(u8::from(value));
    }

    /// Writes a string: `u32` length including the NUL, the bytes, the NUL.
    pub fn string(&mut self, value: &str) {
        self.seq_len(value.len() + 1);
        self.buf.extend_from_slice(value.as_bytes());
        self.buf.push(0);
    }

    /// Writes a sequence's element count as `u32`.
    ///
    /// # Panics
    /// When `len` exceeds `u32::MAX`: CDR cannot express it, and such a message (16 GiB of
    /// bytes at least) is a caller bug, not data.
    pub fn seq_len(&mut self, len: usize) {
        let len = u32::try_from(len).expect("CDR sequence longer than u32::MAX elements");
        self.u32(len);
    }

    /// Writes raw bytes with no count or alignment (the body of a `uint8[]`).
    pub fn bytes(&mut self, value: &[u8]) {
        self.buf.extend_from_slice(value);
    }

    /// The finished message, header included.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads one CDR message, checking every length against the bytes that remain.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    buf: &'a [u8],
    pos: usize,
    big_endian: bool,
}

macro_rules! get {
    ($($name:ident: $ty:ty),* $(,)?) => {$(
        #[doc = concat!("Reads a `", stringify!($ty), "`, aligned to its size.")]
        pub fn $name(&mut self) -> Result<$ty, CdrError> {
            const N: usize = std::mem::size_of::<$ty>();
            self.align(N)?;
            let mut raw = [0u8; N];
            raw.copy_from_slice(self.take(N)?);
            Ok(match self.big_endian {
                true => <$ty>::from_be_bytes(raw),
                false => <$ty>::from_le_bytes(raw),
            })
        }
    )*};
}

impl<'a> CdrReader<'a> {
    /// A reader positioned after the encapsulation header: `00 01 00 00` (little-endian CDR, what
    /// ROS 2 middlewares write) or `00 00 00 00` (big-endian CDR, which readers must accept).
    pub fn new(buf: &'a [u8]) -> Result<Self, CdrError> {
        match buf.get(..4) {
            Some(h) if h == CDR_LE_HEADER => Ok(CdrReader {
                buf,
                pos: 4,
                big_endian: false,
            }),
            Some(h) if h == CDR_BE_HEADER => Ok(CdrReader {
                buf,
                pos: 4,
                big_endian: true,
            }),
            _ => Err(CdrError::BadEncapsulation {
                got: buf.iter().take(4).copied().collect(),
            }),
        }
    }

    /// Bytes not yet read.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    /// Skips padding until the position after the header is a multiple of `n`.
    pub fn align(&mut self, n: usize) -> Result<(), CdrError> {
        let pad = (n - (self.pos - CDR_LE_HEADER.len()) % n) % n;
        self.take(pad).map(|_| ())
    }

    /// The next `n` bytes, raw.
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], CdrError> {
        let out = self
            .buf
            .get(self.pos..)
            .and_then(|rest| rest.get(..n))
            .ok_or(CdrError::Truncated {
                offset: self.pos,
                needed: n,
                available: self.remaining(),
            })?;
        self.pos += n;
        Ok(out)
    }

    get!(u8: u8, i8: i8, u16: u16, i16: i16, u32: u32, i32: i32);
    get!(u64: u64, i64: i64, f32: f32, f64: f64);

    /// Reads a `bool` byte, which must be 0 or 1.
    pub fn bool(&mut self) -> Result<bool, CdrError> {
        let offset = self.pos;
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            value => Err(CdrError::BadBool { offset, value }),
        }
    }

    /// Reads a string: `u32` length including the NUL, the bytes, the NUL.
    pub fn string(&mut self) -> Result<String, CdrError> {
        self.align(4)?;
        let offset = self.pos;
        let bad = |reason| CdrError::BadString { offset, reason };
        let len = self.u32()? as usize;
        let body = self.take(len)?;
        let (nul, text) = body.split_last().ok_or(bad("length 0 leaves no NUL"))?;
        if *nul != 0 {
            return Err(bad("no terminating NUL"));
        }
        let text = std::str::from_utf8(text).map_err(|_| bad("not UTF-8"))?;
        Ok(text.to_owned())
    }

    /// Reads a sequence count and checks that `count * min_element_bytes` bytes remain, so a
    /// corrupt count cannot make the caller allocate unbounded memory.
    pub fn seq_len(&mut self, min_element_bytes: usize) -> Result<usize, CdrError> {
        self.align(4)?;
        let offset = self.pos;
        let count = self.u32()?;
        let available = self.remaining();
        if (count as usize).saturating_mul(min_element_bytes) > available {
            return Err(CdrError::SequenceTooLong {
                offset,
                count,
                available,
            });
        }
        Ok(count as usize)
    }
}

/// A type that writes itself into and reads itself from CDR, field by field.
pub trait CdrSerde: Sized {
    /// Appends the fields, in declaration order, to `w`.
    fn write_cdr(&self, w: &mut CdrWriter);
    /// Reads the fields, in declaration order, from `r`.
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError>;
}

impl CdrSerde for String {
    fn write_cdr(&self, w: &mut CdrWriter) {
        w.string(self);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        r.string()
    }
}

impl CdrSerde for f64 {
    fn write_cdr(&self, w: &mut CdrWriter) {
        w.f64(*self);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        r.f64()
    }
}

impl<const N: usize> CdrSerde for [f64; N] {
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.iter().for_each(|v| w.f64(*v));
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = r.f64()?;
        }
        Ok(out)
    }
}

/// Writes a sequence: count, then each element.
pub fn write_seq<T: CdrSerde>(w: &mut CdrWriter, items: &[T]) {
    w.seq_len(items.len());
    items.iter().for_each(|item| item.write_cdr(w));
}

/// Reads a sequence whose elements each take at least `min_element_bytes` on the wire.
pub fn read_seq<T: CdrSerde>(
    r: &mut CdrReader<'_>,
    min_element_bytes: usize,
) -> Result<Vec<T>, CdrError> {
    let n = r.seq_len(min_element_bytes)?;
    (0..n).map(|_| T::read_cdr(r)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_after_the_header() {
        let mut w = CdrWriter::new();
        w.u8(7);
        w.f64(1.0);
        w.u16(2);
        w.string("ab");
        let bytes = w.finish();
        let mut expected = vec![0, 1, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0];
        expected.extend_from_slice(&1.0f64.to_le_bytes());
        expected.extend_from_slice(&[2, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0]);
        assert_eq!(bytes, expected);
        let mut r = CdrReader::new(&bytes).expect("header");
        assert_eq!(r.u8(), Ok(7));
        assert_eq!(r.f64(), Ok(1.0));
        assert_eq!(r.u16(), Ok(2));
        assert_eq!(r.string().as_deref(), Ok("ab"));
        assert_eq!(r.remaining(), 0);
    }

    #[test]
    fn big_endian_cdr_is_read_with_the_same_alignment() {
        // u8 7, pad to 8, f64 1.0, u16 2, pad to 4, string "ab": big-endian bytes.
        let mut bytes = CDR_BE_HEADER.to_vec();
        bytes.extend_from_slice(&[7, 0, 0, 0, 0, 0, 0, 0]);
        bytes.extend_from_slice(&1.0f64.to_be_bytes());
        bytes.extend_from_slice(&[0, 2, 0, 0, 0, 0, 0, 3, b'a', b'b', 0]);
        let mut r = CdrReader::new(&bytes).expect("header");
        assert_eq!(r.u8(), Ok(7));
        assert_eq!(r.f64(), Ok(1.0));
        assert_eq!(r.u16(), Ok(2));
        assert_eq!(r.string().as_deref(), Ok("ab"));
        assert_eq!(r.remaining(), 0);
    }

    #[test]
    fn malformed_input_gives_typed_errors() {
        assert!(matches!(
            CdrReader::new(&[0, 2, 0, 0]),
            Err(CdrError::BadEncapsulation { .. })
        ));
        assert!(matches!(
            CdrReader::new(&[0, 1]),
            Err(CdrError::BadEncapsulation { .. })
        ));
        let mut r = CdrReader::new(&[0, 1, 0, 0, 1, 2]).expect("header");
        assert_eq!(
            r.u32(),
            Err(CdrError::Truncated {
                offset: 4,
                needed: 4,
                available: 2
            })
        );
        // A count of 2^32-1 doubles in 4 bytes is refused before allocating.
        let mut r = CdrReader::new(&[0, 1, 0, 0, 255, 255, 255, 255]).expect("header");
        assert!(matches!(
            read_seq::<f64>(&mut r, 8),
            Err(CdrError::SequenceTooLong { offset: 4, .. })
        ));
        let mut r = CdrReader::new(&[0, 1, 0, 0, 2, 0, 0, 0, b'a', b'b']).expect("header");
        assert!(matches!(
            r.string(),
            Err(CdrError::BadString { offset: 4, .. })
        ));
        let mut r = CdrReader::new(&[0, 1, 0, 0, 2]).expect("header");
        assert_eq!(
            r.bool(),
            Err(CdrError::BadBool {
                offset: 4,
                value: 2
            })
        );
    }
}
