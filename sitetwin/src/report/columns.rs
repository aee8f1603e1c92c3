//! The column progress section (\[Photogrammetry\] §4.3–5): each column's latest `column_progress` row in a
//! table, its measured and planned completion over capture time as one small chart per column
//! (`column_progress.png`), and the `notifications` deliveries.

use super::html::escape;
use super::legend::{self, Mark};
use super::style::{design_colour, text, INK};
use crate::archive::time_text;
use arrow_array::{Array, BooleanArray, RecordBatch};
use plotters::coord::Shift;
use plotters::prelude::*;
use sitetwin_analytics::archive::read::{self, Columns, ReadError};
use sitetwin_analytics::tables::{COLUMN_PROGRESS, NOTIFICATIONS};
use std::fmt::Write as _;
use std::path::Path;

type Area<'b> = DrawingArea<BitMapBackend<'b>, Shift>;

/// The chart's file and caption.
pub const PICTURE: (&str, &str) = (
    "column_progress.png",
    "Measured (solid) and planned (dashed) completion per column over capture time ([Photogrammetry] §4.5)",
);

/// Width of the chart and height of one row of columns, px.
const CHART_W_PX: u32 = 1200;
const PANEL_H_PX: u32 = 330;
/// Columns of panels.
const PANELS_PER_ROW: usize = 3;

/// One `column_progress` row, as the report shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnRow {
    /// Capture time of the epoch, ns.
    pub time_ns: i64,
    /// Column id.
    pub column_id: String,
    /// IFC GlobalId.
    pub global_id: String,
    /// Measured height, m.
    pub height_m: f64,
    /// Design height, m.
    pub design_height_m: f64,
    /// Measured completion, %.
    pub percent_complete: f64,
    /// Planned completion, %.
    pub planned_percent: f64,
    /// `not_started`, `on_schedule`, `ahead`, `behind` or `complete`.
    pub status: String,
    /// Days behind plan (negative: ahead).
    pub delay_days: f64,
}

/// One `notifications` row, as the report shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct NoticeRow {
    /// Capture time of the scan that changed the status, ns.
    pub time_ns: i64,
    /// `email`, `webhook` or `log`.
    pub channel: String,
    /// Who it went to.
    pub recipient: String,
    /// Column id.
    pub column_id: String,
    /// The new status.
    pub status: String,
    /// Whether the last attempt succeeded.
    pub delivered: bool,
    /// Attempts made.
    pub attempts: u64,
    /// Scan arrival to delivery, s (NaN when not delivered).
    pub latency_s: f64,
}

/// The column tables of one site, in time order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ColumnsData {
    /// Every `column_progress` row.
    pub rows: Vec<ColumnRow>,
    /// Every `notifications` row.
    pub notifications: Vec<NoticeRow>,
}

impl ColumnsData {
    /// The column ids in order of first appearance.
    pub fn column_ids(&self) -> Vec<&str> {
        let mut ids: Vec<&str> = Vec::new();
        for r in &self.rows {
            if !ids.contains(&r.column_id.as_str()) {
                ids.push(&r.column_id);
            }
        }
        ids
    }

    /// Each column's latest row, in [`Self::column_ids`] order.
    pub fn latest(&self) -> Vec<&ColumnRow> {
        let ids = self.column_ids();
        ids.iter()
            .filter_map(|id| self.rows.iter().rev().find(|r| r.column_id == *id))
            .collect()
    }

    /// Pixel size of the chart for this many columns.
    pub fn chart_px(&self) -> (u32, u32) {
        let rows = self.column_ids().len().div_ceil(PANELS_PER_ROW).max(1);
        (CHART_W_PX, 120 + PANEL_H_PX * rows as u32)
    }
}

