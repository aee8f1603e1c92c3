//! Refining sources against the map (issue #5): a fixed mast's extrinsic, a moving machine's slow drift.
//!
//! For a source listed in `[refine]`, every `interval_s` of capture time one of its frames is registered
//! ([`refine_pose`], GICP) against the map's cells last observed by *other* sources ([`map_reference`]).
//! An accepted estimate is smoothed ([`CorrectionSmoother`]) into the source's correction `C`, a site-frame
//! transform: its frames are fused with `C · reported_site_from_sensor` from then on, and `C` is published
//! as a `SensorCalibration` (method `gicp`, residual the RMSE) on the source's calibration key — for a
//! fixed source (parent SITE) as the refined `site_from_lidar = C · reported`, for a moving one (parent
//! SITE_CORRECTION) as `C` itself, `corrected_site_from_reported_site`.
//!
//! Idempotency: an edge that applies a calibration stamps its frames with its `stamp_ns`
//! (`CloudFrame.calibration_stamp_ns`). The refiner keeps each correction it published by stamp, and fuses
//! a frame carrying stamp `s` with `C_latest · C_s⁻¹ · site_from_sensor`: only what the frame does not
//! already include. A stamp it does not know (0, a sphere registration, or one published before a hub
//! restart) counts as no correction applied.

use sitetwin_core::elevation::{map_reference, ElevationMap, ReferenceFilter, SiteRect};
use sitetwin_core::registration::refine::{pose_change, refine_pose, RefineGate, Refusal};
use sitetwin_core::registration::smooth::CorrectionSmoother;
use sitetwin_core::registration::IcpConfig;
use sitetwin_core::{Iso3, PointCloud};
use std::collections::{BTreeMap, HashMap};

pub use crate::refine_config::RefineConfig;

/// Corrections remembered per source for frames that carry their stamp.
const KEPT_STAMPS: usize = 256;

/// What kind of pose a source's frames carry, and so how its correction is published.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceKind {
    /// A fixed sensor (a mast): the refined `site_from_lidar` is published, parent SITE.
    Fixed,
    /// A sensor on a moving machine: the site-frame correction of its pose, parent SITE_CORRECTION.
    Moving,
}

/// How one source's refinement stands.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceRefinement {
    /// Source name.
    pub source: String,
    /// Fixed or moving.
    pub kind: SourceKind,
    /// Estimates accepted.
    pub accepted: u64,
    /// Estimates refused.
    pub refused: u64,
    /// The smoothed correction applied, `corrected_site_from_reported_site` (identity before any).
    pub correction: Iso3,
    /// The reported pose of the last frame estimated on, uncorrected (for a fixed source, its nominal).
    pub reported_site_from_sensor: Option<Iso3>,
    /// Inlier RMSE of the last accepted estimate, m.
    pub rmse_m: f64,
    /// Why the last refused estimate was refused.
    pub last_refusal: Vec<String>,
}

/// A correction to publish on the source's calibration key.
#[derive(Debug, Clone, PartialEq)]
pub struct Publication {
    /// Source name.
    pub source: String,
    /// Fixed or moving.
    pub kind: SourceKind,
    /// The calibration's stamp, unique and increasing per source, ns.
    pub stamp_ns: i64,
    /// For [`SourceKind::Fixed`] the refined `site_from_sensor`; for moving, the correction.
    pub parent_from_sensor: Iso3,
    /// Inlier RMSE, m.
    pub residual_m: f64,
}

#[derive(Debug)]
struct State {
    report: SourceRefinement,
    smoother: CorrectionSmoother,
    next_due_ns: Option<i64>,
    published: BTreeMap<i64, Iso3>,
    last_stamp_ns: i64,
}

/// The refinement state of every listed source.
#[derive(Debug, Default)]
pub struct Refiner {
    config: RefineConfig,
    state: HashMap<String, State>,
}

impl Refiner {
    /// A refiner for `config`.
    pub fn new(config: RefineConfig) -> Self {
        Self {
            config,
            state: HashMap::new(),
        }
    }

