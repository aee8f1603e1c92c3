//! Design points: where the grading rule is evaluated (\[Molaei\] §2.3: the design model's grid, exported
//! as a point cloud at the grid size).

use super::DesignSurface;
use std::collections::HashMap;

/// One design point, site frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignPoint {
    /// Position, m.
    pub x_m: f64,
    /// Position, m.
    pub y_m: f64,
    /// Design height, m.
    pub z_m: f64,
}

/// The design points of one design, each standing for a square region of interest of side `cell_m`,
/// with a bucket index for "which points lie near (x, y)".
#[derive(Debug, Clone)]
pub struct DesignPoints {
    points: Vec<DesignPoint>,
    cell_m: f64,
    buckets: HashMap<(i64, i64), Vec<u32>>,
}

/// Whether `(x, y)` lies inside `polygon` (even–odd rule; vertices in order, closing edge implied).
pub fn inside_polygon(polygon: &[[f64; 2]], x: f64, y: f64) -> bool {
    let mut inside = false;
    let n = polygon.len();
    for i in 0..n {
        let [xi, yi] = polygon[i];
        let [xj, yj] = polygon[(i + n - 1) % n];
        if (yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi {
            inside = !inside;
        }
    }
    inside
}

impl DesignPoints {
    /// Points given as they are (a design exported as a point cloud at its grid size); points with a
    /// non-finite coordinate are dropped. Each stands for a square of side `cell_m`.
    pub fn from_points(points: Vec<DesignPoint>, cell_m: f64) -> Self {
        let points: Vec<_> = points
            .into_iter()
            .filter(|p| p.x_m.is_finite() && p.y_m.is_finite() && p.z_m.is_finite())
            .collect();
        let mut buckets: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
        let cell = if cell_m > 0.0 { cell_m } else { 1.0 };
        for (i, p) in points.iter().enumerate() {
            let key = ((p.x_m / cell).floor() as i64, (p.y_m / cell).floor() as i64);
            buckets.entry(key).or_default().push(i as u32);
        }
        Self {
            points,
            cell_m,
            buckets,
        }
    }

    /// Samples `surface` on a grid of `cell_m` anchored at `min_m` (point centres at `min + (i + ½)·cell`)
    /// over the rectangle `min_m..max_m` (whole cells only), keeping points where the design is defined and,
    /// with a boundary, inside it.
    pub fn sample(
        surface: &impl DesignSurface,
        min_m: [f64; 2],
        max_m: [f64; 2],
        cell_m: f64,
        boundary: Option<&[[f64; 2]]>,
    ) -> Self {
        if !(cell_m > 0.0 && cell_m.is_finite()) {
            return Self::from_points(Vec::new(), 1.0);
        }
        // Whole cells only; the small epsilon keeps 4.0 / 0.1 from rounding down to 39.
        let count = |lo: f64, hi: f64| ((hi - lo) / cell_m + 1e-9).floor().max(0.0) as usize;
        let (nx, ny) = (count(min_m[0], max_m[0]), count(min_m[1], max_m[1]));
        let mut points = Vec::new();
        for iy in 0..ny {
            for ix in 0..nx {
                let x_m = min_m[0] + (ix as f64 + 0.5) * cell_m;
                let y_m = min_m[1] + (iy as f64 + 0.5) * cell_m;
                if boundary.is_some_and(|b| b.len() >= 3 && !inside_polygon(b, x_m, y_m)) {
                    continue;
                }
                if let Some(z_m) = surface.design_height_m(x_m, y_m) {
                    points.push(DesignPoint { x_m, y_m, z_m });
                }
            }
        }
        Self::from_points(points, cell_m)
    }

    /// The points.
    pub fn points(&self) -> &[DesignPoint] {
        &self.points
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// ROI side, m.
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// Area one point stands for, m².
    pub fn point_area_m2(&self) -> f64 {
        self.cell_m * self.cell_m
    }

    /// Area of the whole design, m².
    pub fn design_area_m2(&self) -> f64 {
        self.points.len() as f64 * self.point_area_m2()
    }

    /// Indices of the points within `radius_m` (horizontal) of `(x_m, y_m)`.
    pub fn near(&self, x_m: f64, y_m: f64, radius_m: f64) -> impl Iterator<Item = usize> + '_ {
        let cell = if self.cell_m > 0.0 { self.cell_m } else { 1.0 };
        let r = if radius_m.is_finite() {
            radius_m.max(0.0)
        } else {
            0.0
        };
        let lo = (
            ((x_m - r) / cell).floor() as i64,
            ((y_m - r) / cell).floor() as i64,
        );
        let hi = (
            ((x_m + r) / cell).floor() as i64,
            ((y_m + r) / cell).floor() as i64,
        );
        let finite = x_m.is_finite() && y_m.is_finite() && (hi.0 - lo.0) < 100_000;
        let keys = finite
            .then(|| (lo.1..=hi.1).flat_map(move |by| (lo.0..=hi.0).map(move |bx| (bx, by))))
            .into_iter()
            .flatten();
        keys.filter_map(|k| self.buckets.get(&k))
            .flatten()
            .map(|&i| i as usize)
            .filter(move |&i| {
                let p = &self.points[i];
                (p.x_m - x_m).powi(2) + (p.y_m - y_m).powi(2) <= r * r
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grading::DesignPlane;

    #[test]
    fn a_plane_is_sampled_at_cell_centres_and_clipped_by_its_boundary() {
        let pad = DesignPlane::level("pad", [11.0, 0.0], [2.0, 4.0], -0.5);
        let all = DesignPoints::sample(&pad, [10.0, -2.0], [12.0, 2.0], 0.1, None);
        assert_eq!(all.len(), 800);
        assert!((all.design_area_m2() - 8.0).abs() < 1e-9);
        assert!((all.points()[0].x_m - 10.05).abs() < 1e-12);
        // A triangle over half the rectangle keeps half the points (the diagonal splits cells exactly).
        let half = [[10.0, -2.0], [12.0, -2.0], [12.0, 2.0]];
        let clipped = DesignPoints::sample(&pad, [10.0, -2.0], [12.0, 2.0], 0.1, Some(&half));
        assert!(
            (clipped.len() as f64 - 400.0).abs() <= 20.0,
            "{}",
            clipped.len()
        );
        assert!(clipped
            .points()
            .iter()
            .all(|p| inside_polygon(&half, p.x_m, p.y_m)));
    }

    #[test]
    fn near_finds_exactly_the_points_within_the_radius() {
        let pad = DesignPlane::level("pad", [0.0, 0.0], [4.0, 4.0], 0.0);
        let pts = DesignPoints::sample(&pad, [-2.0, -2.0], [2.0, 2.0], 0.1, None);
        let mut found: Vec<_> = pts.near(0.3, -0.2, 0.25).collect();
        found.sort_unstable();
        let mut brute: Vec<_> = (0..pts.len())
            .filter(|&i| {
                let p = pts.points()[i];
                (p.x_m - 0.3).powi(2) + (p.y_m + 0.2).powi(2) <= 0.0625
            })
            .collect();
        brute.sort_unstable();
        assert!(!brute.is_empty());
        assert_eq!(found, brute);
        assert_eq!(pts.near(f64::NAN, 0.0, 1.0).count(), 0);
    }
}
