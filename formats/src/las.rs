//! LAS and LAZ reading: the header through the [`las`](https://docs.rs/las) crate, LAZ points
//! through the [`laz`](https://docs.rs/laz) decoder under it, chunk by chunk.
//!
//! Points are read with the header's scale and offset applied, then stored as `f32` relative to
//! [`LoadedCloud::origin`] = the header's minimum bounds floored to whole units, so that large
//! projected coordinates keep millimetre resolution. Coordinates stay in the file's linear units
//! (LAS files are often in feet); [`LoadedCloud::units`] says which, when the CRS tells.
//!
//! CRS: the WKT VLR (`LASF_Projection`, record 2112) as text if present; otherwise, if GeoTIFF
//! keys (record 34735) exist, a one-line summary such as
//! `"GeoTIFF keys present: 12 keys, ProjectedCSTypeGeoKey EPSG:2992"`; otherwise `None`.
//! Units are best-effort: the last linear `UNIT[...]` of the WKT, else GeoTIFF
//! `ProjLinearUnitsGeoKey` (3076); unrecognised names are passed through as written.
//!
//! Damage: uncompressed point data shorter than the header's count is a
//! [`FormatError::PointsTruncated`]. LAZ is decoded one chunk at a time from where the chunk
//! table puts it, so a chunk that fails (a decoder error or panic, or the decoder leaving the
//! chunk's bytes) is skipped and reported in [`LoadedCloud::damage`]. Without a usable chunk
//! table (a truncated file loses it: it is written last) the points are decoded sequentially;
//! a failing chunk then ends the reading, with the earlier chunks kept when the file is
//! evidently truncated, and a located error otherwise.

mod chunk_table;
mod crs;
mod laz_chunks;
mod sequential;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_damage;
#[cfg(test)]
mod tests_rechunk;

use crate::{Format, FormatError, LoadedCloud};
use sitetwin_core::PointCloud;
use std::io::{Read, Seek, SeekFrom};

/// Points decoded per call, so a lying header cannot force a huge allocation.
const BATCH: u64 = 1 << 16;

/// Reads a whole LAS or LAZ stream; LAZ is detected from the header, not from a file name.
///
/// A panic inside the `las`/`laz` decoders on corrupt data is caught: in a LAZ chunk it costs
/// that chunk, elsewhere it is reported as [`FormatError::Decompress`].
pub fn read_las<R: Read + Seek + Send + Sync + 'static>(
    read: R,
) -> Result<LoadedCloud, FormatError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read_las_inner(read))).unwrap_or_else(
        |panic| {
            Err(FormatError::Decompress {
                reason: format!(
                    "LAS/LAZ decoder failed on corrupt data: {}",
                    panic_text(panic.as_ref())
                ),
            })
        },
    )
}

/// The message of a caught panic.
fn panic_text(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
        .unwrap_or_else(|| "unknown panic".to_owned())
}

fn read_las_inner<R: Read + Seek + Send + Sync>(mut read: R) -> Result<LoadedCloud, FormatError> {
    let header = ::las::Header::new(&mut read)?;
    let data_start = read.stream_position().map_err(::las::Error::from)?;
    let file_len = read.seek(SeekFrom::End(0)).map_err(::las::Error::from)?;
    let declared = header.number_of_points();
    let min = header.bounds().min;
    let origin = [min.x, min.y, min.z].map(|m| if m.is_finite() { m.floor() } else { 0.0 });
    let (crs, units) = crs::crs_and_units(&header);
    let epsg = crs::epsg_of(&header);
    let mut sink = Sink::new(&header, origin);
    let at = Place {
        data_start,
        file_len,
        declared,
    };
    let (format, damage) = if header.point_format().is_compressed {
        let damage = laz_chunks::read_laz(&mut read, &header, &at, &mut sink)?;
        (Format::Laz, damage)
    } else {
        read_uncompressed(&mut read, &header, &at, &mut sink)?;
        (Format::Las, None)
    };
    // Read plus lost must be what the header declares.
    let lost = damage.as_ref().map_or(0, |d| d.points_lost);
    let found = (sink.len() as u64).saturating_add(lost);
    let declared = usize::try_from(declared).unwrap_or(usize::MAX);
    if found != at.declared {
        return Err(FormatError::CountMismatch {
            expected: declared,
            got: usize::try_from(found).unwrap_or(usize::MAX),
        });
    }
    Ok(LoadedCloud {
        cloud: PointCloud {
            xyz: sink.xyz,
            intensity: Some(sink.intensity),
        },
        format,
        crs,
        epsg,
        source_point_count: declared,
        origin,
        units,
        damage,
    })
}

/// Where the point data is: its first byte, the file's length and the header's point count.
struct Place {
    data_start: u64,
    file_len: u64,
    declared: u64,
}

/// Uncompressed point records, after checking that the file holds all of them.
fn read_uncompressed<R: Read + Seek>(
    read: &mut R,
    header: &::las::Header,
    at: &Place,
    sink: &mut Sink,
) -> Result<(), FormatError> {
    let record_len = u64::from(header.point_format().len()).max(1);
    let got_bytes = at.file_len.saturating_sub(at.data_start);
    let expected_bytes = at.declared.checked_mul(record_len);
    if expected_bytes.is_none_or(|need| need > got_bytes) {
        return Err(FormatError::PointsTruncated {
            declared: at.declared,
            complete: got_bytes / record_len,
            expected_bytes: expected_bytes.unwrap_or(u64::MAX),
            got_bytes,
            data_offset: at.data_start,
        });
    }
    read.seek(SeekFrom::Start(at.data_start))
        .map_err(::las::Error::from)?;
    let mut left = at.declared;
    while left > 0 {
        let n = left.min(BATCH);
        // n <= BATCH and record_len <= u16::MAX, so this fits.
        let mut records = vec![0u8; (n * record_len) as usize];
        read.read_exact(&mut records).map_err(::las::Error::from)?;
        sink.push(records)?;
        left -= n;
    }
    Ok(())
}

/// The points decoded so far, converted as they arrive (`xyz` relative to the origin).
struct Sink {
    builder: ::las::PointDataBuilder,
    origin: [f64; 3],
    xyz: Vec<[f32; 3]>,
    intensity: Vec<f32>,
}

impl Sink {
    fn new(header: &::las::Header, origin: [f64; 3]) -> Self {
        Sink {
            builder: ::las::PointDataBuilder::new().for_header(header),
            origin,
            xyz: Vec::new(),
            intensity: Vec::new(),
        }
    }

    /// Appends whole point records in the header's format.
    fn push(&mut self, records: Vec<u8>) -> Result<(), ::las::Error> {
        let data = self.builder.clone().build_from_bytes(records)?;
        let origin = self.origin;
        let world = data.x().zip(data.y()).zip(data.z());
        self.xyz.extend(world.map(|((x, y), z)| {
            [
                (x - origin[0]) as f32,
                (y - origin[1]) as f32,
                (z - origin[2]) as f32,
            ]
        }));
        self.intensity.extend(data.intensity().map(f32::from));
        Ok(())
    }

    /// Points held.
    fn len(&self) -> usize {
        self.xyz.len()
    }

    /// Drops the points after the first `len` (those of a chunk that failed).
    fn truncate(&mut self, len: usize) {
        self.xyz.truncate(len);
        self.intensity.truncate(len);
    }
}
