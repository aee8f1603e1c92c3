use super::*;
use crate::raycast::{ray_box, ray_cylinder, Ray};
use crate::registration::rng::SplitMix64;
use nalgebra::{Translation3, UnitQuaternion, Vector3};

/// A solid of the synthetic scenes.
enum Solid {
    Box {
        world_from_box: Iso3,
        half_m: Vector3<f64>,
    },
    Cylinder {
        a: Point3<f64>,
        b: Point3<f64>,
        radius_m: f64,
    },
}

/// A truck-like body in its own frame (x forward, z up from the ground), shaped like the simulator's:
/// chassis, cab, an open vessel (floor, side walls, tailgate, a taller headboard) and six wheels.
fn truck(world_from_truck: &Iso3) -> Vec<Solid> {
    let b = |c: [f64; 3], s: [f64; 3]| Solid::Box {
        world_from_box: world_from_truck * Iso3::translation(c[0], c[1], c[2]),
        half_m: Vector3::new(s[0], s[1], s[2]) * 0.5,
    };
    let mut out = vec![
        b([0.0, 0.0, 1.05], [8.6, 2.0, 0.7]),
        b([2.9, 0.0, 2.3], [1.8, 2.4, 1.8]),
        b([-1.7, 0.0, 1.46], [5.0, 2.4, 0.08]),
        b([-1.7, 1.16, 1.95], [5.0, 0.08, 0.9]),
        b([-1.7, -1.16, 1.95], [5.0, 0.08, 0.9]),
        b([-4.16, 0.0, 1.95], [0.08, 2.4, 0.9]),
        b([0.76, 0.0, 2.25], [0.08, 2.4, 1.5]),
    ];
    for x in [-3.0, -1.6, 3.0] {
        for y in [-1.05, 1.05] {
            let (c, axis) = (Point3::new(x, y, 0.6), Vector3::new(0.0, 0.25, 0.0));
            out.push(Solid::Cylinder {
                a: world_from_truck * (c - axis),
                b: world_from_truck * (c + axis),
                radius_m: 0.6,
            });
        }
    }
    out
}

/// Clutter around the stand: a container, crates, a pole and a low wall (none truck-like).
fn clutter() -> Vec<Solid> {
    let b = |x: f64, y: f64, yaw: f64, s: [f64; 3]| Solid::Box {
        world_from_box: Iso3::from_parts(
            Translation3::new(x, y, 0.5 * s[2]),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        ),
        half_m: Vector3::new(s[0], s[1], s[2]) * 0.5,
    };
    vec![
        b(34.0, -12.0, 0.3, [6.0, 2.4, 2.6]),
        b(22.0, -20.0, 1.0, [1.2, 1.0, 0.9]),
        b(23.5, -21.0, 0.2, [1.0, 1.0, 1.4]),
        b(36.0, -25.0, 2.0, [8.0, 0.3, 1.2]),
        Solid::Cylinder {
            a: Point3::new(26.0, -10.0, 0.0),
            b: Point3::new(26.0, -10.0, 5.0),
            radius_m: 0.1,
        },
    ]
}

/// Points a sensor at `eye` sees looking at `look_at` over ±0.7 rad in azimuth and elevations −0.8 to
/// 0.1 rad, with steps of 3 mrad, out to 40 m: the nearest solid, or the ground (z = 0) if `ground`, with
/// 1 cm (σ) range noise. Occlusion makes the view partial, as a real one.
fn scan(
    solids: &[Solid],
    eye: Point3<f64>,
    look_at: Point3<f64>,
    ground: bool,
    seed: u64,
) -> Vec<[f32; 3]> {
    let mut rng = SplitMix64::new(seed);
    let heading = (look_at.y - eye.y).atan2(look_at.x - eye.x);
    let mut out = Vec::new();
    for i in 0..467 {
        for j in 0..300 {
            let (az, el) = (heading - 0.7 + i as f64 * 0.003, -0.8 + j as f64 * 0.003);
            let dir = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let ray = Ray { origin: eye, dir };
            let solid = solids.iter().filter_map(|s| match s {
                Solid::Box {
                    world_from_box,
                    half_m,
                } => ray_box(&ray, world_from_box, half_m),
                Solid::Cylinder { a, b, radius_m } => ray_cylinder(&ray, a, b, *radius_m),
            });
            let floor = (ground && dir.z < 0.0).then(|| -eye.z / dir.z);
            if let Some(t) = solid
                .chain(floor)
                .filter(|t| *t <= 40.0)
                .min_by(f64::total_cmp)
            {
                // σ = 1 cm: the sum of three uniforms of ±1 cm has σ = 1 cm.
                let noise: f64 = (0..3).map(|_| rng.below(2001) as f64 * 1e-5 - 0.01).sum();
                let p = eye + dir * (t + noise);
                out.push([p.x as f32, p.y as f32, p.z as f32]);
            }
        }
    }
    out
}

