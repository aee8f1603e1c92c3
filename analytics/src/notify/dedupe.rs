//! Which notices are sent: a status that managers act on, once per change of a column's status, and not
//! the same (column, status) again within the suppression window of scan time, so a column flapping
//! between `on_schedule` and `behind` mails once per window. No clock is read: times are the scans'.

use std::collections::HashMap;

/// What to do with one notice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// Send it.
    Send,
    /// The status is not one that is notified (`not_started`, `on_schedule`, `complete` without
    /// `on_complete`, or unknown); it still counts as the column's status.
    NotNotified,
    /// The column already has this status: no change.
    Unchanged,
    /// The same column and status was notified this long ago in scan time, s, within the window.
    Suppressed {
        /// Scan time since that notification, s (negative for a scan older than it).
        since_s: f64,
    },
}

/// Whether a change to `status` is notified: `ahead` and `behind`, and `complete` with `on_complete`.
pub fn is_notified_status(status: &str, on_complete: bool) -> bool {
    matches!(status, "ahead" | "behind") || (on_complete && status == "complete")
}

/// Whether a notification at `scan_ns` of what was last sent at `last_sent_ns` falls within the window.
pub fn within_window(last_sent_ns: i64, scan_ns: i64, window_ns: i64) -> bool {
    scan_ns.saturating_sub(last_sent_ns) < window_ns
}

/// The statuses seen and notified per column.
#[derive(Debug, Clone, Default)]
pub struct Dedupe {
    window_ns: i64,
    on_complete: bool,
    /// (site, column) → its latest status.
    status: HashMap<(String, String), String>,
    /// (site, column, status) → scan time of its last notification.
    sent_ns: HashMap<(String, String, String), i64>,
}

impl Dedupe {
    /// A window of `suppression_window_s` of scan time; `on_complete` also notifies `complete`.
    pub fn new(suppression_window_s: f64, on_complete: bool) -> Self {
        Self {
            window_ns: (suppression_window_s * 1e9).round() as i64,
            on_complete,
            ..Self::default()
        }
    }

    /// Decides on the notice that `column` of `site` has `status` since the scan at `scan_ns`, and
    /// records it.
    pub fn decide(&mut self, site: &str, column: &str, status: &str, scan_ns: i64) -> Decision {
        let column_key = (site.to_string(), column.to_string());
        let previous = self.status.insert(column_key, status.to_string());
        if previous.as_deref() == Some(status) {
            return Decision::Unchanged;
        }
        if !is_notified_status(status, self.on_complete) {
            return Decision::NotNotified;
        }
        let key = (site.to_string(), column.to_string(), status.to_string());
        if let Some(&last_ns) = self.sent_ns.get(&key) {
            if within_window(last_ns, scan_ns, self.window_ns) {
                let since_s = scan_ns.saturating_sub(last_ns) as f64 / 1e9;
                return Decision::Suppressed { since_s };
            }
        }
        self.sent_ns.insert(key, scan_ns);
        Decision::Send
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;
    const T0: i64 = 1_700_000_000 * S;

    #[test]
    fn a_status_is_notified_once_per_change() {
        let mut d = Dedupe::new(21_600.0, false);
        assert_eq!(d.decide("s", "C1", "behind", T0), Decision::Send);
        assert_eq!(d.decide("s", "C1", "behind", T0 + S), Decision::Unchanged);
        assert_eq!(d.decide("s", "C2", "behind", T0 + S), Decision::Send);
        assert_eq!(d.decide("other", "C1", "behind", T0 + S), Decision::Send);
        assert_eq!(d.decide("s", "C1", "ahead", T0 + 2 * S), Decision::Send);
    }

    #[test]
    fn the_same_column_and_status_within_the_window_is_suppressed() {
        let mut d = Dedupe::new(21_600.0, false);
        assert_eq!(d.decide("s", "C1", "behind", T0), Decision::Send);
        assert_eq!(
            d.decide("s", "C1", "on_schedule", T0 + 60 * S),
            Decision::NotNotified
        );
        let flap = d.decide("s", "C1", "behind", T0 + 120 * S);
        assert_eq!(flap, Decision::Suppressed { since_s: 120.0 });
        assert_eq!(
            d.decide("s", "C1", "on_schedule", T0 + 21_000 * S),
            Decision::NotNotified
        );
        // The window is measured from the last notification, on scan time: 6 h later it is sent again.
        assert_eq!(
            d.decide("s", "C1", "behind", T0 + 21_600 * S),
            Decision::Send
        );
    }

    #[test]
    fn complete_is_notified_only_when_configured() {
        let mut quiet = Dedupe::new(21_600.0, false);
        assert_eq!(
            quiet.decide("s", "C1", "complete", T0),
            Decision::NotNotified
        );
        let mut loud = Dedupe::new(21_600.0, true);
        assert_eq!(loud.decide("s", "C1", "complete", T0), Decision::Send);
        for status in ["not_started", "on_schedule", "unknown"] {
            assert!(!is_notified_status(status, true), "{status}");
        }
    }

    #[test]
    fn a_zero_window_suppresses_nothing_and_an_older_scan_is_within_it() {
        let mut d = Dedupe::new(0.0, false);
        assert_eq!(d.decide("s", "C1", "behind", T0), Decision::Send);
        assert_eq!(d.decide("s", "C1", "ahead", T0), Decision::Send);
        assert_eq!(d.decide("s", "C1", "behind", T0), Decision::Send);
        assert!(within_window(T0, T0 - S, 1));
        assert!(!within_window(T0, T0 + S, S));
    }
}
