//! The store-and-forward queue: every encoded frame waits here, by seq, until the hub acknowledges it.
//!
//! On disk ([`QueueConfig::dir`] set) it is an append-only log of segment files (`segment.rs` has the
//! format) plus a small cursor file with the next seq and the oldest seq still held, so sequence numbers
//! continue across restarts and acknowledged frames are not sent again. A segment is deleted once every
//! frame in it is acknowledged (or dropped); the cursor is fsynced before any deletion.
//!
//! Durability: each record reaches the OS when it is appended (it survives a crash or kill of the agent);
//! with `fsync_every_append` it is also on the disk (survives power loss); otherwise a segment is fsynced
//! when sealed. On open, each segment is scanned and a torn or corrupt tail is truncated (counted in
//! [`QueueStats::corrupt_records`], logged at WARN): never a panic.
//!
//! The bound [`QueueConfig::max_bytes`] applies to the segment files (or, in memory, to the records).

mod config;
mod crc;
mod segment;
#[cfg(test)]
mod tests;

pub use config::{FullPolicy, QueueConfig};

use segment::HEADER;
use std::collections::BTreeMap;
use std::fs::File;
use std::path::PathBuf;

/// What went wrong with the queue's files.
#[derive(Debug, thiserror::Error)]
pub enum QueueError {
    /// A file could not be read, written or removed.
    #[error("queue file {}: {reason}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What the OS said.
        reason: String,
    },
    /// A file holds bytes that are not a valid record or cursor.
    #[error("queue file {} is corrupt at byte {offset}: {reason}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Where the bad bytes start.
        offset: u64,
        /// What is wrong.
        reason: String,
    },
}

/// The outcome of [`FrameQueue::push`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Push {
    /// The frame is queued under `seq`.
    Queued {
        /// Its sequence number.
        seq: u64,
    },
    /// No room, and the policy does not allow dropping what is there: retry after acknowledgements.
    Full,
}

/// Counters of the queue.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QueueStats {
    /// Frames held (not yet acknowledged).
    pub frames: u64,
    /// Bytes of the frames held (their records).
    pub bytes: u64,
    /// Bytes the queue occupies, which [`QueueConfig::max_bytes`] bounds: the segment files on disk
    /// (acknowledged records stay until their segment is deleted), the records in memory.
    pub file_bytes: u64,
    /// Frames dropped under the policy since open.
    pub dropped_frames: u64,
    /// Torn or corrupt records and cursors found (and skipped) since open.
    pub corrupt_records: u64,
    /// Frames acknowledged since open.
    pub acked_frames: u64,
    /// Frames found on disk at open.
    pub recovered_frames: u64,
}

enum Loc {
    Memory(Vec<u8>),
    Disk { segment: u64, offset: u64 },
}

struct Entry {
    payload_len: u32,
    critical: bool,
    loc: Loc,
}

impl Entry {
    fn record_len(&self) -> u64 {
        HEADER + u64::from(self.payload_len)
    }
}

#[derive(Debug, Default)]
struct SegmentInfo {
    len: u64,
    live_frames: usize,
    live_critical_bytes: u64,
}

struct DiskLog {
    dir: PathBuf,
    segments: BTreeMap<u64, SegmentInfo>,
    active: Option<(u64, File)>,
    next_id: u64,
    segment_bytes: u64,
    fsync_every_append: bool,
}

/// A bounded queue of encoded frames keyed by seq; see the module docs.
pub struct FrameQueue {
    policy: FullPolicy,
    max_bytes: u64,
    entries: BTreeMap<u64, Entry>,
    next_seq: u64,
    /// Seqs are unique within this stream (`CloudFrame.stream_id`): drawn at open in memory, kept in the
    /// cursor on disk.
    stream_id: u64,
    disk: Option<DiskLog>,
    live_bytes: u64,
    stats: QueueStats,
}

mod disk;

impl FrameQueue {
    /// Opens the queue of `config`: in memory when `dir` is empty, else the directory (created if needed)
    /// with whatever a previous run left in it.
    pub fn open(config: &QueueConfig) -> Result<Self, QueueError> {
        let mut queue = Self {
            policy: config.policy_when_full,
            max_bytes: config.max_bytes,
            entries: BTreeMap::new(),
            next_seq: 0,
            stream_id: new_stream_id(),
            disk: None,
            live_bytes: 0,
            stats: QueueStats::default(),
        };
        if !config.dir.as_os_str().is_empty() {
            queue.recover(config)?;
        }
        Ok(queue)
    }

    /// The seq the next pushed frame gets.
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// The queue's stream: with the seq, it names a frame uniquely across restarts of the agent.
    pub fn stream_id(&self) -> u64 {
        self.stream_id
    }

    /// The lowest seq held, or [`Self::next_seq`] when empty: every lower seq is acknowledged or dropped.
    pub fn oldest_held_seq(&self) -> u64 {
        self.entries.keys().next().copied().unwrap_or(self.next_seq)
    }

    /// Whether no frame is held.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Whether `seq` is held.
    pub fn contains(&self, seq: u64) -> bool {
        self.entries.contains_key(&seq)
    }

