//! The two plan views of the design points: the status map at four times (\[Molaei\] Fig 14, with
//! colour-blind-safe colours and all four statuses) and the cut/fill heatmap of the last snapshot.
//! Both draw each design point as its grid cell, at equal scale in x and y.

use super::charts::{no_data, TimeAxis};
use super::data::CellSnapshot;
use super::legend::{self, Mark};
use super::style::{cut_fill_colour, nice, status_colour, text, INK, NO_DATA, STATUSES};
use crate::archive::time_text;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use sitetwin_analytics::tables::GradingCellRow;
use std::collections::HashMap;
use std::ops::Range;

type Area<'b> = DrawingArea<BitMapBackend<'b>, Shift>;
type Plan<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Margin around each plan chart, px.
const MARGIN: u32 = 12;
/// Room for the x tick labels and axis name, px.
const X_LABELS: u32 = 60;
/// Room for the y tick labels and axis name, px.
const Y_LABELS: u32 = 80;

/// The side of each design's grid cells (the spacing of its points), m, by design id.
fn cell_sides_m(cells: &[GradingCellRow]) -> HashMap<&str, f64> {
    let mut by_design: HashMap<&str, (Vec<f64>, Vec<f64>)> = HashMap::new();
    for c in cells {
        let (xs, ys) = by_design.entry(c.design_id.as_str()).or_default();
        xs.push(c.x_m);
        ys.push(c.y_m);
    }
    by_design
        .into_iter()
        .map(|(id, (xs, ys))| {
            let side = match (crate::export::spacing(&xs), crate::export::spacing(&ys)) {
                (Some(a), Some(b)) => a.min(b),
                (Some(a), None) | (None, Some(a)) => a,
                (None, None) => 0.1,
            };
            (id, side)
        })
        .collect()
}

/// x and y ranges around `cells` (half a cell and 4 % of room) with equal metres per pixel on a plot
/// of `width_px` × `height_px`.
fn plan_ranges(
    cells: &[GradingCellRow],
    cell_m: f64,
    (width_px, height_px): (u32, u32),
) -> (Range<f64>, Range<f64>) {
    let fold = |f: fn(&GradingCellRow) -> f64| {
        cells
            .iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    };
    let ((x0, x1), (y0, y1)) = (fold(|c| c.x_m), fold(|c| c.y_m));
    let pad = cell_m / 2.0 + 0.04 * (x1 - x0).max(y1 - y0);
    let (w_m, h_m) = (x1 - x0 + 2.0 * pad, y1 - y0 + 2.0 * pad);
    let (w_px, h_px) = (f64::from(width_px.max(1)), f64::from(height_px.max(1)));
    let m_per_px = (w_m / w_px).max(h_m / h_px);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (hw, hh) = (m_per_px * w_px / 2.0, m_per_px * h_px / 2.0);
    ((cx - hw)..(cx + hw), (cy - hh)..(cy + hh))
}

/// A plan chart of `cells` in `area`, each cell filled with `colour(cell)`, axes in site metres.
fn plan<'a, 'b>(
    area: &'a Area<'b>,
    cells: &[GradingCellRow],
    colour: impl Fn(&GradingCellRow) -> RGBColor,
) -> anyhow::Result<Plan<'a, 'b>> {
    let sides = cell_sides_m(cells);
    let cell_m = sides.values().copied().fold(0.0, f64::max);
    let (w, h) = area.dim_in_pixel();
    let plot_px = (
        w.saturating_sub(2 * MARGIN + Y_LABELS),
        h.saturating_sub(2 * MARGIN + X_LABELS),
    );
    let (xr, yr) = plan_ranges(cells, cell_m, plot_px);
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(xr, yr)?;
    chart
        .configure_mesh()
        .x_desc("x, east (m)")
        .y_desc("y, north (m)")
        .label_style(text(16))
        .axis_desc_style(text(17))
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(230, 230, 230))
        .x_label_formatter(&|v| format!("{v:.1}"))
        .y_label_formatter(&|v| format!("{v:.1}"))
        .draw()?;
    chart.draw_series(cells.iter().map(|c| {
        let half = sides.get(c.design_id.as_str()).copied().unwrap_or(cell_m) / 2.0;
        let corners = [(c.x_m - half, c.y_m - half), (c.x_m + half, c.y_m + half)];
        Rectangle::new(corners, colour(c).filled())
    }))?;
    // Each design's id above its north-west corner.
    let mut corners: Vec<(&str, f64, f64)> = Vec::new();
    for c in cells {
        let half = sides.get(c.design_id.as_str()).copied().unwrap_or(cell_m) / 2.0;
        match corners.iter_mut().find(|k| k.0 == c.design_id) {
            Some(k) => (k.1, k.2) = (k.1.min(c.x_m - half), k.2.max(c.y_m + half)),
            None => corners.push((&c.design_id, c.x_m - half, c.y_m + half)),
        }
    }
    let above = text(16).pos(Pos::new(HPos::Left, VPos::Bottom));
    chart.draw_series(
        corners
            .into_iter()
            .map(|(id, x, y)| Text::new(id.to_string(), (x, y), above.clone())),
    )?;
    Ok(chart)
}

