//! One design's grading state over time: the design points, their status, and the bucket passes that
//! attribute a change to a machine and mark what the sensors have not seen since (\[Molaei\] §2.3, Fig 8,
//! with the `stale` and attribution rules of this project).

use super::interval::{cut_fill_m3, IntervalTotals, PointChange};
use super::roi::{roi_mean_height, MapCell};
use super::status::{next_status, Evidence, PointStatus};
use super::DesignPoints;

/// The rule's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GradingRule {
    /// |Z_actual − Z_desired| within this is valid, m.
    pub tolerance_m: f64,
    /// A ROI counts as observed when observed cells cover at least this share of it.
    pub min_observed_fraction: f64,
    /// A bucket tip within this horizontal distance of a point passes over it, m.
    pub bucket_radius_m: f64,
    /// ... when it is at most this high above the point's ground (actual height, else design), m.
    pub bucket_height_m: f64,
    /// A point passed over and not seen since becomes stale this long after the pass, ns: until
    /// then it keeps its status (the sensors see most changes within a few frames).
    pub stale_after_ns: i64,
}

impl Default for GradingRule {
    fn default() -> Self {
        Self {
            tolerance_m: 0.1,
            min_observed_fraction: 0.5,
            bucket_radius_m: 0.5,
            bucket_height_m: 0.5,
            stale_after_ns: 2_000_000_000,
        }
    }
}

/// One design point's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointState {
    /// Current status.
    pub status: PointStatus,
    /// Z_actual at the last evaluation that had evidence, m (NaN before).
    pub z_actual_m: f64,
    /// Newest capture time of the map cells behind `z_actual_m`, ns (`i64::MIN` before).
    pub last_observed_ns: i64,
    /// Capture time of the last bucket pass, ns (`i64::MIN`: never).
    pub last_pass_ns: i64,
    /// Machine of the last pass (index into [`Grader::machines`]).
    pub last_pass_machine: Option<u16>,
}

impl Default for PointState {
    fn default() -> Self {
        Self {
            status: PointStatus::Unobserved,
            z_actual_m: f64::NAN,
            last_observed_ns: i64::MIN,
            last_pass_ns: i64::MIN,
            last_pass_machine: None,
        }
    }
}

/// What one evaluation changed, split by machine.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Evaluation {
    /// Every change of status.
    pub changes: Vec<PointChange>,
    /// Totals of the changes per machine index; `None` is unattributed.
    pub by_machine: Vec<(Option<u16>, IntervalTotals)>,
}

/// Status counts and remaining volumes of a design at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DesignSummary {
    /// Graded (valid) area, m².
    pub graded_area_m2: f64,
    /// Design area, m².
    pub design_area_m2: f64,
    /// Volume above the design still to cut, m³ (observed points).
    pub cut_remaining_m3: f64,
    /// Volume below the design still to fill, m³.
    pub fill_remaining_m3: f64,
    /// Points per status: unobserved, invalid, valid, stale.
    pub counts: [usize; 4],
}

/// One design's grading state.
#[derive(Debug, Clone)]
pub struct Grader {
    points: DesignPoints,
    rule: GradingRule,
    states: Vec<PointState>,
    machines: Vec<String>,
}

impl Grader {
    /// A grader over `points`, every point unobserved.
    pub fn new(points: DesignPoints, rule: GradingRule) -> Self {
        let states = vec![PointState::default(); points.len()];
        Self {
            points,
            rule,
            states,
            machines: Vec::new(),
        }
    }

    /// The design points.
    pub fn points(&self) -> &DesignPoints {
        &self.points
    }

    /// Each point's state, in the order of [`Grader::points`].
    pub fn states(&self) -> &[PointState] {
        &self.states
    }

    /// Machine names, indexed by `last_pass_machine` and [`Evaluation::by_machine`].
    pub fn machines(&self) -> &[String] {
        &self.machines
    }

    /// The rule in use.
    pub fn rule(&self) -> &GradingRule {
        &self.rule
    }

    fn machine_index(&mut self, machine: &str) -> u16 {
        if let Some(i) = self.machines.iter().position(|m| m == machine) {
            return i as u16;
        }
        self.machines.push(machine.to_string());
        (self.machines.len() - 1).min(u16::MAX as usize) as u16
    }

