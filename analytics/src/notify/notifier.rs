//! The [`Notifier`]: dedupe on the caller's side, deliveries on tokio tasks, rows back through a channel.

use super::dedupe::{Decision, Dedupe};
use super::email::Mailer;
use super::retry::{run_with_retries, AttemptError, DeliveryOutcome, RetryPolicy, Target};
use super::webhook::{payload, Hook};
use super::{sign, Notice, NotifyConfig, NotifyError};
use crate::tables::NotificationRow;
use std::sync::Arc;
use tokio::sync::mpsc::{unbounded_channel, UnboundedReceiver, UnboundedSender};
use tokio::task::{JoinHandle, JoinSet};

/// Sends the notices of status changes by e-mail and webhooks (or logs them), in the background.
#[derive(Debug)]
pub struct Notifier {
    dedupe: Dedupe,
    jobs: Option<UnboundedSender<Notice>>,
    rows: UnboundedReceiver<NotificationRow>,
    worker: Option<JoinHandle<()>>,
}

/// Where notices go.
struct Channels {
    policy: RetryPolicy,
    mailer: Option<Arc<Mailer>>,
    hooks: Vec<Arc<Hook>>,
}

impl Notifier {
    /// Validates `config`, reads its secrets from the environment, and starts the delivery task on the
    /// current tokio runtime (an error outside one).
    pub fn start(config: NotifyConfig) -> Result<Self, NotifyError> {
        config.validate()?;
        let runtime = tokio::runtime::Handle::try_current()
            .map_err(|e| NotifyError::NoRuntime(e.to_string()))?;
        let channels = Channels {
            policy: RetryPolicy::from(&config),
            mailer: match &config.smtp {
                Some(smtp) => Some(Arc::new(Mailer::new(smtp, config.timeout_s)?)),
                None => None,
            },
            hooks: config
                .webhooks
                .iter()
                .enumerate()
                .map(|(i, w)| Hook::new(w, i, config.timeout_s).map(Arc::new))
                .collect::<Result<_, _>>()?,
        };
        let (jobs, job_rx) = unbounded_channel();
        let (row_tx, rows) = unbounded_channel();
        Ok(Self {
            dedupe: Dedupe::new(config.suppression_window_s, config.on_complete),
            jobs: Some(jobs),
            rows,
            worker: Some(runtime.spawn(run(channels, job_rx, row_tx))),
        })
    }

    /// Queues `notice` for delivery when [`Dedupe`] says so; never blocks. Returns the decision.
    pub fn notify(&mut self, notice: Notice) -> Decision {
        let (site, column, status) = (&notice.site, &notice.column_id, &notice.status);
        let decision = self.dedupe.decide(site, column, status, notice.scan_ns);
        if decision != Decision::Send {
            tracing::debug!(%site, %column, %status, ?decision, "notice not sent");
            return decision;
        }
        let sent = match &self.jobs {
            Some(jobs) => jobs.send(notice).map_err(|e| e.0),
            None => Err(notice),
        };
        if let Err(lost) = sent {
            let (site, column, status) = (&lost.site, &lost.column_id, &lost.status);
            tracing::error!(%site, %column, %status, "the notification task has ended; notice lost");
        }
        decision
    }

    /// Rows of the deliveries finished since the last call; never blocks.
    pub fn drain_rows(&mut self) -> Vec<NotificationRow> {
        std::iter::from_fn(|| self.rows.try_recv().ok()).collect()
    }

    /// Waits for every queued delivery to end (at most `max_attempts` tries of `timeout_s` each, and the
    /// waits between them) and returns the rows not drained yet.
    pub async fn finish(mut self) -> Vec<NotificationRow> {
        drop(self.jobs.take());
        if let Some(worker) = self.worker.take() {
            if let Err(e) = worker.await {
                tracing::error!(error = %e, "the notification task failed");
            }
        }
        self.drain_rows()
    }
}

/// Takes notices until the notifier is finished, one task per delivery; ends when all have ended.
async fn run(
    channels: Channels,
    mut jobs: UnboundedReceiver<Notice>,
    rows: UnboundedSender<NotificationRow>,
) {
    let mut tasks = JoinSet::new();
    while let Some(notice) = jobs.recv().await {
        let notice = Arc::new(notice);
        spawn_deliveries(&channels, &notice, &rows, &mut tasks);
        while let Some(done) = tasks.try_join_next() {
            log_join(done);
        }
    }
    while let Some(done) = tasks.join_next().await {
        log_join(done);
    }
}

fn log_join(done: Result<(), tokio::task::JoinError>) {
    if let Err(e) = done {
        tracing::error!(error = %e, "a notification delivery task failed");
    }
}

