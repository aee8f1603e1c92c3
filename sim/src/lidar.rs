//! A Livox Horizon-class LiDAR: a non-repetitive scan pattern inside a rectangular field of view.

use crate::scene::Scene;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use sitetwin_core::{Iso3, PointCloud};

/// Frame id of the simulated cab LiDAR.
pub const LIDAR_FRAME_ID: &str = "cab_lidar";

/// Sensor model. Defaults are a Livox Horizon: 81.7° × 25.1°, 240 000 points/s, 10 Hz, σ = 2 cm.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LidarModel {
    /// Horizontal field of view, degrees.
    pub h_fov_deg: f64,
    /// Vertical field of view, degrees.
    pub v_fov_deg: f64,
    /// Range noise (1σ), m.
    pub range_noise_m: f64,
    /// Closest return, m.
    pub min_range_m: f64,
    /// Farthest return, m.
    pub max_range_m: f64,
    /// Probability that a ray gives no return.
    pub dropout: f64,
}

impl Default for LidarModel {
    fn default() -> Self {
        Self {
            h_fov_deg: 81.7,
            v_fov_deg: 25.1,
            range_noise_m: 0.02,
            min_range_m: 0.5,
            max_range_m: 90.0,
            dropout: 0.001,
        }
    }
}

/// Phase advance per ray of the two scan axes, rad. Their ratio is the golden ratio, so the Lissajous
/// curve never closes: like a Livox rosette, the pattern is continuous (neighbouring rays are neighbours in
/// space) and successive frames fill the field of view without repeating.
const SCAN_RATE_RAD: [f64; 2] = [0.010, 0.010 * 1.618_033_988_749_895];

impl LidarModel {
    /// Unit direction in the sensor frame (x forward, y left, z up) of the `n`-th ray since power-on.
    pub fn ray_direction(&self, n: u64) -> [f64; 3] {
        let u = 0.5 * (SCAN_RATE_RAD[0] * n as f64).sin();
        let v = 0.5 * (SCAN_RATE_RAD[1] * n as f64 + 0.5).sin();
        let az = u * self.h_fov_deg.to_radians();
        let el = v * self.v_fov_deg.to_radians();
        [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()]
    }

    /// Scans `count` rays starting at ray index `first_ray`, in the sensor frame. Rays with no return are
    /// dropped, as Livox drivers do. Intensity follows the material hit and fades with range.
    pub fn scan<R: Rng>(
        &self,
        scene: &Scene,
        site_from_sensor: &Iso3,
        first_ray: u64,
        count: usize,
        rng: &mut R,
    ) -> PointCloud {
        let noise = Normal::new(0.0, self.range_noise_m.max(0.0)).ok();
        let mut xyz = Vec::with_capacity(count);
        let mut intensity = Vec::with_capacity(count);
        for k in 0..count as u64 {
            let dir = self.ray_direction(first_ray + k);
            let Some(hit) = scene.raycast_from(site_from_sensor, dir, self.max_range_m) else {
                continue;
            };
            let range = hit.range_m;
            let dropped = rng.random::<f64>() < self.dropout;
            let noisy = range + noise.map_or(0.0, |n| n.sample(rng));
            if dropped || noisy < self.min_range_m {
                continue;
            }
            xyz.push([
                (dir[0] * noisy) as f32,
                (dir[1] * noisy) as f32,
                (dir[2] * noisy) as f32,
            ]);
            let fade = 0.6 + 0.4 * (-range / 60.0).exp();
            intensity.push((hit.material.intensity() * fade + rng.random_range(-4.0..4.0)) as f32);
        }
        PointCloud {
            xyz,
            intensity: Some(intensity),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_stay_inside_the_field_of_view() {
        let lidar = LidarModel::default();
        for n in 0..10_000 {
            let d = lidar.ray_direction(n);
            let az = d[1].atan2(d[0]).to_degrees();
            let el = d[2].asin().to_degrees();
            assert!(
                az.abs() <= lidar.h_fov_deg / 2.0 + 1e-9
                    && el.abs() <= lidar.v_fov_deg / 2.0 + 1e-9
            );
            assert!((d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - 1.0).abs() < 1e-12);
        }
    }
}
