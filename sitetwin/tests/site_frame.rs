//! A site in a projected CRS with a calibration from control points, end to end (#9's "Done when").
//!
//! The simulated site's GNSS works in a site grid that is JGD2011 zone IX (EPSG:6677) as a local control
//! network realises it: scaled by 250 ppm, turned 0.3° and shifted from the projection, with a vertical
//! offset in place of a geoid model (`[site_calibration]`, the truth). The services never see that truth:
//! `sim record --site-frame` writes the site's five control points (GNSS occupations with 8 mm / 15 mm
//! noise, a total-station survey with 2 mm) and a site file with the calibration solved from them, which
//! `sitetwin calibrate-site` reproduces from the CSV; `sitetwin demo --site-frame` runs the grading
//! scenario with the same surveyed calibration and meets the bounds the default frame meets in
//! `scripts/test` (graded area within 1 %, per-cell agreement ≥ 99 %).

mod common;
use common::sitetwin;
use sitetwin_core::crs::ProjectedCrs;
use sitetwin_core::localisation::SiteCalibrationTable;
use std::path::Path;

const SCALE: f64 = 1.000_25;
const ROTATION_DEG: f64 = 0.3;
const ORIGIN_EN_M: [f64; 2] = [-7_500.0, -35_300.0];

/// Writes the truth's `[site_crs]` and `[site_calibration]`: the grid of zone IX turned and scaled about
/// its false origin, shifted so the simulator's site origin lands 0.94 m from `ORIGIN_EN_M`.
fn write_frame(path: &Path) -> SiteCalibrationTable {
    let zone9 = ProjectedCrs::from_epsg(6677).expect("zone IX");
    let o = sitetwin_sim::DEFAULT_SITE_ORIGIN;
    let [e, n] = zone9
        .grid_from_geodetic(o.lat_deg, o.lon_deg)
        .expect("zone IX");
    let (s, c) = ROTATION_DEG.to_radians().sin_cos();
    let t = [
        ORIGIN_EN_M[0] - SCALE * (c * e - s * n) + 0.8,
        ORIGIN_EN_M[1] - SCALE * (s * e + c * n) - 0.5,
    ];
    let text = format!(
        "[site_crs]\nepsg = 6677\norigin_easting_m = {}\norigin_northing_m = {}\norigin_height_m = 2.0\n\n\
         [site_calibration]\nepsg = 6677\nscale = {SCALE}\nrotation_rad = {}\ntranslation_m = [{}, {}]\n\
         vertical_offset_m = -36.4\n",
        ORIGIN_EN_M[0],
        ORIGIN_EN_M[1],
        ROTATION_DEG.to_radians(),
        t[0],
        t[1]
    );
    std::fs::write(path, text).expect("write frame");
    SiteCalibrationTable {
        epsg: Some(6677),
        scale: SCALE,
        rotation_rad: ROTATION_DEG.to_radians(),
        translation_m: t,
        vertical_offset_m: -36.4,
        origin: None,
    }
}

#[derive(serde::Deserialize)]
struct Calibrated {
    site_calibration: SiteCalibrationTable,
}

fn read_calibration(path: &Path) -> SiteCalibrationTable {
    let text = std::fs::read_to_string(path).expect("read");
    let file: Calibrated = toml::from_str(&text)
        .unwrap_or_else(|e| panic!("{}: no [site_calibration]: {e}", path.display()));
    file.site_calibration
}

/// How far two calibrations put a site-frame point `at_m` of the grid apart, m.
fn apart_m(a: &SiteCalibrationTable, b: &SiteCalibrationTable, at_m: [f64; 3]) -> f64 {
    let measured = a.calibration().invert(at_m);
    let p = b.calibration().apply(measured);
    ((p[0] - at_m[0]).powi(2) + (p[1] - at_m[1]).powi(2) + (p[2] - at_m[2]).powi(2)).sqrt()
}

