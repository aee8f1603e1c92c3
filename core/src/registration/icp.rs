//! Point-to-plane ICP (Chen & Medioni 1992; linearised as in Low 2004): minimise
//! `Σ w(rᵢ) rᵢ²` with `rᵢ = nᵢᵀ (qᵢ − T pᵢ)`, `qᵢ` the nearest target point to `T pᵢ` within the
//! maximum correspondence distance, `nᵢ` its normal from `k` neighbours, `w` a robust kernel, by
//! Gauss–Newton on SE(3) ([`super::optimize`]).
//!
//! Also home of [`IcpConfig`], which [`super::gicp`] shares, and of the input checks both run.

use super::covariance::{prepare_cloud, PreparedCloud};
use super::optimize::{gauss_newton, Convergence, LinearSystem, RobustKernel};
use super::parallel::map_reduce;
use super::result::{RegistrationError, RegistrationResult};
use crate::voxel::voxel_centroids;
use crate::{Iso3, PointCloud};
use nalgebra::{Point3, Vector6};

/// Settings of fine registration, shared by point-to-plane ICP and GICP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpConfig {
    /// Voxel size of the centroid downsampling applied to both clouds first, m (0 keeps every point).
    pub voxel_m: f64,
    /// Neighbours per point for normals and covariances (the point itself included).
    pub neighbours: usize,
    /// Source points whose nearest target point is farther than this take no part, m.
    pub max_correspondence_m: f64,
    /// Robust kernel on the residual.
    pub kernel: RobustKernel,
    /// Stopping rules.
    pub convergence: Convergence,
    /// Worker threads (1 runs inline).
    pub threads: usize,
}

impl Default for IcpConfig {
    /// Point-to-plane defaults: small_gicp's voxel, neighbours, distance and thresholds, plus a
    /// Geman–McClure kernel at 10 cm against points a plane fits badly.
    fn default() -> Self {
        Self {
            voxel_m: 0.25,
            neighbours: 20,
            max_correspondence_m: 1.0,
            kernel: RobustKernel::GemanMcClure { scale_m: 0.1 },
            convergence: Convergence::default(),
            threads: 1,
        }
    }
}

impl IcpConfig {
    /// GICP defaults: small_gicp's `align` settings (no kernel: the plane covariances already
    /// discount in-plane offsets). `small_gicp.align` on raw points estimates covariances from 10
    /// neighbours (its `preprocess_points` default), not the 20 of `RegistrationSetting`: with 20 its
    /// result moves 0.37° / 5 mm on the small_gicp pair, so 10 it is, to land where it lands.
    pub fn gicp() -> Self {
        Self {
            neighbours: 10,
            kernel: RobustKernel::None,
            ..Self::default()
        }
    }

    /// Rejects settings no registration can run with.
    ///
    /// # Errors
    /// [`RegistrationError::InvalidConfig`] naming the setting.
    pub fn validate(&self) -> Result<(), RegistrationError> {
        let bad = RegistrationError::InvalidConfig;
        if !(self.voxel_m.is_finite() && self.voxel_m >= 0.0) {
            return Err(bad("voxel_m must be finite and ≥ 0"));
        }
        if !(self.max_correspondence_m.is_finite() && self.max_correspondence_m > 0.0) {
            return Err(bad("max_correspondence_m must be finite and > 0"));
        }
        if self.neighbours < 3 {
            return Err(bad("neighbours must be ≥ 3"));
        }
        Ok(())
    }
}

/// Downsampled source and target points, m.
pub(crate) type SourceAndTarget = (Vec<[f64; 3]>, Vec<[f64; 3]>);

/// Checks the inputs and downsamples both clouds to voxel centroids (non-finite points dropped).
pub(crate) fn downsample_inputs(
    source: &PointCloud,
    target: &PointCloud,
    initial: &Iso3,
    config: &IcpConfig,
) -> Result<SourceAndTarget, RegistrationError> {
    config.validate()?;
    let h = initial.to_homogeneous();
    if !h.iter().all(|v| v.is_finite()) {
        return Err(RegistrationError::NonFiniteInitial);
    }
    let source_m = voxel_centroids(&source.xyz, config.voxel_m);
    if source_m.is_empty() {
        return Err(RegistrationError::EmptyCloud { which: "source" });
    }
    let target_m = voxel_centroids(&target.xyz, config.voxel_m);
    if target_m.is_empty() {
        return Err(RegistrationError::EmptyCloud { which: "target" });
    }
    Ok((source_m, target_m))
}

/// Refines `initial` (target_from_source) by point-to-plane ICP of `source` against `target`.
///
/// # Errors
/// [`RegistrationError`] for clouds with no finite point or too few for normals, a non-finite
/// `initial` or an invalid `config`. Stopping unconverged is a result with `converged: false`.
pub fn align(
    source: &PointCloud,
    target: &PointCloud,
    initial: Iso3,
    config: &IcpConfig,
) -> Result<RegistrationResult, RegistrationError> {
    let (source_m, target_m) = downsample_inputs(source, target, &initial, config)?;
    let target = prepare_cloud(target_m, config.neighbours, config.threads, "target")?;
    Ok(align_prepared(&source_m, &target, initial, config))
}

/// Point-to-plane ICP of already downsampled `source_m` against a prepared target.
pub fn align_prepared(
    source_m: &[[f64; 3]],
    target: &PreparedCloud,
    initial: Iso3,
    config: &IcpConfig,
) -> RegistrationResult {
    let max_d2 = config.max_correspondence_m.powi(2);
    let solution = gauss_newton(initial, &config.convergence, |target_from_source| {
        map_reduce(
            source_m.len(),
            config.threads,
            |range| {
                let mut system = LinearSystem::zero();
                for p in &source_m[range] {
                    accumulate_point_to_plane(
                        p,
                        target,
                        target_from_source,
                        max_d2,
                        config,
                        &mut system,
                    );
                }
                system
            },
            LinearSystem::merge,
        )
    });
    RegistrationResult::scored(
        &solution,
        source_m,
        &target.tree,
        config.max_correspondence_m,
        config.threads,
    )
}

/// Adds source point `p`'s point-to-plane term: `r = nᵀ (q − T p)`, `J = nᵀ [R [p]×, −R]`
/// (right perturbation), written with `n' = Rᵀ n` as `J = [(n' × p)ᵀ, −n'ᵀ]`.
fn accumulate_point_to_plane(
    p: &[f64; 3],
    target: &PreparedCloud,
    target_from_source: &Iso3,
    max_d2: f64,
    config: &IcpConfig,
    system: &mut LinearSystem,
) {
    let a = Point3::from(*p);
    let moved = target_from_source * a;
    let Some((j, _)) = target
        .tree
        .nearest_within(&[moved.x, moved.y, moved.z], max_d2)
    else {
        return;
    };
    let n = target.normals[j];
    let q = Point3::from(target.points_m[j]);
    let r = n.dot(&(q - moved));
    let w = config.kernel.weight(r);
    let n_source = target_from_source.rotation.inverse() * n;
    let rot = n_source.cross(&a.coords);
    let jac = Vector6::new(rot.x, rot.y, rot.z, -n_source.x, -n_source.y, -n_source.z);
    system.h += (w * jac) * jac.transpose();
    system.g += (w * r) * jac;
    system.cost += w * r * r;
    system.correspondences += 1;
    system.sum_radius2_m2 += a.coords.norm_squared();
}

#[cfg(test)]
#[path = "icp_tests.rs"]
mod tests;
