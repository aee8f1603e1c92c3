//! `[loading]`, `[trucks]` and `[pit]` of the analytics config: `[trucks]` and `[pit]` are the site file's
//! keys (`sitetwin sim record` writes them; docs/recording.md), `[loading]` tunes the analysis.

use std::path::PathBuf;

/// The trucks' template and stand (\[OPERA\] §2.3.3: the empty truck P_d with its vessel corners O_d).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trucks {
    /// The empty truck's point cloud (PLY, PCD, LAS/LAZ), template frame; relative to the site file.
    pub template: PathBuf,
    /// The vessel's four inner rim corners, template frame, in order around the rim, `[x, y, z]` m.
    pub vessel_corners_m: [[f64; 3]; 4],
    /// The vessel floor's height, template frame, m.
    pub floor_z_m: f64,
    /// Rated vessel volume, m³.
    pub rated_volume_m3: f64,
    /// Stand (truck centre), site frame, m.
    pub stand_m: [f64; 2],
    /// Heading at the stand, rad.
    pub heading_rad: f64,
    /// Trucks stop within this distance of the stand, m.
    pub stand_radius_m: f64,
    /// The trucks' ids in the order they arrive (empty: `truck1`, `truck2`, … by arrival).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ids: Vec<String>,
    /// A load is complete at this share of the rated volume (default 0.9).
    #[serde(default = "default_complete_at")]
    pub complete_at: f64,
}

fn default_complete_at() -> f64 {
    0.9
}

/// The soil pit (\[OPERA\] §2.3.2).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pit {
    /// Outline, site frame, `[[x, y], …]` m.
    pub polygon_m: Vec<[f64; 2]>,
    /// The excavator that digs it (a `[[machines]]` id).
    pub machine: String,
    /// The machine's reach around its swing centre, `[nearest, farthest]` m (from its kinematics:
    /// `sim record` writes it from the machine's `dh_a_m`; absent, `sitetwin replay` takes it from the
    /// machine's description — URDF, preset or DH table — and without one there is no reach limit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reach_m: Option<[f64; 2]>,
}

/// How loading is measured (`[loading]`). Times are capture times.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LoadingConfig {
    /// The stand view is every cloud of the last this many seconds within `crop_radius_m` of the stand, s.
    pub window_s: f64,
    /// Radius of the stand view around the stand, m.
    pub crop_radius_m: f64,
    /// Stand-view points this far above its ground (the 2nd percentile of its heights) are matched, m.
    pub above_ground_m: f64,
    /// While no truck stands, the template is searched for this often, s.
    pub detect_interval_s: f64,
    /// A match counts from this fitness (\[OPERA\]: a threshold on the registration's fitness).
    pub min_fitness: f64,
    /// A truck has arrived after this many matches in a row at the same pose.
    pub confirm_detections: usize,
    /// Two matches are the same pose within this distance, m ...
    pub same_pose_m: f64,
    /// ... and this angle, degrees.
    pub same_pose_deg: f64,
    /// While a truck stands, its fitness at its pose is checked this often, s.
    pub track_interval_s: f64,
    /// A check finds the truck when the fitness of the template's exterior (without the vessel's inside,
    /// which a load hides) at its pose, in each source's new clouds, is at least this share of that source's
    /// first check (the median over sources).
    pub presence_share: f64,
    /// The truck has left after this many checks in a row that do not find it.
    pub lost_after: usize,
    /// An estimate is used when its survey holds at least this many scans since the load last changed (the
    /// first scans after a dump often still hold the bucket, or soil still falling) ...
    pub min_survey_scans: usize,
    /// ... and observed at least this share of the vessel's area (the rest is padded).
    pub min_observed_share: f64,
    /// A pass is a step of the volume of at least this much, m³ ...
    pub min_pass_m3: f64,
    /// ... that holds for this many estimates.
    pub pass_confirm: usize,
    /// A cloud captured within this long of a bucket over the vessel is not used for the volume, s (0: no gate).
    pub bucket_gate_s: f64,
    /// The bucket is over the vessel within this horizontal margin of its outline, m.
    pub bucket_margin_m: f64,
    /// The pit's height map is every cloud of the last this many seconds inside its polygon, s.
    pub pit_window_s: f64,
    /// An excavation point is computed and published this often, s.
    pub excavation_interval_s: f64,
    /// A truck found at the stand is named by the newest `TruckTag` read at most this long before its
    /// arrival (and since the previous truck left), s.
    pub tag_max_age_s: f64,
}

impl Default for LoadingConfig {
    fn default() -> Self {
        Self {
            window_s: 4.0,
            crop_radius_m: 8.0,
            above_ground_m: 0.25,
            detect_interval_s: 2.0,
            min_fitness: 0.35,
            confirm_detections: 2,
            same_pose_m: 0.3,
            same_pose_deg: 5.0,
            track_interval_s: 4.0,
            presence_share: 0.6,
            lost_after: 2,
            min_survey_scans: 3,
            min_observed_share: 0.5,
            min_pass_m3: 0.25,
            pass_confirm: 5,
            bucket_gate_s: 1.0,
            bucket_margin_m: 1.0,
            pit_window_s: 10.0,
            excavation_interval_s: 5.0,
            tag_max_age_s: 300.0,
        }
    }
}

impl LoadingConfig {
    /// Checks every interval and threshold.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("loading.window_s", self.window_s),
            ("loading.crop_radius_m", self.crop_radius_m),
            ("loading.detect_interval_s", self.detect_interval_s),
            ("loading.track_interval_s", self.track_interval_s),
            ("loading.same_pose_m", self.same_pose_m),
            ("loading.same_pose_deg", self.same_pose_deg),
            ("loading.min_pass_m3", self.min_pass_m3),
            ("loading.pit_window_s", self.pit_window_s),
            ("loading.excavation_interval_s", self.excavation_interval_s),
            ("loading.tag_max_age_s", self.tag_max_age_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be positive, got {v}"));
            }
        }
        if !(0.0..=1.0).contains(&self.min_fitness) {
            return Err(format!(
                "loading.min_fitness must be in 0..1, got {}",
                self.min_fitness
            ));
        }
        if !(0.0..=1.0).contains(&self.min_observed_share) {
            return Err(format!(
                "loading.min_observed_share must be in 0..1, got {}",
                self.min_observed_share
            ));
        }
        if !(self.presence_share > 0.0 && self.presence_share <= 1.0) {
            return Err(format!(
                "loading.presence_share must be in (0, 1], got {}",
                self.presence_share
            ));
        }
        if self.confirm_detections == 0 || self.lost_after == 0 || self.pass_confirm == 0 {
            return Err(
                "loading.confirm_detections, lost_after and pass_confirm must be at least 1".into(),
            );
        }
        Ok(())
    }
}
