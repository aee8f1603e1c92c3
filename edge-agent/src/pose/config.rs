//! `[pose]`: where the machine pose comes from and how the EKF is tuned.

use sitetwin_core::ekf::ImuNoise;
use sitetwin_core::geodesy::Geodetic;

/// Where `site_from_machine` comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseMode {
    /// The EKF fusing GNSS and IMU (sitetwin_core::ekf); frames are de-skewed with its trajectory. Until it
    /// has initialised (and for sources with neither, like masts) the source's poses are used.
    #[default]
    Ekf,
    /// The source's own poses (PoseStamped/Odometry of a machine that already fuses), interpolated by
    /// SLERP to each capture time; frames are de-skewed with them.
    Source,
    /// The source's pose of each frame used as is, no de-skew (the simulator's ground truth).
    Truth,
}

/// Pose estimation settings. Defaults fit the simulator's machine (its antenna, IMU and GNSS noise) and
/// site origin.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PoseConfig {
    /// `ekf`, `source` or `truth`.
    pub mode: PoseMode,
    /// The site frame's ENU origin on WGS84, through which GNSS fixes (NavSatFix) become site positions.
    pub site_origin: Geodetic,
    /// The site frame as a projected grid shifted by an origin (`[site_crs]` of the site file): fixes are
    /// projected into it instead (`site_origin` then unused).
    pub site_crs: Option<sitetwin_core::crs::SiteCrs>,
    /// A site calibration (`[site_calibration]` of the site file, as `sitetwin calibrate-site` writes
    /// it): fixes are carried onto the site grid by it, then shifted by `site_crs`'s origin if given.
    pub site_calibration: Option<sitetwin_core::localisation::SiteCalibrationTable>,
    /// The GNSS antenna's phase centre in the machine frame, m (the simulator's cab-roof antenna).
    pub machine_from_antenna_m: [f64; 3],
    /// IMU noise densities; the IMU frame is the machine frame.
    pub imu: ImuNoise,
    /// Gate of a GNSS fix: its squared Mahalanobis distance, chi-square with 3 degrees of freedom
    /// (16.27 rejects one good fix in a thousand).
    pub gnss_gate_chi2: f64,
    /// Restart the filter after this many GNSS fixes in a row were rejected (it has diverged).
    pub reinit_after_rejections: u32,
    /// Non-holonomic constraint (a ground machine neither slides sideways nor leaves the ground): 1σ of the
    /// body-frame lateral velocity, m/s; 0 turns the constraint off. Makes yaw observable at speed.
    pub nonholonomic_sigma_m_s: f64,
    /// 1σ of the body-frame vertical velocity in the same constraint, m/s: looser, since on rough ground a
    /// machine's pitch follows its tracks' footprint rather than the path of its origin.
    pub nonholonomic_vertical_sigma_m_s: f64,
    /// Below this estimated speed, m/s, and with a quiet IMU the machine is standing still: zero velocity
    /// and zero rate are fused, which holds the otherwise unobservable yaw by learning the gyro bias.
    pub standstill_speed_m_s: f64,
    /// A still IMU: per-axis gyro standard deviation and mean rate (less the estimated bias) below this
    /// over 0.1 s, rad/s.
    pub standstill_gyro_rad_s: f64,
    /// A still IMU: per-axis accelerometer standard deviation below this over 0.1 s, m/s².
    pub standstill_accel_m_s2: f64,
    /// Without a heading source, yaw is initialised from the course over ground once the antenna has
    /// moved this far horizontally, m (the machine is assumed to drive forwards).
    pub init_baseline_m: f64,
    /// The machine's yaw at start (degrees from east, counter-clockwise), when known from elsewhere (a
    /// parked machine with a single antenna never shows its heading otherwise).
    pub initial_yaw_deg: Option<f64>,
    /// 1σ of `initial_yaw_deg`, degrees.
    pub initial_yaw_sigma_deg: f64,
    /// Fuse the source's poses into the EKF as measurements (a machine's own, less trusted fusion).
    pub fuse_source_pose: bool,
    /// 1σ of a fused source pose's position, m.
    pub source_pose_sigma_m: f64,
    /// 1σ of a fused source pose's rotation, degrees.
    pub source_pose_sigma_deg: f64,
    /// How much trajectory is kept for interpolation and de-skew, s.
    pub track_length_s: f64,
    /// How far past the newest IMU sample a pose may be extrapolated (constant velocity and rate), s:
    /// a frame's points run one frame period past the streams that came with it.
    pub max_extrapolation_s: f64,
    /// De-skew knot spacing, ms (poses are exact at knots, blended between); 0 turns de-skew off.
    pub deskew_knot_ms: f64,
}

