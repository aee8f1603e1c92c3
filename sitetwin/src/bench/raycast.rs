//! `sitetwin bench raycast [--rays N] [--threads T] [--json]`: simulator raycasts per second on a site
//! scene (the cab LiDAR's scan pattern against the scenario's terrain).

use sitetwin_sim::{Scenario, ScenarioConfig};
use std::time::Instant;

/// Arguments of the raycast benchmark.
#[derive(Debug, clap::Args)]
pub struct RaycastArgs {
    /// Rays to cast.
    #[arg(long, default_value_t = 2_000_000)]
    pub rays: u64,
    /// Worker threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

/// Casts the rays split over threads; returns (hits, seconds).
fn cast(scenario: &Scenario, rays: u64, threads: usize) -> anyhow::Result<(u64, f64)> {
    let site_from_sensor = scenario.site_from_machine(0.0) * Scenario::machine_from_sensor();
    let lidar = scenario.config().lidar;
    let scene = scenario.scene();
    let per_thread = rays.div_ceil(threads as u64);
    let started = Instant::now();
    let hits = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads as u64)
            .map(|k| {
                s.spawn(move || {
                    let (first, last) = (k * per_thread, ((k + 1) * per_thread).min(rays));
                    (first..last)
                        .filter(|&n| {
                            scene
                                .raycast_from(
                                    &site_from_sensor,
                                    lidar.ray_direction(n),
                                    lidar.max_range_m,
                                )
                                .is_some()
                        })
                        .count() as u64
                })
            })
            .collect();
        workers
            .into_iter()
            .map(|w| {
                w.join()
                    .map_err(|_| anyhow::anyhow!("a raycast worker panicked"))
            })
            .sum::<anyhow::Result<u64>>()
    })?;
    Ok((hits, started.elapsed().as_secs_f64()))
}

/// Runs the benchmark.
pub fn run(args: &RaycastArgs) -> anyhow::Result<()> {
    let threads = match args.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    let scenario = Scenario::new(ScenarioConfig::default());
    let rays = args.rays.max(1);
    let (_, one_s) = cast(&scenario, rays, 1)?;
    let (hits, all_s) = cast(&scenario, rays, threads)?;
    let result = serde_json::json!({
        "rays": rays,
        "rays_per_s": rays as f64 / all_s,
        "threads": threads,
        "rays_per_s_one_thread": rays as f64 / one_s,
        "hit_share": hits as f64 / rays as f64,
    });
    if args.json {
        println!("{result}");
    } else {
        println!("rays       threads  M rays/s  M rays/s (1 thread)  hit share");
        println!(
            "{:<9}  {:<7}  {:<8.2}  {:<19.2}  {:.3}",
            rays,
            threads,
            rays as f64 / all_s / 1e6,
            rays as f64 / one_s / 1e6,
            hits as f64 / rays as f64
        );
    }
    Ok(())
}
