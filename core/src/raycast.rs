//! Ray intersections with the primitives a site scene is built from: spheres (calibration targets), finite
//! cylinders (poles, machine links, round columns), oriented boxes (columns, cabs, truck bodies) and height
//! fields interpolated bilinearly between samples (the heap in a truck's vessel).
//!
//! Every function takes a ray `origin + t·dir` with a unit `dir` and returns the smallest `t ≥ 0` at which
//! the ray enters the solid, or `None`. A ray starting inside a solid hits its far wall.

use nalgebra::{Point3, Vector3};

use crate::Iso3;

/// A ray with a unit direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Start, m.
    pub origin: Point3<f64>,
    /// Unit direction.
    pub dir: Vector3<f64>,
}

/// Smallest non-negative root of `a t² + 2 b t + c = 0` (half-b form), if any.
fn smallest_root(a: f64, b: f64, c: f64) -> Option<(f64, f64)> {
    let disc = b * b - a * c;
    if disc < 0.0 || a == 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let (t0, t1) = ((-b - s) / a, (-b + s) / a);
    Some((t0.min(t1), t0.max(t1)))
}

/// Sphere of `radius_m` at `center`: solve `|o + t d − c|² = r²`.
pub fn ray_sphere(ray: &Ray, center: &Point3<f64>, radius_m: f64) -> Option<f64> {
    let oc = ray.origin - center;
    let (t0, t1) = smallest_root(
        1.0,
        oc.dot(&ray.dir),
        oc.norm_squared() - radius_m * radius_m,
    )?;
    [t0, t1].into_iter().find(|&t| t >= 0.0)
}

/// Box of half-extents `half_m` in its own frame, placed by `world_from_box` (slab method).
pub fn ray_box(ray: &Ray, world_from_box: &Iso3, half_m: &Vector3<f64>) -> Option<f64> {
    let o = world_from_box.inverse_transform_point(&ray.origin);
    let d = world_from_box.inverse_transform_vector(&ray.dir);
    let (mut t_near, mut t_far) = (f64::NEG_INFINITY, f64::INFINITY);
    for k in 0..3 {
        if d[k].abs() < 1e-15 {
            if o[k].abs() > half_m[k] {
                return None; // parallel to this slab and outside it
            }
            continue;
        }
        let (a, b) = ((-half_m[k] - o[k]) / d[k], (half_m[k] - o[k]) / d[k]);
        t_near = t_near.max(a.min(b));
        t_far = t_far.min(a.max(b));
    }
    if t_near > t_far || t_far < 0.0 {
        return None;
    }
    Some(if t_near >= 0.0 { t_near } else { t_far })
}

/// Capped cylinder of `radius_m` around the segment `a → b`.
pub fn ray_cylinder(ray: &Ray, a: &Point3<f64>, b: &Point3<f64>, radius_m: f64) -> Option<f64> {
    let axis = b - a;
    let length = axis.norm();
    if length < 1e-12 {
        return None;
    }
    let w = axis / length;
    // Work in components perpendicular to the axis: |(o − a + t d)⊥|² = r².
    let oa = ray.origin - a;
    let d_perp = ray.dir - w * ray.dir.dot(&w);
    let o_perp = oa - w * oa.dot(&w);
    let along = |t: f64| (oa + ray.dir * t).dot(&w);
    let mut best: Option<f64> = None;
    let mut consider = |t: f64| {
        if t >= 0.0 && best.is_none_or(|b| t < b) {
            best = Some(t);
        }
    };
    if let Some((t0, t1)) = smallest_root(
        d_perp.norm_squared(),
        o_perp.dot(&d_perp),
        o_perp.norm_squared() - radius_m * radius_m,
    ) {
        for t in [t0, t1] {
            if (0.0..=length).contains(&along(t)) {
                consider(t);
            }
        }
    }
    // Caps: planes along = 0 and along = length, inside the radius.
    let d_axial = ray.dir.dot(&w);
    if d_axial.abs() > 1e-15 {
        for h in [0.0, length] {
            let t = (h - oa.dot(&w)) / d_axial;
            if (o_perp + d_perp * t).norm_squared() <= radius_m * radius_m {
                consider(t);
            }
        }
    }
    best
}

