//! The two time charts of \[Molaei\] §4: productivity per update interval (Fig 12) and the aggregate
//! graded area against the design area (Fig 13), one colour per design.

use super::data::DesignSeries;
use super::legend::{self, Mark};
use super::style::{design_colour, text, INK};
use crate::archive::time_text;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Capture time as the charts' x axis: seconds, minutes or hours since the first interval's start.
#[derive(Debug, Clone, Copy)]
pub struct TimeAxis {
    /// Start of the axis, ns.
    pub t0_ns: i64,
    /// Seconds per axis unit.
    pub unit_s: f64,
    /// The unit's symbol.
    pub unit: &'static str,
}

impl TimeAxis {
    /// From the start of the first interval to the end of the last over every design.
    pub fn of(designs: &[DesignSeries]) -> Self {
        let starts = designs.iter().flat_map(|d| {
            d.time_ns
                .iter()
                .zip(&d.interval_s)
                .map(|(&t, &i)| t - (i.max(0.0) * 1e9) as i64)
        });
        let ends = designs.iter().flat_map(|d| d.time_ns.iter().copied());
        let t0_ns = starts.min().unwrap_or(0);
        let span_s = (ends.max().unwrap_or(t0_ns) - t0_ns) as f64 * 1e-9;
        let (unit_s, unit) = match span_s {
            s if s > 3.0 * 3600.0 => (3600.0, "h"),
            s if s > 600.0 => (60.0, "min"),
            _ => (1.0, "s"),
        };
        Self {
            t0_ns,
            unit_s,
            unit,
        }
    }

    /// `ns` on the axis.
    pub fn at(&self, ns: i64) -> f64 {
        (ns - self.t0_ns) as f64 * 1e-9 / self.unit_s
    }

    /// The axis label.
    pub fn label(&self) -> String {
        format!(
            "capture time since {} ({})",
            time_text(self.t0_ns),
            self.unit
        )
    }

    /// The axis range covering every design, with a little room.
    fn range(&self, designs: &[DesignSeries]) -> std::ops::Range<f64> {
        let end = designs
            .iter()
            .filter_map(|d| d.time_ns.last())
            .map(|&t| self.at(t))
            .fold(0.0, f64::max);
        0.0..(end * 1.02).max(1.0 / self.unit_s)
    }
}

/// Decimals that tell labels `step` apart (0 for steps of 1 or more).
pub fn decimals_for(step: f64) -> usize {
    match step.is_finite() && step > 0.0 {
        true => (-step.log10().floor()).clamp(0.0, 6.0) as usize,
        false => 1,
    }
}

/// `message` centred in `area`, for a chart without data.
pub fn no_data(area: &DrawingArea<BitMapBackend<'_>, Shift>, message: &str) -> anyhow::Result<()> {
    let (w, h) = area.dim_in_pixel();
    let style = text(26).pos(Pos::new(HPos::Center, VPos::Center));
    area.draw(&Text::new(
        message.to_string(),
        ((w / 2) as i32, (h / 2) as i32),
        style,
    ))?;
    Ok(())
}

