//! Algorithm 2 of \[Photogrammetry\] §4.3.2: aligning a cloud of the column area with the BIM columns.
//!
//! The seed translates the cloud's centroid onto the column origin, then iterates a rigid (R, T) that
//! minimises the error until it stops falling. Here the pairs are each point and the BIM surface it lies
//! on: a column's side face (a rectangle's nearest face, a cylinder's mantle) below the column's measured
//! top, or the plane of the column's base in a ring around it (the slab or ground the column stands on,
//! which fixes height, roll and pitch that vertical faces leave free). Step 1 moves the cloud by the mean
//! offset of the pairs (the centroid step); the iterations solve the linearised point-to-plane least
//! squares (Low 2004, eq 5) about the area's centre, with the pairs re-found and their distance bound
//! tightened each time. Each pair is weighted by the Geman–McClure kernel of its distance (scale a third of
//! the bound), so clutter on the model's surfaces — formwork a few centimetres outside a face, a worker's
//! feet in the ring — pulls little. A cloud already registered (most of its pairs within the last bound at
//! the start) skips the centroid step and the wide bounds, which would let that clutter capture it, and is
//! refined at the last bound in height, roll and pitch only: the heights depend on those, the ring fixes
//! them with thousands of pairs, while x, y and yaw rest on the faces of the few columns standing, where
//! formwork and scaffolding slid a registered cloud by centimetres (site mast clouds, epochs of day 3). A
//! correction smaller than the tolerance is not applied.

use super::{ColumnModel, Section};
use crate::Iso3;
use nalgebra::{Matrix6, Point3, Translation3, UnitQuaternion, Vector3, Vector6};

/// Settings of the alignment.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AlignmentConfig {
    /// Pair distance bound of the first iteration, m (default 0.40: a nominal mast extrinsic off by 3 cm and
    /// 0.5° at 40 m).
    pub max_distance_m: f64,
    /// Bound of the last iterations, m (default 0.04: 4σ of a 10 mm scanner).
    pub min_distance_m: f64,
    /// Iterations (default 12).
    pub iterations: usize,
    /// The base plane is sampled from this far outside the section, m (default 0.3).
    pub ring_inner_m: f64,
    /// …to this far, m (default 1.5).
    pub ring_outer_m: f64,
    /// Corrections below this translation (at the area's centre) are not applied, m (default 0.0005).
    pub tolerance_m: f64,
    /// …and below this rotation, rad (default 0.00005: 0.5 mm at 10 m; at 0.0002 a corner column 10 m
    /// out kept a mast's 2 mm tilt and read 3 mm low).
    pub tolerance_rad: f64,
    /// Pairs needed to solve (default 200).
    pub min_pairs: usize,
    /// A cloud counts as registered when this share of its pairs within `max_distance_m` lies within
    /// `min_distance_m` (default 0.6).
    pub registered_share: f64,
}

impl Default for AlignmentConfig {
    fn default() -> Self {
        Self {
            max_distance_m: 0.40,
            min_distance_m: 0.04,
            iterations: 12,
            ring_inner_m: 0.3,
            ring_outer_m: 1.5,
            tolerance_m: 0.0005,
            tolerance_rad: 5e-5,
            min_pairs: 200,
            registered_share: 0.6,
        }
    }
}

/// The outcome of an alignment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    /// Applied to the cloud's points (site frame) to align them (identity when not applied).
    pub aligned_from_site: Iso3,
    /// The correction found, applied or not.
    pub found: Iso3,
    /// RMS point-to-surface distance of the pairs before, m.
    pub initial_residual_m: f64,
    /// RMS after, m (the seed's error matrix, reduced to a number).
    pub residual_m: f64,
    /// Pairs in the last iteration.
    pub pairs: usize,
    /// Whether the correction was applied (false: within tolerance, or too few pairs).
    pub applied: bool,
}

/// A point paired with a plane of the model: `n·(p − q) = 0`.
struct Pair {
    p: Vector3<f64>,
    n: Vector3<f64>,
    distance_m: f64,
}

