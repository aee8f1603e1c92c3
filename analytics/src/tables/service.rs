//! `map_coverage` and `pipeline_stats`: how much of the site the map has seen, and every service's counters.

use super::{f64s, time_column, u64s, utf8};
use crate::archive::schema::col;
use crate::archive::{Table, TableRows};
use crate::coverage::Coverage;
use arrow_array::RecordBatch;
use arrow_schema::ArrowError;
use sitetwin_proto::msg::{Health, ServiceState};

/// `map_coverage`.
pub const MAP_COVERAGE: Table = Table {
    name: "map_coverage",
    version: 2,
    description: "How much of the site the elevation map has observed: one row per `coverage_interval_s` of capture time (and one at shutdown).",
    columns: &[
        col("time", "", "newest capture time fused into any tile the row accounts for"),
        col("site_id", "", "site name"),
        col("layer", "", "map layer group (`elevation`)"),
        col("tiles", "", "tiles observed so far"),
        col("observed_cells", "", "cells with at least one fused point"),
        col("observed_area_m2", "m2", "observed cells × cell area"),
        col("mean_height_m", "m", "mean fused height over observed cells, site frame"),
        col("tile_updates", "", "tile messages applied so far"),
    ],
};

/// `pipeline_stats`.
pub const PIPELINE_STATS: Table = Table {
    name: "pipeline_stats",
    version: 2,
    description: "Every service's counters for every source, one row per (service, instance, stage, source) each time they changed before a flush; the latest row of a key is its current state.",
    columns: &[
        col("time", "", "wall clock of the health message the row comes from"),
        col("site_id", "", "site name"),
        col("service", "", "`edge`, `hub` or `analytics`"),
        col("instance", "", "instance name (the edge's source name, `hub`, `analytics`)"),
        col("state", "", "`starting`, `running`, `degraded`, `stopped` (final counters)"),
        col("stage", "", "pipeline stage the counters describe"),
        col("source", "", "the source the counters are for (for analytics: `hub`, its tile stream)"),
        col("frames", "", "frames published (edge), fused (hub), tiles received (analytics)"),
        col("points", "", "points published / fused"),
        col("bytes", "", "encoded bytes published / received"),
        col("decode_errors", "", "messages that failed to decode (edge: frames that failed to encode)"),
        col("gaps", "", "frames missing by sequence number when a newer one arrived"),
        col("last_seq", "", "highest sequence number"),
        col("latency_p50_ms", "ms", "publish-to-fuse latency, median (hub rows)"),
        col("latency_p95_ms", "ms", "publish-to-fuse latency, 95th percentile (hub rows)"),
        col("latency_max_ms", "ms", "publish-to-fuse latency, maximum (hub rows)"),
    ],
};

/// One `map_coverage` row.
#[derive(Debug, Clone, PartialEq)]
pub struct CoverageRow {
    /// Site name.
    pub site: String,
    /// Map layer group.
    pub layer: String,
    /// The coverage at that time.
    pub coverage: Coverage,
}

impl TableRows for CoverageRow {
    const TABLE: &'static Table = &MAP_COVERAGE;

    fn time_ns(&self) -> i64 {
        self.coverage.stamp_ns
    }

    fn batch(rows: &[Self]) -> Result<RecordBatch, ArrowError> {
        RecordBatch::try_from_iter([
            (
                "time",
                time_column(rows.iter().map(|r| r.coverage.stamp_ns)),
            ),
            ("site_id", utf8(rows.iter().map(|r| r.site.as_str()))),
            ("layer", utf8(rows.iter().map(|r| r.layer.as_str()))),
            ("tiles", u64s(rows.iter().map(|r| r.coverage.tiles))),
            (
                "observed_cells",
                u64s(rows.iter().map(|r| r.coverage.observed_cells)),
            ),
            (
                "observed_area_m2",
                f64s(rows.iter().map(|r| r.coverage.observed_area_m2)),
            ),
            (
                "mean_height_m",
                f64s(rows.iter().map(|r| r.coverage.mean_height_m)),
            ),
            (
                "tile_updates",
                u64s(rows.iter().map(|r| r.coverage.tile_updates)),
            ),
        ])
    }
}

/// One `pipeline_stats` row: a service's counters for one source, from its latest `Health`.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineRow {
    /// Wall time of the health message, ns since the Unix epoch.
    pub time_ns: i64,
    /// Site.
    pub site: String,
    /// Service that reported ("edge", "hub", "analytics").
    pub service: String,
    /// Service instance.
    pub instance: String,
    /// Service state ("running", "stopped", ...).
    pub state: String,
    /// The counters.
    pub stats: sitetwin_proto::msg::SourceStats,
}

/// Lower-case name of a service state, as stored in `pipeline_stats.state`.
pub fn state_name(state: ServiceState) -> &'static str {
    match state {
        ServiceState::Starting => "starting",
        ServiceState::Running => "running",
        ServiceState::Degraded => "degraded",
        ServiceState::Stopped => "stopped",
    }
}

impl PipelineRow {
    /// One row per source in a health message.
    pub fn from_health(h: &Health) -> Vec<PipelineRow> {
        h.sources
            .iter()
            .map(|s| PipelineRow {
                time_ns: h.stamp_ns,
                site: h.site.clone(),
                service: h.service.clone(),
                instance: h.instance.clone(),
                state: state_name(h.state).to_string(),
                stats: s.clone(),
            })
            .collect()
    }
}

impl TableRows for PipelineRow {
    const TABLE: &'static Table = &PIPELINE_STATS;

    fn time_ns(&self) -> i64 {
        self.time_ns
    }

    fn batch(rows: &[Self]) -> Result<RecordBatch, ArrowError> {
        RecordBatch::try_from_iter([
            ("time", time_column(rows.iter().map(|r| r.time_ns))),
            ("site_id", utf8(rows.iter().map(|r| r.site.as_str()))),
            ("service", utf8(rows.iter().map(|r| r.service.as_str()))),
            ("instance", utf8(rows.iter().map(|r| r.instance.as_str()))),
            ("state", utf8(rows.iter().map(|r| r.state.as_str()))),
            ("stage", utf8(rows.iter().map(|r| r.stats.stage.as_str()))),
            ("source", utf8(rows.iter().map(|r| r.stats.source.as_str()))),
            ("frames", u64s(rows.iter().map(|r| r.stats.frames))),
            ("points", u64s(rows.iter().map(|r| r.stats.points))),
            ("bytes", u64s(rows.iter().map(|r| r.stats.bytes))),
            (
                "decode_errors",
                u64s(rows.iter().map(|r| r.stats.decode_errors)),
            ),
            ("gaps", u64s(rows.iter().map(|r| r.stats.gaps))),
            ("last_seq", u64s(rows.iter().map(|r| r.stats.last_seq))),
            (
                "latency_p50_ms",
                f64s(rows.iter().map(|r| r.stats.latency_p50_ms)),
            ),
            (
                "latency_p95_ms",
                f64s(rows.iter().map(|r| r.stats.latency_p95_ms)),
            ),
            (
                "latency_max_ms",
                f64s(rows.iter().map(|r| r.stats.latency_max_ms)),
            ),
        ])
    }
}
