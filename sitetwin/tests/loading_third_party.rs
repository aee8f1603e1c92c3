//! Loading on a recording sitetwin had no hand in: `tests/python/write_loading_bag.py` (run in
//! `$HOME/.cache/sitetwin/venv`, which `scripts/test` installs) ray-casts three stand masts over two trucks
//! of its own shape, parked off the stand at different poses and filled in six passes (raised-cosine
//! bumps that slump to the angle of repose) with a bucket hovering before each drop, writes the bag with the `rosbags` package, the empty
//! truck's template as PLY and the site file, and integrates its own heap surface for the truth
//! (truth.json). `sitetwin replay` runs the bag through edge, hub and analytics; the `truck_loads` rows
//! are held to the truth.
//!
//! Measured (release, 2026-12-21, four noise seeds of the writer): truckA −0.48 to −0.89 %, truckB +0.45 to
//! +0.66 %, six passes each; the default seed reads −0.50 % and +0.53 to +0.58 % over three runs. Arrivals
//! 3–5 s, completions and departures 4–6 s after the truth (BENCHMARKS.md, "Loading accuracy").

mod common;

use serde_json::Value;
use sitetwin_analytics::archive::read::read_rows;
use sitetwin_analytics::tables::TruckLoadRow;

/// Final volume against the truth's, as a share of it: the bound (the best vendor's claim).
const VOLUME_TOLERANCE: f64 = 0.01;
/// Arrival, completion and departure: at most this long after the truth (a match needs two searches 2 s
/// apart, a departure two failed checks 4 s apart), s.
const LATE_S: f64 = 10.0;

fn i64_of(v: &Value, key: &str) -> i64 {
    v[key]
        .as_i64()
        .unwrap_or_else(|| panic!("truth has no integer {key}"))
}

/// `after_ns` follows `truth_ns` by at most [`LATE_S`] (and precedes it by at most 1 s).
fn assert_soon_after(what: &str, after_ns: i64, truth_ns: i64) {
    let late_s = (after_ns - truth_ns) as f64 * 1e-9;
    assert!(
        (-1.0..=LATE_S).contains(&late_s),
        "{what} {late_s:+.1} s from the truth"
    );
}

#[test]
fn a_third_party_loading_bag_gives_each_trucks_passes_load_and_times() {
    let dir = tempfile::tempdir().expect("tempdir");
    let truth = common::run_python_writer("write_loading_bag.py", dir.path(), &[], "truth.json");
    common::replay_recording(dir.path());
    let loads: Vec<TruckLoadRow> =
        read_rows(&dir.path().join("archive"), None).unwrap_or_else(|e| panic!("truck_loads: {e}"));
    let trucks = truth["trucks"].as_array().expect("truth lists trucks");
    assert_eq!(loads.len(), trucks.len(), "{loads:?}");
    for t in trucks {
        let id = t["truck_id"].as_str().expect("truck id");
        let load = loads
            .iter()
            .find(|l| l.truck_id == id)
            .unwrap_or_else(|| panic!("no load of {id}: {loads:?}"));
        let truth_m3 = t["volume_m3"].as_f64().expect("volume");
        let error = (load.final_volume_m3 - truth_m3) / truth_m3;
        println!(
            "{id}: {:.3} m³ (truth {truth_m3:.3}, {:+.2} %), {} passes",
            load.final_volume_m3,
            100.0 * error,
            load.passes
        );
        assert!(
            error.abs() <= VOLUME_TOLERANCE,
            "{id}: {:.3} m³ against {truth_m3:.3} ({:+.2} %)",
            load.final_volume_m3,
            100.0 * error
        );
        assert_eq!(load.passes, t["passes"].as_u64().expect("passes"), "{id}");
        assert_eq!(load.cycle_times_s.len() as u64, load.passes, "{id}");
        assert_soon_after(
            &format!("{id} arrival"),
            load.arrived_ns,
            i64_of(t, "arrived_ns"),
        );
        let departed = load
            .departed_ns
            .unwrap_or_else(|| panic!("{id} never left"));
        assert_soon_after(
            &format!("{id} departure"),
            departed,
            i64_of(t, "departed_ns"),
        );
        let complete = load
            .completed_ns
            .unwrap_or_else(|| panic!("{id} never complete"));
        assert_soon_after(
            &format!("{id} completion"),
            complete,
            i64_of(t, "complete_ns"),
        );
    }
}
