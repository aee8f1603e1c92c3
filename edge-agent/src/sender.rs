//! Store-and-forward of clouds: every encoded frame goes into the [`FrameQueue`] first and is sent from
//! there in seq order, with its original stamp; the hub's [`FrameAck`]s remove it.
//!
//! An acknowledgement says two things. What the hub has *received* (`next_expected_seq`, `held`) is not
//! sent again; what is *durable* (`durable_before_seq`: in a saved map snapshot, or fused when the hub keeps
//! none) is deleted. Frames in between stay queued, so a hub that crashes and restarts from its last
//! snapshot gets them again: its first acknowledgement says it expects an older seq than the last one did,
//! and the edge resends from there. Each acknowledgement replaces the last, so that regression is seen.
//!
//! At most `window_frames` seqs from the oldest one not received are in flight, so the hub's in-order
//! buffer stays small; a frame not acknowledged within `resend_after_s` is sent again (a lost put, a cut
//! link, a hub that was down). A Zenoh put with no route is silently dropped, which is why only the
//! acknowledgement deletes a frame.
//!
//! Resends stay proportional to what was lost, not to how slow the hub is:
//! - the resend timeout follows the measured round trip as TCP's does (RFC 6298 §2: SRTT + 4·RTTVAR from
//!   frames acknowledged on their first send, Karn's rule), at least `resend_after_s`;
//! - each frame's timeout doubles with every attempt, up to `resend_max_s`, and a timeout also doubles
//!   the timeout of frames sent after it until a frame is acknowledged on its first send (Karn's
//!   backoff, so a round trip longer than the timeout gets measured at all);
//! - while the hub's acknowledgements still advance at their usual pace (the last one within three of
//!   its mean intervals, and within `resend_after_s` at least), a frame above everything it has received
//!   is taken to be on its way, not lost, and waits; a frame in a hole (the hub holds later ones) is
//!   resent on its own timer;
//! - when the link to the router comes back ([`Sender::on_link_reopened`]) what was in flight died with the
//!   old transport and is due at once, the backoff starting over.

use crate::queue::{FrameQueue, Push, QueueConfig, QueueError, QueueStats};
use sitetwin_bus::{unix_now_ns, BusError, TypedPublisher};
use sitetwin_proto::msg::{split_frame, CloudChunk, CloudFrame, FrameAck};
use sitetwin_proto::WireMessage;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// What a send round did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Round {
    /// Frames put for the first time.
    pub sent: u64,
    /// Frames put again.
    pub resent: u64,
}

/// Why a send round failed.
#[derive(Debug, thiserror::Error)]
pub(crate) enum SendError {
    #[error(transparent)]
    Queue(#[from] QueueError),
    #[error(transparent)]
    Bus(#[from] BusError),
}

/// Where clouds go: whole, or as chunks when larger than `chunk_bytes`.
pub(crate) struct CloudOut {
    pub whole: TypedPublisher<CloudFrame>,
    pub chunks: TypedPublisher<CloudChunk>,
    pub chunk_bytes: usize,
}

impl CloudOut {
    async fn put(&self, frame: &CloudFrame) -> Result<(), BusError> {
        let encoded = frame.encode();
        if encoded.len() <= self.chunk_bytes {
            self.whole.put(frame).await?;
            return Ok(());
        }
        let chunks = split_frame(
            &frame.site,
            &frame.source,
            frame.seq,
            frame.sent_unix_ns,
            &encoded,
            self.chunk_bytes,
        );
        for chunk in &chunks {
            self.chunks.put(chunk).await?;
        }
        tracing::trace!(
            seq = frame.seq,
            chunks = chunks.len(),
            "frame sent in chunks"
        );
        Ok(())
    }
}

/// A round-trip estimate (RFC 6298 §2).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rtt {
    srtt: Duration,
    rttvar: Duration,
}

impl Rtt {
    /// §2.2: the first measurement R gives SRTT = R, RTTVAR = R/2.
    fn first(r: Duration) -> Self {
        Self {
            srtt: r,
            rttvar: r / 2,
        }
    }

    /// §2.3: RTTVAR = ¾·RTTVAR + ¼·|SRTT − R|, then SRTT = ⅞·SRTT + ⅛·R.
    fn update(self, r: Duration) -> Self {
        let deviation = self.srtt.abs_diff(r);
        Self {
            rttvar: self.rttvar.mul_f64(0.75) + deviation.mul_f64(0.25),
            srtt: self.srtt.mul_f64(0.875) + r.mul_f64(0.125),
        }
    }

