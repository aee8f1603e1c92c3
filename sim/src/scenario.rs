//! The foundation scenario: one excavator with a cab LiDAR driving a slow loop over random terrain.

use crate::gnss::{GnssFix, GnssModel, DEFAULT_SITE_ORIGIN};
use crate::imu::{ImuBias, ImuModel, ImuSample};
use crate::lidar::LidarModel;
use crate::machine::ExcavatorModel;
use crate::scene::{Scene, SphereConfig};
use crate::terrain::{Terrain, TerrainConfig};
use nalgebra::{Translation3, UnitQuaternion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sitetwin_core::{Iso3, PointCloud};

/// Simulated time zero: 2026-01-01T00:00:00Z, ns since the Unix epoch.
pub const SIM_EPOCH_NS: i64 = 1_767_225_600_000_000_000;

/// Joint names of an excavator, as OPERA's ZX200 publishes them.
pub const JOINT_NAMES: [&str; 4] = ["swing", "boom", "arm", "bucket"];

/// What to simulate. Defaults: 60 s, 10 Hz frames of 24 000 rays (a Horizon's 240 000 points/s).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScenarioConfig {
    /// Seed of every random draw.
    pub seed: u64,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// LiDAR frame rate, Hz.
    pub frame_hz: f64,
    /// Rays per LiDAR frame.
    pub points_per_frame: usize,
    /// Radius of the excavator's loop, m.
    pub loop_radius_m: f64,
    /// Travel speed along the loop, m/s.
    pub speed_m_s: f64,
    /// Terrain relief.
    pub terrain: TerrainConfig,
    /// Cab LiDAR model.
    pub lidar: LidarModel,
    /// The excavator's kinematic chain.
    pub machine: ExcavatorModel,
    /// Calibration spheres on poles (none by default).
    pub spheres: Vec<SphereConfig>,
    /// Total-station survey noise of the spheres' centres (1σ per axis), m.
    pub survey_noise_m: f64,
    /// Where the site frame's ENU origin is on WGS84 (documented for NavSatFix conversion).
    pub site_origin: sitetwin_core::geodesy::Geodetic,
    /// The machine's GNSS receiver.
    pub gnss: GnssModel,
    /// The machine's IMU (in the machine frame).
    pub imu: ImuModel,
    /// Joint-angle sensor noise (1σ per reading), rad.
    pub joint_noise_rad: f64,
    /// How far the LiDAR's nominal extrinsic (what the machine's config says) is from the truth:
    /// translation error, m.
    pub extrinsic_error_m: f64,
    /// Rotation error of the nominal extrinsic, degrees.
    pub extrinsic_error_deg: f64,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        Self {
            seed: 42,
            duration_s: 60.0,
            frame_hz: 10.0,
            points_per_frame: 24_000,
            loop_radius_m: 10.0,
            speed_m_s: 0.5,
            terrain: TerrainConfig::default(),
            lidar: LidarModel::default(),
            machine: ExcavatorModel::default(),
            spheres: Vec::new(),
            survey_noise_m: 0.002,
            site_origin: DEFAULT_SITE_ORIGIN,
            gnss: GnssModel::default(),
            imu: ImuModel::default(),
            joint_noise_rad: 0.001,
            extrinsic_error_m: 0.0,
            extrinsic_error_deg: 0.0,
        }
    }
}

/// A rigid error of exactly `extrinsic_error_m` and `extrinsic_error_deg`, in directions drawn from the seed.
fn extrinsic_error(config: &ScenarioConfig) -> Iso3 {
    use rand::Rng;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0xe7);
    let mut unit = || {
        let v = nalgebra::Vector3::new(
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
        );
        v.try_normalize(1e-9).unwrap_or(nalgebra::Vector3::x())
    };
    let (t, axis) = (unit() * config.extrinsic_error_m, unit());
    let rotation = UnitQuaternion::from_scaled_axis(axis * config.extrinsic_error_deg.to_radians());
    Iso3::from_parts(Translation3::from(t), rotation)
}

