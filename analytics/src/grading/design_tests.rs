//! Designs load from each format into the same design points: a sloped LandXML TIN sampled on the grid,
//! XYZ/CSV and LAS points as exported by design software, with offsets, boundaries and clear errors.

use super::config::DesignConfig;
use super::design::{load_design, DesignError};
use sitetwin_formats::landxml::{write_landxml, TinSurface};

/// The sloped pad every test describes: z = 10 + 0.02 x − 0.01 y over x 100–102, y 50–51 (survey grid).
fn pad_z(x: f64, y: f64) -> f64 {
    10.0 + 0.02 * x - 0.01 * y
}

fn config(file: &str) -> DesignConfig {
    DesignConfig {
        id: "pad".into(),
        file: file.into(),
        origin_offset_m: [100.0, 50.0],
        ..DesignConfig::default()
    }
}

/// `expected` points on the pad in the site frame, their heights within `tol_m` of it.
fn check_points(points: &sitetwin_core::grading::DesignPoints, expected: usize, tol_m: f64) {
    assert_eq!(points.len(), expected);
    for p in points.points() {
        assert!(
            (0.0..=2.0).contains(&p.x_m) && (0.0..=1.0).contains(&p.y_m),
            "{p:?} in site frame"
        );
        let z = pad_z(p.x_m + 100.0, p.y_m + 50.0);
        assert!((p.z_m - z).abs() <= tol_m, "{p:?}: design {z}");
    }
}

#[test]
fn a_sloped_landxml_tin_is_sampled_at_cell_centres_in_the_site_frame(
) -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    let corners = [[100.0, 50.0], [102.0, 50.0], [102.0, 51.0], [100.0, 51.0]];
    let surface = TinSurface {
        name: "finished".into(),
        points_m: corners.iter().map(|&[x, y]| [x, y, pad_z(x, y)]).collect(),
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    };
    let other = TinSurface {
        name: "existing".into(),
        ..surface.clone()
    };
    std::fs::write(
        dir.path().join("pad.xml"),
        write_landxml(&[other, surface], 0)?,
    )?;
    let design = DesignConfig {
        surface: "finished".into(),
        ..config("pad.xml")
    };
    // 2 m × 1 m at 10 cm: 20 × 10 cell centres.
    check_points(&load_design(&design, dir.path(), None)?, 200, 1e-9);
    let missing = DesignConfig {
        surface: "as_built".into(),
        ..config("pad.xml")
    };
    let err = load_design(&missing, dir.path(), None)
        .err()
        .map(|e| e.to_string());
    assert!(
        err.as_deref()
            .is_some_and(|e| e.contains("as_built") && e.contains("finished")),
        "{err:?}"
    );
    Ok(())
}

#[test]
fn xyz_and_las_design_points_load_as_given_and_a_boundary_keeps_those_inside(
) -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    let mut xyz = Vec::new();
    for j in 0..10 {
        for i in 0..20 {
            let (x, y) = (100.05 + 0.1 * f64::from(i), 50.05 + 0.1 * f64::from(j));
            xyz.push([x, y, pad_z(x, y)]);
        }
    }
    let text: String = xyz
        .iter()
        .map(|p| format!("{:.3} {:.3} {:.6}\n", p[0], p[1], p[2]))
        .collect();
    std::fs::write(dir.path().join("pad.xyz"), text)?;
    check_points(
        &load_design(&config("pad.xyz"), dir.path(), None)?,
        200,
        1e-6,
    );

    let header = las::Builder::from((1, 4)).into_header()?;
    let mut writer = las::Writer::from_path(dir.path().join("pad.las"), header)?;
    for p in &xyz {
        writer.write_point(las::Point {
            x: p[0],
            y: p[1],
            z: p[2],
            ..las::Point::default()
        })?;
    }
    writer.close()?;
    // LAS stores millimetres (the default scale 0.001).
    check_points(
        &load_design(&config("pad.las"), dir.path(), None)?,
        200,
        0.0005 + 1e-6,
    );

    // Site-frame boundary: the left half of the pad.
    let half = DesignConfig {
        boundary: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        ..config("pad.xyz")
    };
    let points = load_design(&half, dir.path(), None)?;
    assert_eq!(points.len(), 100);
    assert!(points.points().iter().all(|p| p.x_m < 1.0));
    Ok(())
}

#[test]
fn a_malformed_or_missing_design_is_a_typed_error_naming_the_file(
) -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    std::fs::write(dir.path().join("bad.xyz"), "1 2 3\n4 five 6\n")?;
    match load_design(&config("bad.xyz"), dir.path(), None) {
        Err(DesignError::Malformed { path, reason, .. }) => {
            assert!(
                path.ends_with("bad.xyz") && reason.contains('2'),
                "{reason}"
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        load_design(&config("absent.xml"), dir.path(), None),
        Err(DesignError::Io { .. })
    ));
    assert!(matches!(
        load_design(&config("pad.dwg"), dir.path(), None),
        Err(DesignError::Config { .. })
    ));
    Ok(())
}

/// A site in JGD2011 zone IX with its origin at E 8000, N 35000, H 5.
fn zone9_site() -> sitetwin_core::crs::SiteCrs {
    sitetwin_core::crs::SiteCrs {
        epsg: 6677,
        origin_easting_m: 8000.0,
        origin_northing_m: 35000.0,
        origin_height_m: 5.0,
        geoid_separation_m: 36.7,
    }
}

