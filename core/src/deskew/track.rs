//! Timestamped poses and interpolation between them: translation linearly, rotation by SLERP
//! (Shoemake 1985; `q(s) = q₀ ⊗ Exp(s · Log(q₀⁻¹ ⊗ q₁))`, the shortest arc).

use crate::Iso3;
use nalgebra::UnitQuaternion;
use std::collections::VecDeque;

/// Pose interpolation at `s ∈ [0, 1]` from `a` (s = 0) to `b` (s = 1); `s` outside extrapolates along the
/// same screw-free path (linear translation, constant rotation rate).
pub fn interpolate(a: &Iso3, b: &Iso3, s: f64) -> Iso3 {
    let translation = a.translation.vector.lerp(&b.translation.vector, s);
    let delta = (a.rotation.inverse() * b.rotation).scaled_axis();
    let rotation = a.rotation * UnitQuaternion::from_scaled_axis(delta * s);
    Iso3::from_parts(translation.into(), rotation)
}

/// Why a track could not give a pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum TrackError {
    /// The track holds no pose.
    #[error("the pose track is empty")]
    Empty,
    /// The time is before the oldest pose.
    #[error("t = {t_ns} ns is before the track's first pose at {first_ns} ns")]
    BeforeStart {
        /// Asked time, ns.
        t_ns: i64,
        /// Oldest pose, ns.
        first_ns: i64,
    },
    /// The time is after the newest pose.
    #[error("t = {t_ns} ns is after the track's last pose at {last_ns} ns")]
    AfterEnd {
        /// Asked time, ns.
        t_ns: i64,
        /// Newest pose, ns.
        last_ns: i64,
    },
    /// A pose older than the newest was pushed.
    #[error("pose at {stamp_ns} ns is older than the track's last pose at {last_ns} ns")]
    OutOfOrder {
        /// Pushed time, ns.
        stamp_ns: i64,
        /// Newest pose, ns.
        last_ns: i64,
    },
}

/// One pose at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StampedPose {
    /// Time, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// The pose (its frames are the track's, e.g. `site_from_machine`).
    pub pose: Iso3,
}

/// A bounded, time-ordered buffer of poses answering [`PoseTrack::pose_at`] by interpolation.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseTrack {
    poses: VecDeque<StampedPose>,
    capacity: usize,
}

impl PoseTrack {
    /// An empty track keeping at most `capacity` poses (at least 2); the oldest are dropped.
    pub fn new(capacity: usize) -> Self {
        Self {
            poses: VecDeque::with_capacity(capacity.clamp(2, 1 << 16)),
            capacity: capacity.max(2),
        }
    }

    /// Appends a pose. A pose at the newest time replaces it; an older one is refused.
    pub fn push(&mut self, stamp_ns: i64, pose: Iso3) -> Result<(), TrackError> {
        if let Some(last) = self.poses.back_mut() {
            if stamp_ns < last.stamp_ns {
                return Err(TrackError::OutOfOrder {
                    stamp_ns,
                    last_ns: last.stamp_ns,
                });
            }
            if stamp_ns == last.stamp_ns {
                last.pose = pose;
                return Ok(());
            }
        }
        if self.poses.len() == self.capacity {
            self.poses.pop_front();
        }
        self.poses.push_back(StampedPose { stamp_ns, pose });
        Ok(())
    }

    /// Oldest and newest times, ns.
    pub fn span_ns(&self) -> Option<(i64, i64)> {
        Some((self.poses.front()?.stamp_ns, self.poses.back()?.stamp_ns))
    }

    /// Number of poses held.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// True when the track holds no pose.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// The newest pose.
    pub fn last(&self) -> Option<&StampedPose> {
        self.poses.back()
    }

    /// Drops every pose.
    pub fn clear(&mut self) {
        self.poses.clear();
    }

