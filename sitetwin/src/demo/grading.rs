//! How the measured grading compares with the simulator's truth (issue #6's bounds: aggregate graded area
//! within 1 %, per-cell status agreement ≥ 99 % over the cells the sensors saw).

use sitetwin_analytics::grading::DesignOutcome;
use sitetwin_core::grading::PointStatus;
use sitetwin_sim::site::World;
use std::collections::HashMap;

/// One design's measured against true grading.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GradingAccuracy {
    /// Design id.
    pub design_id: String,
    /// Graded area analytics measured, m².
    pub graded_area_m2: f64,
    /// Graded area of the true terrain, m².
    pub truth_graded_area_m2: f64,
    /// Design area, m².
    pub design_area_m2: f64,
    /// (measured − true) / true graded area, %; NaN when nothing is truly graded.
    pub area_error_percent: f64,
    /// Design points the sensors saw (valid or invalid) that have a true cell.
    pub cells_seen: usize,
    /// Of those, the share whose valid/invalid status matches the truth, %.
    pub cell_agreement_percent: f64,
    /// Points stale at the end.
    pub stale: usize,
    /// Points never observed.
    pub unobserved: usize,
}

/// Compares each design's outcome with `world`'s true graded cells (matched by cell centre).
pub fn grading_accuracy(outcomes: &[DesignOutcome], world: &World) -> Vec<GradingAccuracy> {
    outcomes
        .iter()
        .filter_map(|o| {
            let k = world
                .designs
                .iter()
                .position(|d| d.plane.id == o.design_id)?;
            let (cells, truth_area, _) = world.graded_truth(k)?;
            let cell_m = world.designs[k].cell_m;
            let key = |x: f64, y: f64| ((x / cell_m).floor() as i64, (y / cell_m).floor() as i64);
            let truth: HashMap<_, bool> =
                cells.iter().map(|c| (key(c.x_m, c.y_m), c.valid)).collect();
            let (mut seen, mut agree, mut stale, mut unobserved) = (0, 0, 0, 0);
            for &(x, y, status) in &o.points {
                match status {
                    PointStatus::Stale => stale += 1,
                    PointStatus::Unobserved => unobserved += 1,
                    PointStatus::Valid | PointStatus::Invalid => {
                        if let Some(&valid) = truth.get(&key(x, y)) {
                            seen += 1;
                            agree += usize::from(valid == (status == PointStatus::Valid));
                        }
                    }
                }
            }
            Some(GradingAccuracy {
                design_id: o.design_id.clone(),
                graded_area_m2: o.graded_area_m2,
                truth_graded_area_m2: truth_area,
                design_area_m2: o.design_area_m2,
                area_error_percent: if truth_area > 0.0 {
                    100.0 * (o.graded_area_m2 - truth_area) / truth_area
                } else {
                    f64::NAN
                },
                cells_seen: seen,
                cell_agreement_percent: if seen > 0 {
                    100.0 * agree as f64 / seen as f64
                } else {
                    f64::NAN
                },
                stale,
                unobserved,
            })
        })
        .collect()
}
