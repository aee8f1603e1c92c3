//! The loading analysis against the simulator's truth (issue #7's bound: the loaded volume within 1 % of
//! the true load at completion): the `loading` scenario (seed 42) until the first truck has left, its four
//! stand masts' frames in the site frame through their true poses (what the hub's sphere registration
//! gives to a few millimetres), fed to [`Loading`] as the analytics service feeds the hub's clouds.
//!
//! truck1 stops off the stand's nominal pose (the drivers stop within ±0.5 m and ±10°) and is filled in
//! several heaps. The template is the one `sim record` writes. A tag read on the approach names it. Measured
//! (debug, 2026-12-21): −0.59 % at departure, 8 passes for its 8 buckets, arrival 7 s, completion 5 s and
//! departure 3 s after the truth. Run again with two masts delivered 15 s and 7 s late, as a lagging hub
//! delivers them: −0.74 %, 8 passes (before the clouds were merged by capture time: −1.18 %).

use nalgebra::Point3;
use sitetwin_analytics::loading::config::{LoadingConfig, Trucks};
use sitetwin_analytics::loading::Loading;
use sitetwin_core::PointCloud;
use sitetwin_proto::msg::TruckTag;
use sitetwin_sim::site::{truck_template_points, vessel_rim_in_truck, SiteSim};
use sitetwin_sim::SIM_EPOCH_NS;

type TestResult = Result<(), Box<dyn std::error::Error>>;

/// A cloud as the hub delivers it: source, capture time, site-frame points.
type Cloud = (String, i64, Vec<[f32; 3]>);

const MASTS: [&str; 4] = ["mast_stand1", "mast_stand2", "mast_stand3", "mast_stand4"];
/// Rays per viewpoint of the template, as `sim record` writes it.
const TEMPLATE_RAYS_PER_VIEW: usize = 2500;

fn sim_s(ns: i64) -> f64 {
    (ns - SIM_EPOCH_NS) as f64 * 1e-9
}

/// How far behind the others the hub delivers two masts' clouds in the skewed run, s (the third-party
/// loading bag measured up to 17 s on a busy hub).
const LATE: [(&str, f64); 2] = [("mast_stand1", 15.0), ("mast_stand3", 7.0)];

#[test]
fn the_first_truck_is_found_filled_to_within_1_percent_and_seen_leaving() -> TestResult {
    first_truck(&[])
}

/// Regression: fed in arrival order, masts delivered late (as a lagging hub delivers them) reset the
/// others' surveys and merged passes; the analysis now orders the clouds by capture time.
#[test]
fn masts_delivered_late_give_the_same_load_and_passes() -> TestResult {
    first_truck(&LATE)
}

