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
        let mut round = Round::default();
        sender.mark_sent(seq, at, &mut round);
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
    let deleted = s
        .on_ack(&ack(3, &[(5, 5)], Some(0)), Instant::now())
        .expect("ack");
    assert_eq!(deleted, 0, "nothing durable: everything stays queued");
    assert_eq!(s.stats().frames, 10);
    assert_eq!(s.received_not_durable(), 4);
    // The window now starts at 3, the oldest frame not received; 5 was received and is skipped.
    assert_eq!(s.due(t0), [4, 6]);
    put(&mut s, &[4, 6], t0);
    let later = t0 + Duration::from_millis(1500);
    assert_eq!(s.due(later), [3, 4, 6], "3, 4 and 6 unanswered for 1.5 s");

    // A snapshot holds everything below 3.
    let deleted = s
        .on_ack(&ack(7, &[], Some(3)), Instant::now())
        .expect("ack");
    assert_eq!(deleted, 3);
    assert_eq!(s.stats().frames, 7);
    assert_eq!(s.due(later), [7, 8, 9]);
    assert!(!s.is_drained());
    s.on_ack(&ack(10, &[], Some(7)), Instant::now())
        .expect("ack");
    assert!(s.is_drained(), "everything received");
    assert_eq!(s.stats().frames, 3, "7, 8 and 9 wait for the next snapshot");
    s.on_ack(&ack(10, &[], Some(10)), Instant::now())
        .expect("ack");
    assert_eq!(s.stats().frames, 0);
}

#[test]
fn a_hub_that_restarts_from_an_older_snapshot_gets_the_frames_since_again() {
    let mut s = sender(10);
    let t0 = Instant::now();
    put(&mut s, &(0..4).collect::<Vec<_>>(), t0);
    s.on_ack(&ack(4, &[], Some(2)), Instant::now())
        .expect("ack");
    put(&mut s, &(4..8).collect::<Vec<_>>(), t0);
    s.on_ack(&ack(8, &[], Some(2)), Instant::now())
        .expect("ack");
    assert_eq!(s.due(t0), [8, 9]);
    // The hub crashed and restored the snapshot that holds 0..2: it expects 2 again.
    s.on_ack(&ack(2, &[], Some(2)), Instant::now())
        .expect("ack");
    assert_eq!(s.due(t0), [2, 3, 4, 5], "resent at once, window from 2");
    assert!(!s.is_drained());
}

#[test]
fn a_hub_before_schema_1_4_deletes_what_it_received() {
    let mut s = sender(6);
    let deleted = s
        .on_ack(&ack(2, &[(4, 4)], None), Instant::now())
        .expect("ack");
    assert_eq!(deleted, 3, "0, 1 and the held 4");
    assert_eq!(s.stats().frames, 3);
    assert_eq!(s.due(Instant::now()), [2, 3, 5]);
}

#[test]
fn durable_is_never_taken_beyond_received() {
    let mut s = sender(6);
    // Decoding rejects such an ack; the sender also clamps, should one be built in memory.
    let deleted = s
        .on_ack(&ack(2, &[], Some(5)), Instant::now())
        .expect("ack");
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
    assert_eq!(s.on_ack(&other, Instant::now()).expect("ack"), 0);
    assert_eq!(s.stats().frames, 6);
    assert_eq!(s.due(Instant::now()).len(), 4, "nothing counts as received");
    let ours = FrameAck {
        stream_id: s.stream_id(),
        ..ack(6, &[], Some(6))
    };
    assert_eq!(s.on_ack(&ours, Instant::now()).expect("ack"), 6);
}

/// Seqs `due` at `now`, each then marked as put at `now`; returns how many of them were resends.
fn send_round(s: &mut Sender, now: Instant) -> (Vec<u64>, u64) {
    let due = s.due(now);
    let mut round = Round::default();
    for &seq in &due {
        s.mark_sent(seq, now, &mut round);
    }
    if round.resent > 0 {
        s.backoff_level = (s.backoff_level + 1).min(16);
    }
    (due, round.resent)
}