/// A scenario setting the simulator cannot honour.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A value is outside its documented range.
    #[error("sim.{field} = {value} is outside {range}")]
    OutOfRange {
        /// Setting.
        field: String,
        /// Given value.
        value: f64,
        /// Allowed range.
        range: &'static str,
    },
}

impl ScenarioConfig {
    /// Checks ranges: sphere radii 0.15–0.5 m, positive rates, durations and resolutions.
    pub fn validate(&self) -> Result<(), SimError> {
        let check = |field: String, value: f64, ok: bool, range| {
            if ok {
                Ok(())
            } else {
                Err(SimError::OutOfRange {
                    field,
                    value,
                    range,
                })
            }
        };
        check(
            "duration_s".into(),
            self.duration_s,
            self.duration_s >= 0.0,
            "[0, ∞)",
        )?;
        check(
            "frame_hz".into(),
            self.frame_hz,
            self.frame_hz > 0.0,
            "(0, ∞)",
        )?;
        check(
            "terrain.resolution_m".into(),
            self.terrain.resolution_m,
            self.terrain.resolution_m >= 0.01,
            "[0.01, ∞)",
        )?;
        for s in &self.spheres {
            check(
                format!("spheres[{}].radius_m", s.id),
                s.radius_m,
                (0.15..=0.5).contains(&s.radius_m),
                "[0.15, 0.5]",
            )?;
        }
        Ok(())
    }
}

/// One simulated LiDAR frame with the machine state at its capture time (all ground truth).
#[derive(Debug, Clone)]
pub struct SimFrame {
    /// Frame index from 0.
    pub index: u64,
    /// Capture time, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// True machine pose.
    pub site_from_machine: Iso3,
    /// True LiDAR extrinsic.
    pub machine_from_sensor: Iso3,
    /// True joint angles in [`JOINT_NAMES`] order, rad.
    pub joints_rad: [f64; 4],
    /// Joint angles as the sensors read them (truth plus noise), rad.
    pub joints_measured_rad: [f64; 4],
    /// The LiDAR extrinsic the machine's configuration states (truth plus the configured error).
    pub machine_from_sensor_nominal: Iso3,
    /// Returns in the sensor frame.
    pub cloud: PointCloud,
    /// The GNSS fix of the antenna at the frame's time, when one is due (every `1 / gnss.rate_hz`).
    pub gnss: Option<GnssFix>,
    /// IMU samples since the previous frame (up to and including this frame's time).
    pub imu: Vec<ImuSample>,
}

/// A running simulation; [`Scenario::next_frame`] advances it.
#[derive(Debug, Clone)]
pub struct Scenario {
    config: ScenarioConfig,
    scene: Scene,
    rng: ChaCha8Rng,
    gnss_rng: ChaCha8Rng,
    joint_rng: ChaCha8Rng,
    nominal_from_true: Iso3,
    imu_rng: ChaCha8Rng,
    imu_bias: ImuBias,
    index: u64,
}

impl Scenario {
    /// Starts a simulation.
    pub fn new(config: ScenarioConfig) -> Self {
        let terrain = Terrain::new(&config.terrain, config.seed);
        Self {
            scene: Scene::new(terrain, &config.spheres),
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            gnss_rng: ChaCha8Rng::seed_from_u64(config.seed ^ 0x6e55),
            imu_rng: ChaCha8Rng::seed_from_u64(config.seed ^ 0x1a0),
            joint_rng: ChaCha8Rng::seed_from_u64(config.seed ^ 0x701),
            nominal_from_true: extrinsic_error(&config),
            imu_bias: config
                .imu
                .draw_bias(&mut ChaCha8Rng::seed_from_u64(config.seed ^ 0xb1a5)),
            config,
            index: 0,
        }
    }

    /// The true terrain.
    pub fn terrain(&self) -> &Terrain {
        &self.scene.terrain
    }

    /// The true terrain, for earthwork (cuts and deposits change the ground truth).
    pub fn terrain_mut(&mut self) -> &mut Terrain {
        &mut self.scene.terrain
    }

