//! Surface height under a point: linear (barycentric) interpolation in the containing triangle.

use super::TinSurface;

/// Points within this barycentric tolerance of a triangle's edge count as inside it, so a
/// point on a shared edge finds a triangle despite rounding.
const EDGE_TOLERANCE: f64 = 1e-9;

/// The height of `(x_m, y_m)` in triangle `t`, or `None` when it lies outside, the triangle is
/// degenerate in plan, or an index is out of range.
fn interpolate(points_m: &[[f64; 3]], t: &[u32; 3], x_m: f64, y_m: f64) -> Option<f64> {
    let [a, b, c] = [
        points_m.get(t[0] as usize)?,
        points_m.get(t[1] as usize)?,
        points_m.get(t[2] as usize)?,
    ];
    let det = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1]);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let la = ((b[1] - c[1]) * (x_m - c[0]) + (c[0] - b[0]) * (y_m - c[1])) / det;
    let lb = ((c[1] - a[1]) * (x_m - c[0]) + (a[0] - c[0]) * (y_m - c[1])) / det;
    let lc = 1.0 - la - lb;
    let inside = [la, lb, lc].iter().all(|l| *l >= -EDGE_TOLERANCE);
    inside.then(|| la * a[2] + lb * b[2] + lc * c[2])
}

impl TinSurface {
    /// The surface height at `(x_m, y_m)`, interpolated in the first triangle containing it,
    /// `None` outside the surface. Checks every triangle: for many queries build a [`TinGrid`].
    pub fn height_at(&self, x_m: f64, y_m: f64) -> Option<f64> {
        self.triangles
            .iter()
            .find_map(|t| interpolate(&self.points_m, t, x_m, y_m))
    }
}

/// A uniform grid over a surface's plan extent listing the triangles overlapping each cell, so
/// a height query checks a few triangles instead of all.
#[derive(Debug, Clone)]
pub struct TinGrid<'a> {
    surface: &'a TinSurface,
    min_m: [f64; 2],
    cell_m: f64,
    nx: usize,
    ny: usize,
    /// Triangle indices per cell, row-major, `y` rows.
    cells: Vec<Vec<u32>>,
}

