//! `sitetwin calibrate-site` as a surveyor runs it: control points measured by GNSS (WGS 84) and known in a
//! site grid related to the local plane by a scale of 0.9996 (a UTM grid's at its central meridian), a
//! 0.7° rotation, a large false-origin shift and a geoid separation; the written calibration maps a check
//! point not among them to its grid position within 5 mm. A mistyped point is refused by name.

mod common;
use common::sitetwin;
use sitetwin_core::geodesy::{geodetic_from_site, site_from_geodetic, Geodetic};
use sitetwin_core::localisation::SiteCalibration;
use std::path::Path;

const ORIGIN: Geodetic = Geodetic {
    lat_deg: 35.681_2,
    lon_deg: 139.767_1,
    height_m: 0.0,
};
const TRUTH: SiteCalibration = SiteCalibration {
    scale: 0.999_6,
    rotation_rad: 0.012,
    translation_m: [-5_870.25, -35_344.5],
    vertical_offset_m: -36.71,
};

/// A point at local east, north `xy_m` and ellipsoidal height `h_m`: its WGS 84 position and its grid one.
fn point(xy_m: [f64; 2], h_m: f64) -> (Geodetic, [f64; 3]) {
    let mut g = geodetic_from_site(&ORIGIN, &nalgebra::Vector3::new(xy_m[0], xy_m[1], 0.0));
    g.height_m = h_m;
    let enu = site_from_geodetic(&ORIGIN, &g);
    (g, TRUTH.apply([enu.x, enu.y, h_m]))
}

fn write_csv(path: &Path, points: &[([f64; 2], f64)], mistype: Option<usize>) {
    let mut text = String::from("id,lat_deg,lon_deg,height_m,easting_m,northing_m,grid_height_m\n");
    for (k, (xy, h)) in points.iter().enumerate() {
        let (g, mut grid) = point(*xy, *h);
        if mistype == Some(k) {
            grid[0] += 0.3;
        }
        text += &format!(
            "CP{},{:.10},{:.10},{:.4},{:.4},{:.4},{:.4}\n",
            k + 1,
            g.lat_deg,
            g.lon_deg,
            g.height_m,
            grid[0],
            grid[1],
            grid[2]
        );
    }
    std::fs::write(path, text).expect("write csv");
}

const CONTROL: [([f64; 2], f64); 5] = [
    ([-180.0, -140.0], 40.1),
    ([210.0, -160.0], 42.7),
    ([230.0, 190.0], 45.0),
    ([-200.0, 170.0], 41.3),
    ([10.0, 5.0], 43.2),
];

#[derive(serde::Deserialize)]
struct File {
    site_calibration: Table,
}

#[derive(serde::Deserialize)]
struct Table {
    origin: Option<Geodetic>,
    scale: f64,
    rotation_rad: f64,
    translation_m: [f64; 2],
    vertical_offset_m: f64,
}

#[test]
fn a_calibration_from_control_points_places_a_check_point_within_5_mm() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (csv, out) = (
        dir.path().join("points.csv"),
        dir.path().join("calibration.toml"),
    );
    write_csv(&csv, &CONTROL, None);
    let run = sitetwin(&[
        "calibrate-site",
        "--points",
        &csv.display().to_string(),
        "--out",
        &out.display().to_string(),
    ]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        stdout.contains("CP5") && stdout.contains("-400 ppm"),
        "{stdout}"
    );
    let file: File =
        toml::from_str(&std::fs::read_to_string(&out).expect("written")).expect("parses");
    let t = file.site_calibration;
    let cal = SiteCalibration {
        scale: t.scale,
        rotation_rad: t.rotation_rad,
        translation_m: t.translation_m,
        vertical_offset_m: t.vertical_offset_m,
    };
    assert!(
        (cal.scale - TRUTH.scale).abs() < 1e-6,
        "scale {}",
        cal.scale
    );
    assert!((cal.vertical_offset_m - TRUTH.vertical_offset_m).abs() < 1e-3);
    // A check point outside the control set, through the file's own origin.
    let (g, want) = point([120.0, -60.0], 44.4);
    let enu = site_from_geodetic(&t.origin.expect("an ENU origin"), &g);
    let got = cal.apply([enu.x, enu.y, g.height_m]);
    let off = (got[0] - want[0]).hypot(got[1] - want[1]);
    assert!(
        off < 0.005 && (got[2] - want[2]).abs() < 0.005,
        "{got:?} vs {want:?} ({off} m)"
    );
}

