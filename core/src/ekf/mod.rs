//! An error-state Kalman filter (ESKF) for a machine's pose from IMU, GNSS and, when the machine already fuses,
//! its own pose output.
//!
//! The formulation is Solà, "Quaternion kinematics for the error-state Kalman filter" (arXiv:1711.02508, 2017),
//! §5 and §6, with the orientation error in the body frame ("local", his default) and gravity known:
//!
//! - nominal state `x = (p, v, q, a_b, ω_b)`: position and velocity of the body origin in the site ENU frame,
//!   `q = site_from_body` rotation, accelerometer and gyro biases in the body frame ([`NavState`]);
//! - error state `δx = (δp, δv, δθ, δa_b, δω_b)`, 15 entries in that order ([`ERROR_DIM`]), with
//!   `q_true = q ⊗ Exp(δθ)`;
//! - [`Ekf::predict`]: the nominal kinematics (eq 260) and the error-state transition `F_x` with the
//!   perturbation covariance `Q_i` (eqs 268–271);
//! - updates (eqs 272–275, Joseph form) followed by injection (eqs 282–283) and reset (eqs 284–287), all in
//!   one private `Ekf::correct`; the measurement models live in `measure.rs`.
//!
//! Every update is gated on its Mahalanobis distance `νᵀ S⁻¹ ν` (a chi-square with as many degrees of freedom
//! as the measurement has rows): a rejection is an outcome ([`Update`]), not an error.
//!
//! The body (IMU) frame is the machine frame here; the caller composes other frames.

use crate::Iso3;
use nalgebra::{SMatrix, SVector, UnitQuaternion, Vector3};

mod measure;
pub use measure::{wrap_pi, yaw_rotation, CHI2_999};
#[cfg(test)]
mod tests;

/// Size of the error state `(δp, δv, δθ, δa_b, δω_b)`.
pub const ERROR_DIM: usize = 15;
/// Offsets of the error-state blocks.
pub(crate) const P: usize = 0;
pub(crate) const V: usize = 3;
pub(crate) const TH: usize = 6;
pub(crate) const AB: usize = 9;
pub(crate) const WB: usize = 12;

/// The error-state covariance.
pub type Covariance = SMatrix<f64, ERROR_DIM, ERROR_DIM>;

/// Gravity in the site ENU frame, m/s² (z up).
pub fn gravity_site_m_s2(g_m_s2: f64) -> Vector3<f64> {
    Vector3::new(0.0, 0.0, -g_m_s2)
}

/// The nominal state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavState {
    /// Body origin in the site frame, m.
    pub position_m: Vector3<f64>,
    /// Body velocity in the site frame, m/s.
    pub velocity_m_s: Vector3<f64>,
    /// Rotation `site_from_body`.
    pub site_from_body: UnitQuaternion<f64>,
    /// Accelerometer bias in the body frame, m/s².
    pub accel_bias_m_s2: Vector3<f64>,
    /// Gyro bias in the body frame, rad/s.
    pub gyro_bias_rad_s: Vector3<f64>,
}

impl NavState {
    /// The pose `site_from_body`.
    pub fn site_from_body_pose(&self) -> Iso3 {
        Iso3::from_parts(self.position_m.into(), self.site_from_body)
    }
}

/// One IMU reading in the body frame (bias and noise included).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuReading {
    /// Angular velocity, rad/s.
    pub gyro_rad_s: Vector3<f64>,
    /// Specific force, m/s².
    pub accel_m_s2: Vector3<f64>,
}

/// IMU noise as continuous densities (datasheet units). A sensor with per-sample σ `s` at rate `f` has
/// density `s / √f`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuNoise {
    /// Gyro white noise, rad/s/√Hz (angle random walk).
    pub gyro_rad_s_sqrt_hz: f64,
    /// Accelerometer white noise, m/s²/√Hz (velocity random walk).
    pub accel_m_s2_sqrt_hz: f64,
    /// Gyro bias random walk, rad/s²/√Hz.
    pub gyro_bias_walk_rad_s2_sqrt_hz: f64,
    /// Accelerometer bias random walk, m/s³/√Hz.
    pub accel_bias_walk_m_s3_sqrt_hz: f64,
}

impl Default for ImuNoise {
    /// The simulator's IMU (0.002 rad/s and 0.02 m/s² per sample at 200 Hz), with slow bias walks so the
    /// filter keeps tracking the biases.
    fn default() -> Self {
        Self {
            gyro_rad_s_sqrt_hz: 1.5e-4,
            accel_m_s2_sqrt_hz: 1.5e-3,
            gyro_bias_walk_rad_s2_sqrt_hz: 1e-5,
            accel_bias_walk_m_s3_sqrt_hz: 1e-4,
        }
    }
}

