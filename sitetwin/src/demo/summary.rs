//! The demo's closing summary, for people and as JSON.

use super::plan::{Plan, Truth};
use super::DemoArgs;
use sitetwin_analytics::AnalyticsReport;
use sitetwin_core::elevation::ElevationMap;
use sitetwin_edge_agent::EdgeReport;
use sitetwin_fusion_hub::HubReport;
use sitetwin_sim::Terrain;
use std::fmt;

/// Error of the fused map against the simulator's true terrain, over observed cells.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapError {
    /// Cells compared.
    pub cells: usize,
    /// Root-mean-square height error, m.
    pub rms_m: f64,
    /// 95th percentile of the absolute height error, m.
    pub p95_m: f64,
}

/// Compares each observed cell's fused height with the true terrain at the cell centre.
pub fn map_error(map: &ElevationMap, terrain: &Terrain) -> MapError {
    let spec = map.spec();
    let mut errors: Vec<f64> = map
        .tiles()
        .flat_map(|(key, cells)| {
            cells
                .iter()
                .enumerate()
                .filter(|(_, c)| c.is_observed())
                .map(move |(i, c)| (key, i, f64::from(c.height_m)))
        })
        .map(|(key, c, h)| {
            let (x, y) = spec.cell_center_m(key, c);
            (h - terrain.height_at(x, y)).abs()
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    let n = errors.len();
    MapError {
        cells: n,
        rms_m: if n > 0 {
            (errors.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt()
        } else {
            f64::NAN
        },
        p95_m: if n > 0 {
            errors[((n as f64 * 0.95) as usize).min(n - 1)]
        } else {
            f64::NAN
        },
    }
}

/// The edge agents' reports added up (wall time: the longest).
pub fn sum_edges(reports: &[EdgeReport]) -> EdgeReport {
    EdgeReport {
        frames: reports.iter().map(|r| r.frames).sum(),
        points: reports.iter().map(|r| r.points).sum(),
        bytes_on_wire: reports.iter().map(|r| r.bytes_on_wire).sum(),
        cloud_bytes: reports.iter().map(|r| r.cloud_bytes).sum(),
        encode_errors: reports.iter().map(|r| r.encode_errors).sum(),
        self_filtered_points: reports.iter().map(|r| r.self_filtered_points).sum(),
        self_filter_unposed_frames: reports.iter().map(|r| r.self_filter_unposed_frames).sum(),
        input_errors: reports.iter().map(|r| r.input_errors).sum(),
        frames_without_pose: reports.iter().map(|r| r.frames_without_pose).sum(),
        input_loss: sitetwin_edge_agent::InputLoss::sum(reports.iter().map(|r| &r.input_loss)),
        resent_frames: reports.iter().map(|r| r.resent_frames).sum(),
        transport_closures: reports.iter().map(|r| r.transport_closures).sum(),
        transport_reopens: reports.iter().map(|r| r.transport_reopens).sum(),
        wall_s: reports.iter().map(|r| r.wall_s).fold(0.0, f64::max),
        last_stamp_ns: reports.iter().filter_map(|r| r.last_stamp_ns).max(),
    }
}

/// The frame the services ran in: the site's EPSG grid, and the calibration's control points.
fn site_frame_json(plan: &Plan) -> serde_json::Value {
    let f = &plan.services_frame;
    let r = &plan.calibration_residuals;
    serde_json::json!({
        "epsg": f.site_crs.map(|c| c.epsg),
        "calibrated": f.site_calibration.is_some(),
        "control_points": r.len(),
        "worst_horizontal_m": r.iter().map(|r| r.horizontal_m).fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v)))),
        "worst_vertical_m": r.iter().map(|r| r.vertical_m.abs()).fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v)))),
    })
}

/// Everything the demo prints at the end.
pub struct Summary {
    scenario: String,
    sources: usize,
    truth: serde_json::Value,
    duration_s: f64,
    wall_s: f64,
    out: String,
    edge: EdgeReport,
    hub_frames: u64,
    hub_points: u64,
    hub_decode_errors: u64,
    observed_cells: usize,
    observed_area_m2: f64,
    tiles: usize,
    tiles_published: u64,
    rows_written: u64,
    files: usize,
    bytes_on_wire: u64,
    map_updates: [sitetwin_fusion_hub::GroupTraffic; 4],
    site_cloud_bytes: u64,
    map_error: MapError,
    registration: serde_json::Value,
    registration_lines: String,
    grading: Vec<super::grading::GradingAccuracy>,
    loading: Vec<super::loading::LoadAccuracy>,
    columns: Option<super::columns::ColumnsReport>,
    site_frame: serde_json::Value,
}

