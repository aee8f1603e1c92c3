//! Grading's accuracy bounds on a recording sitetwin had no hand in: `tests/python/write_grading_bag.py`
//! (run in `$HOME/.cache/sitetwin/venv`, which `scripts/test` installs) ray-casts a fixed mast LiDAR over
//! a pit with its own terrain, writes the bag with the `rosbags` package and a sloped, chamfered TIN
//! design with Python's `xml.etree`, and computes from its own geometry what a perfect grader reports at
//! the end (truth.json). `sitetwin replay` then runs the bag through edge, hub and analytics, and the
//! final `grading_cells` snapshot and `grading_productivity` row are held to the bounds of issue
//! "Analytics I: grading": graded area within 1 % of the truth, status agreement ≥ 99 % over the points
//! the sensor saw, never-seen points `unobserved`, and the design area the TIN's on the design grid.

mod common;

use serde_json::Value;
use sitetwin_analytics::archive::read::read_rows;
use sitetwin_analytics::tables::{GradingCellRow, GradingRow};
use std::collections::HashMap;
use std::path::Path;

/// Aggregate graded area: within this share of the truth (issue "Analytics I: grading").
const AREA_TOLERANCE: f64 = 0.01;
/// Per-point status agreement over the points the truth says the sensor saw, at least.
const MIN_AGREEMENT: f64 = 0.99;

/// Writes the recording into `dir` and returns its truth.
fn write_recording(dir: &Path) -> Value {
    // `SITETWIN_GRADING_BAG_SEED` draws other noise and ray directions (the default is the script's own).
    let seed: Vec<String> = std::env::var("SITETWIN_GRADING_BAG_SEED")
        .into_iter()
        .collect();
    common::run_python_writer("write_grading_bag.py", dir, &seed, "truth.json")
}

fn f64_of(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("truth has no number {key}"))
}

fn str_of<'a>(v: &'a Value, key: &str) -> &'a str {
    v[key]
        .as_str()
        .unwrap_or_else(|| panic!("truth point has no {key}: {v}"))
}

/// A design point's grid index, the same for our f64 centres and the truth's rounded ones.
fn grid_key(x_m: f64, y_m: f64, cell_m: f64) -> (i64, i64) {
    (
        (x_m / cell_m - 0.5).round() as i64,
        (y_m / cell_m - 0.5).round() as i64,
    )
}

/// One disagreement, with what both sides say about the point.
fn describe(p: &Value, ours: &GradingCellRow) -> String {
    let z_design = f64_of(p, "z_design_m");
    format!(
        "band {} ({:.2}, {:.2}): truth {} (actual − design {:+.3} m), ours {} ({:+.3} m); {} of 4 ROI cells surely seen, {} possibly",
        str_of(p, "band"),
        ours.x_m,
        ours.y_m,
        str_of(p, "status"),
        p["z_truth_m"].as_f64().map_or(f64::NAN, |z| z - z_design),
        ours.status,
        ours.z_actual_m - ours.z_design_m,
        p["roi_cells_sure"],
        p["roi_cells_possible"],
    )
}

