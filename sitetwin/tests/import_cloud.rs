//! `sitetwin import-cloud` into a running site: router, hub and analytics as `sitetwin` processes over TCP
//! loopback, a LAZ photogrammetry export of one half-built column (0.6 m square, 2.1 m of a 3.0 m design) in
//! the site frame imported as source `photo`; the `column_progress` row analytics archives must carry the
//! file's stamp and the column's height within the bound of issue #8 (2 mm per metre).

mod common;
use arrow_array::{Float64Array, StringArray, TimestampNanosecondArray};
use common::sitetwin;
use sitetwin_formats::ifc::{write_ifc_columns, ColumnShape, IfcColumnSpec};
use sitetwin_tests::{column, free_port, read_parquet_dir, wait_for, Service};
use std::path::Path;
use std::time::Duration;

const SITE: &str = "colsite";
const STAMP: &str = "2026-03-02T17:30:00Z";
const BASE_M: [f64; 3] = [5.0, 5.0, 0.0];
const WIDTH_M: f64 = 0.6;
const BUILT_M: f64 = 2.1;

/// A small deterministic generator: uniform in [0, 1) and Gaussian by Box–Muller.
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    fn gauss(&mut self, sigma: f64) -> f64 {
        let (u, v) = (self.uniform().max(1e-12), self.uniform());
        sigma * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// Points on the column's four sides and top every 1 cm and on a ground ring 0.4–1.5 m from its axis every
/// 2 cm, each coordinate with 5 mm of noise, site frame.
fn column_points() -> Vec<[f64; 3]> {
    let mut noise = Noise(3);
    let half = WIDTH_M / 2.0;
    let mut points = Vec::new();
    let steps = |from: f64, to: f64, step: f64| {
        let n = ((to - from) / step).round() as usize;
        (0..=n).map(move |k| from + k as f64 * step)
    };
    for z in steps(0.0, BUILT_M, 0.01) {
        for s in steps(-half, half, 0.01) {
            for (x, y) in [(-half, s), (half, s), (s, -half), (s, half)] {
                points.push([x, y, z]);
            }
        }
    }
    for x in steps(-half, half, 0.01) {
        for y in steps(-half, half, 0.01) {
            points.push([x, y, BUILT_M]);
        }
    }
    for x in steps(-1.5, 1.5, 0.02) {
        for y in steps(-1.5, 1.5, 0.02) {
            if (0.4..=1.5).contains(&x.hypot(y)) {
                points.push([x, y, 0.0]);
            }
        }
    }
    points
        .into_iter()
        .map(|p| {
            [
                BASE_M[0] + p[0] + noise.gauss(0.005),
                BASE_M[1] + p[1] + noise.gauss(0.005),
                BASE_M[2] + p[2] + noise.gauss(0.005),
            ]
        })
        .collect()
}

fn write_laz(path: &Path, points: &[[f64; 3]]) -> anyhow::Result<()> {
    let header = las::Builder::from((1, 4)).into_header()?;
    let mut writer = las::Writer::from_path(path, header)?;
    for p in points {
        writer.write_point(las::Point {
            x: p[0],
            y: p[1],
            z: p[2],
            ..las::Point::default()
        })?;
    }
    writer.close()?;
    Ok(())
}

/// The IFC with the column, the schedule, the site file and the three service configs in `d`.
fn write_site(d: &Path, endpoint: &str, out: &Path) -> anyhow::Result<()> {
    let column = IfcColumnSpec {
        id: "C1".into(),
        global_id: String::new(),
        shape: ColumnShape::Rect {
            width_m: WIDTH_M,
            depth_m: WIDTH_M,
        },
        base_m: BASE_M,
        height_m: 3.0,
        yaw_rad: 0.0,
    };
    std::fs::write(
        d.join("columns.ifc"),
        write_ifc_columns("import", &[column], 1_772_000_000)?,
    )?;
    std::fs::write(
        d.join("schedule.csv"),
        "element_id,planned_start,planned_finish,planned_height_m\n\
         C1,2026-03-01T08:00:00Z,2026-03-04T17:00:00Z,3.0\n",
    )?;
    let columns = format!(
        "[columns]\nifc = \"{}\"\nschedule = \"{}\"\nsources = [\"photo\"]\n",
        d.join("columns.ifc").display(),
        d.join("schedule.csv").display()
    );
    std::fs::write(d.join("site.toml"), format!("site = \"{SITE}\"\n{columns}"))?;
    let zenoh = format!("[zenoh]\nconnect = [\"{endpoint}\"]\n");
    std::fs::write(
        d.join("analytics.toml"),
        format!(
            "site = \"{SITE}\"\nout_dir = \"{}\"\nflush_interval_s = 0.3\n{zenoh}{columns}",
            out.display()
        ),
    )?;
    // A dense export keeps 1 cm voxels in the hub's site cloud: the default 5 cm keeps the first point of
    // each voxel, and with this top face lying on a voxel boundary (2.10 m = 42 × 5 cm) that read 12.6 mm
    // (6 mm/m) high; at 1 cm the median of the face is within 0.3 mm.
    std::fs::write(
        d.join("hub.toml"),
        format!("site = \"{SITE}\"\n{zenoh}[site_cloud]\nvoxel_m = 0.01\n"),
    )?;
    Ok(())
}

/// `pipeline_stats` has the hub's final (stopped) row.
fn hub_stopped(out: &Path) -> Option<()> {
    let dir = out.join("pipeline_stats").join(format!("site={SITE}"));
    let batches = read_parquet_dir(&dir).ok()?;
    batches
        .iter()
        .any(|b| {
            let (Ok(service), Ok(state)) = (
                column::<StringArray>(b, "service"),
                column::<StringArray>(b, "state"),
            ) else {
                return false;
            };
            (0..b.num_rows()).any(|i| service.value(i) == "hub" && state.value(i) == "stopped")
        })
        .then_some(())
}

#[test]
fn an_imported_laz_export_is_measured_at_its_stamp() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let d = dir.path();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let out = d.join("archive");
    write_site(d, &endpoint, &out)?;
    let laz = d.join("col.laz");
    write_laz(&laz, &column_points())?;
    let path = |name: &str| d.join(name).display().to_string();

    let _router = Service::start("router", d, &["router", "--listen", &endpoint])?;
    let mut analytics = Service::start(
        "analytics",
        d,
        &["analytics", "--config", &path("analytics.toml")],
    )?;
    let mut hub = Service::start("hub", d, &["hub", "--config", &path("hub.toml")])?;
    let import = sitetwin(&[
        "import-cloud",
        &path("col.laz"),
        "--site",
        &path("site.toml"),
        "--source",
        "photo",
        "--stamp",
        STAMP,
        "--connect",
        &endpoint,
        "--timeout-s",
        "60",
    ]);
    let stderr = String::from_utf8_lossy(&import.stderr);
    assert!(import.status.success(), "import-cloud failed: {stderr}");
    let stdout = String::from_utf8_lossy(&import.stdout);
    assert!(stdout.contains("acknowledged by the hub"), "{stdout}");

    hub.terminate()?;
    hub.wait_success(Duration::from_secs(30))?;
    wait_for(
        "analytics to archive the hub's final state",
        Duration::from_secs(30),
        || hub_stopped(&out),
    )?;
    analytics.terminate()?;
    analytics.wait_success(Duration::from_secs(60))?;

    let rows = read_parquet_dir(&out.join("column_progress").join(format!("site={SITE}")))?;
    let mut found = Vec::new();
    for b in &rows {
        let (t, id, h) = (
            column::<TimestampNanosecondArray>(b, "time")?,
            column::<StringArray>(b, "column_id")?,
            column::<Float64Array>(b, "height_m")?,
        );
        found.extend((0..b.num_rows()).map(|i| (t.value(i), id.value(i).to_string(), h.value(i))));
    }
    let stamp_ns = sitetwin_formats::utc::parse_datetime_ns(STAMP)?;
    assert_eq!(found.len(), 1, "one epoch of one column: {found:?}");
    let (time_ns, id, height_m) = &found[0];
    assert_eq!((*time_ns, id.as_str()), (stamp_ns, "C1"));
    let error_mm_per_m = (height_m - BUILT_M).abs() * 1e3 / BUILT_M;
    assert!(
        error_mm_per_m <= 2.0,
        "height {height_m:.4} m vs {BUILT_M} m: {error_mm_per_m:.2} mm/m; analytics log:\n{}",
        analytics.log_text()
    );
    Ok(())
}

