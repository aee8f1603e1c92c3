//! Registering fixed LiDARs from calibration spheres before their frames are fused.
//!
//! A source listed in `[calibration] sphere_sources` (a mast) starts unregistered: its frames are held
//! while the points near each surveyed sphere are gathered, and after each frame
//! [`register_spheres`] is tried on what has been gathered. On success the source's `site_from_lidar`
//! replaces the nominal extrinsic its frames carry, for the held frames and every later one; after
//! `max_frames` without success the held frames are fused with the nominal extrinsic and the failure is
//! reported. When the input ends first, what has been gathered is registered as it would be at
//! `max_frames`. Sources not listed pass through with the pose their frames carry.

use nalgebra::Point3;
use sitetwin_core::registration::targets::{
    crop_targets, register_spheres, SphereRegistration, SurveyedSphere, TargetConfig,
};
use sitetwin_core::Iso3;
use std::collections::HashMap;

/// `[calibration]` of the hub config.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibrationConfig {
    /// Sources registered from the spheres (fixed masts; default none).
    pub sphere_sources: Vec<String>,
    /// The surveyed spheres (`[[calibration.spheres]]`: `id`, `site_m`, `radius_m`).
    pub spheres: Vec<SurveyedSphere>,
    /// Crop and fit settings.
    pub targets: TargetConfig,
    /// Frames gathered before the first attempt (default 5): a fixed LiDAR's non-repeating pattern
    /// covers more of each sphere with every frame, and the noise averages out.
    pub min_frames: usize,
    /// Spheres wanted before accepting a registration early (default 4): fewer (down to
    /// `targets.min_spheres`) are accepted only once `max_frames` have been gathered, since a sparse
    /// sensor finds its far spheres late and three spheres leave no redundancy.
    pub preferred_spheres: usize,
    /// Inliers wanted on every sphere used before accepting early (default 100): a cap of `n` points
    /// with range noise σ fixes its centre to about 2σ/√n, and the sphere centres' errors reach the
    /// far side of the site through the lever arm of the rotation.
    pub target_inliers: usize,
    /// Frames gathered (and held back from the map) before accepting what there is, or giving up
    /// (default 60: two minutes at the masts' 2 s scans). Dense sensors stop long before on
    /// `target_inliers` (the `loading` HAP masts after 8–20 frames); the budget is for sparse ones: the
    /// Mid-360 on the `loading` stand has 35–46 inliers on its far spheres after 30 frames (6.9 mm site
    /// error at 1 cm noise) and 74–218 after 60 (2.6 mm).
    pub max_frames: usize,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        Self {
            sphere_sources: Vec::new(),
            spheres: Vec::new(),
            targets: TargetConfig::default(),
            min_frames: 5,
            preferred_spheres: 4,
            target_inliers: 100,
            max_frames: 60,
        }
    }
}

/// How a source was registered.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceCalibration {
    /// Source name.
    pub source: String,
    /// The extrinsic its frames carried.
    pub nominal_site_from_lidar: Iso3,
    /// The registration, or why there is none (the nominal extrinsic is used then).
    pub outcome: Result<SphereRegistration, String>,
    /// Frames gathered.
    pub frames: usize,
}

impl SourceCalibration {
    /// The extrinsic to fuse this source's frames with.
    pub fn site_from_lidar(&self) -> Iso3 {
        match &self.outcome {
            Ok(reg) => reg.site_from_lidar,
            Err(_) => self.nominal_site_from_lidar,
        }
    }
}

/// What to do with a frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// Fuse it with this extrinsic.
    Fuse(Iso3),
    /// Hold it: the source is being registered.
    Hold,
    /// The source's registration just ended: fuse the held frames and this one with its extrinsic.
    Resolved(SourceCalibration),
}

#[derive(Debug)]
enum State {
    Gathering {
        nominal: Iso3,
        crops: Vec<Vec<Point3<f64>>>,
        frames: usize,
        /// Points gathered at the last attempt: an attempt on the same points gives the same outcome.
        tried_points: usize,
    },
    Done(SourceCalibration),
}

/// The registration state of every source.
#[derive(Debug, Default)]
pub struct Calibrator {
    config: CalibrationConfig,
    state: HashMap<String, State>,
}

impl Calibrator {
    /// A calibrator for `config`.
    pub fn new(config: CalibrationConfig) -> Self {
        Self {
            config,
            state: HashMap::new(),
        }
    }

