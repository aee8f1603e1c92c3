//! Grading productivity against the design surfaces (\[Molaei\] §2.3): the map mirrored from the hub's
//! tiles, bucket tips from the edges' joint states, one [`Grader`] per design, and the rows and live
//! samples they give every interval of capture time.

pub mod config;
pub mod design;
#[cfg(test)]
mod design_tests;
pub mod map;

use crate::tables::{GradingCellRow, GradingRow, SurfaceCellRow};
use config::{DesignConfig, GradingConfig, MachineSources};
use map::MapMirror;
use sitetwin_core::grading::{
    percent_complete, status_grid, Grader, GradingRule, IntervalTotals, PointStatus,
};
use sitetwin_proto::msg::{GradingSample, GradingStatusGrid, JointState, MapTile};
use std::path::Path;

/// The machine id of changes no bucket passed over.
pub const UNATTRIBUTED: &str = "unattributed";

/// One design being graded.
struct Design {
    config: DesignConfig,
    grader: Grader,
}

/// Final state of one design, for reports and accuracy checks.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignOutcome {
    /// Design id.
    pub design_id: String,
    /// Valid area, m².
    pub graded_area_m2: f64,
    /// Design area, m².
    pub design_area_m2: f64,
    /// Every design point: `(x_m, y_m, status)`.
    pub points: Vec<(f64, f64, PointStatus)>,
}

/// Everything grading keeps between intervals.
pub struct Grading {
    site: String,
    config: GradingConfig,
    machines: Vec<MachineSources>,
    designs: Vec<Design>,
    map: MapMirror,
    newest_ns: i64,
    interval_start_ns: Option<i64>,
    next_cells_ns: Option<i64>,
    next_surface_ns: Option<i64>,
    /// Rows waiting for the next flush.
    pub rows: Vec<GradingRow>,
    /// Snapshot rows waiting for the next flush.
    pub cells: Vec<GradingCellRow>,
    /// Surface rows waiting for the next flush.
    pub surface: Vec<SurfaceCellRow>,
}

fn secs_to_ns(s: f64) -> i64 {
    (s * 1e9) as i64
}

impl Grading {
    /// Loads every design (files relative to `base_dir`).
    pub fn new(
        site: &str,
        config: GradingConfig,
        designs: &[DesignConfig],
        machines: Vec<MachineSources>,
        base_dir: &Path,
        frame: &sitetwin_core::crs::SiteFrameTables,
    ) -> Result<Self, design::DesignError> {
        let rule = GradingRule {
            tolerance_m: 0.0,
            min_observed_fraction: config.min_observed_fraction,
            bucket_radius_m: config.bucket_radius_m,
            bucket_height_m: config.bucket_height_m,
            stale_after_ns: secs_to_ns(config.stale_after_s),
        };
        let designs = designs
            .iter()
            .map(|d| {
                let points = design::load_design_in(d, base_dir, frame)?;
                tracing::info!(design = %d.id, points = points.len(), area_m2 = points.design_area_m2(), "design loaded");
                let rule = GradingRule {
                    tolerance_m: d.tolerance_m,
                    ..rule
                };
                Ok(Design {
                    config: d.clone(),
                    grader: Grader::new(points, rule),
                })
            })
            .collect::<Result<_, design::DesignError>>()?;
        Ok(Self {
            site: site.to_string(),
            config,
            machines,
            designs,
            map: MapMirror::default(),
            newest_ns: i64::MIN,
            interval_start_ns: None,
            next_cells_ns: None,
            next_surface_ns: None,
            rows: Vec::new(),
            cells: Vec::new(),
            surface: Vec::new(),
        })
    }

    /// Whether any design is configured.
    pub fn is_active(&self) -> bool {
        !self.designs.is_empty() || self.config.surface_resolution_m > 0.0
    }

    fn machine_of<'a>(&'a self, source: &'a str) -> &'a str {
        self.machines
            .iter()
            .find(|m| m.sources.iter().any(|s| s == source))
            .map_or(source, |m| m.id.as_str())
    }

    /// A bucket tip from an edge's joint state.
    pub fn on_joints(&mut self, joints: &JointState) {
        let Some(tip) = joints.bucket_tip_site_m else {
            return;
        };
        let machine = self.machine_of(&joints.source).to_string();
        for d in &mut self.designs {
            d.grader.bucket_at(&machine, joints.stamp_ns, tip);
        }
    }

