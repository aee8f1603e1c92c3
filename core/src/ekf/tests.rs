//! The filter on synthetic trajectories with exact IMU readings plus known biases and deterministic noise.

use super::*;
use nalgebra::{Translation3, UnitQuaternion, Vector3};

const G: f64 = 9.806_65;
const RATE_HZ: f64 = 200.0;

/// Deterministic standard normals (xorshift + Box–Muller), so the tests need no RNG crate.
struct Noise(u64);
impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
    fn vec(&mut self, sigma: f64) -> Vector3<f64> {
        Vector3::new(self.normal(), self.normal(), self.normal()) * sigma
    }
}

/// A circle of radius 10 m at 0.5 m/s, heading along it, tilted by a gentle roll.
fn circle(t: f64) -> Iso3 {
    let a = 0.05 * t;
    Iso3::from_parts(
        Translation3::new(10.0 * a.cos(), 10.0 * a.sin(), 0.2 * a.sin()),
        UnitQuaternion::from_euler_angles(
            0.03 * (0.3 * t).sin(),
            0.0,
            a + std::f64::consts::FRAC_PI_2,
        ),
    )
}

/// True (ω, f) in the body frame by central differences, as the simulator computes them.
fn truth_imu(pose: impl Fn(f64) -> Iso3, t: f64) -> ImuReading {
    let d = 1e-3;
    let (b, n, a) = (pose(t - d), pose(t), pose(t + d));
    let omega = (b.rotation.inverse() * a.rotation).scaled_axis() / (2.0 * d);
    let acc = (a.translation.vector - 2.0 * n.translation.vector + b.translation.vector) / (d * d);
    ImuReading {
        gyro_rad_s: omega,
        accel_m_s2: n.rotation.inverse() * (acc + Vector3::new(0.0, 0.0, G)),
    }
}

fn sigma0() -> InitialSigma {
    InitialSigma {
        position_m: 0.05,
        velocity_m_s: 0.2,
        tilt_rad: 0.02,
        yaw_rad: 0.1,
        accel_bias_m_s2: 0.05,
        gyro_bias_rad_s: 0.003,
    }
}

fn start(pose: &Iso3, velocity: Vector3<f64>, yaw_error_rad: f64) -> Ekf {
    let state = NavState {
        position_m: pose.translation.vector,
        velocity_m_s: velocity,
        site_from_body: yaw_rotation(yaw_error_rad) * pose.rotation,
        accel_bias_m_s2: Vector3::zeros(),
        gyro_bias_rad_s: Vector3::zeros(),
    };
    Ekf::new(state, &sigma0(), ImuNoise::default(), G)
}

/// Runs the filter over `duration_s` of `pose` with biased, noisy IMU and 10 Hz position fixes of an antenna
/// at (−0.6, 0.5, 3.1) with σ 2 cm; returns the filter and the worst position error after `settle_s`.
fn run(ekf: &mut Ekf, pose: impl Fn(f64) -> Iso3 + Copy, duration_s: f64, settle_s: f64) -> f64 {
    let mut noise = Noise(0x9e37_79b9_7f4a_7c15);
    let (bg, ba) = (
        Vector3::new(1e-3, -8e-4, 1.2e-3),
        Vector3::new(0.03, -0.02, 0.025),
    );
    let lever = Vector3::new(-0.6, 0.5, 3.1);
    let mut worst = 0.0f64;
    let steps = (duration_s * RATE_HZ) as usize;
    for k in 1..=steps {
        let t = k as f64 / RATE_HZ;
        let mut imu = truth_imu(pose, t - 0.5 / RATE_HZ);
        imu.gyro_rad_s += bg + noise.vec(0.002);
        imu.accel_m_s2 += ba + noise.vec(0.02);
        ekf.predict(&imu, 1.0 / RATE_HZ);
        if k % 20 == 0 {
            let antenna = pose(t) * nalgebra::Point3::from(lever);
            let fix = antenna.coords + noise.vec(0.02);
            ekf.update_position(&fix, &lever, &Vector3::new(0.02, 0.02, 0.03), 16.27);
            ekf.update_nonholonomic([0.05, 0.05], 13.82);
        }
        if t >= settle_s {
            worst = worst.max((ekf.state.position_m - pose(t).translation.vector).norm());
        }
    }
    worst
}

fn rotation_error_rad(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    (a.inverse() * b).angle()
}

#[test]
fn a_perfect_imu_at_rest_keeps_the_state() {
    let pose = Iso3::translation(1.0, 2.0, 3.0);
    let mut ekf = start(&pose, Vector3::zeros(), 0.0);
    let imu = truth_imu(|_| pose, 0.0);
    for _ in 0..2000 {
        ekf.predict(&imu, 1.0 / RATE_HZ);
    }
    assert!((ekf.state.position_m - pose.translation.vector).norm() < 1e-6);
    assert!(ekf.state.velocity_m_s.norm() < 1e-6);
    // Yaw is unobservable at rest: its variance only grows.
    assert!(ekf.yaw_sigma_rad() > 0.1);
}

