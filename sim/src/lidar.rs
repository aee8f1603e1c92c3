//! LiDAR models: Livox Horizon/HAP-class (a non-repetitive pattern in a rectangular field of view),
//! Mid-360-class (spinning, 360° × 59°) and the arm-mounted 2D profilometer of \[Niskanen\] (a fixed fan of
//! beams).

use crate::scene::{Part, Scene, SceneView};
use crate::trig;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use sitetwin_core::{Iso3, PointCloud};

/// Frame id of the simulated cab LiDAR.
pub const LIDAR_FRAME_ID: &str = "cab_lidar";

/// How a sensor sweeps its field of view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScanPattern {
    /// Non-repetitive Lissajous curve (Livox Horizon, HAP, Avia).
    #[default]
    Lissajous,
    /// Continuous 360° rotation with a fast vertical oscillation (Livox Mid-360).
    Spinning,
    /// A fixed fan of `beams` directions in the sensor's x–y plane, repeated every frame (2D profilometer).
    Line,
}

/// Sensor model. Defaults are a Livox Horizon: 81.7° × 25.1°, 240 000 points/s, 10 Hz, σ = 2 cm.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LidarModel {
    /// Scan pattern.
    pub pattern: ScanPattern,
    /// Points per second.
    pub points_per_s: f64,
    /// Frames per second.
    pub frame_hz: f64,
    /// Centre of the vertical field of view above the sensor's x–y plane, degrees.
    pub v_center_deg: f64,
    /// Beams of a [`ScanPattern::Line`] sensor.
    pub beams: u32,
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
        Self::horizon()
    }
}

impl LidarModel {
    /// Livox Horizon-class: 81.7° × 25.1°, 240 000 points/s at 10 Hz, σ 2 cm, 90 m.
    pub fn horizon() -> Self {
        Self {
            pattern: ScanPattern::Lissajous,
            points_per_s: 240_000.0,
            frame_hz: 10.0,
            v_center_deg: 0.0,
            beams: 0,
            h_fov_deg: 81.7,
            v_fov_deg: 25.1,
            range_noise_m: 0.02,
            min_range_m: 0.5,
            max_range_m: 90.0,
            dropout: 0.001,
        }
    }

    /// Livox HAP-class: 120° × 25°, 452 000 points/s at 10 Hz, σ 2 cm, 150 m.
    pub fn hap() -> Self {
        Self {
            points_per_s: 452_000.0,
            h_fov_deg: 120.0,
            v_fov_deg: 25.0,
            max_range_m: 150.0,
            ..Self::horizon()
        }
    }

    /// Livox Mid-360-class: 360° × 59° (−7° to +52°), 200 000 points/s at 10 Hz, σ 2 cm, 70 m.
    pub fn mid360() -> Self {
        Self {
            pattern: ScanPattern::Spinning,
            points_per_s: 200_000.0,
            h_fov_deg: 360.0,
            v_fov_deg: 59.0,
            v_center_deg: 22.5,
            max_range_m: 70.0,
            min_range_m: 0.1,
            ..Self::horizon()
        }
    }

    /// The arm-mounted 2D profilometer of \[Niskanen\]: 256 beams over ±20°, 25 frames/s, 1–8 m, ±10 mm
    /// (σ 5 mm).
    pub fn profilometer() -> Self {
        Self {
            pattern: ScanPattern::Line,
            points_per_s: 256.0 * 25.0,
            frame_hz: 25.0,
            beams: 256,
            h_fov_deg: 40.0,
            v_fov_deg: 0.0,
            range_noise_m: 0.005,
            min_range_m: 1.0,
            max_range_m: 8.0,
            dropout: 0.0,
            ..Self::horizon()
        }
    }

