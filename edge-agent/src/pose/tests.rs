//! The estimator's modes and typed outcomes on hand-made inputs (the simulator-based accuracy tests are in
//! `tests/pose.rs` and `tests/deskew.rs`).

use super::*;

fn pose(x_m: f64) -> Iso3 {
    Iso3::translation(x_m, 0.0, 0.0)
}

#[test]
fn without_data_the_ekf_says_it_is_not_initialised_then_falls_back_to_source_poses() {
    let mut est = PoseEstimator::new(PoseConfig::default()).expect("valid");
    assert!(matches!(
        est.site_from_machine_at(0),
        Err(PoseError::NotInitialised { .. })
    ));
    est.ingest_source_pose(0, pose(0.0));
    est.ingest_source_pose(100, pose(1.0));
    let mid = est.site_from_machine_at(50).expect("source fallback");
    assert!((mid.translation.x - 0.5).abs() < 1e-12);
}

#[test]
fn source_mode_interpolates_and_refuses_beyond_its_reach() {
    let config = PoseConfig {
        mode: PoseMode::Source,
        max_extrapolation_s: 0.1,
        ..PoseConfig::default()
    };
    let mut est = PoseEstimator::new(config).expect("valid");
    est.ingest_source_pose(1_000_000_000, pose(0.0));
    est.ingest_source_pose(1_100_000_000, pose(0.2));
    let ahead = est
        .site_from_machine_at(1_150_000_000)
        .expect("within 0.1 s");
    assert!((ahead.translation.x - 0.3).abs() < 1e-9);
    assert!(matches!(
        est.site_from_machine_at(1_300_000_000),
        Err(PoseError::Track(TrackError::AfterEnd { .. }))
    ));
    // An older pose than the newest is dropped and counted.
    est.ingest_source_pose(1_050_000_000, pose(9.0));
    assert_eq!(est.metrics().dropped_inputs, 1);
}

#[test]
fn truth_mode_leaves_frames_as_they_are() {
    let config = PoseConfig {
        mode: PoseMode::Truth,
        ..PoseConfig::default()
    };
    let mut est = PoseEstimator::new(config).expect("valid");
    est.ingest_source_pose(0, pose(0.0));
    let cloud = PointCloud::from_xyz(vec![[1.0, 2.0, 3.0]]);
    let out = est
        .deskew_frame(&cloud, &[0.05], 0, &Iso3::identity())
        .expect("no de-skew");
    assert_eq!(out, cloud);
}

#[test]
fn non_finite_inputs_are_dropped_and_counted() {
    let mut est = PoseEstimator::new(PoseConfig::default()).expect("valid");
    est.ingest_imu(0, [f64::NAN, 0.0, 0.0], [0.0, 0.0, 9.8]);
    est.ingest_heading(0, 0.0, -1.0);
    est.ingest_gnss(0, &sitetwin_sim::DEFAULT_SITE_ORIGIN, [0.0, 0.03]);
    assert_eq!(est.metrics().dropped_inputs, 3);
    assert!(est.state().is_none());
}
