//! The LAZ chunk table: where each chunk of compressed points starts and how many points it
//! holds, checked against the header and the file before it is trusted.
//!
//! Layout (LASzip): at the start of the point data an `i64` gives the table's offset (or, from
//! writers that cannot seek back, `-1`, with the offset in the file's last 8 bytes instead); the
//! chunks follow the offset back to back, then the table: `u32` version, `u32` chunk count, and
//! the arithmetic-coded byte count (and, for variable-size chunks, point count) of each chunk.

use super::Place;
use laz::laszip::ChunkTable;
use laz::LazVlr;
use std::io::{Read, Seek, SeekFrom};

/// One chunk of compressed points, as the table places it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct ChunkSpan {
    /// Byte offset of the chunk's start in the file.
    pub offset: u64,
    /// Compressed bytes of the chunk.
    pub bytes: u64,
    /// Points the chunk holds.
    pub points: u64,
    /// 0-based index of its first point in the file.
    pub first_point: u64,
}

/// Why the chunk table cannot be used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct TableProblem {
    /// Where the table is or should be (the start of the point data when unknown).
    pub offset: u64,
    /// What is wrong.
    pub reason: String,
    /// The table lies past the end of the file: the file is evidently truncated, so the data
    /// before the end can be trusted.
    pub truncated: bool,
}

/// Reads and checks the chunk table of the LAZ point data at `at`.
pub(super) fn read_chunk_table<R: Read + Seek>(
    read: &mut R,
    vlr: &LazVlr,
    at: &Place,
) -> Result<Vec<ChunkSpan>, TableProblem> {
    let problem = |offset: u64, reason: String| TableProblem {
        offset,
        reason,
        truncated: false,
    };
    let chunks_start = at.data_start + 8;
    if chunks_start > at.file_len {
        return Err(TableProblem {
            offset: at.data_start,
            reason: format!(
                "the file ends at byte {}, before the chunk table's offset",
                at.file_len
            ),
            truncated: true,
        });
    }
    let io = |offset: u64| move |e: std::io::Error| problem(offset, format!("cannot read: {e}"));
    let table_at = table_offset(read, at).map_err(io(at.data_start))??;
    if table_at.checked_add(8).is_none_or(|end| end > at.file_len) {
        return Err(TableProblem {
            offset: table_at,
            reason: format!(
                "the table should start at byte {table_at}, but the file ends at byte {} \
                 (truncated)",
                at.file_len
            ),
            truncated: true,
        });
    }
    if table_at < chunks_start {
        return Err(problem(
            table_at,
            format!("the table's offset lies before the chunks' start, byte {chunks_start}"),
        ));
    }
    read.seek(SeekFrom::Start(table_at + 4))
        .map_err(io(table_at))?;
    let count = u64::from(u32::from_le_bytes(read_array(read).map_err(io(table_at))?));
    let variable = vlr.uses_variable_size_chunks();
    let room = table_at - chunks_start;
    let fixed = u64::from(vlr.chunk_size()).max(1);
    if variable {
        let most = at.declared.min(room / vlr.items_size().max(1));
        if count > most || (count == 0) != (at.declared == 0) {
            return Err(problem(
                table_at,
                format!(
                "it lists {count} chunks; {} points in {room} bytes of chunks allow 1 to {most}",
                at.declared
            ),
            ));
        }
    } else if count != at.declared.div_ceil(fixed) {
        return Err(problem(
            table_at,
            format!(
                "it lists {count} chunks, but the header's {} points in chunks of {fixed} need {}",
                at.declared,
                at.declared.div_ceil(fixed)
            ),
        ));
    }
    read.seek(SeekFrom::Start(table_at)).map_err(io(table_at))?;
    let decoded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        ChunkTable::read(&mut *read, variable)
    }));
    let table = match decoded {
        Ok(Ok(table)) => table,
        Ok(Err(e)) => return Err(problem(table_at, format!("cannot decode it: {e}"))),
        Err(panic) => {
            let what = super::panic_text(panic.as_ref());
            return Err(problem(table_at, format!("its decoder panicked: {what}")));
        }
    };
    let mut spans = Vec::with_capacity(table.len());
    let (mut offset, mut first_point) = (chunks_start, 0u64);
    for (index, entry) in table.as_ref().iter().enumerate() {
        let points = if variable {
            entry.point_count
        } else {
            fixed.min(at.declared.saturating_sub(first_point))
        };
        let next = offset.checked_add(entry.byte_count);
        let next_point = first_point.checked_add(points);
        let (Some(next), Some(next_point)) = (next, next_point) else {
            return Err(problem(table_at, format!("entry {index} overflows")));
        };
        if points == 0 || entry.byte_count == 0 {
            return Err(problem(
                table_at,
                format!(
                    "entry {index} gives {points} points in {} bytes",
                    entry.byte_count
                ),
            ));
        }
        spans.push(ChunkSpan {
            offset,
            bytes: entry.byte_count,
            points,
            first_point,
        });
        (offset, first_point) = (next, next_point);
    }
    if offset != table_at {
        return Err(problem(
            table_at,
            format!(
            "its chunk sizes add up to {} bytes, but the chunks fill the {room} bytes from byte \
             {chunks_start} to the table",
            offset - chunks_start
        ),
        ));
    }
    if first_point != at.declared {
        return Err(problem(
            table_at,
            format!(
                "its chunks hold {first_point} points, the header declares {}",
                at.declared
            ),
        ));
    }
    Ok(spans)
}

/// The table's offset: the `i64` at the start of the point data, else the file's last 8 bytes.
fn table_offset<R: Read + Seek>(
    read: &mut R,
    at: &Place,
) -> std::io::Result<Result<u64, TableProblem>> {
    let after = |offset: i64| u64::try_from(offset).ok().filter(|&o| o > at.data_start);
    read.seek(SeekFrom::Start(at.data_start))?;
    let first = i64::from_le_bytes(read_array(read)?);
    if let Some(offset) = after(first) {
        return Ok(Ok(offset));
    }
    read.seek(SeekFrom::End(-8))?;
    let last = i64::from_le_bytes(read_array(read)?);
    Ok(after(last).ok_or_else(|| TableProblem {
        offset: at.data_start,
        reason: format!(
            "no chunk table: its offset at byte {} reads {first}, and the file's last 8 bytes \
             ({last}) do not point to one either",
            at.data_start
        ),
        truncated: false,
    }))
}

/// `N` bytes from `read`.
pub(super) fn read_array<const N: usize, R: Read>(read: &mut R) -> std::io::Result<[u8; N]> {
    let mut bytes = [0u8; N];
    read.read_exact(&mut bytes)?;
    Ok(bytes)
}
