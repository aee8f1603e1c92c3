//! De-skew: a moving sensor captures each point from its own pose; a frame's points are moved to where they
//! would be had they all been captured at one time (or straight into the site frame), so a moving machine
//! does not smear the map.
//!
//! Point `i`, captured at `tᵢ = stamp + Δtᵢ` in the sensor frame, goes to
//! `target_from_sensor(tᵢ) · pᵢ` with `target_from_sensor(t) = site_from_sensor(t)` ([`deskew_to_site`]) or
//! `site_from_sensor(t_ref)⁻¹ · site_from_sensor(t)` ([`deskew_to_reference`]).
//!
//! Speed: instead of a SLERP per point, `target_from_sensor` is evaluated exactly (SLERP through the pose
//! source) at knots `knot_interval_ns` apart over the frame's time span, and each point's transform is the
//! linear blend of its two knots' 3×4 matrices — two multiply-adds per matrix entry, no trigonometry, no
//! sorting needed. Blending matrices of rotations `θ` apart instead of rotating by SLERP moves a point at
//! range `r` by at most `r θ² / 8` (the chord's sagitta): at 0.5 rad/s, 5 ms knots (θ = 2.5 mrad) and 100 m,
//! 78 µm. [`deskew_exact`] does the per-point SLERP, as the reference.

use crate::{Iso3, PointCloud};

mod track;

pub use track::{interpolate, PoseTrack, StampedPose, TrackError};

/// Why a frame could not be de-skewed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DeskewError {
    /// The per-point times do not match the points.
    #[error("{points} points but {times} per-point times")]
    LengthMismatch {
        /// Points in the cloud.
        points: usize,
        /// Times given.
        times: usize,
    },
    /// A per-point time is not finite.
    #[error("point {index} has a non-finite time offset")]
    BadTime {
        /// Point index.
        index: usize,
    },
    /// The pose source had no pose for a time the frame spans.
    #[error("no sensor pose at {t_ns} ns: {reason}")]
    NoPose {
        /// The time, ns.
        t_ns: i64,
        /// Why.
        reason: TrackError,
    },
}

/// The de-skewed cloud in the site frame. `site_from_sensor_at(t_ns)` gives the sensor pose at a time
/// (e.g. `site_from_machine(t) · machine_from_sensor` from a [`PoseTrack`]).
pub fn deskew_to_site(
    cloud: &PointCloud,
    time_offset_s: &[f32],
    stamp_ns: i64,
    site_from_sensor_at: impl Fn(i64) -> Result<Iso3, TrackError>,
    knot_interval_ns: i64,
) -> Result<PointCloud, DeskewError> {
    deskew_with(
        cloud,
        time_offset_s,
        stamp_ns,
        site_from_sensor_at,
        knot_interval_ns,
    )
}

/// The de-skewed cloud in the sensor frame at `reference_ns` (usually the frame's stamp), so it can travel
/// with the single pose `site_from_sensor(reference_ns)`.
pub fn deskew_to_reference(
    cloud: &PointCloud,
    time_offset_s: &[f32],
    stamp_ns: i64,
    reference_ns: i64,
    site_from_sensor_at: impl Fn(i64) -> Result<Iso3, TrackError>,
    knot_interval_ns: i64,
) -> Result<PointCloud, DeskewError> {
    let reference_from_site = site_from_sensor_at(reference_ns)
        .map_err(|reason| DeskewError::NoPose {
            t_ns: reference_ns,
            reason,
        })?
        .inverse();
    deskew_with(
        cloud,
        time_offset_s,
        stamp_ns,
        |t| site_from_sensor_at(t).map(|p| reference_from_site * p),
        knot_interval_ns,
    )
}

