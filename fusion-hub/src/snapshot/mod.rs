//! Map snapshots (issue #5): the map is saved every `interval_s` of wall time and on shutdown, and the
//! newest good snapshot is restored on start, so a hub restart loses at most one interval of fusion.
//!
//! - [`format`]: the file (magic, version, CRC-32 of header and payload, zstd-compressed tile layers); byte by
//!   byte in `docs/snapshots.md`.
//! - [`store`]: the directory (numbered files, atomic write by rename, the newest `keep` kept, bad files set
//!   aside as `.rejected`).
//! - [`Snapshotter`]: the hub's handle: restores at start, saves off the fusion task (the cells are copied,
//!   encoding and writing run on a blocking thread), counts what happened for the hub's `Health` gauges.
//!
//! Saves follow wall time, not capture time: a snapshot bounds what a crash of this process loses, which is
//! wall time of work, so a replay at 10× real time still saves once per `interval_s`.
//!
//! Each snapshot also records, per source, the seq below which every frame is in the map. Once the file is
//! written those frames are *durable*: the hub's `FrameAck.durable_before_seq` lets the edges delete them,
//! and not before, so the frames fused after the last snapshot are still queued at the edges when the hub
//! crashes, and are sent again to the hub that restores it (which skips the older ones as duplicates).

mod body;
pub mod format;
pub mod store;
#[cfg(test)]
mod tests;

use format::SnapshotMeta;
use sitetwin_core::elevation::{ElevationError, ElevationMap, MapSnapshot};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use store::SnapshotStore;

/// The hub's `[snapshot]` table.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SnapshotConfig {
    /// Directory of the snapshot files; none (the default) means no snapshots are written or read.
    pub dir: Option<PathBuf>,
    /// Wall time between snapshots, s (default 60).
    pub interval_s: f64,
    /// Snapshots kept, newest first (default 2, so one bad file still leaves one to restore).
    pub keep: u32,
}

impl Default for SnapshotConfig {
    fn default() -> Self {
        Self {
            dir: None,
            interval_s: 60.0,
            keep: 2,
        }
    }
}

impl SnapshotConfig {
    /// Checks the interval is a positive number of seconds and at least one snapshot is kept.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.interval_s.is_finite() && self.interval_s > 0.0) || self.keep == 0 {
            return Err(format!(
                "snapshot needs interval_s > 0 and keep >= 1, got {} s and {}",
                self.interval_s, self.keep
            ));
        }
        Ok(())
    }
}

/// Why a snapshot could not be written or restored.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// The file system refused.
    #[error("snapshot {op} {}: {source}", path.display())]
    Io {
        /// What was being done.
        op: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not a readable snapshot (truncated, corrupt, another version).
    #[error("snapshot {}: {source}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong with its bytes.
        source: format::FormatError,
    },
    /// The file reads but does not fit this hub's map (another grid, inconsistent tables).
    #[error("snapshot {}: {source}", path.display())]
    Map {
        /// The file.
        path: PathBuf,
        /// Why the map refused it.
        source: ElevationError,
    },
}

/// What the snapshots did, for the hub's gauges; shared with the saving thread.
#[derive(Debug, Default)]
pub struct SnapshotCounters {
    /// Snapshots written.
    pub written: AtomicU64,
    /// Snapshots that failed to write or to restore.
    pub errors: AtomicU64,
    /// Observed cells of the map restored at start.
    pub restored_cells: AtomicU64,
}

pub use format::StreamPos;

/// Per source, how far the map (or, for durability, a written snapshot) holds its frames.
pub type StreamSeqs = BTreeMap<String, StreamPos>;

/// The hub's snapshots: off without a `dir`.
#[derive(Debug)]
pub struct Snapshotter {
    config: SnapshotConfig,
    store: Option<Arc<Mutex<SnapshotStore>>>,
    counters: Arc<SnapshotCounters>,
    last_save: Instant,
    in_flight: Option<tokio::task::JoinHandle<()>>,
    /// What the newest written snapshot holds, per source.
    durable: StreamSeqs,
    /// Set by the saving thread when a snapshot is written: the stream table it holds.
    written: Arc<Mutex<Option<StreamSeqs>>>,
}

impl Snapshotter {
    /// Snapshots for `config`; nothing is read or written before [`Snapshotter::restore`].
    pub fn new(config: &SnapshotConfig) -> Self {
        Self {
            config: config.clone(),
            store: None,
            counters: Arc::default(),
            last_save: Instant::now(),
            in_flight: None,
            durable: StreamSeqs::new(),
            written: Arc::default(),
        }
    }

    /// Whether snapshots are written (a `dir` is set and usable).
    pub fn enabled(&self) -> bool {
        self.store.is_some()
    }

    /// With snapshots on, the seq below which every frame of `source`'s stream `stream_id` is in a written
    /// snapshot (0 when none holds any of that stream); `None` when snapshots are off.
    pub fn durable_before(&self, source: &str, stream_id: u64) -> Option<u64> {
        let pos = self
            .durable
            .get(source)
            .filter(|p| p.stream_id == stream_id);
        self.enabled()
            .then(|| pos.map_or(0, |p| p.fused_before_seq))
    }

    /// Takes note of snapshots written since the last call; returns whether durability moved.
    pub fn poll_written(&mut self) -> bool {
        let written = self
            .written
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take();
        let Some(seqs) = written else {
            return false;
        };
        for (source, pos) in seqs {
            let durable = self.durable.entry(source).or_insert(pos);
            if durable.stream_id != pos.stream_id || durable.fused_before_seq < pos.fused_before_seq
            {
                *durable = pos;
            }
        }
        true
    }

