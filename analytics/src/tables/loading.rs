//! The loading tables (\[OPERA\] §2.3.2–3): events of each load, one row per load, the volume series, and
//! the pit's lowest-point map.

use super::{f64s, nullable_f64, nullable_time, time_column, u64s, utf8};
use crate::archive::schema::col;
use crate::archive::{Table, TableRows};
use arrow_array::builder::{Float64Builder, ListBuilder};
use arrow_array::{ArrayRef, RecordBatch};
use arrow_schema::ArrowError;
use sitetwin_proto::msg::LoadingEvent;
use std::sync::Arc;

/// `loading_events`.
pub const LOADING_EVENTS: Table = Table {
    name: "loading_events",
    version: 1,
    description: "Events of each truck load (\\[OPERA\\] §2.3.3): `arrived` (two consistent template matches at the stand), `pass` (the volume stepped up and held), `complete` (the volume reached `complete_at` of the rated volume; once per load), `departed` (the truck's fitness at its pose fell below the threshold). Pose, points and volume are those known at the event.",
    columns: &[
        col("time", "", "capture time of the event"),
        col("site_id", "", "site name"),
        col("truck_id", "", "truck id (`[trucks] ids` in arrival order, else truck1, truck2, …)"),
        col("machine_id", "", "the pit's loading machine (`[pit] machine`)"),
        col("event", "", "`arrived`, `pass`, `complete` or `departed`"),
        col("volume_m3", "m3", "loaded volume after the event (a pass: the new settled level)"),
        col("completion", "", "volume_m3 / rated volume"),
        col("passes", "", "passes so far in this load"),
        col("cycle_s", "s", "for a pass, time since the previous pass (the first: since arrival); null otherwise"),
        col("truck_x_m", "m", "truck pose (site_from_template): position, site frame"),
        col("truck_y_m", "m", "truck pose: position"),
        col("truck_z_m", "m", "truck pose: position"),
        col("truck_yaw_rad", "rad", "truck pose: heading (about z, from east)"),
        col("loading_x_m", "m", "loading point, site frame; null before the vessel was scanned"),
        col("loading_y_m", "m", "loading point"),
        col("loading_z_m", "m", "loading point"),
        col("excavation_x_m", "m", "newest excavation point, site frame; null without a pit"),
        col("excavation_y_m", "m", "excavation point"),
        col("excavation_z_m", "m", "excavation point"),
        col("confidence", "", "confidence of the volume, 0–1 (the vessel's observed share)"),
    ],
};

/// One `loading_events` row.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadingEventRow {
    /// ns.
    pub time_ns: i64,
    /// Site.
    pub site_id: String,
    /// Truck.
    pub truck_id: String,
    /// Loading machine.
    pub machine_id: String,
    /// `arrived`, `pass`, `complete`, `departed`.
    pub event: &'static str,
    /// m³.
    pub volume_m3: f64,
    /// Share of the rated volume.
    pub completion: f64,
    /// Passes so far.
    pub passes: u64,
    /// s, NaN when not a pass.
    pub cycle_s: f64,
    /// x, y, z (m) and yaw (rad) of the truck.
    pub truck_pose: [f64; 4],
    /// m, NaN when unknown.
    pub loading_point_m: [f64; 3],
    /// m, NaN when unknown.
    pub excavation_point_m: [f64; 3],
    /// 0–1.
    pub confidence: f64,
}

impl From<&LoadingEvent> for LoadingEventRow {
    fn from(e: &LoadingEvent) -> Self {
        let truck_pose = e.site_from_truck.map_or([f64::NAN; 4], |t| {
            [
                t.translation.x,
                t.translation.y,
                t.translation.z,
                t.rotation.euler_angles().2,
            ]
        });
        Self {
            time_ns: e.stamp_ns,
            site_id: e.site.clone(),
            truck_id: e.truck_id.clone(),
            machine_id: e.machine.clone(),
            event: e.kind.as_str(),
            volume_m3: e.loaded_volume_m3,
            completion: e.completion,
            passes: u64::from(e.passes),
            cycle_s: if e.kind == sitetwin_proto::msg::LoadingEventKind::BucketDumped {
                e.cycle_s
            } else {
                f64::NAN
            },
            truck_pose,
            loading_point_m: e.loading_point_m.unwrap_or([f64::NAN; 3]),
            excavation_point_m: e.excavation_point_m.unwrap_or([f64::NAN; 3]),
            confidence: e.confidence,
        }
    }
}

impl TableRows for LoadingEventRow {
    const TABLE: &'static Table = &LOADING_EVENTS;

    fn time_ns(&self) -> i64 {
        self.time_ns
    }

