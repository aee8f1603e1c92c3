//! rosbag2-style MCAP bags: [`BagWriter`] records [`Ros2Message`]s, [`BagReader`] reads them.
//!
//! What `ros2 bag record -s mcap` writes, and so what tools that open ROS 2 bags expect:
//! header profile `ros2`; one schema per message type, named like `sensor_msgs/msg/Imu`, with
//! encoding `ros2msg` and the [`Ros2Message::DEFINITION`] text; one channel per topic, message
//! encoding `cdr`, with the channel metadata `offered_qos_profiles` (a YAML list, as ROS 2
//! Humble writes it); messages in zstd-compressed chunks, with the summary and indexes.

use super::cdr::CdrError;
use super::Ros2Message;
use std::collections::hash_map::Entry;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

/// Why a bag could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// The bag file could not be created, written or read.
    #[error("bag {}: {source}", path.display())]
    Io {
        /// The bag file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The `mcap` crate failed to write or parse the container.
    #[error("MCAP: {0}")]
    Mcap(#[source] Box<::mcap::McapError>),
    /// A log time before the Unix epoch, which MCAP (`u64` nanoseconds) cannot hold.
    #[error("topic {topic}: log time {log_time_ns} ns is before 1970")]
    NegativeTime {
        /// The topic written to.
        topic: String,
        /// The time given.
        log_time_ns: i64,
    },
    /// A topic already carries another message type.
    #[error("topic {topic} carries {registered}, not {got}")]
    TypeMismatch {
        /// The topic.
        topic: String,
        /// The type the topic was first written with (or the type stored in the bag).
        registered: String,
        /// The type asked for.
        got: String,
    },
    /// QoS was set for a topic that already has a channel.
    #[error("QoS of topic {topic} must be set before its first message")]
    QosAfterFirstWrite {
        /// The topic.
        topic: String,
    },
    /// A message's bytes do not decode as its type.
    #[error("topic {topic}: {source}")]
    Decode {
        /// The topic.
        topic: String,
        /// What the CDR reader found.
        #[source]
        source: CdrError,
    },
}

impl From<::mcap::McapError> for BagError {
    fn from(e: ::mcap::McapError) -> Self {
        BagError::Mcap(Box::new(e))
    }
}

/// Delivery guarantee offered by a publisher.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    /// Retransmit until delivered (rmw value 1).
    Reliable,
    /// Send once (rmw value 2), usual for high-rate sensor data.
    BestEffort,
}

/// Whether late subscribers get past messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// Only messages sent after subscribing (rmw value 2).
    Volatile,
    /// The last messages are kept for late joiners (rmw value 1), as `/tf_static` needs.
    TransientLocal,
}

/// The QoS a topic's publisher offered, stored in the channel's `offered_qos_profiles`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Reliability.
    pub reliability: Reliability,
    /// Durability.
    pub durability: Durability,
}

impl Qos {
    /// What ROS 2 publishers offer on `topic` by default: reliable, and transient-local for
    /// `/tf_static` (so `ros2 bag play` re-latches it), volatile otherwise.
    pub fn default_for(topic: &str) -> Qos {
        Qos {
            reliability: Reliability::Reliable,
            durability: match topic {
                "/tf_static" => Durability::TransientLocal,
                _ => Durability::Volatile,
            },
        }
    }

    /// The `offered_qos_profiles` YAML, in ROS 2 Humble's numeric form, infinite durations.
    pub fn to_yaml(&self) -> String {
        let reliability = match self.reliability {
            Reliability::Reliable => 1,
            Reliability::BestEffort => 2,
        };
        let durability = match self.durability {
            Durability::TransientLocal => 1,
            Durability::Volatile => 2,
        };
        let infinite = "\n    sec: 9223372036\n    nsec: 854775807";
        format!(
            "- history: 3\n  depth: 0\n  reliability: {reliability}\n  durability: {durability}\n  \
             deadline:{infinite}\n  lifespan:{infinite}\n  liveliness: 1\n  \
             liveliness_lease_duration:{infinite}\n  avoid_ros_namespace_conventions: false"
        )
    }
}

/// A topic's channel in a [`BagWriter`].
struct Topic {
    channel_id: u16,
    type_name: &'static str,
    sequence: u32,
}

/// Writes a ROS 2 bag as a single MCAP file.
pub struct BagWriter<W: Write + Seek = BufWriter<File>> {
    mcap: ::mcap::Writer<W>,
    topics: HashMap<String, Topic>,
    qos: HashMap<String, Qos>,
}

