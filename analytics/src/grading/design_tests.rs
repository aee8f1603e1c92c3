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
    check_points(&load_design(&design, dir.path())?, 200, 1e-9);
    let missing = DesignConfig {
        surface: "as_built".into(),
        ..config("pad.xml")
    };
    let err = load_design(&missing, dir.path())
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
    check_points(&load_design(&config("pad.xyz"), dir.path())?, 200, 1e-6);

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
        &load_design(&config("pad.las"), dir.path())?,
        200,
        0.0005 + 1e-6,
    );

    // Site-frame boundary: the left half of the pad.
    let half = DesignConfig {
        boundary: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        ..config("pad.xyz")
    };
    let points = load_design(&half, dir.path())?;
    assert_eq!(points.len(), 100);
    assert!(points.points().iter().all(|p| p.x_m < 1.0));
    Ok(())
}

#[test]
fn a_malformed_or_missing_design_is_a_typed_error_naming_the_file(
) -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    std::fs::write(dir.path().join("bad.xyz"), "1 2 3\n4 five 6\n")?;
    match load_design(&config("bad.xyz"), dir.path()) {
        Err(DesignError::Malformed { path, reason, .. }) => {
            assert!(
                path.ends_with("bad.xyz") && reason.contains('2'),
                "{reason}"
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        load_design(&config("absent.xml"), dir.path()),
        Err(DesignError::Io { .. })
    ));
    assert!(matches!(
        load_design(&config("pad.dwg"), dir.path()),
        Err(DesignError::Config { .. })
    ));
    Ok(())
}
