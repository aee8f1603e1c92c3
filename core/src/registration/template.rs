//! Template registration (\[OPERA\] §2.3.3): finding a known object — the empty truck — in a live cloud,
//! with its pose `target_from_template` and how well it fits.
//!
//! 1. Both clouds are voxel-downsampled and described by normals and FPFH ([`super::features`]); the
//!    template's normals point away from its base centre (it is sampled from all around), the target's
//!    as the caller says (toward the sensor, for a live frame).
//! 2. Correspondences: mutual nearest neighbours in feature space ([`match_features`]).
//! 3. RANSAC on three correspondences, as Open3D's feature-matching RANSAC: a sample whose three edge
//!    lengths differ between the clouds by more than `edge_similarity` is skipped before any fit
//!    (Open3D's `CorrespondenceCheckerBasedOnEdgeLength`), then [`fit_rigid`](super::rigid::fit_rigid),
//!    and a fit that leaves one of its own pairs farther apart than the inlier distance is skipped too.
//!    A hypothesis is ranked by its fitness on 1 000 template points spread over the template (not by
//!    the correspondences it explains: on a partial view with clutter most correspondences are wrong,
//!    and a wrong pose can explain more of them). Sampling stops at the count that draws an all-inlier
//!    sample with `confidence` for the best hypothesis' share `w` of agreeing correspondences,
//!    `ln(1 − c) / ln(1 − w³)`, or at `max_iterations`.
//! 4. The best hypothesis is refitted on its agreeing correspondences and refined by point-to-point ICP,
//!    at the inlier distance and then at half of it.
//! 5. Fitness: the share of (downsampled) template points with a target point within the inlier distance.
//!
//! A target without the object is no error: the result has a low fitness, and the caller decides with a
//! threshold. Cost: describing is that of [`super::features`]; RANSAC O(iterations · correspondences) at
//! worst plus O(1 000 log n) per hypothesis that passes the checks; ICP O(iterations · m log n) for `m`
//! template and `n` target points. On the synthetic stand of the tests (13 000 template and 20 000
//! target points) a match takes a few seconds in a debug build, most of it describing the target.

#[path = "template_search.rs"]
mod search;

pub use super::features::NormalOrientation;
use super::features::{
    downsample, estimate_normals, flatness, fpfh, match_features, point_tree, Fpfh,
};
use crate::Iso3;
use nalgebra::Point3;
#[cfg(test)]
use search::edge_lengths_agree;
use search::{ransac, refine_icp, score};

/// Fewest points (after downsampling, with a normal) a cloud must have: descriptors of fewer say nothing.
pub const MIN_POINTS: usize = 10;

/// Template points a RANSAC hypothesis is scored on.
const SCORE_POINTS: usize = 1000;

/// Settings of [`match_template`]; the defaults suit a truck seen by a site LiDAR (2 cm noise).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TemplateConfig {
    /// Voxel of the downsampling both clouds get first, m (default 0.1).
    pub voxel_m: f64,
    /// Neighbourhood radius of the normals, m (default 0.25: 2.5 voxels).
    pub normal_radius_m: f64,
    /// Neighbourhood radius of the FPFH descriptors, m (default 0.5: 5 voxels, as Open3D's tutorial).
    pub feature_radius_m: f64,
    /// Most neighbours a normal or descriptor uses, the nearest (default 100).
    pub max_neighbours: usize,
    /// Points whose descriptor has more than this [`flatness`] take no part in matching (default 0.6):
    /// on flat ground every descriptor looks alike. They still count for ICP and fitness. 1 keeps all.
    pub max_flatness: f32,
    /// Keep only mutual feature matches (default true).
    pub mutual_filter: bool,
    /// RANSAC samples at most (default 1 000 000: a sample the edge check rejects costs ≈ 0.1 µs).
    pub max_iterations: usize,
    /// Probability of drawing one all-inlier sample at which RANSAC stops early (default 0.999).
    pub confidence: f64,
    /// Least ratio of matching edge lengths in a sample, in (0, 1] (default 0.9, Open3D's).
    pub edge_similarity: f64,
    /// A template point is an inlier when a target point is this close after alignment, m (default 0.15:
    /// 1.5 voxels); also the correspondence distance of ICP.
    pub inlier_distance_m: f64,
    /// ICP iterations at most, per stage (default 30; two stages).
    pub icp_iterations: usize,
    /// Seed of the sampler, so a match repeats (default 1).
    pub seed: u64,
}

impl Default for TemplateConfig {
    fn default() -> Self {
        Self {
            voxel_m: 0.1,
            normal_radius_m: 0.25,
            feature_radius_m: 0.5,
            max_neighbours: 100,
            max_flatness: 0.6,
            mutual_filter: true,
            max_iterations: 1_000_000,
            confidence: 0.999,
            edge_similarity: 0.9,
            inlier_distance_m: 0.15,
            icp_iterations: 30,
            seed: 1,
        }
    }
}

