//! What the hub's multi-process tests share: a free loopback port and polling for a condition.

use std::time::{Duration, Instant};

/// A TCP port free on loopback now (the router binds it next), or `fallback`.
pub fn free_port(fallback: u16) -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .unwrap_or(fallback)
}

/// Polls `done` every 10 ms until it holds (true) or `timeout` passes (false).
#[allow(dead_code)] // not every test binary polls
pub async fn wait_until(timeout: Duration, mut done: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + timeout;
    while !done() {
        if Instant::now() > deadline {
            return false;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    true
}