/// Fig 14: the design points' status at up to four snapshots, 2 × 2 panels, one legend below.
pub fn status_map(
    area: &Area<'_>,
    snapshots: &[CellSnapshot],
    axis: &TimeAxis,
    site: &str,
) -> anyhow::Result<()> {
    let body = area.margin(14, 0, 0, 0).titled(
        &format!("Status of the design points at four times, site {site}"),
        text(30),
    )?;
    let (_, h) = body.dim_in_pixel();
    let (panels_area, legend_area) = body.split_vertically(h.saturating_sub(50));
    let panels = panels_area.split_evenly((2, 2));
    for (k, panel) in panels.iter().enumerate() {
        let Some(snap) = snapshots.get(k) else {
            no_data(panel, "no further grading_cells snapshot")?;
            continue;
        };
        let total = snap.cells.len();
        let valid = snap.cells.iter().filter(|c| c.status == "valid").count();
        let percent = 100.0 * valid as f64 / total.max(1) as f64;
        let caption = format!(
            "t = {:.0} {} ({}): valid {valid}/{total} ({percent:.0} %)",
            axis.at(snap.time_ns),
            axis.unit,
            time_text(snap.time_ns)
        );
        let inner = panel.margin(10, 0, 0, 0).titled(&caption, text(18))?;
        if snap.cells.is_empty() {
            no_data(&inner, "no design points")?;
            continue;
        }
        plan(&inner, &snap.cells, |c| status_colour(c.status))?;
    }
    let entries: Vec<(Mark, String)> = STATUSES
        .iter()
        .map(|(_, c, label)| (Mark::Swatch(*c), label.to_string()))
        .collect();
    legend::draw(&legend_area, &entries)?;
    Ok(())
}

/// The colour scale's half range, cm: the largest |error| rounded up to a whole number of nice steps
/// (a fifth of it, 1, 2 or 5 × 10^k), at least 1 cm.
fn limit_cm(cells: &[GradingCellRow]) -> f64 {
    let max_cm = cells
        .iter()
        .map(|c| (c.z_actual_m - c.z_design_m).abs() * 100.0)
        .filter(|e| e.is_finite())
        .fold(1.0, f64::max);
    let step = nice(max_cm / 5.0, false);
    (max_cm / step - 1e-9).ceil() * step
}

/// A scale bar of a nice length (about a fifth of the width) at the lower left of `chart`.
fn scale_bar(chart: &mut Plan<'_, '_>) -> anyhow::Result<()> {
    let (xr, yr) = (chart.x_range(), chart.y_range());
    let (w, h) = (xr.end - xr.start, yr.end - yr.start);
    let length = nice(w / 5.0, true);
    let (x0, y0) = (xr.start + 0.05 * w, yr.start + 0.06 * h);
    let label = match length >= 1.0 {
        true => format!("{length} m"),
        false => format!("{} cm", length * 100.0),
    };
    let thick = 0.012 * h;
    chart.draw_series([
        Rectangle::new(
            [
                (x0 - 0.02 * w, y0 - 0.03 * h),
                (x0 + length + 0.02 * w, y0 + 0.08 * h),
            ],
            WHITE.mix(0.85).filled(),
        ),
        Rectangle::new([(x0, y0), (x0 + length, y0 + thick)], INK.filled()),
    ])?;
    let above = text(18).pos(Pos::new(HPos::Left, VPos::Bottom));
    chart.draw_series([Text::new(label, (x0, y0 + 0.03 * h), above)])?;
    Ok(())
}

