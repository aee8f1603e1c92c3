//! The machine pose at each capture time: an EKF over GNSS and IMU ([`PoseMode::Ekf`]), or the source's own
//! poses ([`PoseMode::Source`], [`PoseMode::Truth`]), and de-skew of frames with per-point times.
//!
//! Feed it every stream in time order per kind ([`PoseEstimator::ingest_gnss`], `ingest_imu`,
//! `ingest_heading`, `ingest_source_pose`), then ask [`PoseEstimator::site_from_machine_at`] or
//! [`PoseEstimator::deskew_frame`]. GNSS fixes become site positions through `core::geodesy` at
//! [`PoseConfig::site_origin`]; a fix is applied when the IMU reaches its time (or, if it comes late, with
//! its residual taken against the trajectory at its time).

use nalgebra::Vector3;
use sitetwin_core::crs::SiteFrame;
use sitetwin_core::deskew::{deskew_to_reference, DeskewError, PoseTrack, TrackError};
use sitetwin_core::ekf::{Ekf, ImuReading, NavState, CHI2_999};
use sitetwin_core::geodesy::Geodetic;
use sitetwin_core::{Iso3, PointCloud};
use std::collections::VecDeque;

mod config;
mod init;
mod run;

pub use config::{PoseConfig, PoseMode};

/// Why a pose or a de-skew is not available.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    /// The filter has not started yet and the source gave no pose.
    #[error("pose not initialised: {reason}")]
    NotInitialised {
        /// What is missing.
        reason: &'static str,
    },
    /// The time is outside the kept trajectory.
    #[error(transparent)]
    Track(#[from] TrackError),
    /// De-skew failed.
    #[error(transparent)]
    Deskew(#[from] DeskewError),
    /// A configuration value is out of range.
    #[error("pose.{field} = {value} is outside {range}")]
    Config {
        /// Field.
        field: &'static str,
        /// Given value.
        value: f64,
        /// Allowed range.
        range: &'static str,
    },
    /// `[pose] site_crs` or `site_calibration` names no usable grid or plane.
    #[error("pose.site_crs / site_calibration: {0}")]
    SiteCrs(#[from] sitetwin_core::crs::CrsError),
}

/// Counters of what the estimator did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PoseMetrics {
    /// IMU samples used.
    pub imu_samples: u64,
    /// GNSS fixes applied.
    pub gnss_accepted: u64,
    /// GNSS fixes rejected by the Mahalanobis gate (outliers).
    pub gnss_rejected: u64,
    /// Headings applied.
    pub headings_accepted: u64,
    /// Standstill (zero velocity and rate) updates applied.
    pub standstill_updates: u64,
    /// Filter restarts after repeated rejections.
    pub reinitialisations: u64,
    /// Inputs dropped: non-finite values, out-of-order or duplicate stamps, fixes older than the track.
    pub dropped_inputs: u64,
}

/// A GNSS fix in the site frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Fix {
    pub stamp_ns: i64,
    pub site_m: Vector3<f64>,
    pub sigma_m: Vector3<f64>,
}

/// A heading of the machine's x axis (dual-antenna GNSS).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Heading {
    pub stamp_ns: i64,
    pub yaw_rad: f64,
    pub sigma_rad: f64,
}

/// A measurement waiting for the IMU to reach its time.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Pending {
    Fix(Fix),
    Heading(Heading),
    Pose(i64, Iso3),
}

impl Pending {
    fn stamp_ns(&self) -> i64 {
        match self {
            Pending::Fix(f) => f.stamp_ns,
            Pending::Heading(h) => h.stamp_ns,
            Pending::Pose(t, _) => *t,
        }
    }
}

/// The running filter and what it needs between samples.
#[derive(Debug, Clone)]
struct Running {
    ekf: Ekf,
    time_ns: i64,
    last_imu: ImuReading,
    samples: u64,
    rejections_in_row: u32,
    still: Vec<ImuReading>,
    /// The last `RECENT` readings, whose mean extrapolates past the newest sample.
    recent: VecDeque<ImuReading>,
    /// The pose integrated by the predictions alone (see [`PoseEstimator::deskew_frame`]).
    motion: Iso3,
}

