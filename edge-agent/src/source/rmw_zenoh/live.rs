//! Live assembly: samples arrive in any order across topics, so each cloud waits until the pose
//! stream passes its stamp and its mount is known (then the pose is interpolated), or until the
//! configured latency elapses (then the track's nearest end is held, within
//! `track::MAX_HOLD_NS`).

use super::attachment::{Attachment, AttachmentError, MAX_GID_LEN};
use super::keys::{parse_key, TopicKey};
use super::{Incoming, Role};
use crate::source::assemble::FrameAssembler;
use crate::source::ros2::MachineStreams;
use crate::source::{InputStats, SourceFrame};
use sitetwin_formats::ros2::{PointCloud2, Ros2Message};
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// IMU samples or GNSS fixes kept at most while no cloud consumes them.
const MAX_UNCONSUMED: usize = 10_000;

/// The machine's streams and the clouds waiting for them.
pub struct LiveAssembler {
    assembler: FrameAssembler,
    site_frame: String,
    latency: Duration,
    streams: MachineStreams,
    pending: VecDeque<(Instant, PointCloud2)>,
    since_ns: i64,
    last_seq: HashMap<(Role, [u8; MAX_GID_LEN]), i64>,
}

impl LiveAssembler {
    /// An assembler holding clouds at most `latency`.
    pub fn new(assembler: FrameAssembler, site_frame: &str, latency: Duration) -> Self {
        Self {
            streams: assembler.streams(),
            assembler,
            site_frame: site_frame.to_owned(),
            latency,
            pending: VecDeque::new(),
            since_ns: i64::MIN,
            last_seq: HashMap::new(),
        }
    }

    /// Clouds waiting.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Takes in one sample received at `now`; what cannot be read is counted and skipped.
    pub fn on_sample(&mut self, stats: &InputStats, sample: Incoming, now: Instant) {
        let Some(key) = parse_key(&sample.key) else {
            stats.count_error(
                "a sample",
                &format!("key {:?} is not rmw_zenoh's", sample.key),
            );
            return;
        };
        let attachment = sample
            .attachment
            .as_deref()
            .map_or(Err(AttachmentError::Missing), Attachment::decode);
        match attachment {
            Ok(a) => self.count_gap(stats, sample.role, &key, &a),
            Err(e) => {
                // Its number is unknown: restart gap counting on the topic rather than count
                // this message as missing.
                self.last_seq.retain(|(role, _), _| *role != sample.role);
                stats.count_error(&format!("the attachment on {}", key.topic), &e);
            }
        }
        let (bytes, streams) = (&sample.payload, &mut self.streams);
        let base = self.assembler.base_frame();
        let result = match sample.role {
            Role::Points if key.ros_type != PointCloud2::TYPE_NAME => {
                Err(format!("{} carries {}", key.topic, key.ros_type))
            }
            Role::Points => match PointCloud2::decode_cdr(bytes) {
                Ok(msg) => {
                    tracing::trace!(stamp_ns = msg.header.stamp_ns, "cloud received");
                    self.pending.push_back((now, msg));
                    Ok(())
                }
                Err(e) => Err(e.to_string()),
            },
            Role::Pose => streams.add_pose(&key.ros_type, bytes).map_err(to_string),
            Role::Imu => streams.add_imu(bytes).map_err(to_string),
            Role::Gnss => streams.add_gnss(bytes).map_err(to_string),
            Role::Joints => streams.add_joints(bytes).map_err(to_string),
            Role::Tf | Role::TfStatic => streams
                .add_tf(bytes, sample.role == Role::Tf, &self.site_frame, &base)
                .map_err(to_string),
        };
        match result {
            Ok(()) if sample.role != Role::Points => {
                self.streams.finish();
                self.bound_unconsumed();
            }
            Ok(()) => {}
            Err(e) => stats.count_error(&format!("a message on {}", key.topic), &e),
        }
    }

    /// Counts the messages a publisher numbered but that never came.
    fn count_gap(&mut self, stats: &InputStats, role: Role, key: &TopicKey, a: &Attachment) {
        let previous = self
            .last_seq
            .entry((role, a.gid))
            .or_insert(a.sequence_number);
        // An older or repeated number is a replay from a publisher's cache: neither a gap nor
        // the new reference.
        if a.sequence_number > *previous {
            let missed = a.sequence_number - *previous - 1;
            *previous = a.sequence_number;
            if missed > 0 {
                stats.seq_gaps.fetch_add(missed as u64, Ordering::Relaxed);
                tracing::warn!(
                    "{}: {missed} message(s) missing before sequence number {}",
                    key.topic,
                    a.sequence_number
                );
            }
        }
    }

    /// The clouds that are ready at `now`, in arrival order: the pose stream has passed their
    /// stamp, or they have waited the latency.
    pub fn take_ready(&mut self, stats: &InputStats, now: Instant) -> Vec<SourceFrame> {
        let horizon = self.assembler.pose_horizon_ns(&self.streams);
        let mut out = Vec::new();
        while let Some((arrived, msg)) = self.pending.front() {
            let passed = horizon.is_some_and(|h| h >= msg.header.stamp_ns)
                && self.assembler.mount_known(&self.streams, msg);
            if !passed && now.duration_since(*arrived) < self.latency {
                break;
            }
            if let Some((_, msg)) = self.pending.pop_front() {
                out.extend(self.emit(stats, &msg));
            }
        }
        out
    }

    /// Every waiting cloud, ready or not (the input has ended).
    pub fn flush(&mut self, stats: &InputStats) -> Vec<SourceFrame> {
        let pending: Vec<_> = self.pending.drain(..).collect();
        pending
            .iter()
            .filter_map(|(_, msg)| self.emit(stats, msg))
            .collect()
    }

