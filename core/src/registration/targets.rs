//! A LiDAR's `site_from_lidar` from calibration spheres measured by total station (\[OPERA\] §2.3.1).
//!
//! Each surveyed sphere is looked for where the nominal extrinsic puts it ([`crop_targets`]), fitted
//! ([`super::sphere::fit_sphere`], radius known), and the fitted centres (LiDAR frame) are matched to the
//! surveyed ones (site frame) by [`super::rigid::fit_rigid`]. With four or more spheres, one whose
//! residual exceeds the bound is left out and the rest refitted, so one knocked or misidentified target
//! does not bend the extrinsic.

use super::rigid::{fit_rigid, Degeneracy, RigidError};
use super::sphere::{fit_sphere, SphereFitConfig, SphereFitError};
use crate::Iso3;
use nalgebra::Point3;

/// A calibration sphere as the site survey gives it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurveyedSphere {
    /// Target id.
    pub id: String,
    /// Surveyed centre, site frame, m.
    pub site_m: [f64; 3],
    /// Certified radius, m.
    pub radius_m: f64,
}

/// Settings of sphere registration.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetConfig {
    /// Points within `radius + crop_margin_m` of a sphere's predicted centre are its candidates, m
    /// (default 0.4: covers a nominal extrinsic off by 3 cm and 0.5° at 30 m).
    pub crop_margin_m: f64,
    /// Fitted spheres needed for a transform (default 3, the minimum for a rigid fit).
    pub min_spheres: usize,
    /// A sphere whose residual after the fit exceeds this is left out when four or more remain, m
    /// (default 0.02).
    pub max_residual_m: f64,
    /// The per-sphere RANSAC fit.
    pub fit: SphereFitConfig,
}

impl Default for TargetConfig {
    fn default() -> Self {
        Self {
            crop_margin_m: 0.4,
            min_spheres: 3,
            max_residual_m: 0.02,
            fit: SphereFitConfig::default(),
        }
    }
}

/// One sphere's part in a registration.
#[derive(Debug, Clone, PartialEq)]
pub struct SphereResidual {
    /// Target id.
    pub id: String,
    /// Fitted centre, LiDAR frame, m.
    pub lidar_m: Point3<f64>,
    /// Free least-squares radius (a check on the certified one), m.
    pub radius_m: f64,
    /// Inliers of the fit.
    pub inliers: usize,
    /// RMS distance of the inliers to the fitted sphere, m.
    pub fit_rms_m: f64,
    /// `‖site_from_lidar · centre − surveyed‖`, m.
    pub residual_m: f64,
    /// Whether the sphere is in the final fit (false: left out as an outlier).
    pub used: bool,
}

/// A registration from spheres.
#[derive(Debug, Clone, PartialEq)]
pub struct SphereRegistration {
    /// The LiDAR's pose in the site frame.
    pub site_from_lidar: Iso3,
    /// Every fitted sphere, used or left out.
    pub spheres: Vec<SphereResidual>,
    /// RMS residual over the spheres used, m.
    pub rms_m: f64,
    /// Weaknesses of the configuration of the spheres used.
    pub degeneracies: Vec<Degeneracy>,
    /// Targets not fitted, with the reason.
    pub missing: Vec<(String, SphereFitError)>,
}

/// Why no registration came out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TargetError {
    /// Too few spheres were found.
    #[error("{found} of {targets} spheres found, {needed} needed")]
    TooFewSpheres {
        /// Spheres fitted.
        found: usize,
        /// Targets looked for.
        targets: usize,
        /// The configured minimum.
        needed: usize,
    },
    /// The fitted centres fix no transform.
    #[error(transparent)]
    Rigid(#[from] RigidError),
}

