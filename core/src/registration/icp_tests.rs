#![allow(clippy::unwrap_used, clippy::expect_used)]

use super::*;
use crate::registration::test_support::{
    difference_deg_m, moved_noisy, read_ply_xyz, read_transform, real, terrain_scene,
};
use nalgebra::{Translation3, UnitQuaternion};

fn known_target_from_source() -> Iso3 {
    Iso3::from_parts(
        Translation3::new(0.3, -0.2, 0.05),
        UnitQuaternion::from_euler_angles(
            0.5_f64.to_radians(),
            -0.3_f64.to_radians(),
            2.0_f64.to_radians(),
        ),
    )
}

#[test]
fn real_pair_lands_on_the_ground_truth() {
    let source = read_ply_xyz(&real("small_gicp_source.ply"));
    let target = read_ply_xyz(&real("small_gicp_target.ply"));
    let truth = read_transform(&real("small_gicp_T_target_source.txt"));
    let result = align(&source, &target, Iso3::identity(), &IcpConfig::default()).unwrap();
    let (rot_deg, trans_m) = difference_deg_m(&truth, &result.target_from_source);
    println!(
        "real pair point-to-plane: {rot_deg:.3}° / {:.1} mm from the ground-truth file, {} iterations, \
         fitness {:.3}",
        trans_m * 1e3, result.iterations, result.fitness
    );
    assert!(result.converged);
    assert!(rot_deg < 2.5 && trans_m < 0.2, "{rot_deg}° {trans_m} m");
}

#[test]
fn exact_truth_pair_with_noise_and_partial_overlap() {
    let scan = read_ply_xyz(&real("small_gicp_source.ply"));
    let truth = known_target_from_source();
    // As the GICP test: two thirds overlap, 5 mm noise. Point-to-plane uses only the target's normals,
    // so it is looser than GICP here: 0.02° / 2 mm.
    let source = moved_noisy(&scan, &Iso3::identity(), 0.005, 1, |p| p[0] < 5.0);
    let target = moved_noisy(&scan, &truth, 0.005, 2, |p| p[0] > -5.0);
    let result = align(&source, &target, Iso3::identity(), &IcpConfig::default()).unwrap();
    let (rot_deg, trans_m) = difference_deg_m(&truth, &result.target_from_source);
    println!(
        "exact-truth pair point-to-plane: {rot_deg:.4}° / {:.2} mm, {} iterations",
        trans_m * 1e3,
        result.iterations
    );
    assert!(result.converged);
    assert!(rot_deg < 0.02 && trans_m < 0.002, "{rot_deg}° {trans_m} m");
}

#[test]
fn terrain_with_a_few_objects_does_not_slide() {
    let truth = known_target_from_source();
    let target = terrain_scene(60_000, true, 11);
    let source = crate::transform_cloud(&truth.inverse(), &terrain_scene(60_000, true, 12));
    let result = align(&source, &target, Iso3::identity(), &IcpConfig::default()).unwrap();
    let (rot_deg, trans_m) = difference_deg_m(&truth, &result.target_from_source);
    println!(
        "terrain point-to-plane: {rot_deg:.4}° / {:.2} mm, {} iterations, {} degenerate dofs",
        trans_m * 1e3,
        result.iterations,
        result.degenerate_dofs
    );
    assert!(result.converged);
    assert!(rot_deg < 0.02 && trans_m < 0.005, "{rot_deg}° {trans_m} m");
}

#[test]
fn a_bare_plane_reports_three_free_directions_and_keeps_the_initial_guess_along_them() {
    // A flat plane tells nothing about x, y and yaw. The source is offset along all six directions;
    // ICP must fix z, roll and pitch and leave the unobservable ones where the initial guess put them
    // instead of letting noise slide them.
    let plane = |seed| {
        let mut cloud = terrain_scene(40_000, false, seed);
        cloud.xyz.iter_mut().for_each(|p| p[2] = 0.0);
        cloud
    };
    let truth = Iso3::from_parts(
        Translation3::new(0.3, -0.2, 0.1),
        UnitQuaternion::from_euler_angles(0.01, -0.01, 0.02),
    );
    let target = plane(51);
    let source = crate::transform_cloud(&truth.inverse(), &plane(52));
    let result = align(&source, &target, Iso3::identity(), &IcpConfig::default()).unwrap();
    assert_eq!(result.degenerate_dofs, 3);
    assert!(result.converged);
    // Every source point lands on z = 0 …
    let worst_m = source
        .xyz
        .iter()
        .map(|p| {
            (result.target_from_source * nalgebra::Point3::from(p.map(f64::from)))
                .z
                .abs()
        })
        .fold(0.0, f64::max);
    assert!(worst_m < 1e-6, "{worst_m} m off the plane");
    // … and the in-plane pose did not move from the initial guess (identity), where the truth is
    // 0.3 m, −0.2 m and 0.02 rad away: only the second-order coupling of the tilt correction (updates
    // are in the body frame, tilted 0.01 rad) moves it, by ≈ 0.1 m × 0.01 rad / 2 = 0.5 mm.
    let (_, _, yaw) = result.target_from_source.rotation.euler_angles();
    let t = result.target_from_source.translation.vector;
    println!(
        "bare plane: yaw {yaw:.2e} rad, x {:.2e} m, y {:.2e} m",
        t.x, t.y
    );
    assert!(
        yaw.abs() < 1e-4 && t.x.abs() < 1e-3 && t.y.abs() < 1e-3,
        "yaw {yaw} t {t:?}"
    );
}