#[test]
fn import_cloud_names_a_bad_stamp_a_missing_file_and_an_unlisted_source() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let d = dir.path();
    write_site(d, "tcp/127.0.0.1:9", &d.join("archive"))?;
    let laz = d.join("col.laz");
    write_laz(&laz, &column_points()[..1000])?;
    let (site, file) = (
        d.join("site.toml").display().to_string(),
        laz.display().to_string(),
    );
    let missing = d.join("nope.laz").display().to_string();
    let cases: [(&[&str], &str); 4] = [
        (
            &[&file, "--source", "photo", "--stamp", "yesterday"],
            "--stamp",
        ),
        (
            &[&missing, "--source", "photo", "--stamp", STAMP],
            "nope.laz",
        ),
        (
            &[&file, "--source", "mast1", "--stamp", STAMP],
            "[columns] sources",
        ),
        (
            &[&site, "--source", "photo", "--stamp", STAMP],
            "not a .las",
        ),
    ];
    for (args, expected) in cases {
        let mut all = vec!["import-cloud", "--site", &site, "--timeout-s", "2"];
        all.extend_from_slice(args);
        let run = sitetwin(&all);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{args:?} succeeded");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
    }
    Ok(())
}

#[test]
fn import_cloud_fails_within_its_timeout_when_no_hub_answers() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let d = dir.path();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    write_site(d, &endpoint, &d.join("archive"))?;
    let laz = d.join("col.laz");
    write_laz(&laz, &column_points()[..1000])?;
    let _router = Service::start("router", d, &["router", "--listen", &endpoint])?;
    let started = std::time::Instant::now();
    let (site, file) = (
        d.join("site.toml").display().to_string(),
        laz.display().to_string(),
    );
    let run = sitetwin(&[
        "import-cloud",
        &file,
        "--site",
        &site,
        "--source",
        "photo",
        "--stamp",
        STAMP,
        "--connect",
        &endpoint,
        "--timeout-s",
        "3",
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "no hub, yet success");
    assert!(
        stderr.contains("no hub of site colsite acknowledged"),
        "{stderr}"
    );
    assert!(
        started.elapsed() < Duration::from_secs(20),
        "{:?}",
        started.elapsed()
    );
    Ok(())
}