/// A LandXML pad over E 8000–8002, N 35000–35001 of JGD2011 zone IX, declared with its CoordinateSystem.
fn grid_pad(dir: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let z = |e: f64, n: f64| 20.0 + 0.02 * (e - 8000.0) - 0.01 * (n - 35000.0);
    let corners = [
        [8000.0, 35000.0],
        [8002.0, 35000.0],
        [8002.0, 35001.0],
        [8000.0, 35001.0],
    ];
    let surface = TinSurface {
        name: "finished".into(),
        points_m: corners.iter().map(|&[e, n]| [e, n, z(e, n)]).collect(),
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    };
    let xml = write_landxml(&[surface], 0)?;
    let at = xml.find("<Surfaces").ok_or("no <Surfaces>")?;
    let xml = format!("{}<CoordinateSystem name=\"JGD2011 / Japan Plane Rectangular CS IX\" epsgCode=\"6677\"/>\n{}", &xml[..at], &xml[at..]);
    std::fs::write(dir.join("grid.xml"), xml)?;
    Ok(())
}

#[test]
fn a_design_in_the_site_s_grid_is_placed_by_the_site_origin(
) -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    grid_pad(dir.path())?;
    let design = DesignConfig {
        id: "pad".into(),
        file: "grid.xml".into(),
        ..DesignConfig::default()
    };
    let site = zone9_site();
    let points = load_design(&design, dir.path(), Some(&site))?;
    assert_eq!(points.len(), 200);
    for p in points.points() {
        assert!(
            (0.0..=2.0).contains(&p.x_m) && (0.0..=1.0).contains(&p.y_m),
            "{p:?}"
        );
        let want = 20.0 + 0.02 * p.x_m - 0.01 * p.y_m - 5.0;
        assert!((p.z_m - want).abs() < 1e-9, "{p:?}: {want}");
    }
    // A site in UTM 54N: the pad is reprojected through WGS 84 before the origin shift.
    let zone9 = sitetwin_core::crs::ProjectedCrs::from_epsg(6677)?;
    let utm = sitetwin_core::crs::ProjectedCrs::from_epsg(32654)?;
    let [lat, lon] = zone9.geodetic_from_grid(8000.0, 35000.0)?;
    let [ue, un] = utm.grid_from_geodetic(lat, lon)?;
    let utm_site = sitetwin_core::crs::SiteCrs {
        epsg: 32654,
        origin_easting_m: ue.round(),
        origin_northing_m: un.round(),
        ..site
    };
    let points = load_design(&design, dir.path(), Some(&utm_site))?;
    let (dx, dy) = (ue - ue.round(), un - un.round());
    assert!(!points.is_empty());
    for p in points.points() {
        // Zone IX and UTM 54N differ by ~1° of convergence: within the rotated 2 × 1 m footprint.
        assert!(
            (p.x_m - dx).abs() < 2.2 && (p.y_m - dy).abs() < 2.2,
            "{p:?} near ({dx}, {dy})"
        );
    }
    // On a site without a CRS the file cannot be placed: refused, naming both.
    match load_design(&design, dir.path(), None) {
        Err(DesignError::Malformed { reason, .. }) => {
            assert!(
                reason.contains("EPSG:6677") && reason.contains("[site_crs]"),
                "{reason}"
            )
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    Ok(())
}

#[test]
fn a_las_design_with_a_wkt_crs_is_placed_or_refused_like_landxml(
) -> Result<(), Box<dyn std::error::Error>> {
    // Design points on a 10 cm grid over E 8000–8002, N 35000–35001 of zone IX, the CRS as a WKT VLR.
    let dir = tempfile::tempdir()?;
    let mut builder = las::Builder::from((1, 4));
    let wkt = r#"PROJCS["JGD2011 / Japan Plane Rectangular CS IX",GEOGCS["JGD2011",AUTHORITY["EPSG","6668"]],UNIT["metre",1,AUTHORITY["EPSG","9001"]],AUTHORITY["EPSG","6677"]]"#;
    builder.vlrs.push(las::Vlr {
        user_id: "LASF_Projection".into(),
        record_id: 2112,
        description: "OGC WKT".into(),
        data: wkt.as_bytes().to_vec(),
    });
    let mut writer = las::Writer::from_path(dir.path().join("grid.las"), builder.into_header()?)?;
    for i in 0..=20 {
        for j in 0..=10 {
            let (e, n) = (8000.0 + f64::from(i) * 0.1, 35000.0 + f64::from(j) * 0.1);
            writer.write_point(las::Point {
                x: e,
                y: n,
                z: 20.0,
                ..las::Point::default()
            })?;
        }
    }
    writer.close()?;
    let design = DesignConfig {
        id: "pad".into(),
        file: "grid.las".into(),
        ..DesignConfig::default()
    };
    let site = zone9_site();
    let points = load_design(&design, dir.path(), Some(&site))?;
    assert!(!points.is_empty());
    for p in points.points() {
        assert!(
            (-0.1..=2.1).contains(&p.x_m) && (-0.1..=1.1).contains(&p.y_m),
            "{p:?}"
        );
        assert!((p.z_m - 15.0).abs() < 1e-3, "{p:?}");
    }
    assert!(matches!(
        load_design(&design, dir.path(), None),
        Err(DesignError::Malformed { reason, .. }) if reason.contains("EPSG:6677")
    ));
    Ok(())
}
