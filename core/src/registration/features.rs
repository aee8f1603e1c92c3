//! Local surface features for template registration (\[OPERA\] §2.3.3): normals by PCA and Fast Point
//! Feature Histograms (FPFH; Rusu, Blodow & Beetz, ICRA 2009), matched in feature space.
//!
//! 1. [`downsample`]: one measured point per voxel ([`crate::voxel`]), so the descriptors see an even
//!    density whatever the range.
//! 2. [`estimate_normals`]: the least eigenvector of the neighbours' scatter within `radius_m`, turned by
//!    a [`NormalOrientation`] (FPFH depends on the sign of the normals, so both clouds need the same rule
//!    for what faces outward).
//! 3. [`fpfh`]: per point the simplified histogram SPFH(p) of the angle triplet (α, φ, θ) of
//!    [`pair_features`] to every neighbour within the feature radius, 11 bins per angle (33 values); then
//!    FPFH(p) = SPFH(p) + (1/k) Σₖ SPFH(pₖ)/ωₖ with ωₖ = ‖p − pₖ‖ (Rusu 2009 §IV), each 11-bin block
//!    normalised to sum 100 (as PCL and Open3D do).
//! 4. [`match_features`]: nearest neighbours in the 33-dimensional feature space, kept when mutual.
//!
//! Cost for `n` points with `k` neighbours in the feature radius: the k-d tree is O(n log n), normals
//! O(n (log n + k)), SPFH O(n k), FPFH O(33 n k); matching is brute force, O(33 m n) for `m` and `n`
//! descriptors, so the scene is best cropped to where the object may stand.

use super::jacobi::symmetric_eigen3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Matrix3, Point3, Vector3};
use std::f64::consts::PI;
use std::num::NonZeroUsize;

/// Bins per angle of the triplet.
pub const FPFH_BINS: usize = 11;
/// Length of an FPFH descriptor: three 11-bin histograms (α, φ, θ).
pub const FPFH_DIM: usize = 3 * FPFH_BINS;
/// One FPFH descriptor.
pub type Fpfh = [f32; FPFH_DIM];

/// A k-d tree over 3D points; items are indices into the slice it was built from.
pub(crate) type PointTree = ImmutableKdTree<f64, 3>;

/// The tree over `points`, or `None` when there are none (or more than `u32::MAX`).
pub(crate) fn point_tree(points: &[Point3<f64>]) -> Option<PointTree> {
    let coords: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
    if coords.is_empty() {
        return None;
    }
    PointTree::new_from_slice(&coords).ok()
}

/// Indices and distances (m) of the points of `tree` within `radius_m` of `p`, at most `max` of them
/// (the nearest ones), unsorted.
pub(crate) fn neighbours(
    tree: &PointTree,
    p: &Point3<f64>,
    radius_m: f64,
    max: NonZeroUsize,
) -> Vec<(usize, f64)> {
    tree.query(&[p.x, p.y, p.z])
        .nearest_n::<SquaredEuclidean<f64>>(max)
        .within(radius_m * radius_m)
        .unsorted()
        .execute()
        .into_iter()
        .map(|r| (r.item as usize, r.distance.sqrt()))
        .collect()
}

/// Index and distance (m) of the point of `tree` nearest to `p`, if it is within `max_distance_m`.
pub(crate) fn nearest_within(
    tree: &PointTree,
    p: &Point3<f64>,
    max_distance_m: f64,
) -> Option<(usize, f64)> {
    let r = tree
        .query(&[p.x, p.y, p.z])
        .nearest_one::<SquaredEuclidean<f64>>()
        .execute();
    (r.distance <= max_distance_m * max_distance_m).then(|| (r.item as usize, r.distance.sqrt()))
}

/// Which of the two signs of a PCA normal is kept.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NormalOrientation {
    /// Toward the sensor that saw the points (a live frame; its position in the cloud's frame).
    TowardViewpoint(Point3<f64>),
    /// Away from a point inside or below the object: outward on a convex-ish body sampled from all around
    /// (a template), and upward on its top faces when the point is at its base.
    AwayFrom(Point3<f64>),
}

