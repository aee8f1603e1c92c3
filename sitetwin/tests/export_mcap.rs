//! `sitetwin export mcap` as a user runs it, on an archive written by the analytics archive writer: two
//! sites; on `north` two machines with tilted, turning poses at 10 Hz, their archived clouds (one with no
//! intensity) and three holey surface snapshots. The file is read back by `tests/python/check_mcap_export.py`
//! (the `mcap` reader, google.protobuf from the schemas the file stores, pyarrow for the archive) in the
//! test venv (`scripts/test` installs it), whole and for a time window.

mod common;
use common::{run_python_script, sitetwin};
use sitetwin_analytics::archive::Archive;
use sitetwin_analytics::tables::{CloudPointRow, PoseRow, SurfaceCellRow};
use std::path::Path;
use std::process::Output;
use std::sync::Arc;

type TestResult = Result<(), Box<dyn std::error::Error>>;

/// 2026-01-01T00:00:00Z.
const T0_NS: i64 = 1_767_225_600_000_000_000;
const SECOND_NS: i64 = 1_000_000_000;

fn poses(site: &str, source: &str, phase: f64) -> Vec<PoseRow> {
    (0..300)
        .map(|k| {
            let t = f64::from(k) * 0.1;
            // A turn about a tilted axis: yaw grows with time, a fixed 5° roll.
            let (yaw, roll) = (phase + 0.2 * t, 5f64.to_radians());
            let (cy, sy, cr, sr) = (
                (yaw / 2.0).cos(),
                (yaw / 2.0).sin(),
                (roll / 2.0).cos(),
                (roll / 2.0).sin(),
            );
            PoseRow {
                time_ns: T0_NS + i64::from(k) * SECOND_NS / 10,
                site: site.into(),
                source: source.into(),
                xyz_m: [
                    10.0 * yaw.cos() - 3.0,
                    10.0 * yaw.sin() + 4.5,
                    101.25 + 0.01 * t,
                ],
                wxyz: [cy * cr, cy * sr, sy * sr, sy * cr],
            }
        })
        .collect()
}

fn clouds(site: &str, source: &str, with_intensity: bool) -> Vec<CloudPointRow> {
    let mut rows = Vec::new();
    for frame in 0..15_i64 {
        for k in 0..(500 + 37 * frame) {
            let a = k as f64 * 0.013 + frame as f64;
            rows.push(CloudPointRow {
                time_ns: T0_NS + frame * 2 * SECOND_NS + 17,
                site: Arc::from(site),
                source: Arc::from(source),
                xyz_m: [
                    20.0 * a.cos() + 0.123_456_789,
                    20.0 * a.sin(),
                    99.0 + 0.1 * a,
                ],
                intensity: if with_intensity {
                    (k % 255) as f32
                } else {
                    f32::NAN
                },
            });
        }
    }
    rows
}

fn snapshot(t_s: i64) -> Vec<SurfaceCellRow> {
    let mut rows = Vec::new();
    for j in -10..6 {
        for i in -7..13 {
            if ((-2..2).contains(&i) && (0..3).contains(&j)) || (i > 9 && j < i % 4 - 8) {
                continue; // a hole and a ragged edge
            }
            let (x, y) = ((f64::from(i) + 0.5) * 0.5, (f64::from(j) + 0.5) * 0.5);
            rows.push(SurfaceCellRow {
                time_ns: T0_NS + t_s * SECOND_NS,
                x_m: x,
                y_m: y,
                z_m: 100.0 + 0.2 * x - 0.07 * y * y + 0.003 * t_s as f64,
                sigma_m: 0.01,
                points: 4,
                last_observed_ns: T0_NS + t_s * SECOND_NS - 1,
            });
        }
    }
    rows
}

fn write_archive(root: &Path) -> TestResult {
    let mut north = Archive::open(root, "north")?;
    north.write(&poses("north", "ex1", 0.0))?;
    north.write(&poses("north", "dozer2", 2.0))?;
    north.write(&clouds("north", "ex1", true))?;
    north.write(&clouds("north", "mast_a", false))?;
    for t in [5, 15, 25] {
        north.write(&snapshot(t))?;
    }
    let mut south = Archive::open(root, "south")?;
    south.write(&poses("south", "ex9", 1.0))?;
    Ok(())
}

