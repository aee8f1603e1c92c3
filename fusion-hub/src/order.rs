//! Per-source in-order delivery of frames with deduplication by seq, and the acknowledgement it implies.
//!
//! Edges resend what the hub has not acknowledged, so a frame may arrive twice, and after a lost put a
//! later seq may arrive before an earlier one. [`InOrder`] holds frames above a hole until the hole fills,
//! drops duplicates, and declares a hole final when the edge says it no longer holds those seqs
//! (`CloudFrame.oldest_queued_seq`), or when more than [`MAX_HELD_FRAMES`] wait (then logged at WARN).

use sitetwin_proto::msg::SeqRange;
use std::collections::BTreeMap;

/// Frames held per source at most; an edge's send window (16 by default) keeps well below it.
pub const MAX_HELD_FRAMES: usize = 64;

/// What [`InOrder::offer`] decided.
#[derive(Debug)]
pub struct Offered<T> {
    /// The frame was received before (or declared a gap); it is not delivered again.
    pub duplicate: bool,
    /// Frames now deliverable, ascending by seq.
    pub ready: Vec<(u64, T)>,
    /// Seqs declared missing for good by this offer.
    pub gaps: u64,
}

/// In-order delivery for one source.
#[derive(Debug)]
pub struct InOrder<T> {
    next: Option<u64>,
    held: BTreeMap<u64, T>,
}

impl<T> Default for InOrder<T> {
    fn default() -> Self {
        Self {
            next: None,
            held: BTreeMap::new(),
        }
    }
}

impl<T> InOrder<T> {
    /// Offers frame `seq`; `oldest_queued_seq` is the lowest seq its edge still holds.
    pub fn offer(&mut self, seq: u64, oldest_queued_seq: u64, item: T) -> Offered<T> {
        let next = *self.next.get_or_insert(oldest_queued_seq.min(seq));
        let mut out = Offered {
            duplicate: seq < next || self.held.contains_key(&seq),
            ready: Vec::new(),
            gaps: 0,
        };
        if !out.duplicate {
            self.held.insert(seq, item);
        }
        // Seqs below the edge's oldest held one will never come: skip their holes.
        if oldest_queued_seq > next {
            out.gaps += self.release_below(oldest_queued_seq, &mut out.ready);
        }
        self.release_contiguous(&mut out.ready);
        while self.held.len() > MAX_HELD_FRAMES {
            let Some(first) = self.held.keys().next().copied() else {
                break;
            };
            tracing::warn!(
                from = self.next.unwrap_or(0),
                to = first,
                "more than {MAX_HELD_FRAMES} frames wait for a hole; declaring it a gap"
            );
            out.gaps += self.release_below(first, &mut out.ready);
            self.release_contiguous(&mut out.ready);
        }
        out
    }

    /// Delivers everything held, in order, declaring the holes gaps (at shutdown).
    pub fn drain(&mut self) -> (Vec<(u64, T)>, u64) {
        let mut ready = Vec::new();
        let gaps = self.release_below(u64::MAX, &mut ready);
        (ready, gaps)
    }

    /// The acknowledgement: every seq below the first returned is done, plus the held ranges.
    pub fn ack(&self) -> (u64, Vec<SeqRange>) {
        let mut ranges: Vec<SeqRange> = Vec::new();
        for &seq in self.held.keys() {
            match ranges.last_mut() {
                Some(r) if r.last + 1 == seq => r.last = seq,
                _ => ranges.push(SeqRange {
                    first: seq,
                    last: seq,
                }),
            }
        }
        (self.next.unwrap_or(0), ranges)
    }

    /// Releases held frames below `bound` in order and moves `next` to at least `bound` (saturating at
    /// the last released + 1 for `u64::MAX`); returns the seqs skipped.
    fn release_below(&mut self, bound: u64, ready: &mut Vec<(u64, T)>) -> u64 {
        let mut next = self.next.unwrap_or(0);
        let mut gaps = 0;
        while let Some(entry) = self.held.first_entry() {
            if *entry.key() >= bound {
                break;
            }
            let (seq, item) = entry.remove_entry();
            gaps += seq - next;
            ready.push((seq, item));
            next = seq + 1;
        }
        if bound != u64::MAX && bound > next {
            gaps += bound - next;
            next = bound;
        }
        self.next = Some(next);
        gaps
    }

    fn release_contiguous(&mut self, ready: &mut Vec<(u64, T)>) {
        let mut next = self.next.unwrap_or(0);
        while let Some(item) = self.held.remove(&next) {
            ready.push((next, item));
            next += 1;
        }
        self.next = Some(next);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seqs<T>(ready: &[(u64, T)]) -> Vec<u64> {
        ready.iter().map(|(s, _)| *s).collect()
    }

    #[test]
    fn late_frames_are_delivered_in_order_and_duplicates_once() {
        let mut o = InOrder::default();
        let mut delivered = Vec::new();
        let mut duplicates = 0;
        for seq in [0, 1, 3, 4, 2, 3, 5, 0] {
            let out = o.offer(seq, 0, ());
            duplicates += u64::from(out.duplicate);
            assert_eq!(out.gaps, 0);
            delivered.extend(seqs(&out.ready));
        }
        assert_eq!(delivered, [0, 1, 2, 3, 4, 5]);
        assert_eq!(duplicates, 2);
        assert_eq!(o.ack(), (6, vec![]));
    }

    #[test]
    fn the_ack_names_held_ranges_and_dropped_seqs_become_gaps() {
        let mut o = InOrder::default();
        o.offer(0, 0, ());
        o.offer(2, 0, ());
        o.offer(3, 0, ());
        o.offer(5, 0, ());
        assert_eq!(
            o.ack(),
            (
                1,
                vec![
                    SeqRange { first: 2, last: 3 },
                    SeqRange { first: 5, last: 5 }
                ]
            )
        );
        // The edge dropped 1 and 4 under its queue policy: its oldest held seq is now 6.
        let out = o.offer(6, 6, ());
        assert_eq!((seqs(&out.ready), out.gaps), (vec![2, 3, 5, 6], 2));
        assert_eq!(o.ack(), (7, vec![]));
    }

    #[test]
    fn a_hub_that_starts_late_begins_at_the_edges_oldest_held_seq() {
        let mut o = InOrder::default();
        let out = o.offer(501, 500, ());
        assert!(out.ready.is_empty() && out.gaps == 0, "500 is still coming");
        let out = o.offer(500, 500, ());
        assert_eq!(seqs(&out.ready), [500, 501]);
    }

    #[test]
    fn too_many_held_frames_declare_the_hole_a_gap() {
        let mut o = InOrder::default();
        o.offer(0, 0, ());
        let mut delivered = Vec::new();
        let mut gaps = 0;
        for seq in 2..(3 + MAX_HELD_FRAMES as u64) {
            let out = o.offer(seq, 0, ());
            gaps += out.gaps;
            delivered.extend(seqs(&out.ready));
        }
        assert_eq!(gaps, 1);
        assert_eq!(
            delivered,
            (2..(3 + MAX_HELD_FRAMES as u64)).collect::<Vec<_>>()
        );
        let (rest, gaps) = o.drain();
        assert!(rest.is_empty() && gaps == 0);
    }
}
