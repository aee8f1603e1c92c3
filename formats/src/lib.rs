//! Readers and writers for the files sitetwin exchanges with other tools: point clouds (PCD,
//! PLY, LAS, LAZ) at the crate root, and in modules ROS 2 bags ([`ros2`]: CDR messages in
//! rosbag2-style MCAP), LandXML TIN surfaces ([`landxml`]), IFC4 columns ([`ifc`]: placements
//! and units followed as any exporter writes them), column lists in CSV or JSON ([`columns`])
//! and construction schedules in CSV or MS Project XML ([`schedule`]). Every writer is pure
//! (bytes or text out, the time passed in), so the same input gives the same bytes; each
//! module's errors are its own `thiserror` enum.
//!
//! Point-cloud concepts:
//! - [`read_cloud`] opens a file and picks the reader by extension (`.pcd`, `.ply`, `.las`,
//!   `.laz`, any case); [`read_cloud_bytes`] parses bytes already in memory.
//! - Every reader returns a [`LoadedCloud`]: the points as a [`PointCloud`] (`f32` xyz plus
//!   optional intensity), the detected [`Format`], the point count the file declared, and for
//!   geo-referenced formats the CRS text, linear units and an `origin`.
//! - `origin` keeps `f32` precise: LAS world coordinates (often millions of units) are stored as
//!   `xyz = world - origin`, with `origin` the header's minimum bounds floored to whole units.
//!   PCD and PLY have no CRS and a zero origin.
//! - Intensity comes from a field named `intensity` (PCD also `reflectivity`, `i`; PLY also
//!   `scalar_intensity`), or the LAS intensity, converted to `f32` unscaled.
//! - Bad input is a [`FormatError`] naming what and where (line, field, byte counts), never a
//!   panic; [`read_cloud`]'s errors also name the file ([`FormatError::InFile`]). Header counts
//!   are checked against the data before anything large is allocated.
//! - Damage is refused, except in LAZ: a chunk that fails to decode is skipped using the chunk
//!   table and its points counted as lost in [`LoadedCloud::damage`] ([`CloudDamage`]).
//! - Writers ([`write_pcd_binary`], [`write_pcd_binary_compressed`], [`write_ply_binary`]) emit
//!   `x y z [intensity]` as little-endian `f32`, for tests and interchange.
//!
//! ```
//! use sitetwin_core::PointCloud;
//! use sitetwin_formats::{read_cloud_bytes, write_pcd_binary_compressed, Format};
//!
//! let cloud = PointCloud {
//!     xyz: vec![[1.0, 2.0, 3.0], [4.5, -1.0, 0.25]],
//!     intensity: Some(vec![10.0, 200.0]),
//! };
//! let bytes = write_pcd_binary_compressed(&cloud);
//! let loaded = read_cloud_bytes(&bytes, Format::Pcd)?;
//! assert_eq!(loaded.cloud, cloud);
//! assert_eq!(loaded.source_point_count, 2);
//! assert_eq!(loaded.origin, [0.0; 3]);
//! # Ok::<(), sitetwin_formats::FormatError>(())
//! ```

pub mod columns;
mod csv;
mod error;
pub mod ifc;
pub mod landxml;
pub mod las;
mod lzf;
pub mod mesh;
pub mod pcd;
pub mod ply;
pub mod ros2;
mod scalar;
pub mod schedule;
#[cfg(test)]
mod test_data;
pub mod urdf;
pub mod utc;
mod write;
pub mod xyz;

pub use error::FormatError;
use sitetwin_core::PointCloud;
use std::path::Path;
pub use write::{write_pcd_binary, write_pcd_binary_compressed, write_ply_binary};

/// A point-cloud file format this crate reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    /// Point Cloud Library PCD v0.7 (ascii, binary, binary_compressed).
    Pcd,
    /// Stanford PLY (ascii, binary little and big endian).
    Ply,
    /// ASPRS LAS, uncompressed.
    Las,
    /// LAZ, LASzip-compressed LAS.
    Laz,
}

