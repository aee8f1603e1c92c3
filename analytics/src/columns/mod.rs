//! Concrete column progress against the BIM model and the schedule (\[Photogrammetry\] §4.3–5).
//!
//! The registered site-frame clouds of the column sources are gathered into scan epochs (clouds within
//! `epoch_gap_s` of each other: the masts' hourly scans, or one imported file). When an epoch closes, each
//! source's points are aligned with the model (Algorithm 2), merged, confined to each column's offset shells
//! (Algorithms 1 and 3) and measured (Algorithm 4; a start is confirmed by the next epoch, [`rows`]); each
//! column gets a `column_progress` row, a live
//! `ColumnProgress` on `sitetwin/v1/<site>/analytics/columns/<column>`, and — when its status changes to
//! ahead or behind (or complete, with `[notify] on_complete`) — a notification.

pub mod config;
pub mod load;
mod measure;
mod rows;

pub use config::{ColumnsConfig, HeightRule};
pub use measure::{measure_epoch, EpochOutcome};

use crate::notify::{Notice, Notifier};
use crate::tables::{ColumnProgressRow, NotificationRow};
use sitetwin_core::columns::{
    fuse_height, offset_shells, ColumnModel, ColumnStatus, HeightEstimate, HeightMethod,
    HeightTrack, PlannedLift, Shells,
};
use sitetwin_proto::msg::ColumnProgress;
use std::collections::BTreeMap;

/// A scan epoch being gathered: clouds of one scan time.
#[derive(Debug, Default)]
struct Epoch {
    clouds: BTreeMap<String, Vec<[f64; 3]>>,
    first_ns: i64,
    last_ns: i64,
    /// Wall clock of the first cloud's arrival, ns (for the notification latency).
    arrived_ns: i64,
    /// Wall clock of the latest cloud's arrival, ns.
    last_arrived_ns: i64,
}

/// The column analysis of one site.
pub struct Columns {
    site: String,
    config: ColumnsConfig,
    models: Vec<ColumnModel>,
    shells: Vec<Shells>,
    plans: Vec<Vec<PlannedLift>>,
    /// The area's bounding box with a margin, site frame: x, y min and max.
    area: [f64; 4],
    /// Open epochs by their first capture time: a mast's frames held for its registration arrive hours
    /// after the other masts' of the same scan.
    open: BTreeMap<i64, Epoch>,
    /// Each source's newest capture time.
    newest_ns: BTreeMap<String, i64>,
    statuses: Vec<Option<ColumnStatus>>,
    notifier: Option<Notifier>,
    /// Rows to archive.
    pub rows: Vec<ColumnProgressRow>,
    /// Deliveries to archive.
    pub notifications: Vec<NotificationRow>,
    /// Messages to publish.
    pub out: Vec<ColumnProgress>,
    /// Every row measured (for the run's report).
    history: Vec<ColumnProgressRow>,
    /// Every delivery finished (for the run's report).
    delivered: Vec<NotificationRow>,
    epochs: u64,
    /// Column measurements skipped because nothing of the column was seen.
    unseen: u64,
    /// Clouds that arrived for an epoch already measured (left out of it).
    late_clouds: u64,
    /// Capture time of the newest epoch measured, ns.
    measured_to_ns: i64,
    /// Per column, a start held for the next epoch's confirmation, with its epoch's arrival.
    pending: Vec<Option<(ColumnProgressRow, i64)>>,
    /// Per column, whether a height was ever written.
    built: Vec<bool>,
    /// Per column, its height fused over the scans since its last change.
    tracks: Vec<Option<HeightTrack>>,
}

