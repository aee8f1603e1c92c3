#![allow(clippy::unwrap_used, clippy::expect_used)]

use super::*;
use crate::registration::result::RegistrationError;
use crate::registration::test_support::{
    difference_deg_m, moved_noisy, read_ply_xyz, read_transform, real, terrain_scene,
};
use nalgebra::{Translation3, UnitQuaternion};

/// A known transform of the size fine registration meets (a couple of degrees, decimetres).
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

/// small_gicp 1.0.1's GICP on the real pair (`small_gicp.align(target, source,
/// downsampling_resolution=0.25, num_threads=1)`, measured here; rows of T_target_source).
fn small_gicp_result() -> Iso3 {
    let m = nalgebra::Matrix3::new(
        9.99890719e-01,
        1.47479984e-02,
        -1.02262827e-03,
        -1.47551082e-02,
        9.99864244e-01,
        -7.33349555e-03,
        9.14335063e-04,
        7.34778313e-03,
        9.99972587e-01,
    );
    let rotation = nalgebra::Rotation3::from_matrix(&m);
    Iso3::from_parts(
        Translation3::new(4.92976274e-01, 1.26862432e-01, -2.61592181e-02),
        rotation.into(),
    )
}

#[test]
fn real_pair_lands_on_the_ground_truth_and_on_small_gicp() {
    let source = read_ply_xyz(&real("small_gicp_source.ply"));
    let target = read_ply_xyz(&real("small_gicp_target.ply"));
    let truth = read_transform(&real("small_gicp_T_target_source.txt"));
    let result = align(&source, &target, Iso3::identity(), &IcpConfig::gicp()).unwrap();
    let (rot_deg, trans_m) = difference_deg_m(&truth, &result.target_from_source);
    let (vs_sg_deg, vs_sg_m) = difference_deg_m(&small_gicp_result(), &result.target_from_source);
    println!(
        "real pair GICP: {rot_deg:.3}° / {:.1} mm from the ground-truth file, {vs_sg_deg:.4}° / {:.2} mm \
         from small_gicp; {} iterations, fitness {:.3}, rmse {:.3} m",
        trans_m * 1e3, vs_sg_m * 1e3, result.iterations, result.fitness, result.rmse_m
    );
    assert!(result.converged);
    // The ground-truth file is coarse: small_gicp's own tests allow 2.5° / 0.2 m.
    assert!(rot_deg < 2.5 && trans_m < 0.2, "{rot_deg}° {trans_m} m");
    // Same cost, same downsampling, same covariances: agree with small_gicp within 0.1° / 1 cm.
    assert!(
        vs_sg_deg < 0.1 && vs_sg_m < 0.01,
        "{vs_sg_deg}° {vs_sg_m} m"
    );
    assert!(result.fitness > 0.8, "{}", result.fitness);
    // The inverse problem lands on the inverse truth (small_gicp's forward/inverse test).
    let back = align(&target, &source, Iso3::identity(), &IcpConfig::gicp()).unwrap();
    let (rot_deg, trans_m) = difference_deg_m(&truth.inverse(), &back.target_from_source);
    println!(
        "real pair GICP, inverse: {rot_deg:.3}° / {:.1} mm from the inverse truth",
        trans_m * 1e3
    );
    assert!(
        back.converged && rot_deg < 2.5 && trans_m < 0.2,
        "inverse: {rot_deg}° {trans_m} m"
    );
}

#[test]
fn exact_truth_pair_with_noise_and_partial_overlap_within_a_hundredth_degree_and_2mm() {
    let scan = read_ply_xyz(&real("small_gicp_source.ply"));
    let truth = known_target_from_source();
    // Source: the part of the scan left of x = 5 m; target: the part right of x = −5 m, moved by the
    // truth, 5 mm noise per axis on both. Two thirds of the source overlaps the target. small_gicp's GICP
    // on the same construction (numpy noise, three draws): 0.003–0.012° / 0.9–1.3 mm.
    let source = moved_noisy(&scan, &Iso3::identity(), 0.005, 1, |p| p[0] < 5.0);
    let target = moved_noisy(&scan, &truth, 0.005, 2, |p| p[0] > -5.0);
    let result = align(&source, &target, Iso3::identity(), &IcpConfig::gicp()).unwrap();
    let (rot_deg, trans_m) = difference_deg_m(&truth, &result.target_from_source);
    println!(
        "exact-truth pair GICP: {rot_deg:.4}° / {:.2} mm, {} iterations, fitness {:.3}",
        trans_m * 1e3,
        result.iterations,
        result.fitness
    );
    assert!(result.converged);
    assert!(rot_deg < 0.01 && trans_m < 0.002, "{rot_deg}° {trans_m} m");
}

#[test]
fn terrain_with_a_few_objects_does_not_slide() {
    // Two independent samplings of sloped, rough ground with three boxes; the source is seen from a
    // sensor 2° of yaw and 0.4 m away. Nearest-point ICP tends to stop early here, sliding along the
    // ground; GICP's plane covariances weigh the boxes' sides as much as any ground point.
    let truth = known_target_from_source();
    let target = terrain_scene(60_000, true, 11);
    let source = crate::transform_cloud(&truth.inverse(), &terrain_scene(60_000, true, 12));
    let result = align(&source, &target, Iso3::identity(), &IcpConfig::gicp()).unwrap();
    let (rot_deg, trans_m) = difference_deg_m(&truth, &result.target_from_source);
    println!(
        "terrain GICP: {rot_deg:.4}° / {:.2} mm, {} iterations, {} degenerate dofs",
        trans_m * 1e3,
        result.iterations,
        result.degenerate_dofs
    );
    assert!(result.converged);
    assert_eq!(result.degenerate_dofs, 0);
    assert!(rot_deg < 0.02 && trans_m < 0.005, "{rot_deg}° {trans_m} m");
}