#[test]
fn a_mistyped_point_or_a_bad_line_is_refused_with_its_name() {
    let dir = tempfile::tempdir().expect("tempdir");
    let csv = dir.path().join("points.csv");
    write_csv(&csv, &CONTROL, Some(2));
    let run = sitetwin(&["calibrate-site", "--points", &csv.display().to_string()]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(
        stderr.contains("CP3") && stderr.contains("horizontally"),
        "{stderr}"
    );
    std::fs::write(
        &csv,
        "id,lat_deg,lon_deg,height_m,easting_m,northing_m,grid_height_m\nA,35.6,139.7,x,1,2,3\n",
    )
    .expect("write");
    let run = sitetwin(&["calibrate-site", "--points", &csv.display().to_string()]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        !run.status.success() && stderr.contains("line 2"),
        "{stderr}"
    );
}

#[test]
fn in_the_site_s_own_crs_the_calibration_is_a_shift_with_no_scale() {
    // The site grid is JGD2011 zone IX (EPSG:6677) moved to a local false origin, heights orthometric:
    // projected into that CRS the measured points need no scale or rotation; in a tangent plane they need
    // the zone's scale factor (0.9999 at its origin; the site is 1.5 km from its central meridian).
    let zone9 = sitetwin_core::crs::ProjectedCrs::from_epsg(6677).expect("zone IX");
    let site = Geodetic {
        lat_deg: 36.01,
        lon_deg: 139.85,
        height_m: 0.0,
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let csv = dir.path().join("points.csv");
    let mut text = String::from("id,lat_deg,lon_deg,height_m,easting_m,northing_m,grid_height_m\n");
    for (k, (xy, h)) in CONTROL.iter().enumerate() {
        let g = geodetic_from_site(&site, &nalgebra::Vector3::new(xy[0], xy[1], 0.0));
        let [e, n] = zone9
            .grid_from_geodetic(g.lat_deg, g.lon_deg)
            .expect("projects");
        text += &format!(
            "CP{},{:.10},{:.10},{h:.4},{:.4},{:.4},{:.4}\n",
            k + 1,
            g.lat_deg,
            g.lon_deg,
            e - 1_000.0,
            n - 2_000.0,
            h - 36.71
        );
    }
    std::fs::write(&csv, text).expect("write");
    let scale_of = |extra: &[&str]| {
        let out = dir.path().join(format!("cal{}.toml", extra.len()));
        let mut args = vec!["calibrate-site", "--points", csv.to_str().expect("utf-8")];
        let out_s = out.display().to_string();
        args.extend(["--out", &out_s]);
        args.extend(extra);
        let run = sitetwin(&args);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let file: File =
            toml::from_str(&std::fs::read_to_string(&out).expect("written")).expect("parses");
        (
            file.site_calibration.scale,
            file.site_calibration.rotation_rad,
            file.site_calibration.translation_m,
        )
    };
    let (scale, rotation, shift) = scale_of(&["--epsg", "6677"]);
    assert!(
        (scale - 1.0).abs() < 1e-7 && rotation.abs() < 1e-7,
        "{scale} {rotation}"
    );
    assert!(
        (shift[0] + 1_000.0).abs() < 1e-3 && (shift[1] + 2_000.0).abs() < 1e-3,
        "{shift:?}"
    );
    // The tangent plane at height 0 holds the points raised to their ~42 m of height, 6.7 ppm farther
    // apart than on the ellipsoid the grid is projected from: the scale is k0 / (1 + h / R).
    let (scale, _, _) = scale_of(&[]);
    let mean_h = CONTROL.iter().map(|(_, h)| h).sum::<f64>() / CONTROL.len() as f64;
    let want = 0.9999 / (1.0 + mean_h / 6_371_000.0);
    assert!(
        (scale - want).abs() < 2e-6,
        "tangent plane to grid: scale {scale}, expected {want}"
    );
}
