//! What a scenario simulates: the settings, their validation, and the extrinsic error they imply.

use crate::gnss::{GnssModel, DEFAULT_SITE_ORIGIN};
use crate::imu::ImuModel;
use crate::lidar::LidarModel;
use crate::scene::SphereConfig;
use crate::terrain::TerrainConfig;
use nalgebra::{Translation3, UnitQuaternion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sitetwin_core::machine::ExcavatorModel;
use sitetwin_core::Iso3;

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
    /// The site frame as a projected grid shifted by an origin (`[site_crs]`); None: ENU at
    /// `site_origin`. The simulated GNSS fixes come from the site frame through it.
    pub site_crs: Option<sitetwin_core::crs::SiteCrs>,
    /// The true `[site_calibration]` of a named site scenario's frame (the loop ignores it).
    pub site_calibration: Option<sitetwin_core::localisation::SiteCalibrationTable>,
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
            site_crs: None,
            site_calibration: None,
            gnss: GnssModel::default(),
            imu: ImuModel::default(),
            joint_noise_rad: 0.001,
            extrinsic_error_m: 0.0,
            extrinsic_error_deg: 0.0,
        }
    }
}

/// A rigid error of exactly `extrinsic_error_m` and `extrinsic_error_deg`, in directions drawn from the seed.
pub(super) fn extrinsic_error(config: &ScenarioConfig) -> Iso3 {
    mount_error(
        config.seed ^ 0xe7,
        config.extrinsic_error_m,
        config.extrinsic_error_deg,
    )
}

/// A rigid error of exactly `error_m` and `error_deg`, in directions drawn from `seed` (the error between a
/// sensor's nominal and true mount).
pub(crate) fn mount_error(seed: u64, error_m: f64, error_deg: f64) -> Iso3 {
    use rand::Rng;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut unit = || {
        let v = nalgebra::Vector3::new(
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
        );
        v.try_normalize(1e-9).unwrap_or(nalgebra::Vector3::x())
    };
    let (t, axis) = (unit() * error_m, unit());
    let rotation = UnitQuaternion::from_scaled_axis(axis * error_deg.to_radians());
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
    /// Settings that contradict each other (a task naming a missing design, a duplicate source id).
    #[error("invalid site: {0}")]
    Invalid(String),
}

impl ScenarioConfig {
    /// The site frame the GNSS fixes are made in (`site_crs`, else ENU at `site_origin`).
    pub fn site_frame(&self) -> Result<sitetwin_core::crs::SiteFrame, SimError> {
        sitetwin_core::crs::SiteFrame::new(self.site_crs.as_ref(), None, self.site_origin)
            .map_err(|e| SimError::Invalid(format!("sim.site_crs: {e}")))
    }

    /// Checks ranges: sphere radii 0.15–0.5 m, positive rates, durations and resolutions.
    pub fn validate(&self) -> Result<(), SimError> {
        self.site_frame()?;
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