#[test]
fn a_dead_hub_gets_each_frame_again_at_doubling_intervals() {
    let config = QueueConfig {
        window_frames: 4,
        resend_after_s: 1.0,
        resend_max_s: 8.0,
        ..QueueConfig::default()
    };
    let mut s = Sender::open(&config).expect("an in-memory queue opens");
    for _ in 0..4 {
        s.push(&[0u8; 16]).expect("room");
    }
    let t0 = Instant::now();
    let mut resent = 0;
    let mut rounds_with_resends = Vec::new();
    // 60 s of a hub that never answers, looked at every 100 ms.
    for step in 0..=600u64 {
        let now = t0 + Duration::from_millis(100 * step);
        let (due, r) = send_round(&mut s, now);
        if r > 0 {
            rounds_with_resends.push(step / 10);
            assert_eq!(due, [0, 1, 2, 3], "the window goes out together");
        }
        resent += r;
    }
    // Resends at 1, 3, 7, 15, then every 8 s: 23, 31, 39, 47, 55 — not one a second.
    assert_eq!(rounds_with_resends, [1, 3, 7, 15, 23, 31, 39, 47, 55]);
    assert_eq!(resent, 4 * 9);
    assert_eq!(s.current_backoff(), Duration::from_secs(8));
}

#[test]
fn a_slow_hub_that_still_acknowledges_gets_no_resends_of_frames_on_their_way() {
    let mut s = sender(8);
    let t0 = Instant::now();
    let (first, _) = send_round(&mut s, t0);
    assert_eq!(first, [0, 1, 2, 3]);
    let mut resent = 0;
    // The hub takes 3 s per frame (acks late, never lost): each ack received 3 s after the last.
    for k in 1..=8u64 {
        for step in 1..=30u64 {
            let now = t0 + Duration::from_millis(3000 * (k - 1) + 100 * step);
            if step == 30 {
                s.on_ack(&ack(k, &[], Some(k)), now).expect("ack");
            }
            resent += send_round(&mut s, now).1;
        }
    }
    assert!(s.is_drained());
    // Only before the hub's first acknowledgement showed its pace: the first window once, at 1 s.
    // Without backoff and pace it was 4 frames every second, 90 in all.
    assert_eq!(
        resent, 4,
        "a slow hub must not get its window again every second"
    );
}

#[test]
fn a_frame_in_a_hole_is_resent_while_the_hub_advances() {
    let mut s = sender(8);
    let t0 = Instant::now();
    send_round(&mut s, t0);
    // 0 lost; the hub holds 1..=3 and keeps acknowledging (a 0.5 s round trip: timeout 1.5 s).
    let t1 = t0 + Duration::from_millis(500);
    s.on_ack(&ack(0, &[(1, 3)], Some(0)), t1).expect("ack");
    let (due, resent) = send_round(&mut s, t0 + Duration::from_millis(1600));
    assert_eq!(
        due,
        [0],
        "0 is in a hole and due on its own timer (4 waits: window from 0)"
    );
    assert_eq!(resent, 1);
}

#[test]
fn a_reopened_link_makes_what_was_in_flight_due_at_once_and_restarts_the_backoff() {
    let mut s = sender(4);
    let t0 = Instant::now();
    send_round(&mut s, t0);
    let t1 = t0 + Duration::from_millis(1000);
    assert_eq!(send_round(&mut s, t1).1, 4, "resent once");
    let t2 = t1 + Duration::from_millis(300);
    assert!(s.due(t2).is_empty(), "backing off: next at 2 s");
    s.on_link_reopened(t2);
    assert_eq!(
        s.due(t2),
        [0, 1, 2, 3],
        "lost with the old transport: due now"
    );
    send_round(&mut s, t2);
    assert_eq!(
        s.current_backoff(),
        Duration::from_secs(2),
        "attempt 2 again"
    );
}