impl BagWriter<BufWriter<File>> {
    /// Creates (or truncates) the bag file at `path`.
    ///
    /// # Errors
    /// [`BagError::Io`] when the file cannot be created.
    pub fn create(path: &Path) -> Result<Self, BagError> {
        let file = File::create(path).map_err(|source| BagError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        BagWriter::new(BufWriter::new(file))
    }
}

impl<W: Write + Seek> BagWriter<W> {
    /// Starts a bag on any seekable sink (a file, or a `Cursor<Vec<u8>>` in tests).
    ///
    /// # Errors
    /// [`BagError::Mcap`] when the MCAP header cannot be written.
    pub fn new(sink: W) -> Result<Self, BagError> {
        let options = ::mcap::WriteOptions::new()
            .profile("ros2")
            .library("sitetwin-formats")
            .compression(Some(::mcap::Compression::Zstd))
            // Single-threaded compression: the same messages always give the same bytes.
            .compression_threads(0);
        Ok(BagWriter {
            mcap: options.create(sink)?,
            topics: HashMap::new(),
            qos: HashMap::new(),
        })
    }

    /// Sets the QoS recorded for `topic`, instead of [`Qos::default_for`].
    ///
    /// # Errors
    /// [`BagError::QosAfterFirstWrite`] once the topic has a message.
    pub fn set_qos(&mut self, topic: &str, qos: Qos) -> Result<(), BagError> {
        if self.topics.contains_key(topic) {
            return Err(BagError::QosAfterFirstWrite {
                topic: topic.into(),
            });
        }
        self.qos.insert(topic.into(), qos);
        Ok(())
    }

    /// Appends `msg` on `topic`, logged (and published) at `log_time_ns` since the epoch. The
    /// first message on a topic registers its schema and channel.
    ///
    /// # Errors
    /// [`BagError::NegativeTime`], [`BagError::TypeMismatch`] when the topic has another type,
    /// [`BagError::Mcap`] when writing fails.
    pub fn write<M: Ros2Message>(
        &mut self,
        topic: &str,
        log_time_ns: i64,
        msg: &M,
    ) -> Result<(), BagError> {
        let log_time = u64::try_from(log_time_ns).map_err(|_| BagError::NegativeTime {
            topic: topic.into(),
            log_time_ns,
        })?;
        let entry = match self.topics.entry(topic.to_owned()) {
            Entry::Occupied(entry) => entry.into_mut(),
            Entry::Vacant(slot) => {
                let definition = M::DEFINITION.as_bytes();
                let schema_id = self.mcap.add_schema(M::TYPE_NAME, "ros2msg", definition)?;
                let qos = self.qos.get(topic).copied();
                let qos = qos.unwrap_or_else(|| Qos::default_for(topic));
                let metadata = BTreeMap::from([("offered_qos_profiles".into(), qos.to_yaml())]);
                slot.insert(Topic {
                    channel_id: self.mcap.add_channel(schema_id, topic, "cdr", &metadata)?,
                    type_name: M::TYPE_NAME,
                    sequence: 0,
                })
            }
        };
        if entry.type_name != M::TYPE_NAME {
            return Err(BagError::TypeMismatch {
                topic: topic.into(),
                registered: entry.type_name.into(),
                got: M::TYPE_NAME.into(),
            });
        }
        entry.sequence = entry.sequence.wrapping_add(1);
        let header = ::mcap::records::MessageHeader {
            channel_id: entry.channel_id,
            sequence: entry.sequence,
            log_time,
            publish_time: log_time,
        };
        self.mcap
            .write_to_known_channel(&header, &msg.encode_cdr())?;
        Ok(())
    }

    /// Writes an MCAP metadata record, e.g. a site name and software versions.
    ///
    /// # Errors
    /// [`BagError::Mcap`] when writing fails.
    pub fn write_metadata(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), BagError> {
        let record = ::mcap::records::Metadata {
            name: name.into(),
            metadata,
        };
        Ok(self.mcap.write_metadata(&record)?)
    }

    /// Writes the last chunk, the summary and the footer, and returns the sink (flushed).
    ///
    /// # Errors
    /// [`BagError::Mcap`] when writing fails.
    pub fn finish(mut self) -> Result<W, BagError> {
        self.mcap.finish()?;
        let mut sink = self.mcap.into_inner();
        sink.flush().map_err(::mcap::McapError::from)?;
        Ok(sink)
    }
}
