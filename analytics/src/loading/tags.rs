//! Truck ids from tag readers (a plate camera, an RFID gate, the dispatch system) on
//! `edge/<reader>/truck_tag`: the truck found at the stand is named by the newest tag read since the
//! previous truck left and at most `[loading] tag_max_age_s` before the arrival. A tag names one truck;
//! without one, the arrival takes the next of `[trucks] ids`, or truckN. A tag read after the arrival
//! names the next truck (the arrival's events are out under the name it had).

use std::collections::VecDeque;

/// Tags kept (the newest).
const KEPT: usize = 32;

/// Tags read and not yet used, in arrival order.
#[derive(Debug, Default)]
pub(super) struct Tags {
    read: VecDeque<(i64, String)>,
}

impl Tags {
    /// A tag for `truck_id` read at `stamp_ns`.
    pub(super) fn push(&mut self, stamp_ns: i64, truck_id: &str) {
        self.read.push_back((stamp_ns, truck_id.to_string()));
        while self.read.len() > KEPT {
            self.read.pop_front();
        }
    }

    /// The id for a truck that arrived at `arrived_ns`: the newest tag read after `since_ns` (the previous
    /// departure) and within `max_age_ns` before the arrival. That tag and every older one are used up.
    pub(super) fn take_for(
        &mut self,
        arrived_ns: i64,
        since_ns: Option<i64>,
        max_age_ns: i64,
    ) -> Option<String> {
        let since = since_ns.unwrap_or(i64::MIN);
        let k = self
            .read
            .iter()
            .rposition(|(t, _)| *t > since && *t <= arrived_ns && arrived_ns - t <= max_age_ns)?;
        let (_, id) = self.read.get(k)?.clone();
        self.read.drain(..=k);
        Some(id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_newest_fresh_tag_since_the_last_departure_names_the_truck_once() {
        let s = 1_000_000_000i64;
        let mut tags = Tags::default();
        tags.push(5 * s, "old");
        tags.push(50 * s, "T-1");
        tags.push(52 * s, "T-2");
        tags.push(90 * s, "after");
        // Arrival at 60 s, the previous truck left at 10 s: the newest tag before the arrival.
        assert_eq!(
            tags.take_for(60 * s, Some(10 * s), 300 * s).as_deref(),
            Some("T-2")
        );
        // Used up, with the older ones: the next arrival takes the tag read after this one.
        assert_eq!(
            tags.take_for(95 * s, Some(70 * s), 300 * s).as_deref(),
            Some("after")
        );
        assert_eq!(tags.take_for(200 * s, Some(100 * s), 300 * s), None);
        // Too old, or before the previous departure: no name.
        tags.push(300 * s, "stale");
        assert_eq!(tags.take_for(700 * s, None, 300 * s), None);
        assert_eq!(tags.take_for(400 * s, Some(350 * s), 300 * s), None);
        assert_eq!(
            tags.take_for(400 * s, None, 300 * s).as_deref(),
            Some("stale")
        );
    }
}
