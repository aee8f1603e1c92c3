//! Messages published by analytics, and the `Health` every service publishes.

use crate::convert::{wire_enum, wire_message};
use crate::{pb, ProtoError, SCHEMA_MAJOR, SCHEMA_MINOR};
pub use sitetwin_core::columns::ColumnStatus;
use std::collections::BTreeMap;

/// Grading progress against one design surface.
#[derive(Debug, Clone, PartialEq)]
pub struct GradingSample {
    /// Site name.
    pub site: String,
    /// Design surface id.
    pub design_id: String,
    /// Time of the sample, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Area within tolerance of the design, m².
    pub graded_area_m2: f64,
    /// Area of the design, m².
    pub design_area_m2: f64,
    /// Tolerance used, m.
    pub tolerance_m: f64,
    /// Change of graded area per second over the last interval, m²/s.
    pub productivity_m2_s: f64,
    /// Machine credited with the work (`unattributed` when no bucket passed; empty before schema 1.5).
    pub machine: String,
    /// Length of the interval, s.
    pub interval_s: f64,
    /// Area the machine brought within tolerance in the interval, m².
    pub area_gained_m2: f64,
    /// Valid area the machine's interval lost, m².
    pub area_lost_m2: f64,
    /// Graded share of the design, %.
    pub percent_complete: f64,
    /// Volume above the design still to cut, m³.
    pub cut_remaining_m3: f64,
    /// Volume below the design still to fill, m³.
    pub fill_remaining_m3: f64,
}

impl From<&GradingSample> for pb::GradingSample {
    fn from(g: &GradingSample) -> Self {
        pb::GradingSample {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: g.site.clone(),
            design_id: g.design_id.clone(),
            stamp_ns: g.stamp_ns,
            graded_area_m2: g.graded_area_m2,
            design_area_m2: g.design_area_m2,
            tolerance_m: g.tolerance_m,
            productivity_m2_s: g.productivity_m2_s,
            machine: g.machine.clone(),
            interval_s: g.interval_s,
            area_gained_m2: g.area_gained_m2,
            area_lost_m2: g.area_lost_m2,
            percent_complete: g.percent_complete,
            cut_remaining_m3: g.cut_remaining_m3,
            fill_remaining_m3: g.fill_remaining_m3,
        }
    }
}

impl TryFrom<pb::GradingSample> for GradingSample {
    type Error = ProtoError;

    fn try_from(m: pb::GradingSample) -> Result<Self, ProtoError> {
        Ok(Self {
            site: m.site,
            design_id: m.design_id,
            stamp_ns: m.stamp_ns,
            graded_area_m2: m.graded_area_m2,
            design_area_m2: m.design_area_m2,
            tolerance_m: m.tolerance_m,
            productivity_m2_s: m.productivity_m2_s,
            machine: m.machine,
            interval_s: m.interval_s,
            area_gained_m2: m.area_gained_m2,
            area_lost_m2: m.area_lost_m2,
            percent_complete: m.percent_complete,
            cut_remaining_m3: m.cut_remaining_m3,
            fill_remaining_m3: m.fill_remaining_m3,
        })
    }
}
wire_message!(GradingSample, pb::GradingSample, "GradingSample");

/// Every design point's status as a raster (schema 1.6), for viewers colouring a map.
///
/// Cell (col, row) is centred at (`origin_x_m + col · cell_m`, `origin_y_m + row · cell_m`), site frame,
/// row-major with rows running north.
#[derive(Debug, Clone, PartialEq)]
pub struct GradingStatusGrid {
    /// Site name.
    pub site: String,
    /// Design surface id.
    pub design_id: String,
    /// Time of the evaluation, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Centre of cell (0, 0), m.
    pub origin_x_m: f64,
    /// Centre of cell (0, 0), m.
    pub origin_y_m: f64,
    /// Raster spacing, m.
    pub cell_m: f64,
    /// Columns.
    pub cols: u32,
    /// Rows.
    pub rows: u32,
    /// Per cell: 0 no design point, 1 unobserved, 2 invalid, 3 valid, 4 stale.
    pub status: Vec<u8>,
    /// Per cell, actual − design, mm (0 where never observed or no point).
    pub error_mm: Vec<i32>,
    /// Tolerance of the design, m.
    pub tolerance_m: f64,
}

