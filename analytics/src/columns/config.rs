//! `[columns]`: the BIM columns, their schedule, and how their progress is measured (as in the site file).

use sitetwin_core::columns::{AlignmentConfig, HeightConfig, StatusThresholds};
use std::path::PathBuf;

/// Which height rule of Algorithm 4 is reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeightRule {
    /// The robust variant: the top face, else the windowed shell rule (default: it meets the accuracy
    /// goal on the simulator's `columns` scenario; the seed's rule does not on a laser scan).
    #[default]
    Robust,
    /// The seed's rule exactly (10 mm slices, stop at T_i < ε·T_{i−1}).
    Seed,
}

/// `[columns]` of the site file and analytics config.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ColumnsConfig {
    /// The BIM model: an IFC4 file, or a CSV/JSON column list (`.ifc`, `.csv`, `.json`), relative to the
    /// site file. Empty: no column analysis.
    pub ifc: PathBuf,
    /// The schedule: CSV or MS Project XML (`.csv`, `.xml`), relative to the site file. Empty: no planned
    /// progress (every column is compared with a plan of zero).
    pub schedule: PathBuf,
    /// The sources whose clouds measure the columns (empty: every source's site-frame cloud).
    pub sources: Vec<String>,
    /// Clouds closer in capture time than this belong to one scan epoch, s (default 300).
    pub epoch_gap_s: f64,
    /// An epoch is measured once every source has sent a later cloud, or once any source is this far past
    /// it, s (default 86 400: a mast that went quiet holds the others back a day at most).
    pub epoch_max_wait_s: f64,
    /// …and once no cloud has joined it for this long on the wall clock, s (default 35: past the edges'
    /// longest resend backoff, 30 s, so a frame resent after later ones still joins its scan; 0: no wait).
    pub epoch_settle_s: f64,
    /// Algorithm 1's offset of the internal and external surfaces from the BIM faces, m (default 0.03: the
    /// seed's 5 mm suits its millimetre photogrammetry; a 10 mm laser's points spread ±30 mm about a face).
    pub offset_m: f64,
    /// Which height rule is reported (`robust` or `seed`).
    pub method: HeightRule,
    /// Algorithm 2 (`[columns.alignment]`).
    pub alignment: AlignmentConfig,
    /// Algorithm 4 (`[columns.height]`).
    pub height: HeightConfig,
    /// Status thresholds (`[columns.thresholds]`).
    pub thresholds: StatusThresholds,
    /// A scan's height is fused with the column's earlier scans of the same height when the two differ by
    /// at most this many combined standard deviations (`sitetwin_core::columns::fuse_height`; default 3;
    /// 0: every scan stands alone).
    pub fusion_gate_sigmas: f64,
}

impl Default for ColumnsConfig {
    fn default() -> Self {
        Self {
            ifc: PathBuf::new(),
            schedule: PathBuf::new(),
            sources: Vec::new(),
            epoch_gap_s: 300.0,
            epoch_max_wait_s: 86_400.0,
            epoch_settle_s: 35.0,
            offset_m: 0.03,
            method: HeightRule::default(),
            alignment: AlignmentConfig::default(),
            height: HeightConfig::default(),
            thresholds: StatusThresholds::default(),
            fusion_gate_sigmas: 3.0,
        }
    }
}

impl ColumnsConfig {
    /// Whether columns are configured.
    pub fn is_active(&self) -> bool {
        !self.ifc.as_os_str().is_empty()
    }

    /// Checks the numbers.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("columns.epoch_gap_s", self.epoch_gap_s),
            ("columns.epoch_max_wait_s", self.epoch_max_wait_s),
            ("columns.offset_m", self.offset_m),
            ("columns.height.step_m", self.height.step_m),
            ("columns.height.window_m", self.height.window_m),
            (
                "columns.alignment.max_distance_m",
                self.alignment.max_distance_m,
            ),
            (
                "columns.alignment.min_distance_m",
                self.alignment.min_distance_m,
            ),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be positive, got {v}"));
            }
        }
        if !(self.height.epsilon > 0.0 && self.height.epsilon < 1.0) {
            return Err(format!(
                "columns.height.epsilon must be in (0, 1), got {}",
                self.height.epsilon
            ));
        }
        Ok(())
    }
}
