//! Notifications to site managers when a column's schedule status changes (`[notify]` of the analytics
//! config, see `deploy/analytics.toml`).
//!
//! The column analysis hands over a [`Notice`] per status change; [`Notifier::notify`] never blocks: it
//! decides at once whether the notice is sent ([`dedupe`]) and queues it to a task on the tokio runtime,
//! which delivers it on every configured channel and reports one [`NotificationRow`] per channel and
//! target (the `notifications` table, docs/tables.md).
//!
//! - **Which notices.** `ahead` and `behind`, and `complete` when `on_complete` is set. One notification per
//!   column per status change, and the same (column, status) not again within `suppression_window_s` of
//!   *scan* time (`scan_ns`), so a replay faster than real time behaves as live.
//! - **E-mail** (`[notify.smtp]`): one message per notice to every `to` address in one SMTP transaction,
//!   so one row whose `recipient` lists them all (`a@x, b@y`). STARTTLS, implicit TLS (rustls, ring) or
//!   plain for a local relay.
//! - **Webhooks** (`[[notify.webhooks]]`): a JSON POST
//!   `{"type": "column.status_changed", "timestamp": <scan time, RFC 3339>, "data": {…}}` signed per
//!   Standard Webhooks ([`sign`]): `webhook-id` (the same on every retry), `webhook-timestamp` and
//!   `webhook-signature`, recomputed for each attempt. An SMS gateway is just a webhook target: point a
//!   webhook at the gateway's (or a small relay's) HTTP endpoint and let it turn `data.subject` into a text.
//! - **Log.** With neither configured, each notice is logged (`tracing::info!`) where it would go, and its
//!   row has channel `log`, recipient `log`, `delivered` true (the log line is the delivery: rows with
//!   channel `log` reached no person) and one attempt.
//! - **Retries** ([`retry`]): up to `max_attempts` tries, waiting `backoff_initial_s` doubling up to
//!   `backoff_max_s` between them, each try bounded by `timeout_s`. A timeout, a connection error, an SMTP
//!   4xx reply, and HTTP 408, 429 and 5xx are retried; an SMTP 5xx reply and any other non-2xx HTTP status
//!   (a wrong URL, a rejected signature) are permanent and end the delivery at once. `Retry-After` is not
//!   read. Every attempt is logged with channel, recipient, column, attempt and error.
//!
//! ```no_run
//! # async fn demo() -> Result<(), sitetwin_analytics::notify::NotifyError> {
//! use sitetwin_analytics::notify::{Notice, Notifier, NotifyConfig};
//! let mut notifier = Notifier::start(NotifyConfig::default())?;
//! notifier.notify(Notice {
//!     site: "demo".into(),
//!     column_id: "C-12".into(),
//!     global_id: "2O2Fr$t4X7Zf8NOew3FLOH".into(),
//!     status: "behind".into(),
//!     previous_status: Some("on_schedule".into()),
//!     scan_ns: 1_700_000_000_000_000_000,
//!     arrived_ns: 1_700_000_000_500_000_000,
//!     subject: "Column C-12 is behind schedule".into(),
//!     body: "C-12 is at 1.2 m of 3.0 m; the plan says 80 %.".into(),
//!     details: serde_json::json!({"height_m": 1.2, "planned_percent": 80.0}),
//! });
//! let rows = notifier.finish().await;
//! println!("{} deliveries", rows.len());
//! # Ok(()) }
//! ```

pub mod config;
#[cfg(test)]
mod config_tests;
pub mod dedupe;
mod email;
mod notifier;
pub mod retry;
pub mod sign;
mod webhook;

pub use crate::tables::NotificationRow;
pub use config::{NotifyConfig, Secret, SmtpConfig, SmtpSecurity, WebhookConfig};
pub use notifier::Notifier;

/// What the column analysis hands over when a column's status changes.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Notice {
    /// Site name.
    pub site: String,
    /// Column id (the schedule's name for it).
    pub column_id: String,
    /// IFC GlobalId of the column.
    pub global_id: String,
    /// New status: `not_started`, `on_schedule`, `ahead`, `behind` or `complete`.
    pub status: String,
    /// Status before the change (none for the first measurement).
    pub previous_status: Option<String>,
    /// Capture time of the scan that caused the change, ns since the Unix epoch.
    pub scan_ns: i64,
    /// When analytics received that scan (wall clock), ns since the Unix epoch: latency is measured from it.
    pub arrived_ns: i64,
    /// One-line summary (e-mail subject).
    pub subject: String,
    /// Plain-text message (e-mail body).
    pub body: String,
    /// Figures behind the status (`height_m`, `planned_percent`, …), passed to webhooks as they are.
    pub details: serde_json::Value,
}

/// Why notifications could not start.
#[derive(Debug, thiserror::Error)]
pub enum NotifyError {
    /// A `[notify]` key is wrong.
    #[error("[notify] {key}: {reason}")]
    Config {
        /// The key, e.g. `smtp.from` or `webhooks[0].secret`.
        key: String,
        /// What is wrong and what is expected.
        reason: String,
    },
    /// `Notifier::start` was called outside a tokio runtime.
    #[error("notifications need a tokio runtime: {0}")]
    NoRuntime(String),
}

impl NotifyError {
    fn config(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Config {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// Wall-clock time, ns since the Unix epoch (0 before it; saturating far after).
pub(crate) fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}
