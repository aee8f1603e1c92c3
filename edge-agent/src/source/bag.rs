//! A ROS 2 bag (MCAP, CDR) replayed as one source: the clouds of `input.points_topic`, each with
//! the machine's pose, mount and joints at the cloud's header stamp.
//!
//! Two passes over the file. The first reads the small topics (pose or odometry, IMU, GNSS, joint
//! states, `/tf`, `/tf_static`) into time series; the second streams the clouds in log order and
//! samples those series at each cloud's stamp, so a pose recorded just after a cloud still serves
//! it. A message that does not decode is counted and skipped. A bag cut short or damaged is read as
//! far as it goes; what it lost is in [`InputStats::loss`].

use super::assemble::FrameAssembler;
use super::ros2::MachineStreams;
use super::{InputStats, Source, SourceError, SourceFrame};
use crate::input::InputConfig;
use sitetwin_formats::ros2::{BagReader, PointCloud2, Ros2Message};
use std::ops::ControlFlow;
use std::sync::atomic::Ordering;

/// The `/tf` topics.
const TF_TOPICS: [&str; 2] = ["/tf", "/tf_static"];

/// A bag replayed as one source.
pub struct BagSource {
    config: InputConfig,
    reader: BagReader,
    clouds: u64,
    assembler: FrameAssembler,
}

impl BagSource {
    /// Opens the bag of `config` and checks that its clouds' topic is in it.
    ///
    /// # Errors
    /// [`SourceError::File`] when the bag cannot be read, [`SourceError::Config`] when the topic
    /// is missing (the message lists the bag's topics).
    pub fn open(config: &InputConfig) -> Result<Self, SourceError> {
        let path = config.path.display().to_string();
        let file_error = |reason: String| SourceError::File {
            path: path.clone(),
            reason,
        };
        let file = mcap_file(&config.path).map_err(file_error)?;
        let reader = BagReader::open(&file).map_err(|e| file_error(e.to_string()))?;
        // One pass at most: a bag cut short has no summary to list them.
        let (channels, counts) = reader.overview().map_err(|e| file_error(e.to_string()))?;
        let points = channels.iter().find(|c| c.topic == config.points_topic);
        match points {
            Some(c) if c.type_name == PointCloud2::TYPE_NAME => {}
            Some(c) => {
                return Err(SourceError::Config(format!(
                    "{path}: topic {} carries {}, not {}",
                    c.topic,
                    c.type_name,
                    PointCloud2::TYPE_NAME
                )))
            }
            None => {
                let topics: Vec<&str> = channels.iter().map(|c| c.topic.as_str()).collect();
                return Err(SourceError::Config(format!(
                    "{path} has no topic {:?}; it has {}",
                    config.points_topic,
                    topics.join(", ")
                )));
            }
        }
        let clouds = counts.get(&config.points_topic).copied().unwrap_or(0);
        let assembler = FrameAssembler::new(config)?;
        Ok(Self {
            config: config.clone(),
            reader,
            clouds,
            assembler,
        })
    }

    /// Pass 1: the machine's streams.
    fn read_streams(&self, stats: &InputStats) -> Result<MachineStreams, SourceError> {
        let c = &self.config;
        let mut streams = self.assembler.streams();
        let roles = [&c.pose_topic, &c.imu_topic, &c.gnss_topic, &c.joints_topic];
        let wanted = |topic: &str| {
            roles.iter().any(|r| !r.is_empty() && r.as_str() == topic) || TF_TOPICS.contains(&topic)
        };
        let base = self.assembler.base_frame();
        let read = self
            .reader
            .for_each(wanted, |m| {
                let result = match m.topic.as_str() {
                    t if TF_TOPICS.contains(&t) => {
                        streams.add_tf(&m.data, t == "/tf", &c.site_frame_id, &base)
                    }
                    t if t == c.pose_topic => streams.add_pose(&m.type_name, &m.data),
                    t if t == c.imu_topic => streams.add_imu(&m.data),
                    t if t == c.gnss_topic => streams.add_gnss(&m.data),
                    _ => streams.add_joints(&m.data),
                };
                if let Err(e) = result {
                    stats.count_error(&format!("a message on {}", m.topic), &e);
                }
                ControlFlow::Continue(())
            })
            .map_err(|e| self.file_error(e))?;
        // The first pass reads the whole file: it finds all the damage there is.
        stats.record_bag_read(&self.config.path, &read);
        streams.finish();
        Ok(streams)
    }

    fn file_error(&self, e: impl std::fmt::Display) -> SourceError {
        SourceError::File {
            path: self.config.path.display().to_string(),
            reason: e.to_string(),
        }
    }
}

/// The MCAP file of `path`: the file itself, or the one `.mcap` inside a rosbag2 folder.
fn mcap_file(path: &std::path::Path) -> Result<std::path::PathBuf, String> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    let mut files = sitetwin_formats::ros2::mcap_files_in(path).map_err(|e| e.to_string())?;
    match files.len() {
        1 => Ok(files.remove(0)),
        0 => Err("a folder without an .mcap file (only MCAP storage is read)".into()),
        n => Err(format!(
            "a split bag of {n} .mcap files; replay each file on its own"
        )),
    }
}

impl Source for BagSource {
    fn produce(
        &mut self,
        stats: &InputStats,
        sink: &mut dyn FnMut(SourceFrame) -> bool,
    ) -> Result<(), SourceError> {
        let streams = self.read_streams(stats)?;
        let topic = self.config.points_topic.clone();
        let mut since_ns = i64::MIN;
        self.reader
            .for_each(
                |t| t == topic,
                |m| {
                    let frame = PointCloud2::decode_cdr(&m.data)
                        .map_err(|e| e.to_string())
                        .and_then(|msg| self.assembler.frame(&streams, &msg, since_ns));
                    match frame {
                        Ok(frame) => {
                            since_ns = frame.stamp_ns;
                            if frame.site_from_machine.is_none() {
                                stats.frames_without_pose.fetch_add(1, Ordering::Relaxed);
                            }
                            stats.frames.fetch_add(1, Ordering::Relaxed);
                            if !sink(frame) {
                                return ControlFlow::Break(());
                            }
                        }
                        Err(e) => stats.count_error(&format!("a cloud on {topic}"), &e),
                    }
                    ControlFlow::Continue(())
                },
            )
            .map(|_| ())
            .map_err(|e| self.file_error(e))
    }

    fn len_hint(&self) -> Option<u64> {
        (self.clouds > 0).then_some(self.clouds)
    }
}
