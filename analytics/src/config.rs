//! Analytics configuration (`sitetwin analytics --config analytics.toml`); see `deploy/analytics.toml`.

use sitetwin_bus::ZenohConfig;
use std::path::PathBuf;

/// Everything analytics needs. Every field has a documented default; no file means defaults.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnalyticsConfig {
    /// Site name.
    pub site: String,
    /// Root of the Parquet archive.
    pub out_dir: PathBuf,
    /// One `map_coverage` row per this much capture time, s.
    pub coverage_interval_s: f64,
    /// Buffered rows are written to Parquet at least this often (wall clock), s.
    pub flush_interval_s: f64,
    /// Zenoh connection.
    pub zenoh: ZenohConfig,
    /// How grading is measured.
    pub grading: crate::grading::config::GradingConfig,
    /// Design surfaces to grade against (`[[designs]]`, as in the site file).
    pub designs: Vec<crate::grading::config::DesignConfig>,
    /// Which edge sources belong to which machine (`[[machines]]`).
    pub machines: Vec<crate::grading::config::MachineSources>,
    /// How loading is measured (`[loading]`).
    pub loading: crate::loading::config::LoadingConfig,
    /// The trucks' template and stand (`[trucks]`, as in the site file; absent: no truck analysis).
    pub trucks: Option<crate::loading::config::Trucks>,
    /// The soil pit (`[pit]`, as in the site file; absent: no excavation point).
    pub pit: Option<crate::loading::config::Pit>,
    /// Concrete columns against the BIM model and the schedule (`[columns]`, as in the site file).
    pub columns: crate::columns::ColumnsConfig,
    /// Notifications of column status changes (`[notify]`).
    pub notify: crate::notify::NotifyConfig,
    /// What the archive keeps of poses and registered clouds (`[trace]`).
    pub trace: crate::trace::TraceConfig,
    /// Which analytics keys also go out as JSON (`[json_mirror]`).
    pub json_mirror: JsonMirrorConfig,
    /// The site frame as a projected grid shifted by an origin (`[site_crs]`, as in the site file): a
    /// design file that declares its CRS is placed through it. None: the site frame is ENU at its origin.
    pub site_crs: Option<sitetwin_core::crs::SiteCrs>,
    /// The site calibration (`[site_calibration]`, as in the site file): a design in another grid than
    /// the site's is carried through it.
    pub site_calibration: Option<sitetwin_core::localisation::SiteCalibrationTable>,
    /// Directory design files are relative to (the config or site file's directory; empty: the working
    /// directory).
    pub base_dir: PathBuf,
}

impl Default for AnalyticsConfig {
    fn default() -> Self {
        Self {
            site: "demo".into(),
            out_dir: PathBuf::from("sitetwin-data"),
            coverage_interval_s: 1.0,
            flush_interval_s: 10.0,
            zenoh: ZenohConfig::default(),
            grading: Default::default(),
            designs: Vec::new(),
            machines: Vec::new(),
            loading: Default::default(),
            trucks: None,
            pit: None,
            columns: Default::default(),
            notify: Default::default(),
            trace: Default::default(),
            json_mirror: Default::default(),
            site_crs: None,
            site_calibration: None,
            base_dir: PathBuf::new(),
        }
    }
}

/// The JSON mirror of the analytics keys, for consumers without protobuf: each message put on
/// `sitetwin/v1/<site>/analytics/<prefix>…` also goes out as proto3's canonical JSON (proto field names,
/// 64-bit integers as strings) on `sitetwin/v1/<site>/json/analytics/<prefix>…`, and a `get` there answers
/// the newest JSON of each key.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JsonMirrorConfig {
    /// Key prefixes under `analytics/` to mirror (default: `grading/`, `loading/`, `columns/`; not the
    /// status grids, a raster; empty: no mirror; `""`: every analytics key).
    pub prefixes: Vec<String>,
}

impl Default for JsonMirrorConfig {
    fn default() -> Self {
        Self {
            prefixes: vec!["grading/".into(), "loading/".into(), "columns/".into()],
        }
    }
}

impl AnalyticsConfig {
    /// Checks the site name and the intervals.
    pub fn validate(&self) -> Result<(), crate::AnalyticsError> {
        sitetwin_proto::keys::check_name("site", &self.site)?;
        for (name, v) in [
            ("coverage_interval_s", self.coverage_interval_s),
            ("flush_interval_s", self.flush_interval_s),
            ("grading.interval_s", self.grading.interval_s),
            ("grading.cells_interval_s", self.grading.cells_interval_s),
            (
                "grading.surface_interval_s",
                self.grading.surface_interval_s,
            ),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(crate::AnalyticsError::Config(format!(
                    "{name} must be positive, got {v}"
                )));
            }
        }
        let res = self.grading.surface_resolution_m;
        if res.is_nan() || res < 0.0 {
            return Err(crate::AnalyticsError::Config(format!(
                "grading.surface_resolution_m must be ≥ 0, got {}",
                self.grading.surface_resolution_m
            )));
        }
        self.loading
            .validate()
            .map_err(crate::AnalyticsError::Config)?;
        self.columns
            .validate()
            .map_err(crate::AnalyticsError::Config)?;
        self.notify
            .validate()
            .map_err(|e| crate::AnalyticsError::Config(e.to_string()))?;
        for d in &self.designs {
            sitetwin_proto::keys::check_name("design", &d.id)?;
        }
        Ok(())
    }
}
