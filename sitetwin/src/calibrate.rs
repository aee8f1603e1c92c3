//! `sitetwin calibrate-site --points F.csv`: a site calibration (localisation) from control points known
//! in WGS 84 and in the site grid (`core::localisation`), printed with every point's residual and written
//! as a `[site_calibration]` table; refused, naming the worst point, when a residual exceeds its bound.
//!
//! The CSV has a header and one point a line: `id,lat_deg,lon_deg,height_m,easting_m,northing_m,grid_height_m`
//! (WGS 84 latitude, longitude and ellipsoidal height as GNSS measured them; the grid's easting, northing
//! and orthometric height as surveyed). The measured positions are projected into `--epsg`'s grid when
//! given (then a calibration to a site grid in that CRS is a shift with scale 1 and no rotation, and its
//! residuals are the survey's), else into the local east-north plane at `--origin` (default: the points'
//! mean position), which the calibration's scale and rotation then carry to the grid.

use anyhow::{bail, Context as _};
use sitetwin_core::crs::{MeasurementPlane, ProjectedCrs};
use sitetwin_core::geodesy::Geodetic;
use sitetwin_core::localisation::{calibrate, ControlPoint, Residual, SiteCalibrationTable};
use std::path::PathBuf;

/// Arguments of `sitetwin calibrate-site`.
#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    /// The control points (CSV: id,lat_deg,lon_deg,height_m,easting_m,northing_m,grid_height_m).
    #[arg(long)]
    pub points: PathBuf,
    /// The measurement plane's origin, `lat_deg,lon_deg,height_m` (default: the points' mean).
    #[arg(long, value_parser = parse_origin, conflicts_with = "epsg")]
    pub origin: Option<Geodetic>,
    /// Project the measured positions into this CRS's grid (e.g. 6677, JGD2011 zone IX) instead.
    #[arg(long)]
    pub epsg: Option<u32>,
    /// Refuse a calibration with a point farther than this from its grid position, m.
    #[arg(long, default_value_t = 0.03)]
    pub max_horizontal_m: f64,
    /// Refuse a calibration with a point's height off by more than this, m.
    #[arg(long, default_value_t = 0.05)]
    pub max_vertical_m: f64,
    /// Write the `[site_calibration]` table here (TOML).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The file `calibrate-site` writes.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CalibrationFile {
    /// The calibration and the plane it applies in.
    pub site_calibration: SiteCalibrationTable,
}

fn parse_origin(text: &str) -> Result<Geodetic, String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("--origin {text:?}: {e}; expected lat_deg,lon_deg,height_m"))?;
    match v.as_slice() {
        [lat_deg, lon_deg, height_m] if v.iter().all(|x| x.is_finite()) => Ok(Geodetic {
            lat_deg: *lat_deg,
            lon_deg: *lon_deg,
            height_m: *height_m,
        }),
        _ => Err(format!(
            "--origin {text:?}: expected lat_deg,lon_deg,height_m"
        )),
    }
}

/// One CSV row: the point's id, its WGS 84 position and its grid position.
pub type Row = (String, Geodetic, [f64; 3]);

fn read_points(args: &CalibrateArgs) -> anyhow::Result<Vec<Row>> {
    let text = std::fs::read_to_string(&args.points)
        .with_context(|| format!("reading {}", args.points.display()))?;
    let mut rows = Vec::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() || line.trim_start().starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let at = || format!("{} line {}", args.points.display(), k + 1);
        let [id, rest @ ..] = fields.as_slice() else {
            bail!("{}: empty", at());
        };
        let v: Vec<f64> = rest
            .iter()
            .map(|s| s.parse::<f64>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("{}: not a number", at()))?;
        let [lat_deg, lon_deg, height_m, e, n, h] = v.as_slice() else {
            bail!(
                "{}: {} fields; expected id,lat_deg,lon_deg,height_m,easting_m,northing_m,grid_height_m",
                at(),
                fields.len()
            );
        };
        if !(-90.0..=90.0).contains(lat_deg) || !(-180.0..=360.0).contains(lon_deg) {
            bail!(
                "{}: latitude {lat_deg} or longitude {lon_deg} out of range",
                at()
            );
        }
        rows.push((
            id.to_string(),
            Geodetic {
                lat_deg: *lat_deg,
                lon_deg: *lon_deg,
                height_m: *height_m,
            },
            [*e, *n, *h],
        ));
    }
    Ok(rows)
}

/// The calibration of control points `rows` (id, GNSS position, grid position) measured in the grid of
/// `epsg`, else in east-north at `origin`, and every point's residual; refused past the bounds.
pub fn solve(
    rows: &[Row],
    epsg: Option<u32>,
    origin: Geodetic,
    max_horizontal_m: f64,
    max_vertical_m: f64,
) -> anyhow::Result<(SiteCalibrationTable, Vec<Residual>)> {
    let plane = match epsg {
        Some(code) => MeasurementPlane::Grid(std::sync::Arc::new(ProjectedCrs::from_epsg(code)?)),
        None => MeasurementPlane::Enu(origin),
    };
    let points: Vec<ControlPoint> = rows
        .iter()
        .map(|(id, g, grid)| {
            Ok(ControlPoint {
                id: id.clone(),
                measured_m: plane.measured_from_geodetic(g)?,
                grid_m: *grid,
            })
        })
        .collect::<anyhow::Result<_>>()?;
    let (calibration, residuals) = calibrate(&points, max_horizontal_m, max_vertical_m)?;
    Ok((
        SiteCalibrationTable::new(calibration, epsg, epsg.is_none().then_some(origin)),
        residuals,
    ))
}

/// `calibrate-site`.
pub fn run(args: &CalibrateArgs) -> anyhow::Result<()> {
    let rows = read_points(args)?;
    let n = rows.len().max(1) as f64;
    let origin = args.origin.unwrap_or(Geodetic {
        lat_deg: rows.iter().map(|r| r.1.lat_deg).sum::<f64>() / n,
        lon_deg: rows.iter().map(|r| r.1.lon_deg).sum::<f64>() / n,
        height_m: 0.0,
    });
    let (table, residuals) = solve(
        &rows,
        args.epsg,
        origin,
        args.max_horizontal_m,
        args.max_vertical_m,
    )
    .with_context(|| format!("calibrating from {}", args.points.display()))?;
    let calibration = table.calibration();
    println!(
        "site calibration from {} control points: scale {:.6} ({:+.0} ppm), rotation {:.6}°, \
         vertical offset {:+.3} m",
        rows.len(),
        calibration.scale,
        (calibration.scale - 1.0) * 1e6,
        calibration.rotation_rad.to_degrees(),
        calibration.vertical_offset_m
    );
    println!(
        "{:<12} {:>13} {:>11}",
        "point", "horizontal m", "vertical m"
    );
    for r in &residuals {
        println!(
            "{:<12} {:>13.4} {:>+11.4}",
            r.id, r.horizontal_m, r.vertical_m
        );
    }
    if let Some(out) = &args.out {
        let file = CalibrationFile {
            site_calibration: table,
        };
        let text = format!(
            "# Written by sitetwin calibrate-site from {} ({} points, worst horizontal residual {:.4} m).\n{}",
            args.points.display(),
            rows.len(),
            residuals.iter().map(|r| r.horizontal_m).fold(0.0, f64::max),
            toml::to_string(&file)?
        );
        std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
        println!("wrote {}", out.display());
    }
    Ok(())
}
