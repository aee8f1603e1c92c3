//! Measurement models of the [`Ekf`]: each builds the residual `ν = y − h(x̂)`, its Jacobian `H` with respect
//! to the error state (Solà eq 278, written directly for the local angle error) and the noise covariance,
//! then calls the shared correction.

use super::{Ekf, Update, ERROR_DIM, P, TH, V, WB};
use crate::Iso3;
use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector2, Vector3};

/// Chi-square 99.9 % quantiles for 1, 2, 3 and 6 degrees of freedom: gates that reject one good
/// measurement in a thousand.
pub const CHI2_999: [(usize, f64); 4] = [(1, 10.83), (2, 13.82), (3, 16.27), (6, 22.46)];

impl Ekf {
    /// A position fix of a point at `body_from_antenna_m` on the body (a GNSS antenna with its lever arm),
    /// in the site frame, with per-axis 1σ `sigma_m`: `h = p + R l`, `H = [I, 0, −R[l]×, 0, 0]`.
    pub fn update_position(
        &mut self,
        site_antenna_m: &Vector3<f64>,
        body_from_antenna_m: &Vector3<f64>,
        sigma_m: &Vector3<f64>,
        gate_chi2: f64,
    ) -> Update {
        let r = self.state.site_from_body.to_rotation_matrix().into_inner();
        let predicted = self.state.position_m + r * body_from_antenna_m;
        let mut h = SMatrix::<f64, 3, ERROR_DIM>::zeros();
        h.fixed_view_mut::<3, 3>(0, P)
            .copy_from(&Matrix3::identity());
        h.fixed_view_mut::<3, 3>(0, TH)
            .copy_from(&(-r * body_from_antenna_m.cross_matrix()));
        let noise = Matrix3::from_diagonal(&sigma_m.component_mul(sigma_m));
        self.correct(&(site_antenna_m - predicted), &h, &noise, gate_chi2)
    }

    /// A full pose `site_from_body` (a machine that already fuses: PoseStamped or Odometry) with 1σ
    /// `sigma_m` per axis and `sigma_rad` per rotation axis: residual `(p_y − p, Log(q⁻¹ ⊗ q_y))`,
    /// `H = [[I, 0, 0, 0, 0], [0, 0, I, 0, 0]]`.
    pub fn update_pose(
        &mut self,
        site_from_body: &Iso3,
        sigma_m: f64,
        sigma_rad: f64,
        gate_chi2: f64,
    ) -> Update {
        let dp = site_from_body.translation.vector - self.state.position_m;
        let dtheta = (self.state.site_from_body.inverse() * site_from_body.rotation).scaled_axis();
        let residual = SVector::<f64, 6>::new(dp.x, dp.y, dp.z, dtheta.x, dtheta.y, dtheta.z);
        let mut h = SMatrix::<f64, 6, ERROR_DIM>::zeros();
        h.fixed_view_mut::<3, 3>(0, P)
            .copy_from(&Matrix3::identity());
        h.fixed_view_mut::<3, 3>(3, TH)
            .copy_from(&Matrix3::identity());
        let mut noise = SMatrix::<f64, 6, 6>::zeros();
        for k in 0..3 {
            noise[(k, k)] = sigma_m * sigma_m;
            noise[(k + 3, k + 3)] = sigma_rad * sigma_rad;
        }
        self.correct(&residual, &h, &noise, gate_chi2)
    }