    /// SRTT + 4·RTTVAR.
    fn timeout(self) -> Duration {
        self.srtt + self.rttvar * 4
    }
}

/// One frame put and not yet received.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Flight {
    /// When it was first put.
    pub first_at: Instant,
    /// When it was last put.
    pub at: Instant,
    /// How often it was put.
    pub attempts: u32,
}

pub(crate) struct Sender {
    queue: FrameQueue,
    /// Seq → its last put.
    in_flight: BTreeMap<u64, Flight>,
    /// The hub's latest acknowledgement: the frames it covers were received and are not sent again.
    received: Option<FrameAck>,
    /// When an acknowledgement last covered a frame in flight (the hub is receiving).
    last_progress: Option<Instant>,
    /// Mean time between such acknowledgements (an EMA; from the first send for the first one).
    ack_interval: Option<Duration>,
    /// Smoothed round trip and its variation (RFC 6298), from frames received on their first send.
    rtt: Option<Rtt>,
    /// Doublings of the timeout kept for new frames since the last resend round, until a round trip is
    /// measured again (Karn).
    backoff_level: u32,
    resend_after: Duration,
    resend_max: Duration,
    window: u64,
    critical: bool,
    /// True after a resend, until an acknowledgement arrives (for one WARN per outage).
    waiting: bool,
}

impl Sender {
    pub(crate) fn open(config: &QueueConfig) -> Result<Self, QueueError> {
        Ok(Self {
            queue: FrameQueue::open(config)?,
            in_flight: BTreeMap::new(),
            received: None,
            last_progress: None,
            ack_interval: None,
            rtt: None,
            backoff_level: 0,
            resend_after: Duration::from_secs_f64(config.resend_after_s),
            resend_max: Duration::from_secs_f64(config.resend_max_s.max(config.resend_after_s)),
            window: u64::from(config.window_frames),
            critical: config.frames_are_critical,
            waiting: false,
        })
    }

    /// The seq the next queued frame gets.
    pub(crate) fn next_seq(&self) -> u64 {
        self.queue.next_seq()
    }

    /// The queue's stream, which every frame sent carries.
    #[cfg(test)]
    pub(crate) fn stream_id(&self) -> u64 {
        self.queue.stream_id()
    }

    /// Every seq below this is acknowledged or dropped.
    pub(crate) fn oldest_held_seq(&self) -> u64 {
        self.queue.oldest_held_seq()
    }

    pub(crate) fn stats(&self) -> QueueStats {
        self.queue.stats()
    }

    /// Whether the hub has received every queued frame. Frames received but not yet durable may still be
    /// queued (on disk they outlive the agent, for a hub crash).
    pub(crate) fn is_drained(&self) -> bool {
        self.first_unreceived().is_none()
    }

    /// Frames queued that the hub received but has not made durable yet.
    pub(crate) fn received_not_durable(&self) -> u64 {
        let floor = self.queue.oldest_held_seq();
        self.queue
            .seqs_from(floor)
            .filter(|s| self.was_received(*s))
            .count() as u64
    }

    fn was_received(&self, seq: u64) -> bool {
        self.received.as_ref().is_some_and(|ack| ack.covers(seq))
    }

    /// The oldest queued seq the hub has not received.
    fn first_unreceived(&self) -> Option<u64> {
        let floor = self.queue.oldest_held_seq();
        self.queue.seqs_from(floor).find(|s| !self.was_received(*s))
    }

    /// Queues an encoded frame (whose seq is [`Self::next_seq`]).
    pub(crate) fn push(&mut self, encoded: &[u8]) -> Result<Push, QueueError> {
        self.queue.push(encoded, self.critical)
    }

