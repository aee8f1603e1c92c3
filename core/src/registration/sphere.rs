//! Calibration-sphere fits (\[OPERA\] eq 1: `‖p − s‖² = r²`).
//!
//! A sphere target is found in a LiDAR's own frame in three steps:
//! 1. [`crop_ball`]: keep the points near the sphere's approximate position (from the nominal extrinsic
//!    and the total-station survey);
//! 2. RANSAC on 4-point samples: [`sphere_through`] solves eq 1 for the four points, a sample far from the
//!    known radius is skipped, and the model with the most points in the band `|‖p − s‖ − r| ≤ band`
//!    wins;
//! 3. least squares ([`refine`]): Gauss–Newton on the geometric residual `‖p − s‖ − r` over the inliers,
//!    twice (inliers are re-selected after the first pass). When the target's radius is known the centre
//!    is refined with `r` fixed, which removes the centre–radius coupling of a sphere seen from one side
//!    (range noise on a cap moves a free fit's centre along the view ray).
//!
//! Cost: RANSAC is O(iterations · n) for `n` cropped points (≈ 10⁵ distance tests for a 100-point target
//! at the default 1 000 iterations); refinement is O(n) per pass.

use super::rng::SplitMix64;
use nalgebra::{Matrix3, Matrix4, Point3, Vector3, Vector4};

/// RANSAC and refinement settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SphereFitConfig {
    /// RANSAC samples drawn (default 1 000).
    pub iterations: usize,
    /// A point is an inlier when `|‖p − s‖ − r|` is at most this, m (default 0.02: 2σ of a 1 cm sensor).
    pub inlier_band_m: f64,
    /// Samples whose sphere radius differs from the known one by more than this are skipped, m
    /// (default 0.05; used only when the radius is known).
    pub radius_tolerance_m: f64,
    /// Fewer inliers than this is no detection (default 20).
    pub min_inliers: usize,
    /// Seed of the sampler, so a fit repeats (default 1).
    pub seed: u64,
}

impl Default for SphereFitConfig {
    fn default() -> Self {
        Self {
            iterations: 1000,
            inlier_band_m: 0.02,
            radius_tolerance_m: 0.05,
            min_inliers: 20,
            seed: 1,
        }
    }
}

/// A fitted sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereFit {
    /// Centre, in the frame of the points, m.
    pub center_m: Point3<f64>,
    /// Radius, m: the free least-squares radius (a check against the known one), even when the centre
    /// was refined with the radius fixed.
    pub radius_m: f64,
    /// Points within the inlier band of the final model.
    pub inliers: usize,
    /// Points the fit was given.
    pub points: usize,
    /// RMS of `‖p − s‖ − r` over the inliers, m.
    pub residual_rms_m: f64,
}

/// Why no sphere was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SphereFitError {
    /// Too few points to fit at all.
    #[error("{points} points near the target, a sphere fit needs at least {needed}")]
    TooFewPoints {
        /// Points given.
        points: usize,
        /// The configured minimum of inliers (at least 4).
        needed: usize,
    },
    /// No model gathered enough inliers.
    #[error(
        "no sphere found: the best of {iterations} samples had {best} inliers, {needed} needed"
    )]
    NoConsensus {
        /// Inliers of the best model.
        best: usize,
        /// The configured minimum.
        needed: usize,
        /// Samples drawn.
        iterations: usize,
    },
}

/// The sphere through four points (eq 1 minus its first row: `2 (pᵢ − p₀)·s = ‖pᵢ‖² − ‖p₀‖²`, i = 1..3),
/// or `None` when they are coplanar.
pub fn sphere_through(p: &[Point3<f64>; 4]) -> Option<(Point3<f64>, f64)> {
    // Work relative to p₀ for precision far from the origin.
    let d: [Vector3<f64>; 3] = [p[1] - p[0], p[2] - p[0], p[3] - p[0]];
    let a = Matrix3::from_rows(&[d[0].transpose(), d[1].transpose(), d[2].transpose()]) * 2.0;
    let b = Vector3::new(
        d[0].norm_squared(),
        d[1].norm_squared(),
        d[2].norm_squared(),
    );
    let scale = d.iter().map(|v| v.norm()).fold(0.0, f64::max);
    if a.determinant().abs() <= 1e-9 * (2.0 * scale).powi(3) {
        return None;
    }
    let c = a.lu().solve(&b)?;
    Some((p[0] + c, c.norm()))
}

/// The points within `radius_m` of `center_m`.
pub fn crop_ball(
    points: &[Point3<f64>],
    center_m: &Point3<f64>,
    radius_m: f64,
) -> Vec<Point3<f64>> {
    let r2 = radius_m * radius_m;
    points
        .iter()
        .filter(|p| (*p - center_m).norm_squared() <= r2)
        .copied()
        .collect()
}