/// The valid points of `xyz`, one per voxel of `voxel_m` ([`crate::voxel::voxel_keep`]), in f64.
pub fn downsample(xyz: &[[f32; 3]], voxel_m: f64) -> Vec<Point3<f64>> {
    let keep = crate::voxel::voxel_keep(xyz, voxel_m);
    xyz.iter()
        .zip(keep)
        .filter(|(p, k)| *k && p.iter().all(|c| c.is_finite()))
        .map(|(p, _)| Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])))
        .collect()
}

/// The unit normal of the plane through `points` (the eigenvector of the least eigenvalue of their
/// scatter), with an arbitrary sign; `None` for fewer than 3 points or a line-like neighbourhood.
pub fn normal_from_neighbours(points: &[Point3<f64>]) -> Option<Vector3<f64>> {
    if points.len() < 3 {
        return None;
    }
    let mean = points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / points.len() as f64;
    let scatter: Matrix3<f64> = points
        .iter()
        .map(|p| (p.coords - mean) * (p.coords - mean).transpose())
        .sum();
    let (lambda, vectors) = symmetric_eigen3(&scatter);
    // A plane needs two spread directions: λ₂ well above zero against λ₁.
    if lambda[1].is_nan() || lambda[1] <= 1e-6 * lambda[0].max(f64::MIN_POSITIVE) {
        return None;
    }
    Some(vectors.column(2).into_owned())
}

/// Normals of `points` from their neighbours within `radius_m` (at most `max_neighbours`, the nearest),
/// turned by `orientation`; `None` where the neighbourhood fixes no plane.
pub fn estimate_normals(
    points: &[Point3<f64>],
    radius_m: f64,
    max_neighbours: usize,
    orientation: NormalOrientation,
) -> Vec<Option<Vector3<f64>>> {
    let (Some(tree), Some(max)) = (point_tree(points), NonZeroUsize::new(max_neighbours)) else {
        return vec![None; points.len()];
    };
    points
        .iter()
        .map(|p| {
            let near: Vec<Point3<f64>> = neighbours(&tree, p, radius_m, max)
                .into_iter()
                .map(|(i, _)| points[i])
                .collect();
            let n = normal_from_neighbours(&near)?;
            let outward = match orientation {
                NormalOrientation::TowardViewpoint(v) => v - p,
                NormalOrientation::AwayFrom(c) => p - c,
            };
            Some(if n.dot(&outward) < 0.0 { -n } else { n })
        })
        .collect()
}

/// The angle triplet `(α, φ, θ)` of a point pair (Rusu 2009 §III): the source `s` is the point whose
/// normal is closer in angle to the line joining them; with the Darboux frame `u = nₛ`,
/// `v = (pₜ − pₛ)/d × u`, `w = u × v`: `α = v·nₜ`, `φ = u·(pₜ − pₛ)/d`, `θ = atan2(w·nₜ, u·nₜ)`.
/// `None` for coincident points or a normal along the joining line (no frame).
pub fn pair_features(
    p1: &Point3<f64>,
    n1: &Vector3<f64>,
    p2: &Point3<f64>,
    n2: &Vector3<f64>,
) -> Option<[f64; 3]> {
    let d = p2 - p1;
    let dist = d.norm();
    if dist <= f64::EPSILON {
        return None;
    }
    let line = d / dist;
    let (ns, nt, line) = if n1.dot(&line).abs() >= n2.dot(&line).abs() {
        (n1, n2, line)
    } else {
        (n2, n1, -line)
    };
    let v = line.cross(ns);
    let v_norm = v.norm();
    if v_norm <= 1e-12 {
        return None;
    }
    let v = v / v_norm;
    let w = ns.cross(&v);
    Some([v.dot(nt), ns.dot(&line), w.dot(nt).atan2(ns.dot(nt))])
}

/// The bin of `value` in `[lo, hi]` split into [`FPFH_BINS`] (values at or past the ends go to the ends).
fn bin(value: f64, lo: f64, hi: f64) -> usize {
    let b = ((value - lo) / (hi - lo) * FPFH_BINS as f64).floor();
    b.clamp(0.0, (FPFH_BINS - 1) as f64) as usize
}

