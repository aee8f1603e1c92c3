//! The site frame of a simulated site given by a `--site-frame` file (`[site_crs]`, the true
//! `[site_calibration]`), and the calibration the services get in its place: solved from the site's
//! control points as a surveyor would (`sitetwin calibrate-site`), never the truth.

use anyhow::Context as _;
use sitetwin_core::crs::SiteFrameTables;
use sitetwin_core::localisation::Residual;
use sitetwin_sim::site::{ControlPointObservation, World};
use std::path::Path;

/// Residual bounds of the simulated survey's calibration, m (`calibrate-site`'s defaults).
const MAX_HORIZONTAL_M: f64 = 0.03;
const MAX_VERTICAL_M: f64 = 0.05;

/// The `[site_crs]` and `[site_calibration]` tables of the TOML file at `path` (other tables are
/// ignored, so a whole site file serves).
pub fn read_site_frame(path: &Path) -> anyhow::Result<SiteFrameTables> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let table: toml::Table =
        toml::from_str(&text).with_context(|| format!("{}: not TOML", path.display()))?;
    let pick = |key: &str| -> toml::Table {
        table
            .get(key)
            .map(|v| toml::Table::from_iter([(key.to_string(), v.clone())]))
            .unwrap_or_default()
    };
    let mut both = pick("site_crs");
    both.extend(pick("site_calibration"));
    let tables: SiteFrameTables = both
        .try_into()
        .with_context(|| format!("{}: [site_crs] / [site_calibration]", path.display()))?;
    tables
        .frame(sitetwin_sim::DEFAULT_SITE_ORIGIN)
        .with_context(|| format!("{}: the site frame", path.display()))?;
    Ok(tables)
}

/// What the services of a site in `truth`'s frame are given: its `[site_crs]` and, when the site is
/// calibrated, the calibration solved from `world`'s control points (in the true calibration's plane),
/// with the points' residuals.
pub fn surveyed(
    world: &World,
    truth: &SiteFrameTables,
) -> anyhow::Result<(SiteFrameTables, Vec<Residual>)> {
    let Some(true_cal) = &truth.site_calibration else {
        return Ok((*truth, Vec::new()));
    };
    let points = world
        .control_points()
        .context("the site frame does not build: no control points")?;
    let rows = rows(&points);
    let origin = true_cal.origin.unwrap_or(world.config().site_origin);
    let (table, residuals) = crate::calibrate::solve(
        &rows,
        true_cal.epsg,
        origin,
        MAX_HORIZONTAL_M,
        MAX_VERTICAL_M,
    )
    .context("calibrating the simulated site from its control points")?;
    Ok((
        SiteFrameTables {
            site_crs: truth.site_crs,
            site_calibration: Some(table),
        },
        residuals,
    ))
}

fn rows(points: &[ControlPointObservation]) -> Vec<crate::calibrate::Row> {
    points
        .iter()
        .map(|p| (p.id.clone(), p.gnss, p.grid_m))
        .collect()
}

/// The control points as `calibrate-site --points` reads them.
pub fn control_points_csv(points: &[ControlPointObservation]) -> String {
    let mut csv = String::from("id,lat_deg,lon_deg,height_m,easting_m,northing_m,grid_height_m\n");
    for p in points {
        csv.push_str(&format!(
            "{},{:.10},{:.10},{:.4},{:.4},{:.4},{:.4}\n",
            p.id,
            p.gnss.lat_deg,
            p.gnss.lon_deg,
            p.gnss.height_m,
            p.grid_m[0],
            p.grid_m[1],
            p.grid_m[2]
        ));
    }
    csv
}