impl From<&GradingStatusGrid> for pb::GradingStatusGrid {
    fn from(g: &GradingStatusGrid) -> Self {
        pb::GradingStatusGrid {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: g.site.clone(),
            design_id: g.design_id.clone(),
            stamp_ns: g.stamp_ns,
            origin_x_m: g.origin_x_m,
            origin_y_m: g.origin_y_m,
            cell_m: g.cell_m,
            cols: g.cols,
            rows: g.rows,
            status: g.status.clone(),
            error_mm: g.error_mm.clone(),
            tolerance_m: g.tolerance_m,
        }
    }
}

impl TryFrom<pb::GradingStatusGrid> for GradingStatusGrid {
    type Error = ProtoError;

    fn try_from(m: pb::GradingStatusGrid) -> Result<Self, ProtoError> {
        let invalid = |field, reason: String| ProtoError::InvalidField {
            message: "GradingStatusGrid",
            field,
            reason,
        };
        let cells = u64::from(m.cols) * u64::from(m.rows);
        if m.status.len() as u64 != cells {
            return Err(invalid(
                "status",
                format!("{} bytes for {} × {} cells", m.status.len(), m.cols, m.rows),
            ));
        }
        if m.error_mm.len() as u64 != cells {
            return Err(invalid(
                "error_mm",
                format!("{} values for {cells} cells", m.error_mm.len()),
            ));
        }
        if !(m.cell_m.is_finite() && m.cell_m > 0.0) {
            return Err(invalid(
                "cell_m",
                format!("{} is not a positive spacing", m.cell_m),
            ));
        }
        if let Some(bad) = m.status.iter().find(|s| **s > 4) {
            return Err(invalid("status", format!("unknown status code {bad}")));
        }
        Ok(Self {
            site: m.site,
            design_id: m.design_id,
            stamp_ns: m.stamp_ns,
            origin_x_m: m.origin_x_m,
            origin_y_m: m.origin_y_m,
            cell_m: m.cell_m,
            cols: m.cols,
            rows: m.rows,
            status: m.status,
            error_mm: m.error_mm,
            tolerance_m: m.tolerance_m,
        })
    }
}
wire_message!(
    GradingStatusGrid,
    pb::GradingStatusGrid,
    "GradingStatusGrid"
);

/// Progress of one column against the model and schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnProgress {
    /// Site name.
    pub site: String,
    /// Column id (IFC GlobalId or tag).
    pub column_id: String,
    /// Time of the measurement, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Measured height, m.
    pub height_m: f64,
    /// Design height, m.
    pub design_height_m: f64,
    /// Height the schedule expects now, m.
    pub planned_height_m: f64,
    /// `height_m / design_height_m`.
    pub completion: f64,
    /// Delay against plan, days (positive = behind).
    pub delay_days: f64,
    /// IFC GlobalId (empty without one).
    pub global_id: String,
    /// Volume at `height_m`, m³.
    pub volume_m3: f64,
    /// Planned height as a percentage of the design height.
    pub planned_percent: f64,
    /// Status against the schedule.
    pub status: ColumnStatus,
    /// Points of the P0 shell below the height.
    pub points_in_shell: u64,
}

fn status_to_pb(s: ColumnStatus) -> pb::ColumnStatus {
    match s {
        ColumnStatus::NotStarted => pb::ColumnStatus::NotStarted,
        ColumnStatus::OnSchedule => pb::ColumnStatus::OnSchedule,
        ColumnStatus::Ahead => pb::ColumnStatus::Ahead,
        ColumnStatus::Behind => pb::ColumnStatus::Behind,
        ColumnStatus::Complete => pb::ColumnStatus::Complete,
    }
}

