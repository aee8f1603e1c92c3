//! One capture clock for the edge agents of one process that read their inputs faster than real time (the
//! demo, `sitetwin replay --speed 0`).
//!
//! Real sensors share the world's clock: a mast's scan at 100 s reaches the hub about when the excavator's
//! frame at 100 s does. Agents reading as fast as they can do not: a sparse mast simulates or decodes in
//! a fraction of a cab LiDAR's time and runs minutes ahead, and everything downstream that relates sources
//! in time (a truck seen by one mast leaving while another still shows it loaded) sees a world no site
//! produces. A [`Lockstep`] holds each member back until every other member has reached its capture time
//! less a slack, so the slowest input sets the pace and none runs ahead of it by more than the slack.
//!
//! A member that has not started yet holds the others at its start; one that ends (is dropped) stops
//! holding anyone. Stamps more than [`UNRELATED_GAP_S`] apart are taken as different time bases (a files
//! input stamped from zero beside a bag) and not waited for.

use std::sync::{Arc, Mutex, PoisonError};
use tokio::sync::Notify;

/// A gap between two members' capture times beyond which they are not on one clock, s.
pub const UNRELATED_GAP_S: f64 = 600.0;

/// Not started: the member holds the others until its first frame.
const NOT_STARTED: i64 = i64::MIN;
/// Ended: the member holds nobody.
const ENDED: i64 = i64::MAX;

/// The shared clock; members [`Lockstep::join`] it before any of them starts.
#[derive(Debug)]
pub struct Lockstep {
    stamps_ns: Mutex<Vec<i64>>,
    moved: Notify,
    slack_ns: i64,
}

/// One agent's place on a [`Lockstep`].
#[derive(Debug)]
pub struct Member {
    clock: Arc<Lockstep>,
    index: usize,
}

impl Lockstep {
    /// A clock whose members run at most `slack_s` ahead of the slowest.
    pub fn new(slack_s: f64) -> Arc<Self> {
        Arc::new(Self {
            stamps_ns: Mutex::new(Vec::new()),
            moved: Notify::new(),
            slack_ns: (slack_s.max(0.0) * 1e9) as i64,
        })
    }

    /// A new member, holding the others at its start until its first [`Member::wait_turn`].
    pub fn join(self: &Arc<Self>) -> Member {
        let mut stamps = self.lock();
        stamps.push(NOT_STARTED);
        Member {
            clock: Arc::clone(self),
            index: stamps.len() - 1,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<i64>> {
        self.stamps_ns
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }

    /// Posts member `index` at `stamp_ns` and says whether it may go on: no other member is more than the
    /// slack behind (unrelated time bases aside).
    fn post(&self, index: usize, stamp_ns: i64) -> bool {
        let mut stamps = self.lock();
        let moved = stamps.get(index).is_some_and(|s| *s != stamp_ns);
        if let Some(s) = stamps.get_mut(index) {
            *s = stamp_ns;
        }
        let unrelated_ns = (UNRELATED_GAP_S * 1e9) as i64;
        let free = stamps.iter().all(|&s| match s {
            ENDED => true,
            NOT_STARTED => false,
            s => s.saturating_add(self.slack_ns) >= stamp_ns || stamp_ns - s > unrelated_ns,
        });
        drop(stamps);
        if moved {
            self.moved.notify_waiters();
        }
        free
    }
}

impl Member {
    /// Waits until every other member has reached `stamp_ns` less the slack; posts this member there.
    pub async fn wait_turn(&self, stamp_ns: i64) {
        loop {
            // Registered before the check, so a move between the check and the wait is not missed.
            let moved = self.clock.moved.notified();
            if self.clock.post(self.index, stamp_ns) {
                return;
            }
            moved.await;
        }
    }
    /// This member's input has ended: it holds nobody from now on (also on drop).
    pub fn leave(&self) {
        if let Some(s) = self.clock.lock().get_mut(self.index) {
            *s = ENDED;
        }
        self.clock.moved.notify_waiters();
    }
}

impl Drop for Member {
    fn drop(&mut self) {
        self.leave();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    const S: i64 = 1_000_000_000;

    #[tokio::test]
    async fn a_member_waits_for_the_slowest_and_goes_when_it_ends() {
        let clock = Lockstep::new(0.5);
        let fast = clock.join();
        let slow = clock.join();
        // Each holds the other until it starts; within the slack of each other both go.
        let started = tokio::spawn(async move {
            slow.wait_turn(10 * S).await;
            slow
        });
        tokio::time::timeout(Duration::from_secs(1), fast.wait_turn(10 * S + S / 2))
            .await
            .expect("within the slack");
        let slow = started.await.expect("task");
        // Beyond it: held until the slow member moves on.
        let held = tokio::time::timeout(Duration::from_millis(100), fast.wait_turn(12 * S)).await;
        assert!(held.is_err(), "a member 2 s ahead was not held");
        let ahead = tokio::spawn(async move {
            fast.wait_turn(12 * S).await;
            fast
        });
        slow.wait_turn(11 * S).await;
        tokio::time::sleep(Duration::from_millis(50)).await;
        assert!(!ahead.is_finished(), "released 1 s ahead of the slowest");
        slow.wait_turn(12 * S).await;
        let fast = tokio::time::timeout(Duration::from_secs(1), ahead)
            .await
            .expect("released once the slowest caught up")
            .expect("task");
        // An ended member holds nobody.
        drop(slow);
        tokio::time::timeout(Duration::from_secs(1), fast.wait_turn(100 * S))
            .await
            .expect("the only member left is free");
    }

    #[tokio::test]
    async fn a_member_not_started_holds_the_others_and_unrelated_clocks_do_not() {
        let clock = Lockstep::new(0.5);
        let first = clock.join();
        let late = clock.join();
        let held = tokio::time::timeout(Duration::from_millis(100), first.wait_turn(5 * S)).await;
        assert!(held.is_err(), "ran before the other member started");
        // A member stamped from zero beside one at a calendar time: not waited for.
        late.wait_turn(0).await;
        tokio::time::timeout(Duration::from_secs(1), first.wait_turn(1_767_225_600 * S))
            .await
            .expect("unrelated time bases");
    }
}
