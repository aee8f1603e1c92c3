//! Row types of the archived tables and their Arrow schemas. Column names are a public contract
//! (docs/tables.md); change them only with a schema version bump.

use crate::coverage::Coverage;
use arrow_array::{
    ArrayRef, Float64Array, RecordBatch, StringArray, TimestampNanosecondArray, UInt64Array,
};
use arrow_schema::ArrowError;
use sitetwin_proto::msg::{Health, ServiceState};
use std::sync::Arc;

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

fn time_column(ns: impl IntoIterator<Item = i64>) -> ArrayRef {
    Arc::new(TimestampNanosecondArray::from_iter_values(ns).with_timezone("UTC"))
}

fn utf8<'a>(values: impl IntoIterator<Item = &'a str>) -> ArrayRef {
    Arc::new(StringArray::from_iter_values(values))
}

fn u64s(values: impl IntoIterator<Item = u64>) -> ArrayRef {
    Arc::new(UInt64Array::from_iter_values(values))
}

fn f64s(values: impl IntoIterator<Item = f64>) -> ArrayRef {
    Arc::new(Float64Array::from_iter_values(values))
}

/// `map_coverage`: time, site, layer, tiles, observed_cells, observed_area_m2, mean_height_m, tile_updates.
pub fn coverage_batch(rows: &[CoverageRow]) -> Result<RecordBatch, ArrowError> {
    RecordBatch::try_from_iter([
        (
            "time",
            time_column(rows.iter().map(|r| r.coverage.stamp_ns)),
        ),
        ("site", utf8(rows.iter().map(|r| r.site.as_str()))),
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

/// `pipeline_stats`: time, site, service, instance, state, stage, source, frames, points, bytes,
/// decode_errors, gaps, last_seq, latency_p50_ms, latency_p95_ms, latency_max_ms.
pub fn pipeline_batch(rows: &[PipelineRow]) -> Result<RecordBatch, ArrowError> {
    RecordBatch::try_from_iter([
        ("time", time_column(rows.iter().map(|r| r.time_ns))),
        ("site", utf8(rows.iter().map(|r| r.site.as_str()))),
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
