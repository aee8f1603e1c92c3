//! Messages of the loading analysis (\[OPERA\] §2.3.2–3, schema 1.7): where to dig, where the truck is,
//! where to drop, how much is loaded, and the events of each load.

use crate::convert::{pose_from_pb, pose_to_pb, vec3_from_pb, vec3_to_pb, wire_enum, wire_message};
use crate::{pb, ProtoError, SCHEMA_MAJOR, SCHEMA_MINOR};
use sitetwin_core::Iso3;

/// What kind of loading event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadingEventKind {
    /// A truck arrived at the stand.
    TruckArrived,
    /// A bucket was dumped into the truck (a pass).
    BucketDumped,
    /// The truck reached its target load.
    TruckCompleted,
    /// The truck left the stand.
    TruckLeft,
}

impl LoadingEventKind {
    /// The name used in the `loading_events` table: `arrived`, `pass`, `complete`, `departed`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::TruckArrived => "arrived",
            Self::BucketDumped => "pass",
            Self::TruckCompleted => "complete",
            Self::TruckLeft => "departed",
        }
    }
}

/// A truck-loading event.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadingEvent {
    /// Site name.
    pub site: String,
    /// Truck id.
    pub truck_id: String,
    /// Loading machine.
    pub machine: String,
    /// Event kind.
    pub kind: LoadingEventKind,
    /// Time of the event, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Where the bucket dug, site frame, m.
    pub excavation_point_m: Option<[f64; 3]>,
    /// Where the bucket dumped, site frame, m.
    pub loading_point_m: Option<[f64; 3]>,
    /// Volume in the vessel after the event, m³.
    pub loaded_volume_m3: f64,
    /// Loaded share of the vessel's rated volume.
    pub completion: f64,
    /// The truck's pose, `site_from_template` (schema 1.7; `None` from older writers).
    pub site_from_truck: Option<Iso3>,
    /// Confidence of the volume, 0–1 (schema 1.7).
    pub confidence: f64,
    /// Passes so far in this load (schema 1.7).
    pub passes: u32,
    /// For a pass, time since the previous pass or the arrival, s; 0 otherwise (schema 1.7).
    pub cycle_s: f64,
}

impl From<&LoadingEvent> for pb::LoadingEvent {
    fn from(e: &LoadingEvent) -> Self {
        pb::LoadingEvent {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: e.site.clone(),
            truck_id: e.truck_id.clone(),
            machine: e.machine.clone(),
            kind: match e.kind {
                LoadingEventKind::TruckArrived => pb::LoadingEventKind::TruckArrived,
                LoadingEventKind::BucketDumped => pb::LoadingEventKind::BucketDumped,
                LoadingEventKind::TruckCompleted => pb::LoadingEventKind::TruckCompleted,
                LoadingEventKind::TruckLeft => pb::LoadingEventKind::TruckLeft,
            } as i32,
            stamp_ns: e.stamp_ns,
            excavation_point_m: e.excavation_point_m.map(vec3_to_pb),
            loading_point_m: e.loading_point_m.map(vec3_to_pb),
            loaded_volume_m3: e.loaded_volume_m3,
            completion: e.completion,
            site_from_truck: e.site_from_truck.as_ref().map(pose_to_pb),
            confidence: e.confidence,
            passes: e.passes,
            cycle_s: e.cycle_s,
        }
    }
}

impl TryFrom<pb::LoadingEvent> for LoadingEvent {
    type Error = ProtoError;

    fn try_from(m: pb::LoadingEvent) -> Result<Self, ProtoError> {
        let kind = match wire_enum!(pb::LoadingEventKind, m.kind, "LoadingEvent", "kind")? {
            pb::LoadingEventKind::TruckArrived => LoadingEventKind::TruckArrived,
            pb::LoadingEventKind::BucketDumped => LoadingEventKind::BucketDumped,
            pb::LoadingEventKind::TruckCompleted => LoadingEventKind::TruckCompleted,
            pb::LoadingEventKind::TruckLeft => LoadingEventKind::TruckLeft,
            pb::LoadingEventKind::Unspecified => {
                return Err(ProtoError::MissingField {
                    message: "LoadingEvent",
                    field: "kind",
                })
            }
        };
        let site_from_truck = match m.site_from_truck {
            Some(p) => Some(pose_from_pb("LoadingEvent", "site_from_truck", Some(p))?),
            None => None,
        };
        Ok(Self {
            kind,
            site: m.site,
            truck_id: m.truck_id,
            machine: m.machine,
            stamp_ns: m.stamp_ns,
            excavation_point_m: vec3_from_pb(m.excavation_point_m),
            loading_point_m: vec3_from_pb(m.loading_point_m),
            loaded_volume_m3: m.loaded_volume_m3,
            completion: m.completion,
            site_from_truck,
            confidence: m.confidence,
            passes: m.passes,
            cycle_s: m.cycle_s,
        })
    }
}
wire_message!(LoadingEvent, pb::LoadingEvent, "LoadingEvent");

