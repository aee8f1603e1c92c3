//! Prints a named scenario's true state every few seconds: machines, soil budget, trucks, graded area.
//! `cargo run -p sitetwin-sim --example site_trace -- loading 240 10`

use sitetwin_sim::site::SiteSim;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("loading", String::as_str);
    let duration: f64 = args.get(2).map_or(Ok(120.0), |s| s.parse())?;
    let every: f64 = args.get(3).map_or(Ok(10.0), |s| s.parse())?;
    let mut sim = SiteSim::named(name, 7, Some(duration))?;
    let mut t = 0.0;
    while t <= duration {
        sim.world_mut().advance_to(t);
        let w = sim.world();
        let mut line = format!("t {t:6.1}");
        for e in &w.excavators {
            let tip = e.site_from_machine(t) * e.machine_from_links()[3];
            let p = tip.translation.vector;
            line += &format!(
                " | {} q {:?} edge ({:.2} {:.2} {:.2}) carried {:.2} cut {:.2}",
                e.config.id,
                e.joints_rad().map(|q| (q * 100.0).round() / 100.0),
                p.x,
                p.y,
                p.z,
                e.carried_m3,
                e.cut_m3
            );
        }
        line += &format!(
            " | ground {:.2} vessels {:.2}",
            w.ledger.to_ground_m3, w.ledger.to_vessels_m3
        );
        for k in w.truck_truth() {
            line += &format!(" | {} {:.2} m³", k.id, k.volume_m3);
        }
        if let Some((_, area, _)) = w.graded_truth(0) {
            line += &format!(" | graded {area:.2} m²");
        }
        println!("{line}");
        t += every;
    }
    Ok(())
}
