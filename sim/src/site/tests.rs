use super::*;
use crate::scene::SceneView;

fn short(name: &str, duration_s: f64) -> SiteSim {
    SiteSim::named(name, 7, Some(duration_s)).expect("valid preset")
}

#[test]
fn every_named_scenario_validates_and_yields_frames_from_every_sensor() {
    for name in SCENARIO_NAMES {
        let config = preset(name, 1).expect("known");
        config.validate().expect("valid");
        let mut sim = SiteSim::new(SiteConfig {
            duration_s: if name == "columns" { 3.0 * 3600.0 } else { 2.5 },
            ..config
        })
        .expect("starts");
        let sensors = sim.sensors().len();
        let mut seen = vec![0u32; sensors];
        for frame in sim.by_ref() {
            seen[frame.sensor] += 1;
            assert!(
                !frame.cloud.is_empty(),
                "{name}: {} saw nothing",
                frame.source
            );
            assert_eq!(frame.cloud.len(), frame.time_offset_s.len());
        }
        assert!(
            seen.iter().all(|&n| n > 0),
            "{name}: frames per sensor {seen:?}"
        );
    }
    assert!(preset("quarry", 1).is_none());
}

#[test]
fn same_seed_same_frames_and_a_subset_sees_the_same_world() {
    let frames = |sim: SiteSim| -> Vec<(String, i64, Vec<[f32; 3]>)> {
        sim.map(|f| (f.source, f.stamp_ns, f.cloud.xyz)).collect()
    };
    let all = frames(short("loading", 1.5));
    assert_eq!(all, frames(short("loading", 1.5)));
    let only = frames(
        short("loading", 1.5)
            .only(&["mast_stand3"])
            .expect("exists"),
    );
    let from_all: Vec<_> = all.into_iter().filter(|f| f.0 == "mast_stand3").collect();
    assert!(!only.is_empty());
    assert_eq!(only, from_all);
    assert!(short("loading", 1.0).only(&["nobody"]).is_err());
}

#[test]
fn cab_frames_carry_joints_at_200_hz_and_gnss_and_imu_at_their_rates() {
    let mut sim = short("grading", 2.0);
    let frames: Vec<_> = sim.by_ref().collect();
    let joints: usize = frames.iter().map(|f| f.joints.len()).sum();
    let imu: usize = frames.iter().map(|f| f.imu.len()).sum();
    let gnss: usize = frames.iter().map(|f| f.gnss.len()).sum();
    // Frames at 0, 0.1, …, 1.9 s: readings up to 1.9 s inclusive.
    assert_eq!(frames.len(), 20);
    assert_eq!(joints, 381);
    assert_eq!(imu, 381);
    assert_eq!(gnss, 20);
    let stamps: Vec<i64> = frames
        .iter()
        .flat_map(|f| f.joints.iter().map(|j| j.stamp_ns))
        .collect();
    assert!(
        stamps.windows(2).all(|w| w[1] - w[0] == 5_000_000),
        "200 Hz, no gaps"
    );
}

#[test]
fn soil_is_conserved_from_the_pit_to_vessels_and_spills() {
    let mut sim = short("loading", 240.0);
    let datum = -10.0;
    let before = sim.world().terrain().volume_above(datum);
    sim.world_mut().advance_to(240.0);
    let w = sim.world();
    let after = w.terrain().volume_above(datum);
    let carried: f64 = w.excavators.iter().map(|e| e.carried_m3).sum();
    let in_vessels: f64 = w.trucks.iter().map(|k| k.vessel.volume_m3()).sum();
    let moved = w.ledger.cut_m3;
    assert!(moved > 4.0, "the excavator dug {moved} m³");
    assert!(
        in_vessels > 0.5 * moved,
        "most of it reached the trucks: {in_vessels} of {moved}"
    );
    // Terrain lost what is now in buckets and vessels, within 1 % of the volume moved.
    let budget = (before - after) - (carried + in_vessels);
    assert!(
        budget.abs() < 0.01 * moved,
        "budget off by {budget} m³ of {moved} m³"
    );
    assert!((w.ledger.to_vessels_m3 - in_vessels).abs() < 1e-6);
}

#[test]
fn the_first_truck_leaves_full_and_the_next_one_comes() {
    let mut sim = short("loading", 360.0);
    sim.world_mut().advance_to(360.0);
    let w = sim.world();
    let first = &w.trucks[0];
    let (arrive, leave) = (
        first.arrive_s.expect("arrived"),
        first.leave_s.expect("left"),
    );
    assert!(
        first.vessel.completion() >= 0.9,
        "left at {}",
        first.vessel.completion()
    );
    assert!(leave > arrive);
    let second = w.trucks[1].arrive_s.expect("scheduled");
    assert!((second - leave - 15.0).abs() < 1e-9);
}

