//! The `column_progress` table (\[Photogrammetry\] §4.3–5): one row per column per scan epoch.

use super::{f64s, nullable_f64, time_column, u64s, utf8};
use crate::archive::schema::col;
use crate::archive::{Table, TableRows};
use arrow_array::RecordBatch;
use arrow_schema::ArrowError;

/// `column_progress`.
pub const COLUMN_PROGRESS: Table = Table {
    name: "column_progress",
    version: 2,
    description: "One row per column per scan epoch (the clouds of every column source within `[columns] epoch_gap_s` of each other): the as-built height from the points confined to the column's offset shells (\\[Photogrammetry\\] algorithms 1–4, `[columns] method`), its volume, and where it stands against the schedule (`[columns] thresholds`).",
    columns: &[
        col("time", "", "capture time of the epoch's last cloud"),
        col("column_id", "", "column id (IFC Name or Tag)"),
        col("global_id", "", "IFC GlobalId (empty from a column list without one)"),
        col("height_m", "m", "measured height above the column's base"),
        col("volume_m3", "m3", "height_m × the section's area"),
        col("design_height_m", "m", "height when finished (BIM)"),
        col("percent_complete", "%", "100 × height_m / design_height_m"),
        col("planned_percent", "%", "100 × the schedule's planned height at `time` / design_height_m"),
        col("status", "", "`not_started`, `on_schedule`, `ahead`, `behind` or `complete`"),
        col("points_in_shell", "", "points of the P0 shell below the height"),
        col("planned_height_m", "m", "the schedule's planned height at `time`"),
        col("delay_days", "d", "days behind plan (negative: ahead): time minus when the plan reaches height_m"),
        col("method", "", "`top_face`, `shell`, `seed` or `none` (not started)"),
        col("top_points", "", "points of the top face (method `top_face`)"),
        col("alignment_residual_m", "m", "RMS point-to-BIM distance after Algorithm 2, mean over the epoch's sources; null when no source aligned"),
        col("sources", "", "clouds (sources) in the epoch"),
        col("height_sigma_m", "m", "standard error of height_m (of the fused scans); null when nothing was measured"),
        col("fused_scans", "", "scans of the same height fused into height_m (`[columns] fusion_gate_sigmas`): this one and the ones before it since the column last changed"),
    ],
};

/// One `column_progress` row.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnProgressRow {
    /// ns.
    pub time_ns: i64,
    /// Column id.
    pub column_id: String,
    /// IFC GlobalId.
    pub global_id: String,
    /// m.
    pub height_m: f64,
    /// m³.
    pub volume_m3: f64,
    /// m.
    pub design_height_m: f64,
    /// %.
    pub percent_complete: f64,
    /// %.
    pub planned_percent: f64,
    /// Status name.
    pub status: &'static str,
    /// P0 points below the height.
    pub points_in_shell: u64,
    /// m.
    pub planned_height_m: f64,
    /// d.
    pub delay_days: f64,
    /// Height rule.
    pub method: &'static str,
    /// Top-face points.
    pub top_points: u64,
    /// m, NaN when none.
    pub alignment_residual_m: f64,
    /// Sources in the epoch.
    pub sources: u64,
    /// m, NaN when nothing was measured.
    pub height_sigma_m: f64,
    /// Scans fused into the height.
    pub fused_scans: u64,
}

impl TableRows for ColumnProgressRow {
    const TABLE: &'static Table = &COLUMN_PROGRESS;

    fn time_ns(&self) -> i64 {
        self.time_ns
    }

    fn batch(rows: &[Self]) -> Result<RecordBatch, ArrowError> {
        let f = |g: fn(&Self) -> f64| f64s(rows.iter().map(g));
        RecordBatch::try_from_iter([
            ("time", time_column(rows.iter().map(|r| r.time_ns))),
            ("column_id", utf8(rows.iter().map(|r| r.column_id.as_str()))),
            ("global_id", utf8(rows.iter().map(|r| r.global_id.as_str()))),
            ("height_m", f(|r| r.height_m)),
            ("volume_m3", f(|r| r.volume_m3)),
            ("design_height_m", f(|r| r.design_height_m)),
            ("percent_complete", f(|r| r.percent_complete)),
            ("planned_percent", f(|r| r.planned_percent)),
            ("status", utf8(rows.iter().map(|r| r.status))),
            (
                "points_in_shell",
                u64s(rows.iter().map(|r| r.points_in_shell)),
            ),
            ("planned_height_m", f(|r| r.planned_height_m)),
            ("delay_days", f(|r| r.delay_days)),
            ("method", utf8(rows.iter().map(|r| r.method))),
            ("top_points", u64s(rows.iter().map(|r| r.top_points))),
            (
                "alignment_residual_m",
                nullable_f64(rows.iter().map(|r| r.alignment_residual_m)),
            ),
            ("sources", u64s(rows.iter().map(|r| r.sources))),
            (
                "height_sigma_m",
                nullable_f64(rows.iter().map(|r| r.height_sigma_m)),
            ),
            ("fused_scans", u64s(rows.iter().map(|r| r.fused_scans))),
        ])
    }
}
