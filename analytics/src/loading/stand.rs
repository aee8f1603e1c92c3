//! The view of the truck stand and the truck found in it (\[OPERA\] §2.3.3): the registered clouds of every
//! source within `crop_radius_m` of the stand over the last `window_s`, its ground removed, searched for the
//! empty-truck template; a truck has arrived after `confirm_detections` matches at one pose, and has left
//! after `lost_after` checks of its exterior's fitness at that pose below `presence_share` of the first.

use super::config::LoadingConfig;
use nalgebra::Point3;
use sitetwin_core::registration::template::{NormalOrientation, TemplateMatch, TemplateModel};
use sitetwin_core::Iso3;
use std::collections::{BTreeMap, VecDeque};

/// A cloud's capture time (ns) and its points near the stand, site frame.
type StampedPoints = (i64, Vec<[f32; 3]>);

/// Recent clouds around the stand, per source: the hub publishes each source's clouds in order, but
/// sources reach analytics out of step with each other, so a view cut by one time window would hold some
/// masts and not others.
#[derive(Debug, Default)]
pub(super) struct StandView {
    frames: BTreeMap<String, VecDeque<StampedPoints>>,
}

/// A source whose newest cloud is this many windows older than the newest of all leaves the view (the hub
/// may fall behind on some sources for a while).
const STALE_WINDOWS: i64 = 4;
/// Clouds a source keeps in the view (a mast's full scans, or the newest frames of a fast LiDAR).
const FRAMES_PER_SOURCE: usize = 2;

impl StandView {
    /// Adds `source`'s cloud captured at `stamp_ns`, its points within `radius_m` of `stand_m`: each
    /// source keeps its newest [`FRAMES_PER_SOURCE`] clouds within `window_s` of its newest, and a source
    /// whose newest cloud is [`STALE_WINDOWS`] windows older than the newest of all leaves the view.
    pub(super) fn push(
        &mut self,
        source: &str,
        stamp_ns: i64,
        site_xyz: &[[f32; 3]],
        stand_m: [f64; 2],
        radius_m: f64,
        window_s: f64,
    ) {
        let r2 = radius_m * radius_m;
        let near: Vec<[f32; 3]> = site_xyz
            .iter()
            .filter(|p| {
                let (dx, dy) = (f64::from(p[0]) - stand_m[0], f64::from(p[1]) - stand_m[1]);
                dx * dx + dy * dy <= r2
            })
            .copied()
            .collect();
        let window_ns = (window_s * 1e9) as i64;
        let frames = self.frames.entry(source.to_string()).or_default();
        frames.push_back((stamp_ns, near));
        let newest = frames.iter().map(|f| f.0).max().unwrap_or(stamp_ns);
        frames.retain(|f| f.0 >= newest - window_ns);
        while frames.len() > FRAMES_PER_SOURCE {
            frames.pop_front();
        }
        let newest_all = self
            .frames
            .values()
            .filter_map(|f| f.back().map(|b| b.0))
            .max()
            .unwrap_or(stamp_ns);
        let stale_ns = STALE_WINDOWS * window_ns;
        self.frames
            .retain(|_, f| f.back().is_some_and(|b| b.0 >= newest_all - stale_ns));
    }

    /// Drops every cloud captured before `stamp_ns` (a departed truck must not be found again in a lagging
    /// source's older clouds).
    pub(super) fn forget_before(&mut self, stamp_ns: i64) {
        for frames in self.frames.values_mut() {
            frames.retain(|f| f.0 >= stamp_ns);
        }
        self.frames.retain(|_, f| !f.is_empty());
    }

    fn points(&self) -> impl Iterator<Item = &[f32; 3]> {
        self.frames.values().flatten().flat_map(|f| f.1.iter())
    }

    /// `source`'s newest cloud's points more than `above_m` above the view's ground.
    pub(super) fn newest_above(&self, source: &str, above_m: f64) -> Vec<[f32; 3]> {
        let Some(newest) = self.frames.get(source).and_then(|f| f.back()) else {
            return Vec::new();
        };
        let (_, ground) = self.above_ground(above_m);
        let cut = (ground + above_m) as f32;
        newest.1.iter().filter(|p| p[2] > cut).copied().collect()
    }

    /// Points in the view.
    pub(super) fn len(&self) -> usize {
        self.points().count()
    }

    /// The view's points more than `above_m` above its ground (its 2nd height percentile), and that ground.
    pub(super) fn above_ground(&self, above_m: f64) -> (Vec<[f32; 3]>, f64) {
        let mut z: Vec<f32> = self.points().map(|p| p[2]).collect();
        if z.is_empty() {
            return (Vec::new(), 0.0);
        }
        let k = z.len() / 50;
        let (_, ground, _) = z.select_nth_unstable_by(k, f32::total_cmp);
        let ground = f64::from(*ground);
        let cut = (ground + above_m) as f32;
        let kept = self.points().filter(|p| p[2] > cut).copied().collect();
        (kept, ground)
    }
}

