//! The foundation scenario: one excavator with a cab LiDAR driving a slow loop over random terrain.

use crate::gnss::GnssFix;
use crate::imu::{ImuBias, ImuSample};
use crate::scene::Scene;
use crate::terrain::Terrain;
use nalgebra::{Translation3, UnitQuaternion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sitetwin_core::{Iso3, PointCloud};

mod config;

use config::extrinsic_error;
pub(crate) use config::mount_error;
pub use config::{ScenarioConfig, SimError};

/// Simulated time zero: 2026-01-01T00:00:00Z, ns since the Unix epoch.
pub const SIM_EPOCH_NS: i64 = 1_767_225_600_000_000_000;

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
    /// True joint angles in [`crate::JOINT_NAMES`] order, rad.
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
    site_frame: sitetwin_core::crs::SiteFrame,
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
            // A site_crs that does not build is refused by `validate`; unvalidated, the fixes fall back
            // to ENU at site_origin.
            site_frame: config
                .site_frame()
                .unwrap_or(sitetwin_core::crs::SiteFrame::Enu(config.site_origin)),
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

    /// The true graded cells of `design` on the current true surface (\[Molaei\] §2.3 with eq 8's ROI mean of
    /// the true terrain, as the site simulator's truth).
    pub fn graded_truth(
        &self,
        design: &sitetwin_core::grading::DesignPlane,
        cell_m: f64,
        tolerance_m: f64,
    ) -> Vec<sitetwin_core::grading::GradedCell> {
        let terrain = &self.scene.terrain;
        sitetwin_core::grading::graded_cells(design, cell_m, tolerance_m, |x, y| {
            sitetwin_core::grading::roi_mean_of(|x, y| terrain.height_at(x, y), x, y, cell_m, 10)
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

    /// True joint angles at `t_s` (\[Molaei\] Table 1 convention): a slow dig-and-swing rhythm within the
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
                &self.site_frame,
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
mod tests;
