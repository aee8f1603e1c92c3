//! The `notifications` table: one row per delivery of a column status notice (`analytics::notify`).

use super::{nullable_f64, time_column, u64s, utf8};
use crate::archive::schema::col;
use crate::archive::{Table, TableRows};
use arrow_array::{BooleanArray, RecordBatch, StringArray};
use arrow_schema::ArrowError;
use std::sync::Arc;

/// `notifications`.
pub const NOTIFICATIONS: Table = Table {
    name: "notifications",
    version: 1,
    description: "One row per delivery of a column status notice (`[notify]`: `ahead`, `behind`, and `complete` with `on_complete`; once per change, and not the same column and status again within `suppression_window_s` of scan time): per notice one `email` row (every recipient in one message) and one `webhook` row per webhook, or one `log` row when neither is configured (written to the log only, which counts as delivered).",
    columns: &[
        col("time", "", "capture time of the scan that changed the status"),
        col("channel", "", "`email`, `webhook` or `log`"),
        col("recipient", "", "e-mail: every `to` address, `, `-joined; webhook: its `name`; log: `log`"),
        col("column_id", "", "column id"),
        col("status", "", "the new status: `ahead`, `behind` or `complete`"),
        col("delivered", "", "the last attempt succeeded (e-mail: the server accepted it; webhook: a 2xx answer)"),
        col("attempts", "", "attempts made (at most `max_attempts`; 1 when the first failed permanently)"),
        col("error", "", "the last attempt's error; null when delivered"),
        col("sent_time", "", "wall-clock end of the last attempt"),
        col("latency_s", "s", "from the scan's arrival at analytics to the delivery (wall clock); null when not delivered"),
    ],
};

/// One `notifications` row.
#[derive(Debug, Clone, PartialEq)]
pub struct NotificationRow {
    /// Scan time, ns.
    pub time_ns: i64,
    /// `email`, `webhook` or `log`.
    pub channel: &'static str,
    /// Who: the e-mail addresses, the webhook's name, or `log`.
    pub recipient: String,
    /// Column.
    pub column_id: String,
    /// New status.
    pub status: String,
    /// The last attempt succeeded.
    pub delivered: bool,
    /// Attempts made.
    pub attempts: u64,
    /// The last attempt's error.
    pub error: Option<String>,
    /// Wall-clock end of the last attempt, ns.
    pub sent_ns: i64,
    /// s, NaN when not delivered.
    pub latency_s: f64,
}

impl TableRows for NotificationRow {
    const TABLE: &'static Table = &NOTIFICATIONS;

    fn time_ns(&self) -> i64 {
        self.time_ns
    }

    fn batch(rows: &[Self]) -> Result<RecordBatch, ArrowError> {
        let errors: StringArray = rows.iter().map(|r| r.error.as_deref()).collect();
        let delivered: BooleanArray = rows.iter().map(|r| Some(r.delivered)).collect();
        RecordBatch::try_from_iter([
            ("time", time_column(rows.iter().map(|r| r.time_ns))),
            ("channel", utf8(rows.iter().map(|r| r.channel))),
            ("recipient", utf8(rows.iter().map(|r| r.recipient.as_str()))),
            ("column_id", utf8(rows.iter().map(|r| r.column_id.as_str()))),
            ("status", utf8(rows.iter().map(|r| r.status.as_str()))),
            ("delivered", Arc::new(delivered)),
            ("attempts", u64s(rows.iter().map(|r| r.attempts))),
            ("error", Arc::new(errors)),
            ("sent_time", time_column(rows.iter().map(|r| r.sent_ns))),
            ("latency_s", nullable_f64(rows.iter().map(|r| r.latency_s))),
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow_array::Array;

    #[test]
    fn a_failed_delivery_has_an_error_and_no_latency() -> Result<(), ArrowError> {
        let row = |delivered: bool| NotificationRow {
            time_ns: 1,
            channel: "webhook",
            recipient: "site-office".into(),
            column_id: "C1".into(),
            status: "behind".into(),
            delivered,
            attempts: if delivered { 1 } else { 5 },
            error: (!delivered).then(|| "HTTP 503 Service Unavailable".into()),
            sent_ns: 2,
            latency_s: if delivered { 0.5 } else { f64::NAN },
        };
        let batch = NOTIFICATIONS.annotate(NotificationRow::batch(&[row(true), row(false)])?)?;
        assert_eq!(batch.num_rows(), 2);
        let error = batch.column_by_name("error").map(|c| c.null_count());
        let latency = batch.column_by_name("latency_s").map(|c| c.null_count());
        assert_eq!((error, latency), (Some(1), Some(1)));
        Ok(())
    }
}
