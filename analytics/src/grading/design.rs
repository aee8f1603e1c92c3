//! Loading a design surface into design points: a LandXML TIN sampled on the design grid, or gridded
//! design points from XYZ/CSV text or LAS/LAZ.

use super::config::DesignConfig;
use sitetwin_core::crs::{ProjectedCrs, SiteCrs, SiteFrameTables};
use sitetwin_core::grading::{DesignPoint, DesignPoints, DesignSurface};
use sitetwin_formats::landxml::{landxml_epsg, read_landxml, TinGrid, TinSurface};
use std::path::{Path, PathBuf};

/// Why a design could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    /// The file could not be read.
    #[error("design {id}: reading {path}: {source}")]
    Io {
        /// Design id.
        id: String,
        /// File.
        path: PathBuf,
        /// OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file's content is malformed.
    #[error("design {id}: {path}: {reason}")]
    Malformed {
        /// Design id.
        id: String,
        /// File.
        path: PathBuf,
        /// The reader's message (names the element or line).
        reason: String,
    },
    /// A setting is out of range, or the surface named is not in the file.
    #[error("design {id}: {reason}")]
    Config {
        /// Design id.
        id: String,
        /// What is wrong.
        reason: String,
    },
}

struct Tin<'a>(TinGrid<'a>);

impl DesignSurface for Tin<'_> {
    fn design_height_m(&self, x_m: f64, y_m: f64) -> Option<f64> {
        self.0.height_at(x_m, y_m)
    }
}

/// Moves design points declared in EPSG `code` (a LandXML `CoordinateSystem`, a LAS CRS) into the site
/// frame of `frame`: the site's own grid (`[site_crs] epsg`) shifted by its origin, another grid
/// reprojected through WGS 84 first (and through `[site_calibration]` when the site has one); a CRS on a
/// site without `[site_crs]` is refused (it cannot be placed).
fn place_in_site(
    points_m: &mut [[f64; 3]],
    code: u32,
    frame: &SiteFrameTables,
) -> Result<(), String> {
    let Some(site) = frame.site_crs.as_ref() else {
        return Err(format!(
            "the file is in EPSG:{code} but the site has no [site_crs]: give the site's CRS and origin, or \
             the design in site coordinates (without a CoordinateSystem)"
        ));
    };
    if code == site.epsg {
        for p in points_m {
            p[0] -= site.origin_easting_m;
            p[1] -= site.origin_northing_m;
            p[2] -= site.origin_height_m;
        }
        return Ok(());
    }
    let from = ProjectedCrs::from_epsg(code).map_err(|e| e.to_string())?;
    // Horizontally through WGS 84 into the site frame; heights stay the design's (orthometric).
    let site_frame = frame
        .frame(sitetwin_core::geodesy::Geodetic {
            lat_deg: 0.0,
            lon_deg: 0.0,
            height_m: 0.0,
        })
        .map_err(|e| e.to_string())?;
    for p in points_m {
        let [lat_deg, lon_deg] = from
            .geodetic_from_grid(p[0], p[1])
            .map_err(|e| e.to_string())?;
        let at = site_frame
            .site_from_geodetic(&sitetwin_core::geodesy::Geodetic {
                lat_deg,
                lon_deg,
                height_m: 0.0,
            })
            .map_err(|e| e.to_string())?;
        p[0] = at.x;
        p[1] = at.y;
        p[2] -= site.origin_height_m;
    }
    Ok(())
}

/// The design points of `design`, its file relative to `base_dir`, in the site frame of `site_crs`
/// (a LandXML `CoordinateSystem` is placed through it).
pub fn load_design(
    design: &DesignConfig,
    base_dir: &Path,
    site_crs: Option<&SiteCrs>,
) -> Result<DesignPoints, DesignError> {
    let frame = SiteFrameTables {
        site_crs: site_crs.copied(),
        site_calibration: None,
    };
    load_design_in(design, base_dir, &frame)
}

