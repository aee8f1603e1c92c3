//! Template registration (\[OPERA\] §2.3.3) against the simulator's truth: the empty-truck template the
//! recorder writes (`designs/truck_template.ply`, from [`truck_template_points`]) found in what a HAP
//! stand mast of the `loading` scenario (seed 42) sees, compared with the truck's true pose.
//!
//! The mast's frames are accumulated in the site frame through their true poses (not the nominal
//! extrinsic, which is off by 3 cm and 0.5°), cropped to 12 m around the stand, and the target's normals
//! turned toward the mast (all stand masts are on the +y side of the stand).
//!
//! The mast is `mast_stand3`, which sees the truck's cab and left side. From `mast_stand2` (behind and
//! to the left) the match converged to a pose pitched 4–8° and 0.3–0.6 m high with one or three frames,
//! and within 3 cm / 0.2° only with five; that view is not asserted here.

use nalgebra::Point3;
use sitetwin_core::registration::template::{
    NormalOrientation, TemplateConfig, TemplateMatch, TemplateModel,
};
use sitetwin_core::Iso3;
use sitetwin_sim::site::{truck_template_points, SiteSim};

/// Rays per viewpoint of the template, as the recorder writes it (`sitetwin record`'s designs).
const TEMPLATE_RAYS_PER_VIEW: usize = 2500;
/// A HAP mast over the stand (mast_stand1 is a sparse Mid-360).
const MAST: &str = "mast_stand3";
/// The stand of the `loading` scenario, site frame, m.
const STAND_M: [f64; 2] = [1.0, 7.5];
/// The crop around the stand, m (the loading analysis knows its stand).
const CROP_M: f64 = 12.0;
/// The first truck arrives at the stand at 25 s; the mast scans every 2 s.
const ARRIVAL_S: f64 = 25.0;

/// The fitness from which the truck counts as found (as in core's synthetic test). Measured here: 0.62
/// with the truck, 0.20 without.
const DETECTED: f64 = 0.35;

/// A mast's frames in the site frame, cropped around the stand.
struct StandView {
    /// Accumulated points, site frame.
    site_xyz: Vec<[f32; 3]>,
    /// True pose of the mast's sensor (fixed), site frame.
    site_from_sensor: Iso3,
    /// Capture times of the frames, s.
    times_s: Vec<f64>,
}

/// `MAST`'s frames of `loading` (seed 42) captured in `[from_s, until_s)`, and the simulation at
/// `until_s`'s last frame.
fn stand_view(from_s: f64, until_s: f64) -> (StandView, SiteSim) {
    let mut sim = SiteSim::named("loading", 42, Some(until_s))
        .expect("the loading preset exists")
        .only(&[MAST])
        .expect("the loading preset has this mast");
    let mut view = StandView {
        site_xyz: Vec::new(),
        site_from_sensor: Iso3::identity(),
        times_s: Vec::new(),
    };
    while let Some(frame) = sim.next_frame() {
        let t_s = sim.world().t_s();
        if t_s < from_s {
            continue;
        }
        // The true extrinsic, so the truth and the cloud agree.
        let site_from_sensor = frame.site_from_machine * frame.machine_from_sensor;
        view.site_from_sensor = site_from_sensor;
        view.times_s.push(t_s);
        view.site_xyz.extend(
            frame
                .cloud
                .xyz
                .iter()
                .map(|p| site_from_sensor * Point3::from(p.map(f64::from)))
                .filter(|p| (p.x - STAND_M[0]).hypot(p.y - STAND_M[1]) <= CROP_M)
                .map(|p| [p.x as f32, p.y as f32, p.z as f32]),
        );
    }
    (view, sim)
}

/// The empty-truck template of the scenario's fleet, truck frame (x forward, z up from the ground).
fn template_model(sim: &SiteSim) -> TemplateModel {
    let fleet = sim
        .world()
        .config()
        .trucks
        .as_ref()
        .expect("loading has trucks");
    let template = truck_template_points(&fleet.vessel, TEMPLATE_RAYS_PER_VIEW);
    TemplateModel::new(&template, &TemplateConfig::default()).expect("a big template")
}

fn find(model: &TemplateModel, view: &StandView) -> TemplateMatch {
    let mast = Point3::from(view.site_from_sensor.translation.vector);
    model
        .find(&view.site_xyz, NormalOrientation::TowardViewpoint(mast))
        .expect("both clouds are large enough")
}

/// Position and rotation error of `estimate` against `truth`, m and degrees.
fn errors(estimate: &Iso3, truth: &Iso3) -> (f64, f64) {
    (
        (estimate.translation.vector - truth.translation.vector).norm(),
        (truth.inverse() * estimate).rotation.angle().to_degrees(),
    )
}

#[test]
fn finds_the_empty_simulated_truck_at_the_stand_within_5_cm_and_1_degree() {
    // Frames at 26, 28 and 30 s: truck1 stands, still empty (the first bucket comes later).
    // Measured: 1.5 cm, 0.31°, fitness 0.62 (one frame alone: 1.6 cm, 0.46°).
    let (view, sim) = stand_view(ARRIVAL_S, ARRIVAL_S + 6.0);
    let world = sim.world();
    let truck = world.truck_truth();
    assert!(
        matches!(truck.as_slice(), [k] if k.standing && k.volume_m3 == 0.0),
        "truck1 should stand empty at {} s: {truck:?}",
        world.t_s()
    );
    // The truck stands still, so its pose at the last frame is its pose at every one.
    let truth = world
        .site_from_truck(0, world.t_s())
        .expect("truck1 is at the stand");
    let found = find(&template_model(&sim), &view);
    let (dt, dr) = errors(&found.target_from_template, &truth);
    println!(
        "{MAST} frames at {:?} s, {} points within {CROP_M} m: off by {:.1} cm, {dr:.2}°, \
         fitness {:.3}, rmse {:.1} cm",
        view.times_s,
        view.site_xyz.len(),
        dt * 100.0,
        found.fitness,
        found.rmse_m * 100.0
    );
    assert!(
        dt <= 0.05 && dr <= 1.0,
        "off by {dt:.3} m, {dr:.2}° (truth {truth:?}, {found:?})"
    );
    assert!(found.fitness >= DETECTED, "fitness {:.3}", found.fitness);
}

#[test]
fn the_stand_before_the_first_truck_scores_below_the_detection_threshold() {
    // Frames at 0, 2 and 4 s (as many as with the truck): truck1 is still more than 40 m away, so
    // it is not in the scene at all. Measured: fitness 0.20 (0.10 from one frame, 0.30 from five: the
    // denser the ground and the excavator, the more template points land near something).
    let (view, sim) = stand_view(0.0, 6.0);
    let world = sim.world();
    assert!(
        view.times_s
            .iter()
            .all(|&t| world.site_from_truck(0, t).is_none()),
        "no truck should be in the scene at {:?} s",
        view.times_s
    );
    let found = find(&template_model(&sim), &view);
    println!(
        "{MAST} frames at {:?} s, {} points within {CROP_M} m: fitness {:.3} without a truck",
        view.times_s,
        view.site_xyz.len(),
        found.fitness
    );
    assert!(
        found.fitness < DETECTED,
        "fitness {:.3} without a truck ({found:?})",
        found.fitness
    );
}
