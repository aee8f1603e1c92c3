//! The grading tables: productivity per interval, design-point snapshots, and the as-built surface.

use super::{f64s, nullable_f64, nullable_time, time_column, u64s, utf8};
use crate::archive::schema::col;
use crate::archive::{Table, TableRows};
use arrow_array::RecordBatch;
use arrow_schema::ArrowError;

/// `grading_productivity`.
pub const GRADING_PRODUCTIVITY: Table = Table {
    name: "grading_productivity",
    version: 1,
    description: "Grading productivity (\\[Molaei\\] eq 1, Q = A/T): one row per update interval × design × machine (every machine seen so far, and `unattributed`). Gains and losses are the machine's; the area, percentage and volume columns are the design's at the end of the interval, the same on every machine's row. Summing `area_gained_m2 − area_lost_m2` over all rows of a design gives its graded area.",
    columns: &[
        col("time", "", "end of the interval, capture time"),
        col("site_id", "", "site name"),
        col("design_id", "", "design id from the site file"),
        col("machine_id", "", "machine credited (its bucket passed within `bucket_radius_m`), or `unattributed`"),
        col("interval_s", "s", "length of the interval"),
        col("area_gained_m2", "m2", "area of design points that became valid"),
        col("area_lost_m2", "m2", "area of valid design points that left the tolerance or became stale"),
        col("productivity_m2_per_s", "m2/s", "(gained − lost) / interval; may be negative"),
        col("graded_area_m2", "m2", "valid area of the design"),
        col("design_area_m2", "m2", "area of the design"),
        col("percent_complete", "%", "graded / design area × 100"),
        col("cut_remaining_m3", "m3", "material above the design over observed points"),
        col("fill_remaining_m3", "m3", "material missing below the design over observed points"),
    ],
};

/// One `grading_productivity` row.
#[derive(Debug, Clone, PartialEq)]
pub struct GradingRow {
    /// End of the interval, ns.
    pub time_ns: i64,
    /// Site.
    pub site_id: String,
    /// Design.
    pub design_id: String,
    /// Machine or `unattributed`.
    pub machine_id: String,
    /// Interval, s.
    pub interval_s: f64,
    /// m².
    pub area_gained_m2: f64,
    /// m².
    pub area_lost_m2: f64,
    /// m²/s.
    pub productivity_m2_per_s: f64,
    /// m².
    pub graded_area_m2: f64,
    /// m².
    pub design_area_m2: f64,
    /// %.
    pub percent_complete: f64,
    /// m³.
    pub cut_remaining_m3: f64,
    /// m³.
    pub fill_remaining_m3: f64,
}

impl TableRows for GradingRow {
    const TABLE: &'static Table = &GRADING_PRODUCTIVITY;

    fn time_ns(&self) -> i64 {
        self.time_ns
    }

    fn batch(rows: &[Self]) -> Result<RecordBatch, ArrowError> {
        let f = |get: fn(&GradingRow) -> f64| f64s(rows.iter().map(get));
        RecordBatch::try_from_iter([
            ("time", time_column(rows.iter().map(|r| r.time_ns))),
            ("site_id", utf8(rows.iter().map(|r| r.site_id.as_str()))),
            ("design_id", utf8(rows.iter().map(|r| r.design_id.as_str()))),
            (
                "machine_id",
                utf8(rows.iter().map(|r| r.machine_id.as_str())),
            ),
            ("interval_s", f(|r| r.interval_s)),
            ("area_gained_m2", f(|r| r.area_gained_m2)),
            ("area_lost_m2", f(|r| r.area_lost_m2)),
            ("productivity_m2_per_s", f(|r| r.productivity_m2_per_s)),
            ("graded_area_m2", f(|r| r.graded_area_m2)),
            ("design_area_m2", f(|r| r.design_area_m2)),
            ("percent_complete", f(|r| r.percent_complete)),
            ("cut_remaining_m3", f(|r| r.cut_remaining_m3)),
            ("fill_remaining_m3", f(|r| r.fill_remaining_m3)),
        ])
    }
}

