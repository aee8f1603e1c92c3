//! Exact raycasting against the bilinear heightfield, two levels deep.
//!
//! A 2D DDA (Amanatides & Woo) walks the blocks of [`BLOCK_CELLS`]`[0]`² cells the ray's footprint crosses
//! and skips every block whose highest node is below the ray's lowest point over it; inside a block that
//! may be hit, the same walk over its sub-blocks of the next level, down to the cells. On a
//! cell, the ground along the ray is a quadratic in `t` (bilinear in `x, y`, each linear in `t`), so the hit
//! is the smallest root of `z(t) − h(t)` on the cell's span — exact, with no step size to tune and no slope
//! bound, so vertical cut walls cost nothing extra.

use super::Terrain;
use sitetwin_core::Iso3;

/// Cells per block side of the two skipping levels, coarse to fine (the coarse a multiple of the fine).
pub const BLOCK_CELLS: [usize; LEVELS] = [16, 4];

/// Skipping levels (the walk in [`Terrain::raycast`] nests one closure per level).
pub const LEVELS: usize = 2;

/// `⌊x⌋` as an integer without a libm call (baseline x86-64 has no rounding instruction, so `f64::floor`
/// is a function call in the innermost loop). Exact for |x| < 2⁶³.
#[inline]
pub(crate) fn floor_i64(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x {
        i - 1
    } else {
        i
    }
}

/// Iterates the cells of a regular 2D grid that a ray's footprint crosses, with their `t` spans.
struct Dda {
    cell: [i64; 2],
    step: [i64; 2],
    t_next: [f64; 2],
    t_delta: [f64; 2],
}

impl Dda {
    /// Starts at `t0` on a grid of `size` cells of `scale` base cells each; the footprint is
    /// `p(t) = origin + t·dir` in base cells and `inv_dir = 1 / dir` (precomputed per ray: no division here).
    #[inline(always)]
    fn new(
        origin: [f64; 2],
        dir: [f64; 2],
        inv_dir: [f64; 2],
        scale: f64,
        t0: f64,
        size: [i64; 2],
    ) -> Self {
        let mut dda = Self {
            cell: [0; 2],
            step: [0; 2],
            t_next: [f64::INFINITY; 2],
            t_delta: [f64::INFINITY; 2],
        };
        let inv_scale = 1.0 / scale;
        for k in 0..2 {
            let inv = inv_dir[k];
            let p = (origin[k] + t0 * dir[k]) * inv_scale;
            dda.cell[k] = floor_i64(p).clamp(0, size[k] - 1);
            if inv.is_finite() {
                let forward = inv > 0.0;
                dda.step[k] = if forward { 1 } else { -1 };
                let edge = (dda.cell[k] + i64::from(forward)) as f64 * scale;
                dda.t_next[k] = (edge - origin[k]) * inv;
                dda.t_delta[k] = scale * inv.abs();
            }
        }
        dda
    }

    /// End of the current cell's span.
    #[inline(always)]
    fn t_exit(&self) -> f64 {
        self.t_next[0].min(self.t_next[1])
    }

    /// Moves to the next cell. (Scalar branches, not `self.t_next[k]` with a computed `k`: an indexed
    /// update keeps the state in memory and stalls on store forwarding, a third of the raycast's time.)
    #[inline(always)]
    fn advance(&mut self) {
        if self.t_next[1] < self.t_next[0] {
            self.cell[1] += self.step[1];
            self.t_next[1] += self.t_delta[1];
        } else {
            self.cell[0] += self.step[0];
            self.t_next[0] += self.t_delta[0];
        }
    }
}

/// A ray in both the site frame and grid-cell units, with the terrain's top.
struct GridRay {
    origin: [f64; 3],
    dir: [f64; 3],
    o: [f64; 2],
    d: [f64; 2],
    /// `1 / d` per axis (infinite along an axis the ray does not move on).
    inv_d: [f64; 2],
    top: f64,
}

/// Smallest root in `[0, s_max]` of `a s² + b s + c` with `c > 0` at `s = 0`.
fn first_root(a: f64, b: f64, c: f64, s_max: f64) -> Option<f64> {
    if c <= 0.0 {
        return Some(0.0);
    }
    let in_span = |s: f64| (0.0..=s_max * (1.0 + 1e-12)).contains(&s).then_some(s);
    if a.abs() < 1e-12 {
        return if b < 0.0 { in_span(-c / b) } else { None };
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return None;
    }
    // Numerically stable pair of roots.
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    let (r0, r1) = (q / a, if q != 0.0 { c / q } else { f64::INFINITY });
    let (lo, hi) = (r0.min(r1), r0.max(r1));
    if lo >= 0.0 {
        in_span(lo)
    } else {
        in_span(hi)
    }
}

