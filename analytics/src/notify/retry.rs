//! Retries with exponential backoff: which failures are worth another try, how long to wait before it,
//! and the loop that runs the tries of one delivery, each bounded by a timeout and logged.

use super::config::NotifyConfig;
use std::future::Future;
use std::time::Duration;

/// Why one try failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AttemptError {
    /// Worth another try (timeout, connection, SMTP 4xx, HTTP 408/429/5xx).
    Retry(String),
    /// Another try would fail the same way (SMTP 5xx, other HTTP 4xx, a message that cannot be built).
    Permanent(String),
}

/// How often and how patiently a delivery is tried.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetryPolicy {
    /// Tries, the first included.
    pub max_attempts: u32,
    /// Wait after the first failure, s.
    pub backoff_initial_s: f64,
    /// Longest wait, s.
    pub backoff_max_s: f64,
    /// Bound of one try, s.
    pub timeout_s: f64,
}

impl From<&NotifyConfig> for RetryPolicy {
    fn from(c: &NotifyConfig) -> Self {
        Self {
            max_attempts: c.max_attempts.max(1),
            backoff_initial_s: c.backoff_initial_s,
            backoff_max_s: c.backoff_max_s,
            timeout_s: c.timeout_s,
        }
    }
}

/// The wait after `failed` failed tries (≥ 1): `initial_s · 2^(failed − 1)`, at most `max_s`.
pub fn backoff_s(failed: u32, initial_s: f64, max_s: f64) -> f64 {
    let doublings = failed.saturating_sub(1).min(1023) as i32;
    (initial_s * 2f64.powi(doublings)).min(max_s)
}

/// The waits between the tries of one delivery that fails every time, s.
pub fn schedule_s(policy: &RetryPolicy) -> Vec<f64> {
    (1..policy.max_attempts)
        .map(|failed| backoff_s(failed, policy.backoff_initial_s, policy.backoff_max_s))
        .collect()
}

/// `s` seconds as a `Duration`: 0 for a negative or NaN value, the maximum past it.
pub(crate) fn duration(s: f64) -> Duration {
    Duration::try_from_secs_f64(s.max(0.0)).unwrap_or(Duration::MAX)
}

/// Whether an HTTP status that is not 2xx is worth another try: 408 (timeout), 429 (too many requests)
/// and 5xx (server trouble); any other status says the request itself is wrong.
pub fn http_status_retryable(status: u16) -> bool {
    status == 408 || status == 429 || status >= 500
}

/// How one delivery ended.
#[derive(Debug, Clone, PartialEq)]
pub struct DeliveryOutcome {
    /// The last try succeeded.
    pub delivered: bool,
    /// Tries made.
    pub attempts: u32,
    /// The last try's error, when it failed.
    pub error: Option<String>,
    /// Wall-clock end of the last try, ns.
    pub sent_ns: i64,
}

/// Who a delivery is for, for the logs.
#[derive(Debug, Clone, Copy)]
pub struct Target<'a> {
    /// `email` or `webhook`.
    pub channel: &'static str,
    /// Recipient(s) or webhook name.
    pub recipient: &'a str,
    /// Column.
    pub column_id: &'a str,
}

/// Runs `attempt(n)` for n = 1, 2, … until it succeeds, fails permanently or `max_attempts` are used,
/// each bounded by `timeout_s`, waiting [`backoff_s`] between them.
pub async fn run_with_retries<F, Fut>(
    policy: &RetryPolicy,
    target: Target<'_>,
    mut attempt: F,
) -> DeliveryOutcome
where
    F: FnMut(u32) -> Fut,
    Fut: Future<Output = Result<(), AttemptError>>,
{
    let timeout = duration(policy.timeout_s);
    let mut n = 0;
    loop {
        n += 1;
        let result = match tokio::time::timeout(timeout, attempt(n)).await {
            Ok(r) => r,
            Err(_) => Err(AttemptError::Retry(format!(
                "timed out after {} s",
                policy.timeout_s
            ))),
        };
        let (retry, error) = match result {
            Ok(()) => {
                log_attempt(target, n, None, false);
                return outcome(true, n, None);
            }
            Err(AttemptError::Retry(e)) => (n < policy.max_attempts, e),
            Err(AttemptError::Permanent(e)) => (false, e),
        };
        log_attempt(target, n, Some(&error), retry);
        if !retry {
            return outcome(false, n, Some(error));
        }
        let wait_s = backoff_s(n, policy.backoff_initial_s, policy.backoff_max_s);
        tokio::time::sleep(duration(wait_s)).await;
    }
}

