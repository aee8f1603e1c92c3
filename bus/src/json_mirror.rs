//! The JSON mirror: every put on a mirrored key prefix is put again, as proto3's canonical JSON
//! (`sitetwin_proto::json`), on the same key under `sitetwin/v1/<site>/json/`, for consumers without
//! protobuf. Configured per key prefix (analytics' `[json_mirror] prefixes`); a `get` on the mirrored
//! keys answers their newest JSON when the bus serves the latest values of the JSON root too.

use crate::Bus;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use zenoh::Wait;

/// The mirrored key prefixes and what the mirror put.
#[derive(Debug, Default)]
pub(crate) struct JsonMirror {
    prefixes: Vec<String>,
    /// JSON messages put.
    pub(crate) messages: AtomicU64,
    /// Messages that could not be rendered (their protobuf still went out).
    pub(crate) failures: AtomicU64,
}

impl Bus {
    /// This bus, also putting each message whose key starts with one of `prefixes` (full keys, e.g.
    /// `sitetwin/v1/demo/analytics/grading/`) as canonical JSON on its mirror key
    /// ([`sitetwin_proto::keys::json_mirror`]). No prefixes: no mirror.
    pub fn mirroring_json(mut self, prefixes: Vec<String>) -> Self {
        self.json = (!prefixes.is_empty()).then(|| {
            Arc::new(JsonMirror {
                prefixes,
                ..JsonMirror::default()
            })
        });
        self
    }

    /// JSON mirror messages put, and messages it could not render.
    pub fn json_mirror_counts(&self) -> (u64, u64) {
        self.json.as_ref().map_or((0, 0), |m| {
            (
                m.messages.load(Ordering::Relaxed),
                m.failures.load(Ordering::Relaxed),
            )
        })
    }

    /// Puts the JSON rendering of `bytes` (a `name` message put on `key`) on its mirror key, if `key` is
    /// mirrored. A message that cannot be rendered is counted and logged, never an error of the put.
    pub(crate) async fn mirror(&self, key: &str, name: &str, bytes: &[u8]) {
        let Some(mirror) = &self.json else { return };
        if !mirror.prefixes.iter().any(|p| key.starts_with(p.as_str())) {
            return;
        }
        let Some(json_key) = sitetwin_proto::keys::json_mirror(key) else {
            return;
        };
        let json = match sitetwin_proto::json::to_json(name, bytes) {
            Ok(json) => json,
            Err(e) => {
                mirror.failures.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(%key, "cannot mirror as JSON: {e}");
                return;
            }
        };
        for latest in &self.latest {
            latest.record(&json_key, &json);
        }
        let len = json.len();
        let session = self.session().clone();
        let put = crate::publish::off_worker(&json_key.clone(), move || {
            session
                .put(json_key, json)
                .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .wait()
        })
        .await;
        match put {
            Ok(()) => {
                mirror.messages.fetch_add(1, Ordering::Relaxed);
                self.count(len);
            }
            Err(e) => tracing::warn!(%key, "cannot put the JSON mirror: {e}"),
        }
    }
}
