use super::*;
use nalgebra::Rotation3;

fn transform() -> Iso3 {
    Iso3::from_parts(
        Translation3::new(512.3, -1_204.7, 31.9),
        UnitQuaternion::from_euler_angles(0.021, -0.013, 2.7),
    )
}

fn apply(t: &Iso3, points: &[Point3<f64>]) -> Vec<Point3<f64>> {
    points.iter().map(|p| t * p).collect()
}

fn angle_deg(a: &Iso3, b: &Iso3) -> f64 {
    a.rotation.angle_to(&b.rotation).to_degrees()
}

fn spread() -> Vec<Point3<f64>> {
    vec![
        Point3::new(5.0, -6.0, 1.6),
        Point3::new(13.0, 5.0, 1.9),
        Point3::new(-5.0, 11.0, 1.2),
        Point3::new(7.0, 12.0, 3.1),
    ]
}

#[test]
fn recovers_an_exact_transform_far_from_the_origin() {
    let truth = transform();
    let source = spread();
    let fit = fit_rigid(&source, &apply(&truth, &source)).expect("fit");
    assert!((fit.target_from_source.translation.vector - truth.translation.vector).norm() < 1e-9);
    assert!(angle_deg(&fit.target_from_source, &truth) < 1e-9);
    assert!(fit.rms_m < 1e-9);
    assert!(fit.degeneracies.is_empty(), "{:?}", fit.degeneracies);
}

/// Three points give a rank-2 cross-covariance, the case nalgebra's SVD can get wrong (#1172): the
/// fit must still be exact, and say it has no redundancy.
#[test]
fn three_pairs_rank_deficient_cross_covariance_is_exact() {
    let truth = transform();
    let source = spread()[..3].to_vec();
    let target = apply(&truth, &source);
    let p_mean = centroid(&source);
    let q_mean = centroid(&target);
    let h: Matrix3<f64> = source
        .iter()
        .zip(&target)
        .map(|(p, q)| (p - p_mean) * (q - q_mean).transpose())
        .sum();
    let (sigma2, _) = symmetric_eigen3(&(h.transpose() * h));
    assert!(
        sigma2[2].abs() < 1e-9 * sigma2[0],
        "H must be rank 2: {sigma2}"
    );
    let fit = fit_rigid(&source, &target).expect("fit");
    assert!((fit.target_from_source.translation.vector - truth.translation.vector).norm() < 1e-9);
    assert!(angle_deg(&fit.target_from_source, &truth) < 1e-9);
    assert!(fit.degeneracies.contains(&Degeneracy::ThreePairs));
    assert!(fit
        .degeneracies
        .iter()
        .any(|d| matches!(d, Degeneracy::Coplanar { .. })));
}

/// Mirror-image targets: the unguarded Kabsch answer `V Uᵀ` of a plain SVD is a reflection; the fit
/// must stay a proper rotation.
#[test]
fn reflection_guard_returns_a_rotation_for_mirrored_targets() {
    let source = spread();
    let mirror =
        Rotation3::from_matrix_unchecked(Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0)));
    let target: Vec<Point3<f64>> = source.iter().map(|p| mirror * p).collect();
    let fit = fit_rigid(&source, &target).expect("fit");
    let r = fit.target_from_source.rotation.to_rotation_matrix();
    assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
    assert!(
        fit.rms_m > 0.1,
        "a mirror cannot be fitted by a rotation: rms {}",
        fit.rms_m
    );
}

#[test]
fn coplanar_noisy_targets_at_one_height_fit_within_the_noise() {
    let truth = transform();
    let source: Vec<Point3<f64>> = spread()
        .iter()
        .map(|p| Point3::new(p.x, p.y, 1.6))
        .collect();
    let noise = [
        Vector3::new(0.002, -0.001, 0.0015),
        Vector3::new(-0.0015, 0.002, -0.001),
        Vector3::new(0.001, 0.0015, -0.002),
        Vector3::new(-0.002, -0.0005, 0.001),
    ];
    let target: Vec<Point3<f64>> = apply(&truth, &source)
        .iter()
        .zip(noise)
        .map(|(q, n)| q + n)
        .collect();
    let fit = fit_rigid(&source, &target).expect("fit");
    assert!(
        (fit.target_from_source
            .rotation
            .to_rotation_matrix()
            .matrix()
            .determinant()
            - 1.0)
            .abs()
            < 1e-12
    );
    // Residuals are bounded by the noise; every source point lands within 5 mm of its truth.
    assert!(
        fit.residuals_m.iter().all(|r| *r < 0.005),
        "{:?}",
        fit.residuals_m
    );
    for p in &source {
        assert!((fit.target_from_source * p - truth * p).norm() < 0.005);
    }
    assert!(matches!(
        fit.degeneracies[..],
        [Degeneracy::Coplanar { .. }]
    ));
}

#[test]
fn rejects_collinear_short_mismatched_and_non_finite_input() {
    let line: Vec<Point3<f64>> = (0..4)
        .map(|i| Point3::new(f64::from(i), 2.0 * f64::from(i), 0.0))
        .collect();
    assert!(matches!(
        fit_rigid(&line, &line),
        Err(RigidError::Collinear { .. })
    ));
    let source = spread();
    assert_eq!(
        fit_rigid(&source[..2], &source[..2]),
        Err(RigidError::TooFewPairs(2))
    );
    assert!(matches!(
        fit_rigid(&source, &source[..3]),
        Err(RigidError::LengthMismatch { .. })
    ));
    let mut bad = source.clone();
    bad[1].y = f64::NAN;
    assert_eq!(fit_rigid(&source, &bad), Err(RigidError::NonFinite(1)));
    // A collinear source against a spread target is caught too.
    assert!(matches!(
        fit_rigid(&line, &source),
        Err(RigidError::Collinear { .. })
    ));
}

#[test]
fn near_collinear_configuration_is_reported() {
    let source = vec![
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(10.0, 0.0, 0.0),
        Point3::new(20.0, 0.3, 0.0),
        Point3::new(30.0, 0.0, 0.2),
    ];
    let fit = fit_rigid(&source, &apply(&transform(), &source)).expect("fit");
    assert!(fit
        .degeneracies
        .iter()
        .any(|d| matches!(d, Degeneracy::NearCollinear { .. })));
}