#[test]
fn grading_holds_its_accuracy_bounds_on_a_third_party_recording() {
    let dir = tempfile::tempdir().expect("tempdir");
    let truth = write_recording(dir.path());
    let summary = common::replay_recording(dir.path());
    let frames = truth["frames"].as_u64().expect("frames");
    assert_eq!(summary["frames"].as_u64(), Some(frames), "{summary}");
    assert_eq!(summary["hub_frames"].as_u64(), Some(frames), "{summary}");
    assert_eq!(summary["input_errors"], 0, "{summary}");
    assert_eq!(summary["frames_without_pose"], 0, "{summary}");

    let archive = dir.path().join("archive");
    let cells: Vec<GradingCellRow> =
        read_rows(&archive, None).unwrap_or_else(|e| panic!("grading_cells: {e}"));
    let end_ns = cells.iter().map(|c| c.time_ns).max().expect("a snapshot");
    let last: Vec<&GradingCellRow> = cells.iter().filter(|c| c.time_ns == end_ns).collect();
    let rows: Vec<GradingRow> =
        read_rows(&archive, None).unwrap_or_else(|e| panic!("grading_productivity: {e}"));
    let final_row = rows
        .iter()
        .max_by_key(|r| r.time_ns)
        .expect("a productivity row");
    assert_eq!(
        final_row.time_ns, end_ns,
        "the last row and snapshot close the run together"
    );

    // The design: every 10 cm centre inside the chamfered TIN, nothing else.
    let cell_m = f64_of(&truth, "cell_m");
    let points = truth["design_points_truth"].as_array().expect("points");
    assert_eq!(last.len(), points.len(), "design points");
    let design_area = f64_of(&truth, "design_area_m2");
    assert!(
        (final_row.design_area_m2 - design_area).abs() < 1e-9,
        "design area {} m², the TIN on the 10 cm grid {design_area} m²",
        final_row.design_area_m2
    );
    // The grid's whole cells differ from the TIN's plan area only along the chamfer.
    let tin_area = f64_of(&truth, "tin_area_m2");
    assert!((design_area - tin_area).abs() < 0.005 * tin_area);

    let ours: HashMap<(i64, i64), &GradingCellRow> = last
        .iter()
        .map(|c| (grid_key(c.x_m, c.y_m, cell_m), *c))
        .collect();
    let (mut seen, mut agree) = (0usize, 0usize);
    let (mut disagreements, mut failures) = (Vec::new(), Vec::new());
    // Ours − truth height per row of design points (y index), over the points both call seen.
    let mut row_errors: std::collections::BTreeMap<i64, Vec<f64>> = Default::default();
    for p in points {
        let key = grid_key(f64_of(p, "x_m"), f64_of(p, "y_m"), cell_m);
        let Some(c) = ours.get(&key) else {
            failures.push(format!("truth point {p} is not a design point of ours"));
            continue;
        };
        if (c.z_design_m - f64_of(p, "z_design_m")).abs() > 1e-5 {
            failures.push(format!("design height {} vs truth {p}", c.z_design_m));
        }
        match str_of(p, "status") {
            "valid" | "invalid" => {
                seen += 1;
                if let Some(z) = p["z_truth_m"].as_f64().filter(|_| c.z_actual_m.is_finite()) {
                    row_errors.entry(key.1).or_default().push(c.z_actual_m - z);
                }
                if c.status == str_of(p, "status") {
                    agree += 1;
                } else {
                    disagreements.push(describe(p, c));
                }
            }
            // Never seen (the truck's shadow, out of the field of view): nothing is known.
            "unobserved" if c.status != "unobserved" => failures.push(format!(
                "never seen ({}), but ours says {}: {}",
                str_of(p, "hidden_by"),
                c.status,
                describe(p, c)
            )),
            // Fringe: whether the pipeline sees it is down to the codec's millimetres; no claim.
            _ => {}
        }
    }
    let agreement = agree as f64 / seen.max(1) as f64;
    if agreement < MIN_AGREEMENT {
        failures.push(format!(
            "status agreement {agree}/{seen} = {:.2} % < {:.0} %; disagreeing:\n  {}",
            100.0 * agreement,
            100.0 * MIN_AGREEMENT,
            disagreements.join("\n  ")
        ));
    }

    // The truth's area counts its valid points; fringe points in bands within tolerance may add up to
    // graded_area_fringe_m2. Ours must lie within 1 % of that range.
    let truth_area = f64_of(&truth, "graded_area_m2");
    let fringe_area = f64_of(&truth, "graded_area_fringe_m2");
    let (lo, hi) = (
        truth_area * (1.0 - AREA_TOLERANCE),
        (truth_area + fringe_area) * (1.0 + AREA_TOLERANCE),
    );
    let ours_area = final_row.graded_area_m2;
    let valid_cells = last.iter().filter(|c| c.status == "valid").count() as f64;
    assert!((valid_cells * cell_m * cell_m - ours_area).abs() < 1e-9);
    if !(lo..=hi).contains(&ours_area) {
        failures.push(format!(
            "graded area {ours_area:.2} m², truth {truth_area:.2} m² (+ ≤ {fringe_area:.2} m² fringe): outside {lo:.3}..{hi:.3}"
        ));
    }

    // Before the cut (reported, not bounded: the bounds are on the end state).
    let before_ns = truth["before_cut_ns"].as_i64().expect("before_cut_ns");
    let before = rows
        .iter()
        .filter(|r| r.time_ns <= before_ns)
        .max_by_key(|r| r.time_ns);
    eprintln!(
        "graded area ours {ours_area:.2} m², truth {truth_area:.2} m² (+ ≤ {fringe_area:.2} fringe); \
         agreement {agree}/{seen} = {:.2} %; truth counts {}; before the cut ours {:.2} m², truth {:.2} m²",
        100.0 * agreement,
        truth["counts"],
        before.map_or(f64::NAN, |r| r.graded_area_m2),
        f64_of(&truth, "graded_area_before_cut_m2"),
    );
    if !failures.is_empty() {
        let rows: Vec<String> = row_errors
            .iter()
            .map(|(j, e)| {
                let mean = e.iter().sum::<f64>() / e.len() as f64;
                let worst = e
                    .iter()
                    .copied()
                    .fold(0.0f64, |a, b| if b.abs() > a.abs() { b } else { a });
                format!(
                    "y {:.2}: mean {mean:+.3} m, worst {worst:+.3} m over {}",
                    (*j as f64 + 0.5) * cell_m,
                    e.len()
                )
            })
            .collect();
        failures.push(format!(
            "ours − truth height by row of design points:\n  {}",
            rows.join("\n  ")
        ));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
