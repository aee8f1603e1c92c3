//! The on-disk format: segment files of length-prefixed, CRC-checked records, and the cursor file.
//!
//! A record is `len u32 | crc u32 | seq u64 | flags u8 | payload[len]` (little endian); the CRC-32 covers
//! `seq`, `flags` and the payload. Segments are `<id:020>.seg`, appended only; the cursor `cursor` holds
//! `magic "STQ2" | next_seq u64 | oldest_held_seq u64 | stream_id u64 | crc u32` and is replaced by rename
//! (a 24-byte `STQ1` cursor, without `stream_id`, is still read).

use super::crc::Crc32;
use super::QueueError;
use std::fs::{self, File};
use std::io::{BufReader, Read, Write};
use std::path::{Path, PathBuf};

/// Bytes before a record's payload.
pub(crate) const HEADER: u64 = 17;
/// Larger records are taken for corruption.
const MAX_PAYLOAD: u32 = 256 << 20;
/// Record flag: the frame is analytics-critical.
pub(crate) const FLAG_CRITICAL: u8 = 1;
const CURSOR_MAGIC: &[u8; 4] = b"STQ2";
/// The cursor before the stream id (24 bytes): still read, rewritten as `STQ2` with a new stream.
const CURSOR_MAGIC_V1: &[u8; 4] = b"STQ1";
const CURSOR_NAME: &str = "cursor";

fn io(path: &Path, e: std::io::Error) -> QueueError {
    QueueError::Io {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// The path of segment `id` in `dir`.
pub(crate) fn segment_path(dir: &Path, id: u64) -> PathBuf {
    dir.join(format!("{id:020}.seg"))
}

/// Segment ids present in `dir`, ascending.
pub(crate) fn list_segments(dir: &Path) -> Result<Vec<u64>, QueueError> {
    let mut ids = Vec::new();
    for entry in fs::read_dir(dir).map_err(|e| io(dir, e))? {
        let entry = entry.map_err(|e| io(dir, e))?;
        let name = entry.file_name();
        let id = name
            .to_str()
            .and_then(|n| n.strip_suffix(".seg"))
            .and_then(|n| n.parse::<u64>().ok());
        if let Some(id) = id {
            ids.push(id);
        }
    }
    ids.sort_unstable();
    Ok(ids)
}

/// Encodes one record.
pub(crate) fn encode_record(seq: u64, flags: u8, payload: &[u8]) -> Vec<u8> {
    let crc = Crc32::new()
        .update(&seq.to_le_bytes())
        .update(&[flags])
        .update(payload)
        .finish();
    let mut out = Vec::with_capacity(HEADER as usize + payload.len());
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(&crc.to_le_bytes());
    out.extend_from_slice(&seq.to_le_bytes());
    out.push(flags);
    out.extend_from_slice(payload);
    out
}

/// A record found by [`scan`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Found {
    pub seq: u64,
    pub flags: u8,
    /// Offset of the record's header in the segment.
    pub offset: u64,
    pub payload_len: u32,
}

/// What [`scan`] read: the good records, and where the first bad one starts (if any).
#[derive(Debug)]
pub(crate) struct Scan {
    pub records: Vec<Found>,
    /// Length of the valid prefix; the file is longer when a torn or corrupt record follows.
    pub valid_len: u64,
    pub file_len: u64,
}

/// Reads every record of a segment up to the end or the first torn or corrupt one.
pub(crate) fn scan(path: &Path) -> Result<Scan, QueueError> {
    let file = File::open(path).map_err(|e| io(path, e))?;
    let file_len = file.metadata().map_err(|e| io(path, e))?.len();
    let mut reader = BufReader::new(file);
    let mut records = Vec::new();
    let mut offset = 0u64;
    let mut payload = Vec::new();
    loop {
        let mut header = [0u8; HEADER as usize];
        if file_len - offset < HEADER || reader.read_exact(&mut header).is_err() {
            break;
        }
        let word =
            |i: usize| u32::from_le_bytes([header[i], header[i + 1], header[i + 2], header[i + 3]]);
        let (len, crc) = (word(0), word(4));
        let mut seq_bytes = [0u8; 8];
        seq_bytes.copy_from_slice(&header[8..16]);
        let flags = header[16];
        if len > MAX_PAYLOAD || file_len - offset - HEADER < u64::from(len) {
            break;
        }
        payload.resize(len as usize, 0);
        if reader.read_exact(&mut payload).is_err() {
            break;
        }
        let found = Crc32::new()
            .update(&seq_bytes)
            .update(&[flags])
            .update(&payload)
            .finish();
        if found != crc {
            break;
        }
        records.push(Found {
            seq: u64::from_le_bytes(seq_bytes),
            flags,
            offset,
            payload_len: len,
        });
        offset += HEADER + u64::from(len);
    }
    Ok(Scan {
        records,
        valid_len: offset,
        file_len,
    })
}

/// Reads the payload of the record at `offset`, checking its CRC and seq.
pub(crate) fn read_record(path: &Path, offset: u64, seq: u64) -> Result<Vec<u8>, QueueError> {
    use std::io::{Seek, SeekFrom};
    let corrupt = |reason: &str| QueueError::Corrupt {
        path: path.to_path_buf(),
        offset,
        reason: reason.to_string(),
    };
    let mut file = File::open(path).map_err(|e| io(path, e))?;
    file.seek(SeekFrom::Start(offset))
        .map_err(|e| io(path, e))?;
    let mut header = [0u8; HEADER as usize];
    file.read_exact(&mut header)
        .map_err(|_| corrupt("short header"))?;
    let len = u32::from_le_bytes([header[0], header[1], header[2], header[3]]);
    let crc = u32::from_le_bytes([header[4], header[5], header[6], header[7]]);
    if len > MAX_PAYLOAD {
        return Err(corrupt("length out of range"));
    }
    let mut payload = vec![0u8; len as usize];
    file.read_exact(&mut payload)
        .map_err(|_| corrupt("short payload"))?;
    let found = Crc32::new()
        .update(&header[8..17])
        .update(&payload)
        .finish();
    if found != crc || header[8..16] != seq.to_le_bytes() {
        return Err(corrupt("CRC or seq mismatch"));
    }
    Ok(payload)
}

/// The cursor: what must survive even when every segment has been deleted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct Cursor {
    /// The seq the next frame gets.
    pub next_seq: u64,
    /// Every seq below this is acknowledged or dropped.
    pub oldest_held_seq: u64,
    /// The queue's stream (`CloudFrame.stream_id`); 0 in a cursor written before there was one.
    pub stream_id: u64,
}

