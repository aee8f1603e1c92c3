//! `sitetwin report` as a user runs it, on an archive written by the analytics archive writer: two
//! designs graded by a sweeping excavator over two minutes, with every status, cut and fill, and
//! negative productivity when graded area is lost. Every PNG must decode at its size and not be blank,
//! and index.html must link them and carry each design's final numbers.
//!
//! `SITETWIN_KEEP_REPORT=<dir>` copies the report there, to look at.

mod common;
use common::sitetwin;
use sitetwin_analytics::archive::Archive;
use sitetwin_analytics::tables::{GradingCellRow, GradingRow};
use std::collections::HashSet;
use std::path::Path;

type TestResult = Result<(), Box<dyn std::error::Error>>;

/// 2026-01-01T00:00:00Z, the simulator's epoch.
const T0_NS: i64 = 1_767_225_600_000_000_000;
const RUN_S: i64 = 120;

/// A design: id, west edge, grid step, columns × rows (rows from y = -1 m).
struct Design {
    id: &'static str,
    x0_m: f64,
    step_m: f64,
    cols: usize,
    rows: usize,
}

const DESIGNS: [Design; 2] = [
    Design {
        id: "pad_a",
        x0_m: 2.0,
        step_m: 0.1,
        cols: 40,
        rows: 20,
    },
    Design {
        id: "pad_b",
        x0_m: 7.0,
        step_m: 0.2,
        cols: 10,
        rows: 10,
    },
];

/// Status and error of point `(i, j)` of design `d` at `t_s`: the bucket sweeps east at 4 m per run;
/// points it passed are valid except every seventh (invalid), those it passed in the last 0.3 m are
/// stale; ahead of it the near half is observed with cut remaining, the rest unobserved. Spoil fell
/// on pad_a's west end from 100 s to 115 s (valid area lost), and pad_b's south rows are overfilled.
fn state(d: &Design, i: usize, j: usize, t_s: f64) -> (&'static str, f64) {
    let x = d.x0_m + (i as f64 + 0.5) * d.step_m;
    let sweep = 2.0 + 7.0 * t_s / RUN_S as f64;
    let wobble = (((i * 7 + j * 13) % 11) as f64 - 5.0) / 100.0;
    let dropped = d.id == "pad_a" && (100.0..115.0).contains(&t_s) && x < 2.5;
    match x {
        _ if dropped => ("invalid", 0.2 + wobble),
        x if x < sweep - 0.3 && d.id == "pad_b" && t_s > 90.0 && j < 4 => {
            ("invalid", -0.15 + wobble)
        }
        x if x < sweep - 0.3 && (i + 3 * j).is_multiple_of(7) => ("invalid", 0.12 + wobble),
        x if x < sweep - 0.3 => ("valid", wobble / 2.0),
        x if x < sweep => ("stale", 0.05 + wobble),
        x if x < sweep + 1.5 => ("invalid", 0.25 + 2.0 * wobble),
        _ => ("unobserved", f64::NAN),
    }
}

fn cells_at(t_s: i64) -> Vec<GradingCellRow> {
    let mut out = Vec::new();
    for d in &DESIGNS {
        for j in 0..d.rows {
            for i in 0..d.cols {
                let (status, error_m) = state(d, i, j, t_s as f64);
                out.push(GradingCellRow {
                    time_ns: T0_NS + t_s * 1_000_000_000,
                    design_id: d.id.into(),
                    x_m: d.x0_m + (i as f64 + 0.5) * d.step_m,
                    y_m: -1.0 + (j as f64 + 0.5) * d.step_m,
                    z_design_m: 10.0,
                    z_actual_m: 10.0 + error_m,
                    status,
                    last_observed_ns: error_m.is_finite().then_some(T0_NS + t_s * 900_000_000),
                });
            }
        }
    }
    out
}

