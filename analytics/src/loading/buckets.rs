//! Where the buckets were, by capture time, for gating the clouds that see a truck's vessel.
//!
//! Joint states come straight from the edges, the clouds they gate from the hub after fusion: on a busy
//! hub (a replay at full speed, a burst of map updates) the joints run ahead of the clouds by however
//! much the hub lags, tens of seconds. So the memory is measured from the newest cloud gated, not from
//! the newest joint state; a joint state kept only by the time of joints would be gone by the time the
//! cloud captured beside it arrives, and the bucket over the vessel would be counted as load.

use std::collections::VecDeque;

/// Bucket tips kept behind the newest gated cloud's capture time, s.
const MEMORY_S: f64 = 30.0;

/// At most this many bucket tips are kept whatever the clouds' lag (10 min of joint states at 50 Hz).
const MAX_TIPS: usize = 30_000;

/// Bucket tips in the site frame by capture time, in arrival order.
#[derive(Debug, Default)]
pub struct Buckets {
    tips: VecDeque<(i64, [f64; 3])>,
}

impl Buckets {
    /// Remembers the bucket tip of a joint state.
    pub fn push(&mut self, stamp_ns: i64, tip_site_m: [f64; 3]) {
        self.tips.push_back((stamp_ns, tip_site_m));
        while self.tips.len() > MAX_TIPS {
            self.tips.pop_front();
        }
    }

    /// Forgets the tips too old for a cloud captured at `cloud_ns` or later.
    pub fn forget_before_cloud(&mut self, cloud_ns: i64) {
        let oldest = cloud_ns.saturating_sub((MEMORY_S * 1e9) as i64);
        while self.tips.front().is_some_and(|b| b.0 < oldest) {
            self.tips.pop_front();
        }
    }

    /// The tips within `gate_ns` of `stamp_ns`.
    pub fn near(&self, stamp_ns: i64, gate_ns: i64) -> impl Iterator<Item = &[f64; 3]> {
        self.tips
            .iter()
            .filter(move |(t, _)| (t - stamp_ns).abs() <= gate_ns)
            .map(|(_, tip)| tip)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    #[test]
    fn joints_far_ahead_of_the_clouds_still_gate_them() {
        // Regression: the tips were kept 30 s behind the newest joint state, so with the joints 40 s
        // ahead of the clouds (a lagging hub) no cloud was ever gated.
        let mut buckets = Buckets::default();
        for k in 0..(60 * 20) {
            buckets.push(k * S / 20, [k as f64, 0.0, 0.0]);
        }
        for cloud_s in [5, 10, 20] {
            buckets.forget_before_cloud(cloud_s * S);
            let near: Vec<_> = buckets.near(cloud_s * S, S / 10).collect();
            assert_eq!(near.len(), 5, "cloud at {cloud_s} s");
            assert_eq!(near[2][0], (cloud_s * 20) as f64);
        }
    }

    #[test]
    fn tips_are_forgotten_behind_the_clouds_and_bounded_without_them() {
        let mut buckets = Buckets::default();
        for k in 0..100 {
            buckets.push(k * S, [0.0; 3]);
        }
        buckets.forget_before_cloud(50 * S);
        assert_eq!(buckets.tips.front().map(|t| t.0), Some(20 * S));
        assert_eq!(buckets.near(0, S).count(), 0);
        for k in 0..(MAX_TIPS as i64 + 10) {
            buckets.push(100 * S + k, [0.0; 3]);
        }
        assert_eq!(buckets.tips.len(), MAX_TIPS);
    }
}