#[test]
fn grading_reaches_most_of_the_pad_at_about_the_papers_rate_with_setbacks() {
    let mut sim = short("grading", 600.0);
    let mut areas = Vec::new();
    for k in 0..=60 {
        sim.world_mut().advance_to(f64::from(k) * 10.0);
        let (_, area, design) = sim.world().graded_truth(0).expect("design");
        assert!((design - 8.0).abs() < 1e-9);
        areas.push(area);
    }
    let last = *areas.last().expect("samples");
    assert!(
        areas[0] == 0.0,
        "nothing is graded before digging: {}",
        areas[0]
    );
    eprintln!("graded area every 10 s: {areas:?}");
    assert!(last > 0.6 * 8.0, "graded {last} m² of 8");
    let rate = last / 580.0;
    assert!(
        (0.008..0.05).contains(&rate),
        "productivity {rate} m²/s (paper: ~0.02)"
    );
}

#[test]
fn a_column_mast_sees_concrete_and_columns_grow_on_the_true_schedule() {
    let mut sim = short("columns", 4.0 * 86_400.0);
    let mut concrete_seen = false;
    let mut last: Vec<f64> = vec![0.0; 12];
    while let Some(_frame) = sim.next_frame() {
        let truth = sim.world().column_truth();
        for (h, c) in last.iter_mut().zip(&truth) {
            assert!(c.height_m >= *h, "{} shrank", c.id);
            *h = c.height_m;
        }
        if !concrete_seen && truth.iter().any(|c| c.height_m > 1.0) {
            let pose =
                sensors::site_from_mast(&sim.world().config().masts[0], sim.world().terrain())
                    * sim.sensors()[0].mount_from_sensor;
            let lidar = sim.sensors()[0].lidar;
            let scene = sim.world_mut().scene().clone();
            let view = SceneView::new(&scene, &pose);
            concrete_seen = (0..20_000u64).any(|n| {
                let (az, el) = lidar.ray_angles(n);
                view.cast(az, el, lidar.ray_direction(n), lidar.max_range_m)
                    .is_some_and(|h| h.material == crate::Material::Concrete)
            });
        }
    }
    assert!(concrete_seen);
    assert!(
        last.iter().any(|&h| h > 3.0),
        "some columns are finished: {last:?}"
    );
}

#[test]
fn the_angular_index_finds_the_same_hits_as_testing_every_object() {
    let mut sim = short("site", 30.0);
    sim.world_mut().advance_to(30.0);
    let info = sim.sensors()[0].clone();
    let pose = sim.world().excavators[0].site_from_machine(30.0) * info.mount_from_sensor;
    let scene = sim.world_mut().scene().clone();
    let view = SceneView::new(&scene, &pose);
    let mut objects_hit = 0;
    for n in 0..30_000u64 {
        let (az, el) = info.lidar.ray_angles(n);
        let dir = info.lidar.ray_direction(n);
        let a = view.cast(az, el, dir, info.lidar.max_range_m);
        let b = scene.raycast_from(&pose, dir, info.lidar.max_range_m);
        assert_eq!(a, b, "ray {n}");
        objects_hit += usize::from(a.is_some_and(|h| h.material != crate::Material::Soil));
    }
    assert!(
        objects_hit > 100,
        "the cab LiDAR sees its arm and the site: {objects_hit}"
    );
}