/// The colour bar of `limit_cm`, in cm, in `area`, with the unobserved swatch below it.
fn colour_bar(area: &Area<'_>, limit_cm: f64) -> anyhow::Result<()> {
    let (_, h) = area.dim_in_pixel();
    let (bar_area, swatch) = area.split_vertically(h.saturating_sub(70));
    let mut bar = ChartBuilder::on(&bar_area)
        .margin_top(50)
        .margin_bottom(20)
        .margin_right(10)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, -limit_cm..limit_cm)?;
    bar.configure_mesh()
        .disable_x_mesh()
        .disable_x_axis()
        .disable_y_mesh()
        .y_desc("actual − design (cm)")
        .label_style(text(16))
        .axis_desc_style(text(17))
        .y_label_formatter(&|v| match v.abs() < 0.5 {
            true => "0".into(),
            false => format!("{v:+.0}"),
        })
        .draw()?;
    let steps = 200;
    bar.draw_series((0..steps).map(|i| {
        let (a, b) = (i as f64 / steps as f64, (i + 1) as f64 / steps as f64);
        let (lo, hi) = (
            -limit_cm + 2.0 * limit_cm * a,
            -limit_cm + 2.0 * limit_cm * b,
        );
        let colour = cut_fill_colour((lo + hi) / 2.0, limit_cm);
        Rectangle::new([(0.0, lo), (1.0, hi)], colour.filled())
    }))?;
    bar.draw_series([Rectangle::new(
        [(0.0, -limit_cm), (1.0, limit_cm)],
        INK.stroke_width(1),
    )])?;
    bar_area.draw(&Text::new("cut (above)".to_string(), (72, 18), text(17)))?;
    let (_, bh) = bar_area.dim_in_pixel();
    bar_area.draw(&Text::new(
        "fill (below)".to_string(),
        (72, bh as i32 - 16),
        text(17),
    ))?;
    swatch.draw(&Rectangle::new([(72, 20), (96, 44)], NO_DATA.filled()))?;
    swatch.draw(&Rectangle::new([(72, 20), (96, 44)], INK.stroke_width(1)))?;
    swatch.draw(&Text::new("not observed".to_string(), (102, 24), text(16)))?;
    Ok(())
}

/// Cut/fill: `actual − design` of every design point of the last snapshot, PuOr at a symmetric scale
/// in cm, with a colour bar and a scale bar.
pub fn cut_fill(
    area: &Area<'_>,
    snapshot: Option<&CellSnapshot>,
    axis: &TimeAxis,
    site: &str,
) -> anyhow::Result<()> {
    let Some(snap) = snapshot.filter(|s| !s.cells.is_empty()) else {
        return no_data(
            area,
            &format!("Cut/fill, site {site}: no grading_cells rows"),
        );
    };
    let title = format!(
        "Cut/fill against the design at t = {:.0} {} ({}), site {site}",
        axis.at(snap.time_ns),
        axis.unit,
        time_text(snap.time_ns)
    );
    let body = area.margin(14, 0, 0, 0).titled(&title, text(26))?;
    let (w, _) = body.dim_in_pixel();
    let (map_area, bar_area) = body.split_horizontally(w.saturating_sub(230));
    let limit = limit_cm(&snap.cells);
    let mut chart = plan(&map_area, &snap.cells, |c| {
        let e = c.z_actual_m - c.z_design_m;
        match e.is_finite() {
            true => cut_fill_colour(e * 100.0, limit),
            false => NO_DATA,
        }
    })?;
    scale_bar(&mut chart)?;
    colour_bar(&bar_area, limit)
}
