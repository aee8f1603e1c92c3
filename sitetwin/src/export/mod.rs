//! `sitetwin export surface --data <archive> [--site S] [--time T] --format geotiff|landxml|xyz --out F`:
//! one `surface_cells` snapshot (the newest at or before `--time`, default the newest) as a file that
//! GIS and civil tools open.
//!
//! - `geotiff`: Float32 heights, NaN nodata, rows north to south, in the site frame (`geotiff.rs`);
//! - `landxml`: a LandXML 1.2 TIN of the cell centres (`text.rs`);
//! - `xyz`: `x y z` lines of the cell centres.
//!
//! The snapshot is found by reading only the `time` column of every part file, then the rows of the
//! parts holding that time.
//!
//! `sitetwin export mcap` writes the archive as a Foxglove scene (`mcap.rs`).

mod geotiff;
mod grid;
mod mcap;
mod text;

use crate::archive::{check_root, parse_time, pick_site, time_text};
use anyhow::{bail, Context};
use sitetwin_analytics::archive::read;
use sitetwin_analytics::tables::{SurfaceCellRow, SURFACE_CELLS};
use std::path::{Path, PathBuf};

pub use grid::spacing;

/// The export subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum ExportCommand {
    /// One as-built surface snapshot (surface_cells) as GeoTIFF, LandXML TIN or XYZ text.
    Surface(SurfaceArgs),
    /// The archive as a scene for Foxglove: surface snapshots (foxglove.Grid), the archived site
    /// clouds (foxglove.PointCloud) and machine poses (foxglove.FrameTransform on /tf).
    Mcap(mcap::McapArgs),
}

/// Output formats of `export surface`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SurfaceFormat {
    /// Single-band Float32 GeoTIFF, NaN nodata, local projected CRS in metres.
    Geotiff,
    /// LandXML 1.2 TIN surface (points northing easting elevation).
    Landxml,
    /// `x y z` text lines, one per cell centre.
    Xyz,
}

/// Arguments of `sitetwin export surface`.
#[derive(Debug, clap::Args)]
pub struct SurfaceArgs {
    /// The archive root (analytics' `out_dir`, the demo's `--out`).
    #[arg(long)]
    pub data: PathBuf,
    /// Site to export (needed when the archive holds more than one).
    #[arg(long)]
    pub site: Option<String>,
    /// Export the newest snapshot at or before this RFC 3339 time (e.g. 2026-01-01T00:05:00Z);
    /// default: the newest snapshot.
    #[arg(long, value_parser = parse_time)]
    pub time: Option<i64>,
    /// Output format.
    #[arg(long, value_enum)]
    pub format: SurfaceFormat,
    /// Output file.
    #[arg(long)]
    pub out: PathBuf,
    /// The site file: with a `[site_crs]`, the GeoTIFF is georeferenced in that EPSG grid (the site
    /// frame shifted back by the origin, heights orthometric) instead of the local site frame.
    #[arg(long)]
    pub site_file: Option<PathBuf>,
}

/// What `export surface` reads of a site file.
#[derive(Debug, Default, serde::Deserialize)]
struct SiteFileCrs {
    site_crs: Option<sitetwin_core::crs::SiteCrs>,
}

/// The `[site_crs]` of `--site-file`, if any.
fn site_crs(path: Option<&Path>) -> anyhow::Result<Option<sitetwin_core::crs::SiteCrs>> {
    let Some(path) = path else { return Ok(None) };
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let file: SiteFileCrs =
        toml::from_str(&text).with_context(|| format!("{}: [site_crs]", path.display()))?;
    if let Some(crs) = &file.site_crs {
        sitetwin_core::crs::ProjectedCrs::from_epsg(crs.epsg)
            .with_context(|| format!("{}: [site_crs]", path.display()))?;
    }
    Ok(file.site_crs)
}