    /// Applies an acknowledgement that arrived at `now`: deletes the frames it makes durable and stops
    /// resending the ones it says were received. Returns how many frames it deleted.
    pub(crate) fn on_ack(&mut self, ack: &FrameAck, now: Instant) -> Result<u64, QueueError> {
        // 0: a hub before schema 1.4, which knows no streams.
        if ack.stream_id != 0 && ack.stream_id != self.queue.stream_id() {
            tracing::debug!(
                stream = ack.stream_id,
                ours = self.queue.stream_id(),
                "acknowledgement of another stream (this source's previous run); ignored"
            );
            return Ok(0);
        }
        let acked = match ack.durable_before_seq {
            Some(durable) => self.queue.ack(durable.min(ack.next_expected_seq), &[])?,
            None => {
                let held: Vec<(u64, u64)> = ack.held.iter().map(|r| (r.first, r.last)).collect();
                self.queue.ack(ack.next_expected_seq, &held)?
            }
        };
        if let Some(last) = &self.received {
            if ack.next_expected_seq < last.next_expected_seq {
                tracing::warn!(
                    expected = ack.next_expected_seq,
                    before = last.next_expected_seq,
                    "the hub expects older frames than it did (restarted from a snapshot?); resending from there"
                );
            }
        }
        // Karn's rule: only a frame put once times the round trip unambiguously; the newest such one.
        let sample = self
            .in_flight
            .iter()
            .filter(|(seq, f)| f.attempts == 1 && ack.covers(**seq))
            .map(|(_, f)| now.saturating_duration_since(f.first_at))
            .min();
        if let Some(r) = sample {
            self.rtt = Some(self.rtt.map_or_else(|| Rtt::first(r), |rtt| rtt.update(r)));
            self.backoff_level = 0;
        }
        let first_put = self
            .in_flight
            .iter()
            .filter(|(seq, _)| ack.covers(**seq))
            .map(|(_, f)| f.first_at)
            .min();
        self.in_flight.retain(|seq, _| !ack.covers(*seq));
        let newly_received = first_put.is_some();
        if let Some(first_put) = first_put {
            let since = self.last_progress.unwrap_or(first_put).max(first_put);
            let gap = now.saturating_duration_since(since);
            self.ack_interval = Some(match self.ack_interval {
                Some(mean) => mean.mul_f64(0.75) + gap.mul_f64(0.25),
                None => gap,
            });
            self.last_progress = Some(now);
        }
        self.received = Some(ack.clone());
        if (acked > 0 || newly_received) && self.waiting {
            self.waiting = false;
            let s = self.queue.stats();
            tracing::info!(
                queued = s.frames,
                bytes = s.bytes,
                "hub acknowledges again; sending the queue"
            );
        }
        Ok(acked)
    }

    /// The link to the router came back at `now`: what was in flight went down with the old transport, so
    /// it is due at once and its backoff starts over.
    pub(crate) fn on_link_reopened(&mut self, now: Instant) {
        let long_ago = now.checked_sub(self.resend_max).unwrap_or(now);
        for flight in self.in_flight.values_mut() {
            flight.at = long_ago;
            flight.attempts = 1;
        }
        self.last_progress = None;
        self.ack_interval = None;
        self.rtt = None;
        self.backoff_level = 0;
    }

    /// When an acknowledgement last covered a frame in flight.
    pub(crate) fn last_progress(&self) -> Option<Instant> {
        self.last_progress
    }

    /// The oldest queued seq the hub has not received, for reports.
    pub(crate) fn oldest_unreceived(&self) -> Option<u64> {
        self.first_unreceived()
    }

    /// How long the hub may go without advancing before the frames on their way count as lost: three of
    /// its mean acknowledgement intervals, and `resend_after_s` at least.
    fn liveness(&self) -> Duration {
        self.ack_interval
            .map_or(self.resend_after, |mean| (mean * 3).max(self.resend_after))
            .min(self.resend_max)
    }

    /// The resend timeout of a first send: RFC 6298's SRTT + 4·RTTVAR, at least `resend_after_s` (its
    /// value before any round trip is measured), at most `resend_max_s`.
    pub(crate) fn resend_timeout(&self) -> Duration {
        self.rtt
            .map_or(self.resend_after, |r| r.timeout().max(self.resend_after))
            .min(self.resend_max)
    }

    /// How long after its last put a frame put `attempts` times is resent: the resend timeout doubled per
    /// attempt after the first (RFC 6298 §5.5) — or, if more, per resend round since the last measured
    /// round trip — at most `resend_max_s`.
    fn backoff(&self, attempts: u32) -> Duration {
        let doublings = attempts.saturating_sub(1).max(self.backoff_level).min(16);
        (self.resend_timeout() * (1u32 << doublings)).min(self.resend_max)
    }

