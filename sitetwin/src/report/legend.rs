//! A legend drawn in its own strip below a chart, so it never hides data: entries left to right,
//! wrapping onto further lines when they do not fit.

use super::style::{text, INK};
use plotters::coord::Shift;
use plotters::prelude::*;

/// How an entry is marked.
#[derive(Debug, Clone, Copy)]
pub enum Mark {
    /// A filled square with an outline (bars, cells).
    Swatch(RGBColor),
    /// A thick solid line.
    Line(RGBColor),
    /// A dashed line.
    Dashed(RGBColor),
}

/// Height of one legend line, px.
pub const LINE_PX: u32 = 34;
/// Label size, px.
const LABEL_PX: u32 = 18;

/// Strip height for `entries` laid out in a strip `width_px` wide.
pub fn height_px(entries: &[(Mark, String)], width_px: u32) -> u32 {
    layout(entries, width_px)
        .last()
        .map_or(0, |&(_, row)| row + 1)
        * LINE_PX
        + 12
}

/// Each entry's (x, line) in a strip `width_px` wide, widths estimated from the label length.
fn layout(entries: &[(Mark, String)], width_px: u32) -> Vec<(i32, u32)> {
    let (mut x, mut row) = (20i32, 0u32);
    let mut out = Vec::with_capacity(entries.len());
    for (_, label) in entries {
        // DejaVu Sans averages about 0.6 em a character.
        let w = 40 + (label.chars().count() as f64 * f64::from(LABEL_PX) * 0.6) as i32 + 30;
        if x > 20 && x + w > width_px as i32 {
            (x, row) = (20, row + 1);
        }
        out.push((x, row));
        x += w;
    }
    out
}

/// Draws `entries` into `area`.
pub fn draw(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    entries: &[(Mark, String)],
) -> anyhow::Result<()> {
    let (width, _) = area.dim_in_pixel();
    for ((mark, label), (x, row)) in entries.iter().zip(layout(entries, width)) {
        let y = 6 + (row * LINE_PX) as i32 + LINE_PX as i32 / 2;
        match *mark {
            Mark::Swatch(c) => {
                let corners = [(x, y - 11), (x + 26, y + 11)];
                area.draw(&Rectangle::new(corners, c.filled()))?;
                area.draw(&Rectangle::new(corners, INK.stroke_width(1)))?;
            }
            Mark::Line(c) => {
                area.draw(&PathElement::new([(x, y), (x + 30, y)], c.stroke_width(4)))?;
            }
            Mark::Dashed(c) => {
                for k in 0..3 {
                    let x0 = x + k * 11;
                    area.draw(&PathElement::new([(x0, y), (x0 + 7, y)], c.stroke_width(3)))?;
                }
            }
        }
        area.draw(&Text::new(label.clone(), (x + 40, y - 7), text(LABEL_PX)))?;
    }
    Ok(())
}

/// Splits `area` into a chart area and a legend strip below it, and draws the legend.
pub fn below<'a>(
    area: &DrawingArea<BitMapBackend<'a>, Shift>,
    entries: &[(Mark, String)],
) -> anyhow::Result<DrawingArea<BitMapBackend<'a>, Shift>> {
    let (w, h) = area.dim_in_pixel();
    let strip = height_px(entries, w).min(h / 3);
    let (chart, legend) = area.split_vertically(h - strip);
    draw(&legend, entries)?;
    Ok(chart)
}