/// The candidate points of each target in one pass over a frame: the points (LiDAR frame) within
/// `radius + margin` of where `lidar_from_site` (the nominal extrinsic, inverted) puts its centre.
pub fn crop_targets(
    lidar_xyz: &[[f32; 3]],
    lidar_from_site: &Iso3,
    targets: &[SurveyedSphere],
    margin_m: f64,
) -> Vec<Vec<Point3<f64>>> {
    let predicted: Vec<(Point3<f64>, f64)> = targets
        .iter()
        .map(|t| {
            let c = lidar_from_site * Point3::from(t.site_m);
            (c, (t.radius_m + margin_m).powi(2))
        })
        .collect();
    let mut crops = vec![Vec::new(); targets.len()];
    for p in lidar_xyz {
        let p = Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
        for ((c, r2), crop) in predicted.iter().zip(&mut crops) {
            if (p - c).norm_squared() <= *r2 {
                crop.push(p);
            }
        }
    }
    crops
}

/// Fits every target's crop and the rigid transform from the fitted centres to the survey.
pub fn register_spheres(
    crops: &[Vec<Point3<f64>>],
    targets: &[SurveyedSphere],
    config: &TargetConfig,
) -> Result<SphereRegistration, TargetError> {
    let mut fitted = Vec::new();
    let mut missing = Vec::new();
    for (crop, target) in crops.iter().zip(targets) {
        match fit_sphere(crop, Some(target.radius_m), &config.fit) {
            Ok(fit) => fitted.push((target, fit)),
            Err(e) => missing.push((target.id.clone(), e)),
        }
    }
    let needed = config.min_spheres.max(3);
    let too_few = |found| TargetError::TooFewSpheres {
        found,
        targets: targets.len(),
        needed,
    };
    if fitted.len() < needed {
        return Err(too_few(fitted.len()));
    }
    let mut used = vec![true; fitted.len()];
    loop {
        let (lidar, site): (Vec<Point3<f64>>, Vec<Point3<f64>>) = fitted
            .iter()
            .zip(&used)
            .filter(|(_, u)| **u)
            .map(|((t, f), _)| (f.center_m, Point3::from(t.site_m)))
            .unzip();
        let rigid = fit_rigid(&lidar, &site)?;
        let residual = |f: &super::sphere::SphereFit, t: &SurveyedSphere| {
            (rigid.target_from_source * f.center_m - Point3::from(t.site_m)).norm()
        };
        let worst = fitted
            .iter()
            .enumerate()
            .filter(|(i, _)| used[*i])
            .map(|(i, (t, f))| (i, residual(f, t)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let in_use = used.iter().filter(|u| **u).count();
        match worst {
            Some((i, r)) if r > config.max_residual_m && in_use > needed.max(3) => used[i] = false,
            _ => {
                let spheres = fitted
                    .iter()
                    .zip(&used)
                    .map(|((t, f), u)| SphereResidual {
                        id: t.id.clone(),
                        lidar_m: f.center_m,
                        radius_m: f.radius_m,
                        inliers: f.inliers,
                        fit_rms_m: f.residual_rms_m,
                        residual_m: residual(f, t),
                        used: *u,
                    })
                    .collect();
                return Ok(SphereRegistration {
                    site_from_lidar: rigid.target_from_source,
                    spheres,
                    rms_m: rigid.rms_m,
                    degeneracies: rigid.degeneracies,
                    missing,
                });
            }
        }
    }
}

/// How far `estimate` moves the working area from where `truth` puts it: the worst displacement over
/// an 11 × 11 grid spanning the spheres' horizontal extent, at the ground (z = 0) and 2 m up, m. This is
/// the "site error" a registration is judged by: an angular error shows as its lever arm over the area.
pub fn span_error_m(estimate: &Iso3, truth: &Iso3, spheres: &[SurveyedSphere]) -> f64 {
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for s in spheres {
        for k in 0..2 {
            lo[k] = lo[k].min(s.site_m[k]);
            hi[k] = hi[k].max(s.site_m[k]);
        }
    }
    let estimate_from_truth = estimate * truth.inverse();
    let mut worst: f64 = 0.0;
    for i in 0..=10 {
        for j in 0..=10 {
            for z in [0.0, 2.0] {
                let (u, v) = (f64::from(i) / 10.0, f64::from(j) / 10.0);
                let site = Point3::new(lo[0] + (hi[0] - lo[0]) * u, lo[1] + (hi[1] - lo[1]) * v, z);
                worst = worst.max((estimate_from_truth * site - site).norm());
            }
        }
    }
    worst
}

#[cfg(test)]
#[path = "targets_tests.rs"]
mod tests;
