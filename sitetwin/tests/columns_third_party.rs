//! Column progress on a recording sitetwin had no hand in: `tests/python/write_columns_bag.py` (run in
//! `$HOME/.cache/sitetwin/venv`, which `scripts/test` installs) ray-casts three masts at odd poses (one
//! rolled) with a rosette scan pattern over seven columns of its own layout — rectangles turned 0°, 23°,
//! −41° and 90°, round ones of two diameters, on a slab 0.153 m up — rising by lifts among formwork,
//! scaffolding, workers, a container and a wall; writes the bag with `rosbags`, the IFC (millimetres, a
//! rotated site → building → storey) with `ifcopenshell`, the schedule CSV and the site file with its
//! calibration spheres, and keeps every column's true height per hourly epoch (truth.json). `sitetwin
//! replay` runs the bag through edge, hub (sphere registration of the masts) and analytics; every
//! `column_progress` row is held to the truth.
//!
//! Last run (debug build, 2026-12-22, default seed; 22 s): no frame resent. All 48 measured column
//! epochs with concrete are within 2 mm/m (median 0.28, max 1.49 mm/m). One of 70 column epochs has no
//! row: R2 at epoch 9, its newest lift in formwork that shadows its top (analytics says `unseen`).
//! Before the site file's `[grading] surface_interval_s` the test failed: 46 whole-map surface
//! snapshots (47 M rows) held analytics so long that zenoh closed the hub's transport, and a mast's
//! clouds went missing from epochs.

mod common;

use arrow_array::RecordBatch;
use serde_json::Value;
use sitetwin_analytics::archive::read::{read_table, Columns, ReadError};
use std::collections::BTreeMap;
use std::path::Path;

/// The accuracy goal of the column-progress analysis: the as-built height within 2 mm per metre of the
/// column's true height ([Photogrammetry]'s claim, seed 003), m per m.
const HEIGHT_TOLERANCE_M_PER_M: f64 = 0.002;
/// A row belongs to the truth epoch whose scans it falls within this of, s (the masts' scans of one epoch
/// span 40 s; epochs are an hour apart).
const EPOCH_MATCH_S: f64 = 120.0;

/// One `column_progress` row, as far as the test reads it.
#[derive(Debug)]
struct Row {
    time_ns: i64,
    column_id: String,
    height_m: f64,
    planned_height_m: f64,
    status: String,
    method: String,
    points_in_shell: u64,
    top_points: u64,
    sources: u64,
}

/// The rows of one `column_progress` batch read from `path`.
fn rows_of(batch: &RecordBatch, path: &Path) -> Result<Vec<Row>, ReadError> {
    let c = Columns::new(batch, path);
    let (time, id) = (c.time("time")?, c.utf8("column_id")?);
    let (height, planned) = (c.f64("height_m")?, c.f64("planned_height_m")?);
    let (status, method) = (c.utf8("status")?, c.utf8("method")?);
    let (shell, top, sources) = (
        c.u64("points_in_shell")?,
        c.u64("top_points")?,
        c.u64("sources")?,
    );
    Ok((0..batch.num_rows())
        .map(|i| Row {
            time_ns: time.value(i),
            column_id: id.value(i).to_string(),
            height_m: height.value(i),
            planned_height_m: planned.value(i),
            status: status.value(i).to_string(),
            method: method.value(i).to_string(),
            points_in_shell: shell.value(i),
            top_points: top.value(i),
            sources: sources.value(i),
        })
        .collect())
}

/// Every `column_progress` row of the archive at `archive`.
fn read_progress(archive: &Path) -> Vec<Row> {
    let path = archive.join("column_progress");
    read_table(archive, "column_progress", None)
        .and_then(|batches| {
            batches
                .iter()
                .map(|b| rows_of(b, &path))
                .collect::<Result<Vec<_>, _>>()
        })
        .unwrap_or_else(|e| panic!("column_progress: {e}"))
        .into_iter()
        .flatten()
        .collect()
}

fn f64_of(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("truth has no number {key}: {v}"))
}

fn i64_of(v: &Value, key: &str) -> i64 {
    v[key]
        .as_i64()
        .unwrap_or_else(|| panic!("truth has no integer {key}"))
}