impl Columns {
    /// The analysis of `models` against `plans` (one per model, possibly empty) for `site`.
    pub fn new(
        site: &str,
        config: ColumnsConfig,
        models: Vec<ColumnModel>,
        plans: Vec<Vec<PlannedLift>>,
        notifier: Option<Notifier>,
    ) -> Self {
        let shells = models
            .iter()
            .map(|m| offset_shells(m, config.offset_m))
            .collect();
        let reach = 1.0 + config.alignment.ring_outer_m;
        let area = models.iter().fold(
            [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ],
            |a, m| {
                let (x, y, r) = (
                    m.base_site_m[0],
                    m.base_site_m[1],
                    m.bounding_radius_m() + reach,
                );
                [
                    a[0].min(x - r),
                    a[1].min(y - r),
                    a[2].max(x + r),
                    a[3].max(y + r),
                ]
            },
        );
        let n = models.len();
        Self {
            site: site.to_string(),
            config,
            models,
            shells,
            plans,
            area,
            open: BTreeMap::new(),
            newest_ns: BTreeMap::new(),
            statuses: vec![None; n],
            notifier,
            rows: Vec::new(),
            notifications: Vec::new(),
            out: Vec::new(),
            history: Vec::new(),
            delivered: Vec::new(),
            epochs: 0,
            unseen: 0,
            late_clouds: 0,
            measured_to_ns: i64::MIN,
            pending: vec![None; n],
            built: vec![false; n],
            tracks: vec![None; n],
        }
    }

    /// An inactive analysis (no columns configured).
    pub fn inactive(site: &str) -> Self {
        Self::new(site, ColumnsConfig::default(), Vec::new(), Vec::new(), None)
    }

    /// Whether there are columns to measure.
    pub fn is_active(&self) -> bool {
        !self.models.is_empty()
    }

    /// The site.
    pub fn site(&self) -> &str {
        &self.site
    }

    /// The columns as designed.
    pub fn models(&self) -> &[ColumnModel] {
        &self.models
    }

    /// Scan epochs measured.
    pub fn epochs(&self) -> u64 {
        self.epochs
    }

    /// Column measurements skipped so far because nothing of the column was seen.
    pub fn unseen(&self) -> u64 {
        self.unseen
    }

    /// Clouds that arrived after their epoch was measured.
    pub fn late_clouds(&self) -> u64 {
        self.late_clouds
    }

    /// Every row measured so far.
    pub fn history(&self) -> &[ColumnProgressRow] {
        &self.history
    }

    /// Takes a site-frame cloud of `source` captured at `stamp_ns`, which arrived at `arrived_ns` (wall
    /// clock), into the epoch of its capture time (within `epoch_gap_s`), and measures the epochs every
    /// source has moved past (see [`Self::close_passed`]).
    pub fn on_cloud(&mut self, source: &str, stamp_ns: i64, arrived_ns: i64, xyz: &[[f32; 3]]) {
        if !self.is_active()
            || !(self.config.sources.is_empty() || self.config.sources.iter().any(|s| s == source))
        {
            return;
        }
        let gap_ns = (self.config.epoch_gap_s * 1e9) as i64;
        let [x0, y0, x1, y1] = self.area;
        let kept = xyz.iter().filter_map(|p| {
            let p = p.map(f64::from);
            (p.iter().all(|v| v.is_finite())
                && (x0..=x1).contains(&p[0])
                && (y0..=y1).contains(&p[1]))
            .then_some(p)
        });
        if stamp_ns <= self.measured_to_ns.saturating_add(gap_ns)
            && !self
                .open
                .values()
                .any(|e| stamp_ns >= e.first_ns - gap_ns && stamp_ns <= e.last_ns + gap_ns)
        {
            // Measured as an epoch of its own, as a mast first seen after the others' scans were.
            self.late_clouds += 1;
            tracing::warn!(
                source,
                stamp_ns,
                late_clouds = self.late_clouds,
                "a cloud arrived for a column epoch already measured; measured apart (raise [columns] epoch_settle_s)"
            );
        }
        let key = self
            .open
            .iter()
            .find(|(_, e)| stamp_ns >= e.first_ns - gap_ns && stamp_ns <= e.last_ns + gap_ns)
            .map(|(k, _)| *k);
        let epoch = self
            .open
            .entry(key.unwrap_or(stamp_ns))
            .or_insert_with(|| Epoch {
                first_ns: stamp_ns,
                last_ns: stamp_ns,
                arrived_ns,
                ..Epoch::default()
            });
        epoch.last_arrived_ns = epoch.last_arrived_ns.max(arrived_ns);
        epoch
            .clouds
            .entry(source.to_string())
            .or_default()
            .extend(kept);
        epoch.first_ns = epoch.first_ns.min(stamp_ns);
        epoch.last_ns = epoch.last_ns.max(stamp_ns);
        let newest = self.newest_ns.entry(source.to_string()).or_insert(stamp_ns);
        *newest = (*newest).max(stamp_ns);
        self.close_passed(arrived_ns);
    }

