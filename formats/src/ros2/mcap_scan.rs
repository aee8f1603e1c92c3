//! A linear, damage-tolerant pass over an MCAP file: what [`super::BagReader`] reads every bag
//! with, whole or cut short.
//!
//! MCAP is built so that a file can be read record by record from its start without its summary
//! (<https://mcap.dev/spec>, "Data section"). A recorder whose power is cut leaves the data
//! section up to the last write: no data-end record, no summary, no footer. The pass here reads
//! every record in order and
//! - uses every complete record outside chunks and every chunk whose CRC checks (a chunk is
//!   decompressed and its CRC verified before any of its messages is used, so a chunk is all or
//!   nothing);
//! - drops a chunk that fails (CRC, decompression, a record inside it), counting the messages its
//!   message-index records list, and goes on with the next record;
//! - stops at a torn last record, counting the bytes and, from a chunk's header, the time span;
//!   the complete records at the start of a torn *uncompressed* chunk (rosbag2's default) are
//!   used, counted as salvaged;
//! - where a record's length is impossible (a damaged length field), searches forward for the next
//!   chunk record whose header is consistent and goes on from there.
//!
//! What was lost is a [`BagDamage`] per damaged region, in a [`BagRead`].

use super::mcap_damage::{BagDamage, BagRead, DamageKind};
use ::mcap::records::{op, Record};
use ::mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use ::mcap::McapError;
use std::collections::HashMap;
use std::io::{self, Read, Seek, SeekFrom};

/// Opcode and length before each record's body.
const RECORD_HEAD: u64 = 9;
/// A chunk header's fixed fields (times, sizes, CRC, the compression string's length).
const CHUNK_FIXED: usize = 8 + 8 + 8 + 4 + 4;
/// Bytes read per step while searching for the next chunk after damage.
const RESYNC_WINDOW: usize = 1 << 20;

/// A channel as its record gives it, with its schema's name, encoding and text.
#[derive(Debug, Clone)]
pub(crate) struct ScanChannel {
    pub topic: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema_text: String,
    pub message_encoding: String,
    pub metadata: std::collections::BTreeMap<String, String>,
}

/// One message handed to the visitor: its channel and its bytes, borrowed from the chunk.
pub(crate) struct ScanMessage<'a> {
    pub channel: &'a ScanChannel,
    pub log_time_ns: u64,
    pub data: &'a [u8],
}