fn outcome(delivered: bool, attempts: u32, error: Option<String>) -> DeliveryOutcome {
    DeliveryOutcome {
        delivered,
        attempts,
        error,
        sent_ns: super::now_ns(),
    }
}

fn log_attempt(t: Target<'_>, attempt: u32, error: Option<&str>, will_retry: bool) {
    let (channel, recipient, column) = (t.channel, t.recipient, t.column_id);
    match error {
        None => tracing::info!(
            channel,
            recipient,
            column,
            attempt,
            "notification delivered"
        ),
        Some(error) if will_retry => {
            tracing::warn!(
                channel,
                recipient,
                column,
                attempt,
                error,
                "notification failed; retrying"
            )
        }
        Some(error) => {
            tracing::error!(
                channel,
                recipient,
                column,
                attempt,
                error,
                "notification not delivered"
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_backoff_doubles_from_the_initial_wait_up_to_the_maximum() {
        let policy = RetryPolicy {
            max_attempts: 10,
            ..RetryPolicy::from(&NotifyConfig::default())
        };
        let expected = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 60.0, 60.0, 60.0];
        assert_eq!(schedule_s(&policy), expected);
        let default = RetryPolicy::from(&NotifyConfig::default());
        assert_eq!(schedule_s(&default), [1.0, 2.0, 4.0, 8.0]);
        assert_eq!(backoff_s(5000, 1.0, 60.0), 60.0);
        assert_eq!(backoff_s(3, 0.0, 60.0), 0.0);
    }

    #[test]
    fn one_attempt_means_no_wait() {
        let policy = RetryPolicy {
            max_attempts: 1,
            ..RetryPolicy::from(&NotifyConfig::default())
        };
        assert!(schedule_s(&policy).is_empty());
    }

    #[test]
    fn only_timeouts_rate_limits_and_server_errors_are_retried() {
        for status in [408, 429, 500, 502, 503, 504] {
            assert!(http_status_retryable(status), "{status}");
        }
        for status in [301, 400, 401, 403, 404, 410, 422] {
            assert!(!http_status_retryable(status), "{status}");
        }
    }

    #[tokio::test]
    async fn a_permanent_error_stops_and_a_retryable_one_is_tried_again() {
        let policy = RetryPolicy {
            max_attempts: 4,
            backoff_initial_s: 0.0,
            backoff_max_s: 0.0,
            timeout_s: 30.0,
        };
        let target = Target {
            channel: "webhook",
            recipient: "test",
            column_id: "C1",
        };
        let flaky = run_with_retries(&policy, target, |n| async move {
            match n {
                1 | 2 => Err(AttemptError::Retry(format!("try {n}"))),
                _ => Ok(()),
            }
        })
        .await;
        assert_eq!(
            (flaky.delivered, flaky.attempts, flaky.error),
            (true, 3, None)
        );
        let permanent = run_with_retries(&policy, target, |_| async {
            Err(AttemptError::Permanent("HTTP 401".into()))
        })
        .await;
        assert_eq!((permanent.delivered, permanent.attempts), (false, 1));
        let always = run_with_retries(&policy, target, |_| async {
            Err(AttemptError::Retry("HTTP 503".into()))
        })
        .await;
        assert_eq!(
            (always.attempts, always.error.as_deref()),
            (4, Some("HTTP 503"))
        );
    }
}
