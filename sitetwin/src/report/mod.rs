//! `sitetwin report --data <archive> [--site S] --out <dir>`: an archive's grading as pictures, after
//! \[Molaei\] §4 (Figs 12–14), and an `index.html` with each design's final numbers.
//!
//! | file | size (px) | shows |
//! |---|---|---|
//! | `productivity.png` | 1200 × 700 | (gained − lost) / interval per design, m²/s (Fig 12) |
//! | `graded_area.png` | 1200 × 700 | graded area vs time, design area dashed (Fig 13) |
//! | `status_map.png` | 1400 × 1200 | design-point status at four snapshots, 2 × 2 (Fig 14) |
//! | `cut_fill.png` | 1200 × 900 | actual − design at the last snapshot, cm, with colour and scale bars |
//! | `truck_volumes.png` | 1200 × 700 | each truck's loaded volume over time, rated volume dashed (\[OPERA\] §2.3.3) |
//! | `pit_map.png` | 1400 × 700 | the pit's lowest-point height map before and after (\[OPERA\] §2.3.2) |
//! | `column_progress.png` | 1200 × (120 + 330 per row of 3 columns) | measured and planned completion per column (\[Photogrammetry\] §4.5) |
//!
//! The grading pictures come when the archive has `grading_productivity` rows, the loading ones when it
//! has `truck_volumes`, `truck_loads` or `pit_cells` rows (and a table of the loads in `index.html`), the
//! column chart when it has `column_progress` rows (with tables of each column's latest row and of the
//! `notifications` in `index.html`).
//!
//! Data: `grading_productivity` (all rows of the site) and up to four `grading_cells` snapshots spread
//! over the run, the last of them also for cut/fill. Drawing is plotters into an RGB buffer with the
//! vendored font (`style.rs`), encoded as PNG.

mod charts;
mod columns;
mod data;
mod html;
mod legend;
mod loading;
mod maps;
mod style;

use crate::archive::{check_root, pick_site};
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use sitetwin_analytics::archive::read;
use sitetwin_analytics::tables::{
    GradingRow, COLUMN_PROGRESS, GRADING_PRODUCTIVITY, TRUCK_VOLUMES,
};
use std::path::PathBuf;

/// Arguments of `sitetwin report`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// The archive root (analytics' `out_dir`, the demo's `--out`).
    #[arg(long)]
    pub data: PathBuf,
    /// Site to report on (needed when the archive holds more than one).
    #[arg(long)]
    pub site: Option<String>,
    /// Directory for the PNGs and index.html (created).
    #[arg(long)]
    pub out: PathBuf,
}

/// Picture sizes, px.
const CHART_PX: (u32, u32) = (1200, 700);
const STATUS_PX: (u32, u32) = (1400, 1200);
const CUT_FILL_PX: (u32, u32) = (1200, 900);
const PIT_PX: (u32, u32) = (1400, 700);

/// Reads the archive and writes the report.
pub fn run(args: &ReportArgs) -> anyhow::Result<()> {
    check_root(&args.data)?;
    style::register_font()?;
    let has = |table: &str| read::sites(&args.data, table).is_ok_and(|s| !s.is_empty());
    let graded = has(GRADING_PRODUCTIVITY.name);
    // A loading or column archive is reported on its own; an archive with none of them names the grading
    // table missing.
    let table = match (graded, has(TRUCK_VOLUMES.name), has(COLUMN_PROGRESS.name)) {
        (false, true, _) => TRUCK_VOLUMES.name,
        (false, false, true) => COLUMN_PROGRESS.name,
        _ => GRADING_PRODUCTIVITY.name,
    };
    let site = pick_site(&args.data, table, args.site.as_deref())?;
    let rows: Vec<GradingRow> = match table == GRADING_PRODUCTIVITY.name {
        true => read::read_rows(&args.data, Some(&site))?,
        false => Vec::new(),
    };
    let loading = loading::read(&args.data, &site)?;
    let columns = columns::read(&args.data, &site)?;
    let designs = data::design_series(&rows);
    let (snapshots, last) = match graded {
        true => data::cell_snapshots(&args.data, &site)?,
        false => (Vec::new(), None),
    };
    tracing::info!(
        site,
        rows = rows.len(),
        designs = designs.len(),
        snapshots = snapshots.len(),
        "grading read"
    );
    let mut axis = charts::TimeAxis::of(&designs);
    if designs.is_empty() {
        axis.t0_ns = snapshots.first().map_or(0, |s| s.time_ns);
    }
    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;

    let mut pictures: Vec<(&str, &str)> = Vec::new();
    let bar = ProgressBar::new(
        1 + if graded { 4 } else { 0 }
            + if loading.is_empty() { 0 } else { 2 }
            + u64::from(!columns.rows.is_empty()),
    );
    bar.set_style(
        ProgressStyle::with_template("{spinner} report {pos}/{len} {wide_msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    if graded {
        pictures.extend(html::PICTURES);
        draw_grading(out, &site, &designs, &snapshots, last.as_ref(), &axis, &bar)?;
    }
    if !loading.is_empty() {
        pictures.extend(html::LOADING_PICTURES);
        let [volumes, pit] = html::LOADING_PICTURES.map(|(f, _)| out.join(f));
        bar.set_message("truck_volumes.png");
        style::render_png(&volumes, CHART_PX, |a| {
            loading::truck_volumes(a, &loading, &site)
        })?;
        bar.inc(1);
        bar.set_message("pit_map.png");
        style::render_png(&pit, PIT_PX, |a| loading::pit_map(a, &loading, &site))?;
        bar.inc(1);
    }
    if !columns.rows.is_empty() {
        pictures.push(columns::PICTURE);
        bar.set_message(columns::PICTURE.0);
        style::render_png(&out.join(columns::PICTURE.0), columns.chart_px(), |a| {
            columns::progress_chart(a, &columns, &site)
        })?;
        bar.inc(1);
    }
    bar.set_message("index.html");
    let index = out.join("index.html");
    let sections = loading::loads_html(&loading) + &columns::columns_html(&columns);
    let page = html::index_html(&site, &designs, last.as_ref(), &sections, &pictures);
    crate::export::write_file(&index, page.as_bytes())?;
    bar.finish_and_clear();
    println!("{}", index.display());
    Ok(())
}

/// The four grading pictures.
fn draw_grading(
    out: &std::path::Path,
    site: &str,
    designs: &[data::DesignSeries],
    snapshots: &[data::CellSnapshot],
    last: Option<&data::CellSnapshot>,
    axis: &charts::TimeAxis,
    bar: &ProgressBar,
) -> anyhow::Result<()> {
    let step = |name: &str| {
        bar.set_message(name.to_string());
        tracing::debug!(file = name, "drawing");
    };
    let [productivity, graded, status, cut_fill] = html::PICTURES.map(|(f, _)| out.join(f));
    step("productivity.png");
    style::render_png(&productivity, CHART_PX, |a| {
        charts::productivity(a, designs, site)
    })?;
    bar.inc(1);
    step("graded_area.png");
    style::render_png(&graded, CHART_PX, |a| charts::graded_area(a, designs, site))?;
    bar.inc(1);
    step("status_map.png");
    style::render_png(&status, STATUS_PX, |a| {
        maps::status_map(a, snapshots, axis, site)
    })?;
    bar.inc(1);
    step("cut_fill.png");
    style::render_png(&cut_fill, CUT_FILL_PX, |a| {
        maps::cut_fill(a, last, axis, site)
    })?;
    bar.inc(1);
    Ok(())
}