/// Where to dig next: the highest cell of the pit's smoothed lowest-point map within the machine's reach.
#[derive(Debug, Clone, PartialEq)]
pub struct ExcavationPoint {
    /// Site name.
    pub site: String,
    /// The excavator digging the pit.
    pub machine: String,
    /// Capture time of the newest cloud behind it, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// The point, site frame, m.
    pub point_m: [f64; 3],
    /// Pit cells observed.
    pub observed_cells: u32,
    /// Cells inside the pit's polygon.
    pub pit_cells: u32,
}

impl From<&ExcavationPoint> for pb::ExcavationPoint {
    fn from(e: &ExcavationPoint) -> Self {
        pb::ExcavationPoint {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: e.site.clone(),
            machine: e.machine.clone(),
            stamp_ns: e.stamp_ns,
            point_m: Some(vec3_to_pb(e.point_m)),
            observed_cells: e.observed_cells,
            pit_cells: e.pit_cells,
        }
    }
}

impl TryFrom<pb::ExcavationPoint> for ExcavationPoint {
    type Error = ProtoError;

    fn try_from(m: pb::ExcavationPoint) -> Result<Self, ProtoError> {
        Ok(Self {
            point_m: vec3_from_pb(m.point_m).ok_or(ProtoError::MissingField {
                message: "ExcavationPoint",
                field: "point_m",
            })?,
            site: m.site,
            machine: m.machine,
            stamp_ns: m.stamp_ns,
            observed_cells: m.observed_cells,
            pit_cells: m.pit_cells,
        })
    }
}
wire_message!(ExcavationPoint, pb::ExcavationPoint, "ExcavationPoint");

/// Where to drop the next bucket: the lowest cell of the vessel's padded, smoothed highest-point map.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadingPoint {
    /// Site name.
    pub site: String,
    /// Truck id.
    pub truck_id: String,
    /// Capture time of the newest scan behind it, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// The point, site frame, m.
    pub point_m: [f64; 3],
}

impl From<&LoadingPoint> for pb::LoadingPoint {
    fn from(p: &LoadingPoint) -> Self {
        pb::LoadingPoint {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: p.site.clone(),
            truck_id: p.truck_id.clone(),
            stamp_ns: p.stamp_ns,
            point_m: Some(vec3_to_pb(p.point_m)),
        }
    }
}

impl TryFrom<pb::LoadingPoint> for LoadingPoint {
    type Error = ProtoError;

    fn try_from(m: pb::LoadingPoint) -> Result<Self, ProtoError> {
        Ok(Self {
            point_m: vec3_from_pb(m.point_m).ok_or(ProtoError::MissingField {
                message: "LoadingPoint",
                field: "point_m",
            })?,
            site: m.site,
            truck_id: m.truck_id,
            stamp_ns: m.stamp_ns,
        })
    }
}
wire_message!(LoadingPoint, pb::LoadingPoint, "LoadingPoint");

/// Where a truck is in its load.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TruckPhase {
    /// At the stand, being loaded.
    Loading,
    /// At the stand, loaded to the completion threshold.
    Complete,
    /// Gone from the stand (the last state of a load).
    Departed,
}

/// A truck at the stand: its registered pose and vessel.
#[derive(Debug, Clone, PartialEq)]
pub struct TruckState {
    /// Site name.
    pub site: String,
    /// Truck id.
    pub truck_id: String,
    /// Capture time, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Phase of the load.
    pub phase: TruckPhase,
    /// `site_from_template`.
    pub site_from_truck: Iso3,
    /// Share of the template's points matched, 0–1.
    pub fitness: f64,
    /// The vessel's rim corners, site frame, m.
    pub vessel_corners_m: [[f64; 3]; 4],
    /// Arrival, ns since the Unix epoch.
    pub arrived_ns: i64,
    /// Passes so far.
    pub passes: u32,
}

impl From<&TruckState> for pb::TruckState {
    fn from(s: &TruckState) -> Self {
        pb::TruckState {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: s.site.clone(),
            truck_id: s.truck_id.clone(),
            stamp_ns: s.stamp_ns,
            phase: match s.phase {
                TruckPhase::Loading => pb::TruckPhase::Loading,
                TruckPhase::Complete => pb::TruckPhase::Complete,
                TruckPhase::Departed => pb::TruckPhase::Departed,
            } as i32,
            site_from_truck: Some(pose_to_pb(&s.site_from_truck)),
            fitness: s.fitness,
            vessel_corners_m: s.vessel_corners_m.iter().map(|&c| vec3_to_pb(c)).collect(),
            arrived_ns: s.arrived_ns,
            passes: s.passes,
        }
    }
}

impl TryFrom<pb::TruckState> for TruckState {
    type Error = ProtoError;

