//! `sitetwin bench raycast [--scenario S] [--source X] [--at-s T] [--rays N] [--threads T] [--json]`:
//! simulator raycasts per second on a site scene, by default the `loading` scenario after 30 s seen by the
//! excavator's cab LiDAR (terrain with the mound being dug, its own arm and house, the truck at the stand,
//! calibration spheres, masts, a worker), through the same angular index the LiDAR models use.

use sitetwin_sim::site::SiteSim;
use sitetwin_sim::{LidarModel, SceneView};
use std::time::Instant;

/// Arguments of the raycast benchmark.
#[derive(Debug, clap::Args)]
pub struct RaycastArgs {
    /// Named scenario whose scene is cast against.
    #[arg(long, default_value = "loading")]
    pub scenario: String,
    /// Sensor (source name) whose scan pattern and pose are used; default: the scenario's first sensor.
    #[arg(long)]
    pub source: Option<String>,
    /// Scenario time of the scene, s.
    #[arg(long, default_value_t = 30.0)]
    pub at_s: f64,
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
fn cast(
    view: &SceneView,
    lidar: &LidarModel,
    rays: u64,
    threads: usize,
) -> anyhow::Result<(u64, f64)> {
    let per_thread = rays.div_ceil(threads as u64);
    let started = Instant::now();
    let hits = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads as u64)
            .map(|k| {
                s.spawn(move || {
                    let (first, last) = (k * per_thread, ((k + 1) * per_thread).min(rays));
                    (first..last)
                        .filter(|&n| {
                            let (az, el) = lidar.ray_angles(n);
                            let dir = sitetwin_sim::direction_of((az, el));
                            view.cast(az, el, dir, lidar.max_range_m).is_some()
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
    let mut site = SiteSim::named(&args.scenario, 42, None)?;
    site.world_mut().advance_to(args.at_s);
    let k = match &args.source {
        None => 0,
        Some(name) => site
            .sensors()
            .iter()
            .position(|s| &s.source == name)
            .ok_or_else(|| anyhow::anyhow!("{} has no sensor {name:?}", args.scenario))?,
    };
    let sensor = site.sensors()[k].clone();
    let pose = site
        .site_from_sensor(k)
        .ok_or_else(|| anyhow::anyhow!("no sensor {k}"))?;
    let scene = site.world_mut().scene().clone();
    let view = SceneView::new(&scene, &pose);
    let rays = args.rays.max(1);
    let (_, one_s) = cast(&view, &sensor.lidar, rays, 1)?;
    let (hits, all_s) = cast(&view, &sensor.lidar, rays, threads)?;
    let result = serde_json::json!({
        "rays": rays,
        "rays_per_s": rays as f64 / all_s,
        "threads": threads,
        "rays_per_s_one_thread": rays as f64 / one_s,
        "hit_share": hits as f64 / rays as f64,
        "objects": scene.objects.len(),
        "scenario": args.scenario,
        "source": sensor.source,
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