fn export(root: &Path, extra: &[&str], out: &Path) -> Output {
    let (root, out) = (root.display().to_string(), out.display().to_string());
    let args = ["export", "mcap", "--data", &root, "--out", &out];
    sitetwin(&[&args[..], extra].concat())
}

fn succeed(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn fail_with(out: &Output, message: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "succeeded; expected {message:?}");
    assert!(
        stderr.contains(message),
        "expected {message:?} in: {stderr}"
    );
}

#[test]
fn the_scene_decodes_from_its_own_schemas_to_the_archive_rows() -> TestResult {
    let dir = tempfile::tempdir()?;
    let root = dir.path().join("archive");
    write_archive(&root)?;
    let file = dir.path().join("scene.mcap");
    let out = export(&root, &["--site", "north"], &file);
    succeed(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    for line in [
        "633 messages, site north",
        "/tf: 600",
        "/site/surface: 3",
        "/site/cloud/ex1: 15",
        "/site/cloud/mast_a: 15",
    ] {
        assert!(stdout.contains(line), "{line:?} not in {stdout}");
    }
    let args = [
        file.display().to_string(),
        root.display().to_string(),
        "north".into(),
    ];
    let report = run_python_script("check_mcap_export.py", &args);
    assert!(report.contains("19 passed, 0 failed"), "{report}");

    // A window: from 00:00:09 to 00:00:20.5 keeps poses 90..=205 of each machine, frames 5..=10, one snapshot.
    let window = dir.path().join("window.mcap");
    let out = export(
        &root,
        &[
            "--site",
            "north",
            "--from",
            "2026-01-01T00:00:09Z",
            "--to",
            "2026-01-01T00:00:20.5Z",
        ],
        &window,
    );
    succeed(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("/tf: 232") && stdout.contains("/site/surface: 1"),
        "{stdout}"
    );
    let mut args = vec![
        window.display().to_string(),
        root.display().to_string(),
        "north".into(),
    ];
    args.extend(
        [
            "--from-ns",
            &(T0_NS + 9 * SECOND_NS).to_string(),
            "--to-ns",
            &(T0_NS + 20_500_000_000).to_string(),
        ]
        .map(String::from),
    );
    let report = run_python_script("check_mcap_export.py", &args);
    assert!(report.contains("19 passed, 0 failed"), "{report}");
    Ok(())
}

#[test]
fn archives_without_a_scene_sites_and_bad_windows_are_clear_errors() -> TestResult {
    let dir = tempfile::tempdir()?;
    let root = dir.path().join("archive");
    let file = dir.path().join("out.mcap");
    std::fs::create_dir_all(&root)?;
    fail_with(&export(&root, &[], &file), "nothing to export");
    write_archive(&root)?;
    fail_with(
        &export(&root, &[], &file),
        "has sites north, south; pick one with --site",
    );
    fail_with(
        &export(&root, &["--site", "west"], &file),
        "no site \"west\"; it has north, south",
    );
    let late_first = [
        "--site",
        "north",
        "--from",
        "2026-01-01T00:01:00Z",
        "--to",
        "2026-01-01T00:00:00Z",
    ];
    fail_with(&export(&root, &late_first, &file), "--from is after --to");
    fail_with(&export(&dir.path().join("nowhere"), &[], &file), "nowhere");
    assert!(!file.exists(), "a failed export left {}", file.display());

    // Rows stamped before 1970 cannot be MCAP log times: an error naming the time, and no file.
    let old = dir.path().join("old");
    let mut rows = poses("s", "ex1", 0.0);
    rows.truncate(2);
    rows[1].time_ns = -SECOND_NS;
    Archive::open(&old, "s")?.write(&rows)?;
    fail_with(
        &export(&old, &[], &file),
        "1969-12-31T23:59:59Z is before 1970",
    );
    assert!(!file.exists(), "a failed export left {}", file.display());
    Ok(())
}
