//! De-skew against the simulator's ground truth, on the loop (at 2 m/s the yaw rate is 0.2 rad/s, at 0.5 m/s
//! 0.05 rad/s): a 100 ms Horizon frame smears by decimetres unless each point is moved from the sensor pose at
//! its own time.
//!
//! The simulator casts a frame's rays from one pose; a moving sensor's frame is made from it here: each true
//! ground point `wᵢ` is expressed in the sensor frame at its own capture time, `p'ᵢ = site_from_sensor(tᵢ)⁻¹ wᵢ`
//! (the same surface point, seen from where the sensor was when that ray fired).

mod pose_harness;

use nalgebra::Point3;
use pose_harness::t_s;
use rand::SeedableRng;
use sitetwin_core::deskew::{deskew_exact, deskew_to_reference};
use sitetwin_core::{Iso3, PointCloud};
use sitetwin_edge_agent::{PoseConfig, PoseEstimator, PoseMode};
use sitetwin_sim::{Scenario, ScenarioConfig};

/// The truth and source-pose cases drive fast, for a large smear.
const FAST_M_S: f64 = 2.0;
/// The EKF cases drive the loop's default speed: faster, the simulator's IMU no longer integrates to its
/// own trajectory (see `the_simulated_imu_integrates_to_its_trajectory`).
const EKF_M_S: f64 = 0.5;

struct Skewed {
    cloud: PointCloud,
    time_offset_s: Vec<f32>,
    /// The points in the sensor frame at the stamp (what de-skew must give back).
    at_stamp: Vec<Point3<f64>>,
}

fn site_from_sensor(sim: &Scenario, stamp_ns: i64) -> Iso3 {
    sim.site_from_machine(t_s(stamp_ns)) * Scenario::machine_from_sensor()
}

fn skewed_frame(sim: &Scenario, stamp_ns: i64) -> Skewed {
    let lidar = sim.config().lidar;
    let reference = site_from_sensor(sim, stamp_ns);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let scan = lidar.scan_timed(
        sim.scene(),
        &reference,
        0,
        lidar.points_per_frame(),
        &mut rng,
    );
    let mut xyz = Vec::with_capacity(scan.cloud.len());
    let mut at_stamp = Vec::with_capacity(scan.cloud.len());
    for (p, dt) in scan.cloud.xyz.iter().zip(&scan.time_offset_s) {
        let p = Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
        let t_ns = stamp_ns + (f64::from(*dt) * 1e9).round() as i64;
        let q = site_from_sensor(sim, t_ns).inverse() * (reference * p);
        xyz.push([q.x as f32, q.y as f32, q.z as f32]);
        at_stamp.push(p);
    }
    Skewed {
        cloud: PointCloud::from_xyz(xyz),
        time_offset_s: scan.time_offset_s,
        at_stamp,
    }
}

/// Worst and RMS distance between a cloud and the expected points, m.
fn errors(cloud: &PointCloud, expected: &[Point3<f64>]) -> (f64, f64) {
    let d: Vec<f64> = cloud
        .xyz
        .iter()
        .zip(expected)
        .map(|(p, e)| (Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) - e).norm())
        .collect();
    let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len().max(1) as f64).sqrt();
    (d.iter().copied().fold(0.0, f64::max), rms)
}

fn sim(speed_m_s: f64) -> Scenario {
    Scenario::new(ScenarioConfig {
        seed: 42,
        duration_s: 20.0,
        speed_m_s,
        points_per_frame: 10,
        ..ScenarioConfig::default()
    })
}

/// Runs `est` on the loop's streams until `t_stop_s`, feeding the true pose of each frame to it as the
/// source's pose; returns the simulator there.
fn run_until(est: &mut PoseEstimator, speed_m_s: f64, t_stop_s: f64) -> (Scenario, i64) {
    let mut sim = sim(speed_m_s);
    while let Some(f) = sim.next_frame() {
        est.ingest_sim_streams(f.gnss.as_slice(), &f.imu);
        est.ingest_source_pose(f.stamp_ns, f.site_from_machine);
        if t_s(f.stamp_ns) >= t_stop_s {
            return (sim, f.stamp_ns);
        }
    }
    panic!("the scenario ended before {t_stop_s} s");
}