#[test]
fn the_resend_timeout_follows_a_long_round_trip() {
    let mut s = sender(40);
    let t0 = Instant::now();
    let mut resent = 0;
    // A hub 6 s behind (a deep queue): frame k is acknowledged 6 s after its first send.
    let mut first_sent = BTreeMap::new();
    let mut next_ack = 0u64;
    for step in 0..=1200u64 {
        let now = t0 + Duration::from_millis(100 * step);
        while first_sent
            .get(&next_ack)
            .is_some_and(|at| now >= *at + Duration::from_secs(6))
        {
            next_ack += 1;
            s.on_ack(&ack(next_ack, &[], Some(next_ack)), now)
                .expect("ack");
        }
        let (due, r) = send_round(&mut s, now);
        for seq in due {
            first_sent.entry(seq).or_insert(now);
        }
        resent += r;
    }
    assert!(s.is_drained());
    // The first window goes again at 1 s and 3 s (nothing measured yet: the 1 s floor, doubled); once
    // round trips are measured, the timeout is past them and nothing more is resent.
    assert!(
        s.resend_timeout() >= Duration::from_secs(6),
        "{:?}",
        s.resend_timeout()
    );
    assert!(resent <= 8, "{resent} resends of 40 frames");
}

#[test]
fn a_hub_that_fuses_in_bursts_gets_its_round_trip_measured_and_few_resends() {
    let mut s = sender(400);
    let t0 = Instant::now();
    let mut resent = 0;
    let mut resent_late = 0;
    // Every 8 s the hub gets through a backlog and acknowledges everything sent 8 s before, one frame
    // every 20 ms: the round trip is ≈ 8 s, the acknowledgements bursty (the 600 s `loading` replay).
    let mut first_sent = BTreeMap::new();
    let mut acked = 0u64;
    for step in 0..=12_000u64 {
        let now = t0 + Duration::from_millis(10 * step);
        let burst = (step % 800) < 400 && step >= 800;
        if burst && step % 2 == 0 {
            if let Some(at) = first_sent.get(&acked) {
                if now >= *at + Duration::from_secs(8) {
                    acked += 1;
                    s.on_ack(&ack(acked, &[], Some(acked)), now).expect("ack");
                }
            }
        }
        let (due, r) = send_round(&mut s, now);
        for seq in due {
            first_sent.entry(seq).or_insert(now);
        }
        resent += r;
        if step >= 6_000 {
            resent_late += r;
        }
    }
    assert!(acked > 40, "the hub got through {acked} frames");
    // The first window goes again while nothing is measured; after that the timeout has grown past
    // the round trip, so the second minute sees no resends at all.
    assert!(resent <= 4 * 4, "{resent} resends of {acked} frames");
    assert_eq!(resent_late, 0, "no resends once the round trip is measured");
}

#[test]
fn after_a_timeout_new_frames_wait_longer_until_a_round_trip_is_measured() {
    let mut s = sender(8);
    let t0 = Instant::now();
    send_round(&mut s, t0); // 0..4
    let t1 = t0 + Duration::from_millis(1000);
    assert_eq!(send_round(&mut s, t1).1, 4, "timed out at the 1 s floor");
    // The hub took 2.5 s for frame 0 (resent: no round-trip sample, Karn) and moves the window.
    let t2 = t0 + Duration::from_millis(2500);
    s.on_ack(&ack(1, &[], Some(1)), t2).expect("ack");
    let (due, _) = send_round(&mut s, t2);
    assert_eq!(due, [4], "the new frame in the window");
    // Without Karn's backoff frame 4 would go again at 3.5 s; it keeps the doubled timeout.
    s.last_progress = None; // the hub stalls: only the timer counts
    assert!(s
        .due(t2 + Duration::from_millis(1500))
        .iter()
        .all(|seq| *seq != 4));
    assert!(s.due(t2 + Duration::from_millis(2000)).contains(&4));
    // A frame acknowledged on its first send measures the round trip and ends the backoff.
    s.on_ack(&ack(5, &[], Some(5)), t2 + Duration::from_millis(1200))
        .expect("ack");
    assert_eq!(s.backoff_level, 0);
    assert!(s.resend_timeout() >= Duration::from_secs(1));
}
