//! Sizing zenoh's receive pool for a process that hosts several sessions.
//!
//! Zenoh's `rx` runtime (2 threads unless `ZENOH_RUNTIME` says otherwise) reads every link of every
//! session in the process. Delivering into a full subscriber queue, or forwarding under `Block` into a
//! full transmit queue (in a router), parks the reading thread: that is zenoh's back-pressure. A process
//! that hosts the whole pipeline — a router, and client sessions for the edges, the hub and analytics —
//! has two link ends per session, and with fewer threads than that, two busy consumers can park every
//! thread, including the ones that read the links that would drain them. One thread per link end, plus
//! spare, makes that impossible; separate processes (a real site) each have their own pool.

use std::sync::atomic::{AtomicUsize, Ordering};

/// Sessions the pool was sized for by [`size_rx_pool`] (0: not sized by us).
static SIZED_FOR: AtomicUsize = AtomicUsize::new(0);

/// Receive threads a process with `sessions` client sessions and their router needs.
pub fn rx_threads_for(sessions: usize) -> usize {
    2 * sessions + 2
}

/// Sets `ZENOH_RUNTIME` so zenoh's receive pool has [`rx_threads_for`]`(sessions)` threads, unless the
/// variable is already set (the user's choice wins). Call before the first Zenoh session of the process
/// exists (the pool is built on first use) and before other threads read the environment.
pub fn size_rx_pool(sessions: usize) {
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        SIZED_FOR.store(sessions, Ordering::Relaxed);
        std::env::set_var(
            "ZENOH_RUNTIME",
            format!("(rx: (worker_threads: {}))", rx_threads_for(sessions)),
        );
    }
}

/// Warns when this process sized the pool for fewer sessions than it is about to open.
pub fn check_rx_pool(sessions: usize) {
    let sized_for = SIZED_FOR.load(Ordering::Relaxed);
    if sized_for > 0 && sessions > sized_for {
        tracing::warn!(
            sessions,
            sized_for,
            "zenoh's receive pool is sized for fewer sessions than this process opens; set \
             ZENOH_RUNTIME='(rx: (worker_threads: {}))'",
            rx_threads_for(sessions)
        );
    }
}