    /// Held seqs from `from` on, ascending.
    pub fn seqs_from(&self, from: u64) -> impl Iterator<Item = u64> + '_ {
        self.entries.range(from..).map(|(s, _)| *s)
    }

    /// Current counters.
    pub fn stats(&self) -> QueueStats {
        QueueStats {
            frames: self.entries.len() as u64,
            bytes: self.live_bytes,
            file_bytes: self.bytes(),
            ..self.stats
        }
    }

    fn bytes(&self) -> u64 {
        match &self.disk {
            Some(d) => d.segments.values().map(|s| s.len).sum(),
            None => self.live_bytes,
        }
    }

    /// Queues `payload` under the next seq, making room by the policy first.
    pub fn push(&mut self, payload: &[u8], critical: bool) -> Result<Push, QueueError> {
        let need = HEADER + payload.len() as u64;
        while self.bytes() + need > self.max_bytes {
            if self.policy == FullPolicy::Block || !self.evict_oldest_mapping()? {
                return Ok(Push::Full);
            }
        }
        let seq = self.next_seq;
        self.insert(seq, payload, critical)?;
        self.next_seq += 1;
        Ok(Push::Queued { seq })
    }

    /// The payload of `seq`: `None` when it is not held, or when its record turned out corrupt (then it is
    /// dropped, counted in `corrupt_records` and logged).
    pub fn read(&mut self, seq: u64) -> Result<Option<Vec<u8>>, QueueError> {
        let Some(entry) = self.entries.get(&seq) else {
            return Ok(None);
        };
        let (segment, offset) = match &entry.loc {
            Loc::Memory(bytes) => return Ok(Some(bytes.clone())),
            Loc::Disk { segment, offset } => (*segment, *offset),
        };
        let Some(disk) = &self.disk else {
            return Ok(None);
        };
        match segment::read_record(&segment::segment_path(&disk.dir, segment), offset, seq) {
            Ok(payload) => Ok(Some(payload)),
            Err(e @ QueueError::Corrupt { .. }) => {
                tracing::warn!(seq, "queued frame lost: {e}");
                self.stats.corrupt_records += 1;
                self.remove(seq);
                self.collect_garbage()?;
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }

    /// Removes `seq` because its bytes cannot be used (counted in `corrupt_records`).
    pub fn discard(&mut self, seq: u64) -> Result<(), QueueError> {
        if self.remove(seq).is_some() {
            self.stats.corrupt_records += 1;
            self.collect_garbage()?;
        }
        Ok(())
    }

    /// Marks acknowledged every seq below `next_expected` and in the inclusive `held` ranges; deletes
    /// segments left without frames. Returns how many frames were acknowledged.
    pub fn ack(&mut self, next_expected: u64, held: &[(u64, u64)]) -> Result<u64, QueueError> {
        let mut acked: Vec<u64> = self
            .entries
            .range(..next_expected)
            .map(|(s, _)| *s)
            .collect();
        for &(first, last) in held {
            if first <= last {
                acked.extend(self.entries.range(first..=last).map(|(s, _)| *s));
            }
        }
        for &seq in &acked {
            self.remove(seq);
        }
        self.stats.acked_frames += acked.len() as u64;
        if !acked.is_empty() {
            self.collect_garbage()?;
        }
        Ok(acked.len() as u64)
    }

    /// Flushes the active segment and the cursor to disk (a no-op in memory).
    pub fn close(mut self) -> Result<(), QueueError> {
        self.seal_active()?;
        self.write_cursor(true)
    }

    fn insert(&mut self, seq: u64, payload: &[u8], critical: bool) -> Result<(), QueueError> {
        let payload_len = payload.len() as u32;
        let loc = if self.disk.is_some() {
            let (segment, offset) = self.append(seq, payload, critical)?;
            Loc::Disk { segment, offset }
        } else {
            Loc::Memory(payload.to_vec())
        };
        self.live_bytes += HEADER + u64::from(payload_len);
        self.entries.insert(
            seq,
            Entry {
                payload_len,
                critical,
                loc,
            },
        );
        Ok(())
    }

    fn remove(&mut self, seq: u64) -> Option<Entry> {
        let entry = self.entries.remove(&seq)?;
        self.live_bytes -= entry.record_len().min(self.live_bytes);
        match &entry.loc {
            Loc::Memory(_) => {}
            Loc::Disk { segment, .. } => {
                if let Some(info) = self.disk.as_mut().and_then(|d| d.segments.get_mut(segment)) {
                    info.live_frames = info.live_frames.saturating_sub(1);
                    if entry.critical {
                        info.live_critical_bytes -=
                            entry.record_len().min(info.live_critical_bytes);
                    }
                }
            }
        }
        Some(entry)
    }

    /// Frees room under `drop_oldest_mapping`: false when only critical frames are left.
    fn evict_oldest_mapping(&mut self) -> Result<bool, QueueError> {
        if self.disk.is_some() {
            return self.evict_oldest_segment();
        }
        let oldest = self
            .entries
            .iter()
            .find(|(_, e)| !e.critical)
            .map(|(s, _)| *s);
        let Some(seq) = oldest else {
            return Ok(false);
        };
        self.remove(seq);
        self.stats.dropped_frames += 1;
        tracing::warn!(seq, "queue full: dropped the oldest mapping frame");
        Ok(true)
    }
}

/// A fresh, non-zero stream id: the process's random SipHash keys over the wall clock and the process id,
/// so two starts (or two agents) practically never share one.
fn new_stream_id() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    h.write_u128(now);
    h.write_u32(std::process::id());
    h.finish().max(1)
}
