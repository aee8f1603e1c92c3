//! Ground-truth rows of a recording: what the world really is at a time, one struct per Parquet
//! table of [`super::tables`]. [`super::sampler`] fills them while the scenario runs.

use sitetwin_core::Iso3;
use sitetwin_sim::site::Mount;

/// One `grading` row: the graded and the design area of a design.
#[derive(Debug, Clone, PartialEq)]
pub struct GradingRow {
    /// Sample time, ns since the Unix epoch.
    pub time_ns: i64,
    /// Design id.
    pub design_id: String,
    /// Area of the cells within tolerance, m².
    pub graded_area_m2: f64,
    /// The design's footprint, m².
    pub design_area_m2: f64,
}

/// One `grading_cells` row: whether a design cell is within tolerance.
#[derive(Debug, Clone, PartialEq)]
pub struct CellRow {
    /// Sample time, ns.
    pub time_ns: i64,
    /// Design id.
    pub design_id: String,
    /// Cell centre, site frame, m.
    pub xy_m: [f64; 2],
    /// Within tolerance.
    pub valid: bool,
}

/// One `loading` or `columns` row: a named quantity at a time.
#[derive(Debug, Clone, PartialEq)]
pub struct ValueRow {
    /// Sample time, ns.
    pub time_ns: i64,
    /// Truck or column id.
    pub id: String,
    /// Vessel volume (m³) or column height (m).
    pub value: f64,
}

/// One `poses` row: `site_from_<child_frame_id>` of a machine, truck or mast sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseRow {
    /// Sample time, ns.
    pub time_ns: i64,
    /// Excavator, truck or mast id.
    pub id: String,
    /// `excavator`, `truck` or `mast`.
    pub kind: &'static str,
    /// The frame whose pose this is (`<id>/base_link`, or `<mast>/lidar` for a mast).
    pub child_frame_id: String,
    /// The true pose in the site frame.
    pub site_from_child: Iso3,
    /// True joint angles (swing, boom, arm, bucket) for an excavator, rad.
    pub joints_rad: Option<[f64; 4]>,
}

/// One `spheres` row: a calibration sphere's true and surveyed centre.
#[derive(Debug, Clone, PartialEq)]
pub struct SphereRow {
    /// Time (the start), ns.
    pub time_ns: i64,
    /// Sphere id.
    pub id: String,
    /// True centre, site frame, m.
    pub true_m: [f64; 3],
    /// Centre as the total station reports it, site frame, m.
    pub surveyed_m: [f64; 3],
    /// Radius, m.
    pub radius_m: f64,
}

/// One `extrinsics` row: a sensor's true and nominal mount.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtrinsicRow {
    /// Time (the start), ns.
    pub time_ns: i64,
    /// The sensor's source name.
    pub source: String,
    /// Mount kind: `cab`, `arm` or `mast`.
    pub kind: &'static str,
    /// The frame it is mounted on.
    pub parent_frame_id: String,
    /// The sensor's frame.
    pub frame_id: String,
    /// True `parent_from_sensor`.
    pub true_mount: Iso3,
    /// Nominal `parent_from_sensor` (what `/tf_static` states).
    pub nominal_mount: Iso3,
}

/// Every truth table's rows.
#[derive(Debug, Clone, Default)]
pub struct TruthRows {
    /// `truth/grading.parquet`.
    pub grading: Vec<GradingRow>,
    /// `truth/grading_cells.parquet`.
    pub grading_cells: Vec<CellRow>,
    /// `truth/loading.parquet`.
    pub loading: Vec<ValueRow>,
    /// `truth/columns.parquet`.
    pub columns: Vec<ValueRow>,
    /// `truth/poses.parquet`.
    pub poses: Vec<PoseRow>,
    /// `truth/spheres.parquet`.
    pub spheres: Vec<SphereRow>,
    /// `truth/extrinsics.parquet`.
    pub extrinsics: Vec<ExtrinsicRow>,
}

/// Mount kind as written in the tables and `site.toml`.
pub fn mount_kind(mount: Mount) -> &'static str {
    match mount {
        Mount::Cab { .. } => "cab",
        Mount::Arm { .. } => "arm",
        Mount::Mast { .. } => "mast",
    }
}