/// Valid area, cut and fill of design `d` at `t_s`.
fn totals(d: &Design, t_s: f64) -> (f64, f64, f64) {
    let area = d.step_m * d.step_m;
    let (mut valid, mut cut, mut fill) = (0.0, 0.0, 0.0);
    for j in 0..d.rows {
        for i in 0..d.cols {
            let (status, e) = state(d, i, j, t_s);
            valid += f64::from(u8::from(status == "valid")) * area;
            cut += e.max(0.0) * area * f64::from(u8::from(e.is_finite()));
            fill += (-e).max(0.0) * area * f64::from(u8::from(e.is_finite()));
        }
    }
    (valid, cut, fill)
}

fn productivity_rows() -> Vec<GradingRow> {
    let mut out = Vec::new();
    for t in (5..=RUN_S).step_by(5) {
        for d in &DESIGNS {
            let (graded, cut, fill) = totals(d, t as f64);
            let (before, _, _) = totals(d, (t - 5) as f64);
            let design_area = (d.cols * d.rows) as f64 * d.step_m * d.step_m;
            let net = graded - before;
            for (machine, share) in [("ex1", 0.8), ("unattributed", 0.2)] {
                out.push(GradingRow {
                    time_ns: T0_NS + t * 1_000_000_000,
                    site_id: "north".into(),
                    design_id: d.id.into(),
                    machine_id: machine.into(),
                    interval_s: 5.0,
                    area_gained_m2: net.max(0.0) * share,
                    area_lost_m2: (-net).max(0.0) * share,
                    productivity_m2_per_s: net * share / 5.0,
                    graded_area_m2: graded,
                    design_area_m2: design_area,
                    percent_complete: graded / design_area * 100.0,
                    cut_remaining_m3: cut,
                    fill_remaining_m3: fill,
                });
            }
        }
    }
    out
}

fn write_archive(root: &Path) -> TestResult {
    let mut archive = Archive::open(root, "north")?;
    archive.write(&productivity_rows())?;
    for t in (20..=RUN_S).step_by(20) {
        archive.write(&cells_at(t))?;
    }
    Ok(())
}

/// Width, height and the number of distinct colours of a PNG.
fn png_stats(path: &Path) -> Result<(u32, u32, usize), Box<dyn std::error::Error>> {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path)?));
    let mut reader = decoder.read_info()?;
    let mut buf = vec![0; reader.output_buffer_size().ok_or("PNG too large")?];
    let info = reader.next_frame(&mut buf)?;
    let channels = info.color_type.samples();
    let colours: HashSet<&[u8]> = buf[..info.buffer_size()].chunks(channels).collect();
    Ok((info.width, info.height, colours.len()))
}

