//! The bag as a ROS 2 recorder would write it: messages in log-time order, each counted per topic.
//!
//! A machine's joint, IMU and GNSS readings come with its next primary LiDAR frame, so they can be
//! older than frames of other sensors already produced. [`OrderedBag`] holds messages back until
//! nothing older can still come (the watermark: the earliest of the machines' latest primary
//! frame stamps) and writes them sorted by log time, ties in arrival order.

use anyhow::Context;
use sitetwin_formats::ros2::{
    BagWriter, Imu, JointState, NavSatFix, PointCloud2, PoseStamped, Ros2Message, TFMessage,
};
use std::collections::BTreeMap;
use std::path::Path;

/// One message of any recorded type.
#[derive(Debug, Clone)]
pub enum Message {
    /// `sensor_msgs/PointCloud2`.
    Cloud(PointCloud2),
    /// `sensor_msgs/JointState`.
    Joints(JointState),
    /// `sensor_msgs/Imu`.
    Imu(Imu),
    /// `sensor_msgs/NavSatFix`.
    Fix(NavSatFix),
    /// `geometry_msgs/PoseStamped`.
    Pose(PoseStamped),
    /// `tf2_msgs/TFMessage`.
    Tf(TFMessage),
}

/// A [`BagWriter`] behind a reorder buffer.
pub struct OrderedBag {
    bag: BagWriter,
    pending: BTreeMap<(i64, u64), (String, Message)>,
    arrivals: u64,
    /// Messages written per topic.
    pub counts: BTreeMap<String, u64>,
}

impl OrderedBag {
    /// Creates the bag file at `path` with a metadata record describing the recording.
    pub fn create(path: &Path, metadata: BTreeMap<String, String>) -> anyhow::Result<Self> {
        let mut bag = BagWriter::create(path)?;
        bag.write_metadata("sitetwin", metadata)?;
        Ok(OrderedBag {
            bag,
            pending: BTreeMap::new(),
            arrivals: 0,
            counts: BTreeMap::new(),
        })
    }

    /// Queues `message` on `topic`, logged at `log_time_ns`.
    pub fn push(&mut self, topic: &str, log_time_ns: i64, message: Message) {
        self.arrivals += 1;
        let key = (log_time_ns, self.arrivals);
        self.pending.insert(key, (topic.to_owned(), message));
    }

    /// Writes every queued message logged at or before `watermark_ns`.
    pub fn flush_through(&mut self, watermark_ns: i64) -> anyhow::Result<()> {
        while let Some(entry) = self.pending.first_entry() {
            if entry.key().0 > watermark_ns {
                break;
            }
            let ((log_time_ns, _), (topic, message)) = entry.remove_entry();
            self.write(&topic, log_time_ns, &message)?;
        }
        Ok(())
    }

    fn write(&mut self, topic: &str, t_ns: i64, message: &Message) -> anyhow::Result<()> {
        fn put<M: Ros2Message>(
            b: &mut BagWriter,
            topic: &str,
            t: i64,
            m: &M,
        ) -> anyhow::Result<()> {
            b.write(topic, t, m)
                .with_context(|| format!("writing {topic}"))
        }
        let b = &mut self.bag;
        match message {
            Message::Cloud(m) => put(b, topic, t_ns, m)?,
            Message::Joints(m) => put(b, topic, t_ns, m)?,
            Message::Imu(m) => put(b, topic, t_ns, m)?,
            Message::Fix(m) => put(b, topic, t_ns, m)?,
            Message::Pose(m) => put(b, topic, t_ns, m)?,
            Message::Tf(m) => put(b, topic, t_ns, m)?,
        }
        *self.counts.entry(topic.to_owned()).or_default() += 1;
        Ok(())
    }

    /// Writes what is left, then the MCAP summary and footer.
    pub fn finish(mut self) -> anyhow::Result<BTreeMap<String, u64>> {
        self.flush_through(i64::MAX)?;
        self.bag.finish()?;
        Ok(self.counts)
    }
}
