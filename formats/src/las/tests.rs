//! The LAS/LAZ reader on the real test files: points, CRS, units, origin, and bad input.

#![allow(clippy::unwrap_used)]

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
            // A LAZ cut after its last point's bytes loses only the chunk table: its points
            // are all recovered, and the damage reported.
            match read_cloud_bytes(&bytes[..cut], Format::Las) {
                Err(_) => {}
                Ok(l) => {
                    let damage = l.damage.unwrap();
                    assert_eq!(
                        l.cloud.len() as u64 + damage.points_lost,
                        l.source_point_count as u64
                    );
                    assert!(damage.chunk_table_problem.is_some());
                }
            }
            assert!(
                read_cloud_bytes(&bytes[..cut], Format::Las).is_err()
                    || path == simple_laz() && cut > bytes.len() - 100,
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
