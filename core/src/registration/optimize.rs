//! Gauss–Newton on SE(3) shared by point-to-plane ICP and GICP: normal equations, the update
//! `T ← T · exp(δ)` (right perturbation, `δ = (ω, v)`), convergence on the update's size, robust
//! weights, and the removal of directions the data do not constrain.
//!
//! Degenerate directions (Zhang, Kaess & Singh 2016, "On degeneracy of optimization-based state
//! estimation problems", §IV solution remapping): the Hessian is scaled so rotations count as
//! displacements at the cloud's RMS radius, and eigen-directions whose eigenvalue is below
//! [`DEGENERATE_RATIO`] of the largest get no update. On a flat plane point-to-plane ICP has no
//! information about the two in-plane translations and yaw; solving for them anyway lets noise slide
//! the estimate, so they keep the initial guess and are counted in the result instead.

use crate::Iso3;
use nalgebra::{Matrix3, Matrix6, SymmetricEigen, Translation3, UnitQuaternion, Vector3, Vector6};

/// Scaled-Hessian eigenvalue ratio below which a direction counts as unconstrained.
pub const DEGENERATE_RATIO: f64 = 1e-5;

/// When to stop iterating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Convergence {
    /// Iterations at most; stopping there is `converged: false`, not an error.
    pub max_iterations: usize,
    /// Converged when the update's rotation is below this, rad (small_gicp: 0.1°)…
    pub rotation_eps_rad: f64,
    /// …and its translation below this, m (small_gicp: 1 mm).
    pub translation_eps_m: f64,
}

impl Default for Convergence {
    fn default() -> Self {
        Self {
            max_iterations: 20,
            rotation_eps_rad: 0.1_f64.to_radians(),
            translation_eps_m: 1e-3,
        }
    }
}

/// A robust kernel: the iteratively-reweighted least-squares weight of a residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RobustKernel {
    /// Plain least squares.
    None,
    /// Huber: weight 1 up to `scale_m`, then `scale_m / |r|`.
    Huber {
        /// The residual where the loss turns linear, m.
        scale_m: f64,
    },
    /// Geman–McClure: weight `1 / (1 + (r / scale_m)²)²` (the weight KISS-ICP and Open3D use).
    GemanMcClure {
        /// The residual scale, m.
        scale_m: f64,
    },
}

impl RobustKernel {
    /// The IRLS weight of a residual of magnitude `residual_m`.
    pub fn weight(&self, residual_m: f64) -> f64 {
        match *self {
            Self::None => 1.0,
            Self::Huber { scale_m } => match residual_m.abs() {
                r if r <= scale_m => 1.0,
                r => scale_m / r,
            },
            Self::GemanMcClure { scale_m } => {
                let u = residual_m / scale_m;
                1.0 / (1.0 + u * u).powi(2)
            }
        }
    }
}

/// The normal equations `H δ = −g` of one linearisation, with the cost and the support they rest on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearSystem {
    /// `Σ Jᵀ W J`.
    pub h: Matrix6<f64>,
    /// `Σ Jᵀ W r`.
    pub g: Vector6<f64>,
    /// `Σ rᵀ W r`.
    pub cost: f64,
    /// Correspondences that contributed.
    pub correspondences: usize,
    /// `Σ ‖a‖²` of the contributing source points (for the rotation scale).
    pub sum_radius2_m2: f64,
}

impl LinearSystem {
    /// No correspondences yet.
    pub fn zero() -> Self {
        Self {
            h: Matrix6::zeros(),
            g: Vector6::zeros(),
            cost: 0.0,
            correspondences: 0,
            sum_radius2_m2: 0.0,
        }
    }

    /// The sum of two partial systems.
    pub fn merge(self, other: Self) -> Self {
        Self {
            h: self.h + other.h,
            g: self.g + other.g,
            cost: self.cost + other.cost,
            correspondences: self.correspondences + other.correspondences,
            sum_radius2_m2: self.sum_radius2_m2 + other.sum_radius2_m2,
        }
    }
}

/// `exp(δ)` of SE(3) for `δ = (ω, v)` (Barfoot 2017 eq. 7.86: `R = exp([ω]×)`, `t = V v`).
pub fn se3_exp(delta: &Vector6<f64>) -> Iso3 {
    let omega = Vector3::new(delta[0], delta[1], delta[2]);
    let v = Vector3::new(delta[3], delta[4], delta[5]);
    let rotation = UnitQuaternion::from_scaled_axis(omega);
    let theta2 = omega.norm_squared();
    let w = omega.cross_matrix();
    let v_matrix = if theta2 < 1e-20 {
        Matrix3::identity() + 0.5 * w
    } else {
        let theta = theta2.sqrt();
        Matrix3::identity()
            + (1.0 - theta.cos()) / theta2 * w
            + (theta - theta.sin()) / (theta2 * theta) * w * w
    };
    Iso3::from_parts(Translation3::from(v_matrix * v), rotation)
}