    /// The pose at `t_ns`, interpolated between the two poses around it (exact at a stored time).
    pub fn pose_at(&self, t_ns: i64) -> Result<Iso3, TrackError> {
        let (first_ns, last_ns) = self.span_ns().ok_or(TrackError::Empty)?;
        if t_ns < first_ns {
            return Err(TrackError::BeforeStart { t_ns, first_ns });
        }
        if t_ns > last_ns {
            return Err(TrackError::AfterEnd { t_ns, last_ns });
        }
        // First pose at or after t (exists: t ≤ last).
        let i = self.poses.partition_point(|p| p.stamp_ns < t_ns);
        let b = self.poses[i];
        if b.stamp_ns == t_ns || i == 0 {
            return Ok(b.pose);
        }
        let a = self.poses[i - 1];
        let s = (t_ns - a.stamp_ns) as f64 / (b.stamp_ns - a.stamp_ns) as f64;
        Ok(interpolate(&a.pose, &b.pose, s))
    }

    /// Like [`PoseTrack::pose_at`], but up to `max_ns` past the newest pose it extrapolates with the last
    /// two poses' velocity and rotation rate.
    pub fn pose_at_or_extrapolate(&self, t_ns: i64, max_ns: i64) -> Result<Iso3, TrackError> {
        match self.pose_at(t_ns) {
            Err(TrackError::AfterEnd { last_ns, .. }) if t_ns - last_ns <= max_ns => {
                let n = self.poses.len();
                let b = self.poses[n - 1];
                if n < 2 {
                    return Ok(b.pose);
                }
                let a = self.poses[n - 2];
                let s = (t_ns - a.stamp_ns) as f64 / (b.stamp_ns - a.stamp_ns) as f64;
                Ok(interpolate(&a.pose, &b.pose, s))
            }
            other => other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, Vector3};

    fn pose(t_s: f64) -> Iso3 {
        Iso3::from_parts(
            Translation3::new(2.0 * t_s, 1.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5 * t_s),
        )
    }

    #[test]
    fn interpolation_is_exact_for_constant_velocity_and_rate() {
        let mut track = PoseTrack::new(8);
        for k in 0..4 {
            track
                .push(k * 1_000_000_000, pose(k as f64))
                .expect("in order");
        }
        let mid = track.pose_at(1_250_000_000).expect("inside");
        assert!((mid.translation.vector - pose(1.25).translation.vector).norm() < 1e-12);
        assert!((mid.rotation.inverse() * pose(1.25).rotation).angle() < 1e-12);
        let ahead = track
            .pose_at_or_extrapolate(3_100_000_000, 200_000_000)
            .expect("within reach");
        assert!((ahead.translation.vector - pose(3.1).translation.vector).norm() < 1e-12);
    }

    #[test]
    fn outside_the_span_is_a_typed_outcome() {
        let mut track = PoseTrack::new(2);
        assert_eq!(track.pose_at(0), Err(TrackError::Empty));
        for k in 0..3 {
            track.push(k * 10, pose(k as f64)).expect("in order");
        }
        // Capacity 2: the pose at 0 was dropped.
        assert_eq!(track.span_ns(), Some((10, 20)));
        assert_eq!(
            track.pose_at(5),
            Err(TrackError::BeforeStart {
                t_ns: 5,
                first_ns: 10
            })
        );
        assert_eq!(
            track.pose_at_or_extrapolate(40, 10),
            Err(TrackError::AfterEnd {
                t_ns: 40,
                last_ns: 20
            })
        );
        assert_eq!(
            track.push(15, pose(0.0)),
            Err(TrackError::OutOfOrder {
                stamp_ns: 15,
                last_ns: 20
            })
        );
    }

    #[test]
    fn slerp_takes_the_short_way_across_pi() {
        let a = Iso3::rotation(Vector3::z() * 3.0);
        let b = Iso3::rotation(Vector3::z() * -3.0);
        // 3 rad and −3 rad are 0.283 rad apart through ±π.
        let mid = interpolate(&a, &b, 0.5);
        assert!((mid.rotation.angle() - std::f64::consts::PI).abs() < 1e-9);
    }
}