impl Terrain {
    /// Recomputes the block maxima of the blocks touching nodes `xs × ys`, fine level first.
    pub(crate) fn refresh_blocks(
        &mut self,
        xs: std::ops::Range<usize>,
        ys: std::ops::Range<usize>,
    ) {
        let cells = self.nx - 1;
        for level in (0..LEVELS).rev() {
            let size = BLOCK_CELLS[level];
            let n = self.bnx[level];
            let range = |r: &std::ops::Range<usize>| {
                (r.start.saturating_sub(1) / size)..(r.end.min(cells) / size + 1).min(n)
            };
            for by in range(&ys) {
                for bx in range(&xs) {
                    let max = if level == LEVELS - 1 {
                        let mut max = f32::NEG_INFINITY;
                        for iy in by * size..=((by + 1) * size).min(self.ny - 1) {
                            let row = &self.heights[iy * self.nx..(iy + 1) * self.nx];
                            for &h in &row[bx * size..=((bx + 1) * size).min(self.nx - 1)] {
                                max = max.max(h);
                            }
                        }
                        max
                    } else {
                        // The maximum of the fine blocks it holds.
                        let k = size / BLOCK_CELLS[level + 1];
                        let fine = self.bnx[level + 1];
                        let mut max = f32::NEG_INFINITY;
                        for fy in by * k..((by + 1) * k).min(fine) {
                            for fx in bx * k..((bx + 1) * k).min(fine) {
                                max = max.max(self.block_max[level + 1][fy * fine + fx]);
                            }
                        }
                        max
                    };
                    self.block_max[level][by * n + bx] = max;
                    self.max_height_m = self.max_height_m.max(max);
                }
            }
        }
    }

    /// Distance along the unit ray `origin + t·dir` to the ground, if it hits within `max_range_m` over the
    /// grid's extent. A ray that starts below the ground returns `None`.
    pub fn raycast(&self, origin: [f64; 3], dir: [f64; 3], max_range_m: f64) -> Option<f64> {
        // Below the ground is only possible under the highest node (one compare saves a lookup for most
        // sensors, which sit above everything).
        if origin[2] <= f64::from(self.max_height_m)
            && origin[2] < self.height_at(origin[0], origin[1])
        {
            return None;
        }
        // Grid coordinates in cells: node (i, j) at (i, j).
        let o = [
            (origin[0] - self.x0_m) / self.cell_m,
            (origin[1] - self.y0_m) / self.cell_m,
        ];
        let d = [dir[0] / self.cell_m, dir[1] / self.cell_m];
        let cells = [(self.nx - 1) as f64, (self.ny - 1) as f64];
        let (mut t0, mut t1) = (0.0f64, max_range_m);
        for k in 0..2 {
            if d[k] == 0.0 {
                if o[k] < 0.0 || o[k] > cells[k] {
                    return None;
                }
                continue;
            }
            let (a, b) = ((0.0 - o[k]) / d[k], (cells[k] - o[k]) / d[k]);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
        // Nothing is above the highest node: start where the ray comes down to it, stop if it never does.
        let top = f64::from(self.max_height_m);
        if origin[2] > top {
            if dir[2] >= 0.0 {
                return None;
            }
            t0 = t0.max((origin[2] - top) / -dir[2]);
        }
        if t0 > t1 {
            return None;
        }
        let ray = GridRay {
            origin,
            dir,
            o,
            d,
            inv_d: [1.0 / d[0], 1.0 / d[1]],
            top,
        };
        self.walk_level(0, &ray, (t0, t1), |coarse| {
            self.walk_level(1, &ray, coarse, |fine| self.walk_cells(&ray, fine))
        })
    }

    /// The walk over the blocks of `level` within the span `(ta, tb)`, calling `descend` on the span of
    /// every block the ray may hit. (A closure per level rather than recursion: each level is inlined into
    /// the next, and the walk state stays in registers.)
    #[inline(always)]
    fn walk_level(
        &self,
        level: usize,
        ray: &GridRay,
        (ta, tb): (f64, f64),
        mut descend: impl FnMut((f64, f64)) -> Option<f64>,
    ) -> Option<f64> {
        let size = BLOCK_CELLS[level] as f64;
        let n = self.bnx[level] as i64;
        let maxima = &self.block_max[level];
        let z = |t: f64| ray.origin[2] + t * ray.dir[2];
        let mut blocks = Dda::new(ray.o, ray.d, ray.inv_d, size, ta, [n, n]);
        let mut sa = ta;
        loop {
            let sb = blocks.t_exit().min(tb);
            let [bx, by] = blocks.cell;
            if !(0..n).contains(&bx) || !(0..n).contains(&by) {
                return None;
            }
            let block_top = f64::from(maxima[by as usize * n as usize + bx as usize]);
            if z(sa).min(z(sb)) <= block_top {
                if let Some(t) = descend((sa, sb)) {
                    return Some(t);
                }
            }
            if sb >= tb || (level == 0 && ray.dir[2] >= 0.0 && z(sb) > ray.top) {
                return None;
            }
            blocks.advance();
            sa = sb;
        }
    }

    /// The cell-level walk over the span `(ta, tb)` of one fine block.
    #[inline(always)]
    fn walk_cells(&self, ray: &GridRay, (ta, tb): (f64, f64)) -> Option<f64> {
        let (origin, dir, o, d) = (ray.origin, ray.dir, ray.o, ray.d);
        let size = [(self.nx - 1) as i64, (self.ny - 1) as i64];
        let mut cells = Dda::new(o, d, ray.inv_d, 1.0, ta, size);
        let mut sa = ta;
        while sa < tb {
            let sb = cells.t_exit().min(tb);
            let [ix, iy] = cells.cell;
            if !(0..size[0]).contains(&ix) || !(0..size[1]).contains(&iy) {
                return None;
            }
            let i = iy as usize * self.nx + ix as usize;
            let h = [
                f64::from(self.heights[i]),
                f64::from(self.heights[i + 1]),
                f64::from(self.heights[i + self.nx]),
                f64::from(self.heights[i + self.nx + 1]),
            ];
            let (za, zb) = (origin[2] + sa * dir[2], origin[2] + sb * dir[2]);
            if za.min(zb) <= h[0].max(h[1]).max(h[2]).max(h[3]) {
                // h(u, v) = h00 + (h10 − h00) u + (h01 − h00) v + (h00 − h10 − h01 + h11) u v, with
                // u = u0 + du s and v = v0 + dv s for s = t − sa; the gap z − h is quadratic in s.
                let (u0, v0) = (o[0] + sa * d[0] - ix as f64, o[1] + sa * d[1] - iy as f64);
                let (du, dv) = (d[0], d[1]);
                let (hu, hv, huv) = (h[1] - h[0], h[2] - h[0], h[0] - h[1] - h[2] + h[3]);
                let a = -huv * du * dv;
                let b = dir[2] - hu * du - hv * dv - huv * (u0 * dv + v0 * du);
                let c = za - (h[0] + hu * u0 + hv * v0 + huv * u0 * v0);
                if let Some(s) = first_root(a, b, c, sb - sa) {
                    return Some(sa + s);
                }
            }
            cells.advance();
            sa = sb;
        }
        None
    }

    /// Raycast from a sensor pose: `dir_sensor` is a unit vector in the sensor frame.
    pub fn raycast_from(
        &self,
        site_from_sensor: &Iso3,
        dir_sensor: [f64; 3],
        max_range_m: f64,
    ) -> Option<f64> {
        let o = site_from_sensor.translation.vector;
        let d = site_from_sensor.rotation * nalgebra::Vector3::from(dir_sensor);
        self.raycast([o.x, o.y, o.z], [d.x, d.y, d.z], max_range_m)
    }
}

#[cfg(test)]
mod tests {
    use crate::terrain::{Terrain, TerrainConfig};

