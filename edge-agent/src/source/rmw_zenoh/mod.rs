//! Live ROS 2 input from robots running `rmw_zenoh` (`RMW_IMPLEMENTATION=rmw_zenoh_cpp`), read
//! straight off Zenoh with no ROS installation.
//!
//! What rmw_zenoh puts on the wire (from its sources, `github.com/ros2/rmw_zenoh`,
//! `rmw_zenoh_cpp/src/detail/`):
//! - **Key**: `<domain_id>/<topic>/<dds type>/<type hash>` ([`keys`], from
//!   `liveliness_utils.cpp`); Humble writes `TypeHashNotSupported` for the hash, Jazzy
//!   `RIHS01_<sha256 hex>`. We subscribe with `*` for type and hash, so both match.
//! - **Payload**: the message in CDR, 4-byte encapsulation header first (`00 01 00 00`), as
//!   rosbag2 stores it, decoded by `sitetwin_formats::ros2`.
//! - **Attachment**: sequence number, source timestamp and publisher GID ([`attachment`], from
//!   `attachment_helpers.cpp`), zenoh-ext serialised. A jump in a publisher's sequence number
//!   is counted in [`InputStats::seq_gaps`].
//! - Development snapshots of rmw_zenoh on Zenoh 0.x wrote a different attachment and talked
//!   an incompatible Zenoh protocol; they are not supported.
//! - Transient-local publishers (`/tf_static`) are zenoh-ext `AdvancedPublisher`s with a cache
//!   (`rmw_publisher_data.cpp`); at start the source queries those caches
//!   ([`keys::cache_query_key`]) as zenoh-ext's `AdvancedSubscriber` does, so a mount published
//!   before the agent started still arrives.
//!
//! Each topic's subscriber callback forwards samples over a channel to the source's thread,
//! which assembles frames with [`live::LiveAssembler`].

pub mod attachment;
pub mod keys;
mod live;

use super::assemble::FrameAssembler;
use super::{InputStats, Source, SourceError, SourceFrame};
use crate::input::InputConfig;
use live::LiveAssembler;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};
use zenoh::query::{ConsolidationMode, QueryTarget, ReplyKeyExpr};
use zenoh::Wait;

/// What a subscribed topic is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// `sensor_msgs/msg/PointCloud2`, the frames.
    Points,
    /// `PoseStamped` or `Odometry`, the machine's localisation.
    Pose,
    /// `sensor_msgs/msg/Imu`.
    Imu,
    /// `sensor_msgs/msg/NavSatFix`.
    Gnss,
    /// `sensor_msgs/msg/JointState`.
    Joints,
    /// `/tf`.
    Tf,
    /// `/tf_static`.
    TfStatic,
}

/// One sample as the subscriber callback hands it over.
#[derive(Debug, Clone)]
pub struct Incoming {
    /// The topic's role.
    pub role: Role,
    /// The sample's key expression.
    pub key: String,
    /// CDR bytes, encapsulation header first.
    pub payload: Vec<u8>,
    /// The rmw_zenoh attachment, when present.
    pub attachment: Option<Vec<u8>>,
}

/// How often the source looks at its waiting clouds without new data.
const TICK: Duration = Duration::from_millis(20);

/// A live ROS 2 source: the clouds of `input.points_topic` with the machine's streams, from
/// rmw_zenoh publishers on `input.ros_domain_id`.
pub struct Ros2LiveSource {
    config: InputConfig,
    assembler: FrameAssembler,
    stop: Arc<AtomicBool>,
}

impl Ros2LiveSource {
    /// A source for `config` (nothing is opened until [`Source::produce`]).
    ///
    /// # Errors
    /// [`SourceError::Config`] when no points topic is named or the arm model is unknown.
    pub fn new(config: &InputConfig) -> Result<Self, SourceError> {
        if config.points_topic.is_empty() {
            return Err(SourceError::Config(
                "input.points_topic must name the clouds' topic".into(),
            ));
        }
        Ok(Self {
            config: config.clone(),
            assembler: FrameAssembler::new(config)?,
            stop: Arc::default(),
        })
    }