/// Fig 12: bars of (gained − lost) / interval per design over each interval, negative when graded area
/// was lost.
pub fn productivity(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    designs: &[DesignSeries],
    site: &str,
) -> anyhow::Result<()> {
    let title = format!("Grading productivity per interval, site {site}");
    if designs.iter().all(|d| d.time_ns.is_empty()) {
        return no_data(area, &format!("{title}: no grading_productivity rows"));
    }
    let axis = TimeAxis::of(designs);
    let values = designs.iter().flat_map(|d| d.productivity_m2_per_s.iter());
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((0.0f64, 0.0f64), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    // All zero (nothing graded yet): a ±0.01 m²/s axis rather than a degenerate one.
    let all_zero = hi - lo < 1e-9;
    let (lo, hi) = match all_zero {
        true => (lo - 0.01, hi + 0.01),
        false => (lo, hi),
    };
    let pad = (hi - lo) * 0.08;
    let decimals = decimals_for((hi - lo) / 8.0);
    let x_range = axis.range(designs);
    let x_decimals = decimals_for((x_range.end - x_range.start) / 10.0);
    let entries: Vec<(Mark, String)> = designs
        .iter()
        .enumerate()
        .map(|(k, d)| {
            let finite = d.productivity_m2_per_s.iter().filter(|q| q.is_finite());
            let (sum, count) = finite.fold((0.0, 0usize), |(s, n), q| (s + q, n + 1));
            let mean = sum / count.max(1) as f64;
            let label = format!("{} (mean {mean:.4} m²/s)", d.design_id);
            (Mark::Swatch(design_colour(k)), label)
        })
        .collect();
    let area = legend::below(area, &entries)?;
    let mut chart = ChartBuilder::on(&area)
        .caption(title, text(30))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(100)
        .build_cartesian_2d(x_range, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc(axis.label())
        .y_desc("productivity (m²/s)")
        .label_style(text(18))
        .axis_desc_style(text(20))
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(225, 225, 225))
        .x_label_formatter(&|v| format!("{v:.x_decimals$}"))
        .y_label_formatter(&|v| format!("{:.decimals$}", if v.abs() < 1e-12 { 0.0 } else { *v }))
        .draw()?;
    let n = designs.len().max(1) as f64;
    for (k, d) in designs.iter().enumerate() {
        let colour = design_colour(k);
        let bars = d
            .time_ns
            .iter()
            .zip(&d.interval_s)
            .zip(&d.productivity_m2_per_s);
        let bars = bars
            .filter(|(_, q)| q.is_finite())
            .map(move |((&t, &dt), &q)| {
                let (end, width) = (axis.at(t), dt / axis.unit_s);
                let slot = width * 0.8 / n;
                let left = end - width * 0.9 + slot * k as f64;
                Rectangle::new([(left, 0.0), (left + slot, q)], colour.filled())
            });
        chart.draw_series(bars)?;
    }
    let (x0, x1) = (chart.x_range().start, chart.x_range().end);
    chart.draw_series(LineSeries::new([(x0, 0.0), (x1, 0.0)], INK.stroke_width(1)))?;
    if all_zero {
        let note = "no graded area gained or lost in any interval";
        let style = text(22).pos(Pos::new(HPos::Center, VPos::Bottom));
        chart.draw_series([Text::new(note, ((x0 + x1) / 2.0, hi / 2.0), style)])?;
    }
    Ok(())
}

/// Fig 13: each design's graded (valid) area over time, its design area as a dashed reference line.
pub fn graded_area(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    designs: &[DesignSeries],
    site: &str,
) -> anyhow::Result<()> {
    let title = format!("Aggregate graded area, site {site}");
    if designs.iter().all(|d| d.time_ns.is_empty()) {
        return no_data(area, &format!("{title}: no grading_productivity rows"));
    }
    let axis = TimeAxis::of(designs);
    let top = designs
        .iter()
        .flat_map(|d| d.graded_area_m2.iter().chain([&d.design_area_m2]))
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, &v| m.max(v));
    let y_top = (top * 1.15).max(0.1);
    let decimals = decimals_for(y_top / 8.0);
    let x_range = axis.range(designs);
    let x_decimals = decimals_for((x_range.end - x_range.start) / 10.0);
    let mut entries = Vec::new();
    for (k, d) in designs.iter().enumerate() {
        let last = d.graded_area_m2.last().copied().unwrap_or(f64::NAN);
        let graded = format!("{} graded ({last:.2} m² at the end)", d.design_id);
        entries.push((Mark::Line(design_colour(k)), graded));
        let design = format!("{} design area ({:.2} m²)", d.design_id, d.design_area_m2);
        entries.push((Mark::Dashed(design_colour(k)), design));
    }
    let area = legend::below(area, &entries)?;
    let mut chart = ChartBuilder::on(&area)
        .caption(title, text(30))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(90)
        .build_cartesian_2d(x_range, 0.0..y_top)?;
    chart
        .configure_mesh()
        .x_desc(axis.label())
        .y_desc("graded area (m²)")
        .label_style(text(18))
        .axis_desc_style(text(20))
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(225, 225, 225))
        .x_label_formatter(&|v| format!("{v:.x_decimals$}"))
        .y_label_formatter(&|v| format!("{:.decimals$}", if v.abs() < 1e-12 { 0.0 } else { *v }))
        .draw()?;
    let (x0, x1) = (chart.x_range().start, chart.x_range().end);
    for (k, d) in designs.iter().enumerate() {
        let colour = design_colour(k);
        let points: Vec<(f64, f64)> = d
            .time_ns
            .iter()
            .zip(&d.graded_area_m2)
            .filter(|(_, a)| a.is_finite())
            .map(|(&t, &a)| (axis.at(t), a))
            .collect();
        chart.draw_series(LineSeries::new(
            points.iter().copied(),
            colour.stroke_width(3),
        ))?;
        chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, colour.filled())))?;
        if d.design_area_m2.is_finite() {
            let a = d.design_area_m2;
            let style = colour.stroke_width(2);
            chart.draw_series(DashedLineSeries::new([(x0, a), (x1, a)], 12, 8, style))?;
        }
    }
    Ok(())
}
