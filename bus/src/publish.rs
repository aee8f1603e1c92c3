//! Typed publishing of contract messages with explicit QoS, and raw subscriptions.

use crate::link::LinkWatch;
use crate::{BusError, Mode, ZenohConfig};
use sitetwin_proto::WireMessage;
use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::Sample;
use zenoh::Wait;

/// What a topic needs from the network.
///
/// Everything is reliable with `CongestionControl::Block`: under `Drop`, large messages are silently lost
/// when queues fill (rmw_zenoh #543/#696); blocking turns congestion into back-pressure instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Zenoh priority: poses and joints overtake clouds.
    pub priority: Priority,
    /// Send without batching (small, latency-sensitive messages).
    pub express: bool,
}

impl Qos {
    /// Point clouds and map tiles: bulk data.
    pub const BULK: Qos = Qos {
        priority: Priority::Data,
        express: false,
    };
    /// Poses and joint states: small and urgent.
    pub const STATE: Qos = Qos {
        priority: Priority::InteractiveHigh,
        express: true,
    };
    /// Health and statistics.
    pub const HEALTH: Qos = Qos {
        priority: Priority::DataLow,
        express: false,
    };
}

/// A Zenoh session with byte counters and a watch on its router link.
///
/// Every put runs on Tokio's blocking pool, never on an async worker: zenoh 1.x resolves a put
/// synchronously, and under `CongestionControl::Block` it parks the calling thread until the link has
/// room. On an async worker that park starves whatever shares the worker — in one process, the very
/// consumers (hub, analytics) whose progress would make the room (ARCHITECTURE.md, "Back-pressure").
#[derive(Clone)]
pub struct Bus {
    session: zenoh::Session,
    bytes_out: Arc<AtomicU64>,
    messages_out: Arc<AtomicU64>,
    link: LinkWatch,
    /// Set by [`Bus::serving_latest`]: the newest payload per key under each prefix served.
    pub(crate) latest: Vec<crate::latest::Latest>,
    /// Set by [`Bus::mirroring_json`].
    pub(crate) json: Option<Arc<crate::json_mirror::JsonMirror>>,
}

/// Capacity of a subscriber's queue; when it is full Zenoh stops reading the link (back-pressure).
pub const SUBSCRIBER_QUEUE: usize = 1024;

impl Bus {
    /// Opens a session from a service config; a client's link to its router is watched.
    pub async fn open(config: &ZenohConfig) -> Result<Self, BusError> {
        let session = config.open().await?;
        let link = match config.mode {
            Mode::Client => LinkWatch::spawn(session.clone()),
            Mode::Peer | Mode::Router => LinkWatch::none(),
        };
        Ok(Self {
            link,
            ..Self::from_session(session)
        })
    }

    /// Wraps an open session (its link is not watched).
    pub fn from_session(session: zenoh::Session) -> Self {
        Self {
            session,
            bytes_out: Arc::default(),
            messages_out: Arc::default(),
            link: LinkWatch::none(),
            latest: Vec::new(),
            json: None,
        }
    }

    /// The watch on this session's router link: closures, reopens.
    pub fn link(&self) -> &LinkWatch {
        &self.link
    }

    /// The underlying session.
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// Encoded bytes put by this bus so far.
    pub fn bytes_out(&self) -> u64 {
        self.bytes_out.load(Ordering::Relaxed)
    }

    /// Messages put by this bus so far.
    pub fn messages_out(&self) -> u64 {
        self.messages_out.load(Ordering::Relaxed)
    }

    /// Declares a publisher of `M` on `key` with `qos`.
    pub async fn publisher<M: WireMessage>(
        &self,
        key: String,
        qos: Qos,
    ) -> Result<TypedPublisher<M>, BusError> {
        let inner = self
            .session
            .declare_publisher(key.clone())
            .congestion_control(CongestionControl::Block)
            .priority(qos.priority)
            .express(qos.express)
            .await
            .map_err(|e| BusError::Io {
                op: "declare_publisher",
                key,
                reason: e.to_string(),
            })?;
        Ok(TypedPublisher {
            inner: Arc::new(inner),
            bus: self.clone(),
            _message: PhantomData,
        })
    }

