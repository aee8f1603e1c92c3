//! `[grading]`, `[[designs]]` and `[[machines]]` of the analytics config (the same keys as the site file).

use std::path::PathBuf;

/// How grading is measured (`[grading]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GradingConfig {
    /// One `grading_productivity` row per design and machine every this much capture time, s (\[Molaei\]: 5 s).
    pub interval_s: f64,
    /// A `grading_cells` snapshot every this much capture time, s (and one at shutdown).
    pub cells_interval_s: f64,
    /// A bucket tip within this horizontal distance of a design point passes over it, m.
    pub bucket_radius_m: f64,
    /// ... if it is at most this high above the point's ground, m.
    pub bucket_height_m: f64,
    /// A point passed over and not observed since is `stale` this long after the pass, s.
    pub stale_after_s: f64,
    /// A ROI counts as observed when observed map cells cover this share of it.
    pub min_observed_fraction: f64,
    /// Cell of the as-built `surface_cells`, m (a multiple of the map's cell; 0: no surface table).
    pub surface_resolution_m: f64,
    /// A `surface_cells` snapshot every this much capture time, s (and one at shutdown).
    pub surface_interval_s: f64,
}

impl Default for GradingConfig {
    fn default() -> Self {
        Self {
            interval_s: 5.0,
            cells_interval_s: 30.0,
            bucket_radius_m: 0.5,
            bucket_height_m: 0.5,
            stale_after_s: 2.0,
            min_observed_fraction: 0.5,
            surface_resolution_m: 0.1,
            surface_interval_s: 60.0,
        }
    }
}

/// One design surface (`[[designs]]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DesignConfig {
    /// Design id (a key chunk: `A-Z a-z 0-9 _ - .`).
    pub id: String,
    /// LandXML 1.2 TIN (`.xml`, `.landxml`), design points as XYZ/CSV text (`.xyz`, `.csv`, `.txt`) or
    /// LAS/LAZ; relative to the config file's directory.
    pub file: PathBuf,
    /// LandXML surface name (empty: the file's only or first surface).
    pub surface: String,
    /// Design-point grid and ROI side, m (\[Molaei\]: 10 cm). Gridded point files keep their own points.
    pub cell_m: f64,
    /// |Z_actual − Z_desired| within this is valid, m (\[Molaei\]: ±10 cm).
    pub tolerance_m: f64,
    /// The file's coordinates of the site origin (a survey grid's easting, northing): site = file − offset, m.
    pub origin_offset_m: [f64; 2],
    /// Boundary polygon in the site frame, `[[x, y], …]` (empty: the whole surface).
    pub boundary: Vec<[f64; 2]>,
}

impl Default for DesignConfig {
    fn default() -> Self {
        Self {
            id: String::new(),
            file: PathBuf::new(),
            surface: String::new(),
            cell_m: 0.1,
            tolerance_m: 0.1,
            origin_offset_m: [0.0, 0.0],
            boundary: Vec::new(),
        }
    }
}

/// Which edge sources belong to a machine (`[[machines]]`), for attributing work to machines.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MachineSources {
    /// Machine id.
    pub id: String,
    /// Its edge sources (a source in no list is its own machine).
    pub sources: Vec<String>,
}