impl Summary {
    fn map_update_bytes(&self) -> u64 {
        self.map_updates.iter().map(|t| t.bytes).sum()
    }

    /// Gathers the reports.
    #[allow(clippy::too_many_arguments)] // one call site, every report a distinct thing
    pub fn new(
        args: &DemoArgs,
        plan: &Plan,
        wall_s: f64,
        edge: &EdgeReport,
        hub: &HubReport,
        analytics: &AnalyticsReport,
        bytes_on_wire: u64,
        truth: &Truth,
    ) -> Self {
        let cell = hub.map.spec().cell_size_m;
        Self {
            scenario: plan.scenario.clone().unwrap_or_else(|| "loop".into()),
            sources: plan.sources.len(),
            truth: truth.scenario_json(),
            duration_s: plan.duration_s,
            wall_s,
            out: args.out.display().to_string(),
            edge: edge.clone(),
            hub_frames: hub.frames,
            hub_points: hub.points,
            hub_decode_errors: hub.decode_errors,
            observed_cells: hub.observed_cells,
            observed_area_m2: hub.observed_cells as f64 * cell * cell,
            tiles: hub.tiles,
            tiles_published: hub.tiles_published,
            rows_written: analytics.rows_written,
            files: analytics.files.len(),
            bytes_on_wire,
            map_updates: hub.map_updates,
            site_cloud_bytes: hub.site_cloud_bytes,
            map_error: map_error(&hub.map, &truth.terrain),
            registration: crate::registration::to_json(
                &hub.calibrations,
                &plan.calibration.spheres,
                &plan.mast_truth,
            ),
            grading: truth
                .world
                .as_ref()
                .map(|w| super::grading::grading_accuracy(&analytics.grading, w))
                .unwrap_or_default(),
            loading: truth
                .world
                .as_ref()
                .map(|w| super::loading::load_accuracy(&analytics.loading, w))
                .unwrap_or_default(),
            registration_lines: {
                let mut lines = String::new();
                // Writing to a String cannot fail.
                let _ = crate::registration::write_lines(
                    &mut lines,
                    &hub.calibrations,
                    &plan.calibration.spheres,
                    &plan.mast_truth,
                );
                lines
            },
            columns: None,
            site_frame: site_frame_json(plan),
        }
    }

    /// The column heights against the truth, and the notifications.
    pub fn with_columns(mut self, columns: Option<super::columns::ColumnsReport>) -> Self {
        self.columns = columns.filter(|c| c.epochs > 0);
        self
    }

    /// One JSON object with every figure.
    pub fn to_json(&self) -> String {
        serde_json::json!({
            "scenario": self.scenario,
            "sources": self.sources,
            "truth": self.truth,
            "duration_s": self.duration_s,
            "wall_s": self.wall_s,
            "frames": self.edge.frames,
            "points": self.edge.points,
            "cloud_bytes": self.edge.cloud_bytes,
            "self_filtered_points": self.edge.self_filtered_points,
            "self_filter_unposed_frames": self.edge.self_filter_unposed_frames,
            "bytes_per_point": self.bytes_per_point(),
            "hub_frames": self.hub_frames,
            "hub_points": self.hub_points,
            "decode_errors": self.hub_decode_errors,
            "map_cells": self.observed_cells,
            "map_area_m2": self.observed_area_m2,
            "tiles": self.tiles,
            "tiles_published": self.tiles_published,
            "rows_written": self.rows_written,
            "files_written": self.files,
            "bytes_on_wire": self.bytes_on_wire,
            "map_update_bytes": self.map_update_bytes(),
            "map_update_bytes_by_group": crate::wire::by_group_json(&self.map_updates),
            "map_update_to_cloud": self.map_update_bytes() as f64 / self.edge.cloud_bytes.max(1) as f64,
            "site_cloud_bytes": self.site_cloud_bytes,
            "resent_frames": self.edge.resent_frames,
            "transport_closures": self.edge.transport_closures,
            "transport_reopens": self.edge.transport_reopens,
            "map_rms_error_m": self.map_error.rms_m,
            "map_p95_error_m": self.map_error.p95_m,
            "registration": self.registration,
            "grading": self.grading,
            "loading": self.loading,
            "columns": self.columns,
            "site_frame": self.site_frame,
            "out": self.out,
        })
        .to_string()
    }

