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
}

impl Default for AnalyticsConfig {
    fn default() -> Self {
        Self {
            site: "demo".into(),
            out_dir: PathBuf::from("sitetwin-data"),
            coverage_interval_s: 1.0,
            flush_interval_s: 10.0,
            zenoh: ZenohConfig::default(),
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
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(crate::AnalyticsError::Config(format!(
                    "{name} must be positive, got {v}"
                )));
            }
        }
        Ok(())
    }
}