#[test]
fn a_third_party_columns_bag_gives_every_columns_height_within_2_mm_per_metre() {
    let dir = tempfile::tempdir().expect("tempdir");
    // `SITETWIN_COLUMNS_BAG_SEED` draws other noise, scan phases and workers (the default is the script's).
    let args: Vec<String> = std::env::var("SITETWIN_COLUMNS_BAG_SEED")
        .map(|s| vec!["--seed".to_string(), s])
        .unwrap_or_default();
    let truth = common::run_python_writer("write_columns_bag.py", dir.path(), &args, "truth.json");
    let summary = common::replay_recording(dir.path());
    println!("replay: {summary}");
    let rows = read_progress(&dir.path().join("archive"));
    let epochs = truth["epochs"].as_array().expect("truth lists epochs");
    let columns = truth["columns"].as_array().expect("truth lists columns");

    // Every row belongs to one truth epoch; every epoch has one row per column.
    let match_ns = (EPOCH_MATCH_S * 1e9) as i64;
    let epoch_of = |t_ns: i64| {
        epochs.iter().position(|e| {
            t_ns >= i64_of(e, "first_ns") - match_ns && t_ns <= i64_of(e, "last_ns") + match_ns
        })
    };
    let mut by_epoch: BTreeMap<usize, Vec<&Row>> = BTreeMap::new();
    let mut failures = Vec::new();
    let mut unmeasured = Vec::new();
    let mut column_epochs = 0usize;
    for r in &rows {
        match epoch_of(r.time_ns) {
            Some(k) => by_epoch.entry(k).or_default().push(r),
            None => failures.push(format!(
                "row at {} ns matches no scan epoch: {r:?}",
                r.time_ns
            )),
        }
    }
    println!("epoch column  true_m  meas_m  err_mm  tol_mm  status       method    top  shell src  truth");
    for (k, e) in epochs.iter().enumerate() {
        let ours = by_epoch.get(&k).map(Vec::as_slice).unwrap_or_default();
        if ours.len() > columns.len() {
            failures.push(format!(
                "epoch {k}: {} rows for {} columns",
                ours.len(),
                columns.len()
            ));
        }
        for c in columns {
            let id = c["name"].as_str().expect("column name");
            let t = &e["columns"][id];
            column_epochs += 1;
            let (true_m, planned_m) = (f64_of(t, "height_m"), f64_of(t, "planned_height_m"));
            let Some(r) = ours.iter().find(|r| r.column_id == id) else {
                // No row is right only where nothing can be measured: the newest lift in formwork whose
                // boards, 5 cm above the concrete, shadow its top from the masts (analytics says `unseen`
                // rather than the lift below's height).
                match t["formwork"] == true {
                    true => unmeasured.push(format!("epoch {k} {id}")),
                    false => failures.push(format!("epoch {k}: no row of {id}")),
                }
                continue;
            };
            let error_m = r.height_m - true_m;
            let tol_m = HEIGHT_TOLERANCE_M_PER_M * true_m;
            let flags = format!(
                "{}{} returns {}",
                if t["formwork"] == true {
                    "formwork "
                } else {
                    ""
                },
                if t["scaffolding"] == true {
                    "scaffolding "
                } else {
                    ""
                },
                t["returns_top_side"]
            );
            println!(
                "{k:>5} {id:<6} {true_m:>6.3} {:>7.4} {:>+7.1} {:>7.1}  {:<12} {:<8} {:>4} {:>6} {:>3}  {flags}",
                r.height_m,
                1e3 * error_m,
                1e3 * tol_m,
                r.status,
                r.method,
                r.top_points,
                r.points_in_shell,
                r.sources
            );
            if (r.planned_height_m - planned_m).abs() > 1e-6 {
                failures.push(format!(
                    "epoch {k} {id}: planned {:.3} m, the schedule's {planned_m:.3} m",
                    r.planned_height_m
                ));
            }
            if true_m > 0.0 {
                if error_m.abs() > tol_m {
                    failures.push(format!(
                        "epoch {k} {id}: {:.4} m against {true_m:.3} m ({:+.1} mm, tolerance {:.1} mm; {} {}, {flags})",
                        r.height_m,
                        1e3 * error_m,
                        1e3 * tol_m,
                        r.method,
                        r.status
                    ));
                }
            } else {
                let expected = if planned_m > 0.0 {
                    "behind"
                } else {
                    "not_started"
                };
                if r.height_m != 0.0 || r.status != expected {
                    failures.push(format!(
                        "epoch {k} {id}: nothing built (planned {planned_m:.3} m), measured {:.4} m {} ({} expected)",
                        r.height_m, r.status, expected
                    ));
                }
            }
        }
    }
    println!("unmeasured (newest lift in formwork, top unseen): {unmeasured:?}");
    assert!(
        unmeasured.len() * 20 <= column_epochs,
        "{} of {column_epochs} column epochs unmeasured: {unmeasured:?}",
        unmeasured.len()
    );
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
