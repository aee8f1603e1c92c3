//! The site's sensors: each LiDAR with its mount (cab, arm, mast), schedule, noise generator and the error
//! of its nominal extrinsic.

use super::config::{ExcavatorConfig, MastConfig, SiteConfig};
use crate::lidar::LidarModel;
use crate::scenario::mount_error;
use crate::terrain::Terrain;
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use sitetwin_core::Iso3;

/// What a sensor is fixed to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mount {
    /// The cab of excavator `machine` (index into the config's list).
    Cab {
        /// Excavator index.
        machine: usize,
    },
    /// The arm of excavator `machine`: the extrinsic moves with the boom and arm.
    Arm {
        /// Excavator index.
        machine: usize,
    },
    /// Mast `mast`.
    Mast {
        /// Mast index.
        mast: usize,
    },
}

/// A sensor and its static facts.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorInfo {
    /// Source name: the machine or mast id, `<machine>-arm` for a profilometer.
    pub source: String,
    /// Frame id of its points (`<source>/lidar`).
    pub frame_id: String,
    /// Frame id of what it is mounted on (`<machine or mast>/base_link`).
    pub parent_frame_id: String,
    /// Mount.
    pub mount: Mount,
    /// Sensor model.
    pub lidar: LidarModel,
    /// Seconds between scans (0 = continuous).
    pub scan_every_s: f64,
    /// Frames per periodic scan.
    pub frames_per_scan: u32,
    /// True mount (for a cab or mast: `machine_from_sensor`; for an arm: `arm_from_sensor`).
    pub mount_from_sensor: Iso3,
    /// Nominal mount: what the machine's configuration states.
    pub mount_from_sensor_nominal: Iso3,
}

impl SensorInfo {
    /// Frames captured before `duration_s`.
    pub fn frame_count(&self, duration_s: f64) -> u64 {
        if self.scan_every_s > 0.0 {
            let per = u64::from(self.frames_per_scan.max(1));
            let scans = (duration_s / self.scan_every_s).ceil().max(0.0) as u64 + 1;
            (0..scans * per)
                .take_while(|&k| self.frame_time_s(k) < duration_s)
                .count() as u64
        } else {
            (duration_s * self.lidar.frame_hz - 1e-9).ceil().max(0.0) as u64
        }
    }

    /// Capture time of frame `k`, s.
    pub fn frame_time_s(&self, k: u64) -> f64 {
        let period = 1.0 / self.lidar.frame_hz;
        if self.scan_every_s > 0.0 {
            let per = u64::from(self.frames_per_scan.max(1));
            (k / per) as f64 * self.scan_every_s + (k % per) as f64 * period
        } else {
            k as f64 * period
        }
    }
}

/// The cab LiDAR mount: where [`crate::Scenario`] puts it (2.8 m up, 1.2 m forward), pitched
/// `pitch_down_deg` down.
pub fn cab_mount(pitch_down_deg: f64) -> Iso3 {
    let nominal = crate::Scenario::machine_from_sensor();
    Iso3::from_parts(
        nominal.translation,
        UnitQuaternion::from_euler_angles(0.0, pitch_down_deg.to_radians(), 0.0),
    )
}

/// The profilometer on the arm: 0.9 m down the arm from the boom joint, on its outer side, looking down
/// the arm tilted away from the machine, its fan across the arm (the boom's motion sweeps it).
pub fn arm_mount() -> Iso3 {
    let look = Vector3::new(1.0, 0.25, 0.0).normalize();
    let across = Vector3::z();
    let up = look.cross(&across);
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[look, across, up]));
    Iso3::from_parts(
        Translation3::new(0.9, 0.35, 0.0),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

/// A stable 64-bit hash of a name, for per-sensor seeds.
pub fn name_seed(seed: u64, name: &str) -> u64 {
    name.bytes().fold(seed ^ 0x5e_a5e5, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The mast's true sensor pose in the site frame: on its pole, turned by `yaw_deg`, tilted down.
pub fn site_from_mast(mast: &MastConfig, terrain: &Terrain) -> Iso3 {
    let [x, y] = mast.position_m;
    Iso3::from_parts(
        Translation3::new(x, y, terrain.height_at(x, y)),
        UnitQuaternion::from_euler_angles(0.0, 0.0, mast.yaw_deg.to_radians()),
    )
}

/// The mast's sensor on its base: up the pole, tilted down.
pub fn mast_mount(mast: &MastConfig) -> Iso3 {
    Iso3::from_parts(
        Translation3::new(0.0, 0.0, mast.height_m),
        UnitQuaternion::from_euler_angles(0.0, mast.pitch_down_deg.to_radians(), 0.0),
    )
}

fn excavator_sensors(k: usize, e: &ExcavatorConfig, seed: u64) -> Vec<SensorInfo> {
    let mut out = Vec::new();
    if let Some(lidar) = e.cab_lidar {
        let truth = cab_mount(e.cab_pitch_down_deg);
        let error = mount_error(
            name_seed(seed, &e.id),
            e.extrinsic_error_m,
            e.extrinsic_error_deg,
        );
        out.push(SensorInfo {
            source: e.id.clone(),
            frame_id: format!("{}/lidar", e.id),
            parent_frame_id: format!("{}/base_link", e.id),
            mount: Mount::Cab { machine: k },
            lidar,
            scan_every_s: 0.0,
            frames_per_scan: 1,
            mount_from_sensor: truth,
            mount_from_sensor_nominal: truth * error,
        });
    }
    if let Some(lidar) = e.profilometer {
        let source = format!("{}-arm", e.id);
        out.push(SensorInfo {
            frame_id: format!("{source}/lidar"),
            parent_frame_id: format!("{}/arm_link", e.id),
            source,
            mount: Mount::Arm { machine: k },
            lidar,
            scan_every_s: 0.0,
            frames_per_scan: 1,
            mount_from_sensor: arm_mount(),
            mount_from_sensor_nominal: arm_mount(),
        });
    }
    out
}

/// Every sensor of a site, in a fixed order: per excavator its cab LiDAR then profilometer, then masts.
pub fn sensors(config: &SiteConfig) -> Vec<SensorInfo> {
    let mut out: Vec<SensorInfo> = config
        .excavators
        .iter()
        .enumerate()
        .flat_map(|(k, e)| excavator_sensors(k, e, config.seed))
        .collect();
    for (k, m) in config.masts.iter().enumerate() {
        let truth = mast_mount(m);
        let error = mount_error(
            name_seed(config.seed, &m.id),
            m.extrinsic_error_m,
            m.extrinsic_error_deg,
        );
        out.push(SensorInfo {
            source: m.id.clone(),
            frame_id: format!("{}/lidar", m.id),
            parent_frame_id: format!("{}/base_link", m.id),
            mount: Mount::Mast { mast: k },
            lidar: m.lidar,
            scan_every_s: m.scan_every_s,
            frames_per_scan: m.frames_per_scan,
            mount_from_sensor: truth,
            mount_from_sensor_nominal: truth * error,
        });
    }
    out
}