    fn batch(rows: &[Self]) -> Result<RecordBatch, ArrowError> {
        let pose = |k: usize| nullable_f64(rows.iter().map(|r| r.truck_pose[k]));
        let lp = |k: usize| nullable_f64(rows.iter().map(|r| r.loading_point_m[k]));
        let ep = |k: usize| nullable_f64(rows.iter().map(|r| r.excavation_point_m[k]));
        RecordBatch::try_from_iter([
            ("time", time_column(rows.iter().map(|r| r.time_ns))),
            ("site_id", utf8(rows.iter().map(|r| r.site_id.as_str()))),
            ("truck_id", utf8(rows.iter().map(|r| r.truck_id.as_str()))),
            (
                "machine_id",
                utf8(rows.iter().map(|r| r.machine_id.as_str())),
            ),
            ("event", utf8(rows.iter().map(|r| r.event))),
            ("volume_m3", f64s(rows.iter().map(|r| r.volume_m3))),
            ("completion", f64s(rows.iter().map(|r| r.completion))),
            ("passes", u64s(rows.iter().map(|r| r.passes))),
            ("cycle_s", nullable_f64(rows.iter().map(|r| r.cycle_s))),
            ("truck_x_m", pose(0)),
            ("truck_y_m", pose(1)),
            ("truck_z_m", pose(2)),
            ("truck_yaw_rad", pose(3)),
            ("loading_x_m", lp(0)),
            ("loading_y_m", lp(1)),
            ("loading_z_m", lp(2)),
            ("excavation_x_m", ep(0)),
            ("excavation_y_m", ep(1)),
            ("excavation_z_m", ep(2)),
            ("confidence", f64s(rows.iter().map(|r| r.confidence))),
        ])
    }
}

/// `truck_loads`.
pub const TRUCK_LOADS: Table = Table {
    name: "truck_loads",
    version: 1,
    description: "One row per truck load (what Cat Payload and DirtMate report): written when the truck leaves, and at shutdown for a truck still standing (`departed` null).",
    columns: &[
        col("time", "", "departure, or the last estimate for a truck still standing"),
        col("site_id", "", "site name"),
        col("truck_id", "", "truck id"),
        col("arrived", "", "arrival at the stand"),
        col("completed", "", "when the volume reached `complete_at`; null if it never did"),
        col("departed", "", "departure; null while it stands"),
        col("passes", "", "bucket passes counted"),
        col("final_volume_m3", "m3", "the load: the settled level of the volume series"),
        col("capacity_m3", "m3", "rated vessel volume"),
        col("completion", "", "final_volume_m3 / capacity_m3"),
        col("confidence", "", "confidence of the last estimate, 0–1"),
        col("mean_cycle_s", "s", "mean time between passes (the first from arrival); null without passes"),
        col("cycle_times_s", "s", "every pass's cycle time, in order"),
    ],
};

/// One `truck_loads` row.
#[derive(Debug, Clone, PartialEq)]
pub struct TruckLoadRow {
    /// ns.
    pub time_ns: i64,
    /// Site.
    pub site_id: String,
    /// Truck.
    pub truck_id: String,
    /// ns.
    pub arrived_ns: i64,
    /// ns.
    pub completed_ns: Option<i64>,
    /// ns.
    pub departed_ns: Option<i64>,
    /// Passes.
    pub passes: u64,
    /// m³.
    pub final_volume_m3: f64,
    /// m³.
    pub capacity_m3: f64,
    /// Share.
    pub completion: f64,
    /// 0–1.
    pub confidence: f64,
    /// s.
    pub cycle_times_s: Vec<f64>,
}

impl TableRows for TruckLoadRow {
    const TABLE: &'static Table = &TRUCK_LOADS;

    fn time_ns(&self) -> i64 {
        self.time_ns
    }

    fn batch(rows: &[Self]) -> Result<RecordBatch, ArrowError> {
        let mut cycles = ListBuilder::new(Float64Builder::new());
        for r in rows {
            cycles.append_value(r.cycle_times_s.iter().map(|&c| Some(c)));
        }
        let cycles: ArrayRef = Arc::new(cycles.finish());
        let mean = |r: &TruckLoadRow| match r.cycle_times_s.len() {
            0 => f64::NAN,
            n => r.cycle_times_s.iter().sum::<f64>() / n as f64,
        };
        RecordBatch::try_from_iter([
            ("time", time_column(rows.iter().map(|r| r.time_ns))),
            ("site_id", utf8(rows.iter().map(|r| r.site_id.as_str()))),
            ("truck_id", utf8(rows.iter().map(|r| r.truck_id.as_str()))),
            ("arrived", time_column(rows.iter().map(|r| r.arrived_ns))),
            (
                "completed",
                nullable_time(rows.iter().map(|r| r.completed_ns)),
            ),
            (
                "departed",
                nullable_time(rows.iter().map(|r| r.departed_ns)),
            ),
            ("passes", u64s(rows.iter().map(|r| r.passes))),
            (
                "final_volume_m3",
                f64s(rows.iter().map(|r| r.final_volume_m3)),
            ),
            ("capacity_m3", f64s(rows.iter().map(|r| r.capacity_m3))),
            ("completion", f64s(rows.iter().map(|r| r.completion))),
            ("confidence", f64s(rows.iter().map(|r| r.confidence))),
            ("mean_cycle_s", nullable_f64(rows.iter().map(mean))),
            ("cycle_times_s", cycles),
        ])
    }
}