/// Decodes every batch of `table`'s parts for `site` with `decode`; none when the table is absent.
fn rows_of<R>(
    root: &Path,
    table: &str,
    site: &str,
    decode: fn(&RecordBatch, &Path) -> Result<Vec<R>, ReadError>,
) -> anyhow::Result<Vec<R>> {
    let parts = match read::list_parts(root, table, Some(site)) {
        Ok(parts) => parts,
        Err(ReadError::NoTable { .. } | ReadError::NoSite { .. }) => return Ok(Vec::new()),
        Err(e) => return Err(e.into()),
    };
    let mut rows = Vec::new();
    for part in parts {
        for batch in read::read_part(&part.path, None)? {
            rows.extend(decode(&batch, &part.path)?);
        }
    }
    Ok(rows)
}

fn column_rows(batch: &RecordBatch, path: &Path) -> Result<Vec<ColumnRow>, ReadError> {
    let c = Columns::new(batch, path);
    let (time, id, gid, status) = (
        c.time("time")?,
        c.utf8("column_id")?,
        c.utf8("global_id")?,
        c.utf8("status")?,
    );
    let (h, design, percent, planned, delay) = (
        c.f64("height_m")?,
        c.f64("design_height_m")?,
        c.f64("percent_complete")?,
        c.f64("planned_percent")?,
        c.f64("delay_days")?,
    );
    Ok((0..batch.num_rows())
        .map(|i| ColumnRow {
            time_ns: time.value(i),
            column_id: id.value(i).to_string(),
            global_id: gid.value(i).to_string(),
            height_m: h.value(i),
            design_height_m: design.value(i),
            percent_complete: percent.value(i),
            planned_percent: planned.value(i),
            status: status.value(i).to_string(),
            delay_days: delay.value(i),
        })
        .collect())
}

fn notice_rows(batch: &RecordBatch, path: &Path) -> Result<Vec<NoticeRow>, ReadError> {
    let c = Columns::new(batch, path);
    let (time, channel, recipient, id, status) = (
        c.time("time")?,
        c.utf8("channel")?,
        c.utf8("recipient")?,
        c.utf8("column_id")?,
        c.utf8("status")?,
    );
    let (attempts, latency) = (c.u64("attempts")?, c.f64("latency_s")?);
    let delivered = batch
        .column_by_name("delivered")
        .and_then(|a| a.as_any().downcast_ref::<BooleanArray>());
    Ok((0..batch.num_rows())
        .map(|i| NoticeRow {
            time_ns: time.value(i),
            channel: channel.value(i).to_string(),
            recipient: recipient.value(i).to_string(),
            column_id: id.value(i).to_string(),
            status: status.value(i).to_string(),
            delivered: delivered.is_some_and(|d| d.is_valid(i) && d.value(i)),
            attempts: attempts.value(i),
            latency_s: match latency.is_null(i) {
                true => f64::NAN,
                false => latency.value(i),
            },
        })
        .collect())
}

/// Reads `column_progress` and `notifications` of `site` (absent tables read as empty).
pub fn read(root: &Path, site: &str) -> anyhow::Result<ColumnsData> {
    let mut rows = rows_of(root, COLUMN_PROGRESS.name, site, column_rows)?;
    rows.sort_by_key(|r| r.time_ns);
    let mut notifications = rows_of(root, NOTIFICATIONS.name, site, notice_rows)?;
    notifications.sort_by_key(|r| r.time_ns);
    Ok(ColumnsData {
        rows,
        notifications,
    })
}

