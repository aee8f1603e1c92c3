//! LAS and LAZ reading through the [`las`](https://docs.rs/las) crate.
//!
//! Points are read with the header's scale and offset applied (by the `las` crate), then stored
//! as `f32` relative to [`LoadedCloud::origin`] = the header's minimum bounds floored to whole
//! units, so that large projected coordinates keep millimetre resolution. Coordinates stay in the
//! file's linear units (LAS files are often in feet); [`LoadedCloud::units`] says which, when the
//! CRS tells.
//!
//! CRS: the WKT VLR (`LASF_Projection`, record 2112) as text if present; otherwise, if GeoTIFF
//! keys (record 34735) exist, a one-line summary such as
//! `"GeoTIFF keys present: 12 keys, ProjectedCSTypeGeoKey EPSG:2992"`; otherwise `None`.
//! Units are best-effort: the last linear `UNIT[...]` of the WKT, else GeoTIFF
//! `ProjLinearUnitsGeoKey` (3076); unrecognised names are passed through as written.

mod crs;

use crate::{Format, FormatError, LoadedCloud};
use sitetwin_core::PointCloud;
use std::io::{Read, Seek};

/// Points decoded per call into the `las` crate, so a lying header cannot force a huge allocation.
const CHUNK: u64 = 1 << 16;

/// Reads a whole LAS or LAZ stream; LAZ is detected from the header, not from a file name.
///
/// A panic inside the `las`/`laz` decoders on corrupt data is caught and reported as
/// [`FormatError::Decompress`].
pub fn read_las<R: Read + Seek + Send + Sync + 'static>(
    read: R,
) -> Result<LoadedCloud, FormatError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read_las_inner(read))).unwrap_or_else(
        |panic| {
            let what = panic
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("unknown panic");
            Err(FormatError::Decompress {
                reason: format!("LAS/LAZ decoder failed on corrupt data: {what}"),
            })
        },
    )
}

fn read_las_inner<R: Read + Seek + Send + Sync + 'static>(
    read: R,
) -> Result<LoadedCloud, FormatError> {
    let mut reader = ::las::Reader::new(read)?;
    let header = reader.header();
    let format = if header.point_format().is_compressed {
        Format::Laz
    } else {
        Format::Las
    };
    let declared = header.number_of_points();
    let min = header.bounds().min;
    let origin = [min.x, min.y, min.z].map(|m| if m.is_finite() { m.floor() } else { 0.0 });
    let (crs, units) = crs::crs_and_units(header);
    let mut xyz = Vec::new();
    let mut intensity = Vec::new();
    let mut data = ::las::PointDataBuilder::new()
        .for_header(reader.header())
        .build();
    loop {
        let got = reader.fill_points(CHUNK, &mut data)?;
        if got == 0 {
            break;
        }
        let world = data.x().zip(data.y()).zip(data.z());
        xyz.extend(world.map(|((x, y), z)| {
            [
                (x - origin[0]) as f32,
                (y - origin[1]) as f32,
                (z - origin[2]) as f32,
            ]
        }));
        intensity.extend(data.intensity().map(f32::from));
    }
    let declared = usize::try_from(declared).unwrap_or(usize::MAX);
    if xyz.len() != declared {
        return Err(FormatError::CountMismatch {
            expected: declared,
            got: xyz.len(),
        });
    }
    Ok(LoadedCloud {
        cloud: PointCloud {
            xyz,
            intensity: Some(intensity),
        },
        format,
        crs,
        source_point_count: declared,
        origin,
        units,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::{read_cloud, read_cloud_bytes};

    fn autzen() -> std::path::PathBuf {
        crate::test_data::real_data("autzen_trim.laz")
    }
    fn simple_las() -> std::path::PathBuf {
        crate::test_data::real_data("simple.las")
    }
    fn simple_laz() -> std::path::PathBuf {
        crate::test_data::real_data("simple.laz")
    }

    #[test]
    fn autzen_laz_points_crs_units_and_origin() {
        let l = read_cloud(&autzen()).unwrap();
        assert_eq!(
            (l.format, l.cloud.len(), l.source_point_count),
            (Format::Laz, 110_000, 110_000)
        );
        let raw = ::las::Reader::from_path(autzen()).unwrap();
        let h = raw.header();
        assert_eq!(
            (
                h.version().major,
                h.version().minor,
                h.point_format().to_u8().unwrap()
            ),
            (1, 2, 3)
        );
        let crs = l.crs.as_deref().unwrap();
        assert!(
            crs.contains("Lambert") && crs.contains("NAD") && crs.contains("foot"),
            "{crs}"
        );
        assert_eq!(l.units.as_deref(), Some("international feet"));
        let min = h.bounds().min;
        assert_eq!(l.origin, [min.x.floor(), min.y.floor(), min.z.floor()]);
        assert!(
            l.origin[0] > 600_000.0,
            "projected coordinates expected, got {:?}",
            l.origin
        );
        // Relative coordinates are small, so f32 keeps sub-millimetre steps; world = origin + xyz.
        let (lo, hi) = l.cloud.bounds().unwrap();
        assert!(
            (0..3).all(|k| lo[k] >= 0.0 && lo[k] < 1.0 && hi[k] < 10_000.0),
            "{lo:?} {hi:?}"
        );
        let first = ::las::Reader::from_path(autzen())
            .unwrap()
            .read_points(1)
            .unwrap();
        let x = first.x().next().unwrap();
        assert!((l.origin[0] + f64::from(l.cloud.xyz[0][0]) - x).abs() < 1e-3);
        assert_eq!(l.cloud.intensity.as_ref().map(Vec::len), Some(110_000));
    }

    #[test]
    fn simple_las_and_laz_hold_identical_points() {
        let las = read_cloud(&simple_las()).unwrap();
        let laz = read_cloud(&simple_laz()).unwrap();
        assert_eq!((las.format, laz.format), (Format::Las, Format::Laz));
        assert_eq!((las.cloud.len(), laz.cloud.len()), (1_065, 1_065));
        assert_eq!(las.origin, laz.origin);
        assert_eq!(las.cloud, laz.cloud);
        assert_eq!(las.crs, laz.crs);
        // Bytes in memory read the same as the file.
        let bytes = std::fs::read(simple_laz()).unwrap();
        assert_eq!(read_cloud_bytes(&bytes, Format::Laz).unwrap(), laz);
    }

    #[test]
    fn garbage_and_truncated_las_are_errors_not_panics() {
        assert!(matches!(
            read_cloud_bytes(b"not a las file at all", Format::Las),
            Err(FormatError::Las(_))
        ));
        for path in [simple_las(), simple_laz()] {
            let bytes = std::fs::read(&path).unwrap();
            for cut in (0..400).step_by(7).chain((400..bytes.len()).step_by(1009)) {
                assert!(
                    read_cloud_bytes(&bytes[..cut], Format::Las).is_err(),
                    "{} cut at {cut}",
                    path.display()
                );
            }
            // Header and VLR bytes overwritten one at a time: errors or data, never a panic.
            for at in 0..bytes.len().min(1000) {
                let mut bad = bytes.clone();
                bad[at] = 0xff;
                let _ = read_cloud_bytes(&bad, Format::Las);
            }
        }
    }
}