/// [`deskew_to_site`] with an exact SLERP pose per point: the reference for the knot approximation.
pub fn deskew_exact(
    cloud: &PointCloud,
    time_offset_s: &[f32],
    stamp_ns: i64,
    site_from_sensor_at: impl Fn(i64) -> Result<Iso3, TrackError>,
) -> Result<PointCloud, DeskewError> {
    check_lengths(cloud, time_offset_s)?;
    let mut xyz = Vec::with_capacity(cloud.len());
    for (p, dt) in cloud.xyz.iter().zip(time_offset_s) {
        let t_ns = stamp_ns + (f64::from(*dt) * 1e9).round() as i64;
        let pose =
            site_from_sensor_at(t_ns).map_err(|reason| DeskewError::NoPose { t_ns, reason })?;
        let q = pose * nalgebra::Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
        xyz.push([q.x as f32, q.y as f32, q.z as f32]);
    }
    Ok(PointCloud {
        xyz,
        intensity: cloud.intensity.clone(),
    })
}

fn check_lengths(cloud: &PointCloud, time_offset_s: &[f32]) -> Result<(), DeskewError> {
    if cloud.len() == time_offset_s.len() {
        Ok(())
    } else {
        Err(DeskewError::LengthMismatch {
            points: cloud.len(),
            times: time_offset_s.len(),
        })
    }
}

/// A 3×4 row-major `[R | t]`.
type Affine = [f64; 12];

fn affine(iso: &Iso3) -> Affine {
    let m = iso.to_homogeneous();
    std::array::from_fn(|k| m[(k / 4, k % 4)])
}

fn deskew_with(
    cloud: &PointCloud,
    time_offset_s: &[f32],
    stamp_ns: i64,
    target_from_sensor_at: impl Fn(i64) -> Result<Iso3, TrackError>,
    knot_interval_ns: i64,
) -> Result<PointCloud, DeskewError> {
    check_lengths(cloud, time_offset_s)?;
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for (index, dt) in time_offset_s.iter().enumerate() {
        if !dt.is_finite() {
            return Err(DeskewError::BadTime { index });
        }
        lo = lo.min(*dt);
        hi = hi.max(*dt);
    }
    if cloud.is_empty() {
        return Ok(cloud.clone());
    }
    let knot_ns = knot_interval_ns.max(1);
    let t0_ns = stamp_ns + (f64::from(lo) * 1e9).floor() as i64;
    let span_ns = (f64::from(hi - lo) * 1e9).ceil() as i64;
    let n_knots = (span_ns / knot_ns + 2).clamp(2, 1 << 20) as usize;
    // Knot k at t0 + k·knot: its matrix and the step to the next one.
    let mut knots: Vec<Affine> = Vec::with_capacity(n_knots);
    for k in 0..n_knots {
        let t_ns = t0_ns + k as i64 * knot_ns;
        let pose = target_from_sensor_at(t_ns).or_else(|reason| {
            // The last knot may stick out past the frame; clamp it to the frame's last point.
            let last_ns = stamp_ns + (f64::from(hi) * 1e9).ceil() as i64;
            if t_ns > last_ns {
                target_from_sensor_at(last_ns)
            } else {
                Err(reason)
            }
            .map_err(|reason| DeskewError::NoPose { t_ns, reason })
        })?;
        knots.push(affine(&pose));
    }
    let steps: Vec<(Affine, Affine)> = knots
        .windows(2)
        .map(|w| (w[0], std::array::from_fn(|k| w[1][k] - w[0][k])))
        .collect();
    // Per point: u = (t − t0) / knot in f64 from the f32 offset.
    let scale = 1e9 / knot_ns as f64;
    let origin = (t0_ns - stamp_ns) as f64 / knot_ns as f64;
    let last = steps.len() - 1;
    let xyz = cloud
        .xyz
        .iter()
        .zip(time_offset_s)
        .map(|(p, dt)| {
            let u = (f64::from(*dt) * scale - origin).max(0.0);
            let i = (u as usize).min(last);
            let f = u - i as f64;
            let (m, d) = &steps[i];
            let (x, y, z) = (f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            let row = |r: usize| {
                let a = m[r] + f * d[r];
                let b = m[r + 1] + f * d[r + 1];
                let c = m[r + 2] + f * d[r + 2];
                let t = m[r + 3] + f * d[r + 3];
                (a * x + b * y + c * z + t) as f32
            };
            [row(0), row(4), row(8)]
        })
        .collect();
    Ok(PointCloud {
        xyz,
        intensity: cloud.intensity.clone(),
    })
}

#[cfg(test)]
mod tests;
