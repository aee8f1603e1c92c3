//! Time series of poses and joint angles read from a bag or a live stream, sampled at a cloud's
//! capture time.

use super::joint_map::{JointMap, MissingJoints};
use sitetwin_core::machine::JOINT_NAMES;
use sitetwin_core::Iso3;

/// How far past its first or last sample a track still answers (the nearest sample), ns.
/// A pose topic at 10 Hz leaves up to 100 ms between samples; clouds at the very start or end
/// of a bag get the nearest pose within this span rather than none.
pub const MAX_HOLD_NS: i64 = 200_000_000;

/// Timestamped poses, sorted by time.
#[derive(Debug, Clone, Default)]
pub struct PoseTrack {
    samples: Vec<(i64, Iso3)>,
}

impl PoseTrack {
    /// Adds a sample; samples may arrive out of order.
    pub fn push(&mut self, stamp_ns: i64, pose: Iso3) {
        self.samples.push((stamp_ns, pose));
    }

    /// Sorts the samples (call once after the last push).
    pub fn finish(&mut self) {
        self.samples.sort_by_key(|(t, _)| *t);
        self.samples.dedup_by_key(|(t, _)| *t);
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// True without samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The newest sample's stamp.
    pub fn last_stamp_ns(&self) -> Option<i64> {
        self.samples.last().map(|(t, _)| *t)
    }

    /// Drops samples older than `stamp_ns` except the newest of them, which still brackets a
    /// time at or after `stamp_ns` (a live source's memory bound).
    pub fn forget_before(&mut self, stamp_ns: i64) {
        let older = self.samples.partition_point(|(t, _)| *t < stamp_ns);
        self.samples.drain(..older.saturating_sub(1));
    }

    /// The pose at `stamp_ns`: translation interpolated linearly and rotation by SLERP between the
    /// two samples around it; the nearest end sample within [`MAX_HOLD_NS`] outside them.
    pub fn at(&self, stamp_ns: i64) -> Option<Iso3> {
        let i = self.samples.partition_point(|(t, _)| *t <= stamp_ns);
        match (
            i.checked_sub(1).map(|k| self.samples[k]),
            self.samples.get(i),
        ) {
            (Some((t0, p0)), Some(&(t1, p1))) => {
                let u = (stamp_ns - t0) as f64 / (t1 - t0) as f64;
                Some(p0.lerp_slerp(&p1, u))
            }
            (Some((t0, p0)), None) if stamp_ns - t0 <= MAX_HOLD_NS => Some(p0),
            (None, Some(&(t1, p1))) if t1 - stamp_ns <= MAX_HOLD_NS => Some(p1),
            _ => None,
        }
    }
}

/// Timestamped swing, boom, arm and bucket readings, sorted by time; each message's joints are found by
/// the machine's [`JointMap`].
#[derive(Debug, Clone, Default)]
pub struct JointTrack {
    map: JointMap,
    samples: Vec<(i64, Vec<f64>)>,
}

impl JointTrack {
    /// An empty track reading messages through `map`.
    pub fn new(map: JointMap) -> Self {
        Self {
            map,
            samples: Vec::new(),
        }
    }

    /// Adds a `JointState` (joints matched by the map's names, in any order, others ignored); a
    /// message that lacks a mapped joint adds nothing and is the error.
    pub fn push(
        &mut self,
        stamp_ns: i64,
        names: &[String],
        positions_rad: &[f64],
    ) -> Result<(), MissingJoints> {
        let q = self.map.pick(names, positions_rad)?;
        self.samples.push((stamp_ns, q.to_vec()));
        Ok(())
    }

    /// Sorts the samples (call once after the last push).
    pub fn finish(&mut self) {
        self.samples.sort_by_key(|(t, _)| *t);
    }

    /// True without samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Drops readings older than `stamp_ns` except the newest of them (see
    /// [`PoseTrack::forget_before`]).
    pub fn forget_before(&mut self, stamp_ns: i64) {
        let older = self.samples.partition_point(|(t, _)| *t < stamp_ns);
        self.samples.drain(..older.saturating_sub(1));
    }

    /// Joint names and angles at `stamp_ns`, interpolated linearly between the readings around
    /// it (the nearest within [`MAX_HOLD_NS`] outside them); empty when there is none.
    pub fn at(&self, stamp_ns: i64) -> Vec<(String, f64)> {
        let i = self.samples.partition_point(|(t, _)| *t <= stamp_ns);
        let values: Option<Vec<f64>> = match (
            i.checked_sub(1).map(|k| &self.samples[k]),
            self.samples.get(i),
        ) {
            (Some((t0, q0)), Some((t1, q1))) => {
                let u = (stamp_ns - t0) as f64 / (t1 - t0) as f64;
                Some(q0.iter().zip(q1).map(|(a, b)| a + u * (b - a)).collect())
            }
            (Some((t0, q0)), None) if stamp_ns - t0 <= MAX_HOLD_NS => Some(q0.clone()),
            (None, Some((t1, q1))) if t1 - stamp_ns <= MAX_HOLD_NS => Some(q1.clone()),
            _ => None,
        };
        values.map_or_else(Vec::new, |v| {
            JOINT_NAMES.iter().map(|n| n.to_string()).zip(v).collect()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn poses_interpolate_with_slerp_and_hold_briefly_at_the_ends() {
        let mut track = PoseTrack::default();
        track.push(
            2_000_000_000,
            Iso3::new(Vector3::new(2.0, 0.0, 0.0), Vector3::z() * 1.0),
        );
        track.push(1_000_000_000, Iso3::new(Vector3::zeros(), Vector3::zeros()));
        track.finish();
        let mid = track.at(1_500_000_000).expect("inside");
        assert!((mid.translation.vector - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((mid.rotation.angle() - 0.5).abs() < 1e-12);
        assert!(track.at(2_100_000_000).is_some());
        assert!(track.at(2_300_000_000).is_none());
        assert!(track.at(700_000_000).is_none());
        track.forget_before(1_900_000_000);
        assert_eq!(
            track.len(),
            2,
            "the sample before the cut still brackets it"
        );
        track.forget_before(2_500_000_000);
        assert_eq!(track.len(), 1);
        assert_eq!(track.last_stamp_ns(), Some(2_000_000_000));
    }

    #[test]
    fn joints_interpolate_by_name() {
        let mut track = JointTrack::default();
        let names: Vec<String> = JOINT_NAMES.iter().map(|n| n.to_string()).collect();
        assert!(track.push(0, &names, &[0.0, 1.0, 2.0, 3.0]).is_ok());
        let reversed: Vec<String> = names.iter().rev().cloned().collect();
        assert!(track.push(100, &reversed, &[5.0, 4.0, 3.0, 2.0]).is_ok());
        assert!(track.push(200, &names[..1], &[5.0]).is_err());
        track.finish();
        let at: Vec<f64> = track.at(50).into_iter().map(|(_, q)| q).collect();
        assert_eq!(at, [1.0, 2.0, 3.0, 4.0]);
        assert_eq!(track.at(50)[0].0, "swing");
    }
}
