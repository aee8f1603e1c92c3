//! The forwarding task: takes encoded clouds from the agent's loop into the queue, sends them, applies
//! the hub's acknowledgements and resends. It runs apart from the loop that publishes poses and joints,
//! so a cloud put waiting for a slow link never delays them.

use crate::agent::{EdgeError, EdgeMetrics};
use crate::queue::Push;
use crate::sender::{CloudOut, Sender};
use sitetwin_proto::msg::FrameAck;
use sitetwin_proto::WireMessage;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, watch};
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

/// An encoded frame on its way into the queue.
pub(crate) struct Encoded {
    /// The seq encoded in it: the queue's next seq when it is pushed.
    pub seq: u64,
    /// Points in the frame.
    pub points: u64,
    /// The encoded `CloudFrame`.
    pub bytes: Vec<u8>,
}

/// What the forwarding task works with.
pub(crate) struct Forward {
    pub sender: Sender,
    pub cloud: CloudOut,
    pub acks: Subscriber<FifoChannelHandler<Sample>>,
    pub metrics: Arc<EdgeMetrics>,
    pub source: String,
    /// Changes each time the session's link to its router comes back.
    pub link_reopened: watch::Receiver<u64>,
    /// Once the input has ended, how long without an advancing acknowledgement before giving up.
    pub drain_timeout: Duration,
}

impl Forward {
    /// Runs until `frames` is closed and the hub has received every frame, or until `stop`; flushes the
    /// queue (which keeps, on disk, the frames not yet durable at the hub). Once `frames` is closed, an
    /// acknowledgement must advance within `drain_timeout`, or the run ends with
    /// [`EdgeError::Undelivered`] instead of waiting for a hub that does not answer.
    pub(crate) async fn run(
        mut self,
        mut frames: mpsc::Receiver<Encoded>,
        mut stop: watch::Receiver<bool>,
    ) -> Result<(), EdgeError> {
        // A frame that did not fit yet: no other is taken (the source waits) until acks make room.
        let mut waiting: Option<Encoded> = None;
        let mut blocked_logged = false;
        let mut frames_done = false;
        // Since when the drain has waited: the input's end, or the last acknowledgement that advanced.
        let mut drain_since = Instant::now();
        let mut link_reopened = self.link_reopened.clone();
        loop {
            if let Some(frame) = waiting.take() {
                waiting = self.offer(frame, &mut blocked_logged)?;
            }
            let round = self.sender.send_due(&self.cloud).await?;
            self.metrics
                .resent_frames
                .fetch_add(round.resent, Ordering::Relaxed);
            self.note_queue();
            if frames_done && waiting.is_none() && self.sender.is_drained() {
                break;
            }
            let drain_deadline = drain_since + self.drain_timeout;
            if frames_done && Instant::now() >= drain_deadline {
                return Err(self.undelivered());
            }
            let mut wake = self
                .sender
                .next_resend()
                .unwrap_or_else(|| Instant::now() + Duration::from_secs(1));
            if frames_done {
                wake = wake.min(drain_deadline);
            }
            tokio::select! {
                frame = frames.recv(), if waiting.is_none() && !frames_done => match frame {
                    Some(frame) => waiting = Some(frame),
                    None => {
                        frames_done = true;
                        drain_since = Instant::now();
                    }
                },
                sample = self.acks.recv_async() => {
                    if let Ok(sample) = sample {
                        if self.apply_ack(&sample.payload().to_bytes())? {
                            drain_since = Instant::now();
                        }
                    }
                }
                changed = link_reopened.changed() => {
                    if changed.is_ok() {
                        tracing::info!(source = %self.source, "link back: resending what was in flight");
                        self.sender.on_link_reopened(Instant::now());
                    }
                }
                _ = tokio::time::sleep_until(wake.into()) => {}
                _ = stop.changed() => break,
            }
        }
        if let Some(lost) = waiting {
            self.metrics.dropped_frames.fetch_add(1, Ordering::Relaxed);
            tracing::warn!(
                seq = lost.seq,
                "stopped with a frame the full queue could not take; dropped"
            );
        }
        self.note_queue();
        let left = self.sender.stats();
        let not_durable = self.sender.received_not_durable();
        if left.frames > not_durable {
            tracing::warn!(
                source = %self.source,
                frames = left.frames - not_durable,
                bytes = left.bytes,
                "stopping with frames the hub has not received"
            );
        }
        if not_durable > 0 {
            tracing::info!(
                source = %self.source,
                frames = not_durable,
                "stopping with frames the hub received but has not saved in a snapshot yet; kept in the queue"
            );
        }
        self.sender.close()?;
        Ok(())
    }