/// 1σ uncertainty of an initial state, per block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialSigma {
    /// Position per axis, m.
    pub position_m: f64,
    /// Velocity per axis, m/s.
    pub velocity_m_s: f64,
    /// Roll and pitch, rad.
    pub tilt_rad: f64,
    /// Yaw, rad.
    pub yaw_rad: f64,
    /// Accelerometer bias per axis, m/s².
    pub accel_bias_m_s2: f64,
    /// Gyro bias per axis, rad/s.
    pub gyro_bias_rad_s: f64,
}

/// What an update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Update {
    /// True when the measurement passed the gate and was applied.
    pub accepted: bool,
    /// Its squared Mahalanobis distance `νᵀ S⁻¹ ν` (infinite when `S` was singular).
    pub mahalanobis2: f64,
}

/// The filter: nominal state, error covariance and IMU noise.
#[derive(Debug, Clone, PartialEq)]
pub struct Ekf {
    /// Nominal state.
    pub state: NavState,
    /// Error-state covariance, in the order of [`ERROR_DIM`].
    pub covariance: Covariance,
    /// IMU noise densities.
    pub noise: ImuNoise,
    /// Gravity in the site frame, m/s².
    pub gravity_m_s2: Vector3<f64>,
}

impl Ekf {
    /// A filter at `state` with diagonal covariance from `sigma`. The yaw variance is placed on the body axis
    /// that is closest to site up (the error is in the body frame), tilt on the other two.
    pub fn new(state: NavState, sigma: &InitialSigma, noise: ImuNoise, g_m_s2: f64) -> Self {
        let mut covariance = Covariance::zeros();
        let mut set = |at: usize, s: f64| {
            for k in at..at + 3 {
                covariance[(k, k)] = s * s;
            }
        };
        set(P, sigma.position_m);
        set(V, sigma.velocity_m_s);
        set(AB, sigma.accel_bias_m_s2);
        set(WB, sigma.gyro_bias_rad_s);
        // Body-frame angle covariance R_ᵀ diag(tilt², tilt², yaw²) R (site-frame tilt/yaw split).
        let r = state.site_from_body.to_rotation_matrix().into_inner();
        let site = nalgebra::Matrix3::from_diagonal(&Vector3::new(
            sigma.tilt_rad.powi(2),
            sigma.tilt_rad.powi(2),
            sigma.yaw_rad.powi(2),
        ));
        covariance
            .fixed_view_mut::<3, 3>(TH, TH)
            .copy_from(&(r.transpose() * site * r));
        Self {
            state,
            covariance,
            noise,
            gravity_m_s2: gravity_site_m_s2(g_m_s2),
        }
    }

    /// The pose `site_from_body` now.
    pub fn site_from_body(&self) -> Iso3 {
        self.state.site_from_body_pose()
    }

    /// 1σ of the error state, per entry.
    pub fn sigma(&self) -> SVector<f64, ERROR_DIM> {
        self.covariance.diagonal().map(|v| v.max(0.0).sqrt())
    }

    /// 1σ of yaw in the site frame, rad (the vertical component of the body-frame angle error).
    pub fn yaw_sigma_rad(&self) -> f64 {
        let up_body = self.state.site_from_body.inverse() * Vector3::z();
        let c = self.covariance.fixed_view::<3, 3>(TH, TH);
        (up_body.transpose() * c * up_body)[(0, 0)].max(0.0).sqrt()
    }

    /// Propagates by `dt_s` with one IMU reading held over the step (Solà eqs 260, 268–271).
    pub fn predict(&mut self, imu: &ImuReading, dt_s: f64) {
        if dt_s.is_nan() || dt_s <= 0.0 || dt_s.is_infinite() {
            return;
        }
        let s = &mut self.state;
        let r = s.site_from_body.to_rotation_matrix().into_inner();
        let accel_body = imu.accel_m_s2 - s.accel_bias_m_s2;
        let omega_body = imu.gyro_rad_s - s.gyro_bias_rad_s;
        let accel_site = r * accel_body + self.gravity_m_s2;
        let step = UnitQuaternion::from_scaled_axis(omega_body * dt_s);
        // Eq 260: p ← p + vΔt + ½(R(a_m − a_b) + g)Δt², v ← v + (R(a_m − a_b) + g)Δt, q ← q ⊗ q{(ω_m − ω_b)Δt}.
        s.position_m += s.velocity_m_s * dt_s + 0.5 * accel_site * dt_s * dt_s;
        s.velocity_m_s += accel_site * dt_s;
        s.site_from_body = UnitQuaternion::new_normalize((s.site_from_body * step).into_inner());
        // Eq 269: the error-state transition F_x.
        let mut f = Covariance::identity();
        let eye = nalgebra::Matrix3::identity();
        f.fixed_view_mut::<3, 3>(P, V).copy_from(&(eye * dt_s));
        f.fixed_view_mut::<3, 3>(V, TH)
            .copy_from(&(-r * accel_body.cross_matrix() * dt_s));
        f.fixed_view_mut::<3, 3>(V, AB).copy_from(&(-r * dt_s));
        f.fixed_view_mut::<3, 3>(TH, TH)
            .copy_from(&step.to_rotation_matrix().into_inner().transpose());
        f.fixed_view_mut::<3, 3>(TH, WB).copy_from(&(-eye * dt_s));
        // Eqs 268, 271: P ← F P Fᵀ + F_i Q_i F_iᵀ with V_i = σ_a²Δt, Θ_i = σ_ω²Δt, A_i = σ_aw²Δt, Ω_i = σ_ωw²Δt.
        let mut p = f * self.covariance * f.transpose();
        let n = &self.noise;
        for (at, density) in [
            (V, n.accel_m_s2_sqrt_hz),
            (TH, n.gyro_rad_s_sqrt_hz),
            (AB, n.accel_bias_walk_m_s3_sqrt_hz),
            (WB, n.gyro_bias_walk_rad_s2_sqrt_hz),
        ] {
            for k in at..at + 3 {
                p[(k, k)] += density * density * dt_s;
            }
        }
        self.covariance = symmetric(&p);
    }