    /// Opens the directory and replaces `map` by the newest good snapshot, if any, returning the snapshot's
    /// stream table (empty without one). A file that fails is logged, counted and set aside; an unusable
    /// directory turns snapshots off for this run (ERROR).
    pub async fn restore(&mut self, map: &mut ElevationMap) -> StreamSeqs {
        let Some(dir) = self.config.dir.clone() else {
            return StreamSeqs::new();
        };
        let (keep, spec, fusion) = (self.config.keep as usize, map.spec(), *map.config());
        let opened = tokio::task::spawn_blocking(move || {
            SnapshotStore::open(&dir, keep).map(|store| {
                let restored = store.restore(spec, &fusion);
                (store, restored)
            })
        })
        .await;
        let (store, restored) = match opened {
            Ok(Ok(opened)) => opened,
            Ok(Err(e)) => {
                self.failed(&e, "snapshots are off for this run");
                return StreamSeqs::new();
            }
            Err(join) => {
                tracing::error!("snapshot restore task failed: {join}");
                return StreamSeqs::new();
            }
        };
        for e in &restored.errors {
            self.counters.errors.fetch_add(1, Ordering::Relaxed);
            tracing::warn!("{e}; set aside, trying an older snapshot");
        }
        let mut streams = StreamSeqs::new();
        if let Some((restored, path, meta)) = restored.map {
            *map = restored;
            let cells = map.observed_cells() as u64;
            self.counters.restored_cells.store(cells, Ordering::Relaxed);
            tracing::info!(path = %path.display(), cells, data_stamp_ns = meta.data_stamp_ns,
                sources = meta.streams.len(), "map restored");
            streams = meta.streams;
        } else {
            tracing::info!(dir = %store.dir().display(), "no snapshot to restore; starting empty");
        }
        self.durable = streams.clone();
        self.store = Some(Arc::new(Mutex::new(store)));
        self.last_save = Instant::now();
        streams
    }

    /// Starts a save in the background if `interval_s` has passed since the last one and none is running;
    /// `fused` is what the map holds of each source now.
    pub fn tick(
        &mut self,
        map: &ElevationMap,
        data_stamp_ns: i64,
        fused: impl FnOnce() -> StreamSeqs,
    ) {
        let due = Duration::from_secs_f64(self.config.interval_s);
        if self.store.is_none() || self.last_save.elapsed() < due {
            return;
        }
        if self.in_flight.as_ref().is_some_and(|h| !h.is_finished()) {
            tracing::debug!("previous snapshot still being written; skipping this one");
            return;
        }
        self.last_save = Instant::now();
        self.in_flight = self.spawn_save(map, data_stamp_ns, fused());
    }

    /// Waits for a running save, then saves `map` and waits for that too (the shutdown snapshot); takes
    /// note of what they made durable.
    pub async fn finish(&mut self, map: &ElevationMap, data_stamp_ns: i64, fused: StreamSeqs) {
        if let Some(running) = self.in_flight.take() {
            let _ = running.await;
        }
        if let Some(last) = self.spawn_save(map, data_stamp_ns, fused) {
            let _ = last.await;
        }
        self.poll_written();
    }

    /// The `Health` gauges: `snapshots_written`, `snapshot_errors`, `snapshot_restored_cells`.
    pub fn gauges(&self) -> [(String, f64); 3] {
        let c = &self.counters;
        let get = |v: &AtomicU64| v.load(Ordering::Relaxed) as f64;
        [
            ("snapshots_written".into(), get(&c.written)),
            ("snapshot_errors".into(), get(&c.errors)),
            ("snapshot_restored_cells".into(), get(&c.restored_cells)),
        ]
    }

    fn failed(&self, e: &SnapshotError, consequence: &str) {
        self.counters.errors.fetch_add(1, Ordering::Relaxed);
        tracing::error!("{e}; {consequence}");
    }

    /// Copies the map's cells here and encodes and writes them on a blocking thread.
    fn spawn_save(
        &self,
        map: &ElevationMap,
        data_stamp_ns: i64,
        fused: StreamSeqs,
    ) -> Option<tokio::task::JoinHandle<()>> {
        let store = Arc::clone(self.store.as_ref()?);
        let counters = Arc::clone(&self.counters);
        let written = Arc::clone(&self.written);
        let snapshot = map.snapshot();
        let meta = SnapshotMeta {
            saved_unix_ns: sitetwin_bus::unix_now_ns(),
            data_stamp_ns,
            streams: fused,
        };
        Some(tokio::task::spawn_blocking(move || {
            if save(&store, &counters, &snapshot, &meta) {
                *written.lock().unwrap_or_else(|p| p.into_inner()) = Some(meta.streams);
            }
        }))
    }
}

/// Encodes and writes one snapshot, counting and logging the outcome; returns whether it was written.
fn save(
    store: &Mutex<SnapshotStore>,
    counters: &SnapshotCounters,
    snapshot: &MapSnapshot,
    meta: &SnapshotMeta,
) -> bool {
    let started = Instant::now();
    let mut store = store.lock().unwrap_or_else(|p| p.into_inner());
    let written = format::encode(snapshot, meta)
        .map_err(|source| SnapshotError::Format {
            path: store.dir().to_path_buf(),
            source,
        })
        .and_then(|bytes| store.write(&bytes).map(|path| (path, bytes.len())));
    match written {
        Ok((path, bytes)) => {
            counters.written.fetch_add(1, Ordering::Relaxed);
            let ms = started.elapsed().as_millis() as u64;
            tracing::info!(path = %path.display(), bytes, tiles = snapshot.tiles.len(), ms, "map snapshot written");
            true
        }
        Err(e) => {
            counters.errors.fetch_add(1, Ordering::Relaxed);
            tracing::error!("{e}; the map will be saved again next interval (edges keep their frames until then)");
            false
        }
    }
}