/// A height field in its own frame (the heap of material in a truck's vessel, say): `nx × ny` samples
/// `heights_m[j·nx + i]` at the cell centres `((i + ½) c, (j + ½) c)` of a grid of cells of edge `c` over the
/// footprint `[0, nx c] × [0, ny c]`.
///
/// Its surface [`HeightGrid::surface_at`] is the **bilinear interpolant of the samples, clamped at the
/// borders**: `f(x, y) = Σᵢⱼ hᵢⱼ φᵢ(x) ψⱼ(y)` with `φᵢ` the hat function of sample `i` (1 at its centre, 0 at
/// its neighbours' centres), whose first and last hats stay at 1 out to the footprint's edges. So between
/// four neighbouring centres the surface is the bilinear patch through them, and in the half-cell strip
/// along an edge it is constant across the strip (a wall's face meets the load at the nearest sample's
/// height). It is continuous, never higher than the highest of the four samples around a point, and its
/// integral over the footprint is exactly `c² Σ hᵢⱼ` (every hat, the clamped ones too, integrates to `c`).
/// The solid is `0 ≤ z ≤ f(x, y)` over the footprint where `f > 0`; the bare floor (`f = 0`) is not part of it.
#[derive(Debug, Clone, Copy)]
pub struct HeightGrid<'a> {
    /// Cell edge, m.
    pub cell_m: f64,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Heights at the cell centres, row-major (`j·nx + i`), m; zero is bare floor.
    pub heights_m: &'a [f64],
}

impl HeightGrid<'_> {
    fn valid(&self) -> bool {
        self.nx > 0 && self.ny > 0 && self.cell_m > 0.0 && self.heights_m.len() >= self.nx * self.ny
    }

    fn h(&self, i: usize, j: usize) -> f64 {
        self.heights_m[j * self.nx + i]
    }

    /// The sample indices `(i0, i1)` of patch `p` along an axis of `n` samples (patch `p` spans the centres
    /// of samples `p` and `p + 1`; the half-cell strips at the edges are patches −1 and `n − 1`, clamped).
    fn patch_samples(p: i64, n: usize) -> (usize, usize) {
        let last = n as i64 - 1;
        (p.clamp(0, last) as usize, (p + 1).clamp(0, last) as usize)
    }

    /// The surface height at `(x, y)` of the grid's frame, m (0 outside the footprint; see the type's docs).
    pub fn surface_at(&self, x: f64, y: f64) -> f64 {
        let (w, d) = (self.nx as f64 * self.cell_m, self.ny as f64 * self.cell_m);
        if !self.valid() || !(0.0..=w).contains(&x) || !(0.0..=d).contains(&y) {
            return 0.0;
        }
        let (u, v) = (x / self.cell_m - 0.5, y / self.cell_m - 0.5);
        let (p, q) = (u.floor() as i64, v.floor() as i64);
        let (i0, i1) = Self::patch_samples(p, self.nx);
        let (j0, j1) = Self::patch_samples(q, self.ny);
        let (s, r) = (u - p as f64, v - q as f64);
        let (a, b) = (
            self.h(i0, j0) + (self.h(i1, j0) - self.h(i0, j0)) * s,
            self.h(i0, j1) + (self.h(i1, j1) - self.h(i0, j1)) * s,
        );
        a + (b - a) * r
    }

    /// The mean of the surface over cell `(i, j)`, m: the samples of the 3 × 3 block around it weighted
    /// `(1, 6, 1)/8` along each axis, indices clamped to the grid (the exact cell integral of the
    /// interpolant over `c²`; cells' means times their areas sum to the integral).
    pub fn cell_mean(&self, i: usize, j: usize) -> f64 {
        if !self.valid() || i >= self.nx || j >= self.ny {
            return 0.0;
        }
        let w = [0.125, 0.75, 0.125];
        let at = |k: usize, d: i64, n: usize| (k as i64 + d).clamp(0, n as i64 - 1) as usize;
        let mut sum = 0.0;
        for (b, wy) in w.iter().enumerate() {
            for (a, wx) in w.iter().enumerate() {
                let (ii, jj) = (at(i, a as i64 - 1, self.nx), at(j, b as i64 - 1, self.ny));
                sum += wx * wy * self.h(ii, jj);
            }
        }
        sum
    }
}

