//! HTTP webhooks: the notice as JSON, POSTed with Standard Webhooks signature headers (ureq, rustls with
//! ring, on tokio's blocking pool).

use super::config::WebhookConfig;
use super::retry::{http_status_retryable, AttemptError};
use super::{email::error_chain, sign, Notice, NotifyError};
use std::sync::Arc;

/// The event type of every payload.
pub(crate) const EVENT_TYPE: &str = "column.status_changed";

/// One webhook target.
pub(crate) struct Hook {
    /// Its configured name (the rows' recipient).
    pub(crate) name: String,
    url: String,
    key: Vec<u8>,
    agent: ureq::Agent,
}

impl Hook {
    /// The target `config` (reads `secret_env`), each request bounded by `timeout_s`.
    pub(crate) fn new(
        config: &WebhookConfig,
        index: usize,
        timeout_s: f64,
    ) -> Result<Self, NotifyError> {
        Ok(Self {
            name: config.name.clone(),
            url: config.url.clone(),
            key: config.key(index)?,
            agent: agent(timeout_s),
        })
    }

    /// One try at POSTing `body` as message `id`, signed with the current time.
    pub(crate) async fn send(&self, id: &str, body: Arc<Vec<u8>>) -> Result<(), AttemptError> {
        let timestamp_s = super::now_ns().div_euclid(1_000_000_000);
        let headers = sign::signed_headers(&self.key, id, timestamp_s, &body);
        let (agent, url) = (self.agent.clone(), self.url.clone());
        tokio::task::spawn_blocking(move || post(&agent, &url, &headers, &body))
            .await
            .map_err(|e| AttemptError::Retry(format!("the request task failed: {e}")))?
    }
}

/// A client with rustls on the ring provider, no redirects, non-2xx answers returned (not errors).
fn agent(timeout_s: f64) -> ureq::Agent {
    // ring, not aws-lc-rs (which needs cmake and slows cold builds); rustls 0.23.48 deprecated ring's
    // provider for its lack of post-quantum key exchange, which these notices do not need. lettre's STARTTLS
    // uses the same provider.
    #[allow(deprecated)]
    let crypto = Arc::new(rustls::crypto::ring::default_provider());
    let tls = ureq::tls::TlsConfig::builder()
        .provider(ureq::tls::TlsProvider::Rustls)
        .unversioned_rustls_crypto_provider(crypto)
        .build();
    let config = ureq::Agent::config_builder()
        .tls_config(tls)
        .timeout_global(Some(super::retry::duration(timeout_s)))
        .http_status_as_error(false)
        .max_redirects(0)
        .max_redirects_will_error(false)
        .user_agent(concat!("sitetwin-analytics/", env!("CARGO_PKG_VERSION")))
        .build();
    ureq::Agent::new_with_config(config)
}

fn post(
    agent: &ureq::Agent,
    url: &str,
    headers: &sign::SignedHeaders,
    body: &[u8],
) -> Result<(), AttemptError> {
    let response = agent
        .post(url)
        .header("content-type", "application/json")
        .header("webhook-id", &headers.id)
        .header("webhook-timestamp", &headers.timestamp)
        .header("webhook-signature", &headers.signature)
        .send(body)
        .map_err(|e| AttemptError::Retry(error_chain(&e)))?;
    let status = response.status();
    if status.is_success() {
        return Ok(());
    }
    let error = format!("HTTP {status}");
    if http_status_retryable(status.as_u16()) {
        Err(AttemptError::Retry(error))
    } else {
        Err(AttemptError::Permanent(error))
    }
}

/// `{"type": "column.status_changed", "timestamp": <scan time>, "data": {…}}` as bytes.
pub(crate) fn payload(notice: &Notice) -> Vec<u8> {
    let scan_time = rfc3339(notice.scan_ns);
    let value = serde_json::json!({
        "type": EVENT_TYPE,
        "timestamp": scan_time,
        "data": {
            "site": notice.site,
            "column_id": notice.column_id,
            "global_id": notice.global_id,
            "status": notice.status,
            "previous_status": notice.previous_status,
            "scan_time": scan_time,
            "subject": notice.subject,
            "body": notice.body,
            "details": notice.details,
        },
    });
    value.to_string().into_bytes()
}

/// RFC 3339 in UTC (`2023-11-14T22:13:20.5Z`); the ns as text for a time out of jiff's range.
fn rfc3339(ns: i64) -> String {
    jiff::Timestamp::from_nanosecond(i128::from(ns))
        .map_or_else(|_| ns.to_string(), |t| t.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_payload_carries_the_type_the_scan_time_and_the_notice(
    ) -> Result<(), Box<dyn std::error::Error>> {
        let notice =
            crate::notify::notifier::tests::notice("C-7", "behind", 1_700_000_000_500_000_000);
        let value: serde_json::Value = serde_json::from_slice(&payload(&notice))?;
        assert_eq!(value["type"], "column.status_changed");
        assert_eq!(value["timestamp"], "2023-11-14T22:13:20.5Z");
        assert_eq!(value["data"]["column_id"], "C-7");
        assert_eq!(value["data"]["status"], "behind");
        assert_eq!(value["data"]["previous_status"], "on_schedule");
        assert_eq!(value["data"]["details"]["height_m"], 1.2);
        Ok(())
    }
}
