//! The rigid transform between matched point sets: Kabsch (1976) / Umeyama (1991) without scale, in f64.
//!
//! Minimises `Σ ‖R pᵢ + t − qᵢ‖²`. With centroids `p̄, q̄` and the cross-covariance
//! `H = Σ (pᵢ − p̄)(qᵢ − q̄)ᵀ = U S Vᵀ`, the optimum is `R = V diag(1, 1, d) Uᵀ`, `t = q̄ − R p̄`, where `d`
//! is the reflection guard (Umeyama eq 39: `d = −1` when `det(V Uᵀ) < 0`, which happens for coplanar or
//! noisy configurations). Here `U` and `V` are built as rotations (`u₃ = u₁ × u₂`), which folds the guard
//! into `R = V Uᵀ` and makes the rank-2 case (three points, or any coplanar set) exact: the SVD comes
//! from [`symmetric_eigen3`] of `HᵀH` and needs only the two largest singular vectors, so it does not
//! depend on `nalgebra`'s SVD of a rank-deficient `H` (nalgebra issue #1172).

use super::jacobi::symmetric_eigen3;
use crate::Iso3;
use nalgebra::{Matrix3, Point3, Translation3, UnitQuaternion, Vector3};

/// Extent ratio below which a configuration is reported near-collinear or coplanar (√(λ₂/λ₁), √(λ₃/λ₁)
/// of its scatter matrix).
pub const DEGENERATE_RATIO: f64 = 0.05;

/// Why no transform could be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RigidError {
    /// The two sets differ in length.
    #[error("{source_len} source points but {target_len} target points")]
    LengthMismatch {
        /// Source points given.
        source_len: usize,
        /// Target points given.
        target_len: usize,
    },
    /// Fewer than three pairs fix no rotation.
    #[error("{0} point pairs given, a rigid transform needs at least 3")]
    TooFewPairs(usize),
    /// A coordinate is NaN or infinite.
    #[error("point pair {0} is not finite")]
    NonFinite(usize),
    /// The points lie on a line (or coincide): the rotation about that line is undetermined.
    #[error("the points are collinear (extent ratio {ratio:.2e}): the rotation is undetermined")]
    Collinear {
        /// √(λ₂/λ₁) of the scatter of the points.
        ratio: f64,
    },
}

/// A weakness of a configuration that still gave a transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Degeneracy {
    /// Exactly three pairs: the fit has no redundancy to show one bad pair in the residuals.
    ThreePairs,
    /// The points lie close to a line: the rotation about it is weakly determined.
    NearCollinear {
        /// √(λ₂/λ₁) of the target points' scatter.
        ratio: f64,
    },
    /// The points lie close to a plane (common for targets at one height): the mirror solution is as good
    /// as the true one without the reflection guard, and tilt is determined by the in-plane spread only.
    Coplanar {
        /// √(λ₃/λ₁) of the target points' scatter.
        ratio: f64,
    },
}

impl std::fmt::Display for Degeneracy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::ThreePairs => write!(f, "only 3 pairs: no redundancy to detect a bad one"),
            Self::NearCollinear { ratio } => write!(f, "near-collinear (extent ratio {ratio:.3})"),
            Self::Coplanar { ratio } => write!(f, "coplanar (extent ratio {ratio:.3})"),
        }
    }
}

/// A fitted rigid transform with its residuals.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidFit {
    /// Maps source points onto target points.
    pub target_from_source: Iso3,
    /// `‖T pᵢ − qᵢ‖` per pair, metres.
    pub residuals_m: Vec<f64>,
    /// Root mean square of the residuals, metres.
    pub rms_m: f64,
    /// Weaknesses of the configuration (empty for a well-spread set of four or more).
    pub degeneracies: Vec<Degeneracy>,
}

/// The rigid `target_from_source` that best maps `source[i]` onto `target[i]` in least squares.
pub fn fit_rigid(source: &[Point3<f64>], target: &[Point3<f64>]) -> Result<RigidFit, RigidError> {
    if source.len() != target.len() {
        return Err(RigidError::LengthMismatch {
            source_len: source.len(),
            target_len: target.len(),
        });
    }
    let n = source.len();
    if n < 3 {
        return Err(RigidError::TooFewPairs(n));
    }
    if let Some(i) = (0..n).find(|&i| !(is_finite(&source[i]) && is_finite(&target[i]))) {
        return Err(RigidError::NonFinite(i));
    }
    let p_mean = centroid(source);
    let q_mean = centroid(target);
    let degeneracies = degeneracies(target, &q_mean)?;
    let mut h = Matrix3::zeros();
    for (p, q) in source.iter().zip(target) {
        h += (p - p_mean) * (q - q_mean).transpose();
    }
    let (sigma2, v) = symmetric_eigen3(&(h.transpose() * h));
    let (v1, v2) = (v.column(0).into_owned(), v.column(1).into_owned());
    let (s1, s2) = (sigma2[0].max(0.0).sqrt(), sigma2[1].max(0.0).sqrt());
    if s2 <= 1e-12 * s1.max(f64::MIN_POSITIVE) {
        // The source may be degenerate even when the target is not.
        return Err(RigidError::Collinear {
            ratio: s2 / s1.max(f64::MIN_POSITIVE),
        });
    }
    let u1 = (h * v1) / s1;
    let u2 = h * v2 / s2;
    let u2 = (u2 - u1 * u1.dot(&u2)).normalize(); // re-orthogonalise against round-off
    let u = Matrix3::from_columns(&[u1, u2, u1.cross(&u2)]);
    let rotation = UnitQuaternion::from_matrix(&(v * u.transpose()));
    let translation = q_mean.coords - rotation * p_mean.coords;
    let target_from_source = Iso3::from_parts(Translation3::from(translation), rotation);
    let residuals_m: Vec<f64> = source
        .iter()
        .zip(target)
        .map(|(p, q)| (target_from_source * p - q).norm())
        .collect();
    let rms_m = (residuals_m.iter().map(|r| r * r).sum::<f64>() / n as f64).sqrt();
    Ok(RigidFit {
        target_from_source,
        residuals_m,
        rms_m,
        degeneracies,
    })
}

fn is_finite(p: &Point3<f64>) -> bool {
    p.iter().all(|c| c.is_finite())
}

fn centroid(points: &[Point3<f64>]) -> Point3<f64> {
    let sum: Vector3<f64> = points.iter().map(|p| p.coords).sum();
    Point3::from(sum / points.len() as f64)
}

/// The weaknesses of the target configuration, or an error when it is collinear.
fn degeneracies(target: &[Point3<f64>], mean: &Point3<f64>) -> Result<Vec<Degeneracy>, RigidError> {
    let scatter: Matrix3<f64> = target
        .iter()
        .map(|q| (q - mean) * (q - mean).transpose())
        .sum();
    let (lambda, _) = symmetric_eigen3(&scatter);
    let l1 = lambda[0].max(f64::MIN_POSITIVE);
    let collinear = (lambda[1].max(0.0) / l1).sqrt();
    let flat = (lambda[2].max(0.0) / l1).sqrt();
    if collinear <= 1e-9 {
        return Err(RigidError::Collinear { ratio: collinear });
    }
    let mut out = Vec::new();
    if target.len() == 3 {
        out.push(Degeneracy::ThreePairs);
    }
    if collinear < DEGENERATE_RATIO {
        out.push(Degeneracy::NearCollinear { ratio: collinear });
    } else if flat < DEGENERATE_RATIO {
        out.push(Degeneracy::Coplanar { ratio: flat });
    }
    Ok(out)
}

#[cfg(test)]
#[path = "rigid_tests.rs"]
mod tests;