#[test]
fn deskew_with_the_true_trajectory_is_exact_and_without_it_the_frame_smears() {
    let sim = sim(FAST_M_S);
    let mut worst_smear = 0.0f64;
    for t in [3.0, 9.0, 15.0] {
        let stamp_ns = sitetwin_sim::SIM_EPOCH_NS + (t * 1e9) as i64;
        let frame = skewed_frame(&sim, stamp_ns);
        let truth = |t_ns: i64| Ok(site_from_sensor(&sim, t_ns));
        let fixed = deskew_to_reference(
            &frame.cloud,
            &frame.time_offset_s,
            stamp_ns,
            stamp_ns,
            truth,
            5_000_000,
        )
        .expect("poses everywhere");
        let (max_m, rms_m) = errors(&fixed, &frame.at_stamp);
        let (smear_max_m, smear_rms_m) = errors(&frame.cloud, &frame.at_stamp);
        let exact = deskew_exact(&frame.cloud, &frame.time_offset_s, stamp_ns, truth)
            .expect("poses everywhere");
        let reference = site_from_sensor(&sim, stamp_ns);
        let in_site: Vec<Point3<f64>> = frame.at_stamp.iter().map(|p| reference * p).collect();
        let (exact_max_m, _) = errors(&exact, &in_site);
        let range_m = frame
            .at_stamp
            .iter()
            .map(|p| p.coords.norm())
            .fold(0.0, f64::max);
        eprintln!(
            "t {t}: de-skewed max {max_m:.2e} rms {rms_m:.2e} (per-point SLERP {exact_max_m:.2e}, range ≤ {range_m:.0} m); \
             skewed max {smear_max_m:.3} rms {smear_rms_m:.3}"
        );
        // Per-point SLERP: only f32 rounding of the points (≈ 8 µm at 100 m) and of the offsets (7.5 ns).
        assert!(exact_max_m < 1e-4, "t {t}: {exact_max_m}");
        // Knots 5 ms apart: blending is exact for a sensor moving linearly in time between knots. The true
        // path is not (the machine rides a bilinear heightfield, so its height and tilt rates jump at cell
        // edges); the bound is its largest departure from the knot-to-knot blend — translation `chord_m`,
        // rotation `phi_rad` at the frame's largest range — plus the rounding above.
        let (mut chord_m, mut phi_rad) = (0.0f64, 0.0f64);
        for k in 0..20 {
            let a = site_from_sensor(&sim, stamp_ns + k * 5_000_000);
            let b = site_from_sensor(&sim, stamp_ns + (k + 1) * 5_000_000);
            for j in 1..10 {
                let s = f64::from(j) / 10.0;
                let mid = site_from_sensor(&sim, stamp_ns + k * 5_000_000 + j as i64 * 500_000);
                let blend = sitetwin_core::deskew::interpolate(&a, &b, s);
                chord_m = chord_m.max((mid.translation.vector - blend.translation.vector).norm());
                phi_rad = phi_rad.max((mid.rotation.inverse() * blend.rotation).angle());
            }
        }
        let bound_m = chord_m + range_m * phi_rad + 1e-4;
        eprintln!("   path off its 5 ms chords by ≤ {chord_m:.2e} m and {phi_rad:.2e} rad → bound {bound_m:.2e} m");
        assert!(max_m < bound_m, "t {t}: {max_m} vs {bound_m}");
        worst_smear = worst_smear.max(smear_max_m);
    }
    // 2 m/s over 100 ms is 0.2 m; 0.2 rad/s turns far points by 0.02 rad · range.
    assert!(worst_smear > 0.5, "{worst_smear}");
}