    fn bytes_per_point(&self) -> f64 {
        self.edge.cloud_bytes as f64 / self.edge.points.max(1) as f64
    }
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mb = |b: u64| b as f64 / 1e6;
        writeln!(
            f,
            "sitetwin demo: {:.0} s of site simulated in {:.1} s ({:.1}× real time)",
            self.duration_s,
            self.wall_s,
            self.duration_s / self.wall_s.max(1e-9)
        )?;
        writeln!(
            f,
            "  scenario   {} ({} sources)",
            self.scenario, self.sources
        )?;
        writeln!(
            f,
            "  edge       {} frames, {:.2} M points, {:.1} MB of clouds ({:.2} B/point)",
            self.edge.frames,
            self.edge.points as f64 / 1e6,
            mb(self.edge.cloud_bytes),
            self.bytes_per_point()
        )?;
        writeln!(
            f,
            "  hub        {} frames fused ({} decode errors), {} map cells = {:.0} m² in {} tiles, {} tile updates",
            self.hub_frames, self.hub_decode_errors, self.observed_cells, self.observed_area_m2, self.tiles, self.tiles_published
        )?;
        writeln!(
            f,
            "  map        height error vs ground truth: RMS {:.1} mm, p95 {:.1} mm over {} cells{}",
            self.map_error.rms_m * 1e3,
            self.map_error.p95_m * 1e3,
            self.map_error.cells,
            if self.scenario == "loop" {
                ""
            } else {
                " (vs the final terrain; the plain-mean map also holds machines, trucks and columns)"
            }
        )?;
        f.write_str(&self.registration_lines)?;
        for g in &self.grading {
            writeln!(
                f,
                "  grading    {}: {:.2} of {:.2} m² graded (truth {:.2} m², {:+.2} %); cell status agrees with truth for {:.2} % of {} cells seen; {} stale, {} unobserved",
                g.design_id,
                g.graded_area_m2,
                g.design_area_m2,
                g.truth_graded_area_m2,
                g.area_error_percent,
                g.cell_agreement_percent,
                g.cells_seen,
                g.stale,
                g.unobserved
            )?;
        }
        for l in &self.loading {
            use super::loading::seconds;
            writeln!(
                f,
                "  loading    {}: {:.3} m³ loaded (truth {:.3} m³, {:+.2} %) in {} passes (truth {}), confidence {:.2}; arrived {} (truth {}), complete {} (truth {}), left {} (truth {})",
                l.truck_id,
                l.volume_m3,
                l.truth_volume_m3,
                l.error_percent,
                l.passes,
                l.truth_passes,
                l.confidence,
                seconds(Some(l.arrived_s)),
                seconds(l.truth_arrived_s),
                seconds(l.complete_s),
                seconds(l.truth_complete_s),
                seconds(l.departed_s),
                seconds(l.truth_departed_s),
            )?;
        }
        if let Some(c) = &self.columns {
            write!(f, "{c}")?;
        }
        writeln!(
            f,
            "  analytics  {} rows written to {} Parquet files under {}",
            self.rows_written, self.files, self.out
        )?;
        writeln!(
            f,
            "  wire       {:.1} MB put on Zenoh in total: map updates {:.2} MB ({:.3}× the clouds; {}), site clouds {:.1} MB; {} frames resent, {} link closures ({} reopened) at the edges",
            mb(self.bytes_on_wire),
            mb(self.map_update_bytes()),
            self.map_update_bytes() as f64 / self.edge.cloud_bytes.max(1) as f64,
            crate::wire::by_group_text(&self.map_updates),
            mb(self.site_cloud_bytes),
            self.edge.resent_frames,
            self.edge.transport_closures,
            self.edge.transport_reopens
        )?;
        if self.truth.as_object().is_some_and(|o| !o.is_empty()) {
            writeln!(f, "  truth      {}", self.truth)?;
        }
        Ok(())
    }
}