    /// Applies a linearised measurement `residual = H δx + noise` with noise covariance `r`, if its
    /// squared Mahalanobis distance is at most `gate_chi2` (eqs 272–275), then injects the error into the
    /// nominal state and resets it (eqs 282–287).
    pub(crate) fn correct<const M: usize>(
        &mut self,
        residual: &SVector<f64, M>,
        h: &SMatrix<f64, M, ERROR_DIM>,
        r: &SMatrix<f64, M, M>,
        gate_chi2: f64,
    ) -> Update {
        let pht = self.covariance * h.transpose();
        let s = h * pht + r;
        let Some(s_inv) = s.try_inverse() else {
            return Update {
                accepted: false,
                mahalanobis2: f64::INFINITY,
            };
        };
        let mahalanobis2 = (residual.transpose() * s_inv * residual)[(0, 0)];
        // NaN (a non-finite measurement) fails the gate too.
        if mahalanobis2.is_nan() || mahalanobis2 > gate_chi2 {
            return Update {
                accepted: false,
                mahalanobis2,
            };
        }
        // Eqs 272–274: K = P Hᵀ (H P Hᵀ + V)⁻¹, δx̂ = K ν; eq 275 in Joseph form.
        let k = pht * s_inv;
        let dx = k * residual;
        let i_kh = Covariance::identity() - k * h;
        let p = i_kh * self.covariance * i_kh.transpose() + k * r * k.transpose();
        self.inject(&dx);
        // Eqs 284–287: reset with G = diag(I, I, I − [½δθ]×, I, I).
        let dtheta = Vector3::new(dx[TH], dx[TH + 1], dx[TH + 2]);
        let mut g = Covariance::identity();
        g.fixed_view_mut::<3, 3>(TH, TH)
            .copy_from(&(nalgebra::Matrix3::identity() - (0.5 * dtheta).cross_matrix()));
        self.covariance = symmetric(&(g * p * g.transpose()));
        Update {
            accepted: true,
            mahalanobis2,
        }
    }

    /// Eqs 282–283: `p ← p + δp`, `v ← v + δv`, `q ← q ⊗ q{δθ}`, biases add.
    fn inject(&mut self, dx: &SVector<f64, ERROR_DIM>) {
        let block = |at: usize| Vector3::new(dx[at], dx[at + 1], dx[at + 2]);
        let s = &mut self.state;
        s.position_m += block(P);
        s.velocity_m_s += block(V);
        s.site_from_body = UnitQuaternion::new_normalize(
            (s.site_from_body * UnitQuaternion::from_scaled_axis(block(TH))).into_inner(),
        );
        s.accel_bias_m_s2 += block(AB);
        s.gyro_bias_rad_s += block(WB);
    }
}

fn symmetric(p: &Covariance) -> Covariance {
    (p + p.transpose()) * 0.5
}

/// Roll and pitch (rad) of a body at rest from its mean specific force `f` (body frame), which then points
/// up: `roll = atan2(f_y, f_z)`, `pitch = atan2(−f_x, √(f_y² + f_z²))` (accelerometer levelling).
pub fn level_from_specific_force(f: &Vector3<f64>) -> (f64, f64) {
    (f.y.atan2(f.z), (-f.x).atan2(f.y.hypot(f.z)))
}

/// Yaw of a rotation: the heading of its body x axis in the site's horizontal plane, rad from east.
pub fn yaw_of(site_from_body: &UnitQuaternion<f64>) -> f64 {
    let x = site_from_body * Vector3::x();
    x.y.atan2(x.x)
}
