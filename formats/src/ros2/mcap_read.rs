//! [`BagReader`]: the messages and channels of an MCAP bag.
//!
//! A bag on disk is streamed: messages are read chunk by chunk ([`super::mcap_scan`], which also
//! reads bags cut short or damaged), so memory follows the largest chunk, not the file — a day's recording is many gigabytes, and a
//! replay opens the bag once per source. The summary (channels, message counts) is read from the
//! end of the file by seeking. Messages come back in file order, undecoded, each with its topic and
//! schema name so the caller can [`BagMessage::decode`] the types it knows.

use super::mcap::BagError;
use super::mcap_damage::BagRead;
use super::mcap_scan::{scan, ScanChannel, ScanMessage};
use super::Ros2Message;
use ::mcap::sans_io::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufReader, Cursor, Read, Seek};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

/// One message as stored in the bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagMessage {
    /// The topic, e.g. `/lidar/points`.
    pub topic: String,
    /// The schema name, e.g. `sensor_msgs/msg/PointCloud2` (empty without a schema).
    pub type_name: String,
    /// MCAP log time, nanoseconds since the epoch.
    pub log_time_ns: i64,
    /// The message bytes (CDR for ROS 2 bags).
    pub data: Vec<u8>,
}

impl BagMessage {
    /// Decodes the message as `M`.
    ///
    /// # Errors
    /// [`BagError::TypeMismatch`] when the stored type is not `M`, [`BagError::Decode`] when the
    /// bytes are not a valid `M`.
    pub fn decode<M: Ros2Message>(&self) -> Result<M, BagError> {
        if self.type_name != M::TYPE_NAME {
            return Err(BagError::TypeMismatch {
                topic: self.topic.clone(),
                registered: self.type_name.clone(),
                got: M::TYPE_NAME.into(),
            });
        }
        M::decode_cdr(&self.data).map_err(|source| BagError::Decode {
            topic: self.topic.clone(),
            source,
        })
    }
}

/// One channel (topic) as listed in the bag's summary.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagChannel {
    /// The topic.
    pub topic: String,
    /// The schema name (empty without a schema).
    pub type_name: String,
    /// The schema encoding, `ros2msg` in ROS 2 bags.
    pub schema_encoding: String,
    /// The schema text.
    pub schema_text: String,
    /// The message encoding, `cdr` in ROS 2 bags.
    pub message_encoding: String,
    /// Channel metadata, e.g. `offered_qos_profiles`.
    pub metadata: BTreeMap<String, String>,
}

/// An MCAP bag: a file streamed on each pass, or bytes in memory.
#[derive(Debug, Clone)]
pub struct BagReader {
    source: BagSource,
}

#[derive(Debug, Clone)]
enum BagSource {
    File(PathBuf),
    Bytes(Vec<u8>),
}

/// The header record comes first; this much of the file holds it.
const HEADER_BYTES: u64 = 64 * 1024;

