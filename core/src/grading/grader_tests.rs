use super::*;
use crate::grading::DesignPlane;
use std::collections::HashMap;

const S: i64 = 1_000_000_000;
const MAP_CELL_M: f64 = 0.05;

/// A map of 5 cm cells, set by rectangles.
#[derive(Default)]
struct Map(HashMap<(i64, i64), MapCell>);

impl Map {
    fn set(&mut self, x: [f64; 2], y: [f64; 2], z_m: f64, stamp_ns: i64) {
        let idx = |v: f64| (v / MAP_CELL_M).round() as i64;
        for j in idx(y[0])..idx(y[1]) {
            for i in idx(x[0])..idx(x[1]) {
                self.0.insert(
                    (i, j),
                    MapCell {
                        z_m,
                        last_observed_ns: stamp_ns,
                    },
                );
            }
        }
    }

    fn cell(&self) -> impl Fn(i64, i64) -> Option<MapCell> + '_ {
        |i, j| self.0.get(&(i, j)).copied()
    }
}

/// \[Molaei\]'s target: 2 m × 4 m at x 10..12, y −2..2, 0.5 m below flat ground at 0.
fn grader() -> Grader {
    let pad = DesignPlane::level("pad", [11.0, 0.0], [2.0, 4.0], -0.5);
    let points = DesignPoints::sample(&pad, [10.0, -2.0], [12.0, 2.0], 0.1, None);
    Grader::new(points, GradingRule::default())
}

/// Moves the bucket over a rectangle in 20 cm steps; returns how many design points came within the pass
/// radius of a tip (counted by brute force).
fn sweep(g: &mut Grader, machine: &str, stamp_ns: i64, x: [f64; 2], y: [f64; 2], z: f64) -> usize {
    let mut tips = Vec::new();
    let mut yy = y[0];
    while yy <= y[1] + 1e-9 {
        let mut xx = x[0];
        while xx <= x[1] + 1e-9 {
            g.bucket_at(machine, stamp_ns, [xx, yy, z]);
            tips.push([xx, yy]);
            xx += 0.2;
        }
        yy += 0.2;
    }
    let r2 = g.rule().bucket_radius_m.powi(2);
    g.points()
        .points()
        .iter()
        .filter(|p| {
            tips.iter()
                .any(|t| (p.x_m - t[0]).powi(2) + (p.y_m - t[1]).powi(2) <= r2)
        })
        .count()
}

#[test]
fn a_cut_seen_by_the_sensor_is_graded_and_credited_to_the_machine_that_made_it() {
    let mut g = grader();
    let mut map = Map::default();
    let before = g.evaluate(0, 0, MAP_CELL_M, map.cell());
    assert!(before.changes.is_empty());
    assert_eq!(
        g.summary().counts,
        [800, 0, 0, 0],
        "nothing seen: unobserved, not invalid"
    );

    map.set([9.0, 13.0], [-3.0, 3.0], 0.0, S / 2);
    g.evaluate(S, 0, MAP_CELL_M, map.cell());
    let s = g.summary();
    assert_eq!(s.counts, [0, 800, 0, 0]);
    assert!(
        (s.cut_remaining_m3 - 4.0).abs() < 1e-9,
        "{}",
        s.cut_remaining_m3
    );

    // ex1 cuts the left half to design at 1 s; the sensor sees it at 1.5 s.
    sweep(&mut g, "ex1", S, [10.0, 11.0], [-2.0, 2.0], -0.5);
    map.set([10.0, 11.0], [-2.0, 2.0], -0.5, 3 * S / 2);
    let e = g.evaluate(2 * S, S, MAP_CELL_M, map.cell());
    assert_eq!(e.changes.len(), 400);
    assert_eq!(e.by_machine.len(), 1);
    let (machine, totals) = e.by_machine[0];
    assert_eq!(g.machines()[machine.expect("attributed") as usize], "ex1");
    assert!((totals.area_gained_m2 - 4.0).abs() < 1e-9);
    assert!((g.summary().graded_area_m2 - 4.0).abs() < 1e-9);
    assert!((g.summary().cut_remaining_m3 - 2.0).abs() < 1e-9);
}

#[test]
fn a_cut_the_sensor_cannot_see_is_stale_not_graded() {
    let mut g = grader();
    let mut map = Map::default();
    map.set([9.0, 13.0], [-3.0, 3.0], -0.5, S / 2);
    g.evaluate(S, 0, MAP_CELL_M, map.cell());
    assert!((g.summary().graded_area_m2 - 8.0).abs() < 1e-9);

    // The bucket works the right quarter at 3 s; a pit wall hides it from the sensor afterwards.
    let passed = sweep(&mut g, "ex1", 3 * S, [11.5, 12.0], [-2.0, 2.0], -0.6);
    let early = g.evaluate(4 * S, 3 * S, MAP_CELL_M, map.cell());
    assert!(
        early.changes.is_empty(),
        "within stale_after the status holds"
    );
    let late = g.evaluate(6 * S, 3 * S, MAP_CELL_M, map.cell());
    let stale = g.summary().counts[PointStatus::Stale as usize];
    assert!(passed > 300, "{passed}");
    assert_eq!(stale, passed);
    assert!(late.changes.iter().all(|c| c.to == PointStatus::Stale));
    assert!((late.by_machine[0].1.area_lost_m2 - stale as f64 * 0.01).abs() < 1e-9);
    assert!((g.summary().graded_area_m2 - (8.0 - stale as f64 * 0.01)).abs() < 1e-9);

    // Once seen again (at design), they are valid again.
    map.set([10.5, 12.0], [-2.0, 2.0], -0.52, 7 * S);
    g.evaluate(8 * S, 6 * S, MAP_CELL_M, map.cell());
    assert!((g.summary().graded_area_m2 - 8.0).abs() < 1e-9);
}

#[test]
fn a_bucket_high_above_the_ground_does_not_pass_and_changes_after_the_window_are_unattributed() {
    let mut g = grader();
    let mut map = Map::default();
    map.set([9.0, 13.0], [-3.0, 3.0], 0.0, S / 2);
    g.evaluate(S, 0, MAP_CELL_M, map.cell());
    // Swinging 2 m above the ground: not a pass.
    sweep(&mut g, "ex1", 2 * S, [10.0, 12.0], [-2.0, 2.0], 2.0);
    assert!(g.states().iter().all(|s| s.last_pass_ns == i64::MIN));
    // A change with a pass long before the attribution window: unattributed.
    sweep(&mut g, "ex2", 2 * S, [10.0, 10.6], [-2.0, 2.0], 0.0);
    map.set([10.0, 11.2], [-2.0, 2.0], -0.45, 20 * S);
    let e = g.evaluate(21 * S, 15 * S, MAP_CELL_M, map.cell());
    assert_eq!(e.by_machine.len(), 1);
    assert_eq!(e.by_machine[0].0, None);
    assert!((e.by_machine[0].1.area_gained_m2 - 4.8).abs() < 1e-9);
}
