//! Rays per second of the cab LiDAR against the default terrain (a quick local check; `sitetwin bench
//! raycast` is the benchmark of record).

use sitetwin_sim::{Scenario, ScenarioConfig};
use std::time::Instant;

fn main() {
    let scenario = Scenario::new(ScenarioConfig::default());
    let pose = scenario.site_from_machine(0.0) * Scenario::machine_from_sensor();
    let lidar = scenario.config().lidar;
    let rays = 1_000_000u64;
    let started = Instant::now();
    let hits = (0..rays)
        .filter(|&n| {
            scenario
                .scene()
                .raycast_from(&pose, lidar.ray_direction(n), lidar.max_range_m)
                .is_some()
        })
        .count();
    let s = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let sum: f64 = (0..rays).map(|n| lidar.ray_direction(n)[2]).sum();
    println!(
        "directions only: {:.2} M/s ({sum:.1})",
        rays as f64 / started.elapsed().as_secs_f64() / 1e6
    );
    println!(
        "{:.2} M rays/s, hit share {:.3}",
        rays as f64 / s / 1e6,
        hits as f64 / rays as f64
    );
}

#[allow(dead_code)]
fn directions_only() {}
