//! The hub's acknowledgement of received frames, which lets an edge empty its store-and-forward queue.

use crate::convert::wire_message;
use crate::{pb, ProtoError, SCHEMA_MAJOR, SCHEMA_MINOR};

/// An inclusive range of sequence numbers, `first <= last`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeqRange {
    /// First seq of the range.
    pub first: u64,
    /// Last seq of the range (inclusive).
    pub last: u64,
}

impl SeqRange {
    /// Whether `seq` lies in the range.
    pub fn contains(&self, seq: u64) -> bool {
        (self.first..=self.last).contains(&seq)
    }
}

/// What the hub has received from one source.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameAck {
    /// Site name.
    pub site: String,
    /// Source the acknowledgement is for.
    pub source: String,
    /// Wall clock at publish, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Every seq below this has been received (or declared a gap: the edge no longer holds it).
    pub next_expected_seq: u64,
    /// Seqs above `next_expected_seq` received and held for in-order fusion: ascending, disjoint.
    pub held: Vec<SeqRange>,
    /// Every seq below this is durable: in a saved map snapshot, or fused when the hub keeps none (schema
    /// 1.4; at most `next_expected_seq`). `None` from older hubs: what they received is all they promise.
    pub durable_before_seq: Option<u64>,
    /// The stream ([`crate::msg::CloudFrame::stream_id`]) the seqs refer to; 0 from hubs before 1.4.
    pub stream_id: u64,
}

impl FrameAck {
    /// Whether `seq` is acknowledged.
    pub fn covers(&self, seq: u64) -> bool {
        seq < self.next_expected_seq || self.held.iter().any(|r| r.contains(seq))
    }

    /// Whether the edge may delete `seq`: durable, or (from a hub before schema 1.4) received.
    pub fn releases(&self, seq: u64) -> bool {
        match self.durable_before_seq {
            Some(durable) => seq < durable,
            None => self.covers(seq),
        }
    }
}

impl From<&FrameAck> for pb::FrameAck {
    fn from(a: &FrameAck) -> Self {
        pb::FrameAck {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: a.site.clone(),
            source: a.source.clone(),
            stamp_ns: a.stamp_ns,
            next_expected_seq: a.next_expected_seq,
            held: a
                .held
                .iter()
                .map(|r| pb::SeqRange {
                    first: r.first,
                    last: r.last,
                })
                .collect(),
            durable_before_seq: a.durable_before_seq,
            stream_id: a.stream_id,
        }
    }
}

impl TryFrom<pb::FrameAck> for FrameAck {
    type Error = ProtoError;

    fn try_from(m: pb::FrameAck) -> Result<Self, ProtoError> {
        let mut held = Vec::with_capacity(m.held.len());
        let mut floor = m.next_expected_seq;
        for r in m.held {
            if r.first > r.last || r.first < floor {
                return Err(ProtoError::InvalidField {
                    message: "FrameAck",
                    field: "held",
                    reason: format!(
                        "range {}..={} is empty, unordered or below {floor}",
                        r.first, r.last
                    ),
                });
            }
            floor = r.last.saturating_add(1);
            held.push(SeqRange {
                first: r.first,
                last: r.last,
            });
        }
        if let Some(durable) = m.durable_before_seq {
            if durable > m.next_expected_seq {
                return Err(ProtoError::InvalidField {
                    message: "FrameAck",
                    field: "durable_before_seq",
                    reason: format!(
                        "{durable} is above next_expected_seq {}: a frame cannot be durable before it is received",
                        m.next_expected_seq
                    ),
                });
            }
        }
        Ok(Self {
            site: m.site,
            source: m.source,
            stamp_ns: m.stamp_ns,
            next_expected_seq: m.next_expected_seq,
            held,
            durable_before_seq: m.durable_before_seq,
            stream_id: m.stream_id,
        })
    }
}
wire_message!(FrameAck, pb::FrameAck, "FrameAck");

#[cfg(test)]
mod tests {
    use super::*;
    use crate::WireMessage;

    #[test]
    fn acks_round_trip_and_cover_what_they_say() {
        let ack = FrameAck {
            site: "s".into(),
            source: "ex1".into(),
            stamp_ns: 7,
            next_expected_seq: 10,
            held: vec![
                SeqRange {
                    first: 12,
                    last: 13,
                },
                SeqRange {
                    first: 20,
                    last: 20,
                },
            ],
            durable_before_seq: None,
            stream_id: 0,
        };
        assert_eq!(FrameAck::decode(&ack.encode()).ok(), Some(ack.clone()));
        let covered: Vec<u64> = (0..25).filter(|s| ack.covers(*s)).collect();
        assert_eq!(covered, [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 12, 13, 20]);
        // A hub before 1.4 says nothing of durability: what it received may be deleted.
        let released: Vec<u64> = (0..25).filter(|s| ack.releases(*s)).collect();
        assert_eq!(released, covered);
        let durable = FrameAck {
            durable_before_seq: Some(4),
            stream_id: 0x5eed,
            ..ack
        };
        assert_eq!(
            FrameAck::decode(&durable.encode()).ok(),
            Some(durable.clone())
        );
        let released: Vec<u64> = (0..25).filter(|s| durable.releases(*s)).collect();
        assert_eq!(released, [0, 1, 2, 3]);
        assert!(durable.covers(12), "received, not yet durable");
    }

    #[test]
    fn durable_beyond_received_is_rejected() {
        let ack = FrameAck {
            site: "s".into(),
            source: "e".into(),
            stamp_ns: 0,
            next_expected_seq: 5,
            held: vec![],
            durable_before_seq: Some(6),
            stream_id: 0,
        };
        assert!(matches!(
            FrameAck::decode(&ack.encode()),
            Err(ProtoError::InvalidField {
                field: "durable_before_seq",
                ..
            })
        ));
    }

    #[test]
    fn overlapping_or_unordered_ranges_are_rejected() {
        let bad = |held: Vec<SeqRange>| FrameAck {
            site: "s".into(),
            source: "e".into(),
            stamp_ns: 0,
            next_expected_seq: 5,
            held,
            durable_before_seq: None,
            stream_id: 0,
        };
        let r = |first, last| SeqRange { first, last };
        for held in [vec![r(3, 6)], vec![r(8, 7)], vec![r(8, 9), r(9, 10)]] {
            let bytes = bad(held.clone()).encode();
            assert!(
                matches!(
                    FrameAck::decode(&bytes),
                    Err(ProtoError::InvalidField { .. })
                ),
                "{held:?}"
            );
        }
    }
}
