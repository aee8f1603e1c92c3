//! `[refine]` of the hub config: which sources are refined against the map, how often, and the bounds an
//! estimate must meet ([`crate::refine`]). Off unless sources are listed.

/// `[refine]` of the hub config.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RefineConfig {
    /// Fixed sources (masts) whose `site_from_lidar` is refined (default none). Their refined pose is
    /// published with parent SITE.
    pub fixed_sources: Vec<String>,
    /// Sources on moving machines whose slow site-frame drift is corrected (default none), published
    /// with parent SITE_CORRECTION.
    pub moving_sources: Vec<String>,
    /// Capture time between two estimates of one source, s (default 10).
    pub interval_s: f64,
    /// Only the frame's points within this range of the sensor are registered, m (default 40: farther
    /// points meet the ground at grazing angles, where a 2.5D map's cell heights say little).
    pub max_range_m: f64,
    /// Voxel of the centroid downsampling of frame and reference before GICP, m (default 0.25).
    pub voxel_m: f64,
    /// Largest distance of a correspondence, m (default 0.5: several times the error to correct, well
    /// under the size of the relief that fixes it).
    pub max_correspondence_m: f64,
    /// Least share of the downsampled frame on the reference (default 0.3: a mast sees far beyond what
    /// other sources map).
    pub min_fitness: f64,
    /// Fewest downsampled frame points on the reference (default 500).
    pub min_inliers: usize,
    /// Largest inlier RMSE (nearest-point, so it includes the reference's spacing), m (default 0.2).
    pub max_rmse_m: f64,
    /// Largest change of the sensor origin in one estimate, m (default 0.2).
    pub max_correction_m: f64,
    /// Largest rotation in one estimate, degrees (default 2).
    pub max_correction_deg: f64,
    /// Reference cells need a fused-height variance at most this, m² (default 0.0025: σ ≤ 5 cm).
    pub reference_max_variance_m2: f32,
    /// Reference cells need at least this many fused points (default 1: a mast's frames cover a 5 cm
    /// cell about once, and requiring 3 left the reference too patchy: 0.5° corrected to 0.1° instead of
    /// 0.02° in `tests/refine_mast.rs`).
    pub reference_min_count: u32,
    /// The reference is the map around the frame's points, grown by this, m (default 1).
    pub region_margin_m: f64,
    /// Weight of a new estimate in the smoothed correction once `1/smoothing` have been taken; before,
    /// the running mean (default 0.3; 1 takes each estimate whole).
    pub smoothing: f64,
}

impl Default for RefineConfig {
    fn default() -> Self {
        Self {
            fixed_sources: Vec::new(),
            moving_sources: Vec::new(),
            interval_s: 10.0,
            max_range_m: 40.0,
            voxel_m: 0.25,
            max_correspondence_m: 0.5,
            min_fitness: 0.3,
            min_inliers: 500,
            max_rmse_m: 0.2,
            max_correction_m: 0.2,
            max_correction_deg: 2.0,
            reference_max_variance_m2: 0.0025,
            reference_min_count: 1,
            region_margin_m: 1.0,
            smoothing: 0.3,
        }
    }
}

impl RefineConfig {
    /// Checks the intervals and bounds.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("interval_s", self.interval_s),
            ("max_range_m", self.max_range_m),
            ("max_correspondence_m", self.max_correspondence_m),
            ("max_rmse_m", self.max_rmse_m),
            ("max_correction_m", self.max_correction_m),
            ("max_correction_deg", self.max_correction_deg),
            ("smoothing", self.smoothing),
            (
                "reference_max_variance_m2",
                f64::from(self.reference_max_variance_m2),
            ),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("refine.{key} must be finite and > 0, got {v}"));
            }
        }
        if !(self.voxel_m.is_finite() && self.voxel_m >= 0.0) {
            return Err(format!("refine.voxel_m must be ≥ 0, got {}", self.voxel_m));
        }
        if !(0.0..=1.0).contains(&self.min_fitness) || self.smoothing > 1.0 {
            return Err("refine.min_fitness and refine.smoothing must lie in [0, 1]".into());
        }
        if let Some(s) = self
            .fixed_sources
            .iter()
            .find(|s| self.moving_sources.contains(s))
        {
            return Err(format!("refine: {s} is listed as both fixed and moving"));
        }
        Ok(())
    }
}