    /// Pushes `frame` into the queue; gives it back when the queue is full.
    fn offer(
        &mut self,
        frame: Encoded,
        blocked_logged: &mut bool,
    ) -> Result<Option<Encoded>, EdgeError> {
        let dropped_before = self.sender.stats().dropped_frames;
        match self.sender.push(&frame.bytes)? {
            Push::Queued { seq } => {
                if seq != frame.seq {
                    tracing::error!(
                        seq,
                        encoded = frame.seq,
                        "queue seq differs from the frame's"
                    );
                }
                let m = &self.metrics;
                m.frames.fetch_add(1, Ordering::Relaxed);
                m.points.fetch_add(frame.points, Ordering::Relaxed);
                m.cloud_bytes
                    .fetch_add(frame.bytes.len() as u64, Ordering::Relaxed);
                let dropped = self.sender.stats().dropped_frames - dropped_before;
                m.dropped_frames.fetch_add(dropped, Ordering::Relaxed);
                *blocked_logged = false;
                tracing::trace!(seq, points = frame.points, "frame queued");
                Ok(None)
            }
            Push::Full => {
                if !*blocked_logged {
                    *blocked_logged = true;
                    tracing::warn!(
                        seq = frame.seq,
                        "queue full of frames that may not be dropped; source blocked until the hub acknowledges"
                    );
                }
                Ok(Some(frame))
            }
        }
    }

    /// Applies an acknowledgement; true if it advanced (deleted frames or covered ones in flight).
    fn apply_ack(&mut self, bytes: &[u8]) -> Result<bool, EdgeError> {
        match FrameAck::decode(bytes) {
            Ok(ack) if ack.source == self.source => {
                let now = Instant::now();
                let acked = self.sender.on_ack(&ack, now)?;
                self.metrics
                    .acked_frames
                    .fetch_add(acked, Ordering::Relaxed);
                Ok(acked > 0 || self.sender.last_progress() == Some(now))
            }
            Ok(ack) => {
                tracing::warn!(source = %ack.source, "acknowledgement for another source; ignored");
                Ok(false)
            }
            Err(e) => {
                tracing::warn!("cannot decode a frame acknowledgement: {e}");
                Ok(false)
            }
        }
    }

    /// The error a drain that timed out ends with.
    fn undelivered(&self) -> EdgeError {
        let stats = self.sender.stats();
        let not_received = stats.frames - self.sender.received_not_durable().min(stats.frames);
        EdgeError::Undelivered {
            source_name: self.source.clone(),
            frames: not_received,
            oldest_seq: self.sender.oldest_unreceived().unwrap_or(0),
            waited_s: self.drain_timeout.as_secs_f64(),
        }
    }

    fn note_queue(&self) {
        let s = self.sender.stats();
        let m = &self.metrics;
        m.queue_frames.store(s.frames, Ordering::Relaxed);
        m.queue_bytes.store(s.bytes, Ordering::Relaxed);
        m.queue_file_bytes.store(s.file_bytes, Ordering::Relaxed);
        m.corrupt_records
            .store(s.corrupt_records, Ordering::Relaxed);
        m.acked_below_seq
            .store(self.sender.oldest_held_seq(), Ordering::Relaxed);
        m.next_seq.store(self.sender.next_seq(), Ordering::Relaxed);
        m.resend_backoff_ms.store(
            self.sender.current_backoff().as_millis() as u64,
            Ordering::Relaxed,
        );
    }
}