fn spawn_deliveries(
    channels: &Channels,
    notice: &Arc<Notice>,
    rows: &UnboundedSender<NotificationRow>,
    tasks: &mut JoinSet<()>,
) {
    if channels.mailer.is_none() && channels.hooks.is_empty() {
        // A send error means the notifier is gone: nobody would read the row.
        let _ = rows.send(log_delivery(notice));
        return;
    }
    let policy = channels.policy;
    if let Some(mailer) = &channels.mailer {
        let (mailer, notice, rows) = (mailer.clone(), notice.clone(), rows.clone());
        tasks.spawn(async move {
            let _ = rows.send(email_delivery(&mailer, &policy, &notice).await);
        });
    }
    let id: Arc<str> = sign::message_id().into();
    let body = Arc::new(payload(notice));
    for hook in &channels.hooks {
        let (hook, notice, rows) = (hook.clone(), notice.clone(), rows.clone());
        let (id, body) = (id.clone(), body.clone());
        tasks.spawn(async move {
            let target = target("webhook", &hook.name, &notice);
            let outcome = run_with_retries(&policy, target, |_| hook.send(&id, body.clone())).await;
            let _ = rows.send(row(&notice, "webhook", &hook.name, outcome));
        });
    }
}

async fn email_delivery(mailer: &Mailer, policy: &RetryPolicy, notice: &Notice) -> NotificationRow {
    let target = target("email", mailer.recipient(), notice);
    let outcome = match mailer.message(notice) {
        Ok(message) => run_with_retries(policy, target, |_| mailer.send(&message)).await,
        Err(AttemptError::Permanent(error) | AttemptError::Retry(error)) => {
            let (channel, recipient, column) = ("email", mailer.recipient(), &notice.column_id);
            tracing::error!(channel, recipient, %column, error, "notification not delivered");
            DeliveryOutcome {
                delivered: false,
                attempts: 0,
                error: Some(error),
                sent_ns: super::now_ns(),
            }
        }
    };
    row(notice, "email", mailer.recipient(), outcome)
}

/// Neither e-mail nor webhooks: the notice goes to the log, and that is its delivery.
fn log_delivery(notice: &Notice) -> NotificationRow {
    let (site, column, status) = (&notice.site, &notice.column_id, &notice.status);
    let subject = &notice.subject;
    tracing::info!(channel = "log", %site, %column, %status, %subject, body = %notice.body,
        "notification (no [notify.smtp] or [[notify.webhooks]] configured)");
    let outcome = DeliveryOutcome {
        delivered: true,
        attempts: 1,
        error: None,
        sent_ns: super::now_ns(),
    };
    row(notice, "log", "log", outcome)
}

fn target<'a>(channel: &'static str, recipient: &'a str, notice: &'a Notice) -> Target<'a> {
    Target {
        channel,
        recipient,
        column_id: &notice.column_id,
    }
}

fn row(
    notice: &Notice,
    channel: &'static str,
    recipient: &str,
    o: DeliveryOutcome,
) -> NotificationRow {
    NotificationRow {
        time_ns: notice.scan_ns,
        channel,
        recipient: recipient.to_string(),
        column_id: notice.column_id.clone(),
        status: notice.status.clone(),
        delivered: o.delivered,
        attempts: u64::from(o.attempts),
        error: o.error,
        sent_ns: o.sent_ns,
        latency_s: if o.delivered {
            o.sent_ns.saturating_sub(notice.arrived_ns) as f64 / 1e9
        } else {
            f64::NAN
        },
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A notice of `column` turning `status` in the scan at `scan_ns`.
    pub(crate) fn notice(column: &str, status: &str, scan_ns: i64) -> Notice {
        Notice {
            site: "demo".into(),
            column_id: column.into(),
            global_id: "2O2Fr$t4X7Zf8NOew3FLOH".into(),
            status: status.into(),
            previous_status: Some("on_schedule".into()),
            scan_ns,
            arrived_ns: scan_ns,
            subject: format!("{column} is {status}"),
            body: format!("Column {column} is {status} schedule."),
            details: serde_json::json!({"height_m": 1.2, "planned_percent": 80.0}),
        }
    }

    #[tokio::test]
    async fn without_smtp_or_webhooks_each_sent_notice_is_a_log_row() -> Result<(), NotifyError> {
        let mut notifier = Notifier::start(NotifyConfig::default())?;
        assert_eq!(notifier.notify(notice("C1", "behind", 10)), Decision::Send);
        assert_eq!(
            notifier.notify(notice("C1", "behind", 20)),
            Decision::Unchanged
        );
        assert_eq!(
            notifier.notify(notice("C2", "on_schedule", 20)),
            Decision::NotNotified
        );
        assert_eq!(notifier.notify(notice("C2", "ahead", 30)), Decision::Send);
        let mut rows = notifier.finish().await;
        rows.sort_by_key(|r| r.time_ns);
        assert_eq!(rows.len(), 2);
        assert_eq!(
            (rows[0].channel, rows[0].recipient.as_str()),
            ("log", "log")
        );
        assert_eq!(
            (rows[0].column_id.as_str(), rows[0].status.as_str()),
            ("C1", "behind")
        );
        assert_eq!(
            (rows[1].column_id.as_str(), rows[1].status.as_str()),
            ("C2", "ahead")
        );
        assert!(rows
            .iter()
            .all(|r| r.delivered && r.attempts == 1 && r.error.is_none()));
        Ok(())
    }

    #[test]
    fn starting_outside_a_runtime_is_an_error() {
        let started = Notifier::start(NotifyConfig::default());
        assert!(matches!(started, Err(NotifyError::NoRuntime(_))));
    }
}