impl Format {
    /// The format named by `path`'s extension (case-insensitive), if it is one of ours.
    pub fn from_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "pcd" => Some(Format::Pcd),
            "ply" => Some(Format::Ply),
            "las" => Some(Format::Las),
            "laz" => Some(Format::Laz),
            _ => None,
        }
    }
}

/// A cloud read from a file, with what the file said about it.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedCloud {
    /// The points, `xyz` relative to [`LoadedCloud::origin`], in the file's linear units.
    pub cloud: PointCloud,
    /// The format the data was actually in (a `.las` path holding LAZ data reports `Laz`).
    pub format: Format,
    /// The coordinate reference system as the file names it: WKT text for LAS/LAZ with a WKT
    /// VLR, a short GeoTIFF-key summary when only GeoTIFF keys exist; `None` for PCD/PLY.
    pub crs: Option<String>,
    /// The EPSG code of the CRS, where the file names one (a GeoTIFF ProjectedCSTypeGeoKey, or the
    /// outermost `AUTHORITY["EPSG", …]` of the WKT).
    pub epsg: Option<u32>,
    /// The number of points the file's header declares.
    pub source_point_count: usize,
    /// World position of the cloud's local zero: `world = origin + xyz`. Zero for PCD/PLY.
    pub origin: [f64; 3],
    /// Linear units of the coordinates, best-effort from the CRS (e.g. `"international feet"`,
    /// `"US survey feet"`, `"metres"`); `None` when not stated or not recognised.
    pub units: Option<String>,
    /// Points lost to damage the reader recovered around (LAZ chunks that failed to decode);
    /// `None` for an intact file. `source_point_count = cloud.len() + points_lost`.
    pub damage: Option<CloudDamage>,
}

impl LoadedCloud {
    /// A cloud without CRS, origin or units (PCD, PLY).
    fn plain(values: (Vec<[f32; 3]>, Option<Vec<f32>>), format: Format, declared: usize) -> Self {
        let (xyz, intensity) = values;
        LoadedCloud {
            cloud: PointCloud { xyz, intensity },
            format,
            crs: None,
            epsg: None,
            source_point_count: declared,
            origin: [0.0; 3],
            units: None,
            damage: None,
        }
    }
}

/// Points lost to damage, chunk by chunk, with the totals: what a damaged file cost, when the
/// reader recovered points around the damage instead of refusing the file (LAZ only: LASzip
/// compresses points in independent chunks, and its chunk table says where each starts).
///
/// `source_point_count = cloud.len() + points_lost`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CloudDamage {
    /// The chunks lost, in file order.
    pub lost_chunks: Vec<ChunkLoss>,
    /// Chunks the point data is divided into; `None` when unknown (chunks of variable size
    /// read without their table).
    pub chunk_count: Option<usize>,
    /// Points lost in all: the sum of [`ChunkLoss::points`] over `lost_chunks`.
    pub points_lost: u64,
    /// Why the chunk table could not be used, when it could not. The points were then decoded
    /// in sequence, which recovers around damage only at the end of a truncated file; with
    /// no chunk lost, the report holds just this.
    pub chunk_table_problem: Option<String>,
}

/// One chunk of points that could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChunkLoss {
    /// 0-based index of the chunk in the file.
    pub chunk: usize,
    /// Byte offset of the chunk's start in the file; `None` when the file ends before it and no
    /// chunk table says where it would have started.
    pub offset: Option<u64>,
    /// 0-based index, in file order, of the chunk's first point.
    pub first_point: u64,
    /// Points the chunk holds, all lost.
    pub points: u64,
    /// What was expected and what went wrong.
    pub reason: String,
}