/// Pose estimation for one machine.
#[derive(Debug, Clone)]
pub struct PoseEstimator {
    config: PoseConfig,
    site_frame: SiteFrame,
    /// Local east-north-up to the site frame at its origin, rad: a heading from east plus this is a
    /// site yaw (a grid's meridian convergence and a calibration's rotation; 0 for ENU).
    site_yaw_from_enu_rad: f64,
    lever_m: Vector3<f64>,
    running: Option<Running>,
    pending: VecDeque<Pending>,
    init_imu: Vec<(i64, ImuReading)>,
    init_fixes: Vec<Fix>,
    init_headings: Vec<Heading>,
    track: PoseTrack,
    motion_track: PoseTrack,
    source_track: PoseTrack,
    metrics: PoseMetrics,
    /// Yaw and 1σ kept from a diverged filter for its restart.
    restart_yaw: Option<(f64, f64)>,
}

/// IMU samples per standstill window and between non-holonomic updates (at 200 Hz: 0.1 s and 0.05 s).
const STILL_WINDOW: usize = 20;
const NHC_EVERY: u64 = 10;
/// IMU samples averaged for extrapolation (0.1 s at 200 Hz: gyro noise 2 mrad/s per sample → 0.45 mrad/s).
const RECENT: usize = 20;
/// Data kept while waiting to initialise, ns.
const INIT_WINDOW_NS: i64 = 30_000_000_000;

