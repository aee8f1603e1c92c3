//! Earthwork on the true terrain: cutting (a bucket edge below the surface) and depositing (dumped or spilled
//! material), with exact volume accounting.
//!
//! Volumes are measured on the grid: with bilinear patches, the ground's integral over the interior changes by
//! `Σ Δh_i · c²` when interior nodes `i` move by `Δh_i` (cell `c`). Every edit returns the volume it moved, so
//! what leaves the pit can be checked to arrive in the vessel, minus spill.

use crate::terrain::Terrain;

impl Terrain {
    /// Grid spacing, m.
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// Nodes within `radius_m` of `(x_m, y_m)`, staying off the grid border (so volumes stay exact), with
    /// their distance to the centre.
    fn nodes_within(&self, x_m: f64, y_m: f64, radius_m: f64) -> Vec<(usize, f64)> {
        let to_index =
            |v: f64, v0: f64, n: usize| ((v - v0) / self.cell_m).clamp(1.0, (n - 2) as f64);
        let (ix0, ix1) = (
            to_index(x_m - radius_m, self.x0_m, self.nx).floor() as usize,
            to_index(x_m + radius_m, self.x0_m, self.nx).ceil() as usize,
        );
        let (iy0, iy1) = (
            to_index(y_m - radius_m, self.y0_m, self.ny).floor() as usize,
            to_index(y_m + radius_m, self.y0_m, self.ny).ceil() as usize,
        );
        let mut nodes = Vec::new();
        for iy in iy0..=iy1 {
            for ix in ix0..=ix1 {
                let (x, y) = (
                    self.x0_m + ix as f64 * self.cell_m,
                    self.y0_m + iy as f64 * self.cell_m,
                );
                let d = (x - x_m).hypot(y - y_m);
                if d <= radius_m {
                    nodes.push((iy * self.nx + ix, d));
                }
            }
        }
        nodes
    }

    /// Keeps the raycast's block maxima true after the nodes within `radius_m` of `(x_m, y_m)` changed.
    fn refresh_around(&mut self, x_m: f64, y_m: f64, radius_m: f64) {
        let index = |v: f64, v0: f64| ((v - v0) / self.cell_m).max(0.0) as usize;
        let (x0, x1) = (
            index(x_m - radius_m, self.x0_m),
            index(x_m + radius_m, self.x0_m) + 2,
        );
        let (y0, y1) = (
            index(y_m - radius_m, self.y0_m),
            index(y_m + radius_m, self.y0_m) + 2,
        );
        self.refresh_blocks(x0..x1.min(self.nx), y0..y1.min(self.ny));
    }

    /// Lowers the ground inside the disc of `radius_m` around `(x_m, y_m)` to at most `floor_m` (a flat
    /// cut, as a bucket edge drawn across). Returns the volume removed, m³.
    pub fn cut(&mut self, x_m: f64, y_m: f64, radius_m: f64, floor_m: f64) -> f64 {
        let area = self.cell_m * self.cell_m;
        let mut removed = 0.0;
        for (i, _) in self.nodes_within(x_m, y_m, radius_m) {
            let h = f64::from(self.heights[i]);
            if h > floor_m {
                self.heights[i] = floor_m as f32;
                removed += (h - f64::from(self.heights[i])) * area;
            }
        }
        self.refresh_around(x_m, y_m, radius_m);
        removed
    }

    /// [`Self::cut`], removing at most `max_m3`: when the disc holds more above `floor_m`, the cut's floor
    /// is raised to the level that removes exactly `max_m3` (a bucket fills and rides up out of the soil).
    pub fn cut_at_most(
        &mut self,
        x_m: f64,
        y_m: f64,
        radius_m: f64,
        floor_m: f64,
        max_m3: f64,
    ) -> f64 {
        let area = self.cell_m * self.cell_m;
        let heights: Vec<f64> = self
            .nodes_within(x_m, y_m, radius_m)
            .into_iter()
            .map(|(i, _)| f64::from(self.heights[i]))
            .collect();
        let above = |f: f64| heights.iter().map(|h| (h - f).max(0.0)).sum::<f64>() * area;
        if above(floor_m) <= max_m3.max(0.0) {
            return self.cut(x_m, y_m, radius_m, floor_m);
        }
        // `above` falls from more than `max_m3` at `floor_m` to 0 at the highest node: bisect.
        let (mut lo, mut hi) = (floor_m, heights.iter().copied().fold(floor_m, f64::max));
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if above(mid) > max_m3 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        self.cut(x_m, y_m, radius_m, hi)
    }