    /// A heading: the yaw of the body x axis (a dual-antenna GNSS baseline along x), 1σ `sigma_rad`.
    /// With `c = R e₁`, `yaw = atan2(c_y, c_x)` and `δc = −R[e₁]× δθ`, so
    /// `H_θ = −gᵀ R [e₁]×` with `g = (−c_y, c_x, 0) / (c_x² + c_y²)`.
    pub fn update_heading(&mut self, yaw_rad: f64, sigma_rad: f64, gate_chi2: f64) -> Update {
        let r = self.state.site_from_body.to_rotation_matrix().into_inner();
        let c = r * Vector3::x();
        let horizontal2 = c.x * c.x + c.y * c.y;
        if horizontal2 < 1e-6 {
            // Body x points straight up or down: heading is undefined.
            return Update {
                accepted: false,
                mahalanobis2: f64::INFINITY,
            };
        }
        let g = Vector3::new(-c.y, c.x, 0.0) / horizontal2;
        let h_theta = -(g.transpose() * r * Vector3::x().cross_matrix());
        let mut h = SMatrix::<f64, 1, ERROR_DIM>::zeros();
        h.fixed_view_mut::<1, 3>(0, TH).copy_from(&h_theta);
        let residual = SVector::<f64, 1>::new(wrap_pi(yaw_rad - c.y.atan2(c.x)));
        let noise = SMatrix::<f64, 1, 1>::new(sigma_rad * sigma_rad);
        self.correct(&residual, &h, &noise, gate_chi2)
    }

    /// The non-holonomic constraint of a ground vehicle: no velocity along body y or z (it neither slides
    /// sideways nor leaves the ground), 1σ `sigma_m_s` = (lateral, vertical). `h = (Rᵀv)_{y,z}`,
    /// `H_v = (Rᵀ)_{y,z}`, `H_θ = ([Rᵀv]×)_{y,z}`. The vertical one is looser on rough ground: a machine's
    /// pitch follows its tracks' footprint, not the path of its origin.
    pub fn update_nonholonomic(&mut self, sigma_m_s: [f64; 2], gate_chi2: f64) -> Update {
        let rt = self
            .state
            .site_from_body
            .to_rotation_matrix()
            .into_inner()
            .transpose();
        let v_body = rt * self.state.velocity_m_s;
        let skew = v_body.cross_matrix();
        let mut h = SMatrix::<f64, 2, ERROR_DIM>::zeros();
        h.fixed_view_mut::<2, 3>(0, V)
            .copy_from(&rt.fixed_view::<2, 3>(1, 0));
        h.fixed_view_mut::<2, 3>(0, TH)
            .copy_from(&skew.fixed_view::<2, 3>(1, 0));
        let residual = -Vector2::new(v_body.y, v_body.z);
        let noise = SMatrix::<f64, 2, 2>::from_diagonal(&Vector2::new(
            sigma_m_s[0] * sigma_m_s[0],
            sigma_m_s[1] * sigma_m_s[1],
        ));
        self.correct(&residual, &h, &noise, gate_chi2)
    }

    /// Standstill: zero velocity (1σ `velocity_sigma_m_s`) and zero angular rate, so the mean gyro reading
    /// over the still window is the gyro bias (1σ `rate_sigma_rad_s`). This makes the gyro bias, and so the
    /// drift of the otherwise unobservable yaw, observable while the machine stands.
    pub fn update_standstill(
        &mut self,
        mean_gyro_rad_s: &Vector3<f64>,
        velocity_sigma_m_s: f64,
        rate_sigma_rad_s: f64,
        gate_chi2: f64,
    ) -> Update {
        let v = self.state.velocity_m_s;
        let dw = mean_gyro_rad_s - self.state.gyro_bias_rad_s;
        let residual = SVector::<f64, 6>::new(-v.x, -v.y, -v.z, dw.x, dw.y, dw.z);
        let mut h = SMatrix::<f64, 6, ERROR_DIM>::zeros();
        h.fixed_view_mut::<3, 3>(0, V)
            .copy_from(&Matrix3::identity());
        h.fixed_view_mut::<3, 3>(3, WB)
            .copy_from(&Matrix3::identity());
        let mut noise = SMatrix::<f64, 6, 6>::zeros();
        for k in 0..3 {
            noise[(k, k)] = velocity_sigma_m_s.powi(2);
            noise[(k + 3, k + 3)] = rate_sigma_rad_s.powi(2);
        }
        self.correct(&residual, &h, &noise, gate_chi2)
    }
}

/// Wraps an angle to `(−π, π]`.
pub fn wrap_pi(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

/// Rotation about site z by `yaw_rad`.
pub fn yaw_rotation(yaw_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad)
}
