//! How well the stand masts of `loading` (seed 42) see the standing truck's vessel, through the truck's and
//! the masts' true poses: per frame the survey's volume against the vessel's true fill, its error split into
//! observed cells (flat ones, and steep ones beside a step of 2 cm or more) and padded ones, and how the frame
//! differed from its mast's earlier scans.
//!
//! `cargo run --release -p sitetwin-sim --example loading_probe -- [duration_s 600] [print every n 1]`
//!
//! At the end of each truck's stay (8 s, four rounds of scans, after its last dump) it prints the estimate
//! against the truth: the figure the loading analysis reports for a full truck.
//!
//! What it showed (issue #7's first increment): the empty vessel reads within 0.01 m³; with heaps the
//! estimate ran 8–28 % high (+13.0 %, +12.5 % and +2.0 % for the three full trucks), from the steep cells
//! (the simulator's heap was flat-topped 10 cm columns, whose faces the masts saw), from padding cells
//! hidden behind heaps with their higher neighbours, and from the bucket waiting over the full truck.
//!
//! Now the heap is a continuous surface (bilinear between cell centres, `raycast::HeightGrid`) whose slopes
//! the angle of repose limits, the binning leaves out points far above their cell's lowest (the waiting
//! bucket) and hidden cells are filled by the local plane of the observed ones: at departure the three full
//! trucks (Spread, OneHeap, Flattened; 5.66, 5.60, 5.60 m³) read +0.90 %, +0.26 % and +0.21 %. The empty
//! vessel still reads −0.008 m³; settled between buckets the first truck reads −0.7 % after one and up to
//! +2.0 % with five (hidden cells beside the heaps, +0.05–0.07 m³).
use nalgebra::Point3;
use sitetwin_core::loading::height_grid::{pad, pad_by_planes};
use sitetwin_core::loading::vessel::PAD_PLANE_RADIUS;
use sitetwin_core::loading::{
    loaded_volume, ScanOutcome, SurveyConfig, VesselConfig, VesselModel, VesselSurvey,
};
use sitetwin_sim::site::{vessel_rim_in_truck, SiteSim};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let duration: f64 = args.get(1).map_or(Ok(600.0), |s| s.parse())?;
    let every: usize = args.get(2).map_or(Ok(1), |s| s.parse())?;
    let masts = ["mast_stand1", "mast_stand2", "mast_stand3", "mast_stand4"];
    let mut sim = SiteSim::named("loading", 42, Some(duration))?.only(&masts)?;
    let fleet = sim
        .world()
        .config()
        .trucks
        .clone()
        .ok_or("loading has trucks")?;
    let (corners, floor_z_m) = vessel_rim_in_truck(&fleet.vessel);
    let model = VesselModel::new(corners, floor_z_m, fleet.vessel.rated_volume_m3)?;
    let config = VesselConfig::default();
    let mut survey = VesselSurvey::new(SurveyConfig::default());
    let mut k_now = usize::MAX;
    let mut line = 0;
    // The last estimate of the standing truck: printed as its figure at departure (a few scans after the
    // last dump, once the survey has settled).
    let mut last: Option<String> = None;
    while let Some(frame) = sim.next_frame() {
        let t = sim.world().t_s();
        let w = sim.world();
        let Some(k) = w
            .trucks
            .iter()
            .position(|k| k.arrive_s.is_some_and(|a| a <= t) && k.leave_s.is_none_or(|l| l > t))
        else {
            continue;
        };
        if k != k_now {
            if let Some(summary) = last.take() {
                println!("{summary}");
            }
            survey = VesselSurvey::new(SurveyConfig::default());
            k_now = k;
        }
        let truth = w.trucks[k].vessel.volume_m3();
        let pose = w.site_from_truck(k, t).expect("standing");
        let site_from_sensor = frame.site_from_machine * frame.machine_from_sensor;
        let pts: Vec<[f32; 3]> = frame
            .cloud
            .xyz
            .iter()
            .map(|p| {
                let q = site_from_sensor * Point3::from(p.map(f64::from));
                [q.x as f32, q.y as f32, q.z as f32]
            })
            .collect();
        let mut scan = model.grid(&config);
        let n = model.bin(&mut scan, &model.site_from_vessel(&pose), &pts, &config);
        let diff = survey.compare(&frame.source, &scan);
        let outcome = survey.add(t, &frame.source, scan);
        let layout = survey.layout().expect("a scan").clone();
        let v = loaded_volume(&model, &layout, &survey.surface(), 0.0);
        // Split the error between observed and padded cells against the vessel's true fill (same grid).
        let surface = survey.surface();
        // The same filling as `loaded_volume`'s: local planes, then the seed's padding for what is left.
        let mask = vec![true; layout.len()];
        let planes = pad_by_planes(&surface, layout.nx, &mask, PAD_PLANE_RADIUS, 0.0);
        let padded = pad(&planes, layout.nx, &mask, 60);
        let (_, _, fill) = w.trucks[k].vessel.grid();
        let true_surface = w.trucks[k].vessel.surface();
        let (mut eo, mut ep, mut np) = (0.0, 0.0, 0);
        let (mut flat_e, mut flat_n, mut steep_e, mut steep_n) = (0.0, 0, 0.0, 0);
        for i in 0..layout.len() {
            let a = model.cell_area_m2(&layout, i);
            // The cell's true mean height (the binned mean's target), not its centre's sample.
            let truth_h = true_surface.cell_mean(i % layout.nx, i / layout.nx);
            match (surface[i], padded[i]) {
                (Some(h), _) => {
                    eo += (h - truth_h) * a;
                    let (ix, iy) = (i % layout.nx, i / layout.nx);
                    let nb = |dx: i64, dy: i64| {
                        let (x, y) = (ix as i64 + dx, iy as i64 + dy);
                        if x < 0 || y < 0 || x as usize >= layout.nx || y as usize >= layout.ny {
                            None
                        } else {
                            fill.get(y as usize * layout.nx + x as usize).copied()
                        }
                    };
                    let step = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                        .iter()
                        .filter_map(|&(dx, dy)| nb(dx, dy))
                        .map(|v| (v - truth_h).abs())
                        .fold(0.0, f64::max);
                    if step < 0.02 {
                        flat_e += (h - truth_h) * a;
                        flat_n += 1;
                    } else {
                        steep_e += (h - truth_h) * a;
                        steep_n += 1;
                    }
                }
                (None, Some(h)) => {
                    ep += (h - truth_h) * a;
                    np += 1;
                }
                _ => {}
            }
        }
        last = Some(format!(
            "departure {} {:?} full at {:?} s: truth {truth:.3} est {:.3} err {:+.3} m³ ({:+.2}%) at t {t:.1}",
            w.trucks[k].id,
            w.trucks[k].pattern,
            w.trucks[k].full_s,
            v.volume_m3,
            v.volume_m3 - truth,
            100.0 * (v.volume_m3 - truth) / truth.max(1e-9)
        ));
        line += 1;
        if line % every == 0 || outcome == ScanOutcome::Changed {
            println!("t {t:6.1} {} {:12} binned {n:5} scans {:2} {:7} truth {truth:.3} est {:.3} err {:+.3} m³ ({:+.2}%) observed {:.2} err observed {eo:+.3} padded {ep:+.3} ({np} cells) flat {flat_e:+.3}/{flat_n} steep {steep_e:+.3}/{steep_n} diff {:?}",
                w.trucks[k].id, frame.source, survey.len(), format!("{outcome:?}"), v.volume_m3, v.volume_m3 - truth,
                100.0 * (v.volume_m3 - truth) / truth.max(1e-9), v.observed_share, diff.map(|d| (d.common_cells, (d.mean_m * 1000.0).round() / 1000.0, (d.changed_share * 1000.0).round() / 1000.0)));
        }
    }
    if let Some(summary) = last {
        println!("{summary}");
    }
    Ok(())
}