impl BagReader {
    /// The bag at `path`; it is read when asked, pass by pass.
    ///
    /// # Errors
    /// [`BagError::Io`] when the file cannot be opened.
    pub fn open(path: &Path) -> Result<Self, BagError> {
        File::open(path).map_err(|source| BagError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(BagReader {
            source: BagSource::File(path.to_path_buf()),
        })
    }

    /// A bag already in memory.
    pub fn from_bytes(bytes: Vec<u8>) -> Self {
        BagReader {
            source: BagSource::Bytes(bytes),
        }
    }

    fn file(path: &Path) -> Result<File, BagError> {
        File::open(path).map_err(|source| BagError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// The profile in the MCAP header, `ros2` for ROS 2 bags.
    ///
    /// # Errors
    /// [`BagError::Mcap`] when the file does not start with an MCAP header.
    pub fn profile(&self) -> Result<String, BagError> {
        let head = match &self.source {
            BagSource::Bytes(bytes) => bytes.clone(),
            BagSource::File(path) => {
                let mut head = Vec::new();
                Self::file(path)?
                    .take(HEADER_BYTES)
                    .read_to_end(&mut head)
                    .map_err(|source| BagError::Io {
                        path: path.clone(),
                        source,
                    })?;
                head
            }
        };
        let mut records = ::mcap::read::LinearReader::new(&head)?;
        match records.next().transpose()? {
            Some(::mcap::records::Record::Header(header)) => Ok(header.profile),
            _ => Err(::mcap::McapError::BadMagic.into()),
        }
    }

    /// The summary section: read in memory, or by seeking to the file's footer. `None` when the
    /// file has none or it does not read (a bag cut short has none).
    fn summary(&self) -> Option<::mcap::Summary> {
        match &self.source {
            BagSource::Bytes(bytes) => ::mcap::Summary::read(bytes).ok().flatten(),
            BagSource::File(path) => Self::summary_of_file(path).ok().flatten(),
        }
    }

    fn summary_of_file(path: &Path) -> Result<Option<::mcap::Summary>, BagError> {
        let io = |source: std::io::Error| BagError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut file = Self::file(path)?;
        let size = file.metadata().map_err(io)?.len();
        let options = SummaryReaderOptions::default().with_file_size(size);
        let mut reader = SummaryReader::new_with_options(options);
        while let Some(event) = reader.next_event() {
            match event? {
                SummaryReadEvent::ReadRequest(n) => {
                    let read = file.read(reader.insert(n)).map_err(io)?;
                    reader.notify_read(read);
                }
                SummaryReadEvent::SeekRequest(to) => {
                    let pos = file.seek(to).map_err(io)?;
                    reader.notify_seeked(pos);
                }
            }
        }
        Ok(reader.finish())
    }

    /// Every message, in file order.
    ///
    /// # Errors
    /// As [`BagReader::for_each`].
    pub fn messages(&self) -> Result<Vec<BagMessage>, BagError> {
        let mut out = Vec::new();
        self.for_each(
            |_| true,
            |m| {
                out.push(m);
                ControlFlow::Continue(())
            },
        )?;
        Ok(out)
    }

    /// Hands each message whose topic passes `wanted` to `f`, in file order, until `f` breaks;
    /// returns what the pass read and the damage it found.
    ///
    /// Only wanted messages are copied out of their chunk, so a pass over a few small topics of
    /// a large bag stays small. A damaged bag is read as far as it goes (see
    /// [`super::mcap_scan`]): every chunk whose CRC checks is used, a damaged chunk is dropped,
    /// a torn last record ends the pass; what was lost is in the returned [`BagRead`].
    ///
    /// # Errors
    /// [`BagError::Io`] when the file cannot be read, [`BagError::Mcap`] when it does not start
    /// as MCAP.
    pub fn for_each(
        &self,
        mut wanted: impl FnMut(&str) -> bool,
        mut f: impl FnMut(BagMessage) -> ControlFlow<()>,
    ) -> Result<BagRead, BagError> {
        let known = self
            .summary()
            .map(|s| summary_channels(&s))
            .unwrap_or_default();
        let visit = |m: ScanMessage<'_>| {
            if !wanted(&m.channel.topic) {
                return true;
            }
            let message = BagMessage {
                topic: m.channel.topic.clone(),
                type_name: m.channel.schema_name.clone(),
                // MCAP times are u64; past year 2262 they are clamped to what i64 holds.
                log_time_ns: i64::try_from(m.log_time_ns).unwrap_or(i64::MAX),
                data: m.data.to_vec(),
            };
            f(message).is_continue()
        };
        let read = match &self.source {
            BagSource::Bytes(bytes) => scan(Cursor::new(bytes), bytes.len() as u64, known, visit),
            BagSource::File(path) => {
                let io = |source: std::io::Error| BagError::Io {
                    path: path.clone(),
                    source,
                };
                let file = Self::file(path)?;
                let size = file.metadata().map_err(io)?.len();
                scan(BufReader::new(file), size, known, visit)
            }
        };
        read.map_err(|e| match (e, &self.source) {
            (::mcap::McapError::Io(source), BagSource::File(path)) => BagError::Io {
                path: path.clone(),
                source,
            },
            (e, _) => e.into(),
        })
    }

    /// Reads the whole bag once: per topic its message count and, with the channels and the
    /// damage, what `sitetwin inspect` prints.
    ///
    /// # Errors
    /// As [`BagReader::for_each`].
    pub fn inspect(&self) -> Result<BagInspection, BagError> {
        let mut topics: BTreeMap<String, TopicStats> = BTreeMap::new();
        let read = self.for_each(
            |_| true,
            |m| {
                let t = topics.entry(m.topic).or_default();
                t.messages += 1;
                t.bytes += m.data.len() as u64;
                t.first_ns = Some(t.first_ns.map_or(m.log_time_ns, |f| f.min(m.log_time_ns)));
                t.last_ns = Some(t.last_ns.map_or(m.log_time_ns, |l| l.max(m.log_time_ns)));
                ControlFlow::Continue(())
            },
        )?;
        let channels = match self.summary() {
            Some(_) => self.channels()?,
            None => bag_channels(read.channels.clone()),
        };
        Ok(BagInspection {
            profile: self.profile().unwrap_or_default(),
            channels,
            topics,
            read,
        })
    }

    /// Messages per topic: from the summary's statistics, or, without a summary (a bag cut
    /// short), by reading the bag.
    ///
    /// # Errors
    /// As [`BagReader::for_each`], when the bag has to be read.
    pub fn message_counts(&self) -> Result<BTreeMap<String, u64>, BagError> {
        if let Some(summary) = self.summary() {
            if let Some(stats) = &summary.stats {
                let mut out = BTreeMap::new();
                for (id, count) in &stats.channel_message_counts {
                    if let Some(c) = summary.channels.get(id) {
                        *out.entry(c.topic.clone()).or_insert(0) += count;
                    }
                }
                return Ok(out);
            }
        }
        let mut out = BTreeMap::new();
        self.for_each(
            |_| true,
            |m| {
                *out.entry(m.topic).or_insert(0) += 1;
                ControlFlow::Continue(())
            },
        )?;
        Ok(out)
    }

    /// The channels (sorted by topic) and the messages per topic, in one go: from the summary
    /// section, or, without one (a bag cut short), from a single pass over the records — what
    /// opening a bag for replay needs, without reading a damaged bag twice.
    ///
    /// # Errors
    /// As [`BagReader::for_each`], when the bag has to be read.
    pub fn overview(&self) -> Result<(Vec<BagChannel>, BTreeMap<String, u64>), BagError> {
        if self.summary().is_some() {
            return Ok((self.channels()?, self.message_counts()?));
        }
        let mut counts = BTreeMap::new();
        let read = self.for_each(
            |_| true,
            |m| {
                *counts.entry(m.topic).or_insert(0) += 1;
                ControlFlow::Continue(())
            },
        )?;
        Ok((bag_channels(read.channels), counts))
    }

    /// The channels, sorted by topic: from the summary section, or, without one (a bag cut
    /// short), from the channel records read in order.
    ///
    /// # Errors
    /// As [`BagReader::for_each`], when the bag has to be read.
    pub fn channels(&self) -> Result<Vec<BagChannel>, BagError> {
        let channels: Vec<ScanChannel> = match self.summary() {
            Some(summary) => summary_channels(&summary).into_values().collect(),
            None => {
                self.for_each(|_| false, |_| ControlFlow::Continue(()))?
                    .channels
            }
        };
        Ok(bag_channels(channels))
    }
}

/// The scan's channels as [`BagChannel`]s, sorted by topic.
fn bag_channels(mut channels: Vec<ScanChannel>) -> Vec<BagChannel> {
    channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    channels
        .into_iter()
        .map(|c| BagChannel {
            topic: c.topic,
            type_name: c.schema_name,
            schema_encoding: c.schema_encoding,
            schema_text: c.schema_text,
            message_encoding: c.message_encoding,
            metadata: c.metadata,
        })
        .collect()
}

/// The `.mcap` files of a rosbag2 folder, sorted (with or without its `metadata.yaml`: the
/// files are read directly).
///
/// # Errors
/// [`BagError::Io`] when the folder cannot be listed.
pub fn mcap_files_in(dir: &Path) -> Result<Vec<PathBuf>, BagError> {
    let entries = std::fs::read_dir(dir).map_err(|source| BagError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .is_some_and(|x| x.eq_ignore_ascii_case("mcap"))
        })
        .collect();
    files.sort();
    Ok(files)
}

/// Per topic, what a whole pass read.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TopicStats {
    /// Messages read.
    pub messages: u64,
    /// Their bytes.
    pub bytes: u64,
    /// First log time, ns since the epoch.
    pub first_ns: Option<i64>,
    /// Last log time, ns since the epoch.
    pub last_ns: Option<i64>,
}

