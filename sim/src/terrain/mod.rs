//! The site's ground: a heightfield sampled from smooth random relief, with exact raycasting against it.
//!
//! The relief `base + Σ a_i cos(k_i · (x, y) + φ_i)` is sampled on a regular grid; between samples the ground
//! is the bilinear patch of its four corners. The grid *is* the ground truth: [`Terrain::height_at`] and
//! [`Terrain::raycast`] both use it, and later edits (digging, dumping) change it in place.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod raycast;

pub(crate) use raycast::floor_i64;
pub use raycast::{BLOCK_CELLS, LEVELS};

/// Parameters of the random relief.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerrainConfig {
    /// Number of cosine waves summed.
    pub waves: u32,
    /// Largest amplitude of one wave, m.
    pub amplitude_m: f64,
    /// Shortest wavelength, m.
    pub min_wavelength_m: f64,
    /// Longest wavelength, m.
    pub max_wavelength_m: f64,
    /// Mean ground height, m.
    pub base_height_m: f64,
    /// Edge of the square site the grid covers, centred on the origin, m. Outside it the border height
    /// continues.
    pub extent_m: f64,
    /// Grid spacing, m.
    pub resolution_m: f64,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        Self {
            waves: 12,
            amplitude_m: 0.4,
            min_wavelength_m: 8.0,
            max_wavelength_m: 60.0,
            base_height_m: 0.0,
            extent_m: 240.0,
            resolution_m: 0.25,
        }
    }
}

/// A sampled heightfield: `heights[iy * nx + ix]` at `(x0 + ix·cell, y0 + iy·cell)`.
#[derive(Debug, Clone)]
pub struct Terrain {
    pub(crate) x0_m: f64,
    pub(crate) y0_m: f64,
    pub(crate) cell_m: f64,
    pub(crate) nx: usize,
    pub(crate) ny: usize,
    pub(crate) heights: Vec<f32>,
    /// Highest node of each block of each level of [`BLOCK_CELLS`] (edges included), row-major.
    pub(crate) block_max: [Vec<f32>; LEVELS],
    /// Blocks per side at each level.
    pub(crate) bnx: [usize; LEVELS],
    /// An upper bound of every node's height (raised by edits, never lowered), m.
    pub(crate) max_height_m: f32,
}

impl Terrain {
    /// Draws a terrain from `seed`.
    pub fn new(config: &TerrainConfig, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7e44_a1d0);
        let waves: Vec<[f64; 4]> = (0..config.waves)
            .map(|_| {
                let wavelength =
                    rng.random_range(config.min_wavelength_m..=config.max_wavelength_m);
                let dir = rng.random_range(0.0..std::f64::consts::TAU);
                let k = std::f64::consts::TAU / wavelength;
                let phase = rng.random_range(0.0..std::f64::consts::TAU);
                let amplitude = config.amplitude_m * rng.random_range(0.2..1.0)
                    / f64::from(config.waves.max(1)).sqrt();
                [k * dir.cos(), k * dir.sin(), phase, amplitude]
            })
            .collect();
        let cell_m = config.resolution_m.max(0.01);
        let n = ((config.extent_m.max(cell_m) / cell_m).ceil() as usize + 1).max(2);
        let (x0_m, y0_m) = (
            -0.5 * (n - 1) as f64 * cell_m,
            -0.5 * (n - 1) as f64 * cell_m,
        );
        // Along a row each wave's phase advances by a constant angle, so `cos` is a rotation recurrence
        // (two multiply-adds per node and wave instead of a `cos` call; drift stays below 1e-12 m).
        let mut heights = Vec::with_capacity(n * n);
        let mut row = vec![0.0f64; n];
        for iy in 0..n {
            let y = y0_m + iy as f64 * cell_m;
            row.fill(config.base_height_m);
            for w in &waves {
                let (mut s, mut c) = (w[0] * x0_m + w[1] * y + w[2]).sin_cos();
                let (sr, cr) = (w[0] * cell_m).sin_cos();
                for h in row.iter_mut() {
                    *h += w[3] * c;
                    (c, s) = (c * cr - s * sr, s * cr + c * sr);
                }
            }
            heights.extend(row.iter().map(|&h| h as f32));
        }
        let mut terrain = Self {
            x0_m,
            y0_m,
            cell_m,
            nx: n,
            ny: n,
            heights,
            block_max: std::array::from_fn(|_| Vec::new()),
            bnx: [0; LEVELS],
            max_height_m: f32::NEG_INFINITY,
        };
        for (level, size) in BLOCK_CELLS.into_iter().enumerate() {
            let blocks = (n - 1).div_ceil(size);
            terrain.bnx[level] = blocks;
            terrain.block_max[level] = vec![f32::NEG_INFINITY; blocks * blocks];
        }
        terrain.refresh_blocks(0..n, 0..n);
        terrain
    }

    /// Ground height at site position `(x_m, y_m)`, m: bilinear between grid samples. This is the ground truth.
    pub fn height_at(&self, x_m: f64, y_m: f64) -> f64 {
        let fx = ((x_m - self.x0_m) / self.cell_m).clamp(0.0, (self.nx - 1) as f64);
        let fy = ((y_m - self.y0_m) / self.cell_m).clamp(0.0, (self.ny - 1) as f64);
        let (ix, iy) = (
            (fx as usize).min(self.nx - 2),
            (fy as usize).min(self.ny - 2),
        );
        let (u, v) = (fx - ix as f64, fy - iy as f64);
        let i = iy * self.nx + ix;
        let (h00, h10) = (f64::from(self.heights[i]), f64::from(self.heights[i + 1]));
        let (h01, h11) = (
            f64::from(self.heights[i + self.nx]),
            f64::from(self.heights[i + self.nx + 1]),
        );
        (h00 * (1.0 - u) + h10 * u) * (1.0 - v) + (h01 * (1.0 - u) + h11 * u) * v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_terrain_other_seed_other_terrain() {
        let cfg = TerrainConfig::default();
        let (a, b, c) = (
            Terrain::new(&cfg, 1),
            Terrain::new(&cfg, 1),
            Terrain::new(&cfg, 2),
        );
        assert_eq!(a.height_at(3.0, 4.0), b.height_at(3.0, 4.0));
        assert_ne!(a.height_at(3.0, 4.0), c.height_at(3.0, 4.0));
    }

    #[test]
    fn raycast_hits_the_surface_it_reports() {
        let terrain = Terrain::new(&TerrainConfig::default(), 7);
        let origin = [0.0, 0.0, 3.0];
        for i in 0..200 {
            let az = f64::from(i) * 0.031;
            let el = -0.05 - f64::from(i % 20) * 0.02;
            let dir = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
            if let Some(t) = terrain.raycast(origin, dir, 200.0) {
                let p = [t * dir[0], t * dir[1], 3.0 + t * dir[2]];
                let gap = p[2] - terrain.height_at(p[0], p[1]);
                assert!(gap.abs() < 1e-3, "ray {i}: gap {gap} at t {t}");
            } else {
                panic!("descending ray {i} from 3 m must hit within 200 m");
            }
        }
        assert_eq!(terrain.raycast(origin, [0.0, 0.0, 1.0], 100.0), None);
    }
}