    /// The highest seq the hub's latest acknowledgement says it received, if any.
    fn highest_received(&self) -> Option<u64> {
        let ack = self.received.as_ref()?;
        let held = ack.held.iter().map(|r| r.last).max();
        let below = ack.next_expected_seq.checked_sub(1);
        held.max(below)
    }

    /// When the frame `seq`, last put as `flight`, is due again.
    fn resend_at(&self, seq: u64, flight: &Flight) -> Instant {
        let timer = flight.at + self.backoff(flight.attempts);
        let in_hole = self.highest_received().is_some_and(|h| h > seq);
        match (in_hole, self.last_progress) {
            // The hub advances and this frame is past all it has: on its way; wait until the hub stalls.
            (false, Some(progress)) => timer.max(progress + self.liveness()),
            _ => timer,
        }
    }

    /// When the next in-flight frame is due for resending.
    pub(crate) fn next_resend(&self) -> Option<Instant> {
        self.in_flight
            .iter()
            .map(|(seq, flight)| self.resend_at(*seq, flight))
            .min()
    }

    /// The longest resend interval any frame in flight is at now (0 with none in flight).
    pub(crate) fn current_backoff(&self) -> Duration {
        self.in_flight
            .values()
            .map(|f| self.backoff(f.attempts))
            .max()
            .unwrap_or_default()
    }

    /// The seqs to put now: within `window_frames` of the oldest one not received, not received, and never
    /// sent or due again ([`Self::resend_at`]); ascending.
    pub(crate) fn due(&self, now: Instant) -> Vec<u64> {
        let Some(first) = self.first_unreceived() else {
            return Vec::new();
        };
        let limit = first.saturating_add(self.window);
        self.queue
            .seqs_from(first)
            .take_while(|s| *s < limit)
            .filter(|s| !self.was_received(*s))
            .filter(|s| {
                self.in_flight
                    .get(s)
                    .is_none_or(|f| now >= self.resend_at(*s, f))
            })
            .collect()
    }

    /// Puts every frame of the window that was never sent or is due again, in seq order.
    pub(crate) async fn send_due(&mut self, cloud: &CloudOut) -> Result<Round, SendError> {
        let due = self.due(Instant::now());
        let mut round = Round::default();
        for seq in due {
            let Some(bytes) = self.queue.read(seq)? else {
                self.in_flight.remove(&seq);
                continue;
            };
            let mut frame = match CloudFrame::decode(&bytes) {
                Ok(f) => f,
                Err(e) => {
                    tracing::warn!(seq, "queued frame does not decode; discarded: {e}");
                    self.queue.discard(seq)?;
                    continue;
                }
            };
            frame.sent_unix_ns = unix_now_ns();
            frame.oldest_queued_seq = self.queue.oldest_held_seq();
            frame.stream_id = self.queue.stream_id();
            cloud.put(&frame).await?;
            self.mark_sent(seq, Instant::now(), &mut round);
        }
        if round.resent > 0 {
            self.backoff_level = (self.backoff_level + 1).min(16);
        }
        if round.resent > 0 && !self.waiting {
            self.waiting = true;
            let s = self.queue.stats();
            tracing::warn!(
                resent = round.resent,
                queued = s.frames,
                bytes = s.bytes,
                "no acknowledgement from the hub after {:?}; resending (backing off up to {:?}) and queueing",
                self.resend_after,
                self.resend_max
            );
        } else if round.resent > 0 {
            tracing::debug!(resent = round.resent, "resending unacknowledged frames");
        }
        Ok(round)
    }

    /// Notes that `seq` was put at `now`, as a first send or a resend.
    fn mark_sent(&mut self, seq: u64, now: Instant, round: &mut Round) {
        match self.in_flight.get_mut(&seq) {
            Some(flight) => {
                flight.at = now;
                flight.attempts = flight.attempts.saturating_add(1);
                round.resent += 1;
            }
            None => {
                let flight = Flight {
                    first_at: now,
                    at: now,
                    attempts: 1,
                };
                self.in_flight.insert(seq, flight);
                round.sent += 1;
            }
        }
    }

    /// Flushes the queue to disk.
    pub(crate) fn close(self) -> Result<(), QueueError> {
        self.queue.close()
    }
}

#[cfg(test)]
#[path = "sender_tests.rs"]
mod tests;
