#![allow(clippy::unwrap_used, clippy::expect_used)]

use super::*;
use crate::registration::test_support::{difference_deg_m, terrain_scene};
use nalgebra::{Translation3, UnitQuaternion};

/// A sensor 5 m above the middle of the terrain scene, turned and tilted.
fn true_site_from_sensor() -> Iso3 {
    Iso3::from_parts(
        Translation3::new(1.0, -2.0, 5.0),
        UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7),
    )
}

/// The nominal pose: 3 cm and 0.5° off the truth (in the sensor frame).
fn nominal(truth: &Iso3) -> Iso3 {
    let error = Iso3::from_parts(
        Translation3::new(0.02, -0.02, 0.01),
        UnitQuaternion::from_euler_angles(
            0.3_f64.to_radians(),
            -0.2_f64.to_radians(),
            0.35_f64.to_radians(),
        ),
    );
    truth * error
}

/// The source: an independent sampling of the scene, in the sensor frame.
fn sensor_points(truth: &Iso3) -> PointCloud {
    crate::transform_cloud(&truth.inverse(), &terrain_scene(60_000, true, 12))
}

/// Sloped rough ground with three boxes, seen by a sensor whose nominal pose is 3 cm / 0.5° off: the
/// refinement recovers the true pose within 2 mm / 0.02°, and its correction maps the nominal onto it.
#[test]
fn a_3_cm_half_degree_error_on_terrain_with_boxes_is_recovered_within_2_mm_and_a_fiftieth_degree() {
    let truth = true_site_from_sensor();
    let initial = nominal(&truth);
    let (err_deg, err_m) = difference_deg_m(&truth, &initial);
    assert!(err_m > 0.029 && err_deg > 0.45, "{err_deg}° {err_m} m");
    let reference = terrain_scene(60_000, true, 11);
    let out = refine_pose(
        &sensor_points(&truth),
        &initial,
        &reference,
        &IcpConfig::gicp(),
        &RefineGate::default(),
    );
    let refined = out.accepted().unwrap_or_else(|| panic!("{out:?}"));
    let (rot_deg, trans_m) = difference_deg_m(&truth, &refined.site_from_sensor);
    let reg = out.registration.unwrap();
    println!(
        "refine on terrain: {rot_deg:.4}° / {:.2} mm from truth (from {err_deg:.2}° / {:.1} mm), fitness \
         {:.3}, rmse {:.4} m, {} inliers",
        trans_m * 1e3,
        err_m * 1e3,
        reg.fitness,
        reg.rmse_m,
        out.inliers
    );
    assert!(rot_deg < 0.02 && trans_m < 0.002, "{rot_deg}° {trans_m} m");
    let applied = refined.correction * initial;
    let (d_deg, d_m) = difference_deg_m(&applied, &refined.site_from_sensor);
    assert!(d_deg < 1e-9 && d_m < 1e-9);
}

/// A reference covering only a corner of what the sensor sees is refused for its small overlap.
#[test]
fn a_reference_that_barely_overlaps_is_refused() {
    let truth = true_site_from_sensor();
    let full = terrain_scene(60_000, true, 11);
    let corner: Vec<[f32; 3]> = full
        .xyz
        .iter()
        .copied()
        .filter(|p| p[0] > 18.0 && p[1] > 18.0)
        .collect();
    let out = refine_pose(
        &sensor_points(&truth),
        &nominal(&truth),
        &PointCloud::from_xyz(corner),
        &IcpConfig::gicp(),
        &RefineGate::default(),
    );
    let refusals = out.result.expect_err("refused");
    assert!(
        refusals
            .iter()
            .any(|r| matches!(r, Refusal::SmallOverlap { .. })),
        "{refusals:?}"
    );
    assert!(refusals
        .iter()
        .any(|r| matches!(r, Refusal::LowFitness { .. })));
}

/// A correction larger than the gate allows is refused, with its size.
#[test]
fn a_correction_beyond_the_bound_is_refused_with_its_size() {
    let truth = true_site_from_sensor();
    let gate = RefineGate {
        max_translation_m: 0.01,
        ..RefineGate::default()
    };
    let out = refine_pose(
        &sensor_points(&truth),
        &nominal(&truth),
        &terrain_scene(60_000, true, 11),
        &IcpConfig::gicp(),
        &gate,
    );
    let refusals = out.result.expect_err("refused");
    let Some(Refusal::TooLarge {
        translation_m,
        rotation_deg,
    }) = refusals.first()
    else {
        panic!("{refusals:?}");
    };
    assert!(
        *translation_m > 0.025 && *rotation_deg > 0.45,
        "{refusals:?}"
    );
}

/// An empty reference is a refusal, not a panic.
#[test]
fn an_empty_reference_is_a_refusal() {
    let truth = true_site_from_sensor();
    let out = refine_pose(
        &sensor_points(&truth),
        &truth,
        &PointCloud::from_xyz(Vec::new()),
        &IcpConfig::gicp(),
        &RefineGate::default(),
    );
    assert!(out.registration.is_none());
    let refusals = out.result.expect_err("refused");
    assert!(matches!(refusals.as_slice(), [Refusal::Registration(_)]));
}