/// `grading_cells`.
pub const GRADING_CELLS: Table = Table {
    name: "grading_cells",
    version: 1,
    description: "Snapshots of every design point (\\[Molaei\\] Fig 14's status map), every `cells_interval_s` of capture time and at shutdown.",
    columns: &[
        col("time", "", "capture time of the snapshot"),
        col("design_id", "", "design id"),
        col("x_m", "m", "design point, site frame (east)"),
        col("y_m", "m", "design point, site frame (north)"),
        col("z_design_m", "m", "design height"),
        col("z_actual_m", "m", "mean fused height over the point's ROI (eq 8); null before it was observed"),
        col("error_m", "m", "z_actual − z_design (positive: cut remaining); null before observed"),
        col("status", "", "`valid`, `invalid`, `unobserved` or `stale` (a bucket passed after the map last saw it)"),
        col("last_observed", "", "capture time of the newest map cell behind z_actual; null before observed"),
    ],
};

/// One `grading_cells` row.
#[derive(Debug, Clone, PartialEq)]
pub struct GradingCellRow {
    /// Snapshot time, ns.
    pub time_ns: i64,
    /// Design.
    pub design_id: String,
    /// m.
    pub x_m: f64,
    /// m.
    pub y_m: f64,
    /// m.
    pub z_design_m: f64,
    /// m, NaN before observed.
    pub z_actual_m: f64,
    /// `valid`, `invalid`, `unobserved`, `stale`.
    pub status: &'static str,
    /// ns, `None` before observed.
    pub last_observed_ns: Option<i64>,
}

impl TableRows for GradingCellRow {
    const TABLE: &'static Table = &GRADING_CELLS;

    fn time_ns(&self) -> i64 {
        self.time_ns
    }

    fn batch(rows: &[Self]) -> Result<RecordBatch, ArrowError> {
        RecordBatch::try_from_iter([
            ("time", time_column(rows.iter().map(|r| r.time_ns))),
            ("design_id", utf8(rows.iter().map(|r| r.design_id.as_str()))),
            ("x_m", f64s(rows.iter().map(|r| r.x_m))),
            ("y_m", f64s(rows.iter().map(|r| r.y_m))),
            ("z_design_m", f64s(rows.iter().map(|r| r.z_design_m))),
            (
                "z_actual_m",
                nullable_f64(rows.iter().map(|r| r.z_actual_m)),
            ),
            (
                "error_m",
                nullable_f64(rows.iter().map(|r| r.z_actual_m - r.z_design_m)),
            ),
            ("status", utf8(rows.iter().map(|r| r.status))),
            (
                "last_observed",
                nullable_time(rows.iter().map(|r| r.last_observed_ns)),
            ),
        ])
    }
}

/// `surface_cells`.
pub const SURFACE_CELLS: Table = Table {
    name: "surface_cells",
    version: 1,
    description: "The as-built surface: the fused map resampled to `surface_resolution_m`, every `surface_interval_s` of capture time and at shutdown; observed cells only. `sitetwin export surface` turns a snapshot into GeoTIFF, LandXML or XYZ.",
    columns: &[
        col("time", "", "capture time of the snapshot"),
        col("x_m", "m", "cell centre, site frame (east)"),
        col("y_m", "m", "cell centre, site frame (north)"),
        col("z_m", "m", "mean fused height of the map cells in it"),
        col("sigma_m", "m", "standard deviation of the fused height (root of the mean variance)"),
        col("points", "", "points fused into it"),
        col("last_observed", "", "capture time of its newest point"),
    ],
};

/// One `surface_cells` row.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceCellRow {
    /// Snapshot time, ns.
    pub time_ns: i64,
    /// m.
    pub x_m: f64,
    /// m.
    pub y_m: f64,
    /// m.
    pub z_m: f64,
    /// m.
    pub sigma_m: f64,
    /// Points fused.
    pub points: u64,
    /// ns.
    pub last_observed_ns: i64,
}

impl TableRows for SurfaceCellRow {
    const TABLE: &'static Table = &SURFACE_CELLS;

    fn time_ns(&self) -> i64 {
        self.time_ns
    }

    fn batch(rows: &[Self]) -> Result<RecordBatch, ArrowError> {
        RecordBatch::try_from_iter([
            ("time", time_column(rows.iter().map(|r| r.time_ns))),
            ("x_m", f64s(rows.iter().map(|r| r.x_m))),
            ("y_m", f64s(rows.iter().map(|r| r.y_m))),
            ("z_m", f64s(rows.iter().map(|r| r.z_m))),
            ("sigma_m", f64s(rows.iter().map(|r| r.sigma_m))),
            ("points", u64s(rows.iter().map(|r| r.points))),
            (
                "last_observed",
                time_column(rows.iter().map(|r| r.last_observed_ns)),
            ),
        ])
    }
}