    fn kind(&self, source: &str) -> Option<SourceKind> {
        let listed = |list: &[String]| list.iter().any(|s| s == source);
        if listed(&self.config.fixed_sources) {
            Some(SourceKind::Fixed)
        } else if listed(&self.config.moving_sources) {
            Some(SourceKind::Moving)
        } else {
            None
        }
    }

    /// The pose to fuse a frame of `source` with: `C_latest · C_applied⁻¹ · site_from_sensor`, where
    /// `C_applied` is the correction published under `calibration_stamp_ns` (identity if unknown).
    pub fn corrected(
        &self,
        source: &str,
        site_from_sensor: &Iso3,
        calibration_stamp_ns: i64,
    ) -> Iso3 {
        match self.state.get(source) {
            Some(s) => {
                s.report.correction * s.applied_inverse(calibration_stamp_ns) * site_from_sensor
            }
            None => *site_from_sensor,
        }
    }

    /// Refines `source` on this frame if it is listed and its interval has passed (capture time), and
    /// returns what to publish when an estimate was accepted. `site_from_sensor` and
    /// `calibration_stamp_ns` are as the frame carries them; `now_ns` is the wall clock for the stamp.
    pub fn observe(
        &mut self,
        map: &mut ElevationMap,
        source: &str,
        frame: (&PointCloud, &Iso3, i64, i64),
        now_ns: i64,
    ) -> Option<Publication> {
        let (all_points, site_from_sensor, calibration_stamp_ns, stamp_ns) = frame;
        let kind = self.kind(source)?;
        let config = &self.config;
        let state = self
            .state
            .entry(source.to_string())
            .or_insert_with(|| State {
                report: SourceRefinement {
                    source: source.to_string(),
                    kind,
                    accepted: 0,
                    refused: 0,
                    correction: Iso3::identity(),
                    reported_site_from_sensor: None,
                    rmse_m: f64::NAN,
                    last_refusal: Vec::new(),
                },
                smoother: CorrectionSmoother::new(config.smoothing),
                next_due_ns: None,
                published: BTreeMap::new(),
                last_stamp_ns: 0,
            });
        let due = *state.next_due_ns.get_or_insert(stamp_ns);
        if stamp_ns < due {
            return None;
        }
        state.next_due_ns = Some(stamp_ns + (config.interval_s * 1e9) as i64);
        let points = &within_range(all_points, config.max_range_m);
        let reported = state.applied_inverse(calibration_stamp_ns) * site_from_sensor;
        state.report.reported_site_from_sensor = Some(reported);
        let initial = state.report.correction * reported;
        let exclude = map.source_id(source).ok()?;
        let reference = map_reference(
            map,
            &region(points, &initial, config.region_margin_m),
            &ReferenceFilter {
                exclude,
                max_variance_m2: config.reference_max_variance_m2,
                min_count: config.reference_min_count,
            },
        );
        let outcome = refine_pose(points, &initial, &reference, &config.icp(), &config.gate());
        let refined = match outcome.result {
            Ok(refined) => refined,
            Err(refusals) => {
                state.refused(&refusals, reference.len());
                return None;
            }
        };
        let rmse_m = outcome.registration.map_or(f64::NAN, |r| r.rmse_m);
        // The estimate of the whole correction: the change found on top of the one applied.
        let estimate = refined.correction * state.report.correction;
        let correction = state.smoother.update(&estimate);
        state.report.correction = correction;
        state.report.accepted += 1;
        state.report.rmse_m = rmse_m;
        let stamp_ns = now_ns.max(state.last_stamp_ns + 1);
        state.last_stamp_ns = stamp_ns;
        state.published.insert(stamp_ns, correction);
        while state.published.len() > KEPT_STAMPS {
            state.published.pop_first();
        }
        let (moved_m, turned_rad) = pose_change(&reported, &(correction * reported));
        tracing::info!(
            source,
            rmse_mm = rmse_m * 1e3,
            inliers = outcome.inliers,
            reference_points = reference.len(),
            correction_mm = moved_m * 1e3,
            correction_deg = turned_rad.to_degrees(),
            "refined against the map; publishing the correction"
        );
        Some(Publication {
            source: source.to_string(),
            kind,
            stamp_ns,
            parent_from_sensor: match kind {
                SourceKind::Fixed => correction * reported,
                SourceKind::Moving => correction,
            },
            residual_m: rmse_m,
        })
    }

