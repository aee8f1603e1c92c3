//! De-skew on a synthetic sweep: a sensor turning at 0.5 rad/s and moving at 2 m/s over a 100 ms frame.

use super::*;
use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};

const STAMP_NS: i64 = 1_000_000_000;

fn site_from_sensor(t_ns: i64) -> Iso3 {
    let t = (t_ns - STAMP_NS) as f64 * 1e-9;
    Iso3::from_parts(
        Translation3::new(5.0 + 2.0 * t, -3.0, 2.5 + 0.1 * t),
        UnitQuaternion::from_euler_angles(0.02, -0.25, 0.7 + 0.5 * t),
    )
}

/// World points on a ring 5–60 m away, captured over 100 ms: each expressed in the sensor frame of its time.
fn skewed_frame(n: usize) -> (PointCloud, Vec<f32>, Vec<Point3<f64>>) {
    let (mut xyz, mut dts, mut world) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        let dt = 0.1 * i as f64 / n as f64;
        let a = i as f64 * 0.37;
        let r = 5.0 + 55.0 * ((i * 7919) % n) as f64 / n as f64;
        let w = Point3::new(5.0 + r * a.cos(), -3.0 + r * a.sin(), 0.5 * a.sin());
        let t_ns = STAMP_NS + (dt * 1e9).round() as i64;
        let p = site_from_sensor(t_ns).inverse() * w;
        xyz.push([p.x as f32, p.y as f32, p.z as f32]);
        dts.push(dt as f32);
        world.push(w);
    }
    (PointCloud::from_xyz(xyz), dts, world)
}

fn worst_error(cloud: &PointCloud, truth: &[Point3<f64>]) -> f64 {
    cloud
        .xyz
        .iter()
        .zip(truth)
        .map(|(p, w)| {
            (Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) - w.coords).norm()
        })
        .fold(0.0, f64::max)
}

#[test]
fn knots_at_5_ms_put_every_point_back_within_a_millimetre() {
    let (cloud, dts, world) = skewed_frame(20_000);
    let exact = deskew_exact(&cloud, &dts, STAMP_NS, |t| Ok(site_from_sensor(t))).expect("poses");
    // f32 coordinates of ≤ 60 m carry ≈ 4 µm; the time offsets in f32 seconds ≈ 4 ns (8 nm at 2 m/s).
    assert!(
        worst_error(&exact, &world) < 1e-4,
        "exact {}",
        worst_error(&exact, &world)
    );
    let fast = deskew_to_site(
        &cloud,
        &dts,
        STAMP_NS,
        |t| Ok(site_from_sensor(t)),
        5_000_000,
    )
    .expect("poses");
    // Sagitta bound r θ²/8 at 60 m, θ = 2.5 mrad: 47 µm, plus f32 rounding.
    assert!(
        worst_error(&fast, &world) < 1e-4,
        "knots {}",
        worst_error(&fast, &world)
    );
    // Without de-skew (all points at the stamp's pose) a 100 ms sweep smears by metres at 60 m.
    let skewed = crate::transform_cloud(&site_from_sensor(STAMP_NS), &cloud);
    assert!(
        worst_error(&skewed, &world) > 1.0,
        "smear {}",
        worst_error(&skewed, &world)
    );
}

#[test]
fn to_reference_is_to_site_seen_from_the_reference_pose() {
    let (cloud, dts, world) = skewed_frame(2_000);
    let reference = deskew_to_reference(
        &cloud,
        &dts,
        STAMP_NS,
        STAMP_NS,
        |t| Ok(site_from_sensor(t)),
        5_000_000,
    )
    .expect("poses");
    let in_site = crate::transform_cloud(&site_from_sensor(STAMP_NS), &reference);
    assert!(worst_error(&in_site, &world) < 1e-4);
}

#[test]
fn bad_inputs_are_typed_errors() {
    let cloud = PointCloud::from_xyz(vec![[1.0, 0.0, 0.0]; 3]);
    let pose = |t: i64| Ok(site_from_sensor(t));
    assert_eq!(
        deskew_to_site(&cloud, &[0.0; 2], STAMP_NS, pose, 5_000_000),
        Err(DeskewError::LengthMismatch {
            points: 3,
            times: 2
        })
    );
    assert_eq!(
        deskew_to_site(&cloud, &[0.0, f32::NAN, 0.0], STAMP_NS, pose, 5_000_000),
        Err(DeskewError::BadTime { index: 1 })
    );
    let mut track = PoseTrack::new(4);
    track
        .push(STAMP_NS, site_from_sensor(STAMP_NS))
        .expect("in order");
    track
        .push(
            STAMP_NS + 50_000_000,
            site_from_sensor(STAMP_NS + 50_000_000),
        )
        .expect("in order");
    let out = deskew_to_site(
        &cloud,
        &[0.0, 0.02, 0.09],
        STAMP_NS,
        |t| track.pose_at(t),
        5_000_000,
    );
    assert!(
        matches!(
            out,
            Err(DeskewError::NoPose {
                reason: TrackError::AfterEnd { .. },
                ..
            })
        ),
        "{out:?}"
    );
}
