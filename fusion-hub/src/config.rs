//! Hub configuration (`sitetwin hub --config hub.toml`); see `deploy/hub.toml`.

use crate::calibration::CalibrationConfig;
use crate::refine::RefineConfig;
use crate::site_cloud::SiteCloudConfig;
use crate::snapshot::SnapshotConfig;
use sitetwin_bus::ZenohConfig;
use sitetwin_core::elevation::FusionConfig;
use sitetwin_core::grid::GridSpec;

/// Everything the hub needs. Every field has a documented default; no file means defaults.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HubConfig {
    /// Site name.
    pub site: String,
    /// Elevation grid geometry (default 5 cm cells, 64 × 64-cell tiles).
    pub grid: GridSpec,
    /// The Bayesian fusion rules: sensor noise, forgetting, variance bound, gate and terrain change
    /// (`[fusion]`; defaults in `sitetwin_core::elevation::FusionConfig`).
    pub fusion: FusionConfig,
    /// Changed tiles and health are published each time capture time advances this much, and at least
    /// this often in wall time while data flows slowly, ms.
    pub publish_interval_ms: u64,
    /// How often each layer group of the map updates goes out (`[map_updates]`).
    pub map_updates: MapUpdatesConfig,
    /// How long to wait at start for a subscriber of the hub's output before subscribing to edges, s.
    pub wait_for_subscribers_s: f64,
    /// Sphere registration of fixed LiDARs (`[calibration]`; default: none).
    pub calibration: CalibrationConfig,
    /// Refinement of listed sources against the map (`[refine]`; default: none).
    pub refine: RefineConfig,
    /// The voxel-filtered site-frame clouds published per fused frame (`[site_cloud]`; default on, 5 cm).
    pub site_cloud: SiteCloudConfig,
    /// Map snapshots (`[snapshot]`; default: off, no `dir`).
    pub snapshot: SnapshotConfig,
    /// What a received frame must meet to be fused (`[admission]`).
    pub admission: AdmissionConfig,
    /// Zenoh connection.
    pub zenoh: ZenohConfig,
}

impl Default for HubConfig {
    fn default() -> Self {
        Self {
            site: "demo".into(),
            grid: GridSpec::default(),
            fusion: FusionConfig::default(),
            publish_interval_ms: 1000,
            map_updates: MapUpdatesConfig::default(),
            wait_for_subscribers_s: 5.0,
            calibration: CalibrationConfig::default(),
            refine: RefineConfig::default(),
            site_cloud: SiteCloudConfig::default(),
            snapshot: SnapshotConfig::default(),
            admission: AdmissionConfig::default(),
            zenoh: ZenohConfig::default(),
        }
    }
}

/// What a received frame must meet to be fused; a frame that fails is counted per source (`oversized`,
/// `future_stamps`, `version_mismatches`), logged and dropped unacknowledged — the hub keeps running.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdmissionConfig {
    /// Largest encoded frame accepted, bytes (default 64 MiB; the codec's frames are a few MB).
    pub max_frame_bytes: u64,
    /// A frame stamped more than this ahead of the hub's clock is refused, s (default 3600: a clock set
    /// wrong, not jitter). Old stamps are accepted: recordings replay from the past.
    pub max_future_s: f64,
}

impl Default for AdmissionConfig {
    fn default() -> Self {
        Self {
            max_frame_bytes: 64 << 20,
            max_future_s: 3600.0,
        }
    }
}

/// The pacing of the map updates per layer group (`hub/map/<group>/*`): a group's changed cells coalesce
/// per tile and go out once its interval of capture time has passed (checked every `publish_interval_ms`,
/// so an interval below it acts as it).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapUpdatesConfig {
    /// `elevation` (heights, for viewers), ms (default 1000).
    pub elevation_interval_ms: u64,
    /// `surface` (heights, variances, counts, times, for analyses), ms (default 20 000: a cell seen by every
    /// frame costs one update in 20 s; each tile has its own phase in the interval, so analytics, which
    /// grades every 5 s, gets a quarter of the refined tiles fresh in each of its intervals, and a tile
    /// where the terrain changed within `change_interval_ms`).
    pub surface_interval_ms: u64,
    /// `detail` (min, max, intensity, source), ms (default 5000).
    pub detail_interval_ms: u64,
    /// A tile where a terrain change reset a cell (digging, dumping, grading: the surface moved, not only
    /// its estimate) goes out in every group within this, however long the group's interval, ms
    /// (default 10 000: half the surface interval; shorter costs more where trucks and buckets keep moving
    /// the surface — 5000 took the loading replay's updates from 0.23 to 0.25 × its clouds).
    pub change_interval_ms: u64,
    /// `overview` (heights resampled to `overview_cell_m`, whole tiles, for dashboards and WAN links), ms
    /// (default 5000).
    pub overview_interval_ms: u64,
    /// The overview's cell, m: a whole multiple of the map's cell (default 0.5; a tile is 64 × 0.5 m).
    pub overview_cell_m: f64,
}

impl Default for MapUpdatesConfig {
    fn default() -> Self {
        Self {
            elevation_interval_ms: 1000,
            surface_interval_ms: 20_000,
            detail_interval_ms: 5000,
            change_interval_ms: 10_000,
            overview_interval_ms: 5000,
            overview_cell_m: 0.5,
        }
    }
}

impl HubConfig {
    /// Checks the site name, the grid geometry, the fusion, site-cloud, snapshot and refine settings.
    pub fn validate(&self) -> Result<(), crate::HubError> {
        sitetwin_proto::keys::check_name("site", &self.site)?;
        let g = self.grid;
        let valid =
            g.cell_size_m.is_finite() && g.cell_size_m > 0.0 && (1..=1024).contains(&g.tile_cells);
        if !valid {
            return Err(crate::HubError::Config(format!(
                "grid needs cell_size_m > 0 and tile_cells in 1..=1024, got {} m and {}",
                g.cell_size_m, g.tile_cells
            )));
        }
        self.site_cloud.validate()?;
        self.snapshot.validate().map_err(crate::HubError::Config)?;
        let a = self.admission;
        if a.max_frame_bytes == 0 || !(a.max_future_s.is_finite() && a.max_future_s >= 0.0) {
            return Err(crate::HubError::Config(format!(
                "admission needs max_frame_bytes > 0 and max_future_s >= 0, got {} and {}",
                a.max_frame_bytes, a.max_future_s
            )));
        }
        self.refine.validate().map_err(crate::HubError::Config)?;
        self.fusion
            .validate()
            .map_err(|e| crate::HubError::Config(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_fusion_setting_is_a_config_error_naming_it() {
        assert!(HubConfig::default().validate().is_ok());
        let mut config = HubConfig::default();
        config.fusion.max_variance_m2 = -1.0;
        let err = config
            .validate()
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("max_variance_m2"), "{err}");
    }
}
