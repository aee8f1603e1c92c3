//! The design inputs a site office would hand over, written from the scenario at its start:
//! grading designs as LandXML 1.2 TIN, columns as IFC4 with a pour schedule CSV, and the truck
//! template as binary PLY. Only what the scenario has is written. Every file is stamped with the
//! simulation epoch, so the same scenario always gives the same bytes.

use anyhow::Context;
use sitetwin_core::PointCloud;
use sitetwin_formats::ifc::{self, IfcColumnSpec};
use sitetwin_formats::landxml::{grid_tin, write_landxml};
use sitetwin_formats::schedule::POUR_SCHEDULE_HEADER;
use sitetwin_formats::write_ply_binary;
use sitetwin_sim::site::{truck_template_points, World};
use sitetwin_sim::{ColumnShape, SIM_EPOCH_NS};
use std::fmt::Write as _;
use std::path::Path;

/// Rays per viewpoint of the truck template (eight viewpoints around the truck).
const TEMPLATE_RAYS_PER_VIEW: usize = 2500;

/// Files written, as paths relative to the recording directory.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DesignFiles {
    /// `(design id, LandXML file)` per grading design.
    pub designs: Vec<(String, String)>,
    /// The IFC file and the schedule CSV of the columns, if the site has columns.
    pub columns: Option<(String, String)>,
    /// The truck template PLY, if the site has trucks.
    pub truck_template: Option<String>,
}

/// `ns` since the Unix epoch as ISO 8601 UTC, to the second (`2026-01-01T06:00:00Z`).
pub fn iso8601_utc(ns: i64) -> String {
    let s = ns.div_euclid(1_000_000_000);
    let (days, secs) = (s.div_euclid(86_400), s.rem_euclid(86_400));
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    let (h, m, sec) = (secs / 3600, secs / 60 % 60, secs % 60);
    format!("{year:04}-{month:02}-{day:02}T{h:02}:{m:02}:{sec:02}Z")
}

fn write(dir: &Path, rel: &str, bytes: &[u8]) -> anyhow::Result<String> {
    let path = dir.join(rel);
    std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))?;
    Ok(rel.to_owned())
}

/// Writes `world`'s grading designs as LandXML TINs under `dir/designs/`; returns `(id, relative path)`.
pub fn write_grading_designs(dir: &Path, world: &World) -> anyhow::Result<Vec<(String, String)>> {
    let designs_dir = dir.join("designs");
    std::fs::create_dir_all(&designs_dir)
        .with_context(|| format!("creating {}", designs_dir.display()))?;
    let written_s = SIM_EPOCH_NS / 1_000_000_000;
    let mut files = Vec::new();
    for d in &world.designs {
        let p = &d.plane;
        let (w, h) = (p.x_max_m - p.x_min_m, p.y_max_m - p.y_min_m);
        let tin = grid_tin(&p.id, p.x_min_m, p.y_min_m, w, h, d.cell_m, |x, y| {
            p.height_at(x, y)
        });
        let xml = write_landxml(std::slice::from_ref(&tin), written_s)
            .with_context(|| format!("design {}", p.id))?;
        let rel = format!("designs/{}.xml", p.id);
        files.push((p.id.clone(), write(dir, &rel, xml.as_bytes())?));
    }
    Ok(files)
}

/// Writes the design files of `world` (at its start) under `dir/designs/`.
pub fn write_designs(dir: &Path, world: &World) -> anyhow::Result<DesignFiles> {
    let designs_dir = dir.join("designs");
    std::fs::create_dir_all(&designs_dir)
        .with_context(|| format!("creating {}", designs_dir.display()))?;
    let written_s = SIM_EPOCH_NS / 1_000_000_000;
    let mut files = DesignFiles {
        designs: write_grading_designs(dir, world)?,
        ..DesignFiles::default()
    };
    if !world.columns.is_empty() {
        let name = &world.config().name;
        let ifc = ifc::write_ifc_columns(name, &column_specs(world), written_s)
            .context("writing the columns as IFC")?;
        let ifc = write(dir, "designs/columns.ifc", ifc.as_bytes())?;
        let csv = schedule_csv(world);
        let csv = write(dir, "designs/columns_schedule.csv", csv.as_bytes())?;
        files.columns = Some((ifc, csv));
    }
    if let Some(fleet) = &world.config().trucks {
        let points = truck_template_points(&fleet.vessel, TEMPLATE_RAYS_PER_VIEW);
        let ply = write_ply_binary(&PointCloud::from_xyz(points));
        files.truck_template = Some(write(dir, "designs/truck_template.ply", &ply)?);
    }
    Ok(files)
}

/// The columns as designed: finished height, base on the ground at the start.
fn column_specs(world: &World) -> Vec<IfcColumnSpec> {
    world
        .columns
        .iter()
        .map(|c| IfcColumnSpec {
            id: c.id.clone(),
            global_id: String::new(), // derived from the id, stable across exports
            shape: match c.shape {
                ColumnShape::Rect { width_m, depth_m } => {
                    ifc::ColumnShape::Rect { width_m, depth_m }
                }
                ColumnShape::Round { diameter_m } => ifc::ColumnShape::Round { diameter_m },
            },
            base_m: [c.x_m, c.y_m, world.terrain().height_at(c.x_m, c.y_m)],
            height_m: c.design_height_m,
            yaw_rad: 0.0, // the simulator's columns are axis-aligned
        })
        .collect()
}

/// One row per planned pour: `column_id,lift,planned_day,planned_date,lift_m,top_m`. The date is
/// on the recording's clock: the epoch plus `planned_day · seconds_per_day`.
fn schedule_csv(world: &World) -> String {
    let seconds_per_day = world.config().seconds_per_day;
    // The header sitetwin_formats::schedule recognises as this layout.
    let mut csv = format!("{POUR_SCHEDULE_HEADER}\n");
    for c in &world.columns {
        for (k, pour) in c.planned.iter().enumerate() {
            // The simulator's own planned height: lifts summed, a last lift within 1 nm of the
            // design height counting as finished (3 × 1.2 m is 3.6 m).
            let top_m = c.planned_height_at(pour.day);
            let at_ns = SIM_EPOCH_NS + (pour.day * seconds_per_day * 1e9).round() as i64;
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{}",
                c.id,
                k + 1,
                pour.day,
                iso8601_utc(at_ns),
                pour.lift_m,
                top_m
            );
        }
    }
    csv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iso_dates_from_the_epoch() {
        assert_eq!(iso8601_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(iso8601_utc(SIM_EPOCH_NS), "2026-01-01T00:00:00Z");
        let day = 86_400 * 1_000_000_000_i64;
        assert_eq!(
            iso8601_utc(SIM_EPOCH_NS + 59 * day + day / 4),
            "2026-03-01T06:00:00Z"
        );
        assert_eq!(iso8601_utc(951_782_400_000_000_000), "2000-02-29T00:00:00Z");
        assert_eq!(iso8601_utc(-1), "1969-12-31T23:59:59Z");
    }
}