/// One panel per column: completion over capture time (days, or hours for a short run, since the first
/// row), measured solid with a mark per epoch, planned dashed, in 0–110 %.
pub fn progress_chart(area: &Area<'_>, data: &ColumnsData, site: &str) -> anyhow::Result<()> {
    let ids = data.column_ids();
    let Some(t0) = data.rows.first().map(|r| r.time_ns) else {
        return super::charts::no_data(area, &format!("Column progress, site {site}: no rows"));
    };
    let span_s = data.rows.iter().map(|r| r.time_ns - t0).max().unwrap_or(0) as f64 * 1e-9;
    let (unit_s, unit) = match span_s > 3.0 * 86_400.0 {
        true => (86_400.0, "d"),
        false => (3_600.0, "h"),
    };
    let x = |ns: i64| (ns - t0) as f64 * 1e-9 / unit_s;
    let x_end = (span_s / unit_s * 1.05).max(0.1);
    let entries = [
        (Mark::Line(design_colour(0)), "measured".to_string()),
        (Mark::Dashed(INK), "planned".to_string()),
    ];
    let area = legend::below(area, &entries)?;
    let title = format!(
        "Column completion, site {site}: capture time since {} ({unit})",
        time_text(t0)
    );
    let body = area.margin(10, 0, 0, 0).titled(&title, text(26))?;
    let rows = ids.len().div_ceil(PANELS_PER_ROW).max(1);
    let panels = body.split_evenly((rows, PANELS_PER_ROW));
    let colour = design_colour(0);
    for (panel, id) in panels.iter().zip(&ids) {
        let own: Vec<&ColumnRow> = data.rows.iter().filter(|r| r.column_id == *id).collect();
        let mut chart = ChartBuilder::on(panel)
            .caption(*id, text(20))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..x_end, 0.0..110.0)?;
        chart
            .configure_mesh()
            .y_desc("complete (%)")
            .label_style(text(14))
            .axis_desc_style(text(15))
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(225, 225, 225))
            .draw()?;
        let planned: Vec<(f64, f64)> = own
            .iter()
            .map(|r| (x(r.time_ns), r.planned_percent))
            .collect();
        chart.draw_series(DashedLineSeries::new(planned, 10, 6, INK.stroke_width(2)))?;
        let measured: Vec<(f64, f64)> = own
            .iter()
            .map(|r| (x(r.time_ns), r.percent_complete))
            .collect();
        chart.draw_series(LineSeries::new(
            measured.iter().copied(),
            colour.stroke_width(2),
        ))?;
        chart.draw_series(measured.iter().map(|&p| Circle::new(p, 4, colour.filled())))?;
    }
    Ok(())
}

/// A number for a table cell, `–` when not finite.
fn num(v: f64, decimals: usize) -> String {
    match v.is_finite() {
        true => format!("{v:.decimals$}"),
        false => "–".into(),
    }
}

/// The HTML section: the latest row per column, then the notifications (when there are any).
pub fn columns_html(data: &ColumnsData) -> String {
    if data.rows.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "<h2>Column progress</h2>\n<table>\n<tr><th>column</th><th>GlobalId</th><th>height (m)</th>\
         <th>design height (m)</th><th>complete (%)</th><th>planned (%)</th><th>status</th>\
         <th>delay (days)</th><th>time</th></tr>\n",
    );
    for r in data.latest() {
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td><code>{}</code></td><td class=\"n\">{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td><td>{}</td><td class=\"n\">{}</td><td>{}</td></tr>",
            escape(&r.column_id),
            escape(&r.global_id),
            num(r.height_m, 3),
            num(r.design_height_m, 3),
            num(r.percent_complete, 1),
            num(r.planned_percent, 1),
            escape(&r.status),
            num(r.delay_days, 2),
            time_text(r.time_ns)
        );
    }
    s.push_str("</table>\n");
    if data.notifications.is_empty() {
        return s;
    }
    s.push_str(
        "<h2>Notifications</h2>\n<table>\n<tr><th>time</th><th>channel</th><th>recipient</th>\
         <th>column</th><th>status</th><th>delivered</th><th>attempts</th><th>latency (s)</th></tr>\n",
    );
    for n in &data.notifications {
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td></tr>",
            time_text(n.time_ns),
            escape(&n.channel),
            escape(&n.recipient),
            escape(&n.column_id),
            escape(&n.status),
            if n.delivered { "yes" } else { "no" },
            n.attempts,
            num(n.latency_s, 2)
        );
    }
    s.push_str("</table>\n");
    s
}
