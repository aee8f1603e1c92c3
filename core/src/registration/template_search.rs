//! The search of template registration (\[OPERA\] §2.3.3, steps 3–5 of [`super`]): RANSAC on three
//! feature correspondences with Open3D's edge-length pre-check, point-to-point ICP, and the fitness score.

use super::{TemplateConfig, SCORE_POINTS};
use crate::registration::features::{nearest_within, PointTree};
use crate::registration::rigid::fit_rigid;
use crate::registration::rng::SplitMix64;
use crate::Iso3;
use nalgebra::Point3;

/// True when every edge of the sample has about the same length in both clouds (Open3D's edge-length
/// checker: neither length below `similarity` times the other).
pub(super) fn edge_lengths_agree(
    src: &[Point3<f64>; 3],
    dst: &[Point3<f64>; 3],
    similarity: f64,
) -> bool {
    [(0, 1), (0, 2), (1, 2)].iter().all(|&(a, b)| {
        let (ds, dt) = ((src[a] - src[b]).norm(), (dst[a] - dst[b]).norm());
        ds >= dt * similarity && dt >= ds * similarity
    })
}

/// RANSAC over 3-correspondence samples (module docs, step 3): the best hypothesis refitted on its
/// inlier correspondences, and the samples drawn; `None` when no sample passed the checks.
pub(super) fn ransac(
    template: &[Point3<f64>],
    target: &[Point3<f64>],
    pairs: &[(usize, usize)],
    tree: &PointTree,
    config: &TemplateConfig,
) -> (Option<Iso3>, usize) {
    if pairs.len() < 3 {
        return (None, 0);
    }
    let d = config.inlier_distance_m;
    let agree = |t: &Iso3, &(i, j): &(usize, usize)| (t * template[i] - target[j]).norm() <= d;
    // Hypotheses are ranked by their fitness on every k-th template point (at most SCORE_POINTS).
    let every = template.len().div_ceil(SCORE_POINTS).max(1);
    let probe: Vec<Point3<f64>> = template.iter().step_by(every).copied().collect();
    let mut rng = SplitMix64::new(config.seed);
    let (mut best, mut best_fit) = (None, 0);
    let mut needed = config.max_iterations;
    let mut drawn = 0;
    while drawn < needed {
        drawn += 1;
        let sample: [usize; 3] = rng.distinct(pairs.len());
        let src = sample.map(|k| template[pairs[k].0]);
        let dst = sample.map(|k| target[pairs[k].1]);
        if !edge_lengths_agree(&src, &dst, config.edge_similarity) {
            continue;
        }
        let Ok(fit) = fit_rigid(&src, &dst) else {
            continue;
        };
        if fit.residuals_m.iter().any(|r| *r > d) {
            continue;
        }
        let t = fit.target_from_source;
        let fit = score(&probe, tree, &t, d).0;
        if fit > best_fit {
            (best, best_fit) = (Some(t), fit);
            // Stop when a sample as good as the best's correspondences is drawn with `confidence`.
            let w = pairs.iter().filter(|p| agree(&t, p)).count() as f64 / pairs.len() as f64;
            let k = ((1.0 - config.confidence).ln() / (1.0 - w.powi(3)).ln()).ceil();
            needed = if k.is_finite() && k >= 0.0 {
                (k as usize).clamp(1, config.max_iterations)
            } else {
                config.max_iterations
            };
        }
    }
    let refit = best.map(|t| {
        let (src, dst): (Vec<_>, Vec<_>) = pairs
            .iter()
            .filter(|p| agree(&t, p))
            .map(|&(i, j)| (template[i], target[j]))
            .unzip();
        fit_rigid(&src, &dst).map_or(t, |f| f.target_from_source)
    });
    (refit, drawn)
}

/// Point-to-point ICP (Besl & McKay 1992) from `start`: pair each template point with its nearest
/// target point within `max_distance_m`, refit with [`fit_rigid`], until the step is below 0.1 mm and
/// 1 µrad. After the merge with the ICP/GICP work this step can be swapped for its GICP refinement.
pub(super) fn refine_icp(
    template: &[Point3<f64>],
    tree: &PointTree,
    target: &[Point3<f64>],
    start: Iso3,
    max_distance_m: f64,
    iterations: usize,
) -> (Iso3, usize) {
    let mut pose = start;
    for k in 0..iterations {
        let (src, dst): (Vec<_>, Vec<_>) = template
            .iter()
            .filter_map(|p| {
                nearest_within(tree, &(pose * p), max_distance_m).map(|(j, _)| (*p, target[j]))
            })
            .unzip();
        let Ok(fit) = fit_rigid(&src, &dst) else {
            return (pose, k);
        };
        let step = fit.target_from_source * pose.inverse();
        pose = fit.target_from_source;
        if step.translation.vector.norm() < 1e-4 && step.rotation.angle() < 1e-6 {
            return (pose, k + 1);
        }
    }
    (pose, iterations)
}

/// Inlier count and RMS distance of the template points under `pose`.
pub(super) fn score(
    template: &[Point3<f64>],
    tree: &PointTree,
    pose: &Iso3,
    distance_m: f64,
) -> (usize, f64) {
    let d: Vec<f64> = template
        .iter()
        .filter_map(|p| nearest_within(tree, &(pose * p), distance_m).map(|(_, d)| d))
        .collect();
    let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len().max(1) as f64).sqrt();
    (d.len(), rms)
}