    fn flat() -> Terrain {
        let config = TerrainConfig {
            amplitude_m: 0.0,
            extent_m: 40.0,
            resolution_m: 0.1,
            ..TerrainConfig::default()
        };
        Terrain::new(&config, 1)
    }

    #[test]
    fn a_vertical_cut_wall_is_hit_exactly() {
        let mut terrain = flat();
        let ground = terrain.height_at(0.0, 0.0);
        // A pit 1 m deep and 2 m in radius around (5, 0); rays from its centre hit the wall.
        terrain.cut(5.0, 0.0, 2.0, ground - 1.0);
        let origin = [5.0, 0.0, ground - 0.5];
        let t = terrain
            .raycast(origin, [1.0, 0.0, 0.0], 10.0)
            .expect("wall");
        assert!((1.9..=2.1).contains(&t), "wall at {t}");
        // From above, straight down onto the pit floor.
        let t = terrain
            .raycast([5.0, 0.0, ground + 2.0], [0.0, 0.0, -1.0], 10.0)
            .expect("floor");
        assert!((t - 3.0).abs() < 1e-6, "floor at {t}");
    }

    #[test]
    fn grazing_and_diagonal_rays_land_on_the_surface() {
        let terrain = Terrain::new(&TerrainConfig::default(), 11);
        for i in 0..2000 {
            let az = f64::from(i) * 0.0137;
            let el = -0.01 - f64::from(i % 40) * 0.01;
            let dir = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
            let origin = [1.3, -2.1, terrain.height_at(1.3, -2.1) + 2.5];
            if let Some(t) = terrain.raycast(origin, dir, 300.0) {
                let p = [origin[0] + t * dir[0], origin[1] + t * dir[1]];
                let gap = origin[2] + t * dir[2] - terrain.height_at(p[0], p[1]);
                assert!(gap.abs() < 1e-6, "ray {i}: gap {gap} at t {t}");
                // Nothing was skipped: the ray stays above the ground before the hit.
                for k in 1..50 {
                    let s = t * f64::from(k) / 50.0;
                    let q = [origin[0] + s * dir[0], origin[1] + s * dir[1]];
                    assert!(origin[2] + s * dir[2] >= terrain.height_at(q[0], q[1]) - 1e-9);
                }
            }
        }
    }
}
