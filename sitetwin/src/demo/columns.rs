//! How the measured column heights compare with the simulator's truth (issue #8's bound: within 2 mm per
//! metre of column), and what the notifications did.

use super::smtp::Mail;
use sitetwin_analytics::tables::{ColumnProgressRow, NotificationRow};
use sitetwin_sim::site::World;
use sitetwin_sim::SIM_EPOCH_NS;
use std::fmt;

/// One column's last measurement against the truth.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ColumnAccuracy {
    /// Column id.
    pub column_id: String,
    /// Measured height, m.
    pub height_m: f64,
    /// True height at the scan, m.
    pub truth_height_m: f64,
    /// Measured − true, mm.
    pub error_mm: f64,
    /// Status analytics gave.
    pub status: String,
    /// How the height was found.
    pub method: String,
}

/// Every measurement of every column against the truth.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ColumnsReport {
    /// Each column's last measurement.
    pub columns: Vec<ColumnAccuracy>,
    /// Measurements of built columns (true height > 0) compared.
    pub measurements: usize,
    /// Scan epochs.
    pub epochs: usize,
    /// Largest |error| per metre of true height over all measurements, mm/m.
    pub max_error_mm_per_m: f64,
    /// Median |error| per metre, mm/m.
    pub median_error_mm_per_m: f64,
    /// Measurements beyond 2 mm/m.
    pub beyond_bound: usize,
    /// Measurements of columns not yet started that read a height.
    pub false_starts: usize,
    /// The measurements beyond 2 mm/m and the false starts, worst first (at most 12).
    pub worst: Vec<serde_json::Value>,
    /// Notification deliveries (channel, recipient, column, status, delivered, latency).
    pub notifications: Vec<serde_json::Value>,
    /// Mails the demo's SMTP server received: subjects.
    pub mails_received: Vec<String>,
}

/// The true height of `column_id` at `t_ns` in `world`.
fn truth_at(world: &World, column_id: &str, t_ns: i64) -> Option<f64> {
    let day = (t_ns - SIM_EPOCH_NS) as f64 * 1e-9 / world.config().seconds_per_day;
    world
        .columns
        .iter()
        .find(|c| c.id == column_id)
        .map(|c| c.true_height_at(day))
}

/// Compares `rows` with `world`'s columns.
pub fn columns_report(
    rows: &[ColumnProgressRow],
    notifications: &[NotificationRow],
    mails: &[Mail],
    world: &World,
) -> ColumnsReport {
    let mut per_m = Vec::new();
    let mut false_starts = 0;
    let mut worst: Vec<(f64, serde_json::Value)> = Vec::new();
    let mut last: Vec<ColumnAccuracy> = Vec::new();
    for r in rows {
        let Some(truth) = truth_at(world, &r.column_id, r.time_ns) else {
            continue;
        };
        let error_mm_per_m = if truth > 0.0 {
            let e = (r.height_m - truth).abs() * 1e3 / truth;
            per_m.push(e);
            e
        } else if r.height_m > 0.0 {
            false_starts += 1;
            f64::INFINITY
        } else {
            0.0
        };
        if error_mm_per_m > 2.0 {
            worst.push((
                error_mm_per_m,
                serde_json::json!({
                    "column_id": r.column_id,
                    "time_h": (r.time_ns - SIM_EPOCH_NS) as f64 / 3.6e12,
                    "height_m": r.height_m,
                    "truth_height_m": truth,
                    "method": r.method,
                    "top_points": r.top_points,
                    "points_in_shell": r.points_in_shell,
                }),
            ));
        }
        let a = ColumnAccuracy {
            column_id: r.column_id.clone(),
            height_m: r.height_m,
            truth_height_m: truth,
            error_mm: (r.height_m - truth) * 1e3,
            status: r.status.to_string(),
            method: r.method.to_string(),
        };
        match last.iter_mut().find(|l| l.column_id == r.column_id) {
            Some(l) => *l = a,
            None => last.push(a),
        }
    }
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut sorted = per_m.clone();
    sorted.sort_by(f64::total_cmp);
    let mut epochs: Vec<i64> = rows.iter().map(|r| r.time_ns).collect();
    epochs.sort_unstable();
    epochs.dedup();
    ColumnsReport {
        columns: last,
        measurements: per_m.len(),
        epochs: epochs.len(),
        max_error_mm_per_m: sorted.last().copied().unwrap_or(f64::NAN),
        median_error_mm_per_m: sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN),
        beyond_bound: per_m.iter().filter(|e| **e > 2.0).count(),
        false_starts,
        worst: worst.into_iter().take(12).map(|(_, w)| w).collect(),
        notifications: notifications
            .iter()
            .map(|n| {
                serde_json::json!({
                    "time_s": (n.time_ns - SIM_EPOCH_NS) as f64 * 1e-9,
                    "channel": n.channel,
                    "recipient": n.recipient,
                    "column_id": n.column_id,
                    "status": n.status,
                    "delivered": n.delivered,
                    "attempts": n.attempts,
                    "latency_s": n.latency_s,
                })
            })
            .collect(),
        mails_received: mails.iter().map(|m| m.subject.clone()).collect(),
    }
}

impl fmt::Display for ColumnsReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.epochs == 0 {
            return Ok(());
        }
        writeln!(
            f,
            "  columns    {} epochs, {} measurements of built columns: |error| median {:.2} mm/m, max {:.2} mm/m ({} beyond 2 mm/m); {} false starts",
            self.epochs,
            self.measurements,
            self.median_error_mm_per_m,
            self.max_error_mm_per_m,
            self.beyond_bound,
            self.false_starts
        )?;
        for w in &self.worst {
            writeln!(f, "             beyond: {w}")?;
        }
        for c in &self.columns {
            writeln!(
                f,
                "             {}: {:.3} m (truth {:.3} m, {:+.1} mm) {} by {}",
                c.column_id, c.height_m, c.truth_height_m, c.error_mm, c.status, c.method
            )?;
        }
        let delivered = self
            .notifications
            .iter()
            .filter(|n| n["delivered"] == serde_json::Value::Bool(true))
            .count();
        writeln!(
            f,
            "  notify     {} notifications ({} delivered); the demo's SMTP server received {} mails",
            self.notifications.len(),
            delivered,
            self.mails_received.len()
        )?;
        for n in self.notifications.iter().take(8) {
            writeln!(
                f,
                "             {} {} → {} by {} to {} (latency {:.2} s)",
                n["column_id"].as_str().unwrap_or(""),
                n["time_s"]
                    .as_f64()
                    .map_or(String::new(), |t| format!("at {:.1} h", t / 3600.0)),
                n["status"].as_str().unwrap_or(""),
                n["channel"].as_str().unwrap_or(""),
                n["recipient"].as_str().unwrap_or(""),
                n["latency_s"].as_f64().unwrap_or(f64::NAN),
            )?;
        }
        if self.notifications.len() > 8 {
            writeln!(
                f,
                "             … and {} more",
                self.notifications.len() - 8
            )?;
        }
        Ok(())
    }
}
