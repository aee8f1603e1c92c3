//! Refining a source's pose against the map (issue #5): GICP of the source's points, in its sensor frame,
//! against a reference cloud in the site frame, starting from the pose the frame carries, then gated.
//!
//! The refined pose `site_from_sensor* = argmin` of Segal 2009 eq. 2 ([`super::gicp`]) is accepted only
//! when the registration converged, enough of the source overlaps the reference (fitness and inlier count),
//! the inliers fit (RMSE) and the change is small (a refinement corrects centimetres and tenths of a
//! degree; a larger jump means a wrong local minimum or a real change the caller must look at). The
//! accepted result is also given as the site-frame correction to left-multiply onto the frame's pose,
//!
//! `site_from_sensor* = correction · site_from_sensor`,  `correction = site_from_sensor* · site_from_sensor⁻¹`,
//!
//! which is how a moving machine's slow GNSS drift is expressed (`corrected_site_from_reported_site`).
//! Directions the data leaves unconstrained (flat ground: x, y and yaw) keep the initial pose.

use super::gicp;
use super::icp::IcpConfig;
use super::result::{RegistrationError, RegistrationResult};
use crate::voxel::voxel_centroids;
use crate::{Iso3, PointCloud};

/// Bounds a refinement must meet to be accepted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineGate {
    /// Least share of the downsampled source points with a reference point within the correspondence
    /// distance at the refined pose.
    pub min_fitness: f64,
    /// Least number of such inliers (downsampled source points): the overlap.
    pub min_inliers: usize,
    /// Largest inlier RMSE, m: nearest-point distances, so it includes the spacing of the reference's
    /// points (about 0.12 m between two samplings of one surface at a 0.25 m voxel).
    pub max_rmse_m: f64,
    /// Largest move of the sensor's origin, m.
    pub max_translation_m: f64,
    /// Largest rotation of the sensor, rad.
    pub max_rotation_rad: f64,
}

impl Default for RefineGate {
    /// Half the source on the reference, 200 inliers, 20 cm RMSE, 20 cm and 2°.
    fn default() -> Self {
        Self {
            min_fitness: 0.5,
            min_inliers: 200,
            max_rmse_m: 0.2,
            max_translation_m: 0.2,
            max_rotation_rad: 2.0_f64.to_radians(),
        }
    }
}

/// Why a refinement was not accepted (several may hold at once).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// Registration could not run on these clouds.
    #[error("registration could not run: {0}")]
    Registration(#[from] RegistrationError),
    /// Gauss–Newton stopped at its iteration limit.
    #[error("not converged after {iterations} iterations")]
    NotConverged {
        /// Iterations run.
        iterations: usize,
    },
    /// Too little of the source lies on the reference.
    #[error("fitness {fitness:.3} below {min:.3}")]
    LowFitness {
        /// Fitness reached.
        fitness: f64,
        /// Bound.
        min: f64,
    },
    /// Too few source points overlap the reference.
    #[error("{inliers} inliers, fewer than {min}")]
    SmallOverlap {
        /// Inliers (downsampled source points).
        inliers: usize,
        /// Bound.
        min: usize,
    },
    /// The inliers fit badly.
    #[error("rmse {rmse_m:.4} m above {max_m:.4} m")]
    HighRmse {
        /// RMSE reached, m.
        rmse_m: f64,
        /// Bound, m.
        max_m: f64,
    },
    /// The refined pose is too far from the initial one.
    #[error("correction {translation_m:.3} m / {rotation_deg:.3}° exceeds the bound")]
    TooLarge {
        /// Move of the sensor origin, m.
        translation_m: f64,
        /// Rotation, degrees.
        rotation_deg: f64,
    },
}

/// An accepted refinement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refined {
    /// The refined pose.
    pub site_from_sensor: Iso3,
    /// `site_from_sensor · initial⁻¹`: the site-frame correction to left-multiply onto the initial pose.
    pub correction: Iso3,
}

/// What a refinement attempt gave: the registration's figures when it ran, and either the accepted
/// pose or every reason it was refused.
#[derive(Debug, Clone, PartialEq)]
pub struct RefineOutcome {
    /// The registration, when it could run.
    pub registration: Option<RegistrationResult>,
    /// Inliers at the refined pose (fitness × downsampled source points).
    pub inliers: usize,
    /// The accepted refinement, or `Err` with the reasons.
    pub result: Result<Refined, Vec<Refusal>>,
}

impl RefineOutcome {
    /// The accepted refinement, if any.
    pub fn accepted(&self) -> Option<&Refined> {
        self.result.as_ref().ok()
    }
}

/// Move of the sensor origin (m) and rotation (rad) from `a` to `b`, both `site_from_sensor`.
pub fn pose_change(a: &Iso3, b: &Iso3) -> (f64, f64) {
    let d = a.inverse() * b;
    (d.translation.vector.norm(), d.rotation.angle())
}

/// Refines `site_from_sensor` by GICP of `sensor_points` (sensor frame) against `reference_site`
/// (site frame) with `config`, and gates the result with `gate`.
pub fn refine_pose(
    sensor_points: &PointCloud,
    site_from_sensor: &Iso3,
    reference_site: &PointCloud,
    config: &IcpConfig,
    gate: &RefineGate,
) -> RefineOutcome {
    let registration = match gicp::align(sensor_points, reference_site, *site_from_sensor, config) {
        Ok(r) => r,
        Err(e) => {
            return RefineOutcome {
                registration: None,
                inliers: 0,
                result: Err(vec![Refusal::Registration(e)]),
            }
        }
    };
    let downsampled = voxel_centroids(&sensor_points.xyz, config.voxel_m).len();
    let inliers = (registration.fitness * downsampled as f64).round() as usize;
    let refined = registration.target_from_source;
    let refusals = refusals(&registration, inliers, site_from_sensor, gate);
    let result = if refusals.is_empty() {
        Ok(Refined {
            site_from_sensor: refined,
            correction: refined * site_from_sensor.inverse(),
        })
    } else {
        Err(refusals)
    };
    RefineOutcome {
        registration: Some(registration),
        inliers,
        result,
    }
}

/// Every gate `r` fails.
fn refusals(
    r: &RegistrationResult,
    inliers: usize,
    initial: &Iso3,
    gate: &RefineGate,
) -> Vec<Refusal> {
    let mut out = Vec::new();
    if !r.converged {
        out.push(Refusal::NotConverged {
            iterations: r.iterations,
        });
    }
    // Written so that NaN figures fail their gate.
    let (fits, tight) = (r.fitness >= gate.min_fitness, r.rmse_m <= gate.max_rmse_m);
    if !fits {
        out.push(Refusal::LowFitness {
            fitness: r.fitness,
            min: gate.min_fitness,
        });
    }
    if inliers < gate.min_inliers {
        out.push(Refusal::SmallOverlap {
            inliers,
            min: gate.min_inliers,
        });
    }
    if !tight {
        out.push(Refusal::HighRmse {
            rmse_m: r.rmse_m,
            max_m: gate.max_rmse_m,
        });
    }
    let (translation_m, rotation_rad) = pose_change(initial, &r.target_from_source);
    let small = translation_m <= gate.max_translation_m && rotation_rad <= gate.max_rotation_rad;
    if !small {
        out.push(Refusal::TooLarge {
            translation_m,
            rotation_deg: rotation_rad.to_degrees(),
        });
    }
    out
}

#[cfg(test)]
#[path = "refine_tests.rs"]
mod tests;