    /// Takes a frame of `source` carrying `nominal` (its `site_from_sensor`) with `lidar_xyz` in the
    /// LiDAR frame, and says what to do with it.
    pub fn observe(&mut self, source: &str, nominal: &Iso3, lidar_xyz: &[[f32; 3]]) -> Step {
        if !self.config.sphere_sources.iter().any(|s| s == source) {
            return Step::Fuse(*nominal);
        }
        let config = &self.config;
        let state = self
            .state
            .entry(source.to_string())
            .or_insert_with(|| State::Gathering {
                nominal: *nominal,
                crops: vec![Vec::new(); config.spheres.len()],
                frames: 0,
                tried_points: 0,
            });
        let (first, crops, frames, tried_points) = match state {
            State::Done(done) => return Step::Fuse(done.site_from_lidar()),
            State::Gathering {
                nominal,
                crops,
                frames,
                tried_points,
            } => (*nominal, crops, frames, tried_points),
        };
        let moved_m = (first.translation.vector - nominal.translation.vector).norm();
        if moved_m > 0.01 {
            tracing::warn!(
                source,
                moved_m,
                "a sphere-registered source's nominal pose moved"
            );
        }
        let lidar_from_site = first.inverse();
        let new = crop_targets(
            lidar_xyz,
            &lidar_from_site,
            &config.spheres,
            config.targets.crop_margin_m,
        );
        for (crop, more) in crops.iter_mut().zip(new) {
            crop.extend(more);
        }
        *frames += 1;
        if *frames < config.min_frames.min(config.max_frames) {
            return Step::Hold;
        }
        // Retried only once the crops have grown by a quarter (or at the budget's end): the fits cost
        // in proportion to the points, so retrying every frame cost O(frames²) and stalled the hub for
        // seconds per frame on a mast that never finds all its spheres.
        let gathered: usize = crops.iter().map(Vec::len).sum();
        let last_chance = *frames >= config.max_frames;
        if !last_chance && *tried_points > 0 && gathered * 4 < *tried_points * 5 {
            return Step::Hold;
        }
        *tried_points = gathered.max(1);
        let outcome = consistent(
            register_spheres(crops, &config.spheres, &config.targets),
            config,
        );
        let (used, fewest_inliers) = outcome.as_ref().map_or((0, 0), |r| {
            let used = r.spheres.iter().filter(|s| s.used);
            (
                used.clone().count(),
                used.map(|s| s.inliers).min().unwrap_or(0),
            )
        });
        let enough = used >= config.preferred_spheres.min(config.spheres.len())
            && fewest_inliers >= config.target_inliers;
        if !enough && *frames < config.max_frames {
            return Step::Hold;
        }
        let done = SourceCalibration {
            source: source.to_string(),
            nominal_site_from_lidar: first,
            outcome,
            frames: *frames,
        };
        log(&done);
        *state = State::Done(done.clone());
        Step::Resolved(done)
    }

    /// Ends the gathering of every source still at it (at shutdown): what has been gathered is registered
    /// as it would be after `max_frames` (fewer spheres or inliers accepted), so a run shorter than a
    /// sparse sensor's budget still registers it; a failure keeps the nominal extrinsic.
    pub fn finish(&mut self) -> Vec<SourceCalibration> {
        let mut out = Vec::new();
        for (source, state) in &mut self.state {
            if let State::Gathering {
                nominal,
                crops,
                frames,
                ..
            } = state
            {
                let outcome = if *frames == 0 {
                    Err("no frames gathered (input ended)".to_string())
                } else {
                    consistent(
                        register_spheres(crops, &self.config.spheres, &self.config.targets),
                        &self.config,
                    )
                    .map_err(|e| format!("{e} after {frames} frames (input ended)"))
                };
                let done = SourceCalibration {
                    source: source.clone(),
                    nominal_site_from_lidar: *nominal,
                    outcome,
                    frames: *frames,
                };
                log(&done);
                *state = State::Done(done.clone());
                out.push(done);
            }
        }
        out
    }

    /// Every registration that has ended, by source name.
    pub fn results(&self) -> Vec<SourceCalibration> {
        let mut out: Vec<SourceCalibration> = self
            .state
            .values()
            .filter_map(|s| match s {
                State::Done(done) => Some(done.clone()),
                State::Gathering { .. } => None,
            })
            .collect();
        out.sort_by(|a, b| a.source.cmp(&b.source));
        out
    }
}