/// `truck_volumes`.
pub const TRUCK_VOLUMES: Table = Table {
    name: "truck_volumes",
    version: 1,
    description: "Every confirmed volume estimate of the standing truck (\\[OPERA\\] Fig 10): the volume over time per truck. Estimates are confirmed by the next presence check, so a truck driving off never adds one.",
    columns: &[
        col("time", "", "capture time of the scan"),
        col("truck_id", "", "truck id"),
        col("volume_m3", "m3", "this scan's survey: Σ (surface − floor) × cell area over the vessel (not tared)"),
        col("settled_m3", "m3", "the load after this scan: the series' settled level less the empty vessel's reading (the tare); what is published and archived as the load"),
        col("observed_share", "", "share of the vessel's area observed in the survey, 0–1"),
        col("unfilled_share", "", "share neither observed nor padded (counted empty), 0–1"),
        col("confidence", "", "confidence, 0–1"),
    ],
};

/// One `truck_volumes` row.
#[derive(Debug, Clone, PartialEq)]
pub struct TruckVolumeRow {
    /// ns.
    pub time_ns: i64,
    /// Truck.
    pub truck_id: String,
    /// m³.
    pub volume_m3: f64,
    /// m³.
    pub settled_m3: f64,
    /// 0–1.
    pub observed_share: f64,
    /// 0–1.
    pub unfilled_share: f64,
    /// 0–1.
    pub confidence: f64,
}

impl TableRows for TruckVolumeRow {
    const TABLE: &'static Table = &TRUCK_VOLUMES;

    fn time_ns(&self) -> i64 {
        self.time_ns
    }

    fn batch(rows: &[Self]) -> Result<RecordBatch, ArrowError> {
        RecordBatch::try_from_iter([
            ("time", time_column(rows.iter().map(|r| r.time_ns))),
            ("truck_id", utf8(rows.iter().map(|r| r.truck_id.as_str()))),
            ("volume_m3", f64s(rows.iter().map(|r| r.volume_m3))),
            (
                "settled_m3",
                nullable_f64(rows.iter().map(|r| r.settled_m3)),
            ),
            (
                "observed_share",
                f64s(rows.iter().map(|r| r.observed_share)),
            ),
            (
                "unfilled_share",
                f64s(rows.iter().map(|r| r.unfilled_share)),
            ),
            ("confidence", f64s(rows.iter().map(|r| r.confidence))),
        ])
    }
}

/// `pit_cells`.
pub const PIT_CELLS: Table = Table {
    name: "pit_cells",
    version: 1,
    description: "The pit's lowest-point height map (\\[OPERA\\] §2.3.2: the lowest return per cell rejects the arm and falling soil), from the clouds of the last `pit_window_s`: once at the first excavation point and once at shutdown (the pit before and after).",
    columns: &[
        col("time", "", "capture time of the snapshot"),
        col("x_m", "m", "cell centre, site frame (east)"),
        col("y_m", "m", "cell centre, site frame (north)"),
        col("z_lowest_m", "m", "lowest point in the cell"),
    ],
};

/// One `pit_cells` row.
#[derive(Debug, Clone, PartialEq)]
pub struct PitCellRow {
    /// ns.
    pub time_ns: i64,
    /// m.
    pub x_m: f64,
    /// m.
    pub y_m: f64,
    /// m.
    pub z_lowest_m: f64,
}

impl TableRows for PitCellRow {
    const TABLE: &'static Table = &PIT_CELLS;

    fn time_ns(&self) -> i64 {
        self.time_ns
    }

    fn batch(rows: &[Self]) -> Result<RecordBatch, ArrowError> {
        RecordBatch::try_from_iter([
            ("time", time_column(rows.iter().map(|r| r.time_ns))),
            ("x_m", f64s(rows.iter().map(|r| r.x_m))),
            ("y_m", f64s(rows.iter().map(|r| r.y_m))),
            ("z_lowest_m", f64s(rows.iter().map(|r| r.z_lowest_m))),
        ])
    }
}