    /// Puts one message on a key without declaring a publisher (for keys that vary, like map tiles).
    pub async fn put<M: WireMessage>(
        &self,
        key: &str,
        msg: &M,
        qos: Qos,
    ) -> Result<usize, BusError> {
        let bytes = msg.encode();
        let len = bytes.len();
        for latest in &self.latest {
            latest.record(key, &bytes);
        }
        let mirrored = self.json.is_some().then(|| bytes.clone());
        let session = self.session.clone();
        let owned_key = key.to_string();
        off_worker(key, move || {
            session
                .put(owned_key, bytes)
                .congestion_control(CongestionControl::Block)
                .priority(qos.priority)
                .express(qos.express)
                .wait()
        })
        .await?;
        self.count(len);
        if let Some(bytes) = mirrored {
            self.mirror(key, M::NAME, &bytes).await;
        }
        Ok(len)
    }

    /// Subscribes to `key` (wildcards allowed); samples queue in a bounded FIFO.
    pub async fn subscribe(
        &self,
        key: &str,
    ) -> Result<Subscriber<FifoChannelHandler<Sample>>, BusError> {
        self.session
            .declare_subscriber(key)
            .with(FifoChannel::new(SUBSCRIBER_QUEUE))
            .await
            .map_err(|e| BusError::Io {
                op: "declare_subscriber",
                key: key.to_string(),
                reason: e.to_string(),
            })
    }

    /// Closes the session, flushing what was put.
    pub async fn close(&self) -> Result<(), BusError> {
        self.session.close().await.map_err(|e| BusError::Io {
            op: "close",
            key: String::new(),
            reason: e.to_string(),
        })
    }

    pub(crate) fn count(&self, bytes: usize) {
        self.bytes_out.fetch_add(bytes as u64, Ordering::Relaxed);
        self.messages_out.fetch_add(1, Ordering::Relaxed);
    }
}

/// Runs a (possibly blocking) Zenoh put on Tokio's blocking pool and waits for it asynchronously. The
/// caller awaits each put before the next, so one task's puts keep their order.
pub(crate) async fn off_worker(
    key: &str,
    put: impl FnOnce() -> zenoh::Result<()> + Send + 'static,
) -> Result<(), BusError> {
    let io = |reason: String| BusError::Io {
        op: "put",
        key: key.to_string(),
        reason,
    };
    tokio::task::spawn_blocking(put)
        .await
        .map_err(|e| io(format!("put task failed: {e}")))?
        .map_err(|e| io(e.to_string()))
}

/// A publisher of one message type.
pub struct TypedPublisher<M> {
    inner: Arc<Publisher<'static>>,
    bus: Bus,
    _message: PhantomData<fn(&M)>,
}

impl<M: WireMessage> TypedPublisher<M> {
    /// Encodes and puts `msg`; returns the encoded size. Blocks (asynchronously) under congestion.
    pub async fn put(&self, msg: &M) -> Result<usize, BusError> {
        let bytes = msg.encode();
        let len = bytes.len();
        for latest in &self.bus.latest {
            latest.record(self.inner.key_expr().as_str(), &bytes);
        }
        let mirrored = self.bus.json.is_some().then(|| bytes.clone());
        let publisher = Arc::clone(&self.inner);
        off_worker(self.inner.key_expr().as_str(), move || {
            publisher.put(bytes).wait()
        })
        .await?;
        self.bus.count(len);
        if let Some(bytes) = mirrored {
            self.bus
                .mirror(self.inner.key_expr().as_str(), M::NAME, &bytes)
                .await;
        }
        Ok(len)
    }

    /// Whether a subscriber matches the publisher's key now (false when the status cannot be read).
    pub async fn has_subscribers(&self) -> bool {
        matches!(self.inner.matching_status().await, Ok(s) if s.matching())
    }

    /// Waits until at least one subscriber matches, up to `timeout`; true if one does.
    pub async fn wait_for_subscribers(&self, timeout: Duration) -> bool {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            if matches!(self.inner.matching_status().await, Ok(s) if s.matching()) {
                return true;
            }
            if tokio::time::Instant::now() >= deadline {
                return false;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
}