/// A registration whose spheres disagree with the survey by more than [`MAX_RMS_FACTOR`] times
/// `targets.max_residual_m` (RMS) is refused: with three spheres there is no redundancy to leave a false
/// fit out (a worker's helmet, a column's edge), and fusing with it is worse than the nominal extrinsic —
/// on `columns`, a 106 mm RMS registration put a mast 441 mm off where the nominal one was 230 mm.
fn consistent<E: std::fmt::Display>(
    outcome: Result<SphereRegistration, E>,
    config: &CalibrationConfig,
) -> Result<SphereRegistration, String> {
    let reg = outcome.map_err(|e| e.to_string())?;
    let bound_m = MAX_RMS_FACTOR * config.targets.max_residual_m;
    if reg.rms_m > bound_m {
        return Err(format!(
            "the spheres disagree with the survey: RMS residual {:.1} mm over {:.1} mm",
            reg.rms_m * 1e3,
            bound_m * 1e3
        ));
    }
    Ok(reg)
}

/// How many times `targets.max_residual_m` a registration's RMS residual may reach.
pub const MAX_RMS_FACTOR: f64 = 2.5;

fn log(done: &SourceCalibration) {
    match &done.outcome {
        Ok(reg) => {
            let moved = reg.site_from_lidar.translation.vector
                - done.nominal_site_from_lidar.translation.vector;
            let turned = reg
                .site_from_lidar
                .rotation
                .angle_to(&done.nominal_site_from_lidar.rotation)
                .to_degrees();
            tracing::info!(
                source = done.source,
                spheres = reg.spheres.iter().filter(|s| s.used).count(),
                rms_mm = reg.rms_m * 1e3,
                correction_mm = moved.norm() * 1e3,
                correction_deg = turned,
                "registered from spheres"
            );
        }
        Err(reason) => tracing::warn!(
            source = done.source,
            frames = done.frames,
            "not registered from spheres, using the nominal extrinsic: {reason}"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(max_frames: usize) -> CalibrationConfig {
        CalibrationConfig {
            sphere_sources: vec!["mast".into()],
            spheres: vec![SurveyedSphere {
                id: "S1".into(),
                site_m: [5.0, 0.0, 1.6],
                radius_m: 0.25,
            }],
            max_frames,
            ..CalibrationConfig::default()
        }
    }

    #[test]
    fn unlisted_sources_pass_through_with_their_own_pose() {
        let mut c = Calibrator::new(config(3));
        let pose = Iso3::translation(1.0, 2.0, 3.0);
        assert_eq!(
            c.observe("excavator1", &pose, &[[0.0; 3]]),
            Step::Fuse(pose)
        );
        assert!(c.results().is_empty());
    }

    /// A mast that never sees its spheres is held `max_frames` frames, then resolves as a failure with
    /// its nominal pose, which its later frames keep.
    #[test]
    fn a_source_without_spheres_resolves_with_its_nominal_pose_after_max_frames() {
        let mut c = Calibrator::new(config(3));
        let nominal = Iso3::translation(15.0, -7.0, 6.0);
        let empty = [[100.0f32, 0.0, 0.0]];
        assert_eq!(c.observe("mast", &nominal, &empty), Step::Hold);
        assert_eq!(c.observe("mast", &nominal, &empty), Step::Hold);
        let Step::Resolved(done) = c.observe("mast", &nominal, &empty) else {
            panic!("the third frame resolves");
        };
        assert_eq!(done.frames, 3);
        assert!(
            done.outcome
                .as_ref()
                .is_err_and(|e| e.contains("0 of 1 spheres")),
            "{done:?}"
        );
        assert_eq!(done.site_from_lidar(), nominal);
        assert_eq!(c.observe("mast", &nominal, &empty), Step::Fuse(nominal));
        assert_eq!(c.results(), vec![done]);
    }

    #[test]
    fn finish_resolves_what_is_still_gathering() {
        let mut c = Calibrator::new(config(30));
        let nominal = Iso3::identity();
        assert_eq!(c.observe("mast", &nominal, &[]), Step::Hold);
        let finished = c.finish();
        assert_eq!(finished.len(), 1);
        assert!(
            finished[0]
                .outcome
                .as_ref()
                .is_err_and(|e| e.contains("input ended")),
            "{finished:?}"
        );
        assert_eq!(c.observe("mast", &nominal, &[]), Step::Fuse(nominal));
    }
}