    /// The subscribed topics and their roles.
    fn topics(&self) -> Vec<(Role, &str)> {
        let c = &self.config;
        [
            (Role::Points, c.points_topic.as_str()),
            (Role::Pose, c.pose_topic.as_str()),
            (Role::Imu, c.imu_topic.as_str()),
            (Role::Gnss, c.gnss_topic.as_str()),
            (Role::Joints, c.joints_topic.as_str()),
            (Role::Tf, "/tf"),
            (Role::TfStatic, "/tf_static"),
        ]
        .into_iter()
        .filter(|(_, t)| !t.is_empty())
        .collect()
    }
}

fn incoming(role: Role, sample: &zenoh::sample::Sample) -> Incoming {
    Incoming {
        role,
        key: sample.key_expr().as_str().to_owned(),
        payload: sample.payload().to_bytes().into_owned(),
        attachment: sample.attachment().map(|a| a.to_bytes().into_owned()),
    }
}

fn link_error(what: &str, e: impl std::fmt::Display) -> SourceError {
    SourceError::Link {
        what: what.to_owned(),
        reason: e.to_string(),
    }
}

impl Source for Ros2LiveSource {
    fn produce(
        &mut self,
        stats: &InputStats,
        sink: &mut dyn FnMut(SourceFrame) -> bool,
    ) -> Result<(), SourceError> {
        let zenoh_config = self
            .config
            .ros_zenoh
            .to_zenoh()
            .map_err(|e| link_error("input.ros_zenoh", e))?;
        let session = zenoh::open(zenoh_config)
            .wait()
            .map_err(|e| link_error("the rmw_zenoh network", e))?;
        let (tx, rx) = mpsc::channel::<Incoming>();
        let mut subscribers = Vec::new();
        for (role, topic) in self.topics() {
            let key = keys::subscription_key(self.config.ros_domain_id, topic);
            let tx = tx.clone();
            let subscriber = session
                .declare_subscriber(&key)
                .callback(move |sample| {
                    let _ = tx.send(incoming(role, &sample));
                })
                .wait()
                .map_err(|e| link_error(&key, e))?;
            tracing::info!("subscribed to {key}");
            subscribers.push(subscriber);
        }
        // `/tf_static` is transient-local: ask the publishers' caches for what they sent before
        // we joined, as zenoh-ext's AdvancedSubscriber does.
        let cache_key = keys::cache_query_key(self.config.ros_domain_id, "/tf_static");
        let replies = tx.clone();
        session
            .get(&cache_key)
            .target(QueryTarget::All)
            .consolidation(ConsolidationMode::None)
            .accept_replies(ReplyKeyExpr::Any)
            .callback(move |reply| match reply.result() {
                Ok(sample) => {
                    let _ = replies.send(incoming(Role::TfStatic, sample));
                }
                Err(_) => tracing::debug!("a /tf_static cache answered with an error"),
            })
            .wait()
            .map_err(|e| link_error(&cache_key, e))?;
        drop(tx);

        let latency = Duration::from_millis(self.config.live_latency_ms);
        let idle_limit = (self.config.live_idle_timeout_s > 0.0)
            .then(|| Duration::from_secs_f64(self.config.live_idle_timeout_s));
        let mut live =
            LiveAssembler::new(self.assembler.clone(), &self.config.site_frame_id, latency);
        let mut last_data = Instant::now();
        let ended = 'receive: loop {
            match rx.recv_timeout(TICK) {
                Ok(sample) => {
                    last_data = Instant::now();
                    live.on_sample(stats, sample, last_data);
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break true,
            }
            for frame in live.take_ready(stats, Instant::now()) {
                if !sink(frame) {
                    break 'receive false;
                }
            }
            if self.stop.load(Ordering::Relaxed) {
                tracing::info!("stopped with {} cloud(s) waiting", live.pending());
                break 'receive false;
            }
            if idle_limit.is_some_and(|limit| last_data.elapsed() >= limit) {
                tracing::info!(
                    "no rmw_zenoh data for {:?}; ending with {} cloud(s) waiting",
                    idle_limit.unwrap_or_default(),
                    live.pending()
                );
                break 'receive true;
            }
        };
        if ended {
            for frame in live.flush(stats) {
                if !sink(frame) {
                    break;
                }
            }
        }
        drop(subscribers);
        session
            .close()
            .wait()
            .map_err(|e| link_error("closing the rmw_zenoh session", e))
    }

    fn len_hint(&self) -> Option<u64> {
        None
    }

    fn set_stop_flag(&mut self, stop: Arc<AtomicBool>) {
        self.stop = stop;
    }
}