    /// Trims the ground around the rectangle `[x0, x1, y0, y1]` to a batter: no node within `width_m` outside
    /// it stands higher than the rectangle's nearest edge node plus `slope` times its distance from the
    /// rectangle (what an operator leaves around a cut pad, instead of a vertical wall that would shade the
    /// pad from a cab sensor and, in real soil, slump). Returns the volume removed, m³.
    pub fn batter(&mut self, rect_m: [f64; 4], slope: f64, width_m: f64) -> f64 {
        let [x0, x1, y0, y1] = rect_m;
        let area = self.cell_m * self.cell_m;
        let c = self.cell_m;
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let reach = 0.5 * (x1 - x0).max(y1 - y0) + width_m;
        let mut removed = 0.0;
        for (i, _) in self.nodes_within(cx, cy, reach * std::f64::consts::SQRT_2) {
            let (x, y) = (
                self.x0_m + (i % self.nx) as f64 * c,
                self.y0_m + (i / self.nx) as f64 * c,
            );
            let (nx, ny) = (x.clamp(x0 + c, x1 - c), y.clamp(y0 + c, y1 - c));
            let d = (x - x.clamp(x0, x1)).hypot(y - y.clamp(y0, y1));
            if d <= 0.0 || d > width_m {
                continue;
            }
            let limit = self.height_at(nx, ny) + slope * d;
            let h = f64::from(self.heights[i]);
            if h > limit + 1e-6 {
                self.heights[i] = limit as f32;
                removed += (h - f64::from(self.heights[i])) * area;
            }
        }
        if removed > 0.0 {
            self.refresh_around(cx, cy, reach * std::f64::consts::SQRT_2);
        }
        removed
    }

    /// Adds `volume_m3` as a cone-shaped heap of `radius_m` around `(x_m, y_m)`. Returns the volume
    /// deposited, m³ (equal to `volume_m3` up to float32 rounding of the heights; 0 when the disc holds no
    /// node).
    pub fn deposit(&mut self, x_m: f64, y_m: f64, radius_m: f64, volume_m3: f64) -> f64 {
        let area = self.cell_m * self.cell_m;
        let nodes = self.nodes_within(x_m, y_m, radius_m);
        let weights: Vec<f64> = nodes
            .iter()
            .map(|(_, d)| 1.0 - d / radius_m.max(1e-9) + 1e-6)
            .collect();
        let total: f64 = weights.iter().sum();
        if total <= 0.0 || volume_m3 <= 0.0 {
            return 0.0;
        }
        let mut deposited = 0.0;
        for ((i, _), w) in nodes.iter().zip(&weights) {
            let before = f64::from(self.heights[*i]);
            self.heights[*i] = (before + volume_m3 * w / total / area) as f32;
            deposited += (f64::from(self.heights[*i]) - before) * area;
        }
        self.refresh_around(x_m, y_m, radius_m);
        deposited
    }