/// Points above the ground near the stand below which it is bare and not searched.
pub(super) const MIN_OCCUPIED_POINTS: usize = 200;

impl StandView {
    /// Whether at least [`MIN_OCCUPIED_POINTS`] of the view's points stand more than `above_m` above its
    /// ground within `radius_m` of `centre_m`: a truck on the stand has its body there; a bare stand (the
    /// time between trucks) is not searched, which is most of the time and most of the cost.
    pub(super) fn occupied(&self, centre_m: [f64; 2], radius_m: f64, above_m: f64) -> bool {
        let (points, _) = self.above_ground(above_m);
        let r2 = radius_m * radius_m;
        points
            .iter()
            .filter(|p| {
                let (dx, dy) = (f64::from(p[0]) - centre_m[0], f64::from(p[1]) - centre_m[1]);
                dx * dx + dy * dy <= r2
            })
            .take(MIN_OCCUPIED_POINTS)
            .count()
            >= MIN_OCCUPIED_POINTS
    }
}

/// What a search of the stand found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Search {
    /// Nothing above the threshold.
    Nothing,
    /// A match, not yet confirmed.
    Candidate(TemplateMatch),
    /// Confirmed: the truck has arrived at this match.
    Arrived(TemplateMatch),
}

/// Confirms matches at one pose into an arrival.
#[derive(Debug, Default)]
pub(super) struct Detector {
    candidate: Option<Iso3>,
    hits: usize,
}

/// True when `a` and `b` are within `distance_m` and `angle_deg` of each other.
pub(super) fn same_pose(a: &Iso3, b: &Iso3, distance_m: f64, angle_deg: f64) -> bool {
    (a.translation.vector - b.translation.vector).norm() <= distance_m
        && (a.inverse() * b).rotation.angle().to_degrees() <= angle_deg
}

impl Detector {
    /// Searches `view` for the template.
    pub(super) fn search(
        &mut self,
        model: &TemplateModel,
        view: &StandView,
        stand_m: [f64; 2],
        config: &LoadingConfig,
    ) -> Search {
        let (points, ground) = view.above_ground(config.above_ground_m);
        // The template's normals point away from its base; the view's away from a point under the stand.
        let under = Point3::new(stand_m[0], stand_m[1], ground - 2.0);
        let found = match model.find(&points, NormalOrientation::AwayFrom(under)) {
            Ok(m) if m.fitness >= config.min_fitness => m,
            Ok(_) | Err(_) => {
                self.candidate = None;
                self.hits = 0;
                return Search::Nothing;
            }
        };
        let pose = found.target_from_template;
        let same = self
            .candidate
            .is_some_and(|c| same_pose(&c, &pose, config.same_pose_m, config.same_pose_deg));
        self.hits = if same { self.hits + 1 } else { 1 };
        self.candidate = Some(pose);
        if self.hits >= config.confirm_detections {
            self.candidate = None;
            self.hits = 0;
            Search::Arrived(found)
        } else {
            Search::Candidate(found)
        }
    }

    /// Forgets any candidate (a truck is standing, or has just left).
    pub(super) fn reset(&mut self) {
        self.candidate = None;
        self.hits = 0;
    }
}

/// Points a source's new clouds must have above the ground for a presence check to count them.
const MIN_PRESENCE_POINTS: usize = 200;

impl StandView {
    /// Each source's clouds captured after `since_ns`, above the view's ground (as [`Self::above_ground`]),
    /// for every source with such clouds: a source whose new clouds hold fewer than [`MIN_PRESENCE_POINTS`]
    /// points above the ground gets an empty list (it sees no truck: the stand is bare).
    pub(super) fn new_by_source(&self, since_ns: i64, above_m: f64) -> Vec<(&str, Vec<[f32; 3]>)> {
        let (_, ground) = self.above_ground(above_m);
        let cut = (ground + above_m) as f32;
        self.frames
            .iter()
            .filter(|(_, frames)| frames.iter().any(|f| f.0 > since_ns))
            .map(|(source, frames)| {
                let mut points: Vec<[f32; 3]> = frames
                    .iter()
                    .filter(|f| f.0 > since_ns)
                    .flat_map(|f| f.1.iter().filter(|p| p[2] > cut).copied())
                    .collect();
                if points.len() < MIN_PRESENCE_POINTS {
                    points.clear();
                }
                (source.as_str(), points)
            })
            .collect()
    }
}
