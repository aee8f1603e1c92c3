//! The latest message put on each key under a prefix, answered to `get`s: how a client that joins late gets
//! a service's current values (the newest grading sample per design and machine, each truck's state, each
//! column's progress) without waiting for their next change.
//!
//! A plain queryable rather than zenoh's advanced publisher with history (zenoh-ext): it needs no extra
//! feature or subscriber-side protocol, any zenoh client in any language can ask with a `get`, and one
//! message per key is the state a late joiner wants.

use crate::{Bus, BusError};
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use zenoh::key_expr::KeyExpr;

/// The newest payload per key under a prefix.
#[derive(Debug, Clone, Default)]
pub(crate) struct Latest {
    prefix: String,
    values: Arc<Mutex<BTreeMap<String, Vec<u8>>>>,
}

impl Latest {
    fn new(prefix: &str) -> Self {
        Self {
            prefix: prefix.to_string(),
            values: Arc::default(),
        }
    }

    /// Keeps `payload` as the newest on `key` when `key` is under the prefix.
    pub(crate) fn record(&self, key: &str, payload: &[u8]) {
        if key.starts_with(&self.prefix) {
            if let Ok(mut values) = self.values.lock() {
                values.insert(key.to_string(), payload.to_vec());
            }
        }
    }

    /// The kept `(key, payload)`s whose key intersects `wanted`.
    fn matching(&self, wanted: &KeyExpr<'_>) -> Vec<(String, Vec<u8>)> {
        let Ok(values) = self.values.lock() else {
            return Vec::new();
        };
        values
            .iter()
            .filter(|(k, _)| KeyExpr::try_from(k.as_str()).is_ok_and(|k| k.intersects(wanted)))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect()
    }
}

impl Bus {
    /// This bus, keeping the newest payload of every put under `prefix` (e.g. `sitetwin/v1/<site>/analytics/`)
    /// and answering `get`s on `<prefix>**` with them, one reply per key, for as long as the session lives.
    pub async fn serving_latest(mut self, prefix: &str) -> Result<Self, BusError> {
        let latest = Latest::new(prefix);
        let queryable = self.queryable(&format!("{prefix}**")).await?;
        let answering = latest.clone();
        let bus = self.clone();
        tokio::spawn(async move {
            while let Ok(query) = queryable.recv_async().await {
                for (key, payload) in answering.matching(query.key_expr()) {
                    let len = payload.len();
                    if let Err(e) = query.reply(key.as_str(), payload).await {
                        tracing::debug!(%key, "cannot answer a latest-value query: {e}");
                        break;
                    }
                    bus.count(len);
                }
            }
        });
        self.latest.push(latest);
        Ok(self)
    }
}