/// First entry of a ray (in the grid's frame) into the solid under `grid`'s surface (see [`HeightGrid`]): a
/// 2D DDA (Amanatides & Woo) over half-cells, each of which lies in one bilinear patch; over a half-cell the
/// ray's height above the patch is a quadratic in `t`, whose first root is solved in closed form. A ray
/// entering the footprint below the surface hits the solid's side (or floor) where it enters. Exact up to
/// rounding.
pub fn ray_height_surface(
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    grid: &HeightGrid,
) -> Option<f64> {
    if !grid.valid() {
        return None;
    }
    let c = grid.cell_m;
    let half = 0.5 * c;
    let (mx, my) = (2 * grid.nx, 2 * grid.ny);
    // Clip to the footprint and to z ≥ 0 (the floor).
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for (o, d, size) in [
        (origin.x, dir.x, grid.nx as f64 * c),
        (origin.y, dir.y, grid.ny as f64 * c),
    ] {
        if d.abs() < 1e-15 {
            if o < 0.0 || o > size {
                return None;
            }
            continue;
        }
        let (a, b) = ((0.0 - o) / d, (size - o) / d);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    if dir.z.abs() < 1e-15 {
        if origin.z < 0.0 {
            return None;
        }
    } else if dir.z > 0.0 {
        t0 = t0.max(-origin.z / dir.z);
    } else {
        t1 = t1.min(-origin.z / dir.z);
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| origin + dir * t;
    let start = at(t0);
    if start.z <= grid.surface_at(start.x, start.y) && grid.surface_at(start.x, start.y) > 0.0 {
        return Some(t0); // enters through a side (or the floor) below the surface
    }
    let half_cell_of = |v: f64, n: usize| ((v / half).floor().max(0.0) as usize).min(n - 1);
    let (mut i, mut j) = (half_cell_of(start.x, mx), half_cell_of(start.y, my));
    let next_boundary = |k: usize, d: f64, o: f64| {
        if d.abs() < 1e-15 {
            f64::INFINITY
        } else {
            let edge = if d > 0.0 { k + 1 } else { k } as f64 * half;
            (edge - o) / d
        }
    };
    let (mut tx, mut ty) = (
        next_boundary(i, dir.x, origin.x),
        next_boundary(j, dir.y, origin.y),
    );
    let (dtx, dty) = (half / dir.x.abs(), half / dir.y.abs());
    let mut ta = t0;
    loop {
        let tb = tx.min(ty).min(t1);
        if let Some(t) = first_root_in_patch(origin, dir, grid, (i, j), ta, tb) {
            return Some(t);
        }
        if tb >= t1 {
            return None;
        }
        if tx < ty {
            i = match i as i64 + if dir.x > 0.0 { 1 } else { -1 } {
                k if (0..mx as i64).contains(&k) => k as usize,
                _ => return None,
            };
            tx += dtx;
        } else {
            j = match j as i64 + if dir.y > 0.0 { 1 } else { -1 } {
                k if (0..my as i64).contains(&k) => k as usize,
                _ => return None,
            };
            ty += dty;
        }
        ta = tb;
    }
}

/// The first `t` in `[ta, tb]` at which the ray comes down onto the bilinear patch holding half-cell
/// `(hi, hj)`, if the surface there is above the floor.
fn first_root_in_patch(
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    grid: &HeightGrid,
    (hi, hj): (usize, usize),
    ta: f64,
    tb: f64,
) -> Option<f64> {
    // Half-cell k lies in patch floor((k − 1) / 2): between the centres of samples p and p + 1.
    let (p, q) = ((hi as i64 - 1).div_euclid(2), (hj as i64 - 1).div_euclid(2));
    let (i0, i1) = HeightGrid::patch_samples(p, grid.nx);
    let (j0, j1) = HeightGrid::patch_samples(q, grid.ny);
    let (h00, h10, h01, h11) = (
        grid.h(i0, j0),
        grid.h(i1, j0),
        grid.h(i0, j1),
        grid.h(i1, j1),
    );
    let (za, zb) = (origin.z + dir.z * ta, origin.z + dir.z * tb);
    if za.min(zb) > h00.max(h10).max(h01).max(h11) {
        return None; // above the patch's highest corner
    }
    // f = h00 + B s + C r + D s r in the patch's unit coordinates s, r; along the ray s = sa + s1 τ,
    // r = ra + r1 τ with τ = t − ta, so g(τ) = z − f = g0 + g1 τ + g2 τ².
    let c = grid.cell_m;
    let a = origin + dir * ta;
    let (sa, s1) = (a.x / c - 0.5 - p as f64, dir.x / c);
    let (ra, r1) = (a.y / c - 0.5 - q as f64, dir.y / c);
    let (b, cc, d) = (h10 - h00, h01 - h00, h11 - h10 - h01 + h00);
    let g0 = za - (h00 + b * sa + cc * ra + d * sa * ra);
    let g1 = dir.z - (b * s1 + cc * r1 + d * (sa * r1 + ra * s1));
    let g2 = -d * s1 * r1;
    let length = tb - ta;
    let tau = if g0 <= 0.0 {
        Some(0.0) // rounding at a half-cell boundary: it was already on the surface
    } else {
        first_nonnegative_root(g0, g1, g2).filter(|&tau| tau <= length)
    }?;
    let t = ta + tau;
    (origin.z + dir.z * t > 0.0).then_some(t)
}

/// The smallest `τ ≥ 0` with `g0 + g1 τ + g2 τ² = 0`, for `g0 > 0`.
fn first_nonnegative_root(g0: f64, g1: f64, g2: f64) -> Option<f64> {
    if g2 == 0.0 {
        return (g1 < 0.0).then(|| -g0 / g1);
    }
    let disc = g1 * g1 - 4.0 * g2 * g0;
    if disc < 0.0 {
        return None;
    }
    // Stable roots: q = −(g1 + sign(g1)√disc)/2, roots q/g2 and g0/q.
    let q = -0.5 * (g1 + g1.signum() * disc.sqrt());
    let roots = [q / g2, if q != 0.0 { g0 / q } else { f64::INFINITY }];
    roots
        .into_iter()
        .filter(|&r| r >= 0.0)
        .min_by(f64::total_cmp)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn ray(o: [f64; 3], d: [f64; 3]) -> Ray {
        Ray {
            origin: Point3::from(o),
            dir: Vector3::from(d).normalize(),
        }
    }

    fn near(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() < 1e-9)
    }

    #[test]
    fn sphere_front_inside_and_miss() {
        let c = Point3::new(10.0, 0.0, 0.0);
        assert!(near(
            ray_sphere(&ray([0.0; 3], [1.0, 0.0, 0.0]), &c, 0.5),
            9.5
        ));
        assert!(
            near(
                ray_sphere(&ray([10.0, 0.0, 0.0], [0.0, 1.0, 0.0]), &c, 0.5),
                0.5
            ),
            "from inside: far wall"
        );
        assert_eq!(ray_sphere(&ray([0.0; 3], [0.0, 1.0, 0.0]), &c, 0.5), None);
        assert_eq!(
            ray_sphere(&ray([0.0; 3], [-1.0, 0.0, 0.0]), &c, 0.5),
            None,
            "behind the ray"
        );
    }

    #[test]
    fn rotated_box_is_hit_on_its_rotated_face() {
        // A 2 × 2 × 2 box at x = 5, turned 45° about z: the ray along x meets its edge at 5 − √2.
        let pose = Iso3::from_parts(
            Translation3::new(5.0, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_4),
        );
        let half = Vector3::new(1.0, 1.0, 1.0);
        assert!(near(
            ray_box(&ray([0.0; 3], [1.0, 0.0, 0.0]), &pose, &half),
            5.0 - 2f64.sqrt()
        ));
        assert_eq!(
            ray_box(&ray([0.0, 0.0, 3.0], [1.0, 0.0, 0.0]), &pose, &half),
            None,
            "passes above"
        );
        assert!(
            near(
                ray_box(&ray([5.0, 0.0, 0.0], [0.0, 0.0, 1.0]), &pose, &half),
                1.0
            ),
            "from inside"
        );
    }

    /// 4 × 3 cells of 0.5 m with a bare corner, a peak, a ridge and one cell at zero inside.
    const HEAP: [f64; 12] = [0.0, 0.4, 0.9, 0.3, 0.2, 1.1, 0.0, 0.5, 0.6, 0.7, 0.8, 0.1];

    fn heap() -> HeightGrid<'static> {
        HeightGrid {
            cell_m: 0.5,
            nx: 4,
            ny: 3,
            heights_m: &HEAP,
        }
    }

    #[test]
    fn the_heap_surface_interpolates_the_centres_and_is_flat_across_the_edge_strips() {
        let g = heap();
        // At a centre, its sample; halfway between two centres, their mean; at a corner of four, their mean.
        assert!((g.surface_at(0.75, 0.75) - 1.1).abs() < 1e-12);
        assert!((g.surface_at(1.0, 0.75) - 0.55).abs() < 1e-12);
        assert!((g.surface_at(1.0, 0.5) - (0.4 + 0.9 + 1.1 + 0.0) / 4.0).abs() < 1e-12);
        // The strip along a wall keeps the nearest centre's profile: across it the height is constant.
        for y in [0.0, 0.1, 0.25] {
            assert!((g.surface_at(1.0, y) - 0.65).abs() < 1e-12, "{y}");
        }
        assert!((g.surface_at(0.0, 0.0) - 0.0).abs() < 1e-12);
        assert!((g.surface_at(2.0, 1.5) - 0.1).abs() < 1e-12, "far corner");
        assert_eq!(g.surface_at(2.1, 0.5), 0.0, "outside");
    }

    #[test]
    fn the_heap_surface_integrates_to_the_samples_times_the_cell_area_and_cell_means_add_up() {
        let g = heap();
        // The midpoint rule is exact for a bilinear patch; sub-cells of c/8 never straddle a patch edge.
        let k = 8;
        let h = g.cell_m / k as f64;
        let (mut integral, mut cells) = (0.0, vec![0.0; 12]);
        for jy in 0..g.ny * k {
            for ix in 0..g.nx * k {
                let f = g.surface_at((ix as f64 + 0.5) * h, (jy as f64 + 0.5) * h) * h * h;
                integral += f;
                cells[(jy / k) * g.nx + ix / k] += f;
            }
        }
        let sum: f64 = HEAP.iter().sum::<f64>() * g.cell_m * g.cell_m;
        assert!((integral - sum).abs() < 1e-12, "{integral} vs {sum}");
        for (n, cell) in cells.iter().enumerate() {
            let mean = g.cell_mean(n % g.nx, n / g.nx) * g.cell_m * g.cell_m;
            assert!((cell - mean).abs() < 1e-12, "cell {n}: {cell} vs {mean}");
        }
    }

    /// The first point of the ray inside the solid by marching in steps of `step_m` and bisecting.
    fn march(o: &Point3<f64>, d: &Vector3<f64>, g: &HeightGrid, reach_m: f64) -> Option<f64> {
        let (w, h) = (g.nx as f64 * g.cell_m, g.ny as f64 * g.cell_m);
        let inside = |t: f64| {
            let p = o + d * t;
            let f = g.surface_at(p.x, p.y);
            (0.0..=w).contains(&p.x)
                && (0.0..=h).contains(&p.y)
                && p.z >= 0.0
                && p.z <= f
                && f > 0.0
        };
        let step_m = 1e-3;
        let mut t = 0.0;
        while t <= reach_m {
            if inside(t) {
                let (mut lo, mut hi) = ((t - step_m).max(0.0), t);
                if t == 0.0 {
                    return Some(0.0);
                }
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if inside(mid) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                return Some(hi);
            }
            t += step_m;
        }
        None
    }

    #[test]
    fn heap_ray_casts_match_a_brute_force_march() {
        let g = heap();
        let mut rng = crate::registration::rng::SplitMix64::new(11);
        let mut uniform =
            |a: f64, b: f64| a + (b - a) * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64);
        let (mut hits, mut grazes) = (0, 0);
        for _ in 0..400 {
            // From a mast-like height or from the side, aimed at a point of the footprint near the surface.
            let origin = Point3::new(uniform(-3.0, 5.0), uniform(-3.0, 4.5), uniform(0.3, 4.0));
            let target = Point3::new(uniform(-0.2, 2.2), uniform(-0.2, 1.7), uniform(-0.2, 1.0));
            let dir = (target - origin).normalize();
            let reach = (target - origin).norm() + 3.0;
            let exact = ray_height_surface(&origin, &dir, &g);
            let brute = march(&origin, &dir, &g, reach);
            match (exact, brute) {
                (Some(a), Some(b)) if (a - b).abs() < 1e-7 => hits += 1,
                // The march can step over a sliver the exact cast finds; then the exact hit is on the surface.
                (Some(a), b) if b.is_none_or(|b| a < b) => {
                    let p = origin + dir * a;
                    assert!((p.z - g.surface_at(p.x, p.y)).abs() < 1e-9, "{a} vs {b:?}");
                    grazes += 1;
                }
                (None, None) => {}
                other => panic!("ray {origin} → {target}: exact vs march {other:?}"),
            }
        }
        assert!(hits > 150 && grazes < 5, "{hits} hits, {grazes} grazes");
        // Straight down onto a centre, onto the bare corner (the floor is not the heap), and along x at 0.2 m
        // up the edge strip: the slope from the bare corner's centre to cell (1, 0)'s 0.4 m is 0.2 m at x 0.5.
        let down = Vector3::new(0.0, 0.0, -1.0);
        let t = ray_height_surface(&Point3::new(0.75, 0.75, 3.0), &down, &g);
        assert!(near(t, 3.0 - 1.1), "{t:?}");
        assert_eq!(
            ray_height_surface(&Point3::new(0.1, 0.1, 3.0), &down, &g),
            None
        );
        let t = ray_height_surface(&Point3::new(-1.0, 0.1, 0.2), &Vector3::x(), &g);
        assert!(near(t, 1.5), "{t:?}");
    }

    #[test]
    fn cylinder_side_cap_and_ends() {
        // Vertical pole of radius 0.1 from z = 0 to z = 2 at x = 3.
        let (a, b) = (Point3::new(3.0, 0.0, 0.0), Point3::new(3.0, 0.0, 2.0));
        assert!(
            near(
                ray_cylinder(&ray([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]), &a, &b, 0.1),
                2.9
            ),
            "side"
        );
        assert!(
            near(
                ray_cylinder(&ray([3.0, 0.0, 5.0], [0.0, 0.0, -1.0]), &a, &b, 0.1),
                3.0
            ),
            "top cap"
        );
        assert_eq!(
            ray_cylinder(&ray([0.0, 0.0, 2.5], [1.0, 0.0, 0.0]), &a, &b, 0.1),
            None,
            "above the top"
        );
        assert_eq!(
            ray_cylinder(&ray([0.0, 1.0, 1.0], [1.0, 0.0, 0.0]), &a, &b, 0.1),
            None,
            "beside"
        );
        // Tilted boom-like link from (0,0,1) to (4,0,3), radius 0.3, hit from straight below its midpoint.
        let (a, b) = (Point3::new(0.0, 0.0, 1.0), Point3::new(4.0, 0.0, 3.0));
        let t = ray_cylinder(&ray([2.0, 0.0, -1.0], [0.0, 0.0, 1.0]), &a, &b, 0.3);
        let expected = 3.0 - 0.3 * (1.0f64 + 0.25).sqrt(); // surface under the axis along a slope of 1/2
        assert!(near(t, expected), "{t:?} vs {expected}");
    }
}
