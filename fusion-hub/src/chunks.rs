//! Reassembly of `CloudChunk`s into encoded `CloudFrame`s, with a bound on the memory it holds.
//!
//! Chunks are grouped by (source, seq, `sent_unix_ns`): a resend is a new group, so pieces of two sends
//! (which differ in their send stamps) are never mixed. A group is dropped when it completes, when its seq
//! is already delivered, or — oldest first, logged at WARN and counted — when the groups together exceed
//! [`MAX_REASSEMBLY_BYTES`]; the edge resends what the hub does not acknowledge.

use sitetwin_proto::msg::CloudChunk;
use std::collections::HashMap;

/// Bytes of incomplete frames held at most, all sources together.
pub const MAX_REASSEMBLY_BYTES: u64 = 128 << 20;

type Key = (String, u64, i64);

#[derive(Debug)]
struct Partial {
    frame_bytes: u64,
    parts: Vec<Option<Vec<u8>>>,
    have: usize,
    bytes: u64,
    arrival: u64,
}

/// Incomplete frames by source, seq and send.
#[derive(Debug, Default)]
pub struct Reassembly {
    partial: HashMap<Key, Partial>,
    bytes: u64,
    arrivals: u64,
    /// Incomplete frames dropped to stay within the memory bound.
    pub evicted: u64,
}

impl Reassembly {
    /// Adds a chunk; returns the whole encoded frame when this chunk completes it. A chunk that does not
    /// fit its group (count or size differ) or a frame over the bound is an error (the group is dropped).
    pub fn add(&mut self, chunk: CloudChunk) -> Result<Option<Vec<u8>>, String> {
        if chunk.frame_bytes > MAX_REASSEMBLY_BYTES {
            return Err(format!(
                "frame of {} bytes is over the reassembly bound",
                chunk.frame_bytes
            ));
        }
        let key = (chunk.source.clone(), chunk.seq, chunk.sent_unix_ns);
        self.arrivals += 1;
        let arrival = self.arrivals;
        let partial = self.partial.entry(key.clone()).or_insert_with(|| Partial {
            frame_bytes: chunk.frame_bytes,
            parts: vec![None; chunk.count as usize],
            have: 0,
            bytes: 0,
            arrival,
        });
        if partial.parts.len() != chunk.count as usize || partial.frame_bytes != chunk.frame_bytes {
            self.remove(&key);
            return Err(format!(
                "chunk {} of {} does not match its frame's other chunks",
                chunk.index, chunk.count
            ));
        }
        let Some(slot) = partial.parts.get_mut(chunk.index as usize) else {
            return Err(format!("chunk index {} of {}", chunk.index, chunk.count));
        };
        if slot.is_none() {
            partial.have += 1;
            partial.bytes += chunk.data.len() as u64;
            self.bytes += chunk.data.len() as u64;
            *slot = Some(chunk.data);
        }
        if partial.have == partial.parts.len() {
            let frame_bytes = partial.frame_bytes;
            let Some(done) = self.remove(&key) else {
                return Ok(None);
            };
            let frame: Vec<u8> = done.parts.into_iter().flatten().flatten().collect();
            if frame.len() as u64 != frame_bytes {
                return Err(format!(
                    "chunks add up to {} bytes, not {frame_bytes}",
                    frame.len()
                ));
            }
            return Ok(Some(frame));
        }
        while self.bytes > MAX_REASSEMBLY_BYTES {
            let oldest = self
                .partial
                .iter()
                .min_by_key(|(_, p)| p.arrival)
                .map(|(k, _)| k.clone());
            let Some(oldest) = oldest else { break };
            tracing::warn!(source = %oldest.0, seq = oldest.1, "reassembly memory full; dropped an incomplete frame");
            self.remove(&oldest);
            self.evicted += 1;
        }
        Ok(None)
    }

    /// Drops the incomplete frames of `source` below `next_seq` (delivered already, or gaps).
    pub fn forget_below(&mut self, source: &str, next_seq: u64) {
        let stale: Vec<Key> = self
            .partial
            .keys()
            .filter(|(s, seq, _)| s == source && *seq < next_seq)
            .cloned()
            .collect();
        for key in stale {
            self.remove(&key);
        }
    }

    /// Bytes held in incomplete frames.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    fn remove(&mut self, key: &Key) -> Option<Partial> {
        let p = self.partial.remove(key)?;
        self.bytes -= p.bytes;
        Some(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sitetwin_proto::msg::split_frame;

    #[test]
    fn chunks_in_any_order_give_back_the_frame_and_sends_never_mix() {
        let frame: Vec<u8> = (0..5000u32).map(|i| (i * 7 % 256) as u8).collect();
        let mut r = Reassembly::default();
        let first = split_frame("s", "e", 3, 100, &frame, 1000);
        let resend = split_frame("s", "e", 3, 200, &frame, 1000);
        // The first send loses its last chunk; the resend arrives reversed.
        for c in first.iter().take(4) {
            assert_eq!(r.add(c.clone()), Ok(None));
        }
        let mut out = None;
        for c in resend.iter().rev() {
            if let Some(f) = r.add(c.clone()).ok().flatten() {
                out = Some(f);
            }
        }
        assert_eq!(out.as_ref(), Some(&frame));
        assert!(r.bytes() > 0, "the first send's pieces wait");
        r.forget_below("e", 4);
        assert_eq!(r.bytes(), 0);
    }

    #[test]
    fn a_chunk_that_contradicts_its_frame_is_an_error() {
        let mut r = Reassembly::default();
        let mut chunks = split_frame("s", "e", 1, 1, &[0u8; 3000], 1000);
        assert_eq!(r.add(chunks[0].clone()), Ok(None));
        chunks[1].frame_bytes = 4000;
        assert!(r.add(chunks[1].clone()).is_err());
        assert_eq!(r.bytes(), 0);
    }
}
