//! Starting the filter from the first seconds of data: levelling from gravity, position from the first fix,
//! yaw from a heading source or from the course over ground.
//!
//! Single-antenna GNSS does not show yaw while the machine stands. Without a heading (dual antenna) or a
//! configured initial yaw, the filter waits until the antenna has moved `init_baseline_m` and takes yaw from
//! the machine origin's chord: with the relative attitude `R_rel(t)` integrated from the gyro since the first
//! fix and the unknown yaw offset `ψ`, the origin is `o(t) = a(t) − Rz(ψ) R_rel(t) l`, and
//! `ψ = atan2(o(t_j) − o(t₀)) − yaw(R_rel(t_mid))`, solved by fixed-point iteration (the lever arm `l` is small
//! against the baseline). It assumes the machine drives forwards; a chord on a circle is parallel to the
//! heading at its middle.

use super::{Fix, Heading};
use nalgebra::{UnitQuaternion, Vector3};
use sitetwin_core::ekf::{
    level_from_specific_force, yaw_of, yaw_rotation, ImuReading, InitialSigma, NavState,
};

/// What the filter starts from, at `stamp_ns` (the first fix's time).
#[derive(Debug, Clone, Copy)]
pub(super) struct Start {
    pub stamp_ns: i64,
    pub state: NavState,
    pub sigma: InitialSigma,
}

/// Levelling window after the first fix, ns.
const LEVEL_NS: i64 = 500_000_000;
/// Fewest IMU samples to level from.
const LEVEL_MIN_SAMPLES: usize = 20;

/// A start from the buffered data, or `None` while it is not enough.
pub(super) fn start(
    imu: &[(i64, ImuReading)],
    fixes: &[Fix],
    headings: &[Heading],
    lever_m: &Vector3<f64>,
    initial_yaw: Option<(f64, f64)>,
    baseline_m: f64,
) -> Option<Start> {
    let screened = consistent(fixes);
    let fixes = screened.as_slice();
    let first = fixes.first()?;
    let t0 = first.stamp_ns;
    let level: Vec<&ImuReading> = imu
        .iter()
        .filter(|(t, _)| *t >= t0 && *t <= t0 + LEVEL_NS)
        .map(|(_, r)| r)
        .collect();
    if level.len() < LEVEL_MIN_SAMPLES {
        return None;
    }
    let mean_f = level.iter().map(|r| r.accel_m_s2).sum::<Vector3<f64>>() / level.len() as f64;
    let (roll, pitch) = level_from_specific_force(&mean_f);
    let tilt = UnitQuaternion::from_euler_angles(roll, pitch, 0.0);
    let near = |t: i64| (t - t0).abs() <= LEVEL_NS;
    let (yaw, yaw_sigma, velocity) = if let Some(h) = headings.iter().find(|h| near(h.stamp_ns)) {
        (h.yaw_rad, h.sigma_rad.max(1e-3), mean_velocity(fixes))
    } else if let Some((yaw, sigma)) = initial_yaw {
        (yaw, sigma, mean_velocity(fixes))
    } else {
        course_over_ground(imu, fixes, &tilt, lever_m, baseline_m)?
    };
    // Euler ZYX: R = Rz(yaw) · Ry(pitch) · Rx(roll).
    let site_from_body = yaw_rotation(yaw) * tilt;
    let (velocity_m_s, velocity_sigma) = velocity.unwrap_or((Vector3::zeros(), 0.5));
    Some(Start {
        stamp_ns: t0,
        state: NavState {
            position_m: first.site_m - site_from_body * lever_m,
            velocity_m_s,
            site_from_body,
            accel_bias_m_s2: Vector3::zeros(),
            gyro_bias_rad_s: Vector3::zeros(),
        },
        sigma: InitialSigma {
            position_m: first.sigma_m.max() + 0.02,
            velocity_m_s: velocity_sigma,
            tilt_rad: 0.01,
            yaw_rad: yaw_sigma,
            accel_bias_m_s2: 0.05,
            gyro_bias_rad_s: 0.003,
        },
    })
}

