//! Where frames come from: one [`Source`] trait, one module per kind of input.
//!
//! - [`sim`]: the embedded simulator (the foundation loop or one sensor of a named site scenario).
//! - [`bag`]: a ROS 2 bag (MCAP, CDR) replayed with the site config's topic → role mapping.
//! - [`files`]: LAS/LAZ, PLY and PCD files, one frame per file.
//! - [`rmw_zenoh`]: live ROS 2 topics of robots running `rmw_zenoh`, read off Zenoh.
//!
//! Each source runs on its own thread and hands [`SourceFrame`]s, in capture order, to a sink; a
//! message it cannot read is counted in [`InputStats`] and skipped, never a panic.

mod assemble;
pub mod bag;
pub mod files;
mod joint_map;
pub mod rmw_zenoh;
mod ros2;
pub mod sim;
mod tf;
mod track;

pub use bag::BagSource;
pub use files::FileSource;
pub use joint_map::{JointMap, MissingJoints};
pub use rmw_zenoh::Ros2LiveSource;
pub use sim::{SimSource, SiteSource};
pub use tf::TfTree;
pub use track::{JointTrack, PoseTrack};

use sitetwin_core::{Iso3, PointCloud};
use sitetwin_sim::{GnssFix, ImuSample};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

/// One sensor frame with the machine state at its capture time.
#[derive(Debug, Clone, Default)]
pub struct SourceFrame {
    /// Capture time (the header stamp: start of the sweep for most LiDARs), ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Sensor frame id.
    pub frame_id: String,
    /// Machine pose at capture time, if the source knows it (simulator truth, a pose or odometry
    /// topic, or the site's `/tf`).
    pub site_from_machine: Option<Iso3>,
    /// Sensor extrinsic on the machine at capture time (through the arm's joints for an
    /// arm-mounted sensor).
    pub machine_from_sensor: Iso3,
    /// Joint names and angles (rad), interpolated to the capture time.
    pub joints: Vec<(String, f64)>,
    /// Points in the sensor frame.
    pub cloud: PointCloud,
    /// Each point's time, seconds after `stamp_ns`, when the sensor gives one.
    pub time_offset_s: Option<Vec<f32>>,
    /// IMU samples since the previous frame (machine frame).
    pub imu: Vec<ImuSample>,
    /// GNSS fixes since the previous frame.
    pub gnss: Vec<GnssFix>,
    /// Covariance of `site_from_machine` over (x, y, z, roll, pitch, yaw) when an estimator
    /// produced it (set by the agent's EKF; sources leave it empty).
    pub pose_covariance: Option<[f64; 36]>,
}

/// Why a source could not start or stopped early.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// A file could not be opened or read.
    #[error("{path}: {reason}")]
    File {
        /// The file.
        path: String,
        /// What failed.
        reason: String,
    },
    /// The configuration names something the input does not have.
    #[error("{0}")]
    Config(String),
    /// A network input could not be joined or read.
    #[error("{what}: {reason}")]
    Link {
        /// The endpoint, key or setting concerned.
        what: String,
        /// What failed.
        reason: String,
    },
}

/// Counters a source keeps while it runs (read by the agent for Health).
#[derive(Debug, Default)]
pub struct InputStats {
    /// Frames produced.
    pub frames: AtomicU64,
    /// Messages or files that could not be decoded (skipped).
    pub decode_errors: AtomicU64,
    /// Frames produced without a machine pose at their time.
    pub frames_without_pose: AtomicU64,
    /// Messages a live publisher numbered that never arrived (jumps in its sequence numbers).
    pub seq_gaps: AtomicU64,
    /// What a damaged input file lost (a bag cut short, a corrupt chunk).
    pub loss: std::sync::Mutex<InputLoss>,
}

/// What a damaged input file lost, as read (see `sitetwin_formats::ros2::BagRead`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InputLoss {
    /// Damaged regions found.
    pub regions: u64,
    /// Messages known lost (a cut-off tail's are not known: see `counted`).
    pub messages: u64,
    /// Whether `messages` counts every lost message.
    pub counted: bool,
    /// Bytes skipped.
    pub bytes: u64,
    /// Log time the damaged regions span, s, where the file tells.
    pub span_s: f64,
    /// Messages read.
    pub messages_read: u64,
}

impl InputLoss {
    /// The loss of several inputs together.
    pub fn sum<'a>(losses: impl IntoIterator<Item = &'a InputLoss>) -> InputLoss {
        let mut total = InputLoss {
            counted: true,
            ..InputLoss::default()
        };
        for l in losses {
            total.regions += l.regions;
            total.messages += l.messages;
            total.counted &= l.counted || l.regions == 0;
            total.bytes += l.bytes;
            total.span_s += l.span_s;
            total.messages_read += l.messages_read;
        }
        total
    }
}

impl InputStats {
    /// Records what a pass over a bag read and lost, and says so once at WARN when it is damaged.
    pub(crate) fn record_bag_read(
        &self,
        path: &std::path::Path,
        read: &sitetwin_formats::ros2::BagRead,
    ) {
        let loss = InputLoss {
            regions: read.damage.len() as u64,
            messages: read.messages_lost(),
            counted: read.loss_is_counted(),
            bytes: read.bytes_lost(),
            span_s: read.span_lost_s(),
            messages_read: read.messages,
        };
        if read.is_damaged() {
            tracing::warn!(
                "{}: damaged bag, read as far as it goes: {}",
                path.display(),
                read.describe()
            );
        } else if !read.complete {
            tracing::warn!(
                "{}: bag has no summary or footer (not closed by its recorder); every record read",
                path.display()
            );
        }
        if let Ok(mut l) = self.loss.lock() {
            *l = loss;
        }
    }

    /// What damaged input lost so far.
    pub fn loss(&self) -> InputLoss {
        self.loss.lock().map(|l| l.clone()).unwrap_or_default()
    }

    pub(crate) fn count_error(&self, what: &str, reason: &dyn std::fmt::Display) {
        self.decode_errors.fetch_add(1, Ordering::Relaxed);
        tracing::warn!("skipping {what}: {reason}");
    }
}

/// A producer of frames (file reader, bag, driver, simulator). Runs on its own thread.
pub trait Source: Send + 'static {
    /// Produces frames in capture order, handing each to `sink`, until the data ends or `sink`
    /// returns false. Unreadable messages are counted in `stats` and skipped.
    ///
    /// # Errors
    /// [`SourceError`] when the input cannot be read at all.
    fn produce(
        &mut self,
        stats: &InputStats,
        sink: &mut dyn FnMut(SourceFrame) -> bool,
    ) -> Result<(), SourceError>;

    /// Total frames, when known in advance.
    fn len_hint(&self) -> Option<u64>;

    /// Every frame to the end, with the counters (for tools and tests; a live source must end
    /// by itself, e.g. through `live_idle_timeout_s`).
    ///
    /// # Errors
    /// As [`Source::produce`].
    fn collect_frames(&mut self) -> Result<(Vec<SourceFrame>, InputStats), SourceError> {
        let stats = InputStats::default();
        let mut frames = Vec::new();
        self.produce(&stats, &mut |f| {
            frames.push(f);
            true
        })?;
        Ok((frames, stats))
    }

    /// Hands over a flag the agent raises to stop the source. A source that can wait without
    /// producing (a live input) checks it; the others need not, their sink returning false
    /// stops them.
    fn set_stop_flag(&mut self, stop: Arc<AtomicBool>) {
        let _ = stop;
    }
}