impl PoseEstimator {
    /// An estimator after checking `config`.
    pub fn new(config: PoseConfig) -> Result<Self, PoseError> {
        config.validate()?;
        // 200 Hz IMU over the track length, with room.
        let capacity = (config.track_length_s * 250.0).ceil() as usize;
        let site_frame = SiteFrame::new(
            config.site_crs.as_ref(),
            config.site_calibration.as_ref(),
            config.site_origin,
        )?;
        Ok(Self {
            site_yaw_from_enu_rad: site_frame.site_yaw_from_enu_yaw_rad(&Vector3::zeros())?,
            site_frame,
            lever_m: Vector3::from(config.machine_from_antenna_m),
            track: PoseTrack::new(capacity),
            motion_track: PoseTrack::new(capacity),
            source_track: PoseTrack::new(capacity),
            config,
            running: None,
            pending: VecDeque::new(),
            init_imu: Vec::new(),
            init_fixes: Vec::new(),
            init_headings: Vec::new(),
            metrics: PoseMetrics::default(),
            restart_yaw: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PoseConfig {
        &self.config
    }

    /// What the estimator has done so far.
    pub fn metrics(&self) -> PoseMetrics {
        self.metrics
    }

    /// The filter's state now, once it runs.
    pub fn state(&self) -> Option<&NavState> {
        self.running.as_ref().map(|r| &r.ekf.state)
    }

    /// The filter itself (covariance included), once it runs.
    pub fn ekf(&self) -> Option<&Ekf> {
        self.running.as_ref().map(|r| &r.ekf)
    }

    /// The filter's 6×6 row-major covariance of `site_from_machine` now over (x, y, z, rotation about site
    /// x, y, z) — ROS's (x, y, z, roll, pitch, yaw) order for `MachinePose::covariance`: the body-frame angle
    /// error `δθ` of the filter rotated into the site frame, `R C Rᵀ`.
    pub fn pose_covariance(&self) -> Option<[f64; 36]> {
        let ekf = &self.running.as_ref()?.ekf;
        let r = ekf.state.site_from_body.to_rotation_matrix().into_inner();
        let mut j = nalgebra::SMatrix::<f64, 6, { sitetwin_core::ekf::ERROR_DIM }>::zeros();
        j.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&nalgebra::Matrix3::identity());
        j.fixed_view_mut::<3, 3>(3, 6).copy_from(&r);
        let c = j * ekf.covariance * j.transpose();
        Some(std::array::from_fn(|k| c[(k / 6, k % 6)]))
    }

    /// A GNSS fix (NavSatFix) with its stated 1σ horizontal and vertical accuracy, m.
    pub fn ingest_gnss(&mut self, stamp_ns: i64, position: &Geodetic, sigma_m: [f64; 2]) {
        let site_m = self
            .site_frame
            .site_from_geodetic(position)
            .unwrap_or_else(|_| Vector3::repeat(f64::NAN));
        let sigma_m = Vector3::new(sigma_m[0], sigma_m[0], sigma_m[1]);
        let finite = site_m.iter().all(|v| v.is_finite())
            && sigma_m.iter().all(|s| s.is_finite() && *s > 0.0);
        if !finite || self.config.mode != PoseMode::Ekf {
            self.metrics.dropped_inputs += u64::from(!finite);
            return;
        }
        let fix = Fix {
            stamp_ns,
            site_m,
            sigma_m,
        };
        if self.running.is_none() {
            self.init_fixes.push(fix);
            self.try_start();
        } else {
            self.measure(Pending::Fix(fix));
        }
    }

    /// A heading of the machine's x axis, rad from (local) east counter-clockwise, with its 1σ
    /// (dual-antenna GNSS); turned into the site frame here.
    pub fn ingest_heading(&mut self, stamp_ns: i64, yaw_rad: f64, sigma_rad: f64) {
        let yaw_rad = yaw_rad + self.site_yaw_from_enu_rad;
        if !(yaw_rad.is_finite() && sigma_rad.is_finite() && sigma_rad > 0.0) {
            self.metrics.dropped_inputs += 1;
            return;
        }
        let heading = Heading {
            stamp_ns,
            yaw_rad,
            sigma_rad,
        };
        if self.running.is_none() {
            self.init_headings.push(heading);
            self.try_start();
        } else {
            self.measure(Pending::Heading(heading));
        }
    }

    /// A pose the source reports (the machine's own fusion, PoseStamped/Odometry, or the simulator's truth).
    pub fn ingest_source_pose(&mut self, stamp_ns: i64, site_from_machine: Iso3) {
        if self.source_track.push(stamp_ns, site_from_machine).is_err() {
            self.metrics.dropped_inputs += 1;
        }
        if self.config.fuse_source_pose && self.running.is_some() {
            self.measure(Pending::Pose(stamp_ns, site_from_machine));
        }
    }

    /// An IMU sample in the machine frame: angular velocity, rad/s, and specific force, m/s².
    pub fn ingest_imu(&mut self, stamp_ns: i64, gyro_rad_s: [f64; 3], accel_m_s2: [f64; 3]) {
        let reading = ImuReading {
            gyro_rad_s: gyro_rad_s.into(),
            accel_m_s2: accel_m_s2.into(),
        };
        let finite = gyro_rad_s.iter().chain(&accel_m_s2).all(|v| v.is_finite());
        if !finite || self.config.mode != PoseMode::Ekf {
            self.metrics.dropped_inputs += u64::from(!finite);
            return;
        }
        self.route_imu(stamp_ns, reading);
    }

    /// A frame's streams from the simulator (or a source that uses its types), in the right order.
    pub fn ingest_sim_streams(
        &mut self,
        gnss: &[sitetwin_sim::GnssFix],
        imu: &[sitetwin_sim::ImuSample],
    ) {
        for fix in gnss {
            self.ingest_gnss(fix.stamp_ns, &fix.position, fix.sigma_m);
        }
        for s in imu {
            self.ingest_imu(s.stamp_ns, s.gyro_rad_s, s.accel_m_s2);
        }
    }

    /// The machine pose at `stamp_ns`: interpolated on the kept trajectory, extrapolated at constant
    /// velocity and rate up to `max_extrapolation_s` past the newest IMU sample.
    pub fn site_from_machine_at(&self, stamp_ns: i64) -> Result<Iso3, PoseError> {
        let max_ns = (self.config.max_extrapolation_s * 1e9) as i64;
        match (&self.config.mode, &self.running) {
            (PoseMode::Ekf, Some(run)) => match self.track.pose_at(stamp_ns) {
                Err(TrackError::AfterEnd { last_ns, .. }) if stamp_ns - last_ns <= max_ns => {
                    Ok(extrapolate(run, (stamp_ns - last_ns) as f64 * 1e-9))
                }
                other => Ok(other?),
            },
            (PoseMode::Ekf, None) if self.source_track.is_empty() => Err(PoseError::NotInitialised {
                reason: "waiting for GNSS, IMU and a heading (or the machine to move init_baseline_m)",
            }),
            _ => Ok(self.source_track.pose_at_or_extrapolate(stamp_ns, max_ns)?),
        }
    }

    /// The frame's points moved to the sensor frame at `stamp_ns` (its reference time), each from the sensor
    /// pose at its own time `stamp_ns + time_offset_s[i]`; `machine_from_sensor` is held over the frame. In
    /// [`PoseMode::Truth`], with no per-point times or with `deskew_knot_ms = 0` the cloud is returned as is.
    ///
    /// Only the motion within the frame matters here, so the EKF's is taken from its predictions alone (the
    /// IMU integrated with the current biases and velocity): the small steps each GNSS or constraint update
    /// makes in the filtered trajectory would otherwise tear a frame apart at far range.
    pub fn deskew_frame(
        &self,
        cloud: &PointCloud,
        time_offset_s: &[f32],
        stamp_ns: i64,
        machine_from_sensor: &Iso3,
    ) -> Result<PointCloud, PoseError> {
        if self.config.mode == PoseMode::Truth
            || time_offset_s.is_empty()
            || self.config.deskew_knot_ms <= 0.0
        {
            return Ok(cloud.clone());
        }
        let site_from_sensor = |t: i64| match self.motion_at(t) {
            Ok(p) => Ok(p * machine_from_sensor),
            Err(PoseError::Track(e)) => Err(e),
            Err(_) => Err(TrackError::Empty),
        };
        let knot_ns = (self.config.deskew_knot_ms * 1e6).round() as i64;
        Ok(deskew_to_reference(
            cloud,
            time_offset_s,
            stamp_ns,
            stamp_ns,
            site_from_sensor,
            knot_ns,
        )?)
    }
}

impl PoseEstimator {
    /// The machine's motion at `t_ns` for de-skew: the EKF's prediction-only track (extrapolated like
    /// [`PoseEstimator::site_from_machine_at`]), or the source's poses.
    fn motion_at(&self, t_ns: i64) -> Result<Iso3, PoseError> {
        let (PoseMode::Ekf, Some(run)) = (&self.config.mode, &self.running) else {
            return self.site_from_machine_at(t_ns);
        };
        let max_ns = (self.config.max_extrapolation_s * 1e9) as i64;
        match self.motion_track.pose_at(t_ns) {
            Err(TrackError::AfterEnd { last_ns, .. }) if t_ns - last_ns <= max_ns => {
                let ahead = extrapolate(run, (t_ns - last_ns) as f64 * 1e-9);
                Ok(run.motion * run.ekf.site_from_body().inverse() * ahead)
            }
            other => Ok(other?),
        }
    }
}

/// The state `dt_s` ahead with the mean bias-corrected rate and acceleration of the recent readings held
/// (the nominal kinematics of Solà eq 260 over one long step).
fn extrapolate(run: &Running, dt_s: f64) -> Iso3 {
    let s = &run.ekf.state;
    let n = run.recent.len().max(1) as f64;
    let mean = |f: fn(&ImuReading) -> Vector3<f64>| {
        if run.recent.is_empty() {
            f(&run.last_imu)
        } else {
            run.recent.iter().map(f).sum::<Vector3<f64>>() / n
        }
    };
    let omega = mean(|r| r.gyro_rad_s) - s.gyro_bias_rad_s;
    let accel =
        s.site_from_body * (mean(|r| r.accel_m_s2) - s.accel_bias_m_s2) + run.ekf.gravity_m_s2;
    let rotation = s.site_from_body * nalgebra::UnitQuaternion::from_scaled_axis(omega * dt_s);
    let position = s.position_m + s.velocity_m_s * dt_s + 0.5 * accel * dt_s * dt_s;
    Iso3::from_parts(position.into(), rotation)
}

/// The gate of an `n`-row measurement.
fn chi2(n: usize) -> f64 {
    CHI2_999
        .iter()
        .find(|(k, _)| *k == n)
        .map_or(f64::INFINITY, |(_, v)| *v)
}

#[cfg(test)]
mod tests;