    /// The true graded cells of `design` on the current true surface (seed 000 §2.3, cell-centre rule of
    /// [`sitetwin_core::grading::graded_cells`]).
    pub fn graded_truth(
        &self,
        design: &sitetwin_core::grading::DesignPlane,
        cell_m: f64,
        tolerance_m: f64,
    ) -> Vec<sitetwin_core::grading::GradedCell> {
        sitetwin_core::grading::graded_cells(design, cell_m, tolerance_m, |x, y| {
            self.scene.terrain.height_at(x, y)
        })
    }

    /// The true scene: terrain and objects.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The spheres' centres as surveyed by total station: truth plus `survey_noise_m`, drawn from the seed
    /// (the same every call).
    pub fn surveyed_spheres(&self) -> Vec<(String, nalgebra::Point3<f64>)> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.config.seed ^ 0x5u64.rotate_left(40));
        self.scene.survey(self.config.survey_noise_m, &mut rng)
    }

    /// The configuration.
    pub fn config(&self) -> &ScenarioConfig {
        &self.config
    }

    /// Number of frames the scenario produces.
    pub fn frame_count(&self) -> u64 {
        (self.config.duration_s * self.config.frame_hz)
            .floor()
            .max(0.0) as u64
    }

    /// The GNSS antenna on the cab roof, machine frame, m.
    pub const MACHINE_FROM_ANTENNA_M: [f64; 3] = [-0.6, 0.5, 3.1];

    /// The LiDAR mount on the cab: 2.8 m up, pitched 15° down.
    pub fn machine_from_sensor() -> Iso3 {
        Iso3::from_parts(
            Translation3::new(1.2, 0.4, 2.8),
            UnitQuaternion::from_euler_angles(0.0, 15f64.to_radians(), 0.0),
        )
    }

    /// True machine pose at `t_s` seconds: on the loop, heading along it, pitched and rolled with the ground.
    pub fn site_from_machine(&self, t_s: f64) -> Iso3 {
        let r = self.config.loop_radius_m;
        let angle = self.config.speed_m_s * t_s / r;
        let (x, y) = (r * angle.cos(), r * angle.sin());
        let yaw = angle + std::f64::consts::FRAC_PI_2;
        let h = |dx: f64, dy: f64| self.scene.terrain.height_at(x + dx, y + dy);
        let (fx, fy) = (yaw.cos(), yaw.sin());
        let pitch = -((h(fx, fy) - h(-fx, -fy)) / 2.0).atan();
        let roll = ((h(-fy, fx) - h(fy, -fx)) / 2.0).atan();
        Iso3::from_parts(
            Translation3::new(x, y, h(0.0, 0.0)),
            UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        )
    }

    /// True joint angles at `t_s` (seed 000 Table 1 convention): a slow dig-and-swing rhythm within the
    /// machine's limits.
    pub fn joints_rad(&self, t_s: f64) -> [f64; 4] {
        self.config.machine.clamp([
            0.6 * (0.15 * t_s).sin(),
            0.2 + 0.35 * (0.4 * t_s).sin(),
            -1.5 + 0.5 * (0.4 * t_s + 1.0).sin(),
            -1.0 + 0.6 * (0.4 * t_s + 2.0).sin(),
        ])
    }

    /// True when a GNSS fix falls in the frame period ending at this frame (fix `k` is due at `k / rate_hz`).
    fn gnss_due(&self) -> bool {
        let rate = self.config.gnss.rate_hz;
        if rate <= 0.0 {
            return false;
        }
        // Count of fixes due by frame i, in frame units with a small tolerance for float rounding.
        let fixes_by = |i: f64| (i * rate / self.config.frame_hz + 1e-9).floor();
        self.index == 0 || fixes_by(self.index as f64) > fixes_by(self.index as f64 - 1.0)
    }

    /// The IMU's true turn-on biases.
    pub fn imu_bias(&self) -> ImuBias {
        self.imu_bias
    }

    /// IMU samples `k` with `k / rate` in the period ending at this frame (just `k = 0` for frame 0).
    fn imu_samples(&mut self) -> Vec<ImuSample> {
        let rate = self.config.imu.rate_hz;
        if rate <= 0.0 {
            return Vec::new();
        }
        let last = |i: f64| (i * rate / self.config.frame_hz + 1e-9).floor() as i64;
        let i = self.index as f64;
        let first = if self.index == 0 {
            0
        } else {
            last(i - 1.0) + 1
        };
        // The trajectory borrows the whole scenario, so the noise generator steps aside meanwhile.
        let mut rng = std::mem::replace(&mut self.imu_rng, ChaCha8Rng::seed_from_u64(0));
        let (model, bias) = (self.config.imu, self.imu_bias);
        let samples = (first..=last(i))
            .map(|k| {
                let t_s = k as f64 / rate;
                let stamp_ns = SIM_EPOCH_NS + (t_s * 1e9).round() as i64;
                model.measure(
                    |t| self.site_from_machine(t),
                    t_s,
                    stamp_ns,
                    &bias,
                    &mut rng,
                )
            })
            .collect();
        self.imu_rng = rng;
        samples
    }

    /// The next frame, or `None` when the scenario is over.
    pub fn next_frame(&mut self) -> Option<SimFrame> {
        if self.index >= self.frame_count() {
            return None;
        }
        let t_s = self.index as f64 / self.config.frame_hz;
        let site_from_machine = self.site_from_machine(t_s);
        let machine_from_sensor = Self::machine_from_sensor();
        let n = self.config.points_per_frame;
        let cloud = self.config.lidar.scan(
            &self.scene,
            &(site_from_machine * machine_from_sensor),
            self.index * n as u64,
            n,
            &mut self.rng,
        );
        let gnss = self.gnss_due().then(|| {
            let antenna = site_from_machine * nalgebra::Point3::from(Self::MACHINE_FROM_ANTENNA_M);
            let stamp_ns = SIM_EPOCH_NS + (t_s * 1e9).round() as i64;
            self.config.gnss.measure(
                &self.config.site_origin,
                &antenna.coords,
                stamp_ns,
                &mut self.gnss_rng,
            )
        });
        let imu = self.imu_samples();
        let joints_rad = self.joints_rad(t_s);
        let noise = rand_distr::Normal::new(0.0, self.config.joint_noise_rad.max(0.0)).ok();
        let mut joints_measured_rad = joints_rad;
        for q in &mut joints_measured_rad {
            *q += noise.map_or(0.0, |n| {
                rand_distr::Distribution::sample(&n, &mut self.joint_rng)
            });
        }
        let frame = SimFrame {
            index: self.index,
            stamp_ns: SIM_EPOCH_NS + (t_s * 1e9).round() as i64,
            site_from_machine,
            machine_from_sensor,
            joints_rad,
            joints_measured_rad,
            machine_from_sensor_nominal: machine_from_sensor * self.nominal_from_true,
            cloud,
            gnss,
            imu,
        };
        self.index += 1;
        Some(frame)
    }
}