/// The Gauss–Newton step `δ = −H⁻¹ g` restricted to the constrained directions, and how many
/// directions were left out (Zhang et al. 2016 §IV).
pub fn constrained_step(system: &LinearSystem) -> (Vector6<f64>, usize) {
    let n = system.correspondences.max(1) as f64;
    let radius_m = (system.sum_radius2_m2 / n).sqrt().max(1.0);
    // δ = S y with S = diag(1/L, 1/L, 1/L, 1, 1, 1): rotations as displacements at radius L.
    let s = Vector6::new(
        1.0 / radius_m,
        1.0 / radius_m,
        1.0 / radius_m,
        1.0,
        1.0,
        1.0,
    );
    let s_matrix = Matrix6::from_diagonal(&s);
    let h_scaled = s_matrix * system.h * s_matrix;
    let g_scaled = s_matrix * system.g;
    let eigen = SymmetricEigen::new(h_scaled);
    let largest = eigen.eigenvalues.max();
    if !(largest.is_finite() && largest > 0.0) {
        return (Vector6::zeros(), 6);
    }
    let mut y = Vector6::zeros();
    let mut degenerate = 0;
    for (j, &lambda) in eigen.eigenvalues.iter().enumerate() {
        if lambda <= DEGENERATE_RATIO * largest {
            degenerate += 1;
            continue;
        }
        let v = eigen.eigenvectors.column(j);
        y -= v * (v.dot(&g_scaled) / lambda);
    }
    (s_matrix * y, degenerate)
}

/// Where Gauss–Newton stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    /// The final transform.
    pub target_from_source: Iso3,
    /// Iterations run.
    pub iterations: usize,
    /// True when the last update was below both thresholds.
    pub converged: bool,
    /// Directions left at the initial guess in the last iteration.
    pub degenerate_dofs: usize,
}

/// Iterates `T ← T · exp(δ)` from `initial`, relinearising with `linearize(T)` (fresh correspondences
/// each time), until the update is below `convergence`'s thresholds or its iterations run out. Fewer
/// than 6 correspondences stop the iteration unconverged.
pub fn gauss_newton(
    initial: Iso3,
    convergence: &Convergence,
    mut linearize: impl FnMut(&Iso3) -> LinearSystem,
) -> Solution {
    let mut solution = Solution {
        target_from_source: initial,
        iterations: 0,
        converged: false,
        degenerate_dofs: 0,
    };
    for iteration in 1..=convergence.max_iterations {
        let system = linearize(&solution.target_from_source);
        solution.iterations = iteration;
        if system.correspondences < 6 {
            solution.degenerate_dofs = 6;
            break;
        }
        let (delta, degenerate) = constrained_step(&system);
        solution.degenerate_dofs = degenerate;
        solution.target_from_source *= se3_exp(&delta);
        let rotation_rad = delta.fixed_rows::<3>(0).norm();
        let translation_m = delta.fixed_rows::<3>(3).norm();
        if rotation_rad < convergence.rotation_eps_rad
            && translation_m < convergence.translation_eps_m
        {
            solution.converged = true;
            break;
        }
    }
    solution
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn se3_exp_matches_the_closed_form_for_pure_motions() {
        let t = se3_exp(&Vector6::new(0.0, 0.0, 0.0, 1.0, -2.0, 0.5));
        assert!((t.translation.vector - Vector3::new(1.0, -2.0, 0.5)).norm() < 1e-15);
        // A quarter turn about z with velocity along x traces a quarter circle of radius 2/π.
        let q = std::f64::consts::FRAC_PI_2;
        let t = se3_exp(&Vector6::new(0.0, 0.0, q, 1.0, 0.0, 0.0));
        let r = 1.0 / q;
        assert!((t.translation.vector - Vector3::new(r, r, 0.0)).norm() < 1e-12);
        assert!((t.rotation.angle() - q).abs() < 1e-12);
    }

    #[test]
    fn kernels_weigh_small_residuals_fully_and_outliers_less() {
        let huber = RobustKernel::Huber { scale_m: 0.1 };
        let gm = RobustKernel::GemanMcClure { scale_m: 0.1 };
        assert_eq!(huber.weight(0.05), 1.0);
        assert!((huber.weight(0.4) - 0.25).abs() < 1e-12);
        assert!((gm.weight(0.1) - 0.25).abs() < 1e-12);
        assert!(gm.weight(1.0) < 1e-3);
        assert_eq!(RobustKernel::None.weight(1e3), 1.0);
    }

    #[test]
    fn a_rank_deficient_system_gets_no_update_along_its_null_space() {
        // Only z translation is observed: H = e6 e6ᵀ, g = −0.3 e6 → δ = 0.3 e6, 5 degenerate.
        let mut system = LinearSystem::zero();
        system.h[(5, 5)] = 1.0;
        system.g[5] = -0.3;
        system.g[3] = 5.0; // a gradient along an unobserved direction must not move the estimate
        system.correspondences = 10;
        let (delta, degenerate) = constrained_step(&system);
        assert_eq!(degenerate, 5);
        assert!((delta - Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.3)).norm() < 1e-12);
    }
}
