//! The map follows the ground being cut, seen the way a cab LiDAR sees it: rays cast from 3 m up into a pit
//! with vertical walls (mixed returns on the cells the walls cross, grazing rays on the far wall, a shadow
//! behind the near wall) while a bucket sweeps over the cut, with the default noise model.

use super::*;

const S: i64 = 1_000_000_000;
const SENSOR_M: [f64; 3] = [0.0, 0.0, 3.0];
/// The existing pit: 50 cm deep, x 3–5 m, y −1–1 m.
const PIT: [f64; 4] = [3.0, 5.0, -1.0, 1.0];
/// The step cut inside it, 35 cm below the pit floor from `CUT_AT`.
const CUT: [f64; 4] = [3.6, 4.6, -0.5, 0.5];
const PIT_Z_M: f64 = -0.5;
const CUT_Z_M: f64 = -0.85;
const CUT_AT: i64 = 6 * S;

/// Deterministic uniform and normal samples (xorshift64*, Box–Muller).
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

fn inside(r: [f64; 4], x: f64, y: f64) -> bool {
    (r[0]..r[1]).contains(&x) && (r[2]..r[3]).contains(&y)
}

/// The true ground: flat at 0, the pit floor, and (once cut) the step `depth_m` below it.
fn ground_m(x: f64, y: f64, cut_depth_m: f64) -> f64 {
    if inside(CUT, x, y) {
        PIT_Z_M - cut_depth_m
    } else if inside(PIT, x, y) {
        PIT_Z_M
    } else {
        0.0
    }
}

/// Range along the unit ray `d` from the sensor to the piecewise-flat ground with vertical walls: walks the
/// segments between the rectangles' edges, hitting a floor inside a segment or a wall at its start.
fn cast_ground(d: [f64; 3], cut_depth_m: f64) -> Option<f64> {
    let o = SENSOR_M;
    let mut ts: Vec<f64> = Vec::new();
    for (axis, edges) in [
        (0, [PIT[0], PIT[1], CUT[0], CUT[1]]),
        (1, [PIT[2], PIT[3], CUT[2], CUT[3]]),
    ] {
        if d[axis].abs() > 1e-12 {
            ts.extend(
                edges
                    .iter()
                    .map(|e| (e - o[axis]) / d[axis])
                    .filter(|t| *t > 0.0),
            );
        }
    }
    ts.push(100.0);
    ts.sort_by(f64::total_cmp);
    let mut t0 = 0.0;
    for t1 in ts {
        let mid = 0.5 * (t0 + t1);
        let floor = ground_m(o[0] + d[0] * mid, o[1] + d[1] * mid, cut_depth_m);
        let z0 = o[2] + d[2] * t0;
        if z0 < floor {
            return Some(t0); // the wall at the segment's start
        }
        let t_floor = (floor - o[2]) / d[2];
        if d[2] < 0.0 && t_floor <= t1 {
            return Some(t_floor);
        }
        t0 = t1;
    }
    None
}

/// Range to an axis-aligned box `[min, max]` (slab method), if the ray hits it.
fn cast_box(d: [f64; 3], min: [f64; 3], max: [f64; 3]) -> Option<f64> {
    let (mut t_near, mut t_far) = (0.0_f64, f64::INFINITY);
    for a in 0..3 {
        if d[a].abs() < 1e-12 {
            if SENSOR_M[a] < min[a] || SENSOR_M[a] > max[a] {
                return None;
            }
            continue;
        }
        let (t1, t2) = ((min[a] - SENSOR_M[a]) / d[a], (max[a] - SENSOR_M[a]) / d[a]);
        t_near = t_near.max(t1.min(t2));
        t_far = t_far.min(t1.max(t2));
    }
    (t_near <= t_far).then_some(t_near)
}

/// One frame: rays aimed at uniform points of x 2–7 m, y −2–2 m on the ground plane, cast against the
/// ground and an optional bucket box (which hides the ground behind it and leaves a tenth of its own
/// returns, as after the self-filter), with 2 cm range noise along the ray.
fn frame(
    rng: &mut Rng,
    rays: usize,
    cut_depth_m: f64,
    bucket: Option<([f64; 3], [f64; 3])>,
) -> Vec<[f32; 3]> {
    let mut out = Vec::with_capacity(rays);
    for _ in 0..rays {
        let aim = [2.0 + 5.0 * rng.uniform(), -2.0 + 4.0 * rng.uniform(), 0.0];
        let v = [
            aim[0] - SENSOR_M[0],
            aim[1] - SENSOR_M[1],
            aim[2] - SENSOR_M[2],
        ];
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let d = [v[0] / n, v[1] / n, v[2] / n];
        let ground = cast_ground(d, cut_depth_m);
        let hit = match (ground, bucket.and_then(|(lo, hi)| cast_box(d, lo, hi))) {
            // The self-filter removes the bucket's points; one in ten (its edges) gets through.
            (Some(g), Some(b)) if b < g => (rng.uniform() < 0.1).then_some(b),
            (g, _) => g,
        };
        if let Some(t) = hit {
            let r = t + 0.02 * rng.normal();
            out.push([
                (SENSOR_M[0] + d[0] * r) as f32,
                (SENSOR_M[1] + d[1] * r) as f32,
                (SENSOR_M[2] + d[2] * r) as f32,
            ]);
        }
    }
    out
}