    /// A preset by name: `horizon`, `hap`, `mid360`, `profilometer`.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "horizon" => Some(Self::horizon()),
            "hap" => Some(Self::hap()),
            "mid360" => Some(Self::mid360()),
            "profilometer" => Some(Self::profilometer()),
            _ => None,
        }
    }

    /// Rays in one frame.
    pub fn points_per_frame(&self) -> usize {
        match self.pattern {
            ScanPattern::Line => self.beams as usize,
            _ => (self.points_per_s / self.frame_hz.max(1e-9)).round() as usize,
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
        direction_of(self.ray_angles(n))
    }

    /// Azimuth (from +x towards +y) and elevation of the `n`-th ray in the sensor frame, rad.
    pub fn ray_angles(&self, n: u64) -> (f64, f64) {
        let (h, v_half, v0) = (
            self.h_fov_deg.to_radians(),
            0.5 * self.v_fov_deg.to_radians(),
            self.v_center_deg.to_radians(),
        );
        let (az, el) = match self.pattern {
            ScanPattern::Lissajous => (
                0.5 * h * trig::sin_cos(SCAN_RATE_RAD[0] * n as f64).0,
                v0 + v_half * trig::sin_cos(SCAN_RATE_RAD[1] * n as f64 + 0.5).0,
            ),
            ScanPattern::Spinning => {
                // One revolution per frame; the vertical phase is incommensurate, so revolutions differ.
                let per_rev = self.points_per_frame().max(1) as f64;
                let turn = (n as f64 / per_rev).fract();
                (
                    std::f64::consts::TAU * turn - std::f64::consts::PI,
                    v0 + v_half * (0.0317 * n as f64).sin(),
                )
            }
            ScanPattern::Line => {
                let beams = self.beams.max(1);
                let k = (n % u64::from(beams)) as f64;
                let step = if beams > 1 {
                    h / f64::from(beams - 1)
                } else {
                    0.0
                };
                (-0.5 * h + k * step, v0)
            }
        };
        (az, el)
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
        self.scan_timed(scene, site_from_sensor, first_ray, count, rng)
            .cloud
    }

    /// [`LidarModel::scan`] with each point's capture time after the frame's first ray, s (ray `k` fires at
    /// `k / points_per_s`, or `k / (beams · frame_hz)` for a line scanner).
    pub fn scan_timed<R: Rng>(
        &self,
        scene: &Scene,
        site_from_sensor: &Iso3,
        first_ray: u64,
        count: usize,
        rng: &mut R,
    ) -> TimedScan {
        let view = SceneView::new(scene, site_from_sensor);
        let noise = Normal::new(0.0, self.range_noise_m.max(0.0)).ok();
        let ray_period_s = 1.0 / (self.points_per_frame().max(1) as f64 * self.frame_hz.max(1e-9));
        let mut xyz = Vec::with_capacity(count);
        let mut intensity = Vec::with_capacity(count);
        let mut time_offset_s = Vec::with_capacity(count);
        let mut parts = Vec::with_capacity(count);
        for k in 0..count as u64 {
            let (az, el) = self.ray_angles(first_ray + k);
            let dir = direction_of((az, el));
            let Some(hit) = view.cast(az, el, dir, self.max_range_m) else {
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
            time_offset_s.push((k as f64 * ray_period_s) as f32);
            parts.push(hit.part);
        }
        TimedScan {
            cloud: PointCloud {
                xyz,
                intensity: Some(intensity),
            },
            time_offset_s,
            parts,
        }
    }
}

/// Unit direction of azimuth `az` (from +x towards +y) and elevation `el`, rad.
pub fn direction_of((az, el): (f64, f64)) -> [f64; 3] {
    let ((sa, ca), (se, ce)) = (trig::sin_cos(az), trig::sin_cos(el));
    [ce * ca, ce * sa, se]
}

/// A scanned frame with per-point capture times.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedScan {
    /// Returns in the sensor frame.
    pub cloud: PointCloud,
    /// Capture time of each point after the frame's first ray, s.
    pub time_offset_s: Vec<f32>,
    /// What each point lies on (ground truth for self-filter tests).
    pub parts: Vec<Part>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_stay_inside_every_presets_field_of_view() {
        for name in ["horizon", "hap", "mid360", "profilometer"] {
            let lidar = LidarModel::preset(name).unwrap_or_default();
            let (mut az_lo, mut az_hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for n in 0..50_000 {
                let d = lidar.ray_direction(n);
                let az = d[1].atan2(d[0]).to_degrees();
                let el = d[2].asin().to_degrees();
                assert!(az.abs() <= lidar.h_fov_deg / 2.0 + 1e-6, "{name}: az {az}");
                assert!(
                    (el - lidar.v_center_deg).abs() <= lidar.v_fov_deg / 2.0 + 1e-6,
                    "{name}: el {el}"
                );
                assert!((d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - 1.0).abs() < 1e-12);
                (az_lo, az_hi) = (az_lo.min(az), az_hi.max(az));
            }
            assert!(
                az_hi - az_lo > 0.95 * lidar.h_fov_deg,
                "{name} sweeps its field: {az_lo}..{az_hi}"
            );
        }
    }

    #[test]
    fn presets_have_the_documented_rates() {
        assert_eq!(LidarModel::horizon().points_per_frame(), 24_000);
        assert_eq!(LidarModel::hap().points_per_frame(), 45_200);
        assert_eq!(LidarModel::mid360().points_per_frame(), 20_000);
        let profile = LidarModel::profilometer();
        assert_eq!((profile.points_per_frame(), profile.frame_hz), (256, 25.0));
        // The fan repeats: ray k and ray k + 256 point the same way.
        assert_eq!(profile.ray_direction(3), profile.ray_direction(3 + 256));
        assert_eq!(LidarModel::preset("velodyne"), None);
    }
}