    /// Every listed source seen so far, by name.
    pub fn results(&self) -> Vec<SourceRefinement> {
        let mut out: Vec<SourceRefinement> =
            self.state.values().map(|s| s.report.clone()).collect();
        out.sort_by(|a, b| a.source.cmp(&b.source));
        out
    }

    /// Health gauges: totals, and per source the size of its correction at the sensor.
    pub fn gauges(&self) -> Vec<(String, f64)> {
        let results = self.results();
        let mut out = vec![
            (
                "refinements_accepted".to_string(),
                results.iter().map(|r| r.accepted as f64).sum(),
            ),
            (
                "refinements_refused".to_string(),
                results.iter().map(|r| r.refused as f64).sum(),
            ),
        ];
        for r in &results {
            let reported = r.reported_site_from_sensor.unwrap_or_else(Iso3::identity);
            let (m, rad) = pose_change(&reported, &(r.correction * reported));
            out.push((format!("refine_correction_mm.{}", r.source), m * 1e3));
            out.push((
                format!("refine_correction_deg.{}", r.source),
                rad.to_degrees(),
            ));
        }
        out
    }
}

impl State {
    fn applied_inverse(&self, calibration_stamp_ns: i64) -> Iso3 {
        self.published
            .get(&calibration_stamp_ns)
            .map_or_else(Iso3::identity, Iso3::inverse)
    }

    fn refused(&mut self, refusals: &[Refusal], reference_points: usize) {
        self.report.refused += 1;
        self.report.last_refusal = refusals.iter().map(ToString::to_string).collect();
        tracing::debug!(
            source = self.report.source,
            reference_points,
            "refinement refused: {}",
            self.report.last_refusal.join("; ")
        );
    }
}

/// The points of `cloud` within `max_range_m` of its origin.
fn within_range(cloud: &PointCloud, max_range_m: f64) -> PointCloud {
    let max2 = (max_range_m * max_range_m) as f32;
    let xyz = cloud
        .xyz
        .iter()
        .filter(|p| p[0] * p[0] + p[1] * p[1] + p[2] * p[2] <= max2)
        .copied()
        .collect();
    PointCloud::from_xyz(xyz)
}

/// The site rectangle around `points` seen from `site_from_sensor`, grown by `margin_m`.
fn region(points: &PointCloud, site_from_sensor: &Iso3, margin_m: f64) -> SiteRect {
    let mut rect = SiteRect {
        min_x_m: f64::INFINITY,
        min_y_m: f64::INFINITY,
        max_x_m: f64::NEG_INFINITY,
        max_y_m: f64::NEG_INFINITY,
    };
    for p in &points.xyz {
        let q = site_from_sensor * nalgebra::Point3::from(p.map(f64::from));
        if q.x.is_finite() && q.y.is_finite() {
            rect.min_x_m = rect.min_x_m.min(q.x - margin_m);
            rect.min_y_m = rect.min_y_m.min(q.y - margin_m);
            rect.max_x_m = rect.max_x_m.max(q.x + margin_m);
            rect.max_y_m = rect.max_y_m.max(q.y + margin_m);
        }
    }
    rect
}

impl RefineConfig {
    /// The registration settings.
    pub fn icp(&self) -> IcpConfig {
        IcpConfig {
            voxel_m: self.voxel_m,
            max_correspondence_m: self.max_correspondence_m,
            ..IcpConfig::gicp()
        }
    }

    /// The acceptance bounds.
    pub fn gate(&self) -> RefineGate {
        RefineGate {
            min_fitness: self.min_fitness,
            min_inliers: self.min_inliers,
            max_rmse_m: self.max_rmse_m,
            max_translation_m: self.max_correction_m,
            max_rotation_rad: self.max_correction_deg.to_radians(),
        }
    }
}

#[cfg(test)]
#[path = "refine_tests.rs"]
mod tests;
