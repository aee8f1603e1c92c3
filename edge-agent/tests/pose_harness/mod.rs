//! Shared by the pose and de-skew tests: running a [`PoseEstimator`] over a simulated machine and measuring
//! its error against the simulator's ground truth.

#![allow(dead_code)]

use sitetwin_core::Iso3;
use sitetwin_edge_agent::{PoseConfig, PoseEstimator};
use sitetwin_sim::site::{preset, SiteConfig, SiteSim};
use sitetwin_sim::{GnssFix, ImuSample, LidarModel, Scenario, ScenarioConfig, SIM_EPOCH_NS};

/// Pose errors accumulated over frames.
#[derive(Debug, Default, Clone)]
pub struct Errors {
    pub frames: usize,
    pub sum_sq_m2: f64,
    pub max_m: f64,
    pub max_horizontal_m: f64,
    pub max_tilt_deg: f64,
    pub max_yaw_deg: f64,
}

impl Errors {
    pub fn add(&mut self, estimate: &Iso3, truth: &Iso3) {
        let d = estimate.translation.vector - truth.translation.vector;
        self.frames += 1;
        self.sum_sq_m2 += d.norm_squared();
        self.max_m = self.max_m.max(d.norm());
        self.max_horizontal_m = self.max_horizontal_m.max(d.xy().norm());
        // Rotation error split in the site frame: about z (yaw) and about the horizontal axes (tilt).
        let err = (estimate.rotation * truth.rotation.inverse()).scaled_axis();
        self.max_yaw_deg = self.max_yaw_deg.max(err.z.abs().to_degrees());
        self.max_tilt_deg = self.max_tilt_deg.max(err.xy().norm().to_degrees());
    }

    pub fn rms_m(&self) -> f64 {
        (self.sum_sq_m2 / self.frames.max(1) as f64).sqrt()
    }
}

impl std::fmt::Display for Errors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} frames: position rms {:.1} cm, max {:.1} cm (horizontal {:.1}); tilt ≤ {:.2}°, yaw ≤ {:.2}°",
            self.frames,
            100.0 * self.rms_m(),
            100.0 * self.max_m,
            100.0 * self.max_horizontal_m,
            self.max_tilt_deg,
            self.max_yaw_deg
        )
    }
}

/// The loop scenario with almost no rays (only the machine's streams matter here).
pub fn loop_scenario(seed: u64, duration_s: f64, speed_m_s: f64) -> Scenario {
    Scenario::new(ScenarioConfig {
        seed,
        duration_s,
        speed_m_s,
        points_per_frame: 10,
        ..ScenarioConfig::default()
    })
}

/// The grading site's excavator (drives 6 m in 15 s, then stands and digs), with a 100-ray cab LiDAR.
/// The grading site with a single-antenna receiver (no heading), the hard case for yaw.
pub fn grading_config(seed: u64, duration_s: f64) -> SiteConfig {
    let mut config = preset("grading", seed).expect("preset");
    config.duration_s = duration_s;
    for e in &mut config.excavators {
        e.gnss.heading_sigma_deg = 0.0;
        e.cab_lidar = Some(LidarModel {
            points_per_s: 1_000.0,
            ..LidarModel::horizon()
        });
    }
    config
}

/// Seconds since the simulation's start.
pub fn t_s(stamp_ns: i64) -> f64 {
    (stamp_ns - SIM_EPOCH_NS) as f64 * 1e-9
}

/// Runs the estimator over the loop; `keep_fix` can drop fixes (an outage). Errors are taken at each
/// frame's stamp from `settle_s` on, split at `split_s` (before, after).
pub fn run_loop(
    mut sim: Scenario,
    config: PoseConfig,
    keep_fix: impl Fn(&GnssFix) -> bool,
    settle_s: f64,
    split_s: f64,
) -> (PoseEstimator, Errors, Errors) {
    let mut est = PoseEstimator::new(config).expect("valid config");
    let (mut before, mut after) = (Errors::default(), Errors::default());
    while let Some(f) = sim.next_frame() {
        let fixes: Vec<GnssFix> = f.gnss.into_iter().filter(|g| keep_fix(g)).collect();
        est.ingest_sim_streams(&fixes, &f.imu);
        let t = t_s(f.stamp_ns);
        if t < settle_s {
            continue;
        }
        let estimate = est.site_from_machine_at(f.stamp_ns).expect("initialised");
        if t < split_s { &mut before } else { &mut after }.add(&estimate, &f.site_from_machine);
    }
    (est, before, after)
}

/// Runs the estimator over a site's first excavator; `keep_fix` can drop fixes, `extra` add streams per
/// frame (headings).
pub fn run_site(
    config: SiteConfig,
    pose: PoseConfig,
    keep_fix: impl Fn(&GnssFix) -> bool,
    mut extra: impl FnMut(&mut PoseEstimator, &[GnssFix], &[ImuSample], &Iso3),
    settle_s: f64,
    split_s: f64,
) -> (PoseEstimator, Errors, Errors) {
    let id = config.excavators[0].id.clone();
    let mut sim = SiteSim::new(config)
        .expect("valid site")
        .only(&[id.as_str()])
        .expect("sensor");
    let mut est = PoseEstimator::new(pose).expect("valid config");
    let (mut before, mut after) = (Errors::default(), Errors::default());
    while let Some(f) = sim.next_frame() {
        let fixes: Vec<GnssFix> = f.gnss.into_iter().filter(|g| keep_fix(g)).collect();
        extra(&mut est, &fixes, &f.imu, &f.site_from_machine);
        est.ingest_sim_streams(&fixes, &f.imu);
        let t = t_s(f.stamp_ns);
        if t < settle_s {
            continue;
        }
        let estimate = est.site_from_machine_at(f.stamp_ns).expect("initialised");
        if t < split_s { &mut before } else { &mut after }.add(&estimate, &f.site_from_machine);
    }
    (est, before, after)
}