/// The model surface `p` (site frame) lies on, if any within `bound_m`: a side face of `column` below
/// `top_m`, or its base plane in the ring.
fn pair_with(
    column: &ColumnModel,
    top_m: f64,
    p: &Point3<f64>,
    bound_m: f64,
    c: &AlignmentConfig,
) -> Option<Pair> {
    let q = column.column_from_site(p);
    let radial = q.x.hypot(q.y);
    let [hx, hy] = column.section.half_extents_m();
    let reach = hx.max(hy);
    if radial > reach + c.ring_outer_m {
        return None;
    }
    let outside = match column.section {
        Section::Rect { .. } => (q.x.abs() - hx).max(q.y.abs() - hy),
        Section::Round { diameter_m } => radial - 0.5 * diameter_m,
    };
    if outside >= c.ring_inner_m && q.z.abs() <= bound_m {
        return Some(Pair {
            p: p.coords,
            n: Vector3::z(),
            distance_m: q.z,
        });
    }
    if !(0.05..=top_m - 0.05).contains(&q.z) || outside.abs() > bound_m {
        return None;
    }
    let n_column = match column.section {
        Section::Rect { .. } if q.x.abs() - hx >= q.y.abs() - hy => {
            if q.y.abs() > hy + bound_m {
                return None;
            }
            Vector3::new(q.x.signum(), 0.0, 0.0)
        }
        Section::Rect { .. } => {
            if q.x.abs() > hx + bound_m {
                return None;
            }
            Vector3::new(0.0, q.y.signum(), 0.0)
        }
        Section::Round { .. } if radial > 1e-9 => Vector3::new(q.x / radial, q.y / radial, 0.0),
        Section::Round { .. } => return None,
    };
    Some(Pair {
        p: p.coords,
        n: column.site_direction(&n_column),
        distance_m: outside,
    })
}

/// Every pair of `site_xyz` moved by `t`, with the nearest column (by horizontal distance to its axis).
fn pairs(
    columns: &[ColumnModel],
    tops_m: &[f64],
    site_xyz: &[[f64; 3]],
    t: &Iso3,
    bound_m: f64,
    c: &AlignmentConfig,
) -> Vec<Pair> {
    site_xyz
        .iter()
        .filter_map(|p| {
            let p = t * Point3::from(*p);
            let (k, column) = columns.iter().enumerate().min_by(|(_, a), (_, b)| {
                let d = |m: &ColumnModel| (p.x - m.base_site_m[0]).hypot(p.y - m.base_site_m[1]);
                d(a).total_cmp(&d(b))
            })?;
            pair_with(
                column,
                tops_m.get(k).copied().unwrap_or(0.0),
                &p,
                bound_m,
                c,
            )
        })
        .collect()
}

fn rms(pairs: &[Pair]) -> f64 {
    if pairs.is_empty() {
        return f64::NAN;
    }
    (pairs.iter().map(|p| p.distance_m.powi(2)).sum::<f64>() / pairs.len() as f64).sqrt()
}

/// The Geman–McClure weight of a residual `r` at scale `s`: (s² / (s² + r²))² (Black & Rangarajan 1996,
/// the IRLS weight of ρ(r) = r² / (s² + r²)).
fn geman_mcclure(r: f64, s: f64) -> f64 {
    let s2 = s * s;
    (s2 / (s2 + r * r)).powi(2)
}

/// One Gauss–Newton step of point-to-plane least squares about `pivot`: the small rotation ω and
/// translation τ minimising Σ wᵢ (dᵢ + ((pᵢ − c) × nᵢ)·ω + nᵢ·τ)², wᵢ the Geman–McClure weight at `scale_m`.
/// With `vertical_only` the step keeps x, y and yaw (ω_z, τ_x, τ_y) at zero.
fn solve_step(
    pairs: &[Pair],
    pivot: &Vector3<f64>,
    scale_m: f64,
    vertical_only: bool,
) -> Option<Iso3> {
    let mut a = Matrix6::<f64>::zeros();
    let mut b = Vector6::<f64>::zeros();
    for pair in pairs {
        let arm = (pair.p - pivot).cross(&pair.n);
        let j = Vector6::new(arm.x, arm.y, arm.z, pair.n.x, pair.n.y, pair.n.z);
        let w = geman_mcclure(pair.distance_m, scale_m);
        a += w * j * j.transpose();
        b -= w * j * pair.distance_m;
    }
    // A small damping keeps an unobserved rotation (one column, no ring) at zero instead of singular.
    a += Matrix6::identity() * 1e-6 * a.trace().max(1e-12);
    if vertical_only {
        for k in [2, 3, 4] {
            let d = a[(k, k)].max(1e-12);
            a.row_mut(k).fill(0.0);
            a.column_mut(k).fill(0.0);
            a[(k, k)] = d;
            b[k] = 0.0;
        }
    }
    let x = a.cholesky()?.solve(&b);
    let rotation = UnitQuaternion::from_scaled_axis(Vector3::new(x[0], x[1], x[2]));
    let tau = Vector3::new(x[3], x[4], x[5]);
    // p' = R(p − c) + c + τ
    let shift = pivot - rotation * pivot + tau;
    Some(Iso3::from_parts(Translation3::from(shift), rotation))
}

