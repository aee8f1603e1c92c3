//! Pieces of a `CloudFrame` too large to send whole, so one big frame is many bounded messages.

use crate::convert::wire_message;
use crate::{pb, ProtoError, SCHEMA_MAJOR, SCHEMA_MINOR};

/// Most chunks one frame may have (with 256 KiB chunks: 1 GiB frames).
pub const MAX_CHUNKS: u32 = 4096;

/// One piece of an encoded `CloudFrame`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CloudChunk {
    /// Site name.
    pub site: String,
    /// Source (edge) name.
    pub source: String,
    /// The frame's seq.
    pub seq: u64,
    /// The frame's `sent_unix_ns`: chunks of one send share it, a resend has a new one.
    pub sent_unix_ns: i64,
    /// Index of this chunk, `< count`.
    pub index: u32,
    /// Chunks of the frame, `1..=MAX_CHUNKS`.
    pub count: u32,
    /// Size of the whole encoded frame, bytes.
    pub frame_bytes: u64,
    /// This chunk's bytes.
    pub data: Vec<u8>,
}

/// Splits an encoded `CloudFrame` (`seq`, `sent_unix_ns` as in it) into chunks of at most `chunk_bytes`.
pub fn split_frame(
    site: &str,
    source: &str,
    seq: u64,
    sent_unix_ns: i64,
    frame: &[u8],
    chunk_bytes: usize,
) -> Vec<CloudChunk> {
    let pieces: Vec<&[u8]> = frame.chunks(chunk_bytes.max(1)).collect();
    let count = pieces.len() as u32;
    pieces
        .into_iter()
        .enumerate()
        .map(|(i, data)| CloudChunk {
            site: site.to_string(),
            source: source.to_string(),
            seq,
            sent_unix_ns,
            index: i as u32,
            count,
            frame_bytes: frame.len() as u64,
            data: data.to_vec(),
        })
        .collect()
}

impl From<&CloudChunk> for pb::CloudChunk {
    fn from(c: &CloudChunk) -> Self {
        pb::CloudChunk {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: c.site.clone(),
            source: c.source.clone(),
            seq: c.seq,
            sent_unix_ns: c.sent_unix_ns,
            index: c.index,
            count: c.count,
            frame_bytes: c.frame_bytes,
            data: c.data.clone(),
        }
    }
}

impl TryFrom<pb::CloudChunk> for CloudChunk {
    type Error = ProtoError;

    fn try_from(m: pb::CloudChunk) -> Result<Self, ProtoError> {
        let invalid = |field, reason: String| ProtoError::InvalidField {
            message: "CloudChunk",
            field,
            reason,
        };
        if m.count == 0 || m.count > MAX_CHUNKS {
            return Err(invalid(
                "count",
                format!("{} not in 1..={MAX_CHUNKS}", m.count),
            ));
        }
        if m.index >= m.count {
            return Err(invalid("index", format!("{} of {}", m.index, m.count)));
        }
        if m.data.len() as u64 > m.frame_bytes {
            return Err(invalid(
                "data",
                format!("{} bytes in a frame of {}", m.data.len(), m.frame_bytes),
            ));
        }
        Ok(Self {
            site: m.site,
            source: m.source,
            seq: m.seq,
            sent_unix_ns: m.sent_unix_ns,
            index: m.index,
            count: m.count,
            frame_bytes: m.frame_bytes,
            data: m.data,
        })
    }
}
wire_message!(CloudChunk, pb::CloudChunk, "CloudChunk");

#[cfg(test)]
mod tests {
    use super::*;
    use crate::WireMessage;

    #[test]
    fn chunks_concatenate_to_the_frame_and_round_trip() {
        let frame: Vec<u8> = (0..10_000u32).map(|i| (i % 251) as u8).collect();
        let chunks = split_frame("s", "e", 7, 99, &frame, 4096);
        assert_eq!(chunks.len(), 3);
        let mut joined = Vec::new();
        for c in &chunks {
            let back = CloudChunk::decode(&c.encode());
            assert_eq!(back.as_ref().ok(), Some(c));
            assert!(c.data.len() <= 4096 && c.count == 3 && c.frame_bytes == 10_000);
            joined.extend_from_slice(&c.data);
        }
        assert_eq!(joined, frame);
    }

    #[test]
    fn impossible_chunk_numbers_are_rejected() {
        let mut c = split_frame("s", "e", 0, 0, b"abc", 2)[1].clone();
        c.index = 2;
        assert!(CloudChunk::decode(&c.encode()).is_err());
        c.index = 0;
        c.count = 0;
        assert!(CloudChunk::decode(&c.encode()).is_err());
        c.count = 2;
        c.frame_bytes = 0;
        assert!(CloudChunk::decode(&c.encode()).is_err());
    }
}