/// What a bag holds, read in one pass: [`BagReader::inspect`].
#[derive(Debug, Clone)]
pub struct BagInspection {
    /// The header's profile (`ros2`), empty if unreadable.
    pub profile: String,
    /// The channels.
    pub channels: Vec<BagChannel>,
    /// Per topic, what was read.
    pub topics: BTreeMap<String, TopicStats>,
    /// The pass: damage and totals.
    pub read: BagRead,
}

/// The summary's channels, by id, as the scan knows them.
fn summary_channels(summary: &::mcap::Summary) -> HashMap<u16, ScanChannel> {
    summary
        .channels
        .iter()
        .map(|(id, c)| {
            let schema = c.schema.as_deref();
            let channel = ScanChannel {
                topic: c.topic.clone(),
                schema_name: schema.map(|s| s.name.clone()).unwrap_or_default(),
                schema_encoding: schema.map(|s| s.encoding.clone()).unwrap_or_default(),
                schema_text: schema
                    .map(|s| String::from_utf8_lossy(&s.data).into_owned())
                    .unwrap_or_default(),
                message_encoding: c.message_encoding.clone(),
                metadata: c.metadata.clone(),
            };
            (*id, channel)
        })
        .collect()
}

#[cfg(test)]
#[path = "mcap_read_tests.rs"]
mod tests;