#[test]
fn point_labels_name_the_surface_each_point_lies_on() {
    use crate::scene::Part;
    // Mid-cycle of the grading machine: the cab LiDAR sees the ground, its boom, arm and bucket.
    let mut sim = short("grading", 40.0);
    let (mut on_links, mut on_ground) = (0, 0);
    while let Some(f) = sim.next_frame() {
        if f.index < 250 || f.index % 10 != 0 {
            continue;
        }
        let e = &sim.world().excavators[0];
        let links = e.machine_from_links();
        let radii = e.config.model.link_radius_m;
        for (p, part) in f.cloud.xyz.iter().zip(&f.parts) {
            let sensor = nalgebra::Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            let machine = f.machine_from_sensor * sensor;
            match *part {
                Part::MachineLink { machine: 0, link } => {
                    // On the link's cylinder: within its radius (+ range noise) of the axis segment.
                    let k = usize::from(link);
                    let a = links[k - 1].translation.vector;
                    let b = links[k].translation.vector;
                    let ab = b - a;
                    let s = ((machine.coords - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                    let off_axis = (machine.coords - (a + ab * s)).norm();
                    assert!(
                        off_axis <= radii[k].min(1.0) + 0.1,
                        "link {link}: {off_axis} m off axis"
                    );
                    on_links += 1;
                }
                Part::Other => {
                    let site = f.site_from_machine * machine;
                    let gap = site.z - sim.world().terrain().height_at(site.x, site.y);
                    on_ground += usize::from(gap.abs() < 0.1);
                }
                _ => {}
            }
        }
    }
    assert!(
        on_links > 500,
        "the cab sees its own arm: {on_links} points"
    );
    assert!(on_ground > 100_000, "{on_ground} ground points");
}

#[test]
fn drivers_stop_off_the_stand_within_half_a_metre_and_ten_degrees_each_differently() {
    let world = World::new(preset("loading", 42).expect("known"));
    let offsets: Vec<(f64, f64, f64)> = world
        .trucks
        .iter()
        .map(|k| {
            let t = k.stand_from_truck.translation.vector;
            (t.x, t.y, k.stand_from_truck.rotation.euler_angles().2)
        })
        .collect();
    assert_eq!(offsets.len(), 3);
    for (dx, dy, yaw) in &offsets {
        assert!(dx.abs() <= 0.5 && dy.abs() <= 0.5, "{offsets:?}");
        assert!(yaw.abs() <= 10f64.to_radians(), "{offsets:?}");
    }
    assert!(
        offsets.windows(2).all(|w| w[0] != w[1]),
        "each driver stops elsewhere: {offsets:?}"
    );
    let patterns: Vec<LoadPattern> = world.trucks.iter().map(|k| k.pattern).collect();
    assert_eq!(
        patterns,
        [
            LoadPattern::Spread,
            LoadPattern::OneHeap,
            LoadPattern::Flattened
        ]
    );
}

#[test]
fn a_full_truck_waits_its_delay_and_a_flattened_load_is_levelled_with_its_volume() {
    let mut config = preset("loading", 42).expect("known");
    let fleet = config.trucks.as_mut().expect("loading has trucks");
    // Two buckets fill this vessel; the first truck's load is levelled.
    fleet.vessel.rated_volume_m3 = 1.6;
    fleet.load_patterns = vec![LoadPattern::Flattened];
    let delay = fleet.leave_delay_s;
    let mut world = World::new(config);
    let mut t = 0.0;
    while world.trucks[0].full_s.is_none() && t < 200.0 {
        t += 1.0;
        world.advance_to(t);
    }
    let truck = &world.trucks[0];
    let full = truck.full_s.expect("full within 200 s");
    assert_eq!(truck.leave_s, Some(full + delay));
    let (_, _, fill) = truck.vessel.grid();
    assert!(fill.iter().all(|h| (h - fill[0]).abs() < 1e-12), "levelled");
    let volume = truck.vessel.volume_m3();
    assert!(volume >= 0.9 * 1.6, "{volume}");
    // It stands, untouched, until it leaves; the next truck comes `gap_s` later.
    world.advance_to(full + delay - 0.5);
    let truth = world.truck_truth();
    assert!(truth[0].standing && (truth[0].volume_m3 - volume).abs() < 1e-12);
    world.advance_to(full + delay + 0.5);
    assert!(!world.truck_truth()[0].standing);
    let gap = world.config().trucks.as_ref().map_or(0.0, |f| f.gap_s);
    assert_eq!(world.trucks[1].arrive_s, Some(full + delay + gap));
}

#[test]
fn the_operator_waits_for_the_next_truck_with_the_bucket_over_the_dig_face() {
    let mut config = preset("loading", 42).expect("known");
    let fleet = config.trucks.as_mut().expect("loading has trucks");
    fleet.vessel.rated_volume_m3 = 1.6;
    let delay = fleet.leave_delay_s;
    let TaskConfig::Loading { dig_m, .. } = config.excavators[0].task.clone() else {
        panic!("the loading machine loads");
    };
    let mut world = World::new(config);
    let mut t = 0.0;
    while world.trucks[0].full_s.is_none() && t < 200.0 {
        t += 1.0;
        world.advance_to(t);
    }
    let full = world.trucks[0].full_s.expect("full within 200 s");
    // Before this fix the bucket stayed where it dumped, over the full truck (it hid the last bucket's
    // soil from every mast) and over the stand the next truck drove onto.
    world.advance_to(full + delay - 1.0);
    let excavator = &world.excavators[0];
    let edge = excavator.site_from_machine(full + delay - 1.0) * excavator.machine_from_links()[3];
    let off_m = (edge.translation.x - dig_m[0]).hypot(edge.translation.y - dig_m[1]);
    assert!(off_m < 1.0, "bucket edge {off_m:.2} m from the dig face");
    let stand = world
        .site_from_truck(0, full + delay - 1.0)
        .expect("standing");
    let from_truck_m = (edge.translation.vector - stand.translation.vector)
        .xy()
        .norm();
    assert!(
        from_truck_m > 4.0,
        "bucket {from_truck_m:.2} m from the truck"
    );
}
