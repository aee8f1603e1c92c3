//! The `[queue]` table of the edge config: the store-and-forward queue of encoded frames.

use std::path::PathBuf;

/// What to do when a new frame does not fit in `max_bytes`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FullPolicy {
    /// Drop the oldest mapping frames (a segment at a time on disk) to keep the newest; frames marked
    /// analytics-critical are kept. When only critical frames are left, the source is blocked until the
    /// hub acknowledges some. Every drop is counted (`dropped_frames`) and logged at WARN.
    #[default]
    DropOldestMapping,
    /// Never drop: block the source until the hub acknowledges frames.
    Block,
}

/// Store-and-forward settings. Defaults: in memory, 1 GiB, keep the newest mapping frames.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QueueConfig {
    /// Directory of the on-disk queue, one per source (e.g. `/var/lib/sitetwin/queue/excavator1`). Empty:
    /// the queue lives in memory and is lost when the agent stops.
    pub dir: PathBuf,
    /// Bound on the queue: bytes of segment files on disk (or of frames in memory).
    pub max_bytes: u64,
    /// What to do when a frame does not fit.
    pub policy_when_full: FullPolicy,
    /// Whether this source's frames are analytics-critical (never dropped by `drop_oldest_mapping`), e.g.
    /// a column mast's hourly scans. Mapping frames (a cab LiDAR at 10 Hz) are not.
    pub frames_are_critical: bool,
    /// Frames sent but not acknowledged by the hub after this long are sent again, s.
    pub resend_after_s: f64,
    /// The resend interval doubles with each attempt of a frame, up to this, s.
    pub resend_max_s: f64,
    /// Once the input has ended, the agent waits for the hub to receive what is queued; if no
    /// acknowledgement advances for this long it stops with an error naming the frames left (which stay
    /// in an on-disk queue for the next run), s.
    pub drain_timeout_s: f64,
    /// At most this many frames beyond the oldest unacknowledged one are in flight.
    pub window_frames: u32,
    /// Frames whose encoding is larger than this go out as `CloudChunk`s of at most this many bytes, so
    /// one big frame is many bounded messages, bytes.
    pub chunk_bytes: u32,
    /// fsync every append (survives power loss, costs a disk flush per frame). Off: records reach the OS at
    /// once (they survive a crash or kill of the agent) and a segment is fsynced when it is sealed.
    pub fsync_every_append: bool,
}

impl Default for QueueConfig {
    fn default() -> Self {
        Self {
            dir: PathBuf::new(),
            max_bytes: 1 << 30,
            policy_when_full: FullPolicy::DropOldestMapping,
            frames_are_critical: false,
            resend_after_s: 2.0,
            resend_max_s: 30.0,
            drain_timeout_s: 120.0,
            window_frames: 16,
            chunk_bytes: 256 * 1024,
            fsync_every_append: false,
        }
    }
}

impl QueueConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), String> {
        if self.max_bytes < 64 * 1024 {
            return Err(format!(
                "queue.max_bytes = {} is below 64 KiB",
                self.max_bytes
            ));
        }
        if !(self.resend_after_s.is_finite() && self.resend_after_s > 0.0) {
            return Err(format!(
                "queue.resend_after_s = {} must be > 0",
                self.resend_after_s
            ));
        }
        if !(self.resend_max_s.is_finite() && self.resend_max_s >= self.resend_after_s) {
            return Err(format!(
                "queue.resend_max_s = {} must be at least resend_after_s = {}",
                self.resend_max_s, self.resend_after_s
            ));
        }
        if !(self.drain_timeout_s.is_finite() && self.drain_timeout_s > 0.0) {
            return Err(format!(
                "queue.drain_timeout_s = {} must be > 0",
                self.drain_timeout_s
            ));
        }
        if self.chunk_bytes < 1024 {
            return Err(format!(
                "queue.chunk_bytes = {} is below 1 KiB",
                self.chunk_bytes
            ));
        }
        if self.window_frames == 0 {
            return Err("queue.window_frames must be at least 1".into());
        }
        Ok(())
    }

    /// Size at which an on-disk segment is sealed and a new one started: an eighth of the bound, between
    /// 64 KiB and 64 MiB. Dropping under `drop_oldest_mapping` frees space a segment at a time.
    pub fn segment_bytes(&self) -> u64 {
        (self.max_bytes / 8).clamp(64 * 1024, 64 << 20)
    }
}
