//! The per-cell rules of the Bayesian elevation map, one function each, in the order a point meets them
//! (\[Molaei\] §2.1.1). All are O(1) and branch-light; [`super::cell::update_cell`] composes them.

/// Nanoseconds to seconds, as the `f32` the per-point rules use.
#[inline]
pub fn elapsed_s(from_ns: i64, to_ns: i64) -> f32 {
    (to_ns.saturating_sub(from_ns)) as f32 * 1e-9
}

/// Variance bound: a point is fused only if its measurement variance is at most `max_variance_m2`
/// (\[Molaei\] §2.1.1: "reject a point whose variance exceeds a bound"). NaN variances are rejected.
#[inline]
pub fn within_variance_bound(measurement_variance_m2: f32, max_variance_m2: f32) -> bool {
    measurement_variance_m2 <= max_variance_m2
}

/// Forgetting (\[Molaei\] §2.1.1): terrain modelled as a random walk in height, so a cell's variance grows in
/// proportion to the time since its last update before a new point is fused:
/// `σ⁻² ← σ⁻² + q·Δt`, with `q = forget_rate_m2_per_s` and `Δt = t − t_last ≥ 0` in seconds.
#[inline]
pub fn forget_variance(variance_m2: f32, forget_rate_m2_per_s: f32, elapsed_s: f32) -> f32 {
    variance_m2 + forget_rate_m2_per_s * elapsed_s.max(0.0)
}

/// Out-of-order rule (\[Molaei\] §2.1.1, multi-source time handling): a point captured `age_s` before the
/// cell's last update describes the surface as it was then; under the same random walk as
/// [`forget_variance`] the surface may since have moved by `q·age`, so the point is fused with the
/// inflated variance `σ_m² + q·age` and never moves the cell's last-update time.
#[inline]
pub fn stale_measurement_variance(
    measurement_variance_m2: f32,
    forget_rate_m2_per_s: f32,
    age_s: f32,
) -> f32 {
    forget_variance(measurement_variance_m2, forget_rate_m2_per_s, age_s)
}

/// Squared Mahalanobis distance of a measurement from a cell: `d² = (z − h)² / (σ² + σ_m²)`
/// (\[Molaei\] §2.1.1, the gate on the innovation of eqs 4–5).
#[inline]
pub fn mahalanobis_sq(
    z_m: f32,
    height_m: f32,
    variance_m2: f32,
    measurement_variance_m2: f32,
) -> f32 {
    let innovation_m = z_m - height_m;
    innovation_m * innovation_m / (variance_m2 + measurement_variance_m2)
}

/// Mahalanobis gate: the measurement agrees with the cell when `d² ≤ gate_sigma²` ([`mahalanobis_sq`]),
/// evaluated without a division as `(z − h)² ≤ gate_sigma² (σ² + σ_m²)`. A point outside the gate is not
/// fused; it is evidence for a terrain change.
#[inline]
pub fn within_gate(
    z_m: f32,
    height_m: f32,
    variance_m2: f32,
    measurement_variance_m2: f32,
    gate_sigma_sq: f32,
) -> bool {
    let innovation_m = z_m - height_m;
    innovation_m * innovation_m <= gate_sigma_sq * (variance_m2 + measurement_variance_m2)
}

/// Kalman height fusion, \[Molaei\] eqs 4–5 (Fankhauser et al. 2014):
///
/// `h⁺ = (σ_m² h⁻ + σ⁻² z) / (σ⁻² + σ_m²)`  (eq 4), `σ⁺² = σ⁻² σ_m² / (σ⁻² + σ_m²)`  (eq 5).
///
/// Computed in the equivalent gain form `k = σ⁻² / (σ⁻² + σ_m²)`, `h⁺ = h⁻ + k (z − h⁻)`,
/// `σ⁺² = (1 − k) σ⁻²`, which stays exact when one variance is much larger than the other.
/// Returns `(h⁺, σ⁺²)`.
#[inline]
pub fn fuse_height(
    height_m: f32,
    variance_m2: f32,
    z_m: f32,
    measurement_variance_m2: f32,
) -> (f32, f32) {
    let inv_sum = 1.0 / (variance_m2 + measurement_variance_m2);
    let gain = variance_m2 * inv_sum;
    (
        height_m + gain * (z_m - height_m),
        measurement_variance_m2 * gain,
    )
}

/// Terrain change (\[Molaei\] §2.1.1, the gate's "large persistent disagreement"): the disagreeing points
/// gathered since the candidate began are a new surface once there are at least `min_points` of them, they
/// outnumber the agreeing points fused over the same time, and their capture times span at least
/// `persist_ns`. Counting agreement as votes rather than as a veto lets a cut be accepted where mixed returns
/// (a pit edge, the bucket passing over, a grazing ray) keep putting a few points on the old surface.
#[inline]
pub fn change_persisted(
    disagreeing: u16,
    agreeing: u16,
    span_ns: i64,
    min_points: u16,
    persist_ns: i64,
) -> bool {
    disagreeing >= min_points && disagreeing > agreeing && span_ns >= persist_ns
}

