//! LAZ decoded chunk by chunk, so a corrupt chunk costs its own points and not the file.
//!
//! LASzip compresses points in chunks that each start a fresh arithmetic decoder; the chunk
//! table says where each starts. Every chunk is read from its own offset and decoded alone
//! (its bytes followed by a one-entry chunk table, so the decoder cannot run into the next
//! chunk). A chunk fails when the decoder errs or panics, or when it ends anywhere but at the
//! chunk's last byte (an intact chunk is consumed exactly; a corrupt one desynchronises the
//! arithmetic decoder). A failed chunk's points are dropped and counted in the damage report;
//! if every chunk fails the file is an error. Without a usable table the points are decoded
//! sequentially (`sequential.rs`).

use super::chunk_table::{read_chunk_table, ChunkSpan};
use super::{panic_text, sequential, Place, Sink, BATCH};
use crate::{ChunkLoss, CloudDamage, FormatError};
use laz::laszip::{ChunkTable, ChunkTableEntry};
use laz::{LasZipDecompressor, LazVlr};
use std::io::{Cursor, Read, Seek, SeekFrom};

/// LASzip's compressor kinds, as the laszip VLR's first `u16` gives them.
const POINT_WISE: u16 = 1;

/// Reads the LAZ point data at `at` into `sink`; `Some` report when points were lost or the
/// chunk table was unusable.
pub(super) fn read_laz<R: Read + Seek + Send + Sync>(
    read: &mut R,
    header: &::las::Header,
    at: &Place,
    sink: &mut Sink,
) -> Result<Option<CloudDamage>, FormatError> {
    let vlr = header.laz_vlr()?;
    let record_len = u64::from(header.point_format().len());
    if vlr.items_size() != record_len {
        return Err(FormatError::Decompress {
            reason: format!(
                "the laszip VLR describes {}-byte points, the header's point format {} has {}",
                vlr.items_size(),
                header.point_format(),
                record_len
            ),
        });
    }
    let compressor = header
        .vlrs()
        .iter()
        .find(|v| ::las::laz::is_laszip_vlr(v))
        .and_then(|v| v.data.get(..2))
        .map_or(0, |b| u16::from_le_bytes([b[0], b[1]]));
    if compressor == POINT_WISE {
        // One stream of points, no chunks and no table.
        return sequential::read_sequential(read, &vlr, at, None, sink);
    }
    let spans = match read_chunk_table(read, &vlr, at) {
        Ok(spans) => spans,
        Err(problem) => return sequential::read_sequential(read, &vlr, at, Some(problem), sink),
    };
    let mut lost = Vec::new();
    for (chunk, span) in spans.iter().enumerate() {
        if let Err(reason) = decode_chunk(read, span, &vlr, sink) {
            lost.push(ChunkLoss {
                chunk,
                offset: Some(span.offset),
                first_point: span.first_point,
                points: span.points,
                reason: format!(
                    "expected {} points in {} bytes; {reason}",
                    span.points, span.bytes
                ),
            });
        }
    }
    if let (Some(first), true) = (lost.first(), !spans.is_empty() && lost.len() == spans.len()) {
        return Err(FormatError::LazChunk {
            chunk: first.chunk,
            offset: first.offset.unwrap_or(at.data_start),
            reason: format!(
                "every one of the {} chunks failed to decode; this one: {}",
                spans.len(),
                first.reason
            ),
        });
    }
    Ok((!lost.is_empty()).then(|| CloudDamage::new(lost, Some(spans.len()), None)))
}

