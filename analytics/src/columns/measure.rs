//! One scan epoch measured: each source's cloud aligned with the BIM columns (Algorithm 2), the aligned
//! clouds merged, and every column's points confined (Algorithm 3) and measured (Algorithm 4).

use super::config::{ColumnsConfig, HeightRule};
use sitetwin_core::columns::{
    align_column_area, confine, height_robust, height_seed, seen, ColumnModel, Confinement,
    HeightEstimate, HeightMethod, Shells,
};
use std::collections::BTreeMap;

/// The epoch's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct EpochOutcome {
    /// Per column, in model order, the height by the configured rule.
    pub columns: Vec<HeightEstimate>,
    /// Mean alignment residual over the sources that aligned, m (NaN: none).
    pub alignment_residual_m: f64,
    /// Per source: the alignment's correction, m at the area's centre and rad.
    pub corrections: BTreeMap<String, (f64, f64)>,
}

/// Heights of every column from `xyz` (site frame) by the configured rule.
fn heights(
    models: &[ColumnModel],
    shells: &[Shells],
    xyz: &[[f64; 3]],
    config: &ColumnsConfig,
) -> Vec<HeightEstimate> {
    models
        .iter()
        .zip(shells)
        .map(|(m, s)| {
            let c: Confinement = confine(m, s, &near(m, xyz));
            match config.method {
                HeightRule::Robust => height_robust(&c, s, m.design_height_m, &config.height),
                HeightRule::Seed if !seen(&c, s, &config.height) => HeightEstimate {
                    height_m: 0.0,
                    method: HeightMethod::Unseen,
                    shell_points: 0,
                    top_points: 0,
                    sigma_m: f64::NAN,
                },
                HeightRule::Seed => {
                    let h = height_seed(&c.p0, m.design_height_m, &config.height)
                        .unwrap_or(0.0)
                        .min(m.design_height_m);
                    let started = h >= config.height.min_height_m;
                    HeightEstimate {
                        height_m: if started { h } else { 0.0 },
                        method: if started {
                            HeightMethod::Seed
                        } else {
                            HeightMethod::None
                        },
                        shell_points: c.p0.iter().filter(|p| p[2] <= h).count(),
                        top_points: 0,
                        sigma_m: if started {
                            config.height.step_m
                        } else {
                            f64::NAN
                        },
                    }
                }
            }
        })
        .collect()
}

/// The points of `xyz` within a column's search radius (its section plus a metre).
fn near(model: &ColumnModel, xyz: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let [x, y, _] = model.base_site_m;
    let r = model.bounding_radius_m() + 1.0;
    xyz.iter()
        .copied()
        .filter(|p| (p[0] - x).abs() <= r && (p[1] - y).abs() <= r)
        .collect()
}

/// Measures an epoch: `clouds` by source, site frame.
pub fn measure_epoch(
    models: &[ColumnModel],
    shells: &[Shells],
    clouds: &BTreeMap<String, Vec<[f64; 3]>>,
    config: &ColumnsConfig,
) -> EpochOutcome {
    let mut merged = Vec::new();
    let mut residuals = Vec::new();
    let mut corrections = BTreeMap::new();
    // The side faces each source is aligned on stop at the tops all sources see together: one mast alone
    // sees the top of few columns.
    let unaligned: Vec<[f64; 3]> = clouds.values().flatten().copied().collect();
    let tops: Vec<f64> = heights(models, shells, &unaligned, config)
        .iter()
        .map(|h| h.height_m)
        .collect();
    for (source, xyz) in clouds {
        let a = align_column_area(models, &tops, xyz, &config.alignment);
        if a.residual_m.is_finite() {
            residuals.push(a.residual_m);
        }
        let centre = nalgebra::Point3::from(centroid(xyz));
        let moved_m = (a.found * centre - centre).norm();
        corrections.insert(source.clone(), (moved_m, a.found.rotation.angle()));
        tracing::debug!(
            source,
            applied = a.applied,
            pairs = a.pairs,
            initial_mm = a.initial_residual_m * 1e3,
            residual_mm = a.residual_m * 1e3,
            moved_mm = moved_m * 1e3,
            "column area aligned"
        );
        merged.extend(xyz.iter().map(|p| {
            let q = a.aligned_from_site * nalgebra::Point3::from(*p);
            [q.x, q.y, q.z]
        }));
    }
    let columns = heights(models, shells, &merged, config);
    EpochOutcome {
        columns,
        alignment_residual_m: if residuals.is_empty() {
            f64::NAN
        } else {
            residuals.iter().sum::<f64>() / residuals.len() as f64
        },
        corrections,
    }
}

fn centroid(xyz: &[[f64; 3]]) -> [f64; 3] {
    let n = xyz.len().max(1) as f64;
    let s = xyz
        .iter()
        .fold([0.0; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]]);
    [s[0] / n, s[1] / n, s[2] / n]
}