    /// A tile from the hub; returns the live samples of every interval it closes.
    pub fn on_tile(&mut self, tile: &MapTile) -> Vec<GradingSample> {
        if !self.map.apply(tile) {
            return Vec::new();
        }
        self.newest_ns = self.newest_ns.max(tile.stamp_ns);
        let interval_ns = secs_to_ns(self.config.interval_s).max(1);
        let mut start = *self.interval_start_ns.get_or_insert(self.newest_ns);
        let mut samples = Vec::new();
        while self.newest_ns >= start + interval_ns {
            samples.extend(self.evaluate(start + interval_ns));
            start += interval_ns;
        }
        samples
    }

    /// Closes the interval at `end_ns`: evaluates every design, queues its rows and snapshots, and
    /// returns one live sample per design and machine.
    pub fn evaluate(&mut self, end_ns: i64) -> Vec<GradingSample> {
        let Some(map_cell_m) = self.map.cell_m() else {
            return Vec::new();
        };
        let start = self.interval_start_ns.unwrap_or(end_ns);
        let interval_s = (end_ns - start) as f64 * 1e-9;
        let interval_ns = secs_to_ns(self.config.interval_s);
        // A change seen now may come from a pass in the interval before (the sensor sees it after the bucket left).
        let attribute_since = start.saturating_sub(interval_ns);
        let mut samples = Vec::new();
        for d in &mut self.designs {
            let map = &self.map;
            let eval = d
                .grader
                .evaluate(end_ns, attribute_since, map_cell_m, |i, j| map.cell(i, j));
            let summary = d.grader.summary();
            let names = d.grader.machines().to_vec();
            let mut per_machine: Vec<(String, IntervalTotals)> = names
                .iter()
                .map(|m| (m.clone(), IntervalTotals::default()))
                .chain([(UNATTRIBUTED.to_string(), IntervalTotals::default())])
                .collect();
            for (m, totals) in &eval.by_machine {
                let k = m.map_or(names.len(), |m| m as usize);
                if let Some(slot) = per_machine.get_mut(k) {
                    slot.1 = *totals;
                }
            }
            let percent = percent_complete(summary.graded_area_m2, summary.design_area_m2);
            for (machine, t) in per_machine {
                let row = GradingRow {
                    time_ns: end_ns,
                    site_id: self.site.clone(),
                    design_id: d.config.id.clone(),
                    machine_id: machine.clone(),
                    interval_s,
                    area_gained_m2: t.area_gained_m2,
                    area_lost_m2: t.area_lost_m2,
                    productivity_m2_per_s: t.productivity_m2_per_s(interval_s),
                    graded_area_m2: summary.graded_area_m2,
                    design_area_m2: summary.design_area_m2,
                    percent_complete: percent,
                    cut_remaining_m3: summary.cut_remaining_m3,
                    fill_remaining_m3: summary.fill_remaining_m3,
                };
                samples.push(GradingSample {
                    site: self.site.clone(),
                    design_id: row.design_id.clone(),
                    stamp_ns: end_ns,
                    graded_area_m2: row.graded_area_m2,
                    design_area_m2: row.design_area_m2,
                    tolerance_m: d.config.tolerance_m,
                    productivity_m2_s: row.productivity_m2_per_s,
                    machine,
                    interval_s,
                    area_gained_m2: row.area_gained_m2,
                    area_lost_m2: row.area_lost_m2,
                    percent_complete: percent,
                    cut_remaining_m3: row.cut_remaining_m3,
                    fill_remaining_m3: row.fill_remaining_m3,
                });
                self.rows.push(row);
            }
        }
        self.interval_start_ns = Some(end_ns);
        let cells_due = *self
            .next_cells_ns
            .get_or_insert(start + secs_to_ns(self.config.cells_interval_s));
        if end_ns >= cells_due {
            self.snapshot_cells(end_ns);
            self.next_cells_ns = Some(next_due(
                cells_due,
                end_ns,
                secs_to_ns(self.config.cells_interval_s),
            ));
        }
        let surface_due = *self
            .next_surface_ns
            .get_or_insert(start + secs_to_ns(self.config.surface_interval_s));
        if end_ns >= surface_due {
            self.snapshot_surface(end_ns);
            self.next_surface_ns = Some(next_due(
                surface_due,
                end_ns,
                secs_to_ns(self.config.surface_interval_s),
            ));
        }
        samples
    }