/// The agreeing points fused since a candidate began outvote it: the disagreement was an outlier burst.
#[inline]
pub fn agreement_outvotes(agreeing: u16, disagreeing: u16) -> bool {
    agreeing > disagreeing
}

/// Running mean after the `n`-th sample `x` (`n ≥ 1`): `m_n = m_{n−1} + (x − m_{n−1}) / n`. A NaN sample
/// (no intensity) leaves the mean as it was; the first finite sample replaces a NaN mean.
#[inline]
pub fn running_mean(mean: f32, n: u32, x: f32) -> f32 {
    if x.is_nan() {
        mean
    } else if mean.is_nan() || n <= 1 {
        x
    } else {
        mean + (x - mean) / n as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fusion_matches_the_closed_form_of_eqs_4_and_5() {
        let (h, v, z, m) = (1.0f32, 0.04f32, 2.0f32, 0.01f32);
        let (h1, v1) = fuse_height(h, v, z, m);
        assert!((h1 - (m * h + v * z) / (v + m)).abs() < 1e-6, "{h1}");
        assert!((v1 - v * m / (v + m)).abs() < 1e-9, "{v1}");
        // Equal variances: the midpoint, half the variance.
        assert_eq!(fuse_height(0.0, 1.0, 1.0, 1.0), (0.5, 0.5));
    }

    #[test]
    fn fusing_n_equal_measurements_gives_the_mean_and_sigma_squared_over_n() {
        let zs = [0.11f32, 0.09, 0.12, 0.08, 0.10, 0.13, 0.07];
        let var = 0.0004f32;
        let (mut h, mut v) = (zs[0], var);
        for &z in &zs[1..] {
            (h, v) = fuse_height(h, v, z, var);
        }
        let mean = zs.iter().sum::<f32>() / zs.len() as f32;
        assert!((h - mean).abs() < 1e-6, "{h} vs {mean}");
        assert!((v - var / zs.len() as f32).abs() < 1e-9, "{v}");
    }

    #[test]
    fn forgetting_adds_rate_times_elapsed_time_and_never_shrinks() {
        assert!((forget_variance(1e-4, 1e-5, 10.0) - 2e-4).abs() < 1e-10);
        assert_eq!(forget_variance(1e-4, 1e-5, -3.0), 1e-4);
        assert!((elapsed_s(1_000_000_000, 3_500_000_000) - 2.5).abs() < 1e-6);
        assert!((stale_measurement_variance(4e-4, 1e-5, 60.0) - 1e-3).abs() < 1e-9);
    }

    #[test]
    fn variance_bound_rejects_large_and_nan_variances() {
        assert!(within_variance_bound(0.01, 0.01));
        assert!(!within_variance_bound(0.0101, 0.01));
        assert!(!within_variance_bound(f32::NAN, 0.01));
    }

    #[test]
    fn gate_is_the_mahalanobis_distance_in_sigmas() {
        // σ² + σ_m² = 0.0004 + 0.0005 = 0.0009: σ = 3 cm, so a 3σ gate admits 9 cm, not 9.1 cm.
        assert!((mahalanobis_sq(0.09, 0.0, 0.0004, 0.0005) - 9.0).abs() < 1e-4);
        assert!(within_gate(0.0899, 0.0, 0.0004, 0.0005, 9.0));
        assert!(!within_gate(-0.091, 0.0, 0.0004, 0.0005, 9.0));
    }

    #[test]
    fn change_needs_both_enough_points_and_enough_time() {
        assert!(!change_persisted(10, 0, 400_000_000, 3, 500_000_000));
        assert!(!change_persisted(2, 0, 900_000_000, 3, 500_000_000));
        assert!(change_persisted(3, 0, 500_000_000, 3, 500_000_000));
    }

    #[test]
    fn change_needs_more_disagreeing_than_agreeing_points() {
        assert!(change_persisted(6, 5, 500_000_000, 3, 500_000_000));
        assert!(!change_persisted(6, 6, 500_000_000, 3, 500_000_000));
        assert!(!agreement_outvotes(1, 1));
        assert!(agreement_outvotes(2, 1));
    }

    #[test]
    fn running_mean_skips_missing_samples() {
        let mut m = f32::NAN;
        for (n, x) in [(1, f32::NAN), (1, 4.0), (2, 8.0), (3, f32::NAN), (3, 0.0)] {
            m = running_mean(m, n, x);
        }
        assert!((m - 4.0).abs() < 1e-6, "{m}");
    }
}