/// Scales each 11-bin block to sum 100 (empty blocks stay zero).
fn normalise_blocks(h: &mut [f64; FPFH_DIM]) {
    for block in h.chunks_mut(FPFH_BINS) {
        let sum: f64 = block.iter().sum();
        if sum > 0.0 {
            block.iter_mut().for_each(|x| *x *= 100.0 / sum);
        }
    }
}

/// FPFH descriptors of `points` with their `normals`, over neighbours within `radius_m` (at most
/// `max_neighbours`). A point with no usable neighbour gets an all-zero descriptor.
pub fn fpfh(
    points: &[Point3<f64>],
    normals: &[Vector3<f64>],
    radius_m: f64,
    max_neighbours: usize,
) -> Vec<Fpfh> {
    let n = points.len().min(normals.len());
    let (Some(tree), Some(max)) = (point_tree(&points[..n]), NonZeroUsize::new(max_neighbours))
    else {
        return vec![[0.0; FPFH_DIM]; n];
    };
    let near: Vec<Vec<(usize, f64)>> = points[..n]
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let mut v = neighbours(&tree, p, radius_m, max);
            v.retain(|&(j, d)| j != i && d > 0.0);
            v
        })
        .collect();
    // SPFH: the triplet histogram of each point with its own neighbours.
    let spfh: Vec<[f64; FPFH_DIM]> = (0..n)
        .map(|i| {
            let mut h = [0.0; FPFH_DIM];
            for &(j, _) in &near[i] {
                if let Some([alpha, phi, theta]) =
                    pair_features(&points[i], &normals[i], &points[j], &normals[j])
                {
                    h[bin(alpha, -1.0, 1.0)] += 1.0;
                    h[FPFH_BINS + bin(phi, -1.0, 1.0)] += 1.0;
                    h[2 * FPFH_BINS + bin(theta, -PI, PI)] += 1.0;
                }
            }
            normalise_blocks(&mut h);
            h
        })
        .collect();
    // FPFH(p) = SPFH(p) + (1/k) Σₖ SPFH(pₖ)/ωₖ.
    (0..n)
        .map(|i| {
            let mut h = spfh[i];
            let k = near[i].len().max(1) as f64;
            for &(j, dist) in &near[i] {
                for (x, s) in h.iter_mut().zip(&spfh[j]) {
                    *x += s / (k * dist);
                }
            }
            normalise_blocks(&mut h);
            h.map(|x| x as f32)
        })
        .collect()
}

/// Share of a descriptor's mass in the bins of a plane's triplet `(α, φ, θ) = (0, 0, 0)`, 0–1: near 1
/// on flat ground or a wall, where every descriptor looks alike and a match says nothing of position.
pub fn flatness(f: &Fpfh) -> f32 {
    let middle = FPFH_BINS / 2;
    (f[middle] + f[FPFH_BINS + middle] + f[2 * FPFH_BINS + middle]) / 300.0
}

/// Feature correspondences `(source index, target index)`: each source descriptor's nearest target
/// descriptor (Euclidean in the 33 dimensions), kept only when that target's nearest source is the same
/// point if `mutual` (the mutual filter of Open3D's feature-matching RANSAC).
///
/// Brute force, O(33 · m · n) for `m` source and `n` target descriptors, both directions in one pass: a
/// k-d tree prunes almost nothing in 33 dimensions and measured ten times slower here.
pub fn match_features(source: &[Fpfh], target: &[Fpfh], mutual: bool) -> Vec<(usize, usize)> {
    let mut best_source = vec![(f32::INFINITY, usize::MAX); target.len()];
    let forward: Vec<usize> = source
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let mut best = (f32::INFINITY, usize::MAX);
            for (j, g) in target.iter().enumerate() {
                let d: f32 = f.iter().zip(g).map(|(a, b)| (a - b) * (a - b)).sum();
                if d < best.0 {
                    best = (d, j);
                }
                if d < best_source[j].0 {
                    best_source[j] = (d, i);
                }
            }
            best.1
        })
        .collect();
    forward
        .into_iter()
        .enumerate()
        .filter(|&(i, j)| j < target.len() && (!mutual || best_source[j].1 == i))
        .collect()
}

#[cfg(test)]
#[path = "features_tests.rs"]
mod tests;