/// The design points of `design`, its file relative to `base_dir`, in the site frame `frame` gives
/// (`[site_crs]`, `[site_calibration]`).
pub fn load_design_in(
    design: &DesignConfig,
    base_dir: &Path,
    frame: &SiteFrameTables,
) -> Result<DesignPoints, DesignError> {
    let id = design.id.clone();
    let config = |reason: String| DesignError::Config {
        id: id.clone(),
        reason,
    };
    if !(design.cell_m > 0.0 && design.cell_m.is_finite()) {
        return Err(config(format!(
            "cell_m = {} must be positive",
            design.cell_m
        )));
    }
    if !(design.tolerance_m >= 0.0 && design.tolerance_m.is_finite()) {
        return Err(config(format!(
            "tolerance_m = {} must be ≥ 0",
            design.tolerance_m
        )));
    }
    let path = base_dir.join(&design.file);
    let malformed = |reason: String| DesignError::Malformed {
        id: id.clone(),
        path: path.clone(),
        reason,
    };
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let [ox, oy] = design.origin_offset_m;
    let boundary = (!design.boundary.is_empty()).then_some(design.boundary.as_slice());
    let points = match ext.as_str() {
        "xml" | "landxml" => {
            let text = read_text(&path, &id)?;
            let surfaces = read_landxml(&text).map_err(|e| malformed(e.to_string()))?;
            let mut surface = pick_surface(surfaces, &design.surface).map_err(config)?;
            if let Some(code) = landxml_epsg(&text).map_err(|e| malformed(e.to_string()))? {
                place_in_site(&mut surface.points_m, code, frame).map_err(malformed)?;
            }
            for p in &mut surface.points_m {
                p[0] -= ox;
                p[1] -= oy;
            }
            let (lo, hi) = plan_bounds(&surface)
                .ok_or_else(|| malformed("the surface has no points".into()))?;
            let grid = TinGrid::new(&surface);
            DesignPoints::sample(&Tin(grid), lo, hi, design.cell_m, boundary)
        }
        "xyz" | "csv" | "txt" => {
            let text = read_text(&path, &id)?;
            let xyz = sitetwin_formats::xyz::read_xyz(&text, None)
                .map_err(|e| malformed(e.to_string()))?;
            gridded(xyz.into_iter(), [ox, oy], design.cell_m, boundary)
        }
        "las" | "laz" => {
            let loaded =
                sitetwin_formats::read_cloud(&path).map_err(|e| malformed(e.to_string()))?;
            let o = loaded.origin;
            let mut xyz: Vec<[f64; 3]> = loaded
                .cloud
                .xyz
                .iter()
                .map(|p| {
                    [
                        o[0] + f64::from(p[0]),
                        o[1] + f64::from(p[1]),
                        o[2] + f64::from(p[2]),
                    ]
                })
                .collect();
            if let Some(code) = loaded.epsg {
                place_in_site(&mut xyz, code, frame).map_err(malformed)?;
            }
            gridded(xyz.into_iter(), [ox, oy], design.cell_m, boundary)
        }
        other => {
            return Err(config(format!(
            "{}: unknown design format `.{other}` (LandXML .xml, XYZ/CSV .xyz .csv .txt, LAS/LAZ)",
            path.display()
        )))
        }
    };
    if points.is_empty() {
        return Err(malformed(format!(
            "no design points at cell_m = {} inside the boundary",
            design.cell_m
        )));
    }
    Ok(points)
}

fn read_text(path: &Path, id: &str) -> Result<String, DesignError> {
    std::fs::read_to_string(path).map_err(|source| DesignError::Io {
        id: id.to_string(),
        path: path.to_path_buf(),
        source,
    })
}

fn pick_surface(surfaces: Vec<TinSurface>, name: &str) -> Result<TinSurface, String> {
    let names: Vec<String> = surfaces.iter().map(|s| s.name.clone()).collect();
    let found = match name {
        "" => surfaces.into_iter().next(),
        _ => surfaces.into_iter().find(|s| s.name == name),
    };
    found.ok_or_else(|| format!("no surface named {name:?}; the file has {names:?}"))
}

fn plan_bounds(surface: &TinSurface) -> Option<([f64; 2], [f64; 2])> {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in &surface.points_m {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo[0] <= hi[0] && lo[1] <= hi[1]).then_some((lo, hi))
}

fn gridded(
    xyz: impl Iterator<Item = [f64; 3]>,
    offset: [f64; 2],
    cell_m: f64,
    boundary: Option<&[[f64; 2]]>,
) -> DesignPoints {
    let points = xyz
        .map(|p| DesignPoint {
            x_m: p[0] - offset[0],
            y_m: p[1] - offset[1],
            z_m: p[2],
        })
        .filter(|p| {
            boundary.is_none_or(|b| sitetwin_core::grading::points::inside_polygon(b, p.x_m, p.y_m))
        })
        .collect();
    DesignPoints::from_points(points, cell_m)
}
