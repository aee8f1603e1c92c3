//! sitetwin's Zenoh layer.
//!
//! - [`ZenohConfig`]: the `[zenoh]` table every service's TOML config shares (mode, endpoints, an optional
//!   full zenohd-style JSON5 file), turned into a `zenoh::Config` with multicast scouting off by default.
//! - [`Qos`]: what a topic needs from the network; [`Bus`] publishes contract messages with it and counts
//!   bytes on the wire.
//! - Queries: [`Bus::queryable`] with [`Bus::reply`] / [`Bus::reply_err`] for a service answering requests,
//!   [`Bus::get`] for a client gathering typed [`Reply`]s.
//!
//! Key strings come from `sitetwin_proto::keys`; this crate never builds one.

mod config;
mod json_mirror;
mod latest;
mod link;
mod publish;
mod query;
mod rx_pool;

pub use config::{Mode, ZenohConfig, DEFAULT_ROUTER};
pub use link::{LinkWatch, POLL as LINK_POLL};
pub use publish::{Bus, Qos, TypedPublisher};
pub use query::{Reply, QUERY_QUEUE};
pub use rx_pool::{check_rx_pool, rx_threads_for, size_rx_pool};

/// Wall clock, ns since the Unix epoch (0 if the clock is before it). Used for `Health.stamp_ns` and
/// publish-to-receive latency, which assume synchronised clocks across machines.
pub fn unix_now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64)
}

/// What can go wrong talking to Zenoh.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The Zenoh configuration is invalid.
    #[error("invalid zenoh configuration ({what}): {reason}")]
    Config {
        /// Which setting.
        what: String,
        /// What Zenoh said.
        reason: String,
    },
    /// Opening the session failed (e.g. no router reachable in client mode).
    #[error("cannot open zenoh session: {0}")]
    Open(String),
    /// Declaring or using a publisher/subscriber failed.
    #[error("zenoh {op} on `{key}` failed: {reason}")]
    Io {
        /// Operation.
        op: &'static str,
        /// Key expression.
        key: String,
        /// What Zenoh said.
        reason: String,
    },
    /// A key could not be built.
    #[error(transparent)]
    Key(#[from] sitetwin_proto::keys::KeyError),
}