#[test]
fn deskew_with_the_ekf_trajectory_delayed_by_one_frame_is_within_millimetres() {
    let mut est = PoseEstimator::new(PoseConfig::default()).expect("valid");
    // The frame at 12.0 s, de-skewed once the streams up to 12.1 s are in: interpolation only.
    let (sim, next_ns) = run_until(&mut est, EKF_M_S, 12.1);
    let stamp_ns = next_ns - 100_000_000;
    let frame = skewed_frame(&sim, stamp_ns);
    let mfs = Scenario::machine_from_sensor();
    let fixed = est
        .deskew_frame(&frame.cloud, &frame.time_offset_s, stamp_ns, &mfs)
        .expect("running");
    let (max_m, rms_m) = errors(&fixed, &frame.at_stamp);
    eprintln!("ekf de-skew, delayed: max {max_m:.4} rms {rms_m:.4}");
    // Within the frame only the filter's relative motion errs: its velocity (σ ≈ 1 cm/s over 0.1 s → 1 mm)
    // and its rate, integrated gyro (noise 2 mrad/s per sample → 0.14 mrad/s√s·√0.1 s = 45 µrad, 4 mm at
    // 90 m; bias error ≈ 0.2 mrad/s → 20 µrad, 2 mm), plus the GNSS update steps inside the frame.
    assert!(max_m < 0.01, "{max_m}");
}

#[test]
fn deskew_with_the_ekf_trajectory_is_within_centimetres() {
    let mut est = PoseEstimator::new(PoseConfig::default()).expect("valid");
    let (sim, stamp_ns) = run_until(&mut est, EKF_M_S, 12.0);
    let frame = skewed_frame(&sim, stamp_ns);
    let mfs = Scenario::machine_from_sensor();
    let fixed = est
        .deskew_frame(&frame.cloud, &frame.time_offset_s, stamp_ns, &mfs)
        .expect("running");
    let (max_m, rms_m) = errors(&fixed, &frame.at_stamp);
    let (smear_max_m, _) = errors(&frame.cloud, &frame.at_stamp);
    eprintln!("ekf de-skew: max {max_m:.4} rms {rms_m:.4} (skewed {smear_max_m:.3})");
    // The frame's points run 100 ms past the streams: the motion over it is extrapolated from the filter's
    // velocity (σ ≈ 1 cm/s → 1 mm) and the mean rate of the last 0.1 s of gyro (noise 0.45 mrad/s and
    // bias error ≈ 0.2 mrad/s → ≤ 0.07 mrad over 0.1 s, 1.3 cm at 200 m). Under the 2 cm range noise.
    assert!(
        max_m < 0.02 && max_m < smear_max_m / 50.0,
        "{max_m} vs {smear_max_m}"
    );
    // In the site frame the error is the filter's pose error at the stamp on top.
    let site_from_sensor_ekf = est.site_from_machine_at(stamp_ns).expect("running") * mfs;
    let in_site = sitetwin_core::transform_cloud(&site_from_sensor_ekf, &fixed);
    let truth_site: Vec<Point3<f64>> = frame
        .at_stamp
        .iter()
        .map(|p| site_from_sensor(&sim, stamp_ns) * p)
        .collect();
    let (site_max_m, site_rms_m) = errors(&in_site, &truth_site);
    eprintln!("ekf de-skew in site: max {site_max_m:.4} rms {site_rms_m:.4}");
    // On top comes the filter's pose error at the stamp (tests/pose.rs bounds it): its position error plus
    // its attitude error times the range, plus the de-skew bound above.
    let truth_pose = site_from_sensor(&sim, stamp_ns);
    let range_m = frame
        .at_stamp
        .iter()
        .map(|p| p.coords.norm())
        .fold(0.0, f64::max);
    let pose_m = (site_from_sensor_ekf.translation.vector - truth_pose.translation.vector).norm();
    let pose_rad = (site_from_sensor_ekf.rotation.inverse() * truth_pose.rotation).angle();
    let bound_m = pose_m + range_m * pose_rad + 0.02;
    eprintln!(
        "   pose error {pose_m:.4} m, {:.3}° → bound {bound_m:.3} m",
        pose_rad.to_degrees()
    );
    assert!(site_max_m < bound_m, "{site_max_m} vs {bound_m}");
}

