//! The third-party columns recording's photogrammetry epoch (`cloud/epoch_11.laz`, written by
//! `tests/python/write_columns_bag.py` with laspy + lazrs: every visible surface sampled every 1 cm with
//! 5 mm of noise, site frame, the seven columns 11 h after the bag's first epoch) through `sitetwin
//! import-cloud` into a running site — router, hub and analytics as `sitetwin` processes over TCP loopback —
//! and every column's `column_progress` row at the file's stamp held to the writer's truth within 2 mm per
//! metre (issue #8's bound).

mod common;
use arrow_array::{Float64Array, StringArray, TimestampNanosecondArray};
use common::sitetwin;
use sitetwin_tests::{column, free_port, read_parquet_dir, wait_for, Service};
use std::path::Path;
use std::time::Duration;

const SITE: &str = "thirdparty";

/// `pipeline_stats` has the hub's final (stopped) row.
fn hub_stopped(out: &Path) -> Option<()> {
    let batches =
        read_parquet_dir(&out.join("pipeline_stats").join(format!("site={SITE}"))).ok()?;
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
fn the_third_party_laz_epoch_through_import_cloud_is_within_2_mm_per_metre() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let d = dir.path();
    let truth = common::run_python_writer("write_columns_bag.py", d, &[], "truth.json");
    let laz = &truth["laz"];
    let stamp_ns = laz["stamp_ns"].as_i64().expect("the LAZ epoch's stamp");
    let (date, time) = sitetwin_formats::utc::date_time(stamp_ns.div_euclid(1_000_000_000));
    let stamp = format!("{date}T{time}Z");

    // The writer's site file, with the photogrammetry source added to the column sources.
    let site_path = d.join("site.toml");
    let site = std::fs::read_to_string(&site_path)?;
    let listed = "sources = [\"mast1\", \"mast2\", \"mast3\"]";
    assert!(site.contains(listed), "{site}");
    let site = site.replace(listed, "sources = [\"photo\"]").replace(
        "ifc = \"columns.ifc\"\nschedule = \"schedule.csv\"",
        &format!(
            "ifc = \"{}\"\nschedule = \"{}\"",
            d.join("columns.ifc").display(),
            d.join("schedule.csv").display()
        ),
    );
    // The writer's file names no site (a replay names its own); the hub and analytics here are `SITE`'s.
    let site = format!("site = \"{SITE}\"\n{site}");
    std::fs::write(&site_path, &site)?;
    let columns = &site[site.find("[columns]").expect("a [columns] section")..];
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let zenoh = format!("[zenoh]\nconnect = [\"{endpoint}\"]\n");
    let out = d.join("archive");
    std::fs::write(
        d.join("analytics.toml"),
        format!(
            "site = \"{SITE}\"\nout_dir = \"{}\"\nflush_interval_s = 0.3\n{zenoh}{columns}",
            out.display()
        ),
    )?;
    // A dense export keeps 1 cm voxels in the hub's site cloud (the default 5 cm keeps a voxel's first
    // point, a bias of up to half a voxel on a top face).
    std::fs::write(
        d.join("hub.toml"),
        format!("site = \"{SITE}\"\n{zenoh}[site_cloud]\nvoxel_m = 0.01\n"),
    )?;
    let path = |name: &str| d.join(name).display().to_string();
    let _router = Service::start("router", d, &["router", "--listen", &endpoint])?;
    let mut analytics = Service::start(
        "analytics",
        d,
        &["analytics", "--config", &path("analytics.toml")],
    )?;
    let mut hub = Service::start("hub", d, &["hub", "--config", &path("hub.toml")])?;
    let file = path(laz["file"].as_str().expect("the LAZ file"));
    let import = sitetwin(&[
        "import-cloud",
        &file,
        "--site",
        &path("site.toml"),
        "--source",
        "photo",
        "--stamp",
        &stamp,
        "--connect",
        &endpoint,
        "--timeout-s",
        "120",
    ]);
    let stderr = String::from_utf8_lossy(&import.stderr);
    assert!(import.status.success(), "import-cloud failed: {stderr}");
    hub.terminate()?;
    hub.wait_success(Duration::from_secs(60))?;
    wait_for(
        "analytics to archive the hub's final state",
        Duration::from_secs(60),
        || hub_stopped(&out),
    )?;
    analytics.terminate()?;
    analytics.wait_success(Duration::from_secs(60))?;

    let mut rows = Vec::new();
    for b in &read_parquet_dir(&out.join("column_progress").join(format!("site={SITE}")))? {
        let (t, id, h) = (
            column::<TimestampNanosecondArray>(b, "time")?,
            column::<StringArray>(b, "column_id")?,
            column::<Float64Array>(b, "height_m")?,
        );
        rows.extend((0..b.num_rows()).map(|i| (t.value(i), id.value(i).to_string(), h.value(i))));
    }
    let expected = laz["columns"].as_object().expect("the LAZ epoch's truth");
    assert_eq!(rows.len(), expected.len(), "one row per column: {rows:?}");
    let mut failures = Vec::new();
    for (time_ns, id, height_m) in &rows {
        assert_eq!(*time_ns, stamp_ns, "{id}");
        let true_m = expected[id.as_str()]["height_m"]
            .as_f64()
            .expect("a true height");
        let error_mm_per_m = (height_m - true_m).abs() * 1e3 / true_m.max(1e-9);
        println!("{id}: {height_m:.4} m against {true_m:.4} m ({error_mm_per_m:.2} mm/m)");
        if (true_m > 0.0 && error_mm_per_m > 2.0) || (true_m == 0.0 && *height_m != 0.0) {
            failures.push(format!("{id}: {height_m:.4} m against {true_m:.4} m"));
        }
    }
    assert!(
        failures.is_empty(),
        "{failures:?}; analytics log:\n{}",
        analytics.log_text()
    );
    Ok(())
}
