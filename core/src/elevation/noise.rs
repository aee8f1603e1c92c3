//! The sensor noise model: the vertical variance of one LiDAR return from its range and incidence
//! (\[Molaei\] §2.1.1, the per-point measurement variance σ_m² of eqs 4–5).

/// Noise of a LiDAR return, as 1σ figures. Defaults fit a Livox Horizon-class sensor (2 cm range precision,
/// < 0.05° angular precision) with a little pose error folded into the angular term.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorNoise {
    /// Range error at zero range, m (default 0.02).
    pub range_sigma_m: f64,
    /// Range error growth per metre of range, m/m (default 0: constant range precision).
    pub range_sigma_per_m: f64,
    /// Pointing error of the ray (beam direction and the sensor's orientation), rad (default 0.001).
    pub angular_sigma_rad: f64,
}

impl Default for SensorNoise {
    fn default() -> Self {
        Self {
            range_sigma_m: 0.02,
            range_sigma_per_m: 0.0,
            angular_sigma_rad: 0.001,
        }
    }
}

/// The noise model in the `f32` form used per point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseParams {
    /// Range error at zero range, m.
    pub range_sigma_m: f32,
    /// Range error per metre of range, m/m.
    pub range_sigma_per_m: f32,
    /// Squared pointing error, rad².
    pub angular_variance_rad2: f32,
}

impl From<&SensorNoise> for NoiseParams {
    fn from(n: &SensorNoise) -> Self {
        Self {
            range_sigma_m: n.range_sigma_m as f32,
            range_sigma_per_m: n.range_sigma_per_m as f32,
            angular_variance_rad2: (n.angular_sigma_rad * n.angular_sigma_rad) as f32,
        }
    }
}

/// Vertical variance of a return at site position `point_m` seen from the sensor origin `origin_m`, m².
///
/// With the ray `d = point − origin`, range `r = |d|` and incidence `α` on level ground (the angle between
/// the ray and the vertical, `cos α = |d_z| / r`), the range error `σ_r = range_sigma_m + range_sigma_per_m·r`
/// acts along the ray and the pointing error `σ_θ` across it (`r·σ_θ`). Their vertical components give
/// (the Jacobian projection of Fankhauser et al. 2014, eq. 1, for a ray sensor):
///
/// `σ_m² = σ_r² cos²α + σ_θ² r² sin²α = σ_r² d_z²/r² + σ_θ² (d_x² + d_y²)`.
///
/// A steep ray (α ≈ 0) inherits the range error; a grazing ray on flat ground (α → 90°) gets `r·σ_θ`, which
/// grows with range: 3 cm at 30 m for 1 mrad, against 2 cm for a steep ray. One division; a square root
/// only when `range_sigma_per_m ≠ 0`. A point at the origin gets `range_sigma_m²`.
#[inline]
pub fn measurement_variance(noise: &NoiseParams, origin_m: [f32; 3], point_m: [f32; 3]) -> f32 {
    let (dx, dy, dz) = (
        point_m[0] - origin_m[0],
        point_m[1] - origin_m[1],
        point_m[2] - origin_m[2],
    );
    let horizontal2 = dx * dx + dy * dy;
    let range2 = horizontal2 + dz * dz;
    if range2 <= 0.0 {
        return noise.range_sigma_m * noise.range_sigma_m;
    }
    let sigma_r = if noise.range_sigma_per_m == 0.0 {
        noise.range_sigma_m
    } else {
        noise.range_sigma_m + noise.range_sigma_per_m * range2.sqrt()
    };
    sigma_r * sigma_r * (dz * dz / range2) + noise.angular_variance_rad2 * horizontal2
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(range_sigma_m: f64, per_m: f64, angular_sigma_rad: f64) -> NoiseParams {
        NoiseParams::from(&SensorNoise {
            range_sigma_m,
            range_sigma_per_m: per_m,
            angular_sigma_rad,
        })
    }

    #[test]
    fn a_vertical_ray_has_the_range_variance() {
        let n = params(0.02, 0.001, 0.01);
        // 10 m straight down: σ_r = 0.02 + 0.01 = 0.03, no horizontal component.
        let v = measurement_variance(&n, [1.0, 2.0, 10.0], [1.0, 2.0, 0.0]);
        assert!((v - 0.03f32 * 0.03).abs() < 1e-9, "{v}");
    }

    #[test]
    fn a_grazing_ray_has_the_angular_variance_times_range_squared() {
        let n = params(0.02, 0.0, 0.001);
        // Horizontal ray of 30 m: cos α = 0, so σ_m = r·σ_θ = 3 cm.
        let v = measurement_variance(&n, [0.0, 0.0, 0.0], [30.0, 0.0, 0.0]);
        assert!((v.sqrt() - 0.03).abs() < 1e-6, "{}", v.sqrt());
    }

    #[test]
    fn variance_grows_as_the_ray_flattens_at_equal_range() {
        // The same 20 m range at incidence 10°, 45°, 80°, 89°: vertical error grows monotonically once the
        // angular term dominates (σ_θ·r = 4 cm > σ_r = 2 cm).
        let n = params(0.02, 0.0, 0.002);
        let at = |alpha_deg: f32| {
            let a = alpha_deg.to_radians();
            measurement_variance(&n, [0.0; 3], [20.0 * a.sin(), 0.0, -20.0 * a.cos()])
        };
        let vs = [at(10.0), at(45.0), at(80.0), at(89.0)];
        assert!(vs.windows(2).all(|w| w[0] < w[1]), "{vs:?}");
        // At 45°: (σ_r² + σ_θ² r²) / 2.
        let expected = (0.02f32 * 0.02 + 0.04 * 0.04) / 2.0;
        assert!((vs[1] - expected).abs() < 1e-7, "{} vs {expected}", vs[1]);
    }

    #[test]
    fn a_point_at_the_sensor_origin_gets_the_base_range_variance() {
        let n = params(0.02, 0.5, 0.001);
        assert_eq!(measurement_variance(&n, [1.0; 3], [1.0; 3]), 0.02f32 * 0.02);
    }
}
