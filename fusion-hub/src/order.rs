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
    /// Delivery that resumes after a restart: every seq below `next` is already done (in the restored map),
    /// so those frames are duplicates when the edge sends them again.
    pub fn resuming_at(next: u64) -> Self {
        Self {
            next: Some(next),
            held: BTreeMap::new(),
        }
    }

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

/// Streams of a source remembered as ended, so a late frame of one is not taken for a new restart.
const RETIRED_STREAMS: usize = 8;

/// What [`SourceStream::admit`] decided about a frame's stream.
#[derive(Debug)]
pub enum Admit<T> {
    /// The current stream (or an edge before schema 1.4, whose frames carry no stream).
    Current,
    /// A stream not seen before: the edge restarted with a fresh queue, whose seqs start again. What the
    /// previous stream still held is handed back in order (its holes as gaps), and delivery starts afresh.
    Restarted {
        /// The stream that ended.
        previous: u64,
        /// Frames the previous stream held above a hole, ascending by seq.
        leftover: Vec<(u64, T)>,
        /// Seqs of the previous stream that will never come.
        gaps: u64,
    },
    /// A stream that has ended (a late frame from before the restart, or a second agent with the same
    /// name): not delivered.
    Retired,
}

/// One source's frames across restarts of its edge: the stream its seqs belong to
/// (`CloudFrame.stream_id`) and the in-order delivery within it. Seqs are unique only within a stream: an
/// edge with an in-memory queue starts again at 0, which without the stream would look like resends.
#[derive(Debug)]
pub struct SourceStream<T> {
    id: u64,
    order: InOrder<T>,
    retired: Vec<u64>,
}

impl<T> SourceStream<T> {
    /// A stream seen for the first time.
    pub fn new(id: u64) -> Self {
        Self {
            id,
            order: InOrder::default(),
            retired: Vec::new(),
        }
    }

    /// A stream restored from a snapshot: every seq below `next` is in the map.
    pub fn resuming(id: u64, next: u64) -> Self {
        Self {
            id,
            order: InOrder::resuming_at(next),
            retired: Vec::new(),
        }
    }

    /// The current stream's id.
    pub fn id(&self) -> u64 {
        self.id
    }

    /// In-order delivery within the current stream.
    pub fn order(&self) -> &InOrder<T> {
        &self.order
    }

    /// In-order delivery within the current stream, to offer frames to.
    pub fn order_mut(&mut self) -> &mut InOrder<T> {
        &mut self.order
    }

    /// Decides about a frame of stream `id`; a new stream becomes the current one.
    pub fn admit(&mut self, id: u64) -> Admit<T> {
        if id == 0 || id == self.id {
            return Admit::Current;
        }
        if self.retired.contains(&id) {
            return Admit::Retired;
        }
        let previous = std::mem::replace(&mut self.id, id);
        self.retired.push(previous);
        if self.retired.len() > RETIRED_STREAMS {
            self.retired.remove(0);
        }
        let (leftover, gaps) = std::mem::take(&mut self.order).drain();
        Admit::Restarted {
            previous,
            leftover,
            gaps,
        }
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
    fn a_resumed_stream_skips_what_the_restored_map_holds() {
        let mut o = InOrder::resuming_at(10);
        // The edge still holds 7.. (its last durable acknowledgement was older than the snapshot).
        for seq in 7..10 {
            let out = o.offer(seq, 7, ());
            assert!(out.duplicate && out.ready.is_empty(), "{seq} is in the map");
        }
        let out = o.offer(10, 7, ());
        assert_eq!((seqs(&out.ready), out.gaps), (vec![10], 0));
        assert_eq!(o.ack(), (11, vec![]));
    }

    #[test]
    fn an_edge_restarted_with_a_fresh_queue_is_a_new_stream_not_resends() {
        let mut s = SourceStream::new(7);
        for seq in 0..5 {
            assert!(matches!(s.admit(7), Admit::Current));
            s.order_mut().offer(seq, 0, ());
        }
        s.order_mut().offer(6, 0, ()); // 5 lost
                                       // The agent restarts in memory: stream 9, seqs from 0 again.
        let Admit::Restarted {
            previous,
            leftover,
            gaps,
        } = s.admit(9)
        else {
            panic!("a new stream");
        };
        assert_eq!((previous, seqs(&leftover), gaps), (7, vec![6], 1));
        let out = s.order_mut().offer(0, 0, ());
        assert!(!out.duplicate, "seq 0 of the new stream is new");
        assert_eq!(seqs(&out.ready), [0]);
        // A late frame of the old stream is not delivered and does not flip back.
        assert!(matches!(s.admit(7), Admit::Retired));
        assert_eq!(s.id(), 9);
        // Edges before 1.4 send no stream: the current one.
        assert!(matches!(s.admit(0), Admit::Current));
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