#[test]
fn driving_a_circle_converges_from_a_5_degree_yaw_error() {
    let mut ekf = start(
        &circle(0.0),
        Vector3::new(-0.5, 0.0, 0.0),
        5f64.to_radians(),
    );
    // Fixes of σ 2 cm averaged by the filter: a few centimetres at worst once settled.
    let worst = run(&mut ekf, circle, 60.0, 20.0);
    assert!(worst < 0.05, "worst position error {worst} m");
    let yaw = rotation_error_rad(&ekf.state.site_from_body, &circle(60.0).rotation);
    assert!(
        yaw < 0.5f64.to_radians(),
        "attitude error {} deg",
        yaw.to_degrees()
    );
    // The gyro bias about the (vertical) body z axis is learned to a tenth of its 1.2 mrad/s.
    assert!(
        (ekf.state.gyro_bias_rad_s.z - 1.2e-3).abs() < 2e-4,
        "{:?}",
        ekf.state.gyro_bias_rad_s
    );
}

#[test]
fn an_outlier_fix_is_gated_out_and_leaves_the_state() {
    let mut ekf = start(&circle(0.0), Vector3::new(-0.5, 0.0, 0.0), 0.0);
    run(&mut ekf, circle, 10.0, 10.0);
    let before = ekf.state;
    let lever = Vector3::new(-0.6, 0.5, 3.1);
    let antenna = circle(10.0) * nalgebra::Point3::from(lever);
    let outlier = antenna.coords + Vector3::new(0.8, -0.5, 0.3);
    let u = ekf.update_position(&outlier, &lever, &Vector3::new(0.02, 0.02, 0.03), 16.27);
    assert!(!u.accepted && u.mahalanobis2 > 100.0, "{u:?}");
    assert_eq!(ekf.state, before);
    let good = ekf.update_position(
        &antenna.coords,
        &lever,
        &Vector3::new(0.02, 0.02, 0.03),
        16.27,
    );
    assert!(good.accepted, "{good:?}");
}

#[test]
fn a_pose_measurement_pulls_the_state_to_it() {
    let truth = circle(3.0);
    let mut ekf = start(&circle(0.0), Vector3::zeros(), 0.05);
    for _ in 0..50 {
        ekf.update_pose(&truth, 0.01, 0.002, f64::INFINITY);
    }
    assert!((ekf.state.position_m - truth.translation.vector).norm() < 0.01);
    assert!(rotation_error_rad(&ekf.state.site_from_body, &truth.rotation) < 0.003);
}

#[test]
fn a_heading_fixes_yaw_while_standing() {
    let pose = Iso3::from_parts(
        Translation3::new(0.0, 0.0, 0.0),
        UnitQuaternion::from_euler_angles(0.05, -0.04, 1.0),
    );
    let mut ekf = start(&pose, Vector3::zeros(), 0.08);
    let u = ekf.update_heading(1.0, 0.005, 10.83);
    assert!(u.accepted, "{u:?}");
    // One update with σ 5 mrad against a prior of 100 mrad leaves ≈ 5 mrad · 0.08/0.1.
    let err = wrap_pi(yaw_of(&ekf.state.site_from_body) - 1.0).abs();
    assert!(err < 0.01, "yaw error {err}");
    assert!(ekf.yaw_sigma_rad() < 0.006);
}

#[test]
fn standing_still_learns_the_gyro_bias() {
    let pose = Iso3::translation(0.0, 0.0, 0.0);
    let mut ekf = start(&pose, Vector3::zeros(), 0.0);
    let mut noise = Noise(7);
    let bias = Vector3::new(1e-3, -1e-3, 1.5e-3);
    let mut sum = Vector3::zeros();
    for k in 1..=2000 {
        let mut imu = truth_imu(|_| pose, 0.0);
        imu.gyro_rad_s += bias + noise.vec(0.002);
        sum += imu.gyro_rad_s;
        ekf.predict(&imu, 1.0 / RATE_HZ);
        if k % 20 == 0 {
            ekf.update_standstill(&(sum / 20.0), 0.01, 0.002 / 20f64.sqrt(), 22.46);
            sum = Vector3::zeros();
        }
    }
    // 2000 samples of σ 2 mrad/s average to σ ≈ 45 µrad/s.
    assert!(
        (ekf.state.gyro_bias_rad_s - bias).norm() < 2e-4,
        "{:?}",
        ekf.state.gyro_bias_rad_s
    );
}