#[test]
fn a_recording_in_a_calibrated_grid_carries_its_control_points_and_their_calibration() {
    let dir = tempfile::tempdir().expect("tempdir");
    let frame = dir.path().join("frame.toml");
    let truth = write_frame(&frame);
    let rec = dir.path().join("rec");
    let (f, r) = (frame.display().to_string(), rec.display().to_string());
    let args = [
        "sim",
        "record",
        "--scenario",
        "grading",
        "--duration-s",
        "1",
        "--site-frame",
        &f,
        "--out",
        &r,
        "--json",
    ];
    let out = sitetwin(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(rec.join("control_points.csv")).expect("control points");
    assert_eq!(csv.lines().count(), 6, "a header and five points:\n{csv}");
    let site_toml = std::fs::read_to_string(rec.join("site.toml")).expect("site.toml");
    assert!(site_toml.contains("[site_crs]") && site_toml.contains("epsg = 6677"));
    let recorded = read_calibration(&rec.join("site.toml"));

    // A surveyor's run of calibrate-site on the CSV gives the calibration the site file holds.
    let cal = dir.path().join("cal.toml");
    let (points, written) = (
        rec.join("control_points.csv").display().to_string(),
        cal.display().to_string(),
    );
    let out = sitetwin(&[
        "calibrate-site",
        "--points",
        &points,
        "--epsg",
        "6677",
        "--out",
        &written,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let solved = read_calibration(&cal);
    // Over the site (±50 m about its origin, in the grid): the CSV's 0.1 mm rounding apart at most.
    let corners = [-50.0, 50.0].map(|x| [-50.0, 50.0].map(|y| [x, y]));
    for [x, y] in corners.iter().flatten() {
        let at = [ORIGIN_EN_M[0] + x, ORIGIN_EN_M[1] + y, 2.0];
        let d = apart_m(&recorded, &solved, at);
        assert!(d < 1e-3, "site file vs calibrate-site {d} m at {at:?}");
        // The noisy control points recover the truth to what 8 mm GNSS and 2 mm survey allow.
        let d = apart_m(&truth, &solved, at);
        assert!(d < 0.03, "truth vs surveyed calibration {d} m at {at:?}");
    }
    assert!((solved.scale - SCALE).abs() < 5e-4, "{}", solved.scale);
}

#[test]
fn the_grading_scenario_in_a_calibrated_grid_holds_the_default_frame_s_bounds() {
    let dir = tempfile::tempdir().expect("tempdir");
    let frame = dir.path().join("frame.toml");
    write_frame(&frame);
    let (f, o) = (
        frame.display().to_string(),
        dir.path().join("out").display().to_string(),
    );
    let args = [
        "demo",
        "--scenario",
        "grading",
        "--site-frame",
        &f,
        "--out",
        &o,
        "--json",
    ];
    let out = sitetwin(&args);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(stdout.lines().last().unwrap_or_default()).expect("JSON");
    let site_frame = &summary["site_frame"];
    assert_eq!(site_frame["epsg"], 6677, "{site_frame}");
    assert_eq!(site_frame["calibrated"], true, "{site_frame}");
    assert_eq!(site_frame["control_points"], 5, "{site_frame}");
    assert!(
        site_frame["worst_horizontal_m"]
            .as_f64()
            .is_some_and(|r| r < 0.03),
        "{site_frame}"
    );
    let grading = summary["grading"].as_array().expect("grading");
    assert!(!grading.is_empty(), "{summary}");
    for g in grading {
        let area = g["area_error_percent"].as_f64().unwrap_or(f64::NAN);
        let agreement = g["cell_agreement_percent"].as_f64().unwrap_or(f64::NAN);
        assert!(area.abs() <= 1.0, "graded area off by {area} %: {g}");
        assert!(agreement >= 99.0, "cell agreement {agreement} %: {g}");
        assert!(g["cells_seen"].as_u64().is_some_and(|n| n >= 700), "{g}");
    }
    eprintln!("calibrated grid: {site_frame}; grading {grading:?}");
}
