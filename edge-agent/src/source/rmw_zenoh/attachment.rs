//! The attachment rmw_zenoh puts on every published sample: who sent it, when, and its number.
//!
//! `attachement_data_t::serialize_to_zbytes` in rmw_zenoh's
//! `rmw_zenoh_cpp/src/detail/attachment_helpers.cpp` writes, with zenoh-c's `ze_serializer`
//! (the zenoh-ext serialization format, `zenoh-ext/src/serialization.rs`):
//!
//! | field | encoding |
//! | --- | --- |
//! | `"sequence_number"` | string: LEB128 length, UTF-8 bytes |
//! | sequence number | `i64` little endian; 1 for a publisher's first message, +1 per publish |
//! | `"source_timestamp"` | string |
//! | source timestamp | `i64` little endian, ns since the Unix epoch (publisher's clock) |
//! | `"source_gid"` | string |
//! | publisher GID | byte buffer: LEB128 length, then `RMW_GID_STORAGE_SIZE` bytes |
//!
//! `RMW_GID_STORAGE_SIZE` is 16 from Iron on (Jazzy) and 24 on Humble, so both lengths are read.

/// The longest publisher id read (Humble's `RMW_GID_STORAGE_SIZE`).
pub const MAX_GID_LEN: usize = 24;

/// One sample's attachment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// The publisher's message number.
    pub sequence_number: i64,
    /// When it was published, ns since the Unix epoch.
    pub source_timestamp_ns: i64,
    /// The publisher's GID, zero-padded to [`MAX_GID_LEN`].
    pub gid: [u8; MAX_GID_LEN],
    /// How many bytes of `gid` were sent (16 on Jazzy, 24 on Humble).
    pub gid_len: usize,
}

/// Why an attachment could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AttachmentError {
    /// The sample carries no attachment.
    #[error("no attachment (not an rmw_zenoh publisher?)")]
    Missing,
    /// The bytes end before a field does.
    #[error("attachment truncated in {field}")]
    Truncated {
        /// The field being read.
        field: &'static str,
    },
    /// A field name is not the one expected at its place.
    #[error("attachment field {got:?} where {expected:?} belongs")]
    UnexpectedField {
        /// What was found.
        got: String,
        /// What rmw_zenoh writes there.
        expected: &'static str,
    },
    /// The GID is longer than any rmw writes, or empty.
    #[error("attachment source_gid of {0} bytes")]
    GidLength(usize),
}

impl Attachment {
    /// The attachment as rmw_zenoh serialises it.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(64);
        put_bytes(&mut out, b"sequence_number");
        out.extend_from_slice(&self.sequence_number.to_le_bytes());
        put_bytes(&mut out, b"source_timestamp");
        out.extend_from_slice(&self.source_timestamp_ns.to_le_bytes());
        put_bytes(&mut out, b"source_gid");
        put_bytes(&mut out, &self.gid[..self.gid_len.min(MAX_GID_LEN)]);
        out
    }

    /// Reads an attachment.
    ///
    /// # Errors
    /// [`AttachmentError`] naming the field that is missing or malformed.
    pub fn decode(bytes: &[u8]) -> Result<Self, AttachmentError> {
        let mut r = Reader { bytes, pos: 0 };
        r.expect_name("sequence_number")?;
        let sequence_number = r.i64("sequence_number")?;
        r.expect_name("source_timestamp")?;
        let source_timestamp_ns = r.i64("source_timestamp")?;
        r.expect_name("source_gid")?;
        let id = r.bytes("source_gid")?;
        if id.is_empty() || id.len() > MAX_GID_LEN {
            return Err(AttachmentError::GidLength(id.len()));
        }
        let mut gid = [0; MAX_GID_LEN];
        gid[..id.len()].copy_from_slice(id);
        Ok(Self {
            sequence_number,
            source_timestamp_ns,
            gid,
            gid_len: id.len(),
        })
    }
}

/// A LEB128 length, then the bytes.
fn put_bytes(out: &mut Vec<u8>, bytes: &[u8]) {
    let mut n = bytes.len();
    while n >= 0x80 {
        out.push((n as u8 & 0x7f) | 0x80);
        n >>= 7;
    }
    out.push(n as u8);
    out.extend_from_slice(bytes);
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], AttachmentError> {
        let end = self.pos.checked_add(n);
        let out = end
            .and_then(|end| self.bytes.get(self.pos..end))
            .ok_or(AttachmentError::Truncated { field })?;
        self.pos += n;
        Ok(out)
    }

    fn len(&mut self, field: &'static str) -> Result<usize, AttachmentError> {
        let mut n: u64 = 0;
        for shift in (0..64).step_by(7) {
            let b = self.take(1, field)?[0];
            n |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return usize::try_from(n).map_err(|_| AttachmentError::Truncated { field });
            }
        }
        Err(AttachmentError::Truncated { field })
    }

    fn bytes(&mut self, field: &'static str) -> Result<&'a [u8], AttachmentError> {
        let n = self.len(field)?;
        self.take(n, field)
    }

    fn i64(&mut self, field: &'static str) -> Result<i64, AttachmentError> {
        let b = self.take(8, field)?;
        let mut le = [0; 8];
        le.copy_from_slice(b);
        Ok(i64::from_le_bytes(le))
    }

    fn expect_name(&mut self, expected: &'static str) -> Result<(), AttachmentError> {
        let got = self.bytes(expected)?;
        match got == expected.as_bytes() {
            true => Ok(()),
            false => Err(AttachmentError::UnexpectedField {
                got: String::from_utf8_lossy(got).into_owned(),
                expected,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(gid_len: usize) -> Attachment {
        let mut gid = [0; MAX_GID_LEN];
        for (i, b) in gid.iter_mut().take(gid_len).enumerate() {
            *b = i as u8 + 1;
        }
        Attachment {
            sequence_number: 42,
            source_timestamp_ns: 1_700_000_000_123_456_789,
            gid,
            gid_len,
        }
    }

    #[test]
    fn the_layout_is_zenoh_ext_strings_le_i64s_and_a_gid_buffer() {
        let bytes = sample(16).encode();
        assert_eq!(bytes[0], 15);
        assert_eq!(&bytes[1..16], b"sequence_number");
        assert_eq!(&bytes[16..24], &42i64.to_le_bytes());
        assert_eq!(bytes[24], 16);
        assert_eq!(&bytes[25..41], b"source_timestamp");
        assert_eq!(bytes[49], 10);
        assert_eq!(bytes[60], 16, "the GID's length");
        assert_eq!(bytes.len(), 61 + 16);
        for len in [16, 24] {
            assert_eq!(Attachment::decode(&sample(len).encode()), Ok(sample(len)));
        }
    }

    #[test]
    fn malformed_attachments_name_their_fault() {
        let bytes = sample(16).encode();
        assert_eq!(
            Attachment::decode(&bytes[..30]),
            Err(AttachmentError::Truncated {
                field: "source_timestamp"
            })
        );
        let mut renamed = bytes.clone();
        renamed[1] = b'S';
        assert!(matches!(
            Attachment::decode(&renamed),
            Err(AttachmentError::UnexpectedField { .. })
        ));
        assert!(Attachment::decode(&[0xff; 12]).is_err());
    }
}