/// Reads the file from its start, handing each message to `visit` until it returns `false`.
///
/// # Errors
/// An I/O error, or [`McapError::BadMagic`] when the file does not start as MCAP. Damage after
/// the magic is reported in the [`BagRead`], not as an error.
pub(crate) fn scan<R: Read + Seek>(
    mut file: R,
    size: u64,
    known: HashMap<u16, ScanChannel>,
    mut visit: impl FnMut(ScanMessage<'_>) -> bool,
) -> Result<BagRead, McapError> {
    let mut magic = [0u8; 8];
    if size < 8 || file.read_exact(&mut magic).is_err() || magic != ::mcap::MAGIC {
        return Err(McapError::BadMagic);
    }
    let mut state = State {
        channels: known,
        ..State::default()
    };
    let mut body = Vec::new();
    let mut at = 8u64;
    while at < size {
        let mut head = [0u8; RECORD_HEAD as usize];
        let have = read_up_to(&mut file, &mut head)?;
        if have < head.len() {
            state.torn(at, size, None);
            break;
        }
        let opcode = head[0];
        let len = u64::from_le_bytes([
            head[1], head[2], head[3], head[4], head[5], head[6], head[7], head[8],
        ]);
        let end = at.saturating_add(RECORD_HEAD).saturating_add(len);
        if end > size {
            // Either the file was cut inside this record, or the length field is damaged.
            match resync(&mut file, at + 1, size)? {
                Some(next) => {
                    file.seek(SeekFrom::Start(at + RECORD_HEAD))?;
                    let partial = read_partial(&mut file, 64)?;
                    let span = (opcode == op::CHUNK)
                        .then(|| chunk_times(&partial))
                        .flatten();
                    state.damaged(at, next - at, DamageKind::BadLength { opcode, len }, span);
                    file.seek(SeekFrom::Start(next))?;
                    at = next;
                    continue;
                }
                None => {
                    file.seek(SeekFrom::Start(at + RECORD_HEAD))?;
                    let partial = read_partial(&mut file, size - at - RECORD_HEAD)?;
                    let span = (opcode == op::CHUNK)
                        .then(|| chunk_times(&partial))
                        .flatten();
                    state.torn(at, size, span);
                    if opcode == op::CHUNK {
                        state.salvage(&partial, &mut visit);
                    }
                    break;
                }
            }
        }
        // `end <= size`, so the length is bounded by the file.
        body.resize(usize::try_from(len).unwrap_or(usize::MAX), 0);
        file.read_exact(&mut body)?;
        match state.record(opcode, &head, &body, at, &mut visit) {
            Flow::Continue => at = end,
            Flow::Stop => break,
        }
    }
    state.read.channels = state.channels.into_values().collect();
    Ok(state.read)
}

enum Flow {
    Continue,
    Stop,
}

#[derive(Default)]
struct State {
    read: BagRead,
    schemas: HashMap<u16, (String, String, String)>,
    channels: HashMap<u16, ScanChannel>,
    /// The last chunk was dropped: the message indexes that follow it list what it held.
    lost_chunk: Option<usize>,
    stopped: bool,
    data_ended: bool,
}

impl State {
    fn record(
        &mut self,
        opcode: u8,
        head: &[u8],
        body: &[u8],
        at: u64,
        visit: &mut impl FnMut(ScanMessage<'_>) -> bool,
    ) -> Flow {
        if opcode != op::MESSAGE_INDEX {
            self.lost_chunk = None;
        }
        if opcode == op::FOOTER {
            // The end magic follows: the file is whole.
            self.read.complete = true;
            return Flow::Stop;
        }
        if self.data_ended {
            // The summary section: only its statistics matter here.
            if let Ok(Record::Statistics(stats)) = ::mcap::parse_record(opcode, body) {
                self.read.summary_messages = Some(stats.message_count);
            }
            return Flow::Continue;
        }
        match opcode {
            op::CHUNK => self.chunk(head, body, at, visit),
            op::MESSAGE_INDEX => {
                if let (Some(i), Ok(Record::MessageIndex(index))) =
                    (self.lost_chunk, ::mcap::parse_record(opcode, body))
                {
                    let lost = &mut self.read.damage[i];
                    *lost.messages.get_or_insert(0) += index.records.len() as u64;
                }
                Flow::Continue
            }
            op::DATA_END => {
                self.data_ended = true;
                Flow::Continue
            }
            _ => match ::mcap::parse_record(opcode, body) {
                Ok(record) => self.inner(record, visit),
                Err(e) => {
                    let kind = DamageKind::BadRecord {
                        opcode,
                        reason: e.to_string(),
                    };
                    self.damaged(at, RECORD_HEAD + body.len() as u64, kind, None);
                    Flow::Continue
                }
            },
        }
    }

    /// A chunk: decompressed and CRC-checked as a whole, then its records in order.
    fn chunk(
        &mut self,
        head: &[u8],
        body: &[u8],
        at: u64,
        visit: &mut impl FnMut(ScanMessage<'_>) -> bool,
    ) -> Flow {
        let times = chunk_times(body);
        let mut flow = Flow::Continue;
        let unpacked = unpack_chunk(head, body, |opcode, data| {
            // The CRC held, so the writer wrote this: a record this reader cannot parse is
            // skipped.
            if let Ok(record) = ::mcap::parse_record(opcode, data) {
                flow = self.inner(record, visit);
            }
            matches!(flow, Flow::Continue)
        });
        match unpacked {
            Ok(()) => {
                self.read.chunks += 1;
                flow
            }
            Err(e) => {
                let kind = DamageKind::BadChunk {
                    reason: e.to_string(),
                };
                self.damaged(at, RECORD_HEAD + body.len() as u64, kind, times);
                self.lost_chunk = Some(self.read.damage.len() - 1);
                Flow::Continue
            }
        }
    }

    /// A schema, channel or message record (in a chunk or not).
    fn inner(
        &mut self,
        record: Record<'_>,
        visit: &mut impl FnMut(ScanMessage<'_>) -> bool,
    ) -> Flow {
        match record {
            Record::Schema { header, data } => {
                let text = String::from_utf8_lossy(&data).into_owned();
                self.schemas
                    .insert(header.id, (header.name, header.encoding, text));
            }
            Record::Channel(c) => {
                let (name, encoding, text) =
                    self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                self.channels.insert(
                    c.id,
                    ScanChannel {
                        topic: c.topic,
                        schema_name: name,
                        schema_encoding: encoding,
                        schema_text: text,
                        message_encoding: c.message_encoding,
                        metadata: c.metadata,
                    },
                );
            }
            Record::Message { header, data } => {
                let Some(channel) = self.channels.get(&header.channel_id) else {
                    self.read.unknown_channel += 1;
                    return Flow::Continue;
                };
                self.read.saw_message(header.log_time);
                if self.stopped {
                    return Flow::Stop;
                }
                let message = ScanMessage {
                    channel,
                    log_time_ns: header.log_time,
                    data: &data,
                };
                if !visit(message) {
                    self.stopped = true;
                    return Flow::Stop;
                }
            }
            _ => {}
        }
        Flow::Continue
    }

    /// The complete records at the start of a torn uncompressed chunk (what rosbag2 and
    /// `rosbags` write by default): what the recorder wrote before the cut is used, counted as
    /// salvaged. A compressed chunk's tail cannot be checked and is not used.
    fn salvage(&mut self, body: &[u8], visit: &mut impl FnMut(ScanMessage<'_>) -> bool) {
        let Some(records) = uncompressed_records(body) else {
            return;
        };
        let mut rest = records;
        while rest.len() >= RECORD_HEAD as usize {
            let opcode = rest[0];
            let len = rest
                .get(1..9)
                .and_then(|b| b.try_into().ok())
                .map_or(u64::MAX, u64::from_le_bytes);
            let Some(data) = usize::try_from(len)
                .ok()
                .and_then(|len| rest.get(RECORD_HEAD as usize..RECORD_HEAD as usize + len))
            else {
                break;
            };
            let before = self.read.messages;
            if let Ok(record) = ::mcap::parse_record(opcode, data) {
                if let Flow::Stop = self.inner(record, visit) {
                    break;
                }
            }
            if let Some(d) = self.read.damage.last_mut() {
                d.salvaged += self.read.messages - before;
            }
            rest = &rest[RECORD_HEAD as usize + data.len()..];
        }
    }

    fn damaged(&mut self, offset: u64, bytes: u64, kind: DamageKind, span: Option<(u64, u64)>) {
        self.read.damage.push(BagDamage {
            offset,
            bytes,
            kind,
            messages: None,
            span_ns: span,
            salvaged: 0,
        });
    }

    fn torn(&mut self, offset: u64, size: u64, span: Option<(u64, u64)>) {
        self.damaged(offset, size - offset, DamageKind::Truncated, span);
    }
}

/// The chunk's message time span from the start of its body, if that much is there.
fn chunk_times(body: &[u8]) -> Option<(u64, u64)> {
    let word = |i: usize| {
        body.get(i..i + 8)
            .and_then(|b| b.try_into().ok())
            .map(u64::from_le_bytes)
    };
    Some((word(0)?, word(8)?))
}

/// The records field of an uncompressed chunk's (possibly torn) body; `None` when compressed.
fn uncompressed_records(body: &[u8]) -> Option<&[u8]> {
    let name_len = body
        .get(CHUNK_FIXED - 4..CHUNK_FIXED)
        .and_then(|b| b.try_into().ok())
        .map(u32::from_le_bytes)?;
    let name_end = CHUNK_FIXED.checked_add(usize::try_from(name_len).ok()?)?;
    if !body.get(CHUNK_FIXED..name_end)?.is_empty() {
        return None;
    }
    body.get(name_end + 8..)
}

/// Decompresses one chunk record (its 9-byte head and body), verifies its CRC before anything
/// is used, and hands each record inside to `f`.
fn unpack_chunk(
    head: &[u8],
    body: &[u8],
    mut f: impl FnMut(u8, &[u8]) -> bool,
) -> Result<(), McapError> {
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(uncompressed_limit(body));
    let mut reader = LinearReader::new_with_options(options);
    // The record's head, then its body, as the reader asks for them.
    let mut parts = [head, body];
    while let Some(event) = reader.next_event() {
        match event? {
            LinearReadEvent::ReadRequest(n) => {
                let part = parts.iter_mut().find(|p| !p.is_empty());
                let Some(part) = part else {
                    reader.notify_read(0);
                    continue;
                };
                let n = n.min(part.len());
                reader.insert(n).copy_from_slice(&part[..n]);
                *part = &part[n..];
                reader.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => {
                if !f(opcode, data) {
                    break;
                }
            }
        }
    }
    Ok(())
}

/// A bound on any record inside the chunk: its declared uncompressed size, capped so that a
/// damaged size field cannot ask for more memory than a chunk sensibly holds.
fn uncompressed_limit(body: &[u8]) -> usize {
    let declared = body
        .get(16..24)
        .and_then(|b| b.try_into().ok())
        .map_or(0, u64::from_le_bytes);
    let cap = (body.len() as u64).saturating_mul(64).max(1 << 20);
    usize::try_from(declared.min(cap)).unwrap_or(usize::MAX)
}

/// Reads up to `n` bytes of what remains of the file.
fn read_partial<R: Read>(file: &mut R, n: u64) -> io::Result<Vec<u8>> {
    let mut partial = Vec::new();
    file.take(n).read_to_end(&mut partial)?;
    Ok(partial)
}

/// Fills `buf` as far as the file allows; the number of bytes read.
fn read_up_to<R: Read>(file: &mut R, buf: &mut [u8]) -> io::Result<usize> {
    let mut have = 0;
    while have < buf.len() {
        match file.read(&mut buf[have..])? {
            0 => break,
            n => have += n,
        }
    }
    Ok(have)
}

/// The offset of the next chunk record at or after `from` whose header is self-consistent
/// (its length is its header plus its compressed size, a known compression, it ends within the
/// file), or `None`.
fn resync<R: Read + Seek>(file: &mut R, from: u64, size: u64) -> io::Result<Option<u64>> {
    let mut start = from;
    let mut window = vec![0u8; RESYNC_WINDOW + 64];
    while start < size {
        file.seek(SeekFrom::Start(start))?;
        let have = read_up_to(file, &mut window)?;
        for i in 0..have.min(RESYNC_WINDOW) {
            if window[i] == op::CHUNK && plausible_chunk(&window[i..have], start + i as u64, size) {
                return Ok(Some(start + i as u64));
            }
        }
        start += RESYNC_WINDOW as u64;
    }
    Ok(None)
}

fn plausible_chunk(bytes: &[u8], at: u64, size: u64) -> bool {
    let u64_at = |i: usize| {
        bytes
            .get(i..i + 8)
            .and_then(|b| b.try_into().ok())
            .map(u64::from_le_bytes)
    };
    let Some(len) = u64_at(1) else { return false };
    let body = RECORD_HEAD as usize;
    let Some(name_len) = bytes
        .get(body + CHUNK_FIXED - 4..body + CHUNK_FIXED)
        .and_then(|b| b.try_into().ok())
        .map(u32::from_le_bytes)
    else {
        return false;
    };
    let name_at = body + CHUNK_FIXED;
    let Some(name) = bytes.get(name_at..name_at + name_len as usize) else {
        return false;
    };
    let known = matches!(name, b"" | b"zstd" | b"lz4");
    let Some(compressed) = u64_at(name_at + name_len as usize) else {
        return false;
    };
    let header = (CHUNK_FIXED + name_len as usize + 8) as u64;
    known
        && header.checked_add(compressed) == Some(len)
        && at.saturating_add(RECORD_HEAD).saturating_add(len) <= size
}

#[cfg(test)]
#[path = "mcap_scan_tests.rs"]
mod tests;