    fn emit(&mut self, stats: &InputStats, msg: &PointCloud2) -> Option<SourceFrame> {
        match self.assembler.frame(&self.streams, msg, self.since_ns) {
            Ok(frame) => {
                self.since_ns = self.since_ns.max(frame.stamp_ns);
                if frame.site_from_machine.is_none() {
                    stats.frames_without_pose.fetch_add(1, Ordering::Relaxed);
                }
                stats.frames.fetch_add(1, Ordering::Relaxed);
                self.forget_consumed();
                Some(frame)
            }
            Err(e) => {
                stats.count_error("a cloud", &e);
                None
            }
        }
    }

    /// Drops what no later cloud can use (a live source's memory bound).
    fn forget_consumed(&mut self) {
        let s = &mut self.streams;
        let since = self.since_ns;
        s.poses.forget_before(since);
        s.tf_poses.forget_before(since);
        s.joints.forget_before(since);
        s.imu.retain(|x| x.stamp_ns > since);
        s.gnss.retain(|x| x.stamp_ns > since);
    }

    /// Keeps at most [`MAX_UNCONSUMED`] IMU samples and GNSS fixes while no cloud takes them.
    fn bound_unconsumed(&mut self) {
        let s = &mut self.streams;
        for n in [s.imu.len(), s.gnss.len()] {
            if n > MAX_UNCONSUMED {
                tracing::warn!(
                    "{n} IMU or GNSS samples newer than every cloud; dropping the oldest"
                );
            }
        }
        let excess = s.imu.len().saturating_sub(MAX_UNCONSUMED);
        s.imu.drain(..excess);
        let excess = s.gnss.len().saturating_sub(MAX_UNCONSUMED);
        s.gnss.drain(..excess);
    }
}

fn to_string(e: impl std::fmt::Display) -> String {
    e.to_string()
}

#[cfg(test)]
mod tests {
    use super::super::keys::{topic_key, HASH_NOT_SUPPORTED};
    use super::*;
    use crate::input::InputConfig;
    use sitetwin_formats::ros2::{Header, PoseStamped};

    fn sample(role: Role, ros_type: &str, payload: Vec<u8>, seq: i64) -> Incoming {
        let a = Attachment {
            sequence_number: seq,
            source_timestamp_ns: 0,
            gid: [role as u8; MAX_GID_LEN],
            gid_len: 16,
        };
        Incoming {
            role,
            key: topic_key(0, "/t", ros_type, HASH_NOT_SUPPORTED),
            payload,
            attachment: Some(a.encode()),
        }
    }

    fn cloud(stamp_ns: i64, seq: i64) -> Incoming {
        let msg =
            PointCloud2::from_xyzi(Header::new(stamp_ns, "s"), &[[1.0, 0.0, 0.0]], None, None);
        let bytes = msg.map(|m| m.encode_cdr()).unwrap_or_default();
        sample(Role::Points, PointCloud2::TYPE_NAME, bytes, seq)
    }

    fn pose(stamp_ns: i64, seq: i64) -> Incoming {
        let mut m = PoseStamped {
            header: Header::new(stamp_ns, "site"),
            ..PoseStamped::default()
        };
        m.pose.orientation.w = 1.0;
        m.pose.position.x = stamp_ns as f64;
        sample(Role::Pose, PoseStamped::TYPE_NAME, m.encode_cdr(), seq)
    }

    fn assembler(latency: Duration) -> LiveAssembler {
        let config = InputConfig {
            points_topic: "/t".into(),
            pose_topic: "/p".into(),
            ..InputConfig::default()
        };
        let frames = FrameAssembler::new(&config).expect("no arm model");
        LiveAssembler::new(frames, "site", latency)
    }

    #[test]
    fn a_cloud_waits_for_the_pose_to_pass_its_stamp_then_is_interpolated() {
        let stats = InputStats::default();
        let mut live = assembler(Duration::from_secs(3600));
        let now = Instant::now();
        live.on_sample(&stats, pose(100, 1), now);
        live.on_sample(&stats, cloud(150, 1), now);
        assert!(
            live.take_ready(&stats, now).is_empty(),
            "no pose after 150 yet"
        );
        live.on_sample(&stats, pose(200, 2), now);
        let frames = live.take_ready(&stats, now);
        assert_eq!(frames.len(), 1);
        let x = frames[0].site_from_machine.map(|p| p.translation.x);
        assert_eq!(x, Some(150.0));
        // A cache's replay of an older message is no gap, and not the new reference either.
        live.on_sample(&stats, pose(100, 1), now);
        live.on_sample(&stats, pose(250, 3), now);
        assert_eq!(stats.seq_gaps.load(Ordering::Relaxed), 0);
    }

    #[test]
    fn after_the_latency_a_cloud_goes_out_with_the_pose_held() {
        let stats = InputStats::default();
        let mut live = assembler(Duration::from_millis(200));
        let now = Instant::now();
        live.on_sample(&stats, pose(100, 1), now);
        live.on_sample(&stats, cloud(150, 1), now);
        live.on_sample(&stats, cloud(160, 3), now);
        assert!(live.take_ready(&stats, now).is_empty());
        let frames = live.take_ready(&stats, now + Duration::from_millis(200));
        assert_eq!(frames.len(), 2);
        let x = frames[1].site_from_machine.map(|p| p.translation.x);
        assert_eq!(x, Some(100.0));
        assert_eq!(stats.seq_gaps.load(Ordering::Relaxed), 1);
        assert_eq!(live.pending(), 0);
    }
}