/// Reads the cursor of `dir`: `Ok(None)` when there is none, `Err` when it is corrupt.
pub(crate) fn read_cursor(dir: &Path) -> Result<Option<Cursor>, QueueError> {
    let path = dir.join(CURSOR_NAME);
    let bytes = match fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(&path, e)),
    };
    let corrupt = || QueueError::Corrupt {
        path: path.clone(),
        offset: 0,
        reason: format!("cursor of {} bytes is not valid", bytes.len()),
    };
    let len = match bytes.get(..4) {
        Some(m) if m == CURSOR_MAGIC => 32,
        Some(m) if m == CURSOR_MAGIC_V1 => 24,
        _ => return Err(corrupt()),
    };
    if bytes.len() != len {
        return Err(corrupt());
    }
    let crc = Crc32::new().update(&bytes[..len - 4]).finish();
    let word = |i: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&bytes[i..i + 8]);
        u64::from_le_bytes(b)
    };
    if crc.to_le_bytes()[..] != bytes[len - 4..] {
        return Err(corrupt());
    }
    Ok(Some(Cursor {
        next_seq: word(4),
        oldest_held_seq: word(12),
        stream_id: if len == 32 { word(20) } else { 0 },
    }))
}

/// Replaces the cursor of `dir` atomically (temporary file + rename); `durable` also fsyncs file and dir.
pub(crate) fn write_cursor(dir: &Path, cursor: Cursor, durable: bool) -> Result<(), QueueError> {
    let mut bytes = Vec::with_capacity(32);
    bytes.extend_from_slice(CURSOR_MAGIC);
    bytes.extend_from_slice(&cursor.next_seq.to_le_bytes());
    bytes.extend_from_slice(&cursor.oldest_held_seq.to_le_bytes());
    bytes.extend_from_slice(&cursor.stream_id.to_le_bytes());
    let crc = Crc32::new().update(&bytes).finish();
    bytes.extend_from_slice(&crc.to_le_bytes());
    let tmp = dir.join(".cursor.tmp");
    let mut file = File::create(&tmp).map_err(|e| io(&tmp, e))?;
    file.write_all(&bytes).map_err(|e| io(&tmp, e))?;
    if durable {
        file.sync_all().map_err(|e| io(&tmp, e))?;
    }
    drop(file);
    let path = dir.join(CURSOR_NAME);
    fs::rename(&tmp, &path).map_err(|e| io(&path, e))?;
    if durable {
        sync_dir(dir)?;
    }
    Ok(())
}

/// fsyncs a directory, so renames and deletions in it are durable.
pub(crate) fn sync_dir(dir: &Path) -> Result<(), QueueError> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| io(dir, e))
}