#[test]
fn source_poses_at_frame_rate_deskew_by_interpolation_and_extrapolation() {
    let config = PoseConfig {
        mode: PoseMode::Source,
        ..PoseConfig::default()
    };
    let mut est = PoseEstimator::new(config).expect("valid");
    let (sim, stamp_ns) = run_until(&mut est, FAST_M_S, 12.0);
    // Between two frame poses the SLERP of the true loop is off by the chord's sagitta: r (ωΔt)² / 8 = 10 m ·
    // 0.02² / 8 = 0.5 mm.
    let mid_ns = stamp_ns - 50_000_000;
    let mid = est.site_from_machine_at(mid_ns).expect("inside");
    let truth = sim.site_from_machine(t_s(mid_ns));
    assert!((mid.translation.vector - truth.translation.vector).norm() < 1e-3);
    let frame = skewed_frame(&sim, stamp_ns);
    let fixed = est
        .deskew_frame(
            &frame.cloud,
            &frame.time_offset_s,
            stamp_ns,
            &Scenario::machine_from_sensor(),
        )
        .expect("within extrapolation");
    let (max_m, _) = errors(&fixed, &frame.at_stamp);
    eprintln!("source de-skew: max {max_m:.4}");
    // Extrapolating the last 100 ms of poses at constant rates: the loop's own rate is constant, the
    // terrain's pitch and roll rates at 2 m/s are not (their change over 0.1 s, ≈ 0.1 mrad at 200 m,
    // 2 cm), and the circle's acceleration adds ½ (v²/r) t² = 2 mm.
    assert!(max_m < 0.05, "{max_m}");
}

#[test]
fn the_simulated_imu_integrates_to_its_trajectory() {
    use sitetwin_core::ekf::{Ekf, ImuNoise, ImuReading, InitialSigma, NavState};
    for speed in [EKF_M_S, 1.0, FAST_M_S] {
        let sim = sim(speed);
        let pose = |t: f64| sim.site_from_machine(t);
        let t0 = 10.0;
        let p0 = pose(t0);
        let v0 = (pose(t0 + 1e-4).translation.vector - pose(t0 - 1e-4).translation.vector) / 2e-4;
        let state = NavState {
            position_m: p0.translation.vector,
            velocity_m_s: v0,
            site_from_body: p0.rotation,
            accel_bias_m_s2: Default::default(),
            gyro_bias_rad_s: Default::default(),
        };
        let sigma = InitialSigma {
            position_m: 0.1,
            velocity_m_s: 0.1,
            tilt_rad: 0.1,
            yaw_rad: 0.1,
            accel_bias_m_s2: 0.1,
            gyro_bias_rad_s: 0.1,
        };
        let mut ekf = Ekf::new(
            state,
            &sigma,
            ImuNoise::default(),
            sitetwin_sim::GRAVITY_M_S2,
        );
        let reading = |t: f64| {
            let (w, f) = sitetwin_sim::ImuModel::truth(pose, t);
            ImuReading {
                gyro_rad_s: w,
                accel_m_s2: f,
            }
        };
        let mut last = reading(t0);
        for k in 1..=200 {
            let t = t0 + k as f64 * 0.005;
            let r = reading(t);
            ekf.predict(
                &ImuReading {
                    gyro_rad_s: 0.5 * (last.gyro_rad_s + r.gyro_rad_s),
                    accel_m_s2: 0.5 * (last.accel_m_s2 + r.accel_m_s2),
                },
                0.005,
            );
            last = r;
        }
        let truth = pose(t0 + 1.0);
        let off_m = (ekf.state.position_m - truth.translation.vector).norm();
        let off_rad = (ekf.state.site_from_body.inverse() * truth.rotation).angle();
        eprintln!("speed {speed}: 1 s of noise-free sim IMU: position off {off_m:.4} m, rotation off {off_rad:.2e} rad");
        // At the EKF tests' speed the noise-free samples integrate to within a millimetre per second. (At
        // 1–2 m/s they drift 1–2 cm/s: the IMU model samples the acceleration by central differences 1 ms wide,
        // which alias the slope steps of the bilinear terrain; a real IMU integrates over its sample period.)
        if speed == EKF_M_S {
            assert!(off_m < 1e-3 && off_rad < 1e-5, "{off_m} {off_rad}");
        }
    }
}
