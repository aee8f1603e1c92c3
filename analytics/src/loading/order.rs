//! The hub's registered clouds back in capture order across sources, for the loading analysis.
//!
//! The hub publishes each source's clouds in order, but not the sources in step: it fuses whichever
//! source's frames are queued, so when it falls behind (a replay at full speed, a burst of map updates) one
//! mast's clouds arrive up to 17 s of capture time after another's (measured on the third-party loading bag).
//! The loading analysis reads the clouds of all masts as one time series — a dump seen by one mast resets
//! what the others saw before it, the pass detector takes the estimates in turn — and fed them in arrival
//! order it merged or lost passes. [`CaptureOrder`] holds each cloud until every live source has delivered
//! one captured at least as late (a watermark, as stream processors order events by event time), then
//! releases them oldest first.
//!
//! A source is live while its newest cloud is within [`MAX_WAIT_S`] of the newest cloud of any source: a
//! mast that stops publishing holds the others back that long, no longer. A cloud older than what was
//! already released (a source that came back) is released at once; the analysis judges it as late.

use std::collections::{BTreeMap, HashMap};

/// A source whose newest cloud is this far behind the newest cloud of any source no longer holds the
/// others back, s of capture time.
pub const MAX_WAIT_S: f64 = 30.0;

/// At most this many points are held; past it the oldest clouds are released regardless (about 100 MB).
const MAX_HELD_POINTS: usize = 8_000_000;

/// A cloud waiting for its turn: source, capture time and site-frame points.
pub type HeldCloud = (String, i64, Vec<[f32; 3]>);

/// Registered clouds held until every live source has caught up with them.
#[derive(Debug, Default)]
pub struct CaptureOrder {
    /// Held clouds by (capture time, arrival number).
    held: BTreeMap<(i64, u64), HeldCloud>,
    /// Per source, the capture time of its newest cloud.
    newest: HashMap<String, i64>,
    arrivals: u64,
    held_points: usize,
    /// Capture time of the newest cloud released.
    released_ns: Option<i64>,
}

impl CaptureOrder {
    /// Takes a cloud; returns the clouds (this one or held ones) now due, oldest first.
    pub fn push(&mut self, source: &str, stamp_ns: i64, site_xyz: Vec<[f32; 3]>) -> Vec<HeldCloud> {
        let newest = self.newest.entry(source.to_string()).or_insert(stamp_ns);
        *newest = (*newest).max(stamp_ns);
        if self.released_ns.is_some_and(|r| stamp_ns < r) {
            return vec![(source.to_string(), stamp_ns, site_xyz)];
        }
        self.held_points += site_xyz.len();
        self.held.insert(
            (stamp_ns, self.arrivals),
            (source.to_string(), stamp_ns, site_xyz),
        );
        self.arrivals += 1;
        self.release(self.watermark_ns())
    }

    /// Every held cloud, oldest first (the input ended).
    pub fn drain(&mut self) -> Vec<HeldCloud> {
        self.release(i64::MAX)
    }

    /// Clouds currently held.
    #[cfg(test)]
    pub fn held(&self) -> usize {
        self.held.len()
    }

    /// The capture time up to which every live source has delivered its clouds.
    fn watermark_ns(&self) -> i64 {
        let newest = self.newest.values().copied().max().unwrap_or(i64::MIN);
        let wait_ns = (MAX_WAIT_S * 1e9) as i64;
        self.newest
            .values()
            .copied()
            .filter(|&t| t >= newest.saturating_sub(wait_ns))
            .min()
            .unwrap_or(newest)
    }

    fn release(&mut self, watermark_ns: i64) -> Vec<HeldCloud> {
        let mut due = Vec::new();
        while let Some(entry) = self.held.first_entry() {
            let over = self.held_points > MAX_HELD_POINTS;
            if entry.key().0 > watermark_ns && !over {
                break;
            }
            let cloud = entry.remove();
            self.held_points -= cloud.2.len();
            self.released_ns = self.released_ns.max(Some(cloud.1));
            due.push(cloud);
        }
        due
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    fn order(out: &[HeldCloud]) -> Vec<(String, i64)> {
        out.iter().map(|c| (c.0.clone(), c.1 / S)).collect()
    }

    #[test]
    fn a_lagging_source_is_merged_in_capture_order() {
        // Mast a delivers 0..10 s before mast b delivers any: nothing of a past b's newest is released.
        let mut o = CaptureOrder::default();
        let mut out = Vec::new();
        out.extend(o.push("b", 0, vec![[0.0; 3]]));
        for t in 1..10 {
            out.extend(o.push("a", t * S, vec![[0.0; 3]]));
        }
        assert_eq!(order(&out), [("b".to_string(), 0)]);
        for t in 1..10 {
            out.extend(o.push("b", t * S, vec![[0.0; 3]; 2]));
        }
        let times: Vec<i64> = out.iter().map(|c| c.1).collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]), "{times:?}");
        assert_eq!(out.len(), 19, "{:?}", order(&out));
        assert_eq!(o.drain().len(), 0);
        assert_eq!(o.held(), 0);
    }

    #[test]
    fn a_silent_source_holds_the_others_back_at_most_max_wait() {
        let mut o = CaptureOrder::default();
        let mut out = o.push("dead", 0, vec![]);
        let wait = MAX_WAIT_S as i64;
        for t in 1..=(wait + 5) {
            out.extend(o.push("a", t * S, vec![]));
        }
        // Once a is past 30 s, "dead" is no longer live: a's clouds flow again, up to its newest.
        assert_eq!(out.last().map(|c| c.1), Some((wait + 5) * S));
        // A cloud of "dead" older than what was released goes straight through.
        let late = o.push("dead", 2 * S, vec![]);
        assert_eq!(order(&late), [("dead".to_string(), 2)]);
    }

    #[test]
    fn the_held_points_are_bounded() {
        let mut o = CaptureOrder::default();
        o.push("b", 0, vec![]);
        let mut released = 0;
        for t in 1..20 {
            released += o
                .push("a", t * S, vec![[0.0; 3]; MAX_HELD_POINTS / 8])
                .len();
        }
        assert!(released >= 10, "{released}");
        assert!(o.held_points <= MAX_HELD_POINTS);
    }
}
