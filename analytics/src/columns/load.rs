//! Loading `[columns]`: the BIM columns (IFC, or a CSV/JSON column list) and their schedule (CSV or MS
//! Project XML), matched by column id or GlobalId.

use super::{Columns, ColumnsConfig};
use crate::notify::{Notifier, NotifyConfig};
use sitetwin_core::columns::{ColumnModel, PlannedLift, Section};
use sitetwin_formats::columns::read_columns_file;
use sitetwin_formats::ifc::{ColumnShape, IfcColumnSpec};
use sitetwin_formats::schedule::{read_schedule_file, ScheduledActivity};
use std::path::{Path, PathBuf};

/// Why the column analysis cannot start.
#[derive(Debug, thiserror::Error)]
pub enum ColumnsError {
    /// The model file cannot be read.
    #[error("columns model {path}: {reason}")]
    Model {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The schedule cannot be read.
    #[error("columns schedule {path}: {reason}")]
    Schedule {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The notifier cannot start.
    #[error("notifications: {0}")]
    Notify(String),
}

/// A column of the model in core's terms.
pub fn column_model(spec: &IfcColumnSpec) -> ColumnModel {
    ColumnModel {
        id: spec.id.clone(),
        global_id: spec.global_id.clone(),
        base_site_m: spec.base_m,
        yaw_rad: spec.yaw_rad,
        section: match spec.shape {
            ColumnShape::Rect { width_m, depth_m } => Section::Rect { width_m, depth_m },
            ColumnShape::Round { diameter_m } => Section::Round { diameter_m },
        },
        design_height_m: spec.height_m,
    }
}

/// Each model's planned lifts: the activities naming its id or GlobalId, by finish. An activity without a
/// planned height raises the column by an equal share of the design height.
pub fn plans_for(
    models: &[ColumnModel],
    activities: &[ScheduledActivity],
) -> Vec<Vec<PlannedLift>> {
    models
        .iter()
        .map(|m| {
            let mut own: Vec<&ScheduledActivity> = activities
                .iter()
                .filter(|a| {
                    a.element == m.id || (!m.global_id.is_empty() && a.element == m.global_id)
                })
                .collect();
            own.sort_by_key(|a| (a.planned_finish_ns, a.planned_start_ns));
            let n = own.len().max(1) as f64;
            own.iter()
                .enumerate()
                .map(|(k, a)| PlannedLift {
                    start_ns: a.planned_start_ns,
                    finish_ns: a.planned_finish_ns,
                    top_m: a
                        .planned_height_m
                        .unwrap_or(m.design_height_m * (k + 1) as f64 / n)
                        .min(m.design_height_m),
                })
                .collect()
        })
        .collect()
}

fn resolve(base_dir: &Path, path: &Path) -> PathBuf {
    if path.is_absolute() || base_dir.as_os_str().is_empty() {
        path.to_path_buf()
    } else {
        base_dir.join(path)
    }
}

/// The column analysis `config` describes (inactive without a model), with a notifier for `notify`.
pub fn build(
    site: &str,
    config: &ColumnsConfig,
    notify: &NotifyConfig,
    base_dir: &Path,
) -> Result<Columns, ColumnsError> {
    if !config.is_active() {
        return Ok(Columns::inactive(site));
    }
    let model_path = resolve(base_dir, &config.ifc);
    let specs = read_columns_file(&model_path).map_err(|e| ColumnsError::Model {
        path: model_path.clone(),
        reason: e.to_string(),
    })?;
    let models: Vec<ColumnModel> = specs.iter().map(column_model).collect();
    let activities = if config.schedule.as_os_str().is_empty() {
        Vec::new()
    } else {
        let path = resolve(base_dir, &config.schedule);
        read_schedule_file(&path).map_err(|e| ColumnsError::Schedule {
            path: path.clone(),
            reason: e.to_string(),
        })?
    };
    let plans = plans_for(&models, &activities);
    let unplanned: Vec<&str> = models
        .iter()
        .zip(&plans)
        .filter(|(_, p)| p.is_empty())
        .map(|(m, _)| m.id.as_str())
        .collect();
    if !unplanned.is_empty() && !activities.is_empty() {
        tracing::warn!(columns = ?unplanned, "columns without a scheduled activity: planned as zero");
    }
    let notifier =
        Notifier::start(notify.clone()).map_err(|e| ColumnsError::Notify(e.to_string()))?;
    tracing::info!(
        columns = models.len(),
        activities = activities.len(),
        model = %model_path.display(),
        "column analysis on"
    );
    Ok(Columns::new(
        site,
        config.clone(),
        models,
        plans,
        Some(notifier),
    ))
}