#[test]
fn a_report_has_four_decodable_non_blank_pngs_and_an_index_with_the_final_numbers() -> TestResult {
    let dir = tempfile::tempdir()?;
    let (data, out) = (dir.path().join("archive"), dir.path().join("report"));
    write_archive(&data)?;
    let run = sitetwin(&[
        "report",
        "--data",
        &data.display().to_string(),
        "--out",
        &out.display().to_string(),
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    let expected = [
        ("productivity.png", (1200, 700)),
        ("graded_area.png", (1200, 700)),
        ("status_map.png", (1400, 1200)),
        ("cut_fill.png", (1200, 900)),
    ];
    let index = std::fs::read_to_string(out.join("index.html"))?;
    for (name, size) in expected {
        let (w, h, colours) = png_stats(&out.join(name))?;
        assert_eq!((w, h), size, "{name}");
        // Antialiased text and data in several colours: a blank or one-colour picture has a handful.
        assert!(colours > 40, "{name}: only {colours} colours");
        assert!(
            index.contains(&format!("src=\"{name}\"")),
            "{name} not in index.html"
        );
    }
    // The final numbers per design, as the last interval has them.
    let last = productivity_rows();
    for d in &DESIGNS {
        let row = last
            .iter()
            .rev()
            .find(|r| r.design_id == d.id)
            .ok_or("no row")?;
        assert!(index.contains(&format!("<td>{}</td>", d.id)), "{index}");
        assert!(
            index.contains(&format!("{:.2}", row.graded_area_m2)),
            "{index}"
        );
        assert!(
            index.contains(&format!("{:.1}", row.percent_complete)),
            "{index}"
        );
        assert!(
            index.contains(&format!("{:.3}", row.fill_remaining_m3)),
            "{index}"
        );
    }
    if let Some(keep) = std::env::var_os("SITETWIN_KEEP_REPORT") {
        std::fs::create_dir_all(&keep)?;
        for entry in std::fs::read_dir(&out)? {
            let entry = entry?;
            std::fs::copy(entry.path(), Path::new(&keep).join(entry.file_name()))?;
        }
    }
    Ok(())
}

#[test]
fn a_report_on_an_archive_without_grading_names_the_missing_table() -> TestResult {
    let dir = tempfile::tempdir()?;
    let data = dir.path().display().to_string();
    let out = dir.path().join("report").display().to_string();
    let run = sitetwin(&["report", "--data", &data, "--out", &out]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(stderr.contains("no table grading_productivity"), "{stderr}");
    let run = sitetwin(&["report", "--data", "/nonexistent/archive", "--out", &out]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        !run.status.success() && stderr.contains("/nonexistent/archive"),
        "{stderr}"
    );
    Ok(())
}

#[test]
fn a_loading_archive_gets_the_volume_chart_the_pit_maps_and_a_table_of_loads() -> TestResult {
    use sitetwin_analytics::tables::{PitCellRow, TruckLoadRow, TruckVolumeRow};
    let dir = tempfile::tempdir()?;
    let (data, out) = (dir.path().join("archive"), dir.path().join("report"));
    let mut archive = Archive::open(&data, "quarry")?;
    // Two trucks filled in steps of 1 m³ every 30 s, 2 s scans.
    let mut volumes = Vec::new();
    for (k, truck) in ["t1", "t2"].iter().enumerate() {
        let start = T0_NS + k as i64 * 300_000_000_000;
        for s in (0..200).step_by(2) {
            let settled = f64::from(s / 30);
            volumes.push(TruckVolumeRow {
                time_ns: start + i64::from(s) * 1_000_000_000,
                truck_id: (*truck).into(),
                volume_m3: settled + 0.02 * f64::from(s % 3),
                settled_m3: settled,
                observed_share: 0.9,
                unfilled_share: 0.0,
                confidence: 0.9,
            });
        }
    }
    archive.write(&volumes)?;
    let loads: Vec<TruckLoadRow> = ["t1", "t2"]
        .iter()
        .enumerate()
        .map(|(k, truck)| TruckLoadRow {
            time_ns: T0_NS + k as i64 * 300_000_000_000 + 200_000_000_000,
            site_id: "quarry".into(),
            truck_id: (*truck).into(),
            arrived_ns: T0_NS + k as i64 * 300_000_000_000,
            completed_ns: Some(T0_NS + k as i64 * 300_000_000_000 + 180_000_000_000),
            departed_ns: Some(T0_NS + k as i64 * 300_000_000_000 + 200_000_000_000),
            passes: 6,
            final_volume_m3: 6.0 + 0.123 * k as f64,
            capacity_m3: 6.5,
            completion: (6.0 + 0.123 * k as f64) / 6.5,
            confidence: 0.9,
            cycle_times_s: vec![30.0; 6],
        })
        .collect();
    archive.write(&loads)?;
    let mut cells = Vec::new();
    for (t, dig) in [(T0_NS, 0.0), (T0_NS + 500_000_000_000, 0.8)] {
        for i in 0..20 {
            for j in 0..20 {
                let (x, y) = (f64::from(i) * 0.25, f64::from(j) * 0.25);
                let mound = 2.0 - 0.3 * ((x - 2.5).hypot(y - 2.5));
                cells.push(PitCellRow {
                    time_ns: t,
                    x_m: x,
                    y_m: y,
                    z_lowest_m: mound - dig * (x < 2.5) as u8 as f64,
                });
            }
        }
    }
    archive.write(&cells)?;
    let run = sitetwin(&[
        "report",
        "--data",
        &data.display().to_string(),
        "--out",
        &out.display().to_string(),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let index = std::fs::read_to_string(out.join("index.html"))?;
    for (name, size) in [
        ("truck_volumes.png", (1200, 700)),
        ("pit_map.png", (1400, 700)),
    ] {
        let (w, h, colours) = png_stats(&out.join(name))?;
        assert_eq!((w, h), size, "{name}");
        assert!(colours > 40, "{name}: only {colours} colours");
        assert!(
            index.contains(&format!("src=\"{name}\"")),
            "{name} not in index.html"
        );
    }
    // No grading pictures for an archive without grading, and each load's numbers in the table.
    assert!(!out.join("productivity.png").exists());
    assert!(
        index.contains("<td>t2</td>") && index.contains("6.123"),
        "{index}"
    );
    Ok(())
}

#[test]
fn a_column_archive_gets_a_progress_table_a_chart_per_column_and_the_notifications() -> TestResult {
    use sitetwin_analytics::tables::{ColumnProgressRow, NotificationRow};
    let dir = tempfile::tempdir()?;
    let (data, out) = (dir.path().join("archive"), dir.path().join("report"));
    let mut archive = Archive::open(&data, "tower")?;
    // Four columns scanned daily for six days: C1..C3 rise 0.5 m a day against a plan of 0.6 m; C4 never
    // starts.
    const DAY_NS: i64 = 86_400_000_000_000;
    let mut rows = Vec::new();
    for day in 0..6i32 {
        for (k, id) in ["C1", "C2", "C3", "C4"].iter().enumerate() {
            let height_m = match *id {
                "C4" => 0.0,
                _ => (0.5 * f64::from(day) + 0.1 * k as f64).min(3.0),
            };
            let planned_m = (0.6 * f64::from(day)).min(3.0);
            rows.push(ColumnProgressRow {
                time_ns: T0_NS + i64::from(day) * DAY_NS,
                column_id: (*id).into(),
                global_id: format!("0GUID{k}"),
                height_m,
                volume_m3: height_m * 0.36,
                design_height_m: 3.0,
                percent_complete: 100.0 * height_m / 3.0,
                planned_percent: 100.0 * planned_m / 3.0,
                status: if height_m < planned_m {
                    "behind"
                } else {
                    "on_schedule"
                },
                points_in_shell: 1000,
                planned_height_m: planned_m,
                delay_days: (planned_m - height_m) / 0.6,
                method: "top_face",
                top_points: 200,
                alignment_residual_m: 0.004,
                sources: 1,
                height_sigma_m: 0.0005,
                fused_scans: 1,
            });
        }
    }
    archive.write(&rows)?;
    archive.write(&[NotificationRow {
        time_ns: T0_NS + 2 * DAY_NS,
        channel: "email",
        recipient: "site-manager@example.invalid".into(),
        column_id: "C4".into(),
        status: "behind".into(),
        delivered: true,
        attempts: 1,
        error: None,
        sent_ns: T0_NS + 2 * DAY_NS,
        latency_s: 0.25,
    }])?;
    let run = sitetwin(&[
        "report",
        "--data",
        &data.display().to_string(),
        "--out",
        &out.display().to_string(),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let index = std::fs::read_to_string(out.join("index.html"))?;
    assert!(index.contains("<h2>Column progress</h2>"), "{index}");
    for id in ["C1", "C2", "C3", "C4"] {
        assert!(index.contains(&format!("<td>{id}</td>")), "{id}: {index}");
    }
    // The latest rows: C3 at day 5 is 2.7 m of 3.0 m (90.0 %) against a plan of 100.0 %.
    assert!(
        index.contains("2.700") && index.contains("90.0") && index.contains("0GUID2"),
        "{index}"
    );
    assert!(
        index.contains("<h2>Notifications</h2>") && index.contains("site-manager@example.invalid")
    );
    // One chart with a panel per column: two rows of three.
    let (w, h, colours) = png_stats(&out.join("column_progress.png"))?;
    assert_eq!((w, h), (1200, 120 + 2 * 330));
    assert!(colours > 40, "only {colours} colours");
    assert!(index.contains("src=\"column_progress.png\""), "{index}");
    assert!(!out.join("productivity.png").exists());
    if let Some(keep) = std::env::var_os("SITETWIN_KEEP_REPORT") {
        std::fs::create_dir_all(&keep)?;
        std::fs::copy(
            out.join("column_progress.png"),
            Path::new(&keep).join("column_progress.png"),
        )?;
    }
    Ok(())
}