fn status_from_pb(v: i32) -> Result<ColumnStatus, ProtoError> {
    Ok(
        match wire_enum!(pb::ColumnStatus, v, "ColumnProgress", "status")? {
            pb::ColumnStatus::NotStarted => ColumnStatus::NotStarted,
            pb::ColumnStatus::OnSchedule => ColumnStatus::OnSchedule,
            pb::ColumnStatus::Ahead => ColumnStatus::Ahead,
            pb::ColumnStatus::Behind => ColumnStatus::Behind,
            pb::ColumnStatus::Complete => ColumnStatus::Complete,
            pb::ColumnStatus::Unspecified => {
                return Err(ProtoError::MissingField {
                    message: "ColumnProgress",
                    field: "status",
                })
            }
        },
    )
}

impl From<&ColumnProgress> for pb::ColumnProgress {
    fn from(c: &ColumnProgress) -> Self {
        pb::ColumnProgress {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: c.site.clone(),
            column_id: c.column_id.clone(),
            stamp_ns: c.stamp_ns,
            height_m: c.height_m,
            design_height_m: c.design_height_m,
            planned_height_m: c.planned_height_m,
            completion: c.completion,
            delay_days: c.delay_days,
            global_id: c.global_id.clone(),
            volume_m3: c.volume_m3,
            planned_percent: c.planned_percent,
            status: status_to_pb(c.status).into(),
            points_in_shell: c.points_in_shell,
        }
    }
}

impl TryFrom<pb::ColumnProgress> for ColumnProgress {
    type Error = ProtoError;

    fn try_from(m: pb::ColumnProgress) -> Result<Self, ProtoError> {
        Ok(Self {
            site: m.site,
            column_id: m.column_id,
            stamp_ns: m.stamp_ns,
            height_m: m.height_m,
            design_height_m: m.design_height_m,
            planned_height_m: m.planned_height_m,
            completion: m.completion,
            delay_days: m.delay_days,
            global_id: m.global_id,
            volume_m3: m.volume_m3,
            planned_percent: m.planned_percent,
            status: status_from_pb(m.status)?,
            points_in_shell: m.points_in_shell,
        })
    }
}
wire_message!(ColumnProgress, pb::ColumnProgress, "ColumnProgress");

/// How urgent a notification is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    /// For information.
    Info,
    /// Needs attention.
    Warning,
    /// Needs action now.
    Critical,
}

/// A message for people.
#[derive(Debug, Clone, PartialEq)]
pub struct Notification {
    /// Site name.
    pub site: String,
    /// Time, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Severity.
    pub severity: Severity,
    /// Machine-readable kind.
    pub kind: String,
    /// What it is about.
    pub subject: String,
    /// Text for people.
    pub message: String,
}

impl From<&Notification> for pb::Notification {
    fn from(n: &Notification) -> Self {
        pb::Notification {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: n.site.clone(),
            stamp_ns: n.stamp_ns,
            severity: match n.severity {
                Severity::Info => pb::Severity::Info,
                Severity::Warning => pb::Severity::Warning,
                Severity::Critical => pb::Severity::Critical,
            } as i32,
            kind: n.kind.clone(),
            subject: n.subject.clone(),
            message: n.message.clone(),
        }
    }
}

impl TryFrom<pb::Notification> for Notification {
    type Error = ProtoError;

    fn try_from(m: pb::Notification) -> Result<Self, ProtoError> {
        let severity = match wire_enum!(pb::Severity, m.severity, "Notification", "severity")? {
            pb::Severity::Info => Severity::Info,
            pb::Severity::Warning => Severity::Warning,
            pb::Severity::Critical => Severity::Critical,
            pb::Severity::Unspecified => {
                return Err(ProtoError::MissingField {
                    message: "Notification",
                    field: "severity",
                })
            }
        };
        Ok(Self {
            severity,
            site: m.site,
            stamp_ns: m.stamp_ns,
            kind: m.kind,
            subject: m.subject,
            message: m.message,
        })
    }
}
wire_message!(Notification, pb::Notification, "Notification");

/// Lifecycle state of a service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServiceState {
    /// Starting up.
    Starting,
    /// Working normally.
    Running,
    /// Working with reduced function (a source lost, a queue full).
    Degraded,
    /// Last message before a clean stop; counters are final.
    Stopped,
}