/// Fastest plausible machine speed between fixes, m/s, for screening outliers before the filter (and its
/// gate) runs.
const MAX_SPEED_M_S: f64 = 3.0;

/// The fixes consistent with their neighbours: each moved at most `MAX_SPEED_M_S · Δt + 6σ` from the one
/// before and to the one after (an outlier breaks both links; the newest fix waits for its successor).
fn consistent(fixes: &[Fix]) -> Vec<Fix> {
    let close = |a: &Fix, b: &Fix| {
        let dt = (b.stamp_ns - a.stamp_ns).abs() as f64 * 1e-9;
        (b.site_m - a.site_m).norm()
            <= MAX_SPEED_M_S * dt + 6.0 * a.sigma_m.norm().max(b.sigma_m.norm())
    };
    fixes
        .iter()
        .enumerate()
        .filter(|(i, f)| {
            let next = fixes.get(i + 1).is_some_and(|n| close(f, n));
            let prev = i
                .checked_sub(1)
                .and_then(|k| fixes.get(k))
                .is_none_or(|p| close(p, f));
            next && prev
        })
        .map(|(_, f)| *f)
        .collect()
}

/// A velocity, m/s, with its 1σ per axis.
type Velocity = (Vector3<f64>, f64);

/// Antenna velocity over the fixes of the first second, with its 1σ, when there are two fixes.
fn mean_velocity(fixes: &[Fix]) -> Option<Velocity> {
    let first = fixes.first()?;
    let last = fixes
        .iter()
        .take_while(|f| f.stamp_ns - first.stamp_ns <= 1_000_000_000)
        .last()
        .filter(|f| f.stamp_ns > first.stamp_ns)?;
    let dt = (last.stamp_ns - first.stamp_ns) as f64 * 1e-9;
    Some((
        (last.site_m - first.site_m) / dt,
        0.1 + 3.0 * first.sigma_m.max() / dt,
    ))
}

/// Yaw at the first fix from the origin's chord, with its 1σ and the mean velocity.
fn course_over_ground(
    imu: &[(i64, ImuReading)],
    fixes: &[Fix],
    tilt: &UnitQuaternion<f64>,
    lever_m: &Vector3<f64>,
    baseline_m: f64,
) -> Option<(f64, f64, Option<Velocity>)> {
    let first = fixes.first()?;
    let horizontal = |v: Vector3<f64>| v.xy().norm();
    let end = fixes
        .iter()
        .find(|f| horizontal(f.site_m - first.site_m) >= baseline_m)?;
    let (t0, t1) = (first.stamp_ns, end.stamp_ns);
    let t_mid = t0 + (t1 - t0) / 2;
    if imu.last().is_none_or(|(t, _)| *t < t1) {
        return None;
    }
    // Relative attitude by the raw gyro from the levelled start (yaw 0).
    let (mut rel, mut rel_mid, mut rel_end) = (*tilt, *tilt, *tilt);
    let mut prev: Option<(i64, ImuReading)> = None;
    for &(t, r) in imu.iter().filter(|(t, _)| *t >= t0 && *t <= t1) {
        if let Some((tp, rp)) = prev {
            let omega = 0.5 * (rp.gyro_rad_s + r.gyro_rad_s);
            rel *= UnitQuaternion::from_scaled_axis(omega * ((t - tp) as f64 * 1e-9));
        }
        if t <= t_mid {
            rel_mid = rel;
        }
        rel_end = rel;
        prev = Some((t, r));
    }
    let mut psi = 0.0;
    for _ in 0..6 {
        let rz = yaw_rotation(psi);
        let chord = end.site_m - first.site_m - (rz * rel_end * lever_m - rz * tilt * lever_m);
        psi = chord.y.atan2(chord.x) - yaw_of(&rel_mid);
    }
    let dt = (t1 - t0) as f64 * 1e-9;
    let sigma = (2.0 * first.sigma_m.max() / baseline_m).max(0.02);
    Some((
        psi,
        sigma,
        Some(((end.site_m - first.site_m) / dt.max(1e-3), 0.2)),
    ))
}