impl<'a> TinGrid<'a> {
    /// Indexes `surface`, with cells about the size of an average triangle.
    pub fn new(surface: &'a TinSurface) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        let bounds = |t: &[u32; 3]| -> Option<([f64; 2], [f64; 2])> {
            let [a, b, c] = t.map(|i| surface.points_m.get(i as usize));
            let (a, b, c) = (a?, b?, c?);
            let lo = [0, 1].map(|k| a[k].min(b[k]).min(c[k]));
            let hi = [0, 1].map(|k| a[k].max(b[k]).max(c[k]));
            Some((lo, hi))
        };
        let boxes: Vec<_> = surface.triangles.iter().map(bounds).collect();
        for (l, h) in boxes.iter().flatten() {
            for k in 0..2 {
                lo[k] = lo[k].min(l[k]);
                hi[k] = hi[k].max(h[k]);
            }
        }
        let n = boxes.iter().flatten().count();
        let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
        if n == 0 || !(w.is_finite() && h.is_finite()) {
            return TinGrid {
                surface,
                min_m: [0.0; 2],
                cell_m: 1.0,
                nx: 0,
                ny: 0,
                cells: Vec::new(),
            };
        }
        let mut cell_m = (w * h / n as f64).sqrt();
        if cell_m == 0.0 || !cell_m.is_finite() {
            cell_m = w.max(h).max(1.0);
        }
        // At most about 4 cells per triangle, whatever the aspect ratio.
        let count = |cell: f64| {
            (
                (w / cell).floor() as usize + 1,
                (h / cell).floor() as usize + 1,
            )
        };
        while count(cell_m).0.saturating_mul(count(cell_m).1) > 4 * n + 16 {
            cell_m *= 1.5;
        }
        let (nx, ny) = count(cell_m);
        let mut cells = vec![Vec::new(); nx * ny];
        let to_cell = |v: f64, k: usize, n: usize| (((v - lo[k]) / cell_m) as usize).min(n - 1);
        for (t, b) in boxes.iter().enumerate() {
            let Some((l, h)) = b else { continue };
            for j in to_cell(l[1], 1, ny)..=to_cell(h[1], 1, ny) {
                for i in to_cell(l[0], 0, nx)..=to_cell(h[0], 0, nx) {
                    cells[j * nx + i].push(t as u32);
                }
            }
        }
        TinGrid {
            surface,
            min_m: lo,
            cell_m,
            nx,
            ny,
            cells,
        }
    }

    /// The surface height at `(x_m, y_m)`, as [`TinSurface::height_at`] gives it.
    pub fn height_at(&self, x_m: f64, y_m: f64) -> Option<f64> {
        let fx = (x_m - self.min_m[0]) / self.cell_m;
        let fy = (y_m - self.min_m[1]) / self.cell_m;
        // A point a rounding error outside the extent still finds its edge triangle.
        let slack = EDGE_TOLERANCE * 1e3;
        let (nx, ny) = (self.nx as f64, self.ny as f64);
        let inside = fx >= -slack && fy >= -slack && fx < nx + slack && fy < ny + slack;
        if !inside || self.cells.is_empty() {
            return None;
        }
        let (i, j) = (
            (fx.max(0.0) as usize).min(self.nx - 1),
            (fy.max(0.0) as usize).min(self.ny - 1),
        );
        self.cells[j * self.nx + i].iter().find_map(|&t| {
            let tri = self.surface.triangles.get(t as usize)?;
            interpolate(&self.surface.points_m, tri, x_m, y_m)
        })
    }
}

#[cfg(test)]
mod tests {
    use crate::landxml::grid_tin;

    use super::*;

    #[test]
    fn a_plane_interpolates_exactly_and_grid_agrees_with_brute_force() {
        let plane = |x: f64, y: f64| 10.0 + 0.5 * x - 0.25 * y;
        let s = grid_tin("plane", -3.0, 2.0, 9.0, 5.0, 0.7, plane);
        let grid = TinGrid::new(&s);
        for k in 0..500 {
            let (x, y) = (
                -3.5 + 10.0 * ((k * 37 % 101) as f64 / 100.0),
                1.5 + 6.0 * ((k * 53 % 97) as f64 / 96.0),
            );
            let brute = s.height_at(x, y);
            assert_eq!(
                grid.height_at(x, y).is_some(),
                brute.is_some(),
                "({x}, {y})"
            );
            if let Some(z) = brute {
                assert!((z - plane(x, y)).abs() < 1e-9);
                assert!((grid.height_at(x, y).unwrap_or(f64::NAN) - z).abs() < 1e-12);
            }
        }
        // Corners and edges are inside, a hair beyond is not.
        assert!((s.height_at(6.0, 7.0).unwrap_or(f64::NAN) - plane(6.0, 7.0)).abs() < 1e-9);
        assert!(grid.height_at(6.0, 7.0).is_some());
        assert_eq!(s.height_at(6.001, 7.0), None);
        assert_eq!(grid.height_at(-3.001, 4.0), None);
    }

    #[test]
    fn degenerate_and_empty_surfaces_give_none() {
        let sliver = TinSurface {
            name: "line".into(),
            points_m: vec![[0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [2.0, 2.0, 1.0]],
            triangles: vec![[0, 1, 2], [0, 1, 7]],
        };
        assert_eq!(sliver.height_at(1.0, 1.0), None);
        assert_eq!(TinGrid::new(&sliver).height_at(1.0, 1.0), None);
        let empty = TinSurface::default();
        assert_eq!(TinGrid::new(&empty).height_at(0.0, 0.0), None);
    }
}
