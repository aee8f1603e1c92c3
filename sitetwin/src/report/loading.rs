//! The loading pictures (\[OPERA\] §2.3.2–3, Fig 10): each truck's loaded volume over time against its
//! capacity and completion threshold, and the pit's lowest-point height map before and after.

use super::charts::{decimals_for, no_data};
use super::legend::{self, Mark};
use super::style::{design_colour, text, INK};
use crate::archive::time_text;
use plotters::coord::Shift;
use plotters::prelude::*;
use sitetwin_analytics::archive::read::{self, ReadError};
use sitetwin_analytics::tables::{PitCellRow, TruckLoadRow, TruckVolumeRow};
use std::path::Path;

type Area<'b> = DrawingArea<BitMapBackend<'b>, Shift>;

/// The loading tables of one site.
pub struct LoadingData {
    /// Every confirmed estimate, in time order.
    pub volumes: Vec<TruckVolumeRow>,
    /// One row per load.
    pub loads: Vec<TruckLoadRow>,
    /// The pit's first and last snapshots.
    pub pit: Option<(Vec<PitCellRow>, Vec<PitCellRow>)>,
}

impl LoadingData {
    /// True when the archive holds no loading rows.
    pub fn is_empty(&self) -> bool {
        self.volumes.is_empty() && self.loads.is_empty() && self.pit.is_none()
    }
}

/// Rows of `R`, none when the table is absent from the archive.
fn rows_or_none<R: read::FromBatch>(root: &Path, site: &str) -> anyhow::Result<Vec<R>> {
    match read::read_rows::<R>(root, Some(site)) {
        Ok(rows) => Ok(rows),
        Err(ReadError::NoTable { .. } | ReadError::NoSite { .. }) => Ok(Vec::new()),
        Err(e) => Err(e.into()),
    }
}

/// Reads the loading tables of `site` (absent tables read as empty).
pub fn read(root: &Path, site: &str) -> anyhow::Result<LoadingData> {
    let mut volumes: Vec<TruckVolumeRow> = rows_or_none(root, site)?;
    volumes.sort_by_key(|r| r.time_ns);
    let mut loads: Vec<TruckLoadRow> = rows_or_none(root, site)?;
    loads.sort_by_key(|r| r.arrived_ns);
    let cells: Vec<PitCellRow> = rows_or_none(root, site)?;
    let first = cells.iter().map(|c| c.time_ns).min();
    let last = cells.iter().map(|c| c.time_ns).max();
    let pit = first.zip(last).map(|(a, b)| {
        let at = |t: i64| cells.iter().filter(|c| c.time_ns == t).cloned().collect();
        (at(a), at(b))
    });
    Ok(LoadingData {
        volumes,
        loads,
        pit,
    })
}

/// The trucks in order of their first estimate.
fn trucks(data: &LoadingData) -> Vec<String> {
    let mut ids: Vec<String> = Vec::new();
    for r in &data.volumes {
        if !ids.contains(&r.truck_id) {
            ids.push(r.truck_id.clone());
        }
    }
    for l in &data.loads {
        if !ids.contains(&l.truck_id) {
            ids.push(l.truck_id.clone());
        }
    }
    ids
}

/// Each truck's volume over capture time (minutes since the first estimate), its capacity dashed and its
/// completion marked.
pub fn truck_volumes(area: &Area<'_>, data: &LoadingData, site: &str) -> anyhow::Result<()> {
    let title = format!("Loaded volume per truck, site {site}");
    let Some(t0) = data.volumes.first().map(|r| r.time_ns) else {
        return no_data(area, &format!("{title}: no truck_volumes rows"));
    };
    let minutes = |ns: i64| (ns - t0) as f64 / 60e9;
    let end = data
        .volumes
        .iter()
        .map(|r| minutes(r.time_ns))
        .fold(0.0, f64::max);
    let capacity = data.loads.iter().map(|l| l.capacity_m3).fold(0.0, f64::max);
    let top = data
        .volumes
        .iter()
        .map(|r| r.settled_m3)
        .filter(|v| v.is_finite())
        .fold(capacity, f64::max)
        * 1.15;
    let ids = trucks(data);
    let entries: Vec<(Mark, String)> = ids
        .iter()
        .enumerate()
        .map(|(k, id)| {
            let load = data.loads.iter().find(|l| &l.truck_id == id);
            let label = match load {
                Some(l) => format!(
                    "{id}: {:.2} m³ in {} passes{}",
                    l.final_volume_m3,
                    l.passes,
                    l.completed_ns.map_or(String::new(), |t| format!(
                        ", complete at {:.1} min",
                        minutes(t)
                    ))
                ),
                None => id.clone(),
            };
            (Mark::Line(design_colour(k)), label)
        })
        .chain(
            (capacity > 0.0).then(|| (Mark::Dashed(INK), format!("rated volume {capacity:.1} m³"))),
        )
        .collect();
    let area = legend::below(area, &entries)?;
    let decimals = decimals_for(top / 8.0);
    let mut chart = ChartBuilder::on(&area)
        .caption(title, text(30))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..(end * 1.02).max(0.1), 0.0..top.max(0.1))?;
    chart
        .configure_mesh()
        .x_desc(format!("capture time since {} (min)", time_text(t0)))
        .y_desc("loaded volume (m³)")
        .label_style(text(18))
        .axis_desc_style(text(20))
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(225, 225, 225))
        .y_label_formatter(&|v| format!("{v:.decimals$}"))
        .draw()?;
    let (x0, x1) = (chart.x_range().start, chart.x_range().end);
    if capacity > 0.0 {
        let style = INK.stroke_width(2);
        chart.draw_series(DashedLineSeries::new(
            [(x0, capacity), (x1, capacity)],
            12,
            8,
            style,
        ))?;
    }
    for (k, id) in ids.iter().enumerate() {
        let colour = design_colour(k);
        let points: Vec<(f64, f64)> = data
            .volumes
            .iter()
            .filter(|r| &r.truck_id == id && r.settled_m3.is_finite())
            .map(|r| (minutes(r.time_ns), r.settled_m3))
            .collect();
        chart.draw_series(LineSeries::new(
            points.iter().copied(),
            colour.stroke_width(2),
        ))?;
        if let Some(t) = data
            .loads
            .iter()
            .find(|l| &l.truck_id == id)
            .and_then(|l| l.completed_ns)
        {
            let x = minutes(t);
            chart.draw_series(LineSeries::new(
                [(x, 0.0), (x, top)],
                colour.stroke_width(1),
            ))?;
        }
    }
    Ok(())
}

