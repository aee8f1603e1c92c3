//! The IFC reader on files sitetwin had no hand in: `tests/python/write_columns_ifc.py` (run in
//! `$HOME/.cache/sitetwin/venv`, which `scripts/test` installs) writes an IFC4 project with
//! ifcopenshell's API — site, building and storey each offset and turned about z, placed
//! relative to one another, and rectangular and round columns turned on the storey, one profile
//! turned and shifted inside its extrusion — in millimetres and in metres, and computes the truth
//! from its own matrices. Every column read by `read_ifc_columns` must match: base within
//! 0.5 mm, sizes and height within 0.1 mm, the width axis's yaw within 1e-6 rad, GlobalId and
//! Name equal. The site is turned 28° and the columns stand up to 12 m from the storey's origin,
//! so a reader that ignores any rotation is metres off.

mod common;

use serde_json::Value;
use sitetwin_formats::ifc::{read_ifc_columns, ColumnShape, IfcColumnSpec};
use std::f64::consts::PI;

const POSITION_TOLERANCE_M: f64 = 0.5e-3;
const SIZE_TOLERANCE_M: f64 = 0.1e-3;
const YAW_TOLERANCE_RAD: f64 = 1e-6;

/// Writes the project in `units` and returns the columns read from it and the truth.
fn write_and_read(units: &str) -> (Vec<IfcColumnSpec>, Value) {
    let dir = tempfile::tempdir().expect("temp dir");
    let (ifc, truth) = (
        dir.path().join("columns.ifc"),
        dir.path().join("truth.json"),
    );
    let path = |p: &std::path::Path| p.display().to_string();
    let args = [path(&ifc), path(&truth), "--units".into(), units.into()];
    common::run_python_script("write_columns_ifc.py", &args);
    let text = std::fs::read_to_string(&ifc).expect("the script wrote the IFC");
    let truth: Value =
        serde_json::from_str(&std::fs::read_to_string(&truth).expect("truth")).expect("truth JSON");
    (
        read_ifc_columns(&text).expect("sitetwin reads ifcopenshell's IFC"),
        truth,
    )
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("truth has no number `{key}`: {v}"))
}

/// The smallest difference of two angles, modulo `period`.
fn angle_error(a: f64, b: f64, period: f64) -> f64 {
    let d = (a - b).rem_euclid(period);
    d.min(period - d)
}

fn check_column(read: &IfcColumnSpec, truth: &Value) {
    let name = truth["name"].as_str().expect("name");
    assert_eq!(read.id, name);
    assert_eq!(
        Some(read.global_id.as_str()),
        truth["global_id"].as_str(),
        "{name}"
    );
    let base = truth["base_m"].as_array().expect("base_m");
    for (k, axis) in base.iter().enumerate() {
        let want = axis.as_f64().expect("coordinate");
        let err = (read.base_m[k] - want).abs();
        assert!(
            err <= POSITION_TOLERANCE_M,
            "{name} base[{k}]: {} vs {want}",
            read.base_m[k]
        );
    }
    let height_err = (read.height_m - num(truth, "height_m")).abs();
    assert!(
        height_err <= SIZE_TOLERANCE_M,
        "{name} height {}",
        read.height_m
    );
    match (read.shape, truth["shape"].as_str()) {
        (ColumnShape::Rect { width_m, depth_m }, Some("rect")) => {
            let (w, d) = (num(truth, "width_m"), num(truth, "depth_m"));
            assert!(
                (width_m - w).abs() <= SIZE_TOLERANCE_M,
                "{name} width {width_m}"
            );
            assert!(
                (depth_m - d).abs() <= SIZE_TOLERANCE_M,
                "{name} depth {depth_m}"
            );
            // A rectangle is symmetric under a half turn; a square (none here) under a quarter.
            let period = if (w - d).abs() < SIZE_TOLERANCE_M {
                PI / 2.0
            } else {
                2.0 * PI
            };
            let err = angle_error(read.yaw_rad, num(truth, "yaw_rad"), period);
            assert!(
                err <= YAW_TOLERANCE_RAD,
                "{name} yaw {} vs {}",
                read.yaw_rad,
                truth["yaw_rad"]
            );
            assert!(read.yaw_rad > -PI && read.yaw_rad <= PI);
        }
        (ColumnShape::Round { diameter_m }, Some("round")) => {
            let err = (diameter_m - num(truth, "diameter_m")).abs();
            assert!(err <= SIZE_TOLERANCE_M, "{name} diameter {diameter_m}");
        }
        (shape, want) => panic!("{name}: read {shape:?}, truth {want:?}"),
    }
}

fn check(units: &str) {
    let (read, truth) = write_and_read(units);
    assert_eq!(truth["units"].as_str(), Some(units));
    let columns = truth["columns"].as_array().expect("columns");
    assert!(columns.len() >= 7, "{}", columns.len());
    assert_eq!(read.len(), columns.len());
    for (read, truth) in read.iter().zip(columns) {
        check_column(read, truth);
    }
}

#[test]
fn ifcopenshell_columns_in_millimetres_match_the_truth() {
    check("mm");
}

#[test]
fn ifcopenshell_columns_in_metres_match_the_truth() {
    check("m");
}
