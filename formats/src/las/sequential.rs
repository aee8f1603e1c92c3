//! LAZ decoded front to back, for point data without a usable chunk table (or, for the oldest
//! LASzip files, without chunks at all).
//!
//! Chunks of a fixed size are still decoded one at a time, counting where each starts: a
//! decoder that errs or panics in chunk `k` ends the reading, because without the table the
//! start of chunk `k + 1` is unknown. When the file is evidently truncated (the table's offset
//! lies past its end) the earlier chunks are intact and kept, and chunk `k` onwards are
//! reported lost; otherwise the failure is a [`FormatError::LazChunk`] naming chunk `k`. With
//! chunks of variable size the boundaries are unknown and a failure is a
//! [`FormatError::LazPoint`].

use super::chunk_table::TableProblem;
use super::laz_chunks::decode_points;
use super::{Place, Sink, BATCH};
use crate::{ChunkLoss, CloudDamage, FormatError};
use laz::{LasZipDecompressor, LazVlr};
use std::io::{Read, Seek, SeekFrom};

/// Decodes the point data at `at` from its start; `problem` is why the chunk table was not used
/// (`None` for point-wise data, which has none).
pub(super) fn read_sequential<R: Read + Seek + Send + Sync>(
    read: &mut R,
    vlr: &LazVlr,
    at: &Place,
    problem: Option<TableProblem>,
    sink: &mut Sink,
) -> Result<Option<CloudDamage>, FormatError> {
    let table_offset = problem.as_ref().map_or(at.data_start, |p| p.offset);
    let why = problem.as_ref().map(|p| p.reason.clone());
    let chunked = problem.is_some();
    let fixed = (chunked && !vlr.uses_variable_size_chunks()).then(|| u64::from(vlr.chunk_size()));
    let located = |point: u64, offset: u64, reason: String| FormatError::LazPoint {
        point,
        offset,
        reason: match &why {
            Some(why) => format!("{reason} (no usable chunk table: {why})"),
            None => reason,
        },
    };
    read.seek(SeekFrom::Start(at.data_start))
        .map_err(::las::Error::from)?;
    // Chunked data starts with the table's offset, which the decoder reads itself: it finds a
    // zero there (no table), fails to seek to the end, and skips the real offset.
    let prefix = if chunked { 8 } else { 0 };
    let stream = Forward {
        inner: read,
        prefix,
        pos: 0,
    };
    let mut decompressor = match LasZipDecompressor::new(stream, vlr.clone()) {
        Ok(decompressor) => decompressor,
        Err(e) if vlr.uses_variable_size_chunks() && chunked => {
            return Err(FormatError::LazChunkTable {
                offset: table_offset,
                reason: format!(
                    "{}; chunks of variable size cannot be decoded without it ({e})",
                    why.unwrap_or_default()
                ),
            })
        }
        Err(e) => {
            return Err(located(
                0,
                at.data_start,
                format!("the decoder refused it: {e}"),
            ))
        }
    };
    let step = fixed.unwrap_or(BATCH).max(1);
    let chunk_count = fixed.map(|size| at.declared.div_ceil(size.max(1)));
    let (mut done, mut index) = (0u64, 0usize);
    while done < at.declared {
        let n = step.min(at.declared - done);
        let start = at.data_start + decompressor.get().pos - prefix;
        let mark = sink.len();
        let Err(stop) = decode_points(&mut decompressor, n, sink) else {
            done += n;
            index += 1;
            continue;
        };
        sink.truncate(mark);
        let stopped = at.data_start + decompressor.get().pos.saturating_sub(prefix);
        let truncated = problem.as_ref().is_some_and(|p| p.truncated);
        return match (fixed, truncated && index > 0) {
            (Some(size), true) => {
                let lost = lost_chunks(index, start, done, size, at, stop.point);
                let count = chunk_count.and_then(|c| usize::try_from(c).ok());
                Ok(Some(CloudDamage::new(lost, count, why)))
            }
            (Some(_), false) if truncated => Err(FormatError::LazChunk {
                chunk: index,
                offset: start,
                reason: format!(
                    "expected {n} points; the file ends at byte {} inside this first chunk \
                     (decoding stopped at its point {}), so no points are left ({})",
                    at.file_len,
                    stop.point,
                    why.as_deref().unwrap_or_default()
                ),
            }),
            (Some(_), false) => Err(FormatError::LazChunk {
                chunk: index,
                offset: start,
                reason: format!(
                    "expected {n} points; decoding stopped at point {} at byte {stopped}: {}; \
                     without a usable chunk table ({}) {}the chunks after this one cannot be found",
                    stop.point,
                    stop.what,
                    why.as_deref().unwrap_or_default(),
                    if index > 0 {
                        "chunk ends are not checked, so the damage may lie in an earlier chunk, \
                         and "
                    } else {
                        ""
                    }
                ),
            }),
            (None, _) => Err(located(done + stop.point, stopped, stop.what)),
        };
    }
    Ok(why.map(|why| {
        let count = chunk_count.and_then(|c| usize::try_from(c).ok());
        CloudDamage::new(Vec::new(), count, Some(why))
    }))
}

/// Chunk `first` (starting at byte `start`, point `done`; decoding stopped at its point
/// `stopped`) and every chunk after it, lost to the end of the file.
fn lost_chunks(
    first: usize,
    start: u64,
    done: u64,
    size: u64,
    at: &Place,
    stopped: u64,
) -> Vec<ChunkLoss> {
    let mut lost = Vec::new();
    let mut first_point = done;
    while first_point < at.declared {
        let points = size.min(at.declared - first_point);
        let chunk = first + lost.len();
        lost.push(ChunkLoss {
            chunk,
            offset: (chunk == first).then_some(start),
            first_point,
            points,
            reason: if chunk == first {
                format!(
                    "expected {points} points; the file ends at byte {} inside this chunk \
                     (decoding stopped at its point {stopped})",
                    at.file_len
                )
            } else {
                format!(
                    "expected {points} points; the file ends at byte {} before this chunk",
                    at.file_len
                )
            },
        });
        first_point += points;
    }
    lost
}

/// A stream that can be read forward but not seeked (only its position asked), after
/// `prefix` zero bytes; it steers the decoder onto its path for data without a chunk table.
struct Forward<R> {
    inner: R,
    prefix: u64,
    pos: u64,
}

impl<R: Read> Read for Forward<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = if self.pos < self.prefix {
            let zeros = buf.len().min((self.prefix - self.pos) as usize);
            buf[..zeros].fill(0);
            zeros
        } else {
            self.inner.read(buf)?
        };
        self.pos += n as u64;
        Ok(n)
    }
}

impl<R> Seek for Forward<R> {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        match to {
            SeekFrom::Current(0) => Ok(self.pos),
            _ => Err(std::io::Error::new(
                std::io::ErrorKind::Unsupported,
                "no seeking in LAZ data without a usable chunk table",
            )),
        }
    }
}
