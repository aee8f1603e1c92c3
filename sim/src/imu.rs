//! An IMU on the machine body: gyroscope and accelerometer from the true trajectory, with constant
//! turn-on bias and white noise per sample.
//!
//! The IMU frame is the machine frame (no lever arm). For a body pose `site_from_machine(t)` with rotation
//! `R(t)`: the gyro measures `ω` from `R(t)ᵀ R(t + δ) ≈ exp([ω]× δ)`, the accelerometer the specific force
//! `f = R(t)ᵀ (p̈(t) − g)` with `g = (0, 0, −9.80665)` m/s², both by central differences of the trajectory.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use sitetwin_core::Iso3;

/// Standard gravity, m/s².
pub const GRAVITY_M_S2: f64 = 9.806_65;

/// IMU model. Defaults: 200 Hz, gyro σ 0.002 rad/s per sample and turn-on bias σ 0.001 rad/s, accelerometer
/// σ 0.02 m/s² per sample and bias σ 0.03 m/s².
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuModel {
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Gyro white noise per sample (1σ), rad/s.
    pub gyro_noise_rad_s: f64,
    /// Gyro turn-on bias (1σ per axis), rad/s.
    pub gyro_bias_rad_s: f64,
    /// Accelerometer white noise per sample (1σ), m/s².
    pub accel_noise_m_s2: f64,
    /// Accelerometer turn-on bias (1σ per axis), m/s².
    pub accel_bias_m_s2: f64,
}

impl Default for ImuModel {
    fn default() -> Self {
        Self {
            rate_hz: 200.0,
            gyro_noise_rad_s: 0.002,
            gyro_bias_rad_s: 0.001,
            accel_noise_m_s2: 0.02,
            accel_bias_m_s2: 0.03,
        }
    }
}

/// One IMU sample in the machine frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Time, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Angular velocity, rad/s.
    pub gyro_rad_s: [f64; 3],
    /// Specific force, m/s².
    pub accel_m_s2: [f64; 3],
}

/// The biases drawn at turn-on (ground truth for estimators).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuBias {
    /// Gyro bias, rad/s.
    pub gyro_rad_s: Vector3<f64>,
    /// Accelerometer bias, m/s².
    pub accel_m_s2: Vector3<f64>,
}

fn normal(sigma: f64) -> Option<Normal<f64>> {
    Normal::new(0.0, sigma.max(0.0)).ok()
}

fn draw3<R: Rng>(n: Option<Normal<f64>>, rng: &mut R) -> Vector3<f64> {
    let mut one = || n.map_or(0.0, |n| n.sample(rng));
    Vector3::new(one(), one(), one())
}

impl ImuModel {
    /// Draws the turn-on biases.
    pub fn draw_bias<R: Rng>(&self, rng: &mut R) -> ImuBias {
        ImuBias {
            gyro_rad_s: draw3(normal(self.gyro_bias_rad_s), rng),
            accel_m_s2: draw3(normal(self.accel_bias_m_s2), rng),
        }
    }

    /// True angular velocity and specific force at `t_s` of `site_from_machine(t)`, in the machine frame.
    pub fn truth(
        site_from_machine: impl Fn(f64) -> Iso3,
        t_s: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        const DT: f64 = 1e-3;
        let (before, now, after) = (
            site_from_machine(t_s - DT),
            site_from_machine(t_s),
            site_from_machine(t_s + DT),
        );
        let delta = before.rotation.inverse() * after.rotation;
        let omega = delta.scaled_axis() / (2.0 * DT);
        let p = |iso: &Iso3| iso.translation.vector;
        let accel_site = (p(&after) - 2.0 * p(&now) + p(&before)) / (DT * DT);
        let force = now.rotation.inverse() * (accel_site + Vector3::new(0.0, 0.0, GRAVITY_M_S2));
        (omega, force)
    }

    /// A measured sample at `t_s`.
    pub fn measure<R: Rng>(
        &self,
        site_from_machine: impl Fn(f64) -> Iso3,
        t_s: f64,
        stamp_ns: i64,
        bias: &ImuBias,
        rng: &mut R,
    ) -> ImuSample {
        let (omega, force) = Self::truth(site_from_machine, t_s);
        let gyro = omega + bias.gyro_rad_s + draw3(normal(self.gyro_noise_rad_s), rng);
        let accel = force + bias.accel_m_s2 + draw3(normal(self.accel_noise_m_s2), rng);
        ImuSample {
            stamp_ns,
            gyro_rad_s: gyro.into(),
            accel_m_s2: accel.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use rand::SeedableRng;

    #[test]
    fn a_level_machine_at_rest_feels_gravity_up_and_no_rotation() {
        let (omega, force) = ImuModel::truth(|_| Iso3::translation(3.0, 4.0, 1.0), 2.0);
        assert!(omega.norm() < 1e-9);
        assert!((force - Vector3::new(0.0, 0.0, GRAVITY_M_S2)).norm() < 1e-6);
    }

    #[test]
    fn driving_a_circle_gives_yaw_rate_and_centripetal_force() {
        // r = 10 m at v = 0.5 m/s, heading along the circle: ω_z = v / r, centripetal a = v² / r towards the centre.
        let (r, v) = (10.0, 0.5);
        let pose = |t: f64| {
            let a = v * t / r;
            Iso3::from_parts(
                Translation3::new(r * a.cos(), r * a.sin(), 0.0),
                UnitQuaternion::from_euler_angles(0.0, 0.0, a + std::f64::consts::FRAC_PI_2),
            )
        };
        let (omega, force) = ImuModel::truth(pose, 3.0);
        assert!(
            (omega.z - v / r).abs() < 1e-6 && omega.xy().norm() < 1e-9,
            "{omega:?}"
        );
        // The centre is to the machine's left (+y).
        assert!(
            (force.y - v * v / r).abs() < 1e-4 && force.x.abs() < 1e-4,
            "{force:?}"
        );
    }

    #[test]
    fn measured_samples_average_to_truth_plus_bias() {
        let model = ImuModel::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let bias = model.draw_bias(&mut rng);
        let n = 4000;
        let mut mean = Vector3::zeros();
        for i in 0..n {
            let s = model.measure(
                |_| Iso3::identity(),
                f64::from(i) / 200.0,
                i64::from(i),
                &bias,
                &mut rng,
            );
            mean += Vector3::from(s.gyro_rad_s) / f64::from(n);
        }
        // The mean of 4000 samples of σ 0.002 has σ ≈ 3e-5.
        assert!(
            (mean - bias.gyro_rad_s).norm() < 2e-4,
            "mean {mean:?} bias {:?}",
            bias.gyro_rad_s
        );
    }
}
