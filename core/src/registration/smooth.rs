//! Smoothing a stream of pose corrections, so one noisy estimate does not jump a source's extrinsic.
//!
//! Each accepted estimate `Eₖ` moves the smoothed correction `Sₖ₋₁` part of the way towards it on SE(3),
//!
//! `Sₖ = Sₖ₋₁ · exp(wₖ · log(Sₖ₋₁⁻¹ Eₖ))`,  `wₖ = max(α, 1/k)`,
//!
//! with the exponential taken on the product R³ × SO(3) (translation blended linearly, rotation by
//! SLERP), which for the centimetre, sub-degree corrections at hand differs from the SE(3) exponential by
//! far less than the estimates' noise. While `k < 1/α` this is the running mean of the estimates (the
//! first one is taken whole: there is nothing to weigh it against, and the gates of
//! [`super::refine`] have passed it); afterwards an exponential average of time constant `1/α` estimates,
//! which follows slow drift and damps single outliers by `α`.

use crate::Iso3;

/// The smoothed correction of one source.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrectionSmoother {
    /// Weight of a new estimate once `1/alpha` have been seen, in (0, 1].
    alpha: f64,
    /// Estimates taken so far.
    count: u64,
    /// The current smoothed correction (identity before the first estimate).
    current: Iso3,
}

impl CorrectionSmoother {
    /// A smoother of weight `alpha`, clamped to `[1e-3, 1]` (1 takes each estimate whole).
    pub fn new(alpha: f64) -> Self {
        let alpha = if alpha.is_finite() {
            alpha.clamp(1e-3, 1.0)
        } else {
            1.0
        };
        Self {
            alpha,
            count: 0,
            current: Iso3::identity(),
        }
    }

    /// Takes estimate `estimate` and returns the new smoothed correction.
    pub fn update(&mut self, estimate: &Iso3) -> Iso3 {
        self.count += 1;
        let w = self.alpha.max(1.0 / self.count as f64);
        self.current = blend(&self.current, estimate, w);
        self.current
    }

    /// The smoothed correction (identity before any estimate).
    pub fn current(&self) -> Iso3 {
        self.current
    }

    /// Estimates taken.
    pub fn count(&self) -> u64 {
        self.count
    }
}

/// `a · exp(w · log(a⁻¹ b))` on R³ × SO(3): `w = 0` gives `a`, `w = 1` gives `b`.
pub fn blend(a: &Iso3, b: &Iso3, w: f64) -> Iso3 {
    let translation = a.translation.vector.lerp(&b.translation.vector, w);
    let rotation = a
        .rotation
        .try_slerp(&b.rotation, w, 1e-12)
        .unwrap_or(if w < 0.5 { a.rotation } else { b.rotation });
    Iso3::from_parts(translation.into(), rotation)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn close(a: &Iso3, b: &Iso3) -> bool {
        let d = a.inverse() * b;
        d.translation.vector.norm() < 1e-12 && d.rotation.angle() < 1e-9
    }

    fn pose(x_m: f64, yaw_deg: f64) -> Iso3 {
        Iso3::from_parts(
            Translation3::new(x_m, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_deg.to_radians()),
        )
    }

    #[test]
    fn the_first_estimates_are_averaged_then_an_outlier_moves_it_by_alpha() {
        let mut s = CorrectionSmoother::new(0.25);
        assert_eq!(s.current(), Iso3::identity());
        assert!(close(&s.update(&pose(0.04, 0.4)), &pose(0.04, 0.4)));
        let mean = s.update(&pose(0.02, 0.2));
        assert!((mean.translation.x - 0.03).abs() < 1e-12);
        assert!((mean.rotation.angle().to_degrees() - 0.3).abs() < 1e-9);
        for _ in 0..6 {
            s.update(&pose(0.03, 0.3));
        }
        // An estimate 10 cm off now moves the correction by a quarter of that.
        let after = s.update(&pose(0.13, 0.3));
        assert!((after.translation.x - 0.055).abs() < 1e-9, "{after:?}");
        assert_eq!(s.count(), 9);
    }

    #[test]
    fn a_slow_drift_is_followed_with_a_lag_of_about_one_over_alpha_steps() {
        let mut s = CorrectionSmoother::new(0.5);
        let mut last = Iso3::identity();
        for k in 0..40 {
            last = s.update(&pose(0.001 * f64::from(k), 0.0));
        }
        // Exponential average of a ramp lags by (1 − α)/α steps = 1 mm.
        assert!((last.translation.x - 0.038).abs() < 1e-6, "{last:?}");
    }

    #[test]
    fn blend_ends_at_its_endpoints_and_bad_alpha_takes_estimates_whole() {
        let (a, b) = (pose(1.0, 10.0), pose(2.0, 20.0));
        assert!(close(&blend(&a, &b, 0.0), &a));
        assert!((blend(&a, &b, 1.0).translation.x - 2.0).abs() < 1e-12);
        let mut s = CorrectionSmoother::new(f64::NAN);
        s.update(&a);
        assert!(close(&s.update(&b), &b));
    }
}