    /// Volume between the ground and the plane `z = datum_m` over the grid's interior nodes, m³ (negative
    /// where the ground is below the datum).
    pub fn volume_above(&self, datum_m: f64) -> f64 {
        let area = self.cell_m * self.cell_m;
        let mut v = 0.0;
        for iy in 1..self.ny - 1 {
            for ix in 1..self.nx - 1 {
                v += (f64::from(self.heights[iy * self.nx + ix]) - datum_m) * area;
            }
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use crate::terrain::{Terrain, TerrainConfig};

    fn flat() -> Terrain {
        let config = TerrainConfig {
            waves: 0,
            extent_m: 40.0,
            resolution_m: 0.1,
            ..TerrainConfig::default()
        };
        Terrain::new(&config, 1)
    }

    #[test]
    fn a_capped_cut_removes_exactly_its_cap_from_the_top() {
        let mut t = flat();
        // 1.57 m³ lie above -0.5 m in the disc; a bucket with room for 0.8 m³ takes the top 0.8 of them.
        let removed = t.cut_at_most(2.0, 3.0, 1.0, -0.5, 0.8);
        assert!((removed - 0.8).abs() < 1e-6, "{removed}");
        let level = t.height_at(2.0, 3.0);
        assert!(level > -0.5 && level < -0.2, "{level}");
        // Under the cap it is a plain cut.
        assert!(
            (t.cut_at_most(8.0, 3.0, 1.0, -0.1, 5.0) - std::f64::consts::PI * 0.1).abs() < 0.01
        );
    }

    #[test]
    fn a_cut_removes_what_the_disc_held_above_the_floor() {
        let mut t = flat();
        let removed = t.cut(2.0, 3.0, 1.0, -0.5);
        // A disc of radius 1 m cut 0.5 m deep: π·1²·0.5 ≈ 1.571 m³, within the grid's discretisation.
        assert!(
            (removed - std::f64::consts::PI * 0.5).abs() < 0.02,
            "removed {removed}"
        );
        assert!((t.height_at(2.0, 3.0) + 0.5).abs() < 1e-6);
        assert_eq!(t.height_at(5.0, 5.0), 0.0);
        assert_eq!(
            t.cut(2.0, 3.0, 1.0, -0.5),
            0.0,
            "cutting again at the same floor removes nothing"
        );
    }

    #[test]
    fn a_batter_slopes_the_walls_of_a_cut_rectangle_and_leaves_the_rest() {
        let mut t = flat();
        // A 2 m × 1 m pad cut 50 cm deep with vertical walls.
        for k in 0..=20 {
            for j in 0..=10 {
                t.cut(
                    4.0 + 0.1 * f64::from(k),
                    0.1 * f64::from(j) - 0.5,
                    0.05,
                    -0.5,
                );
            }
        }
        let removed = t.batter([4.0, 6.0, -0.5, 0.5], 1.0, 0.6);
        // 1:1 from the floor: 25 cm down at 25 cm out, the ground untouched 60 cm out and beyond.
        assert!(
            (t.height_at(3.75, 0.0) + 0.25).abs() < 0.02,
            "{}",
            t.height_at(3.75, 0.0)
        );
        assert!(
            (t.height_at(6.1, 0.0) + 0.4).abs() < 0.02,
            "{}",
            t.height_at(6.1, 0.0)
        );
        assert_eq!(t.height_at(3.3, 0.0), 0.0);
        assert_eq!(t.height_at(5.0, 1.2), 0.0);
        assert!(
            (t.height_at(5.0, 0.0) + 0.5).abs() < 1e-6,
            "the floor is not touched"
        );
        // A triangular prism of 0.5 × 0.5 / 2 along the 6 m perimeter (0.75 m³) and four quarter cones at
        // the corners (0.13 m³), less the grid's discretisation at the wall.
        assert!((0.65..0.9).contains(&removed), "removed {removed} m³");
        assert_eq!(t.batter([4.0, 6.0, -0.5, 0.5], 1.0, 0.6), 0.0, "idempotent");
    }

    #[test]
    fn soil_volume_is_conserved_from_pit_to_heap() {
        let mut t = flat();
        let before = t.volume_above(0.0);
        let mut moved = 0.0;
        for k in 0..20 {
            let removed = t.cut(
                -5.0 + 0.1 * f64::from(k),
                0.0,
                0.6,
                -0.05 * f64::from(k % 5 + 1),
            );
            moved += t.deposit(6.0, 2.0, 1.5, removed);
        }
        assert!(moved > 0.5, "moved {moved} m³");
        let after = t.volume_above(0.0);
        // Float32 heights round each node by < 1 µm; over thousands of nodes the budget closes far below 1 %.
        assert!(
            (after - before).abs() < 0.01 * moved,
            "before {before}, after {after}, moved {moved}"
        );
        assert!(t.height_at(6.0, 2.0) > 0.1, "the heap stands up");
    }

    #[test]
    fn raycasts_see_the_edited_ground() {
        let mut t = flat();
        t.deposit(10.0, 0.0, 2.0, 3.0);
        let top = t.height_at(10.0, 0.0);
        assert!(top > 0.5, "heap top {top}");
        // Looking down at the heap's top from 5 m above.
        let hit = t
            .raycast([10.0, 0.0, 5.0], [0.0, 0.0, -1.0], 20.0)
            .expect("hit");
        assert!((5.0 - hit - top).abs() < 1e-3);
        // A grazing ray across the slope still lands on the surface it reports.
        let dir = [0.995f64, 0.0, -0.0998];
        let n = dir.iter().map(|d| d * d).sum::<f64>().sqrt();
        let dir = dir.map(|d| d / n);
        let t_hit = t
            .raycast([0.0, 0.0, 1.2], dir, 40.0)
            .expect("hits heap or ground");
        let p = [t_hit * dir[0], 0.0, 1.2 + t_hit * dir[2]];
        assert!((p[2] - t.height_at(p[0], p[1])).abs() < 1e-3);
    }
}