/// Where the template was found and how well it fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TemplateMatch {
    /// Maps template points into the target's frame (identity when no hypothesis was found).
    pub target_from_template: Iso3,
    /// Share of the downsampled template points with a target point within the inlier distance, 0–1.
    /// A partial view of the object scores below 1: only the faces the sensor sees can match.
    pub fitness: f64,
    /// RMS distance of the inliers to their nearest target points, m (0 without inliers).
    pub rmse_m: f64,
    /// Template points with a target point within the inlier distance.
    pub inliers: usize,
    /// Downsampled template points with a normal (the denominator of `fitness`).
    pub template_points: usize,
    /// RANSAC samples drawn.
    pub ransac_iterations: usize,
    /// Feature correspondences RANSAC sampled from.
    pub correspondences: usize,
    /// ICP iterations run.
    pub icp_iterations: usize,
}

/// Why no match could be attempted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TemplateError {
    /// A cloud has too few usable points after downsampling.
    #[error("the {cloud} has {points} usable points after downsampling, at least {needed} needed")]
    TooFewPoints {
        /// `"template"` or `"target"`.
        cloud: &'static str,
        /// Points left (downsampled, with a normal).
        points: usize,
        /// [`MIN_POINTS`].
        needed: usize,
    },
    /// A setting is out of its range.
    #[error("template config: {field} = {value} is out of range")]
    InvalidConfig {
        /// The field's name.
        field: &'static str,
        /// Its value.
        value: f64,
    },
}

/// A template described once (downsampled points with normals and FPFH), to be found in many clouds.
#[derive(Debug, Clone)]
pub struct TemplateModel {
    config: TemplateConfig,
    points: Vec<Point3<f64>>,
    fpfh: Vec<Fpfh>,
}

impl TemplateModel {
    /// Describes `template` (points in the object's frame, sampled from all around it) for `config`.
    pub fn new(template: &[[f32; 3]], config: &TemplateConfig) -> Result<Self, TemplateError> {
        validate(config)?;
        let (points, fpfh) = describe(template, None, config, "template")?;
        Ok(Self {
            config: *config,
            points,
            fpfh,
        })
    }

    /// Describes a scan as the template (normals turned by `orientation`, e.g. toward its sensor), for
    /// aligning one scan to another globally (`sitetwin align --method ransac`).
    pub fn from_scan(
        scan: &[[f32; 3]],
        orientation: NormalOrientation,
        config: &TemplateConfig,
    ) -> Result<Self, TemplateError> {
        validate(config)?;
        let (points, fpfh) = describe(scan, Some(orientation), config, "template")?;
        Ok(Self {
            config: *config,
            points,
            fpfh,
        })
    }

    /// Downsampled template points with a normal (the denominator of [`TemplateMatch::fitness`]).
    pub fn points(&self) -> &[Point3<f64>] {
        &self.points
    }

    /// The fitness of the template at a known pose in `target` (downsampled as for [`Self::find`], no
    /// normals needed): the share of template points with a target point within the inlier distance.
    /// Cheap next to a search (one k-d tree and one query per template point): for tracking an object
    /// found before, e.g. whether a truck still stands where it was registered.
    pub fn fitness_at(&self, target: &[[f32; 3]], target_from_template: &Iso3) -> f64 {
        let target = downsample(target, self.config.voxel_m);
        let Some(tree) = point_tree(&target) else {
            return 0.0;
        };
        let (inliers, _) = score(
            &self.points,
            &tree,
            target_from_template,
            self.config.inlier_distance_m,
        );
        inliers as f64 / self.points.len().max(1) as f64
    }

    /// Finds the template in `target` (a live cloud, normals turned by `target_orientation`): RANSAC on
    /// FPFH correspondences, then ICP (module docs).
    pub fn find(
        &self,
        target: &[[f32; 3]],
        target_orientation: NormalOrientation,
    ) -> Result<TemplateMatch, TemplateError> {
        let (config, template) = (&self.config, &self.points);
        let (target, target_fpfh) = describe(target, Some(target_orientation), config, "target")?;
        let tree = point_tree(&target).ok_or(TemplateError::TooFewPoints {
            cloud: "target",
            points: 0,
            needed: MIN_POINTS,
        })?;
        let pairs = correspondences(&self.fpfh, &target_fpfh, config);
        let (hypothesis, ransac_iterations) = ransac(template, &target, &pairs, &tree, config);
        let Some(start) = hypothesis else {
            return Ok(TemplateMatch {
                target_from_template: Iso3::identity(),
                fitness: 0.0,
                rmse_m: 0.0,
                inliers: 0,
                template_points: template.len(),
                ransac_iterations,
                correspondences: pairs.len(),
                icp_iterations: 0,
            });
        };
        // ICP at the inlier distance, then at half of it, which trims the pull of template points just
        // past the edge of what the sensor sees.
        let d = config.inlier_distance_m;
        let (coarse, k1) = refine_icp(template, &tree, &target, start, d, config.icp_iterations);
        let (target_from_template, k2) = refine_icp(
            template,
            &tree,
            &target,
            coarse,
            0.5 * d,
            config.icp_iterations,
        );
        let (inliers, rmse_m) = score(template, &tree, &target_from_template, d);
        Ok(TemplateMatch {
            target_from_template,
            fitness: inliers as f64 / template.len() as f64,
            rmse_m,
            inliers,
            template_points: template.len(),
            ransac_iterations,
            correspondences: pairs.len(),
            icp_iterations: k1 + k2,
        })
    }
}

