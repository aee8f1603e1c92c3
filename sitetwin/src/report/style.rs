//! How the report looks: the vendored font, colour-blind-safe colours, text styles, and drawing into an
//! RGB buffer that becomes a PNG.
//!
//! Text is drawn by plotters' `ab_glyph` backend with DejaVu Sans compiled in (`assets/fonts/`, Bitstream
//! Vera licence), so the report needs no system fonts. Statuses and designs use the Okabe–Ito palette
//! (Okabe & Ito 2008, distinguishable with every common colour-vision deficiency); cut/fill uses
//! ColorBrewer's diverging PuOr (purple = fill, orange = cut), never red against green.

use anyhow::{anyhow, Context};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;
use std::sync::OnceLock;

/// DejaVu Sans 2.37 (fonts-dejavu-core), the one font of the report.
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The font family name the report's text styles use.
pub const FONT: &str = "sans-serif";

/// Registers the vendored font with plotters, once per process.
pub fn register_font() -> anyhow::Result<()> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FONT, FontStyle::Normal, DEJAVU_SANS)
                .map_err(|_| "the vendored DejaVu Sans is not a readable TrueType font".to_string())
        })
        .clone()
        .map_err(|e| anyhow!(e))
}

/// Okabe–Ito colours.
pub mod okabe_ito {
    use plotters::style::RGBColor;
    /// Orange.
    pub const ORANGE: RGBColor = RGBColor(230, 159, 0);
    /// Sky blue.
    pub const SKY_BLUE: RGBColor = RGBColor(86, 180, 233);
    /// Bluish green.
    pub const BLUISH_GREEN: RGBColor = RGBColor(0, 158, 115);
    /// Yellow.
    pub const YELLOW: RGBColor = RGBColor(240, 228, 66);
    /// Blue.
    pub const BLUE: RGBColor = RGBColor(0, 114, 178);
    /// Vermillion.
    pub const VERMILLION: RGBColor = RGBColor(213, 94, 0);
    /// Reddish purple.
    pub const REDDISH_PURPLE: RGBColor = RGBColor(204, 121, 167);
}

/// Series colours by design, in order (Okabe–Ito without yellow, which is faint on white).
pub const DESIGN_COLOURS: [RGBColor; 6] = [
    okabe_ito::BLUE,
    okabe_ito::ORANGE,
    okabe_ito::BLUISH_GREEN,
    okabe_ito::REDDISH_PURPLE,
    okabe_ito::SKY_BLUE,
    okabe_ito::VERMILLION,
];

/// The colour of design number `k`.
pub fn design_colour(k: usize) -> RGBColor {
    DESIGN_COLOURS[k % DESIGN_COLOURS.len()]
}

/// Where no value is: unobserved cells, empty panels.
pub const NO_DATA: RGBColor = RGBColor(215, 215, 215);

/// Dark grey for axes and annotations.
pub const INK: RGBColor = RGBColor(40, 40, 40);

/// The grading statuses in legend order, with their colours and legend labels: valid blue, invalid
/// vermillion (they differ in lightness as well as hue), stale yellow, unobserved light grey.
pub const STATUSES: [(&str, RGBColor, &str); 4] = [
    ("valid", okabe_ito::BLUE, "valid (within tolerance)"),
    (
        "invalid",
        okabe_ito::VERMILLION,
        "invalid (out of tolerance)",
    ),
    (
        "stale",
        okabe_ito::YELLOW,
        "stale (bucket passed since seen)",
    ),
    ("unobserved", NO_DATA, "unobserved"),
];

/// The colour of a status name; black for a name the table does not define.
pub fn status_colour(status: &str) -> RGBColor {
    STATUSES
        .iter()
        .find(|(s, _, _)| *s == status)
        .map_or(BLACK, |(_, c, _)| *c)
}

/// PuOr at `error / limit` (clamped to ±1): purple below the design (fill), white on it, orange above
/// (cut).
pub fn cut_fill_colour(error_m: f64, limit_m: f64) -> RGBColor {
    let t = 0.5 + 0.5 * (error_m / limit_m).clamp(-1.0, 1.0);
    let c = colorous::PURPLE_ORANGE.eval_continuous(if t.is_finite() { t } else { 0.5 });
    RGBColor(c.r, c.g, c.b)
}

/// Text of `size_px` in the report's font.
pub fn text(size_px: u32) -> TextStyle<'static> {
    (FONT, size_px).into_font().color(&INK)
}

/// Draws a `width` × `height` picture with `draw` and writes it to `path` as an 8-bit RGB PNG.
pub fn render_png(
    path: &Path,
    (width, height): (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let mut rgb = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root).with_context(|| format!("drawing {}", path.display()))?;
        root.present()?;
    }
    let mut png_bytes = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut png_bytes, width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(&rgb)?;
        writer.finish()?;
    }
    crate::export::write_file(path, &png_bytes)
}

/// A "nice" number near `x` (1, 2 or 5 × 10^k): at most `x` when `floor`, else at least `x`.
pub fn nice(x: f64, floor: bool) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(x.log10().floor());
    let steps = [1.0, 2.0, 5.0, 10.0];
    let pick = match floor {
        true => steps.iter().rev().find(|&&s| s * p <= x * (1.0 + 1e-9)),
        false => steps.iter().find(|&&s| s * p >= x * (1.0 - 1e-9)),
    };
    pick.map_or(p, |s| s * p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_numbers_and_colours() {
        assert_eq!(nice(0.37, false), 0.5);
        assert_eq!(nice(3.7, true), 2.0);
        assert_eq!(nice(50.0, true), 50.0);
        assert_eq!(nice(f64::NAN, false), 1.0);
        // Cut is orange (red above blue), fill purple (blue above red), zero white-ish.
        let (cut, fill, zero) = (
            cut_fill_colour(0.2, 0.2),
            cut_fill_colour(-0.2, 0.2),
            cut_fill_colour(0.0, 0.2),
        );
        assert!(cut.0 > cut.2 && fill.2 > fill.0, "{cut:?} {fill:?}");
        assert!(zero.0 > 230 && zero.1 > 230 && zero.2 > 230, "{zero:?}");
        assert_eq!(status_colour("valid"), okabe_ito::BLUE);
        assert!(register_font().is_ok() && register_font().is_ok());
    }
}