impl CloudDamage {
    /// A report of `lost_chunks` (the total is summed here).
    pub(crate) fn new(
        lost_chunks: Vec<ChunkLoss>,
        chunk_count: Option<usize>,
        chunk_table_problem: Option<String>,
    ) -> Self {
        let points_lost = lost_chunks.iter().map(|c| c.points).sum();
        CloudDamage {
            lost_chunks,
            chunk_count,
            points_lost,
            chunk_table_problem,
        }
    }
}

/// Reads the point-cloud file at `path`, choosing the reader by its extension (case-insensitive).
///
/// # Errors
/// [`FormatError::UnknownExtension`] for other extensions, [`FormatError::Io`] when the file
/// cannot be read, and for malformed content the reader's error wrapped in
/// [`FormatError::InFile`] naming the file ([`FormatError::inner`] unwraps it).
pub fn read_cloud(path: &Path) -> Result<LoadedCloud, FormatError> {
    let format = Format::from_path(path).ok_or_else(|| FormatError::UnknownExtension {
        path: path.to_path_buf(),
    })?;
    let io = |source| FormatError::Io {
        path: path.to_path_buf(),
        source,
    };
    let read = match format {
        Format::Pcd | Format::Ply => read_cloud_bytes(&std::fs::read(path).map_err(io)?, format),
        Format::Las | Format::Laz => {
            let file = std::fs::File::open(path).map_err(io)?;
            las::read_las(std::io::BufReader::new(file))
        }
    };
    read.map_err(|error| FormatError::InFile {
        path: path.to_path_buf(),
        error: Box::new(error),
    })
}

/// Parses a point-cloud file held in memory.
///
/// Meant for PCD and PLY; LAS/LAZ bytes are accepted too (they are copied once).
///
/// # Errors
/// The reader's [`FormatError`] for malformed content.
pub fn read_cloud_bytes(bytes: &[u8], format: Format) -> Result<LoadedCloud, FormatError> {
    match format {
        Format::Pcd => pcd::read_pcd(bytes),
        Format::Ply => ply::read_ply(bytes),
        Format::Las | Format::Laz => las::read_las(std::io::Cursor::new(bytes.to_vec())),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn extension_dispatch_is_case_insensitive() {
        let dir = tempfile::tempdir().unwrap();
        let cloud = PointCloud::from_xyz(vec![[1.0, 2.0, 3.0]]);
        let pcd = dir.path().join("scan.PCD");
        std::fs::write(&pcd, write_pcd_binary(&cloud)).unwrap();
        let ply = dir.path().join("scan.Ply");
        std::fs::write(&ply, write_ply_binary(&cloud)).unwrap();
        assert_eq!(read_cloud(&pcd).unwrap().format, Format::Pcd);
        assert_eq!(read_cloud(&ply).unwrap().cloud, cloud);
        assert_eq!(Format::from_path(Path::new("a/b.LaZ")), Some(Format::Laz));
        assert_eq!(Format::from_path(Path::new("a/b.las")), Some(Format::Las));
        assert_eq!(Format::from_path(Path::new("noext")), None);
    }

    #[test]
    fn unknown_extensions_and_missing_files_are_errors() {
        let e = read_cloud(Path::new("cloud.xyz")).unwrap_err();
        assert!(
            matches!(e, FormatError::UnknownExtension { path } if path == Path::new("cloud.xyz"))
        );
        let missing = Path::new("/nonexistent/dir/cloud.laz");
        let e = read_cloud(missing).unwrap_err();
        assert!(matches!(&e, FormatError::Io { path, .. } if path == missing));
        assert!(e.to_string().contains("/nonexistent/dir/cloud.laz"));
        // A PLY body handed to the PCD reader is a header error, not a panic.
        let ply = write_ply_binary(&PointCloud::from_xyz(vec![[0.0; 3]]));
        assert!(matches!(
            read_cloud_bytes(&ply, Format::Pcd),
            Err(FormatError::BadHeader { line: 1, .. })
        ));
    }
}