    fn try_from(m: pb::TruckState) -> Result<Self, ProtoError> {
        let phase = match wire_enum!(pb::TruckPhase, m.phase, "TruckState", "phase")? {
            pb::TruckPhase::Loading => TruckPhase::Loading,
            pb::TruckPhase::Complete => TruckPhase::Complete,
            pb::TruckPhase::Departed => TruckPhase::Departed,
            pb::TruckPhase::Unspecified => {
                return Err(ProtoError::MissingField {
                    message: "TruckState",
                    field: "phase",
                })
            }
        };
        let corners: Vec<[f64; 3]> = m
            .vessel_corners_m
            .into_iter()
            .filter_map(|c| vec3_from_pb(Some(c)))
            .collect();
        let vessel_corners_m: [[f64; 3]; 4] =
            corners
                .try_into()
                .map_err(|c: Vec<[f64; 3]>| ProtoError::InvalidField {
                    message: "TruckState",
                    field: "vessel_corners_m",
                    reason: format!("{} corners, expected 4", c.len()),
                })?;
        Ok(Self {
            site_from_truck: pose_from_pb("TruckState", "site_from_truck", m.site_from_truck)?,
            phase,
            vessel_corners_m,
            site: m.site,
            truck_id: m.truck_id,
            stamp_ns: m.stamp_ns,
            fitness: m.fitness,
            arrived_ns: m.arrived_ns,
            passes: m.passes,
        })
    }
}
wire_message!(TruckState, pb::TruckState, "TruckState");

/// A truck's loaded volume.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadVolume {
    /// Site name.
    pub site: String,
    /// Truck id.
    pub truck_id: String,
    /// Capture time of the newest scan behind it, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Loaded volume, m³.
    pub loaded_volume_m3: f64,
    /// The vessel's rated volume, m³.
    pub capacity_m3: f64,
    /// `loaded_volume_m3 / capacity_m3`.
    pub completion: f64,
    /// True from the estimate that reached the completion threshold on.
    pub complete: bool,
    /// Share of the vessel's area observed, 0–1.
    pub observed_share: f64,
    /// Share neither observed nor padded (counted empty), 0–1.
    pub unfilled_share: f64,
    /// Confidence, 0–1.
    pub confidence: f64,
}

impl From<&LoadVolume> for pb::LoadVolume {
    fn from(v: &LoadVolume) -> Self {
        pb::LoadVolume {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: v.site.clone(),
            truck_id: v.truck_id.clone(),
            stamp_ns: v.stamp_ns,
            loaded_volume_m3: v.loaded_volume_m3,
            capacity_m3: v.capacity_m3,
            completion: v.completion,
            complete: v.complete,
            observed_share: v.observed_share,
            unfilled_share: v.unfilled_share,
            confidence: v.confidence,
        }
    }
}

impl TryFrom<pb::LoadVolume> for LoadVolume {
    type Error = ProtoError;

    fn try_from(m: pb::LoadVolume) -> Result<Self, ProtoError> {
        Ok(Self {
            site: m.site,
            truck_id: m.truck_id,
            stamp_ns: m.stamp_ns,
            loaded_volume_m3: m.loaded_volume_m3,
            capacity_m3: m.capacity_m3,
            completion: m.completion,
            complete: m.complete,
            observed_share: m.observed_share,
            unfilled_share: m.unfilled_share,
            confidence: m.confidence,
        })
    }
}
wire_message!(LoadVolume, pb::LoadVolume, "LoadVolume");

/// A truck identified on its way to the stand by a reader (plate camera, RFID gate, dispatch), on
/// `edge/<reader>/truck_tag` (schema 1.8).
#[derive(Debug, Clone, PartialEq)]
pub struct TruckTag {
    /// Site name.
    pub site: String,
    /// The reader's name.
    pub reader: String,
    /// When the truck was read, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// The truck's id: one key chunk (it names the truck's loading keys).
    pub truck_id: String,
}

impl From<&TruckTag> for pb::TruckTag {
    fn from(t: &TruckTag) -> Self {
        pb::TruckTag {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: t.site.clone(),
            reader: t.reader.clone(),
            stamp_ns: t.stamp_ns,
            truck_id: t.truck_id.clone(),
        }
    }
}

impl TryFrom<pb::TruckTag> for TruckTag {
    type Error = ProtoError;

    fn try_from(m: pb::TruckTag) -> Result<Self, ProtoError> {
        crate::keys::check_name("truck", &m.truck_id).map_err(|e| ProtoError::InvalidField {
            message: "TruckTag",
            field: "truck_id",
            reason: e.to_string(),
        })?;
        Ok(Self {
            site: m.site,
            reader: m.reader,
            stamp_ns: m.stamp_ns,
            truck_id: m.truck_id,
        })
    }
}
wire_message!(TruckTag, pb::TruckTag, "TruckTag");
