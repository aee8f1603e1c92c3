//! Cost per point of the Bayesian map fusion, without criterion or the simulator:
//! `cargo run --release -p sitetwin-core --example fuse_cost`.
//!
//! A Horizon-like frame (24 000 returns of a 82° × 25° rosette from 3 m above gently rolling ground, ranges
//! 5–60 m) swept across 20 headings, fused lap after lap with advancing capture time. Prints the best of
//! several runs in M points/s. `sitetwin bench fuse` measures the same on simulated frames.

use sitetwin_core::elevation::{ElevationMap, FusionConfig, ScanFrame};
use sitetwin_core::grid::GridSpec;
use std::hint::black_box;
use std::time::Instant;

const POINTS: usize = 24_000;
const FRAMES: usize = 20;
const RUNS: usize = 7;
const LAPS: usize = 20;

fn ground_m(x: f64, y: f64) -> f64 {
    0.3 * (x * 0.21).sin() + 0.2 * (y * 0.17).cos()
}

/// One frame: rays from `origin` at heading `yaw`, hitting the ground (two fixed-point steps suffice for
/// the gentle relief).
fn frame(origin: [f64; 3], yaw: f64) -> Vec<[f32; 3]> {
    (0..POINTS)
        .map(|i| {
            let t = i as f64 / POINTS as f64;
            let az = yaw + 0.71 * (t * 2.0 * std::f64::consts::PI * 37.0).sin();
            let el = -0.05 - 0.17 * (0.5 + 0.5 * (t * 2.0 * std::f64::consts::PI * 53.0).sin());
            let (dx, dy, dz) = (az.cos() * el.cos(), az.sin() * el.cos(), el.sin());
            let max_r = std::env::var("FUSE_MAX_RANGE_M")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(60.0);
            let mut r = (origin[2] / -dz).min(max_r);
            for _ in 0..2 {
                let (x, y) = (origin[0] + r * dx, origin[1] + r * dy);
                r = ((origin[2] - ground_m(x, y)) / -dz).min(max_r);
            }
            let jitter = 0.02 * ((i * 7919) % 1000) as f64 / 1000.0 - 0.01;
            [
                (origin[0] + r * dx) as f32,
                (origin[1] + r * dy) as f32,
                (origin[2] + r * dz + jitter) as f32,
            ]
        })
        .collect()
}

fn main() {
    let frames: Vec<([f64; 3], Vec<[f32; 3]>)> = (0..FRAMES)
        .map(|k| {
            let a = k as f64 * 0.05;
            let origin = [10.0 * a.cos(), 10.0 * a.sin(), 3.0];
            (origin, frame(origin, a + 1.2))
        })
        .collect();
    let mut best = f64::INFINITY;
    let mut cells = 0;
    for _ in 0..RUNS {
        let mut map = ElevationMap::new(GridSpec::default(), &FusionConfig::default());
        let Ok(source) = map.source_id("cab") else {
            return;
        };
        let started = Instant::now();
        let mut stamp_ns = 0i64;
        for _ in 0..LAPS {
            for (origin, pts) in &frames {
                stamp_ns += 100_000_000;
                let scan = ScanFrame::new(black_box(pts), *origin, stamp_ns, source);
                if map.insert_frame(&scan).is_err() {
                    return;
                }
            }
        }
        best = best.min(started.elapsed().as_secs_f64());
        cells = map.observed_cells();
    }
    let points = (POINTS * FRAMES * LAPS) as f64;
    println!(
        "{:.1} M points/s fused (best of {RUNS}), {cells} cells observed",
        points / best / 1e6
    );
}
