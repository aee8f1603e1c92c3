//! Rays per second of one sensor of a named scenario after 30 s (`-- <rays> <repeats> <scenario> <sensor>`),
//! through the angular index (a quick local check; `sitetwin bench raycast` is the benchmark of record).

use sitetwin_sim::site::SiteSim;
use sitetwin_sim::SceneView;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let name = std::env::args().nth(3).unwrap_or_else(|| "loading".into());
    let mut site = SiteSim::named(&name, 42, None)?;
    site.world_mut().advance_to(30.0);
    let k: usize = std::env::args().nth(4).map_or(Ok(0), |s| s.parse())?;
    let sensor = site.sensors()[k].clone();
    let pose = site.site_from_sensor(k).ok_or("no such sensor")?;
    let scene = site.world_mut().scene().clone();
    let view = SceneView::new(&scene, &pose);
    let lidar = sensor.lidar;
    let rays: u64 = std::env::args()
        .nth(1)
        .map_or(Ok(2_000_000), |s| s.parse())?;
    let repeats: usize = std::env::args().nth(2).map_or(Ok(3), |s| s.parse())?;
    for _ in 0..repeats {
        let started = Instant::now();
        let hits = (0..rays)
            .filter(|&n| {
                let (az, el) = lidar.ray_angles(n);
                let dir = sitetwin_sim::direction_of((az, el));
                view.cast(az, el, dir, lidar.max_range_m).is_some()
            })
            .count();
        let s = started.elapsed().as_secs_f64();
        println!(
            "{} {:.2} M rays/s, hit share {:.3}",
            sensor.source,
            rays as f64 / s / 1e6,
            hits as f64 / rays as f64
        );
    }
    Ok(())
}