/// The template: the truck at the origin seen from eight viewpoints around it at 4 m height, 10 m away
/// (as the simulator builds its template), no ground.
fn template() -> Vec<[f32; 3]> {
    let body = truck(&Iso3::identity());
    (0..8u32)
        .flat_map(|k| {
            let a = f64::from(k) * std::f64::consts::FRAC_PI_4;
            let eye = Point3::new(10.0 * a.cos(), 10.0 * a.sin(), 4.0);
            scan(&body, eye, Point3::new(0.0, 0.0, 1.5), false, u64::from(k))
        })
        .collect()
}

/// Position and rotation error of `estimate` against `truth`, m and degrees.
fn errors(estimate: &Iso3, truth: &Iso3) -> (f64, f64) {
    let d = truth.inverse() * estimate;
    (
        (estimate.translation.vector - truth.translation.vector).norm(),
        d.rotation.angle().to_degrees(),
    )
}

fn site_from_truck(x: f64, y: f64, yaw_deg: f64) -> Iso3 {
    Iso3::from_parts(
        Translation3::new(x, y, 0.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_deg.to_radians()),
    )
}

/// The mast of the synthetic stand: 6 m up, about 14 m from the stand at (28, −16).
const MAST: [f64; 3] = [20.0, -5.0, 6.0];
const STAND: [f64; 3] = [28.0, -16.0, 1.0];

/// What the mast sees of the stand, cropped to 12 m around it (the loading analysis knows its stand).
fn stand_scene(truck_pose: Option<&Iso3>) -> Vec<[f32; 3]> {
    let mut solids = clutter();
    if let Some(pose) = truck_pose {
        solids.extend(truck(pose));
    }
    let mut points = scan(&solids, Point3::from(MAST), Point3::from(STAND), true, 99);
    points.retain(|p| (f64::from(p[0]) - STAND[0]).hypot(f64::from(p[1]) - STAND[1]) <= 12.0);
    points
}

/// The fitness from which the truck counts as found: the measured cases here lie at 0.22 without a truck
/// and 0.54–0.57 with one.
const DETECTED: f64 = 0.35;

fn toward_mast() -> NormalOrientation {
    NormalOrientation::TowardViewpoint(Point3::from(MAST))
}

#[test]
fn finds_a_partly_seen_truck_among_clutter_within_5_cm_and_1_degree() {
    // Yaws all round, the truck tens of metres from the origin, seen from one side by one mast.
    // Measured: 2 mm / 0.01°, 6 mm / 0.20°, 13 mm / 0.07°; fitness 0.55, 0.54, 0.57 (the faces the mast
    // cannot see have nothing to match).
    let model =
        TemplateModel::new(&template(), &TemplateConfig::default()).expect("a big template");
    for (x, y, yaw_deg) in [
        (28.0, -16.0, 37.0),
        (27.0, -15.0, 152.0),
        (29.0, -17.0, 281.0),
    ] {
        let truth = site_from_truck(x, y, yaw_deg);
        let found = model
            .find(&stand_scene(Some(&truth)), toward_mast())
            .expect("both clouds are large enough");
        let (dt, dr) = errors(&found.target_from_template, &truth);
        assert!(
            dt <= 0.05 && dr <= 1.0,
            "yaw {yaw_deg}°: off by {dt:.3} m, {dr:.2}° ({found:?})"
        );
        assert!(
            found.fitness >= DETECTED,
            "yaw {yaw_deg}°: fitness {:.3}",
            found.fitness
        );
    }
}