/// Decodes one chunk alone into `sink`; on failure `sink` is left as it was.
fn decode_chunk<R: Read + Seek>(
    read: &mut R,
    span: &ChunkSpan,
    vlr: &LazVlr,
    sink: &mut Sink,
) -> Result<(), String> {
    let len = usize::try_from(span.bytes).map_err(|_| "too large to hold".to_owned())?;
    let mut stream = Vec::with_capacity(len + 32);
    stream.extend_from_slice(&(8 + len as i64).to_le_bytes());
    stream.resize(8 + len, 0);
    read.seek(SeekFrom::Start(span.offset))
        .and_then(|_| read.read_exact(&mut stream[8..]))
        .map_err(|e| format!("cannot read the chunk's bytes: {e}"))?;
    let mut table = ChunkTable::with_capacity(1);
    table.push(ChunkTableEntry {
        point_count: span.points,
        byte_count: span.bytes,
    });
    table
        .write_to(&mut stream, vlr)
        .map_err(|e| format!("cannot frame the chunk: {e}"))?;
    let end = 8 + span.bytes;
    let mark = sink.len();
    let decoded = LasZipDecompressor::new(Cursor::new(stream), vlr.clone())
        .map_err(|e| format!("the decoder refused the chunk: {e}"))
        .and_then(|mut decompressor| {
            decode_points(&mut decompressor, span.points, sink).map_err(|stop| {
                let what = if stop.ran_out {
                    "the decoder ran past the chunk's end".to_owned()
                } else {
                    stop.what
                };
                format!("at point {}: {what} (the chunk is corrupt)", stop.point)
            })?;
            // An intact chunk is consumed exactly; a corrupt one desynchronises the decoder.
            let used = decompressor.get_mut().position();
            match used.cmp(&end) {
                std::cmp::Ordering::Equal => Ok(()),
                std::cmp::Ordering::Greater => Err(format!(
                    "the decoder read {} bytes past the chunk's end (the chunk is corrupt)",
                    used - end
                )),
                std::cmp::Ordering::Less => Err(format!(
                    "the decoder used only {} of the chunk's bytes (the chunk is corrupt)",
                    used.saturating_sub(8)
                )),
            }
        });
    if decoded.is_err() {
        sink.truncate(mark);
    }
    decoded
}

/// Why decoding stopped: at which point of the run, and what happened.
pub(super) struct Stop {
    /// 0-based index, within the run, of the point that failed.
    pub point: u64,
    /// What happened, e.g. "the decoder panicked: ...".
    pub what: String,
    /// The decoder ran out of bytes (the data ended or, in a chunk, it read past the end).
    pub ran_out: bool,
}

/// Decodes `points` points from `decompressor` into `sink`, in batches, catching panics.
///
/// On failure the points of this call may be partly in `sink`; the caller truncates.
pub(super) fn decode_points<R: Read + Seek + Send + Sync>(
    decompressor: &mut LasZipDecompressor<'_, R>,
    points: u64,
    sink: &mut Sink,
) -> Result<(), Stop> {
    let record_len = decompressor.vlr().items_size();
    let mut done = 0;
    while done < points {
        let n = (points - done).min(BATCH);
        // n <= BATCH and record_len <= u16::MAX, so this fits.
        let mut records = vec![0u8; (n * record_len) as usize];
        let mut in_batch = 0u64;
        let decoded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            for record in records.chunks_exact_mut(record_len as usize) {
                decompressor.decompress_one(record)?;
                in_batch += 1;
            }
            Ok::<_, std::io::Error>(())
        }));
        let stop = |what: String, ran_out: bool| Stop {
            point: done + in_batch,
            what,
            ran_out,
        };
        match decoded {
            Ok(Ok(())) => {}
            Ok(Err(e)) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                return Err(stop(format!("the decoder ran out of data ({e})"), true))
            }
            Ok(Err(e)) => return Err(stop(format!("the decoder failed: {e}"), false)),
            Err(panic) => {
                let what = format!("the decoder panicked: {}", panic_text(panic.as_ref()));
                return Err(stop(what, false));
            }
        }
        if let Err(e) = sink.push(records) {
            return Err(stop(
                format!("the decoded records are unreadable: {e}"),
                false,
            ));
        }
        done += n;
    }
    Ok(())
}
