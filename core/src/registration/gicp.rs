//! Generalized-ICP (Segal, Haehnel & Thrun 2009): each correspondence `(aᵢ, bᵢ)` carries plane-like
//! covariances `C_A`, `C_B` ([`super::covariance`]), and eq. 2 is minimised,
//!
//! `T* = argmin Σ dᵢᵀ (C_Bᵢ + R C_Aᵢ Rᵀ)⁻¹ dᵢ`,  `dᵢ = bᵢ − T aᵢ`,
//!
//! by Gauss–Newton on SE(3) with `J = [R [aᵢ]×, −R]` (right perturbation) and the combined covariance's
//! inverse held fixed within one linearisation, as small_gicp's `GICPFactor` does. `bᵢ` is the nearest
//! target point to `T aᵢ` within the maximum correspondence distance.

use super::covariance::PLANE_EPSILON;
use super::covariance::{prepare_cloud, PreparedCloud};
use super::icp::{downsample_inputs, IcpConfig};
use super::optimize::{gauss_newton, LinearSystem};
use super::parallel::map_reduce;
use super::result::{RegistrationError, RegistrationResult};
use crate::{Iso3, PointCloud};
use nalgebra::{Matrix3, Point3, Vector6};
use std::ops::AddAssign;

/// Refines `initial` (target_from_source) by GICP of `source` against `target`
/// (use [`IcpConfig::gicp`] for small_gicp's settings).
///
/// # Errors
/// [`RegistrationError`] for clouds with no finite point or too few for covariances, a non-finite
/// `initial` or an invalid `config`. Stopping unconverged is a result with `converged: false`.
pub fn align(
    source: &PointCloud,
    target: &PointCloud,
    initial: Iso3,
    config: &IcpConfig,
) -> Result<RegistrationResult, RegistrationError> {
    let (source_m, target_m) = downsample_inputs(source, target, &initial, config)?;
    let target = prepare_cloud(target_m, config.neighbours, config.threads, "target")?;
    let source = prepare_cloud(source_m, config.neighbours, config.threads, "source")?;
    Ok(align_prepared(&source, &target, initial, config))
}

/// GICP of prepared clouds (points, trees and covariances already built).
pub fn align_prepared(
    source: &PreparedCloud,
    target: &PreparedCloud,
    initial: Iso3,
    config: &IcpConfig,
) -> RegistrationResult {
    let max_d2 = config.max_correspondence_m.powi(2);
    let solution = gauss_newton(initial, &config.convergence, |target_from_source| {
        let rotation = target_from_source
            .rotation
            .to_rotation_matrix()
            .into_inner();
        map_reduce(
            source.points_m.len(),
            config.threads,
            |range| {
                let mut system = LinearSystem::zero();
                for i in range {
                    let term = Correspondence {
                        source,
                        target,
                        target_from_source,
                        rotation: &rotation,
                    };
                    term.accumulate(i, max_d2, config, &mut system);
                }
                system
            },
            LinearSystem::merge,
        )
    });
    RegistrationResult::scored(
        &solution,
        &source.points_m,
        &target.tree,
        config.max_correspondence_m,
        config.threads,
    )
}

/// What one linearisation needs to add a source point's term.
struct Correspondence<'a> {
    source: &'a PreparedCloud,
    target: &'a PreparedCloud,
    target_from_source: &'a Iso3,
    rotation: &'a Matrix3<f64>,
}

impl Correspondence<'_> {
    /// Adds source point `i`'s eq. 2 term `dᵀ M d`, `M = (C_B + R C_A Rᵀ)⁻¹`, to `system`.
    ///
    /// Worked in the source frame, where the plane covariances make it cheap: with `n' = Rᵀ n_B`,
    /// `M' = Rᵀ M R = (2I − (1 − ε)(n' n'ᵀ + n_A n_Aᵀ))⁻¹` and `r' = Rᵀ d`, the blocks of `Jᵀ M J` are
    /// `H_tt = M'`, `H_rt = [a]× M'`, `H_rr = −[a]× M' [a]×`, and `Jᵀ M d = (−a × M' r', −M' r')`.
    fn accumulate(&self, i: usize, max_d2: f64, config: &IcpConfig, system: &mut LinearSystem) {
        let a = Point3::from(self.source.points_m[i]);
        let moved = self.target_from_source * a;
        let Some((j, _)) = self
            .target
            .tree
            .nearest_within(&[moved.x, moved.y, moved.z], max_d2)
        else {
            return;
        };
        let rt = self.rotation.transpose();
        let n_target = rt * self.target.normals[j];
        let n_source = self.source.normals[i];
        let k = 1.0 - PLANE_EPSILON;
        let combined = Matrix3::identity() * 2.0
            - k * (n_target * n_target.transpose() + n_source * n_source.transpose());
        let Some(m) = combined.try_inverse() else {
            return;
        };
        let d = Point3::from(self.target.points_m[j]) - moved;
        let w = config.kernel.weight(d.norm());
        let m = m * w;
        let r = rt * d;
        let v = m * r;
        let a = a.coords;
        let am = a.cross_matrix() * m; // [a]× M'
        let h_rr = -am * a.cross_matrix();
        system.h.fixed_view_mut::<3, 3>(0, 0).add_assign(&h_rr);
        system.h.fixed_view_mut::<3, 3>(0, 3).add_assign(&am);
        system
            .h
            .fixed_view_mut::<3, 3>(3, 0)
            .add_assign(&am.transpose());
        system.h.fixed_view_mut::<3, 3>(3, 3).add_assign(&m);
        let g_r = -a.cross(&v);
        system.g += Vector6::new(g_r.x, g_r.y, g_r.z, -v.x, -v.y, -v.z);
        system.cost += r.dot(&v);
        system.correspondences += 1;
        system.sum_radius2_m2 += a.norm_squared();
    }
}

#[cfg(test)]
#[path = "gicp_tests.rs"]
mod tests;