/// Counters of one pipeline stage for one source.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SourceStats {
    /// Source name.
    pub source: String,
    /// Stage ("edge", "hub", "analytics").
    pub stage: String,
    /// Frames handled.
    pub frames: u64,
    /// Points handled.
    pub points: u64,
    /// Bytes handled (encoded message sizes).
    pub bytes: u64,
    /// Messages that failed to decode.
    pub decode_errors: u64,
    /// Frames missing by sequence number.
    pub gaps: u64,
    /// Highest sequence number seen.
    pub last_seq: u64,
    /// Median latency, ms.
    pub latency_p50_ms: f64,
    /// 95th percentile latency, ms.
    pub latency_p95_ms: f64,
    /// Largest latency, ms.
    pub latency_max_ms: f64,
}

/// Periodic health of a service.
#[derive(Debug, Clone, PartialEq)]
pub struct Health {
    /// Site name.
    pub site: String,
    /// Service ("edge", "hub", "analytics").
    pub service: String,
    /// Instance name.
    pub instance: String,
    /// Wall clock, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Lifecycle state.
    pub state: ServiceState,
    /// Per-source counters.
    pub sources: Vec<SourceStats>,
    /// Newest capture time handled, ns since the Unix epoch.
    pub data_stamp_ns: i64,
    /// Free-form gauges.
    pub gauges: BTreeMap<String, f64>,
}

impl From<&SourceStats> for pb::SourceStats {
    fn from(s: &SourceStats) -> Self {
        pb::SourceStats {
            source: s.source.clone(),
            stage: s.stage.clone(),
            frames: s.frames,
            points: s.points,
            bytes: s.bytes,
            decode_errors: s.decode_errors,
            gaps: s.gaps,
            last_seq: s.last_seq,
            latency_p50_ms: s.latency_p50_ms,
            latency_p95_ms: s.latency_p95_ms,
            latency_max_ms: s.latency_max_ms,
        }
    }
}

impl From<pb::SourceStats> for SourceStats {
    fn from(s: pb::SourceStats) -> Self {
        Self {
            source: s.source,
            stage: s.stage,
            frames: s.frames,
            points: s.points,
            bytes: s.bytes,
            decode_errors: s.decode_errors,
            gaps: s.gaps,
            last_seq: s.last_seq,
            latency_p50_ms: s.latency_p50_ms,
            latency_p95_ms: s.latency_p95_ms,
            latency_max_ms: s.latency_max_ms,
        }
    }
}

impl From<&Health> for pb::Health {
    fn from(h: &Health) -> Self {
        pb::Health {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: h.site.clone(),
            service: h.service.clone(),
            instance: h.instance.clone(),
            stamp_ns: h.stamp_ns,
            state: match h.state {
                ServiceState::Starting => pb::ServiceState::Starting,
                ServiceState::Running => pb::ServiceState::Running,
                ServiceState::Degraded => pb::ServiceState::Degraded,
                ServiceState::Stopped => pb::ServiceState::Stopped,
            } as i32,
            sources: h.sources.iter().map(pb::SourceStats::from).collect(),
            data_stamp_ns: h.data_stamp_ns,
            gauges: h.gauges.iter().map(|(k, v)| (k.clone(), *v)).collect(),
        }
    }
}

impl TryFrom<pb::Health> for Health {
    type Error = ProtoError;

    fn try_from(m: pb::Health) -> Result<Self, ProtoError> {
        let state = match wire_enum!(pb::ServiceState, m.state, "Health", "state")? {
            pb::ServiceState::Starting => ServiceState::Starting,
            pb::ServiceState::Running => ServiceState::Running,
            pb::ServiceState::Degraded => ServiceState::Degraded,
            pb::ServiceState::Stopped => ServiceState::Stopped,
            pb::ServiceState::Unspecified => {
                return Err(ProtoError::MissingField {
                    message: "Health",
                    field: "state",
                })
            }
        };
        Ok(Self {
            state,
            site: m.site,
            service: m.service,
            instance: m.instance,
            stamp_ns: m.stamp_ns,
            sources: m.sources.into_iter().map(SourceStats::from).collect(),
            data_stamp_ns: m.data_stamp_ns,
            gauges: m.gauges.into_iter().collect(),
        })
    }
}
wire_message!(Health, pb::Health, "Health");