    /// Records `machine`'s bucket tip at `tip_site_m` at capture time `stamp_ns`: every point within the
    /// pass radius, with the tip no higher than the pass height above its ground, is passed over.
    pub fn bucket_at(&mut self, machine: &str, stamp_ns: i64, tip_site_m: [f64; 3]) {
        if !tip_site_m.iter().all(|v| v.is_finite()) {
            return;
        }
        let m = self.machine_index(machine);
        let near: Vec<usize> = self
            .points
            .near(tip_site_m[0], tip_site_m[1], self.rule.bucket_radius_m)
            .collect();
        for i in near {
            let ground_m = match self.states[i].z_actual_m {
                z if z.is_finite() => z,
                _ => self.points.points()[i].z_m,
            };
            let state = &mut self.states[i];
            if tip_site_m[2] - ground_m <= self.rule.bucket_height_m
                && stamp_ns >= state.last_pass_ns
            {
                state.last_pass_ns = stamp_ns;
                state.last_pass_machine = Some(m);
            }
        }
    }

    /// The evidence the map gives for point `i` at capture time `now_ns`.
    fn evidence(
        &self,
        i: usize,
        now_ns: i64,
        map_cell_m: f64,
        cell: &impl Fn(i64, i64) -> Option<MapCell>,
    ) -> (Evidence, Option<(f64, i64)>) {
        let p = self.points.points()[i];
        let state = &self.states[i];
        let (side, min_fraction) = (self.points.cell_m(), self.rule.min_observed_fraction);
        let enough = |r: &super::RoiHeight| r.observed_fraction + 1e-9 >= min_fraction;
        let passed = state.last_pass_ns != i64::MIN;
        let since = if passed {
            state.last_pass_ns.saturating_add(1)
        } else {
            i64::MIN
        };
        if let Some(r) =
            roi_mean_height([p.x_m, p.y_m], side, map_cell_m, since, cell).filter(enough)
        {
            let evidence = Evidence::Fresh {
                error_m: r.z_m - p.z_m,
            };
            return (evidence, Some((r.z_m, r.newest_observed_ns)));
        }
        if passed && now_ns.saturating_sub(state.last_pass_ns) >= self.rule.stale_after_ns {
            let seen_before = roi_mean_height([p.x_m, p.y_m], side, map_cell_m, i64::MIN, cell)
                .filter(enough)
                .is_some();
            if seen_before {
                return (Evidence::Stale, None);
            }
        }
        (Evidence::None, None)
    }

    /// Evaluates every point against the map at capture time `now_ns` (cells of `map_cell_m`, looked up by
    /// global index), moving each by [`next_status`]. A change is attributed to the machine whose bucket
    /// last passed over the point, if that pass was at or after `attribute_since_ns`.
    pub fn evaluate(
        &mut self,
        now_ns: i64,
        attribute_since_ns: i64,
        map_cell_m: f64,
        cell: impl Fn(i64, i64) -> Option<MapCell>,
    ) -> Evaluation {
        let area = self.points.point_area_m2();
        let mut eval = Evaluation::default();
        for i in 0..self.states.len() {
            let (evidence, seen) = self.evidence(i, now_ns, map_cell_m, &cell);
            let state = &mut self.states[i];
            if let Some((z_m, observed_ns)) = seen {
                state.z_actual_m = z_m;
                state.last_observed_ns = observed_ns;
            }
            let to = next_status(state.status, evidence, self.rule.tolerance_m);
            if to == state.status {
                continue;
            }
            let change = PointChange {
                index: i,
                from: state.status,
                to,
            };
            state.status = to;
            let machine = state
                .last_pass_machine
                .filter(|_| state.last_pass_ns >= attribute_since_ns);
            let slot = match eval.by_machine.iter().position(|(m, _)| *m == machine) {
                Some(k) => k,
                None => {
                    eval.by_machine.push((machine, IntervalTotals::default()));
                    eval.by_machine.len() - 1
                }
            };
            eval.by_machine[slot].1.add(&change, area);
            eval.changes.push(change);
        }
        eval
    }

    /// Areas, volumes and status counts now.
    pub fn summary(&self) -> DesignSummary {
        let area = self.points.point_area_m2();
        let mut counts = [0usize; 4];
        for s in &self.states {
            counts[s.status as usize] += 1;
        }
        let errors = self
            .states
            .iter()
            .zip(self.points.points())
            .filter(|(s, _)| matches!(s.status, PointStatus::Valid | PointStatus::Invalid))
            .map(|(s, p)| s.z_actual_m - p.z_m);
        let (cut_remaining_m3, fill_remaining_m3) = cut_fill_m3(errors, area);
        DesignSummary {
            graded_area_m2: counts[PointStatus::Valid as usize] as f64 * area,
            design_area_m2: self.points.design_area_m2(),
            cut_remaining_m3,
            fill_remaining_m3,
            counts,
        }
    }
}

#[cfg(test)]
#[path = "grader_tests.rs"]
mod tests;