    /// Measures, oldest first, the epochs that every source has moved past by `epoch_gap_s` (the configured
    /// sources, else every source seen), or that the newest cloud of any source is `epoch_max_wait_s` past
    /// (a source that went quiet does not hold the others' results back for ever).
    fn close_passed(&mut self, now_ns: i64) {
        let gap_ns = (self.config.epoch_gap_s * 1e9) as i64;
        let wait_ns = (self.config.epoch_max_wait_s * 1e9) as i64;
        let settle_ns = (self.config.epoch_settle_s.max(0.0) * 1e9) as i64;
        let newest_any = self.newest_ns.values().copied().max().unwrap_or(i64::MIN);
        let slowest = match self.config.sources.is_empty() {
            true => self.newest_ns.values().copied().min(),
            false => self
                .config
                .sources
                .iter()
                .map(|s| self.newest_ns.get(s).copied().unwrap_or(i64::MIN))
                .min(),
        }
        .unwrap_or(i64::MIN);
        while let Some((&key, epoch)) = self.open.iter().next() {
            let passed = slowest > epoch.last_ns.saturating_add(gap_ns)
                || newest_any > epoch.last_ns.saturating_add(wait_ns);
            let settled = now_ns.saturating_sub(epoch.last_arrived_ns) >= settle_ns;
            if !(passed && settled) {
                break;
            }
            if let Some(epoch) = self.open.remove(&key) {
                self.close_epoch(epoch);
            }
        }
    }

    /// Measures every epoch still open (at the end of the input), oldest first.
    pub fn finish(&mut self) {
        while let Some((_, epoch)) = self.open.pop_first() {
            self.close_epoch(epoch);
        }
        // Starts no later epoch could confirm are written as measured.
        for k in 0..self.pending.len() {
            if let Some((row, arrived_ns)) = self.pending[k].take() {
                self.emit(k, row, arrived_ns);
            }
        }
    }

    /// Every notification delivery finished so far.
    pub fn deliveries(&self) -> &[NotificationRow] {
        &self.delivered
    }

    /// Moves the finished notification deliveries to `notifications`.
    pub fn drain_notifications(&mut self) {
        if let Some(n) = &mut self.notifier {
            let rows = n.drain_rows();
            self.delivered.extend(rows.iter().cloned());
            self.notifications.extend(rows);
        }
    }

    /// Waits for the outstanding deliveries (bounded by the retries' timeouts).
    pub async fn finish_notifications(&mut self) {
        if let Some(n) = self.notifier.take() {
            let rows = n.finish().await;
            self.delivered.extend(rows.iter().cloned());
            self.notifications.extend(rows);
        }
    }

    fn close_epoch(&mut self, epoch: Epoch) {
        self.measured_to_ns = self.measured_to_ns.max(epoch.last_ns);
        let outcome = measure_epoch(&self.models, &self.shells, &epoch.clouds, &self.config);
        self.epochs += 1;
        for (k, estimate) in outcome.columns.iter().enumerate() {
            if estimate.method == HeightMethod::Unseen {
                self.unseen += 1;
                continue;
            }
            let (estimate, fused_scans) = self.fused(k, estimate);
            let plan = self.plans.get(k).map(Vec::as_slice).unwrap_or_default();
            let context = rows::RowContext {
                model: &self.models[k],
                plan,
                thresholds: &self.config.thresholds,
                time_ns: epoch.last_ns,
                alignment_residual_m: outcome.alignment_residual_m,
                sources: epoch.clouds.len() as u64,
            };
            let row = rows::progress_row(&context, &estimate, fused_scans);
            let started = row.height_m > 0.0;
            if let Some((held, arrived_ns)) = self.pending[k].take() {
                let held = match started {
                    true => held,
                    false => rows::unbuilt(held, plan, &self.config.thresholds),
                };
                if !started {
                    self.tracks[k] = None;
                }
                self.emit(k, held, arrived_ns);
            }
            if started && !self.built[k] {
                self.pending[k] = Some((row, epoch.arrived_ns));
                continue;
            }
            self.emit(k, row, epoch.arrived_ns);
        }
        tracing::info!(
            epoch = self.epochs,
            unseen = self.unseen,
            sources = epoch.clouds.len(),
            residual_mm = outcome.alignment_residual_m * 1e3,
            "column epoch measured"
        );
    }