#[test]
fn stopping_at_max_iterations_is_an_unconverged_result_not_an_error() {
    let truth = known_target_from_source();
    let target = terrain_scene(20_000, true, 21);
    let source = crate::transform_cloud(&truth.inverse(), &terrain_scene(20_000, true, 22));
    let mut config = IcpConfig::gicp();
    config.convergence.max_iterations = 1;
    let result = align(&source, &target, Iso3::identity(), &config).unwrap();
    assert!(!result.converged);
    assert_eq!(result.iterations, 1);
    // Source far outside the correspondence distance: nothing to match, still a result.
    let far = crate::transform_cloud(&Iso3::translation(100.0, 0.0, 0.0), &source);
    let result = align(&far, &target, Iso3::identity(), &IcpConfig::gicp()).unwrap();
    assert!(!result.converged);
    assert_eq!(result.fitness, 0.0);
    assert!(result.rmse_m.is_nan());
    assert_eq!(result.target_from_source, Iso3::identity());
}

#[test]
fn empty_nan_and_non_finite_inputs_are_typed_errors() {
    let target = terrain_scene(5_000, false, 31);
    let config = IcpConfig::gicp();
    let empty = PointCloud::default();
    assert_eq!(
        align(&empty, &target, Iso3::identity(), &config).unwrap_err(),
        RegistrationError::EmptyCloud { which: "source" }
    );
    let nan = PointCloud::from_xyz(vec![[f32::NAN, 0.0, 1.0]; 100]);
    assert_eq!(
        align(&target, &nan, Iso3::identity(), &config).unwrap_err(),
        RegistrationError::EmptyCloud { which: "target" }
    );
    let few = PointCloud::from_xyz(vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
    assert!(matches!(
        align(&few, &target, Iso3::identity(), &config).unwrap_err(),
        RegistrationError::TooFewPoints {
            which: "source",
            points: 2,
            ..
        }
    ));
    let bad_initial = Iso3::translation(f64::NAN, 0.0, 0.0);
    assert_eq!(
        align(&target, &target, bad_initial, &config).unwrap_err(),
        RegistrationError::NonFiniteInitial
    );
    let bad_config = IcpConfig {
        max_correspondence_m: -1.0,
        ..config
    };
    assert!(matches!(
        align(&target, &target, Iso3::identity(), &bad_config).unwrap_err(),
        RegistrationError::InvalidConfig(_)
    ));
}

#[test]
fn threads_give_the_same_transform() {
    let truth = known_target_from_source();
    let target = terrain_scene(20_000, true, 41);
    let source = crate::transform_cloud(&truth.inverse(), &terrain_scene(20_000, true, 42));
    let one = align(&source, &target, Iso3::identity(), &IcpConfig::gicp()).unwrap();
    let config = IcpConfig {
        threads: 3,
        ..IcpConfig::gicp()
    };
    let three = align(&source, &target, Iso3::identity(), &config).unwrap();
    let (rot_deg, trans_m) = difference_deg_m(&one.target_from_source, &three.target_from_source);
    // Only the summation order differs.
    assert!(rot_deg < 1e-6 && trans_m < 1e-8, "{rot_deg}° {trans_m} m");
    assert_eq!(one.iterations, three.iterations);
}

#[test]
fn the_source_frame_normal_equations_equal_segal_eq_2_written_out() {
    // One correspondence, H and g from J = [R [a]×, −R] and M = (C_B + R C_A Rᵀ)⁻¹ directly.
    let cloud = |seed| {
        crate::registration::covariance::prepare_cloud(
            crate::voxel::voxel_centroids(&terrain_scene(3_000, true, seed).xyz, 0.25),
            10,
            1,
            "test",
        )
        .unwrap()
    };
    let (source, target) = (cloud(61), cloud(62));
    let target_from_source = known_target_from_source();
    let rotation = target_from_source
        .rotation
        .to_rotation_matrix()
        .into_inner();
    let term = Correspondence {
        source: &source,
        target: &target,
        target_from_source: &target_from_source,
        rotation: &rotation,
    };
    let config = IcpConfig::gicp();
    for i in [0, 17, 400] {
        let mut fast = LinearSystem::zero();
        term.accumulate(i, 1e6, &config, &mut fast);
        let a = Point3::from(source.points_m[i]);
        let moved = target_from_source * a;
        let (j, _) = target.tree.nearest(&[moved.x, moved.y, moved.z]);
        let m = (target.covariances[j] + rotation * source.covariances[i] * rotation.transpose())
            .try_inverse()
            .unwrap();
        let d = Point3::from(target.points_m[j]) - moved;
        let mut jac = nalgebra::Matrix3x6::zeros();
        jac.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(rotation * a.coords.cross_matrix()));
        jac.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-rotation));
        let h = jac.transpose() * m * jac;
        let g = jac.transpose() * m * d;
        assert!((fast.h - h).norm() < 1e-9 * h.norm(), "{} vs {}", fast.h, h);
        assert!((fast.g - g).norm() < 1e-9 * g.norm().max(1e-12));
        assert!((fast.cost - d.dot(&(m * d))).abs() < 1e-9 * fast.cost.max(1e-12));
    }
}
