//! `sitetwin bench fuse [--points N] [--frames F] [--threads T] [--json]`: points per second fused into the
//! Bayesian elevation map (issue #5), on the demo's workload: the foundation loop's cab LiDAR (Horizon-class,
//! 24 000 returns a frame at 10 Hz) while the excavator drives its circle, `F` frames taken to the site frame
//! once, then fused lap after lap, each lap later in capture time (the same ground seen again), until `N`
//! points have been fused. Only `ElevationMap::insert_frame` is timed (noise model, rules, tile lookups).
//! With `T > 1`, `T` threads each fuse the whole workload into their own map (a sharded hub, one map
//! shard per core), and the figure is their total.

use sitetwin_core::elevation::{ElevationMap, FuseStats, FusionConfig, ScanFrame, SourceId};
use sitetwin_core::grid::GridSpec;
use sitetwin_core::{transform_cloud, PointCloud};
use sitetwin_sim::{Scenario, ScenarioConfig};
use std::time::Instant;

/// Arguments of the fusion benchmark.
#[derive(Debug, clap::Args)]
pub struct FuseArgs {
    /// Points to fuse per thread (rounded up to whole frames).
    #[arg(long, default_value_t = 20_000_000)]
    pub points: u64,
    /// Distinct simulated frames in one lap (10 Hz).
    #[arg(long, default_value_t = 50)]
    pub frames: u64,
    /// Worker threads (0 = all cores).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

/// One frame in the site frame, ready to fuse.
struct Frame {
    cloud: PointCloud,
    origin_m: [f64; 3],
    stamp_ns: i64,
}

fn workload(frames: u64) -> anyhow::Result<Vec<Frame>> {
    let mut sim = Scenario::new(ScenarioConfig {
        duration_s: frames as f64 / 10.0,
        ..ScenarioConfig::default()
    });
    let mut out = Vec::new();
    while let Some(f) = sim.next_frame() {
        let site_from_sensor = f.site_from_machine * f.machine_from_sensor;
        let t = site_from_sensor.translation.vector;
        out.push(Frame {
            cloud: transform_cloud(&site_from_sensor, &f.cloud),
            origin_m: [t.x, t.y, t.z],
            stamp_ns: f.stamp_ns,
        });
    }
    anyhow::ensure!(!out.is_empty(), "the simulator gave no frames");
    Ok(out)
}

/// Fuses laps of `frames` until `points` valid points have been given to the map (invalid returns are
/// skipped, not counted); returns (stats, seconds, cells).
fn fuse(frames: &[Frame], points: u64) -> anyhow::Result<(FuseStats, f64, usize)> {
    let mut map = ElevationMap::new(GridSpec::default(), &FusionConfig::default());
    let source: SourceId = map.source_id("cab")?;
    let lap_ns = frames.last().map_or(0, |f| f.stamp_ns) - frames[0].stamp_ns + 100_000_000;
    let mut total = FuseStats::default();
    let started = Instant::now();
    let mut lap = 0i64;
    while total.points < points {
        for f in frames {
            let scan = ScanFrame {
                intensity: f.cloud.intensity.as_deref(),
                ..ScanFrame::new(&f.cloud.xyz, f.origin_m, f.stamp_ns + lap * lap_ns, source)
            };
            total.add(&map.insert_frame(&scan)?);
        }
        lap += 1;
    }
    Ok((total, started.elapsed().as_secs_f64(), map.observed_cells()))
}

/// Runs `threads` independent fusions at once; returns (points, wall seconds, cells of one map).
fn fuse_parallel(
    frames: &[Frame],
    points: u64,
    threads: usize,
) -> anyhow::Result<(u64, f64, usize)> {
    let started = Instant::now();
    let results = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads)
            .map(|_| s.spawn(|| fuse(frames, points)))
            .collect();
        workers
            .into_iter()
            .map(|w| {
                w.join()
                    .map_err(|_| anyhow::anyhow!("a fusion worker panicked"))?
            })
            .collect::<anyhow::Result<Vec<_>>>()
    })?;
    let wall_s = started.elapsed().as_secs_f64();
    let fused = results.iter().map(|(s, _, _)| s.points).sum();
    Ok((fused, wall_s, results.first().map_or(0, |r| r.2)))
}

/// Runs the benchmark.
pub fn run(args: &FuseArgs) -> anyhow::Result<()> {
    let threads = match args.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    let frames = workload(args.frames.max(1))?;
    let points = args.points.max(1);
    let (stats, one_s, cells) = fuse(&frames, points)?;
    let one_points = stats.points;
    let (all_points, all_s, _) = if threads == 1 {
        (one_points, one_s, cells)
    } else {
        fuse_parallel(&frames, points, threads)?
    };
    let mpts_per_s = all_points as f64 / all_s / 1e6;
    let result = serde_json::json!({
        "points": all_points,
        "mpts_per_s": mpts_per_s,
        "cells": cells,
        "threads": threads,
        "mpts_per_s_one_thread": one_points as f64 / one_s / 1e6,
        "tiles_mib": cells_mib(cells),
        "fused_share": stats.fused as f64 / stats.points.max(1) as f64,
        "gated_share": stats.gated as f64 / stats.points.max(1) as f64,
        "rejected_share": stats.rejected_variance as f64 / stats.points.max(1) as f64,
        "frames_per_lap": frames.len(),
    });
    if args.json {
        println!("{result}");
    } else {
        println!(
            "points      threads  M pts/s  M pts/s (1 thread)  cells     fused   gated   rejected"
        );
        println!(
            "{:<10}  {:<7}  {:<7.1}  {:<18.1}  {:<8}  {:<6.3}  {:<6.4}  {:.4}",
            all_points,
            threads,
            mpts_per_s,
            one_points as f64 / one_s / 1e6,
            cells,
            stats.fused as f64 / stats.points.max(1) as f64,
            stats.gated as f64 / stats.points.max(1) as f64,
            stats.rejected_variance as f64 / stats.points.max(1) as f64,
        );
    }
    Ok(())
}

/// Lower bound of the map's memory for `cells` observed cells (64 bytes a cell), MiB.
fn cells_mib(cells: usize) -> f64 {
    (cells * std::mem::size_of::<sitetwin_core::elevation::Cell>()) as f64 / (1024.0 * 1024.0)
}