impl Default for PoseConfig {
    fn default() -> Self {
        Self {
            mode: PoseMode::Ekf,
            site_origin: sitetwin_sim::DEFAULT_SITE_ORIGIN,
            site_crs: None,
            site_calibration: None,
            machine_from_antenna_m: sitetwin_sim::Scenario::MACHINE_FROM_ANTENNA_M,
            imu: ImuNoise::default(),
            gnss_gate_chi2: 16.27,
            reinit_after_rejections: 20,
            nonholonomic_sigma_m_s: 0.02,
            nonholonomic_vertical_sigma_m_s: 0.05,
            standstill_speed_m_s: 0.02,
            standstill_gyro_rad_s: 0.005,
            standstill_accel_m_s2: 0.06,
            init_baseline_m: 1.0,
            initial_yaw_deg: None,
            initial_yaw_sigma_deg: 5.0,
            fuse_source_pose: false,
            source_pose_sigma_m: 0.05,
            source_pose_sigma_deg: 0.5,
            track_length_s: 10.0,
            max_extrapolation_s: 0.2,
            deskew_knot_ms: 5.0,
        }
    }
}

impl PoseConfig {
    /// Checks ranges; the error names the field.
    pub fn validate(&self) -> Result<(), super::PoseError> {
        let positive = [
            ("gnss_gate_chi2", self.gnss_gate_chi2),
            ("standstill_gyro_rad_s", self.standstill_gyro_rad_s),
            ("standstill_accel_m_s2", self.standstill_accel_m_s2),
            ("init_baseline_m", self.init_baseline_m),
            ("initial_yaw_sigma_deg", self.initial_yaw_sigma_deg),
            ("source_pose_sigma_m", self.source_pose_sigma_m),
            ("source_pose_sigma_deg", self.source_pose_sigma_deg),
            ("track_length_s", self.track_length_s),
            ("imu.gyro_rad_s_sqrt_hz", self.imu.gyro_rad_s_sqrt_hz),
            ("imu.accel_m_s2_sqrt_hz", self.imu.accel_m_s2_sqrt_hz),
        ];
        let non_negative = [
            ("nonholonomic_sigma_m_s", self.nonholonomic_sigma_m_s),
            (
                "nonholonomic_vertical_sigma_m_s",
                self.nonholonomic_vertical_sigma_m_s,
            ),
            ("standstill_speed_m_s", self.standstill_speed_m_s),
            ("max_extrapolation_s", self.max_extrapolation_s),
            ("deskew_knot_ms", self.deskew_knot_ms),
            (
                "imu.gyro_bias_walk_rad_s2_sqrt_hz",
                self.imu.gyro_bias_walk_rad_s2_sqrt_hz,
            ),
            (
                "imu.accel_bias_walk_m_s3_sqrt_hz",
                self.imu.accel_bias_walk_m_s3_sqrt_hz,
            ),
        ];
        let bad = |field: &'static str, value: f64, range: &'static str| super::PoseError::Config {
            field,
            value,
            range,
        };
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(bad(field, value, "(0, ∞)"));
            }
        }
        for (field, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(bad(field, value, "[0, ∞)"));
            }
        }
        if let Some(yaw) = self.initial_yaw_deg.filter(|y| !y.is_finite()) {
            return Err(bad("initial_yaw_deg", yaw, "finite"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::PoseError;

    #[test]
    fn defaults_are_valid_and_bad_values_name_their_field() {
        assert_eq!(PoseConfig::default().validate(), Ok(()));
        let bad = PoseConfig {
            gnss_gate_chi2: -1.0,
            ..PoseConfig::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(PoseError::Config {
                field: "gnss_gate_chi2",
                ..
            })
        ));
        let nan_yaw = PoseConfig {
            initial_yaw_deg: Some(f64::NAN),
            ..PoseConfig::default()
        };
        assert!(nan_yaw.validate().is_err());
    }

    /// The commented `[pose]` block of docs/pose.md is the defaults, and parses strictly.
    #[test]
    fn the_documented_example_is_the_defaults() {
        #[derive(serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Edge {
            pose: PoseConfig,
        }
        let doc = include_str!("../../../docs/pose.md");
        let block = doc
            .split("```toml")
            .nth(1)
            .and_then(|rest| rest.split("```").next())
            .expect("a toml block in docs/pose.md");
        let parsed: Edge = toml::from_str(block).expect("the example parses");
        assert_eq!(parsed.pose, PoseConfig::default());
        let with_yaw: Edge =
            toml::from_str(&block.replace("# initial_yaw_deg", "initial_yaw_deg")).expect("parses");
        assert_eq!(with_yaw.pose.initial_yaw_deg, Some(90.0));
    }
}