/// Finds `template` (points in the object's frame, sampled from all around it) in `target`, whose
/// normals are turned by `target_orientation`: [`TemplateModel::new`] then
/// [`TemplateModel::find`]. Build the model once when matching one template against many clouds.
pub fn match_template(
    template: &[[f32; 3]],
    target: &[[f32; 3]],
    target_orientation: NormalOrientation,
    config: &TemplateConfig,
) -> Result<TemplateMatch, TemplateError> {
    TemplateModel::new(template, config)?.find(target, target_orientation)
}

fn validate(c: &TemplateConfig) -> Result<(), TemplateError> {
    let checks = [
        ("voxel_m", c.voxel_m, c.voxel_m > 0.0),
        (
            "normal_radius_m",
            c.normal_radius_m,
            c.normal_radius_m > 0.0,
        ),
        (
            "feature_radius_m",
            c.feature_radius_m,
            c.feature_radius_m > 0.0,
        ),
        (
            "max_neighbours",
            c.max_neighbours as f64,
            c.max_neighbours >= 3,
        ),
        (
            "confidence",
            c.confidence,
            c.confidence > 0.0 && c.confidence < 1.0,
        ),
        (
            "edge_similarity",
            c.edge_similarity,
            c.edge_similarity > 0.0 && c.edge_similarity <= 1.0,
        ),
        (
            "inlier_distance_m",
            c.inlier_distance_m,
            c.inlier_distance_m > 0.0,
        ),
    ];
    match checks
        .into_iter()
        .find(|(_, value, ok)| !ok || !value.is_finite())
    {
        Some((field, value, _)) => Err(TemplateError::InvalidConfig { field, value }),
        None => Ok(()),
    }
}

/// Downsampled points that have a normal, and their descriptors. `orientation: None` is the template's
/// rule: away from the centre of its base (mean x, y at the lowest z).
fn describe(
    xyz: &[[f32; 3]],
    orientation: Option<NormalOrientation>,
    config: &TemplateConfig,
    cloud: &'static str,
) -> Result<(Vec<Point3<f64>>, Vec<Fpfh>), TemplateError> {
    let too_few = |points| TemplateError::TooFewPoints {
        cloud,
        points,
        needed: MIN_POINTS,
    };
    let points = downsample(xyz, config.voxel_m);
    if points.len() < MIN_POINTS {
        return Err(too_few(points.len()));
    }
    let orientation = orientation.unwrap_or_else(|| {
        let n = points.len() as f64;
        let (x, y) = points
            .iter()
            .fold((0.0, 0.0), |(x, y), p| (x + p.x, y + p.y));
        let z = points.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        NormalOrientation::AwayFrom(Point3::new(x / n, y / n, z))
    });
    let normals = estimate_normals(
        &points,
        config.normal_radius_m,
        config.max_neighbours,
        orientation,
    );
    let (points, normals): (Vec<_>, Vec<_>) = points
        .into_iter()
        .zip(normals)
        .filter_map(|(p, n)| Some((p, n?)))
        .unzip();
    if points.len() < MIN_POINTS {
        return Err(too_few(points.len()));
    }
    let fpfh = fpfh(
        &points,
        &normals,
        config.feature_radius_m,
        config.max_neighbours,
    );
    Ok((points, fpfh))
}

/// Mutual feature matches `(template index, target index)` among the points whose descriptors are not
/// flat (`max_flatness`).
fn correspondences(
    template: &[Fpfh],
    target: &[Fpfh],
    config: &TemplateConfig,
) -> Vec<(usize, usize)> {
    let salient = |f: &[Fpfh]| -> (Vec<usize>, Vec<Fpfh>) {
        f.iter()
            .enumerate()
            .filter(|(_, d)| flatness(d) <= config.max_flatness)
            .map(|(i, d)| (i, *d))
            .unzip()
    };
    let ((ti, tf), (si, sf)) = (salient(template), salient(target));
    match_features(&tf, &sf, config.mutual_filter)
        .into_iter()
        .map(|(a, b)| (ti[a], si[b]))
        .collect()
}

#[cfg(test)]
#[path = "template_tests.rs"]
mod tests;