    /// `estimate` of column `k` with its height fused into the column's track (a measured height), or the
    /// track ended (not started).
    fn fused(&mut self, k: usize, estimate: &HeightEstimate) -> (HeightEstimate, u32) {
        let measured = matches!(
            estimate.method,
            HeightMethod::TopFace | HeightMethod::Shell | HeightMethod::Seed
        );
        if !measured || self.config.fusion_gate_sigmas <= 0.0 {
            self.tracks[k] = None;
            return (*estimate, u32::from(measured));
        }
        let t = fuse_height(
            self.tracks[k],
            estimate.height_m,
            estimate.sigma_m,
            self.config.fusion_gate_sigmas,
        );
        self.tracks[k] = Some(t);
        let fused = HeightEstimate {
            height_m: t.height_m,
            sigma_m: t.sigma_m(),
            ..*estimate
        };
        (fused, t.scans)
    }

    /// Writes, publishes and (on a status change) notifies one row of column `k`.
    fn emit(&mut self, k: usize, row: ColumnProgressRow, arrived_ns: i64) {
        let now = rows::row_status(&row);
        self.built[k] |= row.height_m > 0.0;
        let previous = self.statuses[k].replace(now);
        if previous != Some(now) {
            self.notify(&row, previous, arrived_ns);
        }
        self.out.push(message(&self.site, &row, now));
        self.history.push(row.clone());
        self.rows.push(row);
    }

    fn notify(&mut self, row: &ColumnProgressRow, previous: Option<ColumnStatus>, arrived_ns: i64) {
        let Some(notifier) = &mut self.notifier else {
            return;
        };
        let subject = format!(
            "[sitetwin {}] column {} is {}",
            self.site,
            row.column_id,
            row.status.replace('_', " ")
        );
        let body = format!(
            "Column {} ({}) measured {:.3} m of {:.3} m ({:.1} %) at {}; the schedule planned {:.3} m \
             ({:.1} %), {:+.2} days.\nStatus: {} (was {}).\n",
            row.column_id,
            if row.global_id.is_empty() { "no GlobalId" } else { &row.global_id },
            row.height_m,
            row.design_height_m,
            row.percent_complete,
            rfc3339(row.time_ns),
            row.planned_height_m,
            row.planned_percent,
            row.delay_days,
            row.status,
            previous.map_or("unknown", ColumnStatus::name),
        );
        notifier.notify(Notice {
            site: self.site.clone(),
            column_id: row.column_id.clone(),
            global_id: row.global_id.clone(),
            status: row.status.to_string(),
            previous_status: previous.map(|p| p.name().to_string()),
            scan_ns: row.time_ns,
            arrived_ns,
            subject,
            body,
            details: serde_json::json!({
                "height_m": row.height_m,
                "volume_m3": row.volume_m3,
                "design_height_m": row.design_height_m,
                "percent_complete": row.percent_complete,
                "planned_percent": row.planned_percent,
                "planned_height_m": row.planned_height_m,
                "delay_days": row.delay_days,
            }),
        });
    }
}

/// `ns` since the Unix epoch in RFC 3339 (UTC).
fn rfc3339(ns: i64) -> String {
    jiff::Timestamp::from_nanosecond(i128::from(ns))
        .map_or_else(|_| format!("{ns} ns"), |t| t.to_string())
}

fn message(site: &str, row: &ColumnProgressRow, status: ColumnStatus) -> ColumnProgress {
    ColumnProgress {
        site: site.to_string(),
        column_id: row.column_id.clone(),
        stamp_ns: row.time_ns,
        height_m: row.height_m,
        design_height_m: row.design_height_m,
        planned_height_m: row.planned_height_m,
        completion: row.percent_complete / 100.0,
        delay_days: row.delay_days,
        global_id: row.global_id.clone(),
        volume_m3: row.volume_m3,
        planned_percent: row.planned_percent,
        status,
        points_in_shell: row.points_in_shell,
    }
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_sim;