/// Viridis at `t` in 0..1.
fn height_colour(t: f64) -> RGBColor {
    let c = colorous::VIRIDIS.eval_continuous(if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    });
    RGBColor(c.r, c.g, c.b)
}

/// The pit's lowest-point map at its first and last snapshot, side by side on one height scale.
pub fn pit_map(area: &Area<'_>, data: &LoadingData, site: &str) -> anyhow::Result<()> {
    let Some((before, after)) = data
        .pit
        .as_ref()
        .filter(|(b, a)| !b.is_empty() || !a.is_empty())
    else {
        return no_data(
            area,
            &format!("Pit height map, site {site}: no pit_cells rows"),
        );
    };
    let all = before.iter().chain(after);
    let (lo, hi) = all
        .clone()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), c| {
            (lo.min(c.z_lowest_m), hi.max(c.z_lowest_m))
        });
    let span = (hi - lo).max(0.01);
    let (x0, x1, y0, y1) = all.fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a, b, c, d), p| (a.min(p.x_m), b.max(p.x_m), c.min(p.y_m), d.max(p.y_m)),
    );
    let cell = crate::export::spacing(
        &before
            .iter()
            .chain(after)
            .map(|c| c.x_m)
            .collect::<Vec<_>>(),
    )
    .unwrap_or(0.25);
    let title = format!(
        "Pit lowest-point height map, before and after, site {site} (heights {lo:.2} – {hi:.2} m)"
    );
    let body = area.margin(14, 0, 0, 0).titled(&title, text(26))?;
    let panels = body.split_evenly((1, 2));
    for (panel, (cells, label)) in panels.iter().zip([(before, "before"), (after, "after")]) {
        let when = cells
            .first()
            .map_or("—".to_string(), |c| time_text(c.time_ns));
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("{label}: {when}"), text(20))
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d((x0 - cell)..(x1 + cell), (y0 - cell)..(y1 + cell))?;
        chart
            .configure_mesh()
            .x_desc("x, east (m)")
            .y_desc("y, north (m)")
            .label_style(text(15))
            .axis_desc_style(text(16))
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(230, 230, 230))
            .draw()?;
        let half = cell / 2.0;
        chart.draw_series(cells.iter().map(|c| {
            let colour = height_colour((c.z_lowest_m - lo) / span);
            Rectangle::new(
                [(c.x_m - half, c.y_m - half), (c.x_m + half, c.y_m + half)],
                colour.filled(),
            )
        }))?;
    }
    Ok(())
}

/// The loading section of `index.html`: one row per load.
pub fn loads_html(data: &LoadingData) -> String {
    use std::fmt::Write as _;
    if data.loads.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "<h2>Truck loads</h2>\n<table>\n<tr><th>truck</th><th>arrived</th><th>complete</th><th>departed</th>\
         <th>passes</th><th>volume (m³)</th><th>capacity (m³)</th><th>completion</th><th>mean cycle (s)</th>\
         <th>confidence</th></tr>\n",
    );
    let t = |ns: Option<i64>| ns.map_or("–".to_string(), time_text);
    for l in &data.loads {
        let mean = match l.cycle_times_s.len() {
            0 => "–".to_string(),
            n => format!("{:.1}", l.cycle_times_s.iter().sum::<f64>() / n as f64),
        };
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{:.3}</td>\
             <td class=\"n\">{:.1}</td><td class=\"n\">{:.1} %</td><td class=\"n\">{mean}</td><td class=\"n\">{:.2}</td></tr>",
            super::html::escape(&l.truck_id),
            t(Some(l.arrived_ns)),
            t(l.completed_ns),
            t(l.departed_ns),
            l.passes,
            l.final_volume_m3,
            l.capacity_m3,
            100.0 * l.completion,
            l.confidence
        );
    }
    s.push_str("</table>\n");
    s
}