/// Step 1 of Algorithm 2, the centroid step: the translation by the pairs' mean offset along their normals,
/// each pair weighted by the Geman–McClure kernel at `scale_m`.
fn centroid_step(pairs: &[Pair], scale_m: f64) -> Iso3 {
    let (mut sum, mut weight) = (Vector3::zeros(), 0.0);
    for p in pairs {
        let w = geman_mcclure(p.distance_m, scale_m);
        sum += w * p.n * p.distance_m;
        weight += w;
    }
    let offset = -sum / weight.max(1e-12);
    Iso3::translation(offset.x, offset.y, offset.z)
}

/// Algorithm 2: aligns `site_xyz` (one source's points of the column area, site frame) with `columns`,
/// whose measured tops `tops_m` (column frame, from the unaligned cloud) bound the side faces used.
pub fn align_column_area(
    columns: &[ColumnModel],
    tops_m: &[f64],
    site_xyz: &[[f64; 3]],
    config: &AlignmentConfig,
) -> Alignment {
    let identity = Iso3::identity();
    let first = pairs(
        columns,
        tops_m,
        site_xyz,
        &identity,
        config.max_distance_m,
        config,
    );
    let tight = pairs(
        columns,
        tops_m,
        site_xyz,
        &identity,
        config.min_distance_m,
        config,
    );
    let not_applied = |found: Iso3, residual_m: f64, n: usize| Alignment {
        aligned_from_site: identity,
        found,
        initial_residual_m: rms(&tight),
        residual_m,
        pairs: n,
        applied: false,
    };
    if first.len() < config.min_pairs {
        return not_applied(identity, rms(&tight), first.len());
    }
    let pivot = first.iter().map(|p| p.p).sum::<Vector3<f64>>() / first.len() as f64;
    let registered = tight.len() >= config.min_pairs
        && tight.len() as f64 >= config.registered_share * first.len() as f64;
    let mut t = match registered {
        true => identity,
        false => centroid_step(&first, config.max_distance_m / 3.0),
    };
    let iterations = config.iterations.max(1);
    for i in 0..iterations {
        let f = i as f64 / (iterations - 1).max(1) as f64;
        let bound = match registered {
            true => config.min_distance_m,
            false => {
                config.max_distance_m
                    * (config.min_distance_m / config.max_distance_m).powf((2.0 * f).min(1.0))
            }
        };
        let last = pairs(columns, tops_m, site_xyz, &t, bound, config);
        if last.len() < config.min_pairs {
            return not_applied(identity, rms(&tight), last.len());
        }
        let moved_pivot = t * Point3::from(pivot);
        match solve_step(&last, &moved_pivot.coords, bound / 3.0, registered) {
            Some(step) => t = step * t,
            None => return not_applied(identity, rms(&tight), last.len()),
        }
    }
    let final_pairs = pairs(columns, tops_m, site_xyz, &t, config.min_distance_m, config);
    let residual_m = rms(&final_pairs);
    let moved_m = (t * Point3::from(pivot) - Point3::from(pivot)).norm();
    let small = moved_m < config.tolerance_m && t.rotation.angle() < config.tolerance_rad;
    if small || residual_m > rms(&tight) {
        return not_applied(t, rms(&tight), final_pairs.len());
    }
    Alignment {
        aligned_from_site: t,
        found: t,
        initial_residual_m: rms(&tight),
        residual_m,
        pairs: final_pairs.len(),
        applied: true,
    }
}