/// Runs one export subcommand.
pub fn run(cmd: ExportCommand) -> anyhow::Result<()> {
    match cmd {
        ExportCommand::Surface(args) => surface(&args),
        ExportCommand::Mcap(args) => mcap::mcap(&args),
    }
}

/// The snapshot time chosen for `at` (the newest at or before it; the newest when `None`).
fn choose_time(
    times: &[(i64, Vec<PathBuf>)],
    at: Option<i64>,
) -> anyhow::Result<&(i64, Vec<PathBuf>)> {
    let (first, last) = match (times.first(), times.last()) {
        (Some(f), Some(l)) => (f.0, l.0),
        _ => bail!("the {} table has no snapshot", SURFACE_CELLS.name),
    };
    let chosen = match at {
        None => times.last(),
        Some(t) => times.iter().rev().find(|(s, _)| *s <= t),
    };
    chosen.with_context(|| {
        format!(
            "no {} snapshot at or before {} (the snapshots run from {} to {})",
            SURFACE_CELLS.name,
            time_text(at.unwrap_or(i64::MIN)),
            time_text(first),
            time_text(last)
        )
    })
}

/// `export surface`.
fn surface(args: &SurfaceArgs) -> anyhow::Result<()> {
    check_root(&args.data)?;
    let site = pick_site(&args.data, SURFACE_CELLS.name, args.site.as_deref())?;
    let parts = read::list_parts(&args.data, SURFACE_CELLS.name, Some(&site))?;
    let times = read::times_in(&parts)?;
    let (time_ns, files) = choose_time(&times, args.time)?;
    let rows: Vec<SurfaceCellRow> = read::rows_at(files, *time_ns)?;
    let finite: Vec<[f64; 3]> = rows
        .iter()
        .filter(|r| r.z_m.is_finite())
        .map(|r| [r.x_m, r.y_m, r.z_m])
        .collect();
    if finite.len() < rows.len() {
        tracing::warn!(
            skipped = rows.len() - finite.len(),
            "cells without a finite height left out"
        );
    }
    let when = time_text(*time_ns);
    let grid = grid::SurfaceGrid::from_cells(&finite)
        .with_context(|| format!("the {when} snapshot of site {site}"))?;
    let bytes = match args.format {
        SurfaceFormat::Geotiff => {
            geotiff::geotiff_bytes(&grid, site_crs(args.site_file.as_deref())?.as_ref())?
        }
        SurfaceFormat::Landxml => {
            let surface = text::tin(&grid, &format!("as-built {site} {when}"));
            let written_s = time_ns.div_euclid(1_000_000_000);
            sitetwin_formats::landxml::write_landxml(&[surface], written_s)?.into_bytes()
        }
        SurfaceFormat::Xyz => {
            let header = format!("sitetwin surface_cells site={site} time={when}: x_m y_m z_m");
            text::xyz_text(&grid, &header).into_bytes()
        }
    };
    write_file(&args.out, &bytes)?;
    tracing::debug!(
        site,
        time = when,
        cells = grid.cells.len(),
        cols = grid.cols,
        rows = grid.rows,
        cell_m = grid.cell_m,
        out = %args.out.display(),
        "surface exported"
    );
    println!(
        "{}: {} cells of {} m ({} × {}), site {site}, snapshot {when}",
        args.out.display(),
        grid.cells.len(),
        grid.cell_m,
        grid.cols,
        grid.rows
    );
    Ok(())
}

/// The temporary file an output `path` is written to before it is renamed into place (`.<name>.tmp`
/// beside it); creates `path`'s directory.
pub fn temporary_beside(path: &Path) -> anyhow::Result<PathBuf> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    if let Some(dir) = dir {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let name = path
        .file_name()
        .with_context(|| format!("{} is not a file name", path.display()))?;
    Ok(path.with_file_name(format!(".{}.tmp", name.to_string_lossy())))
}

/// Writes `bytes` to `path` through a temporary file beside it, so a failed run leaves no partial file.
pub fn write_file(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = temporary_beside(path)?;
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))
}