    /// The last interval (up to the newest capture time) and final snapshots, at shutdown.
    pub fn finish(&mut self) -> Vec<GradingSample> {
        if self.newest_ns == i64::MIN {
            return Vec::new();
        }
        let samples = self.evaluate(self.newest_ns);
        self.snapshot_cells(self.newest_ns);
        self.snapshot_surface(self.newest_ns);
        samples
    }

    fn snapshot_cells(&mut self, time_ns: i64) {
        if self.cells.last().is_some_and(|c| c.time_ns == time_ns) {
            return;
        }
        for d in &self.designs {
            let points = d.grader.points().points();
            for (p, s) in points.iter().zip(d.grader.states()) {
                self.cells.push(GradingCellRow {
                    time_ns,
                    design_id: d.config.id.clone(),
                    x_m: p.x_m,
                    y_m: p.y_m,
                    z_design_m: p.z_m,
                    z_actual_m: s.z_actual_m,
                    status: s.status.as_str(),
                    last_observed_ns: (s.last_observed_ns != i64::MIN)
                        .then_some(s.last_observed_ns),
                });
            }
        }
    }

    fn snapshot_surface(&mut self, time_ns: i64) {
        let res = self.config.surface_resolution_m;
        if res.is_nan() || res <= 0.0 || self.surface.last().is_some_and(|c| c.time_ns == time_ns) {
            return;
        }
        for (x_m, y_m, z_m, sigma_m, points, last) in self.map.resampled(res) {
            self.surface.push(SurfaceCellRow {
                time_ns,
                x_m,
                y_m,
                z_m,
                sigma_m,
                points,
                last_observed_ns: last,
            });
        }
    }

    /// Each design's points as a status raster, stamped `stamp_ns` (the last evaluation's time).
    pub fn status_grids(&self, stamp_ns: i64) -> Vec<GradingStatusGrid> {
        self.designs
            .iter()
            .filter_map(|d| {
                let g = status_grid(d.grader.points(), d.grader.states())?;
                Some(GradingStatusGrid {
                    site: self.site.clone(),
                    design_id: d.config.id.clone(),
                    stamp_ns,
                    origin_x_m: g.origin_x_m,
                    origin_y_m: g.origin_y_m,
                    cell_m: g.cell_m,
                    cols: g.cols,
                    rows: g.rows,
                    status: g.status,
                    error_mm: g.error_mm,
                    tolerance_m: d.config.tolerance_m,
                })
            })
            .collect()
    }

    /// Each design's state now.
    pub fn outcomes(&self) -> Vec<DesignOutcome> {
        self.designs
            .iter()
            .map(|d| {
                let s = d.grader.summary();
                DesignOutcome {
                    design_id: d.config.id.clone(),
                    graded_area_m2: s.graded_area_m2,
                    design_area_m2: s.design_area_m2,
                    points: d
                        .grader
                        .points()
                        .points()
                        .iter()
                        .zip(d.grader.states())
                        .map(|(p, s)| (p.x_m, p.y_m, s.status))
                        .collect(),
                }
            })
            .collect()
    }
}

/// The first snapshot time after `end_ns` on the grid `due + k·interval`: after a jump in capture time (a
/// mast scanning hourly) the next snapshot is one interval on, not every missed interval in turn.
fn next_due(due_ns: i64, end_ns: i64, interval_ns: i64) -> i64 {
    let interval_ns = interval_ns.max(1);
    due_ns + ((end_ns - due_ns).max(0) / interval_ns + 1) * interval_ns
}

#[cfg(test)]
mod snapshot_tests {
    use super::next_due;

    #[test]
    fn snapshots_skip_the_intervals_a_jump_in_capture_time_missed() {
        let s = 1_000_000_000;
        // Due at 60 s, evaluated at 60 s: next at 120 s.
        assert_eq!(next_due(60 * s, 60 * s, 60 * s), 120 * s);
        // Due at 60 s, the next scan an hour on (3 660 s): next at 3 720 s, not 120 s (which made every
        // evaluation of the next hour's scans take another snapshot).
        assert_eq!(next_due(60 * s, 3_660 * s, 60 * s), 3_720 * s);
        assert_eq!(next_due(60 * s, 3_659 * s, 60 * s), 3_660 * s);
    }
}