impl Iterator for Scenario {
    type Item = SimFrame;

    fn next(&mut self) -> Option<SimFrame> {
        self.next_frame()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> ScenarioConfig {
        ScenarioConfig {
            duration_s: 0.5,
            points_per_frame: 2_000,
            ..Default::default()
        }
    }

    #[test]
    fn same_seed_gives_identical_frames() {
        let a: Vec<_> = Scenario::new(small()).map(|f| f.cloud).collect();
        let b: Vec<_> = Scenario::new(small()).map(|f| f.cloud).collect();
        assert_eq!(a.len(), 5);
        assert_eq!(a, b);
    }

    #[test]
    fn sphere_returns_lie_on_the_true_sphere_and_are_bright() {
        let config = ScenarioConfig {
            spheres: vec![SphereConfig {
                id: "S1".into(),
                x_m: 10.0,
                y_m: 8.0,
                height_m: 1.5,
                radius_m: 0.3,
            }],
            points_per_frame: 24_000,
            ..small()
        };
        assert_eq!(config.validate(), Ok(()));
        let mut sim = Scenario::new(config);
        let truth = sim.scene().spheres[0].clone();
        let frame = sim.next_frame().expect("first frame");
        let site = sitetwin_core::transform_cloud(
            &(frame.site_from_machine * frame.machine_from_sensor),
            &frame.cloud,
        );
        let intensity = frame.cloud.intensity.as_ref().expect("intensity");
        let on_sphere: Vec<(f64, f32)> = site
            .xyz
            .iter()
            .zip(intensity)
            .map(|(p, &i)| {
                (
                    (nalgebra::Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
                        - truth.center_m)
                        .norm(),
                    i,
                )
            })
            .filter(|(d, _)| *d < truth.radius_m + 0.1)
            .collect();
        assert!(
            on_sphere.len() >= 5,
            "the sphere is in view: {} returns",
            on_sphere.len()
        );
        for (d, i) in &on_sphere {
            assert!(
                (d - truth.radius_m).abs() < 0.08,
                "return {d} m from the centre"
            );
            assert!(*i > 100.0, "painted target intensity {i}");
        }
        let surveyed = sim.surveyed_spheres();
        assert_eq!(surveyed, sim.surveyed_spheres(), "survey is deterministic");
        assert!((surveyed[0].1 - truth.center_m).norm() < 0.01);
    }

    #[test]
    fn gnss_fixes_follow_their_rate_and_the_true_antenna() {
        let half_rate = ScenarioConfig {
            gnss: GnssModel {
                rate_hz: 5.0,
                outlier_probability: 0.0,
                ..GnssModel::default()
            },
            ..small()
        };
        let frames: Vec<SimFrame> = Scenario::new(half_rate.clone()).collect();
        let with_fix = frames.iter().filter(|f| f.gnss.is_some()).count();
        assert_eq!(
            (frames.len(), with_fix),
            (5, 3),
            "fixes at 0, 0.2 and 0.4 s"
        );
        for f in frames.iter().filter(|f| f.gnss.is_some()) {
            let fix = f.gnss.expect("checked");
            let antenna =
                f.site_from_machine * nalgebra::Point3::from(Scenario::MACHINE_FROM_ANTENNA_M);
            let measured =
                sitetwin_core::geodesy::site_from_geodetic(&half_rate.site_origin, &fix.position);
            let e = measured - antenna.coords;
            assert!(e.xy().norm() < 0.1 && e.z.abs() < 0.15, "fix error {e:?}");
            assert_eq!(fix.stamp_ns, f.stamp_ns);
        }
    }

    #[test]
    fn imu_samples_cover_every_period_once_and_see_the_yaw_rate() {
        let config = ScenarioConfig {
            duration_s: 1.0,
            points_per_frame: 100,
            ..ScenarioConfig::default()
        };
        let sim = Scenario::new(config.clone());
        let bias = sim.imu_bias();
        let frames: Vec<SimFrame> = sim.collect();
        let samples: Vec<&ImuSample> = frames.iter().flat_map(|f| &f.imu).collect();
        // 0.0 … 0.9 s at 200 Hz: samples 0..=180.
        assert_eq!(samples.len(), 181);
        assert!(samples
            .windows(2)
            .all(|w| w[1].stamp_ns - w[0].stamp_ns == 5_000_000));
        assert!(
            samples
                .windows(2)
                .all(|w| w[0].gyro_rad_s != w[1].gyro_rad_s),
            "fresh noise per sample"
        );
        let yaw_rate = config.speed_m_s / config.loop_radius_m;
        let mean_z: f64 =
            samples.iter().map(|s| s.gyro_rad_s[2]).sum::<f64>() / samples.len() as f64;
        // σ 0.002 / √181 ≈ 1.5e-4, plus the slope's small pitch and roll rates.
        assert!(
            (mean_z - bias.gyro_rad_s.z - yaw_rate).abs() < 2e-3,
            "yaw rate {mean_z} vs {yaw_rate}"
        );
        let mean_az: f64 =
            samples.iter().map(|s| s.accel_m_s2[2]).sum::<f64>() / samples.len() as f64;
        assert!((mean_az - 9.8).abs() < 0.3, "gravity on z: {mean_az}");
    }

    #[test]
    fn the_nominal_extrinsic_is_off_by_exactly_the_configured_error() {
        let config = ScenarioConfig {
            extrinsic_error_m: 0.03,
            extrinsic_error_deg: 0.5,
            ..small()
        };
        let frame = Scenario::new(config).next_frame().expect("a frame");
        let error = frame.machine_from_sensor.inverse() * frame.machine_from_sensor_nominal;
        assert!((error.translation.vector.norm() - 0.03).abs() < 1e-12);
        assert!((error.rotation.angle().to_degrees() - 0.5).abs() < 1e-9);
        let exact = Scenario::new(small()).next_frame().expect("a frame");
        assert_eq!(
            exact.machine_from_sensor_nominal, exact.machine_from_sensor,
            "no error by default"
        );
        let spread: f64 = (0..4)
            .map(|k| (exact.joints_measured_rad[k] - exact.joints_rad[k]).abs())
            .fold(0.0, f64::max);
        assert!(spread > 0.0 && spread < 0.006, "joint noise {spread}");
    }

    #[test]
    fn graded_truth_follows_earthwork_on_the_true_terrain() {
        use sitetwin_core::grading::{graded_area_m2, DesignPlane};
        let flat = TerrainConfig {
            waves: 0,
            extent_m: 40.0,
            resolution_m: 0.05,
            ..TerrainConfig::default()
        };
        let mut sim = Scenario::new(ScenarioConfig {
            terrain: flat,
            ..small()
        });
        let design = DesignPlane {
            id: "pad".into(),
            x_min_m: 10.0,
            x_max_m: 12.0,
            y_min_m: -2.0,
            y_max_m: 2.0,
            z0_m: -0.5,
            slope_x: 0.0,
            slope_y: 0.0,
        };
        assert_eq!(
            graded_area_m2(&sim.graded_truth(&design, 0.1, 0.1), 0.1),
            0.0
        );
        // Dig a 0.8 m-radius disc to design level in the middle of the pad.
        let removed = sim.terrain_mut().cut(11.0, 0.0, 0.8, -0.5);
        assert!(
            (removed - std::f64::consts::PI * 0.64 * 0.5).abs() < 0.05,
            "removed {removed} m³"
        );
        let area = graded_area_m2(&sim.graded_truth(&design, 0.1, 0.1), 0.1);
        // Cells whose centres lie inside the cut disc (bilinear edges soften it by under a grid cell).
        let disc = std::f64::consts::PI * 0.64;
        assert!(
            (area - disc).abs() < 0.25,
            "graded {area} m² vs disc {disc} m²"
        );
    }

    #[test]
    fn out_of_range_settings_are_rejected() {
        let config = ScenarioConfig {
            spheres: vec![SphereConfig {
                id: "big".into(),
                x_m: 0.0,
                y_m: 0.0,
                height_m: 1.0,
                radius_m: 0.8,
            }],
            ..ScenarioConfig::default()
        };
        assert!(matches!(
            config.validate(),
            Err(SimError::OutOfRange {
                range: "[0.15, 0.5]",
                ..
            })
        ));
    }

    #[test]
    fn returns_lie_on_the_true_terrain_within_noise() {
        let mut sim = Scenario::new(small());
        let frame = sim.next_frame().expect("first frame");
        assert!(
            frame.cloud.len() > 1_800,
            "most rays hit: {}",
            frame.cloud.len()
        );
        let site_from_sensor = frame.site_from_machine * frame.machine_from_sensor;
        let site = sitetwin_core::transform_cloud(&site_from_sensor, &frame.cloud);
        let worst = site
            .xyz
            .iter()
            .map(|p| {
                (f64::from(p[2]) - sim.terrain().height_at(f64::from(p[0]), f64::from(p[1]))).abs()
            })
            .fold(0.0, f64::max);
        // σ = 2 cm along steeply inclined rays: 6σ in range is < 12 cm in height.
        assert!(worst < 0.12, "worst height error {worst} m");
    }
}
