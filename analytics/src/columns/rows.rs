//! A column's `column_progress` row from a measured height, and the confirmation of starts.
//!
//! A column that was not built and now reads a height is held for one epoch: a worker standing where a
//! column will rise reads like a first lift (a flat top on a body as wide as a column), but walks away by the
//! next scan, while concrete stays. The held row is written once the next epoch of that column confirms a
//! height (as measured) or not (as not built), so starts cost one scan of latency and nothing else does.

use crate::tables::ColumnProgressRow;
use sitetwin_core::columns::{
    delay_days, planned_height_m, status, ColumnModel, ColumnStatus, HeightEstimate, HeightMethod,
    PlannedLift, StatusThresholds,
};

/// What a row needs besides the height.
pub(super) struct RowContext<'a> {
    pub model: &'a ColumnModel,
    pub plan: &'a [PlannedLift],
    pub thresholds: &'a StatusThresholds,
    pub time_ns: i64,
    pub alignment_residual_m: f64,
    pub sources: u64,
}

/// The row of `estimate`, the fusion of `fused_scans` scans.
pub(super) fn progress_row(
    c: &RowContext<'_>,
    estimate: &HeightEstimate,
    fused_scans: u32,
) -> ColumnProgressRow {
    let m = c.model;
    let h = estimate.height_m;
    let planned_m = planned_height_m(c.plan, c.time_ns).min(m.design_height_m);
    let design = m.design_height_m.max(1e-9);
    let (percent, planned_percent) = (100.0 * h / design, 100.0 * planned_m / design);
    ColumnProgressRow {
        time_ns: c.time_ns,
        column_id: m.id.clone(),
        global_id: m.global_id.clone(),
        height_m: h,
        volume_m3: m.volume_m3(h),
        design_height_m: m.design_height_m,
        percent_complete: percent,
        planned_percent,
        status: status(percent, planned_percent, c.thresholds).name(),
        points_in_shell: estimate.shell_points as u64,
        planned_height_m: planned_m,
        delay_days: delay_days(c.plan, h, c.time_ns),
        method: method_name(estimate.method),
        top_points: estimate.top_points as u64,
        alignment_residual_m: c.alignment_residual_m,
        sources: c.sources,
        height_sigma_m: estimate.sigma_m,
        fused_scans: u64::from(fused_scans),
    }
}

/// `row` with nothing built: a start the next epoch did not confirm.
pub(super) fn unbuilt(
    row: ColumnProgressRow,
    plan: &[PlannedLift],
    t: &StatusThresholds,
) -> ColumnProgressRow {
    ColumnProgressRow {
        height_m: 0.0,
        volume_m3: 0.0,
        percent_complete: 0.0,
        status: status(0.0, row.planned_percent, t).name(),
        points_in_shell: 0,
        delay_days: delay_days(plan, 0.0, row.time_ns),
        method: "unconfirmed",
        top_points: 0,
        height_sigma_m: f64::NAN,
        fused_scans: 0,
        ..row
    }
}

/// The status a row names.
pub(super) fn row_status(row: &ColumnProgressRow) -> ColumnStatus {
    ColumnStatus::from_name(row.status).unwrap_or(ColumnStatus::NotStarted)
}

/// The `method` column's name of a height rule.
pub(super) fn method_name(m: HeightMethod) -> &'static str {
    match m {
        HeightMethod::Seed => "seed",
        HeightMethod::Shell => "shell",
        HeightMethod::TopFace => "top_face",
        HeightMethod::None => "none",
        HeightMethod::Unseen => "unseen",
    }
}
