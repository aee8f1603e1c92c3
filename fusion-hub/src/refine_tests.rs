#![allow(clippy::unwrap_used, clippy::expect_used)]

use super::*;
use nalgebra::{Point3, Translation3, UnitQuaternion};
use sitetwin_core::elevation::{FusionConfig, ScanFrame};
use sitetwin_core::grid::GridSpec;

/// A 2.5D site: a 3 % / 2 % slope with 10 cm undulation and two 1 m blocks.
fn ground_z(x: f64, y: f64) -> f64 {
    let block = |cx: f64, cy: f64| (x - cx).abs() < 1.0 && (y - cy).abs() < 1.5;
    let base = 0.03 * x + 0.02 * y + 0.1 * (0.7 * x).sin() * (0.5 * y).cos();
    base + if block(4.0, 3.0) || block(-5.0, -4.0) {
        1.0
    } else {
        0.0
    }
}

/// A map of the site as another source (`survey`) saw it: three points per 5 cm cell, 24 m square.
fn surveyed_map() -> ElevationMap {
    let mut map = ElevationMap::new(GridSpec::default(), &FusionConfig::default());
    let id = map.source_id("survey").unwrap();
    let xyz: Vec<[f32; 3]> = (0..480 * 480)
        .map(|i| {
            let (x, y) = (
                -12.0 + 0.05 * (i % 480) as f64,
                -12.0 + 0.05 * (i / 480) as f64,
            );
            [
                x as f32 + 0.025,
                y as f32 + 0.025,
                ground_z(x + 0.025, y + 0.025) as f32,
            ]
        })
        .collect();
    for k in 0..3 {
        map.insert_frame(&ScanFrame::new(&xyz, [0.0, 0.0, 3.0], 1 + k, id))
            .unwrap();
    }
    map
}

fn truth() -> Iso3 {
    Iso3::from_parts(
        Translation3::new(0.5, -1.0, 6.0),
        UnitQuaternion::from_euler_angles(0.0, 0.4, 0.6),
    )
}

/// The mast's frame, in its sensor frame: the site on a jittered 10 cm grid.
fn mast_points() -> PointCloud {
    let sensor_from_site = truth().inverse();
    let xyz = (0..200 * 200)
        .map(|i| {
            let jitter = 0.03 * ((i * 7919 % 101) as f64 / 101.0 - 0.5);
            let x = -10.0 + 0.1 * (i % 200) as f64 + jitter;
            let y = -10.0 + 0.1 * (i / 200) as f64 - jitter;
            let p = sensor_from_site * Point3::new(x, y, ground_z(x, y));
            [p.x as f32, p.y as f32, p.z as f32]
        })
        .collect();
    PointCloud::from_xyz(xyz)
}

fn config() -> RefineConfig {
    RefineConfig {
        fixed_sources: vec!["mast".into()],
        interval_s: 10.0,
        ..RefineConfig::default()
    }
}

/// The nominal pose is 3 cm / 0.5° off; one estimate brings it within 1 cm / 0.05°, is published as the
/// refined site_from_lidar, and a frame that already carries it (by stamp) is fused exactly as one that
/// does not: the hub never applies a correction twice.
#[test]
fn a_fixed_source_is_refined_published_and_never_corrected_twice() {
    let mut map = surveyed_map();
    let error = Iso3::from_parts(
        Translation3::new(0.02, 0.02, -0.01),
        UnitQuaternion::from_euler_angles(0.005, -0.004, 0.006),
    );
    let nominal = truth() * error;
    let points = mast_points();
    let mut refiner = Refiner::new(config());
    let published = refiner
        .observe(&mut map, "mast", (&points, &nominal, 0, 1_000), 77)
        .unwrap_or_else(|| panic!("{:?}", refiner.results()));
    assert_eq!(
        (published.kind, published.stamp_ns),
        (SourceKind::Fixed, 77)
    );
    let (m, rad) = pose_change(&truth(), &published.parent_from_sensor);
    let (m0, rad0) = pose_change(&truth(), &nominal);
    println!(
        "refined {:.2} mm / {:.4}° from truth (nominal {:.1} mm / {:.3}°)",
        m * 1e3,
        rad.to_degrees(),
        m0 * 1e3,
        rad0.to_degrees()
    );
    assert!(m < 0.01 && rad.to_degrees() < 0.05, "{m} m {rad} rad");
    // Without the edge applying it, and with: the same pose to fuse with.
    let plain = refiner.corrected("mast", &nominal, 0);
    let applied = refiner.corrected("mast", &published.parent_from_sensor, 77);
    let (dm, drad) = pose_change(&plain, &applied);
    assert!(dm < 1e-9 && drad < 1e-9, "{dm} m {drad} rad");
    assert_eq!(plain, published.parent_from_sensor);
    // Not due again within interval_s; unlisted sources pass through.
    assert!(refiner
        .observe(&mut map, "mast", (&points, &nominal, 77, 5_000_000_000), 78)
        .is_none());
    assert_eq!(refiner.results()[0].accepted, 1);
    assert_eq!(refiner.corrected("other", &nominal, 0), nominal);
}

/// With no other source's cells under it, the estimate is refused and counted; nothing is corrected.
#[test]
fn a_source_alone_on_its_map_is_refused() {
    let mut map = ElevationMap::new(GridSpec::default(), &FusionConfig::default());
    let mut refiner = Refiner::new(config());
    let points = mast_points();
    assert!(refiner
        .observe(&mut map, "mast", (&points, &truth(), 0, 1), 1)
        .is_none());
    let r = &refiner.results()[0];
    assert_eq!((r.accepted, r.refused), (0, 1));
    assert!(!r.last_refusal.is_empty());
    assert_eq!(refiner.corrected("mast", &truth(), 0), truth());
    let gauges: HashMap<String, f64> = refiner.gauges().into_iter().collect();
    assert_eq!(gauges["refinements_refused"], 1.0);
}