/// Fits a sphere to `points` (already cropped around the target). `known_radius_m` is the target's
/// certified radius, when known.
pub fn fit_sphere(
    points: &[Point3<f64>],
    known_radius_m: Option<f64>,
    config: &SphereFitConfig,
) -> Result<SphereFit, SphereFitError> {
    let points: Vec<Point3<f64>> = points
        .iter()
        .filter(|p| p.iter().all(|c| c.is_finite()))
        .copied()
        .collect();
    let needed = config.min_inliers.max(4);
    if points.len() < needed {
        return Err(SphereFitError::TooFewPoints {
            points: points.len(),
            needed,
        });
    }
    let band = config.inlier_band_m;
    let count = |c: &Point3<f64>, r: f64| {
        points
            .iter()
            .filter(|p| ((*p - c).norm() - r).abs() <= band)
            .count()
    };
    let mut rng = SplitMix64::new(config.seed);
    let mut best: Option<(Point3<f64>, f64, usize)> = None;
    for _ in 0..config.iterations {
        let idx: [usize; 4] = rng.distinct(points.len());
        let sample = idx.map(|i| points[i]);
        let Some((c, r)) = sphere_through(&sample) else {
            continue;
        };
        if known_radius_m.is_some_and(|k| (r - k).abs() > config.radius_tolerance_m) {
            continue;
        }
        let n = count(&c, r);
        if best.is_none_or(|(_, _, b)| n > b) {
            best = Some((c, r, n));
        }
    }
    let (mut center, mut radius, best_n) = best.unwrap_or((Point3::origin(), 0.0, 0));
    if best_n < needed {
        return Err(SphereFitError::NoConsensus {
            best: best_n,
            needed,
            iterations: config.iterations,
        });
    }
    let mut free_radius = radius;
    for _pass in 0..2 {
        let inliers = inliers_of(&points, &center, radius, band);
        let (c, r) = refine(&inliers, center, radius, None);
        free_radius = r;
        (center, radius) = match known_radius_m {
            Some(k) => refine(&inliers, c, k, Some(k)),
            None => (c, r),
        };
    }
    let inliers = inliers_of(&points, &center, radius, band);
    let residual_rms_m = rms(&inliers, &center, radius);
    Ok(SphereFit {
        center_m: center,
        radius_m: free_radius,
        inliers: inliers.len(),
        points: points.len(),
        residual_rms_m,
    })
}

fn inliers_of(points: &[Point3<f64>], c: &Point3<f64>, r: f64, band: f64) -> Vec<Point3<f64>> {
    points
        .iter()
        .filter(|p| ((*p - c).norm() - r).abs() <= band)
        .copied()
        .collect()
}

fn rms(points: &[Point3<f64>], c: &Point3<f64>, r: f64) -> f64 {
    let n = points.len().max(1) as f64;
    (points
        .iter()
        .map(|p| ((p - c).norm() - r).powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
}

/// Gauss–Newton on `eᵢ = ‖pᵢ − s‖ − r` (the geometric distance to eq 1's sphere), 20 steps at most:
/// `∂e/∂s = −(pᵢ − s)/‖pᵢ − s‖`, `∂e/∂r = −1`. With `fixed_radius_m` only the centre moves.
pub fn refine(
    points: &[Point3<f64>],
    center: Point3<f64>,
    radius_m: f64,
    fixed_radius_m: Option<f64>,
) -> (Point3<f64>, f64) {
    let (mut c, mut r) = (center, fixed_radius_m.unwrap_or(radius_m));
    for _ in 0..20 {
        let mut jtj = Matrix4::zeros();
        let mut jte = Vector4::zeros();
        for p in points {
            let d = p - c;
            let dist = d.norm();
            if dist <= f64::EPSILON {
                continue;
            }
            let j = Vector4::new(-d.x / dist, -d.y / dist, -d.z / dist, -1.0);
            jtj += j * j.transpose();
            jte += j * (dist - r);
        }
        let step = match fixed_radius_m {
            Some(_) => jtj
                .fixed_view::<3, 3>(0, 0)
                .into_owned()
                .cholesky()
                .map(|ch| {
                    let s = ch.solve(&-jte.fixed_rows::<3>(0).into_owned());
                    Vector4::new(s.x, s.y, s.z, 0.0)
                }),
            None => jtj.cholesky().map(|ch| ch.solve(&-jte)),
        };
        let Some(step) = step else {
            break;
        };
        c += step.fixed_rows::<3>(0).into_owned();
        r += step.w;
        if step.norm() < 1e-10 {
            break;
        }
    }
    (c, r)
}

#[cfg(test)]
#[path = "sphere_tests.rs"]
pub(crate) mod tests;
