//! Ray intersections with the primitives a site scene is built from: spheres (calibration targets), finite
//! cylinders (poles, machine links, round columns), oriented boxes (columns, cabs, truck bodies) and grids of
//! flat-topped columns (the heap in a truck's vessel).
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

/// A grid of flat-topped columns in its own frame: cell `(i, j)` spans `[i c, (i+1) c] × [j c, (j+1) c]` and
/// rises from `z = 0` to `heights_m[j·nx + i]` (a heap of material in a truck vessel, say).
#[derive(Debug, Clone, Copy)]
pub struct HeightGrid<'a> {
    /// Cell edge, m.
    pub cell_m: f64,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Column heights, row-major (`j·nx + i`), m; zero or less is empty.
    pub heights_m: &'a [f64],
}

/// First entry of a ray (in the grid's frame) into a column of `grid`: a 2D DDA over the cells the ray's
/// footprint crosses (Amanatides & Woo), testing the ray's lowest height over each cell's span against its
/// top. Exact for flat-topped columns.
pub fn ray_height_grid(origin: &Point3<f64>, dir: &Vector3<f64>, grid: &HeightGrid) -> Option<f64> {
    let (size_x, size_y) = (grid.nx as f64 * grid.cell_m, grid.ny as f64 * grid.cell_m);
    if grid.heights_m.len() < grid.nx * grid.ny || grid.cell_m <= 0.0 {
        return None;
    }
    // Clip to the grid's footprint.
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for (o, d, size) in [(origin.x, dir.x, size_x), (origin.y, dir.y, size_y)] {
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
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| origin + dir * t;
    let start = at(t0);
    let cell_of = |v: f64, n: usize| ((v / grid.cell_m).floor().max(0.0) as usize).min(n - 1);
    let (mut i, mut j) = (cell_of(start.x, grid.nx), cell_of(start.y, grid.ny));
    let step = |d: f64| if d > 0.0 { 1i64 } else { -1 };
    let next_boundary = |k: usize, d: f64, o: f64| {
        if d.abs() < 1e-15 {
            f64::INFINITY
        } else {
            let edge = if d > 0.0 { k + 1 } else { k } as f64 * grid.cell_m;
            (edge - o) / d
        }
    };
    let (mut tx, mut ty) = (
        next_boundary(i, dir.x, origin.x),
        next_boundary(j, dir.y, origin.y),
    );
    let (dtx, dty) = (grid.cell_m / dir.x.abs(), grid.cell_m / dir.y.abs());
    let mut ta = t0;
    loop {
        let tb = tx.min(ty).min(t1);
        let top = grid.heights_m[j * grid.nx + i];
        if top > 0.0 {
            let (za, zb) = (at(ta).z, at(tb).z);
            if za <= top && za >= 0.0 {
                return Some(ta); // enters this column through its side
            }
            if za > top && zb <= top && dir.z < 0.0 {
                return Some(ta + (za - top) / -dir.z); // comes down onto its top
            }
        }
        if tb >= t1 {
            return None;
        }
        if tx < ty {
            let k = i as i64 + step(dir.x);
            if k < 0 || k >= grid.nx as i64 {
                return None;
            }
            i = k as usize;
            tx += dtx;
        } else {
            let k = j as i64 + step(dir.y);
            if k < 0 || k >= grid.ny as i64 {
                return None;
            }
            j = k as usize;
            ty += dty;
        }
        ta = tb;
    }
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

    #[test]
    fn height_grid_side_top_and_gaps() {
        // 4 × 1 cells of 1 m: empty, 0.5 m, empty, 2 m.
        let heights = [0.0, 0.5, 0.0, 2.0];
        let grid = HeightGrid {
            cell_m: 1.0,
            nx: 4,
            ny: 1,
            heights_m: &heights,
        };
        let hit = |o: [f64; 3], d: [f64; 3]| {
            let r = ray(o, d);
            ray_height_grid(&r.origin, &r.dir, &grid)
        };
        // Along x at z = 0.25: the side of cell 1 at x = 1.
        assert!(near(hit([-1.0, 0.5, 0.25], [1.0, 0.0, 0.0]), 2.0));
        // At z = 1: over cell 1, into the side of cell 3 at x = 3.
        assert!(near(hit([-1.0, 0.5, 1.0], [1.0, 0.0, 0.0]), 4.0));
        // Straight down onto cell 1's top and into empty cell 2 (floor is not a column).
        assert!(near(hit([1.5, 0.5, 3.0], [0.0, 0.0, -1.0]), 2.5));
        assert_eq!(hit([2.5, 0.5, 3.0], [0.0, 0.0, -1.0]), None);
        // Diagonal down at 45° from above cell 0: lands on cell 1's top (z = 0.5) at x = 1.5.
        let t = hit([0.0, 0.5, 2.0], [1.0, 0.0, -1.0]);
        assert!(near(t, 1.5 * 2f64.sqrt()), "{t:?}");
        assert_eq!(
            hit([-1.0, 3.0, 1.0], [1.0, 0.0, 0.0]),
            None,
            "beside the grid"
        );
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
