//! Store-and-forward of clouds: every encoded frame goes into the [`FrameQueue`] first and is sent from
//! there in seq order, with its original stamp; the hub's [`FrameAck`]s remove it.
//!
//! At most `window_frames` seqs from the oldest unacknowledged one are in flight, so the hub's in-order
//! buffer stays small; a frame not acknowledged within `resend_after_s` is sent again (a lost put, a cut
//! link, a hub that was down). A Zenoh put with no route is silently dropped, which is why only the
//! acknowledgement deletes a frame.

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

pub(crate) struct Sender {
    queue: FrameQueue,
    /// Seq → when it was last put.
    in_flight: BTreeMap<u64, Instant>,
    resend_after: Duration,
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
            resend_after: Duration::from_secs_f64(config.resend_after_s),
            window: u64::from(config.window_frames),
            critical: config.frames_are_critical,
            waiting: false,
        })
    }

    /// The seq the next queued frame gets.
    pub(crate) fn next_seq(&self) -> u64 {
        self.queue.next_seq()
    }

    /// Every seq below this is acknowledged or dropped.
    pub(crate) fn oldest_held_seq(&self) -> u64 {
        self.queue.oldest_held_seq()
    }

    pub(crate) fn stats(&self) -> QueueStats {
        self.queue.stats()
    }

    /// Whether every queued frame has been acknowledged.
    pub(crate) fn is_drained(&self) -> bool {
        self.queue.is_empty()
    }

    /// Queues an encoded frame (whose seq is [`Self::next_seq`]).
    pub(crate) fn push(&mut self, encoded: &[u8]) -> Result<Push, QueueError> {
        self.queue.push(encoded, self.critical)
    }

    /// Applies an acknowledgement; returns how many frames it removed.
    pub(crate) fn on_ack(&mut self, ack: &FrameAck) -> Result<u64, QueueError> {
        let held: Vec<(u64, u64)> = ack.held.iter().map(|r| (r.first, r.last)).collect();
        let acked = self.queue.ack(ack.next_expected_seq, &held)?;
        self.in_flight.retain(|seq, _| !ack.covers(*seq));
        if acked > 0 && self.waiting {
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

    /// When the oldest in-flight frame is due for resending.
    pub(crate) fn next_resend(&self) -> Option<Instant> {
        self.in_flight
            .values()
            .min()
            .map(|t| *t + self.resend_after)
    }

    /// Puts every frame of the window that was never sent or is due again, in seq order.
    pub(crate) async fn send_due(&mut self, cloud: &CloudOut) -> Result<Round, SendError> {
        let floor = self.queue.oldest_held_seq();
        let limit = floor.saturating_add(self.window);
        let now = Instant::now();
        let due: Vec<u64> = self
            .queue
            .seqs_from(floor)
            .take_while(|s| *s < limit)
            .filter(|s| {
                self.in_flight
                    .get(s)
                    .is_none_or(|t| now.duration_since(*t) >= self.resend_after)
            })
            .collect();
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
            cloud.put(&frame).await?;
            if self.in_flight.insert(seq, Instant::now()).is_some() {
                round.resent += 1;
            } else {
                round.sent += 1;
            }
        }
        if round.resent > 0 && !self.waiting {
            self.waiting = true;
            let s = self.queue.stats();
            tracing::warn!(
                resent = round.resent,
                queued = s.frames,
                bytes = s.bytes,
                "no acknowledgement from the hub after {:?}; resending and queueing",
                self.resend_after
            );
        } else if round.resent > 0 {
            tracing::debug!(resent = round.resent, "resending unacknowledged frames");
        }
        Ok(round)
    }

    /// Flushes the queue to disk.
    pub(crate) fn close(self) -> Result<(), QueueError> {
        self.queue.close()
    }
}
