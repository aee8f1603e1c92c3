//! What fine registration returns, and why it may refuse to run.
//!
//! Non-convergence is an outcome (`converged: false`), not an error: the caller decides whether a
//! transform that stopped at `max_iterations` is good enough from its fitness and RMSE. Errors are kept
//! for input that gives nothing to register.

use super::kdtree::KdTree3;
use super::optimize::Solution;
use super::parallel::map_reduce;
use crate::Iso3;

/// Why registration could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegistrationError {
    /// A cloud has no finite point (or none left after downsampling).
    #[error("the {which} cloud has no finite points")]
    EmptyCloud {
        /// `"source"` or `"target"`.
        which: &'static str,
    },
    /// Too few points to estimate the local covariances from `k` neighbours.
    #[error("the {which} cloud has {points} points; covariances need at least {needed}")]
    TooFewPoints {
        /// `"source"` or `"target"`.
        which: &'static str,
        /// Points after downsampling.
        points: usize,
        /// Points needed.
        needed: usize,
    },
    /// The initial guess is not a finite transform.
    #[error("the initial transform is not finite")]
    NonFiniteInitial,
    /// A configuration value is out of range.
    #[error("invalid configuration: {0}")]
    InvalidConfig(&'static str),
}

/// The outcome of a fine registration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegistrationResult {
    /// Maps source points into the target frame.
    pub target_from_source: Iso3,
    /// Share of the (downsampled) source points whose nearest target point lies within the maximum
    /// correspondence distance at the final transform, in `[0, 1]`.
    pub fitness: f64,
    /// Root mean square of those inliers' nearest-point distances, m (NaN when there are none).
    pub rmse_m: f64,
    /// Gauss–Newton iterations run.
    pub iterations: usize,
    /// True when the last update fell below both convergence thresholds.
    pub converged: bool,
    /// Directions of SE(3) the data did not constrain in the last iteration (0–6): the estimate kept the
    /// initial guess along them instead of sliding (a flat plane leaves 3: two translations and yaw).
    pub degenerate_dofs: usize,
}

impl RegistrationResult {
    /// The result of a finished optimisation, scored on the source points against the target's tree
    /// (fitness and inlier RMSE within `max_distance_m`).
    pub fn scored(
        solution: &Solution,
        source_m: &[[f64; 3]],
        target_tree: &KdTree3,
        max_distance_m: f64,
        threads: usize,
    ) -> Self {
        let (fitness, rmse_m) = fitness_and_rmse(
            source_m,
            target_tree,
            &solution.target_from_source,
            max_distance_m,
            threads,
        );
        Self {
            target_from_source: solution.target_from_source,
            fitness,
            rmse_m,
            iterations: solution.iterations,
            converged: solution.converged,
            degenerate_dofs: solution.degenerate_dofs,
        }
    }
}

/// Fitness and inlier RMSE of `target_from_source`: each source point's nearest target point, counted
/// when it lies within `max_distance_m` (Open3D's `fitness` and `inlier_rmse`).
pub fn fitness_and_rmse(
    source_m: &[[f64; 3]],
    target_tree: &KdTree3,
    target_from_source: &Iso3,
    max_distance_m: f64,
    threads: usize,
) -> (f64, f64) {
    let max_d2 = max_distance_m * max_distance_m;
    let (inliers, sum_d2) = map_reduce(
        source_m.len(),
        threads,
        |range| {
            let mut acc = (0usize, 0.0f64);
            for p in &source_m[range] {
                let q = target_from_source * nalgebra::Point3::from(*p);
                if let Some((_, d2)) = target_tree.nearest_within(&[q.x, q.y, q.z], max_d2) {
                    acc.0 += 1;
                    acc.1 += d2;
                }
            }
            acc
        },
        |a, b| (a.0 + b.0, a.1 + b.1),
    );
    let fitness = inliers as f64 / source_m.len().max(1) as f64;
    let rmse_m = match inliers {
        0 => f64::NAN,
        n => (sum_d2 / n as f64).sqrt(),
    };
    (fitness, rmse_m)
}