#[test]
fn fitness_at_a_known_pose_tracks_whether_the_truck_is_still_there() {
    let model =
        TemplateModel::new(&template(), &TemplateConfig::default()).expect("a big template");
    let truth = site_from_truck(28.0, -16.0, 37.0);
    let here = model.fitness_at(&stand_scene(Some(&truth)), &truth);
    let gone = model.fitness_at(&stand_scene(None), &truth);
    // A metre off along the truck, the faces no longer coincide.
    let moved = model.fitness_at(
        &stand_scene(Some(&(Iso3::translation(1.0, 0.0, 0.0) * truth))),
        &truth,
    );
    assert!(here >= DETECTED, "fitness {here:.3} where the truck stands");
    assert!(gone < 0.5 * DETECTED, "fitness {gone:.3} without the truck");
    assert!(
        moved < here,
        "fitness {moved:.3} after the truck moved, {here:.3} before"
    );
}

#[test]
fn a_scene_without_the_truck_gives_a_low_fitness() {
    let found = match_template(
        &template(),
        &stand_scene(None),
        toward_mast(),
        &TemplateConfig::default(),
    )
    .expect("both clouds are large enough");
    // Measured: 0.22 (the best RANSAC finds is part of the container's side).
    assert!(
        found.fitness < DETECTED,
        "fitness {:.3} without a truck",
        found.fitness
    );
}

#[test]
fn too_small_clouds_and_bad_settings_are_typed_errors() {
    let few = vec![[0.0f32, 0.0, 0.0]; 50]; // one voxel
    let grid: Vec<[f32; 3]> = (0..400)
        .map(|i| [(i % 20) as f32 * 0.1, (i / 20) as f32 * 0.1, 0.0])
        .collect();
    let config = TemplateConfig::default();
    let up = NormalOrientation::TowardViewpoint(Point3::new(0.0, 0.0, 10.0));
    assert_eq!(
        match_template(&few, &grid, up, &config),
        Err(TemplateError::TooFewPoints {
            cloud: "template",
            points: 1,
            needed: MIN_POINTS
        })
    );
    assert!(matches!(
        match_template(&grid, &[], up, &config),
        Err(TemplateError::TooFewPoints {
            cloud: "target",
            points: 0,
            ..
        })
    ));
    let bad = TemplateConfig {
        voxel_m: 0.0,
        ..config
    };
    assert!(matches!(
        TemplateModel::new(&grid, &bad),
        Err(TemplateError::InvalidConfig {
            field: "voxel_m",
            ..
        })
    ));
    let bad = TemplateConfig {
        confidence: 1.0,
        ..config
    };
    assert!(matches!(
        TemplateModel::new(&grid, &bad),
        Err(TemplateError::InvalidConfig {
            field: "confidence",
            ..
        })
    ));
    // A flat template against a flat target: no salient point, no hypothesis, fitness 0 — not a panic.
    let found = match_template(&grid, &grid, up, &config).expect("enough points");
    assert_eq!(
        (
            found.fitness,
            found.correspondences,
            found.ransac_iterations
        ),
        (0.0, 0, 0)
    );
}

#[test]
fn edge_lengths_must_agree_within_the_similarity() {
    let a = [
        Point3::origin(),
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(0.0, 1.0, 0.0),
    ];
    let moved = a.map(|p| site_from_truck(5.0, 2.0, 70.0) * p);
    assert!(edge_lengths_agree(&a, &moved, 0.9));
    let stretched = [a[0], Point3::new(1.2, 0.0, 0.0), a[2]];
    assert!(!edge_lengths_agree(&a, &stretched, 0.9));
    assert!(edge_lengths_agree(&a, &stretched, 0.8));
}
