//! Watching a client session's link to its router: a closed transport and the reopened one are counted,
//! and services that must re-send state after an outage wait on [`LinkWatch::reopened`].
//!
//! Zenoh reconnects a client by itself and re-declares its subscribers, publishers and queryables on the
//! new transport, but what was queued on the old one is gone: a service that keeps state others rely on
//! (the hub's acknowledgements, the tiles analytics mirrors) re-publishes it once the link is back.
//!
//! The watch polls the session's router list (stable API) every [`POLL`]. An outage shorter than that
//! can go unseen; the store-and-forward acknowledgements cover what it loses either way.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;

/// How often the router list is read.
pub const POLL: Duration = Duration::from_millis(50);

/// Counters of one session's link to its routers.
#[derive(Debug, Default)]
pub struct LinkCounters {
    /// Times the session lost its last router.
    pub closures: AtomicU64,
    /// Times it found one again after losing it.
    pub reopens: AtomicU64,
}

/// A handle on the watch of a session's link.
#[derive(Clone)]
pub struct LinkWatch {
    counters: Arc<LinkCounters>,
    /// Kept here as well as in the polling task, so receivers never see it closed.
    reopened: Arc<watch::Sender<u64>>,
}

impl LinkWatch {
    /// A watch that never sees an event (routers and peer sessions, which have no single router link).
    pub(crate) fn none() -> Self {
        Self {
            counters: Arc::default(),
            reopened: Arc::new(watch::Sender::new(0)),
        }
    }

    /// Starts polling `session` on the current Tokio runtime until it closes.
    pub(crate) fn spawn(session: zenoh::Session) -> Self {
        let counters = Arc::new(LinkCounters::default());
        let reopened = Arc::new(watch::Sender::new(0));
        let tx = Arc::clone(&reopened);
        let task_counters = Arc::clone(&counters);
        tokio::spawn(async move {
            let mut up = has_router(&session).await;
            // The first link is no reopen: a client may come up before its router.
            let mut ever_up = up;
            let mut ticker = tokio::time::interval(POLL);
            ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
            while !session.is_closed() {
                ticker.tick().await;
                let now_up = has_router(&session).await;
                if session.is_closed() {
                    break; // closing our own session drops its links: no outage
                }
                match (up, now_up) {
                    (true, false) => {
                        task_counters.closures.fetch_add(1, Ordering::Relaxed);
                        tracing::warn!(zid = %session.zid(), "lost the link to the router; zenoh reconnects");
                    }
                    (false, true) if !ever_up => ever_up = true,
                    (false, true) => {
                        let n = task_counters.reopens.fetch_add(1, Ordering::Relaxed) + 1;
                        tracing::info!(zid = %session.zid(), reopens = n, "link to the router is back");
                        tx.send_replace(n);
                    }
                    _ => {}
                }
                up = now_up;
            }
        });
        Self { counters, reopened }
    }

    /// Closures seen so far.
    pub fn closures(&self) -> u64 {
        self.counters.closures.load(Ordering::Relaxed)
    }

    /// Reopens seen so far.
    pub fn reopens(&self) -> u64 {
        self.counters.reopens.load(Ordering::Relaxed)
    }

    /// The counters as Health gauges: `transport_closures`, `transport_reopens`.
    pub fn gauges(&self) -> [(String, f64); 2] {
        [
            ("transport_closures".to_string(), self.closures() as f64),
            ("transport_reopens".to_string(), self.reopens() as f64),
        ]
    }

    /// A receiver that changes each time the link comes back (its value: reopens so far).
    pub fn reopened(&self) -> watch::Receiver<u64> {
        self.reopened.subscribe()
    }
}

async fn has_router(session: &zenoh::Session) -> bool {
    session.info().routers_zid().await.next().is_some()
}