fn first_truck(late: &[(&str, f64)]) -> TestResult {
    let dir = tempfile::tempdir()?;
    let mut sim = SiteSim::named("loading", 42, Some(240.0))?.only(&MASTS)?;
    let fleet = sim
        .world()
        .config()
        .trucks
        .clone()
        .ok_or("loading has trucks")?;
    let template = truck_template_points(&fleet.vessel, TEMPLATE_RAYS_PER_VIEW);
    let template_path = dir.path().join("truck_template.ply");
    std::fs::write(
        &template_path,
        sitetwin_formats::write_ply_binary(&PointCloud::from_xyz(template)),
    )?;
    let (corners, floor_z_m) = vessel_rim_in_truck(&fleet.vessel);
    let trucks = Trucks {
        template: template_path,
        vessel_corners_m: corners,
        floor_z_m,
        rated_volume_m3: fleet.vessel.rated_volume_m3,
        stand_m: fleet.stand_m,
        heading_rad: fleet.heading_rad,
        stand_radius_m: fleet.park_offset_m * std::f64::consts::SQRT_2 + 1.0,
        ids: sim.world().trucks.iter().map(|k| k.id.clone()).collect(),
        complete_at: fleet.leave_at_completion,
    };
    let mut loading = Loading::new(
        "test",
        LoadingConfig::default(),
        Some(&trucks),
        None,
        Vec::new(),
        Vec::new(),
        dir.path(),
    )?;
    // A plate reader on the approach reads the first truck 20 s before it stops: its name, not `ids`'.
    let arrive_s = sim.world().trucks[0].arrive_s.ok_or("truck1 arrives")?;
    loading.on_tag(&TruckTag {
        site: "test".into(),
        reader: "gate".into(),
        stamp_ns: SIM_EPOCH_NS + ((arrive_s - 20.0) * 1e9) as i64,
        truck_id: "T-0042".into(),
    });
    let mut newest = 0;
    // Per late mast: its clouds not yet delivered.
    let mut delayed: Vec<std::collections::VecDeque<Cloud>> = vec![Default::default(); late.len()];
    let mut truth_series: Vec<(i64, f64)> = Vec::new();
    while let Some(frame) = sim.next_frame() {
        if let Some(k) = sim.world().trucks.first() {
            truth_series.push((frame.stamp_ns, k.vessel.volume_m3()));
        }
        let site_from_sensor = frame.site_from_machine * frame.machine_from_sensor;
        let site_xyz: Vec<[f32; 3]> = frame
            .cloud
            .xyz
            .iter()
            .map(|p| {
                let q = site_from_sensor * Point3::from(p.map(f64::from));
                [q.x as f32, q.y as f32, q.z as f32]
            })
            .collect();
        newest = frame.stamp_ns;
        match late.iter().position(|(source, _)| *source == frame.source) {
            Some(k) => delayed[k].push_back((frame.source.clone(), frame.stamp_ns, site_xyz)),
            None => loading.on_cloud(&frame.source, frame.stamp_ns, site_xyz),
        }
        for (queue, (_, lag_s)) in delayed.iter_mut().zip(late) {
            while queue
                .front()
                .is_some_and(|d| d.1 + (lag_s * 1e9) as i64 <= newest)
            {
                if let Some((source, stamp_ns, xyz)) = queue.pop_front() {
                    loading.on_cloud(&source, stamp_ns, xyz);
                }
            }
        }
    }
    for (source, stamp_ns, xyz) in delayed.into_iter().flatten() {
        loading.on_cloud(&source, stamp_ns, xyz);
    }
    loading.finish(newest);
    let world = sim.world();
    let truth = &world.trucks[0];
    let load = loading.outcomes().first().ok_or("no load measured")?;
    let truth_m3 = truth.vessel.volume_m3();
    let error = (load.volume_m3 - truth_m3) / truth_m3;
    println!(
        "{}: {:.3} m³ (truth {truth_m3:.3}, {:+.2} %), {} passes, arrived {:.1} s (truth {:?}), complete {:?} (truth {:?}), \
         left {:?} (truth {:?})",
        load.truck_id,
        load.volume_m3,
        100.0 * error,
        load.passes,
        sim_s(load.arrived_ns),
        truth.arrive_s,
        load.complete_ns.map(sim_s),
        truth.full_s,
        load.departed_ns.map(sim_s),
        truth.leave_s
    );
    for v in loading.volumes.iter().step_by(4) {
        let t = truth_series
            .iter()
            .rev()
            .find(|(s, _)| *s <= v.time_ns)
            .map_or(f64::NAN, |x| x.1);
        println!(
            "t {:6.1} scan {:.3} settled {:.3} truth {t:.3} observed {:.2}",
            sim_s(v.time_ns),
            v.volume_m3,
            v.settled_m3,
            v.observed_share
        );
    }
    assert_eq!(load.truck_id, "T-0042");
    assert!(error.abs() <= 0.01, "volume off by {:+.2} %", 100.0 * error);
    let arrived = truth.arrive_s.ok_or("truck1 arrived")?;
    assert!((sim_s(load.arrived_ns) - arrived).abs() <= 8.0, "{load:?}");
    let left = truth.leave_s.ok_or("truck1 left")?;
    let departed = load.departed_ns.map(sim_s).ok_or("no departure seen")?;
    assert!(
        (departed - left).abs() <= 12.0,
        "left at {departed} s, truth {left} s"
    );
    let full = truth.full_s.ok_or("truck1 filled")?;
    let complete = load.complete_ns.map(sim_s).ok_or("no completion")?;
    assert!(
        (complete - full).abs() <= 15.0,
        "complete at {complete} s, truth {full} s"
    );
    assert_eq!(
        load.passes, truth.dumps,
        "passes against the buckets dumped"
    );
    // The archive rows tell the same story, in order.
    let kinds: Vec<&str> = loading.events.iter().map(|e| e.event).collect();
    assert_eq!(kinds.first(), Some(&"arrived"), "{kinds:?}");
    assert_eq!(kinds.last(), Some(&"departed"), "{kinds:?}");
    assert_eq!(
        kinds.iter().filter(|k| **k == "complete").count(),
        1,
        "{kinds:?}"
    );
    assert_eq!(kinds.iter().filter(|k| **k == "pass").count(), load.passes);
    assert_eq!(loading.loads.len(), 1);
    Ok(())
}