/// The bucket at `t_ns`: 0.9 m wide, 0.5 m long, 0.4 m tall, sweeping x over the cut and back in 2 s, its
/// teeth 5 cm above the new floor, for 1 s after the cut.
fn bucket_at(t_ns: i64) -> Option<([f64; 3], [f64; 3])> {
    let s = (t_ns - CUT_AT) as f64 / S as f64;
    if !(0.0..1.0).contains(&s) {
        return None;
    }
    let phase = (s * std::f64::consts::PI).sin().abs();
    let x = CUT[0] + phase * (CUT[1] - CUT[0] - 0.5);
    let z = CUT_Z_M + 0.05;
    Some(([x, -0.45, z], [x + 0.5, 0.45, z + 0.4]))
}

/// Runs 10 Hz frames up to `end_ns` with the cut of `depth_m` made at [`CUT_AT`]; returns the map.
fn run(depth_m: f64, end_ns: i64, with_bucket: bool) -> ElevationMap {
    let mut map = ElevationMap::new(GridSpec::default(), &FusionConfig::default());
    let src = map.source_id("cab").expect("first source");
    let mut rng = Rng(11);
    let mut t = 0;
    while t <= end_ns {
        let cut = if t >= CUT_AT { depth_m } else { 0.0 };
        let bucket = if with_bucket { bucket_at(t) } else { None };
        let pts = frame(&mut rng, 12_000, cut, bucket);
        map.insert_frame(&ScanFrame::new(&pts, SENSOR_M, t, src))
            .expect("valid frame");
        t += S / 10;
    }
    map
}

/// The sensor sees the ground at (x, y, z): the ray towards it is not stopped more than 5 cm short.
fn in_view(x: f64, y: f64, z: f64) -> bool {
    let v = [x - SENSOR_M[0], y - SENSOR_M[1], z - SENSOR_M[2]];
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let d = [v[0] / n, v[1] / n, v[2] / n];
    cast_ground(d, PIT_Z_M - z.min(PIT_Z_M)).is_some_and(|t| t > n - 0.05)
}

/// Cells in view whose centre lies in `rect` shrunk by `margin_m`: (followed within `tol_m`, in view, worst
/// error).
fn followed(
    map: &ElevationMap,
    rect: [f64; 4],
    margin_m: f64,
    truth_m: f64,
    tol_m: f64,
) -> (usize, usize, f64) {
    let cell = map.spec().cell_size_m;
    let (mut ok, mut seen, mut worst) = (0, 0, 0.0_f64);
    let mut y = rect[2] + margin_m + cell / 2.0;
    while y < rect[3] - margin_m {
        let mut x = rect[0] + margin_m + cell / 2.0;
        while x < rect[1] - margin_m {
            if let Some(c) = map.cell_at(x, y).filter(|_| in_view(x, y, truth_m)) {
                seen += 1;
                let e = (f64::from(c.height_m) - truth_m).abs();
                if e > tol_m && seen - ok <= 5 {
                    eprintln!("({x:.2}, {y:.2}): {c:?}");
                }
                worst = worst.max(e);
                ok += usize::from(e <= tol_m);
            }
            x += cell;
        }
        y += cell;
    }
    (ok, seen, worst)
}

use crate::grid::GridSpec;

#[test]
fn a_35_cm_step_cut_in_a_pit_is_followed_within_2_s_despite_walls_and_the_bucket() {
    // The bucket hides much of the cut for its first second: 2 s after it has gone.
    let map = run(0.35, CUT_AT + 3 * S, true);
    // Cells one cell in from the cut's edge: their ROI never straddles the cut's own wall.
    let (ok, seen, worst) = followed(&map, CUT, 0.1, CUT_Z_M, 0.03);
    assert!(
        seen >= 60,
        "the cut is in view: {seen} cells observed after it"
    );
    assert!(
        ok == seen,
        "{ok} of {seen} cut cells within 3 cm after 2 s; worst {worst:.3} m"
    );
    // The pit floor around the cut (beyond the near wall's shadow) and the ground outside did not move.
    let (ok, seen, worst) = followed(&map, [4.7, 4.9, -0.9, 0.9], 0.0, PIT_Z_M, 0.03);
    assert!(
        seen > 0 && ok == seen,
        "pit floor: {ok} of {seen}, worst {worst:.3}"
    );
}

#[test]
fn a_5_cm_cut_is_followed_within_2_s() {
    let map = run(0.05, CUT_AT + 2 * S, false);
    let (ok, seen, worst) = followed(&map, CUT, 0.1, PIT_Z_M - 0.05, 0.02);
    assert!(seen >= 60, "{seen} cells observed");
    assert!(
        ok * 100 >= seen * 99,
        "{ok} of {seen} within 2 cm; worst {worst:.3} m"
    );
}

#[test]
fn without_a_cut_the_pit_stays_put() {
    let map = run(0.0, CUT_AT + 2 * S, false);
    let (ok, seen, worst) = followed(&map, CUT, 0.1, PIT_Z_M, 0.02);
    assert!(
        seen >= 60 && ok == seen,
        "{ok} of {seen}; worst {worst:.3} m"
    );
}
