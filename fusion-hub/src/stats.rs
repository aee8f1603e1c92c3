//! Per-source counters of the hub, shared with whoever wants to watch it run.

use sitetwin_core::stats::LogHistogram;
use sitetwin_proto::msg::SourceStats;
use std::collections::BTreeMap;
use std::sync::Mutex;

/// Counters for one source.
#[derive(Debug, Clone, Default)]
pub struct SourceCounters {
    /// Frames fused.
    pub frames: u64,
    /// Points given to the fusion rules (finite, registered; see the hub's fusion gauges for their outcome).
    pub points: u64,
    /// Encoded bytes received.
    pub bytes: u64,
    /// Messages that failed to decode.
    pub decode_errors: u64,
    /// Frames larger than `[admission] max_frame_bytes` (refused before decoding).
    pub oversized: u64,
    /// Frames stamped more than `[admission] max_future_s` ahead of the hub's clock (refused).
    pub future_stamps: u64,
    /// Frames of a schema major version this build does not read (refused; also in `decode_errors`).
    pub version_mismatches: u64,
    /// Points that were not finite (NaN, ±∞), left out of the map.
    pub non_finite_points: u64,
    /// Frames without a site pose (not fused until registered).
    pub unregistered: u64,
    /// Frames held now while their source is registered from spheres (fused once it is).
    pub held: u64,
    /// Frames missing for good by sequence number (never received, and no longer held by the edge).
    pub gaps: u64,
    /// Frames received again (resends of frames already fused or held); acknowledged, not fused.
    pub duplicates: u64,
    /// Frames handed to fusion with a seq not above the previous one (0 unless a bug or an edge whose
    /// queue was reset).
    pub out_of_order: u64,
    /// Times the source's edge came back with a fresh queue (a new `stream_id`, seqs from 0 again).
    pub stream_restarts: u64,
    /// Frames of a stream that had ended (late resends from before a restart, or two agents sharing the
    /// source's name); not fused.
    pub retired_stream_frames: u64,
    /// Sequence number of the last frame handed to fusion.
    pub last_seq: Option<u64>,
    /// Publish-to-fuse latency, ms.
    pub latency_ms: LogHistogram,
}

impl SourceCounters {
    /// The wire form.
    pub fn to_stats(&self, source: &str) -> SourceStats {
        SourceStats {
            source: source.to_string(),
            stage: "hub".into(),
            frames: self.frames,
            points: self.points,
            bytes: self.bytes,
            decode_errors: self.decode_errors,
            gaps: self.gaps,
            last_seq: self.last_seq.unwrap_or(0),
            latency_p50_ms: self.latency_ms.quantile(0.5).unwrap_or(0.0),
            latency_p95_ms: self.latency_ms.quantile(0.95).unwrap_or(0.0),
            latency_max_ms: self.latency_ms.max(),
        }
    }
}

/// All sources' counters; cheap to read from another task.
#[derive(Debug, Default)]
pub struct HubMetrics {
    sources: Mutex<BTreeMap<String, SourceCounters>>,
}

impl HubMetrics {
    /// Applies `f` to the counters of `source`.
    pub fn update<R>(&self, source: &str, f: impl FnOnce(&mut SourceCounters) -> R) -> R {
        let mut map = self.sources.lock().unwrap_or_else(|p| p.into_inner());
        f(map.entry(source.to_string()).or_default())
    }

    /// A copy of every source's counters.
    pub fn snapshot(&self) -> BTreeMap<String, SourceCounters> {
        self.sources
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }

    /// Frames fused from `source` so far.
    pub fn frames(&self, source: &str) -> u64 {
        self.snapshot().get(source).map_or(0, |c| c.frames)
    }
}
