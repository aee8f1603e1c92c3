//! The sender's bookkeeping without a network: which seqs it puts, which an acknowledgement deletes, and
//! what it does when the hub forgets frames (a restart from an older snapshot).

use super::*;
use crate::queue::QueueConfig;
use sitetwin_proto::msg::SeqRange;

/// A sender on an in-memory queue holding seqs `0..frames`, window 4, resend after 1 s.
fn sender(frames: u64) -> Sender {
    let config = QueueConfig {
        window_frames: 4,
        resend_after_s: 1.0,
        ..QueueConfig::default()
    };
    let mut sender = Sender::open(&config).expect("an in-memory queue opens");
    for _ in 0..frames {
        sender.push(&[0u8; 16]).expect("room for 16 bytes");
    }
    sender
}

/// Marks `seqs` as put at `at`.
fn put(sender: &mut Sender, seqs: &[u64], at: Instant) {
    for &seq in seqs {
        sender.in_flight.insert(seq, at);
    }
}

fn ack(next_expected_seq: u64, held: &[(u64, u64)], durable: Option<u64>) -> FrameAck {
    FrameAck {
        stream_id: 0,
        site: "s".into(),
        source: "e".into(),
        stamp_ns: 0,
        next_expected_seq,
        held: held
            .iter()
            .map(|&(first, last)| SeqRange { first, last })
            .collect(),
        durable_before_seq: durable,
    }
}

#[test]
fn received_frames_are_not_resent_and_only_durable_ones_are_deleted() {
    let mut s = sender(10);
    let t0 = Instant::now();
    assert_eq!(s.due(t0), [0, 1, 2, 3], "the window");
    put(&mut s, &[0, 1, 2, 3], t0);
    assert!(s.due(t0).is_empty(), "all in flight");

    // Received 0..3 and 5 (as held); nothing in a snapshot yet.
    let deleted = s.on_ack(&ack(3, &[(5, 5)], Some(0))).expect("ack");
    assert_eq!(deleted, 0, "nothing durable: everything stays queued");
    assert_eq!(s.stats().frames, 10);
    assert_eq!(s.received_not_durable(), 4);
    // The window now starts at 3, the oldest frame not received; 5 was received and is skipped.
    assert_eq!(s.due(t0), [4, 6]);
    put(&mut s, &[4, 6], t0);
    let later = t0 + Duration::from_millis(1500);
    assert_eq!(s.due(later), [3, 4, 6], "3, 4 and 6 unanswered for 1.5 s");

    // A snapshot holds everything below 3.
    let deleted = s.on_ack(&ack(7, &[], Some(3))).expect("ack");
    assert_eq!(deleted, 3);
    assert_eq!(s.stats().frames, 7);
    assert_eq!(s.due(later), [7, 8, 9]);
    assert!(!s.is_drained());
    s.on_ack(&ack(10, &[], Some(7))).expect("ack");
    assert!(s.is_drained(), "everything received");
    assert_eq!(s.stats().frames, 3, "7, 8 and 9 wait for the next snapshot");
    s.on_ack(&ack(10, &[], Some(10))).expect("ack");
    assert_eq!(s.stats().frames, 0);
}

#[test]
fn a_hub_that_restarts_from_an_older_snapshot_gets_the_frames_since_again() {
    let mut s = sender(10);
    let t0 = Instant::now();
    put(&mut s, &(0..4).collect::<Vec<_>>(), t0);
    s.on_ack(&ack(4, &[], Some(2))).expect("ack");
    put(&mut s, &(4..8).collect::<Vec<_>>(), t0);
    s.on_ack(&ack(8, &[], Some(2))).expect("ack");
    assert_eq!(s.due(t0), [8, 9]);
    // The hub crashed and restored the snapshot that holds 0..2: it expects 2 again.
    s.on_ack(&ack(2, &[], Some(2))).expect("ack");
    assert_eq!(s.due(t0), [2, 3, 4, 5], "resent at once, window from 2");
    assert!(!s.is_drained());
}

#[test]
fn a_hub_before_schema_1_4_deletes_what_it_received() {
    let mut s = sender(6);
    let deleted = s.on_ack(&ack(2, &[(4, 4)], None)).expect("ack");
    assert_eq!(deleted, 3, "0, 1 and the held 4");
    assert_eq!(s.stats().frames, 3);
    assert_eq!(s.due(Instant::now()), [2, 3, 5]);
}

#[test]
fn durable_is_never_taken_beyond_received() {
    let mut s = sender(6);
    // Decoding rejects such an ack; the sender also clamps, should one be built in memory.
    let deleted = s.on_ack(&ack(2, &[], Some(5))).expect("ack");
    assert_eq!(deleted, 2);
    assert_eq!(s.due(Instant::now()), [2, 3, 4, 5]);
}

#[test]
fn an_acknowledgement_of_another_stream_is_ignored() {
    let mut s = sender(6);
    let other = FrameAck {
        stream_id: s.stream_id() ^ 1,
        ..ack(6, &[], Some(6))
    };
    assert_eq!(s.on_ack(&other).expect("ack"), 0);
    assert_eq!(s.stats().frames, 6);
    assert_eq!(s.due(Instant::now()).len(), 4, "nothing counts as received");
    let ours = FrameAck {
        stream_id: s.stream_id(),
        ..ack(6, &[], Some(6))
    };
    assert_eq!(s.on_ack(&ours).expect("ack"), 6);
}
