//! Template registration (\[OPERA\] §2.3.3) against the simulator's truth: the empty-truck template the
//! recorder writes (`designs/truck_template.ply`, from [`truck_template_points`]) found in what the HAP stand
//! masts of the `loading` scenario (seed 42) see, compared with the truck's true pose. The first truck stops
//! off the stand's nominal pose (the scenario's drivers stop within ±0.5 m and ±10°).
//!
//! The masts' frames are accumulated in the site frame through their true poses (not the nominal
//! extrinsic, which is off by 3 cm and 0.5°) and cropped as the loading analysis crops: within 8 m of the
//! stand and above the ground (the lowest 2 % of the crop, plus 25 cm). Three masts stand around the truck,
//! so the union is seen from all around like the template, and its normals are turned away from a point
//! 2 m under the stand, as the template's are from its base.
//!
//! From one 9 m mast alone (`mast_stand3`, looking down at 40°) the match converged to a wrong pose (8 m
//! off, fitness 0.28): from above, a truck is mostly flat faces, which describe nothing.

use nalgebra::Point3;
use sitetwin_core::registration::template::{
    NormalOrientation, TemplateConfig, TemplateMatch, TemplateModel,
};
use sitetwin_core::Iso3;
use sitetwin_sim::site::{truck_template_points, SiteSim};

/// Rays per viewpoint of the template, as the recorder writes it (`sitetwin record`'s designs).
const TEMPLATE_RAYS_PER_VIEW: usize = 2500;
/// The HAP masts around the stand (mast_stand1 is a sparse Mid-360).
const MASTS: [&str; 3] = ["mast_stand2", "mast_stand3", "mast_stand4"];
/// The stand of the `loading` scenario, site frame, m.
const STAND_M: [f64; 2] = [1.0, 7.5];
/// The crop around the stand, m (the loading analysis knows its stand).
const CROP_M: f64 = 8.0;
/// Points this far above the crop's ground are kept, m.
const ABOVE_GROUND_M: f64 = 0.25;
/// The first truck arrives at the stand at 25 s; each mast scans every 2 s.
const ARRIVAL_S: f64 = 25.0;

/// The fitness from which the truck counts as found (as in core's synthetic test).
const DETECTED: f64 = 0.35;

/// The masts' frames in the site frame, cropped around the stand.
struct StandView {
    /// Accumulated points, site frame.
    site_xyz: Vec<[f32; 3]>,
    /// Capture times of the frames, s.
    times_s: Vec<f64>,
}

/// `MASTS`' frames of `loading` (seed 42) captured in `[from_s, until_s)`, and the simulation at
/// `until_s`'s last frame.
fn stand_view(from_s: f64, until_s: f64) -> (StandView, SiteSim) {
    let mut sim = SiteSim::named("loading", 42, Some(until_s))
        .expect("the loading preset exists")
        .only(&MASTS)
        .expect("the loading preset has these masts");
    let mut near = Vec::new();
    let mut times_s = Vec::new();
    while let Some(frame) = sim.next_frame() {
        let t_s = sim.world().t_s();
        if t_s < from_s {
            continue;
        }
        // The true extrinsic, so the truth and the cloud agree.
        let site_from_sensor = frame.site_from_machine * frame.machine_from_sensor;
        times_s.push(t_s);
        near.extend(
            frame
                .cloud
                .xyz
                .iter()
                .map(|p| site_from_sensor * Point3::from(p.map(f64::from)))
                .filter(|p| (p.x - STAND_M[0]).hypot(p.y - STAND_M[1]) <= CROP_M),
        );
    }
    let mut z: Vec<f64> = near.iter().map(|p| p.z).collect();
    z.sort_by(f64::total_cmp);
    let ground = z.get(z.len() / 50).copied().unwrap_or(0.0);
    let site_xyz = near
        .iter()
        .filter(|p| p.z > ground + ABOVE_GROUND_M)
        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    (StandView { site_xyz, times_s }, sim)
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
    let under_stand = Point3::new(STAND_M[0], STAND_M[1], -2.0);
    model
        .find(&view.site_xyz, NormalOrientation::AwayFrom(under_stand))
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
    // Frames at 26, 28 and 30 s of three masts: truck1 stands, still empty (the first bucket comes later),
    // stopped off the nominal stand. Measured: 1.4 cm, 0.28°, fitness 0.80.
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
        "{MASTS:?} frames at {:?} s, {} points within {CROP_M} m above the ground: off by {:.1} cm, {dr:.2}°, \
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
    // it is not in the scene at all. Measured: fitness 0.13 (what is left of the relief above the
    // crop's lowest ground, the excavator and a mast pole).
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
        "{MASTS:?} frames at {:?} s, {} points within {CROP_M} m above the ground: fitness {:.3} without a truck",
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
