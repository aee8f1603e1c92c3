use super::*;
use crate::registration::rng::SplitMix64;
use crate::registration::sphere::tests::scan_sphere;
use nalgebra::{Translation3, UnitQuaternion, Vector3};

fn targets() -> Vec<SurveyedSphere> {
    [
        ("S1", 5.0, -6.0),
        ("S2", 13.0, 5.0),
        ("S3", -5.0, 11.0),
        ("S4", 7.0, 12.0),
    ]
    .iter()
    .map(|(id, x, y)| SurveyedSphere {
        id: (*id).into(),
        site_m: [*x, *y, 1.6],
        radius_m: 0.25,
    })
    .collect()
}

/// A frame of the spheres seen from a mast at (15, −7, 6) m: site-frame returns moved into the LiDAR
/// frame of the true pose.
fn frame(
    site_from_lidar: &Iso3,
    spheres: &[SurveyedSphere],
    rng: &mut SplitMix64,
) -> Vec<[f32; 3]> {
    let sensor = Point3::from(site_from_lidar.translation.vector);
    spheres
        .iter()
        .flat_map(|s| scan_sphere(sensor, Point3::from(s.site_m), s.radius_m, 0.002, 0.01, rng))
        .map(|p| {
            let q = site_from_lidar.inverse() * p;
            [q.x as f32, q.y as f32, q.z as f32]
        })
        .collect()
}

fn truth() -> Iso3 {
    Iso3::from_parts(
        Translation3::new(15.0, -7.0, 6.0),
        UnitQuaternion::from_euler_angles(0.0, 0.38, 2.35),
    )
}

fn nominal() -> Iso3 {
    // 3 cm and 0.5° off, as the simulator's mast mounts are.
    let error = Iso3::from_parts(
        Translation3::new(0.02, -0.015, 0.015),
        UnitQuaternion::from_scaled_axis(
            Vector3::new(0.3, -0.5, 0.8).normalize() * 0.5f64.to_radians(),
        ),
    );
    truth() * error
}

/// Every point of the area the spheres span lands within 5 mm of truth, and each sphere's residual is
/// printed-size small.
#[test]
fn four_spheres_register_a_lidar_within_5_mm() {
    let mut rng = SplitMix64::new(3);
    let spheres = targets();
    let cloud = frame(&truth(), &spheres, &mut rng);
    let config = TargetConfig::default();
    let crops = crop_targets(&cloud, &nominal().inverse(), &spheres, config.crop_margin_m);
    let reg = register_spheres(&crops, &spheres, &config).expect("registration");
    assert_eq!(reg.spheres.len(), 4);
    assert!(
        reg.spheres.iter().all(|s| s.used && s.residual_m < 0.005),
        "{:?}",
        reg.spheres
    );
    let worst = spheres
        .iter()
        .map(|s| {
            let p = truth().inverse() * Point3::from(s.site_m);
            (reg.site_from_lidar * p - truth() * p).norm()
        })
        .fold(0.0, f64::max);
    assert!(worst < 0.005, "site error {worst} m");
    assert!(
        matches!(reg.degeneracies[..], [Degeneracy::Coplanar { .. }]),
        "{:?}",
        reg.degeneracies
    );
}

/// A sphere knocked 10 cm after the survey is left out; the other three still give the pose.
#[test]
fn a_moved_sphere_is_left_out() {
    let mut rng = SplitMix64::new(5);
    let surveyed = targets();
    let mut actual = targets();
    actual[1].site_m[0] += 0.10;
    let cloud = frame(&truth(), &actual, &mut rng);
    let config = TargetConfig::default();
    let crops = crop_targets(
        &cloud,
        &nominal().inverse(),
        &surveyed,
        config.crop_margin_m,
    );
    let reg = register_spheres(&crops, &surveyed, &config).expect("registration");
    let left_out: Vec<&str> = reg
        .spheres
        .iter()
        .filter(|s| !s.used)
        .map(|s| s.id.as_str())
        .collect();
    assert_eq!(left_out, ["S2"]);
    assert!(reg.rms_m < 0.005, "rms {}", reg.rms_m);
    assert!((reg.site_from_lidar.translation.vector - truth().translation.vector).norm() < 0.01);
}

#[test]
fn too_few_spheres_in_view_is_a_typed_error() {
    let mut rng = SplitMix64::new(9);
    let spheres = targets();
    let cloud = frame(&truth(), &spheres[..2], &mut rng);
    let config = TargetConfig::default();
    let crops = crop_targets(&cloud, &nominal().inverse(), &spheres, config.crop_margin_m);
    assert_eq!(
        register_spheres(&crops, &spheres, &config),
        Err(TargetError::TooFewSpheres {
            found: 2,
            targets: 4,
            needed: 3
        })
    );
}
