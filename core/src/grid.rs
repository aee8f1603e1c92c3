//! A sparse, tiled 2.5D grid in the site frame.
//!
//! The site plane is cut into square tiles of `tile_cells × tile_cells` cells; a tile is allocated the first
//! time a point lands in it, so memory grows with what was observed, not with the site's extent.
//! Per-cell layers are stored as parallel arrays (row-major, `row = y`, `col = x`).
//!
//! This module holds the layout (geometry, tile keys, the per-layer tile of the wire); the map and its
//! Bayesian fusion rules (\[Molaei\] eqs 4–5) are in [`crate::elevation`].

/// Geometry of the grid: cell size and tile size.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GridSpec {
    /// Edge length of one square cell, metres.
    pub cell_size_m: f64,
    /// Cells along one edge of a tile.
    pub tile_cells: u32,
}

impl Default for GridSpec {
    fn default() -> Self {
        Self {
            cell_size_m: 0.05,
            tile_cells: 64,
        }
    }
}

impl GridSpec {
    /// Edge length of one tile, metres.
    pub fn tile_size_m(&self) -> f64 {
        self.cell_size_m * f64::from(self.tile_cells)
    }

    /// The tile and the cell index inside it that contain site position `(x_m, y_m)`.
    ///
    /// A shift and a mask for tiles of 2^k cells (the default 64), else float arithmetic with an exact fix-up,
    /// instead of integer `div_euclid` (four integer divisions per point dominated fusion); [`floor_fast`]
    /// instead of `f64::floor` (a libm call on baseline x86-64).
    // Always inlined: fusion calls it once per point, and as a call it cost a quarter of fusion's time.
    #[inline(always)]
    pub fn locate(&self, x_m: f64, y_m: f64) -> (TileKey, usize) {
        let n = f64::from(self.tile_cells);
        let inv_n = 1.0 / n;
        let shift = self.tile_cells.trailing_zeros();
        let power_of_two = self.tile_cells.is_power_of_two();
        let split = |v: f64| {
            let g = floor_fast(v / self.cell_size_m);
            if power_of_two && g.abs() < 2_147_483_648.0 {
                // Tiles of 2^k cells: an arithmetic shift is the floor division, the mask the remainder.
                let g = g as i64;
                return (
                    (g >> shift) as i32,
                    (g & i64::from(self.tile_cells - 1)) as usize,
                );
            }
            // g is an integer: a product by 1/n is off by at most one tile, which the fix-up corrects.
            let mut t = floor_fast(g * inv_n);
            let mut l = g - t * n;
            if l >= n {
                t += 1.0;
                l -= n;
            } else if l < 0.0 {
                t -= 1.0;
                l += n;
            }
            (t as i32, l as usize)
        };
        let ((ix, col), (iy, row)) = (split(x_m), split(y_m));
        (TileKey { ix, iy }, row * self.tile_cells as usize + col)
    }

    /// Site position of the lower-left corner of `tile`, metres.
    pub fn tile_origin_m(&self, tile: TileKey) -> (f64, f64) {
        let s = self.tile_size_m();
        (f64::from(tile.ix) * s, f64::from(tile.iy) * s)
    }

    /// Site position of the centre of cell `cell` in `tile`, metres.
    pub fn cell_center_m(&self, tile: TileKey, cell: usize) -> (f64, f64) {
        let n = self.tile_cells as usize;
        let (ox, oy) = self.tile_origin_m(tile);
        let (row, col) = (cell / n, cell % n);
        (
            ox + (col as f64 + 0.5) * self.cell_size_m,
            oy + (row as f64 + 0.5) * self.cell_size_m,
        )
    }
}

/// `v.floor()` by truncation and a fix-up, exact for every `f64` up to the sign of zero (values of magnitude ≥ 2⁵² are integers
/// already and returned as they are; NaN stays NaN).
#[inline]
pub fn floor_fast(v: f64) -> f64 {
    const INTEGRAL: f64 = 4_503_599_627_370_496.0; // 2⁵²
    if v.is_nan() || v.abs() >= INTEGRAL {
        return v;
    }
    let t = v as i64 as f64;
    if t > v {
        t - 1.0
    } else {
        t
    }
}

/// Index of a tile in the site plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TileKey {
    /// Tile column (x), may be negative.
    pub ix: i32,
    /// Tile row (y), may be negative.
    pub iy: i32,
}

/// The layers of one tile as per-layer arrays: the wire's form of an [`crate::elevation::ElevationMap`]
/// tile (see [`crate::elevation::ElevationMap::export_tile`]). A cell with `count == 0` has never been
/// observed and holds NaN heights.
#[derive(Debug, Clone, PartialEq)]
pub struct Tile {
    /// Fused height, metres (NaN where unobserved).
    pub height_m: Vec<f32>,
    /// Variance of the fused height as of its last update, m² (NaN where unobserved).
    pub variance_m2: Vec<f32>,
    /// Lowest observed height, metres.
    pub min_m: Vec<f32>,
    /// Highest observed height, metres.
    pub max_m: Vec<f32>,
    /// Number of points in the fused height.
    pub count: Vec<u32>,
    /// Capture time of the newest fused point, ns since the Unix epoch (0 where unobserved).
    pub last_update_ns: Vec<i64>,
    /// Mean intensity of the fused points (NaN without intensity).
    pub intensity: Vec<f32>,
    /// Source of the newest fused point, an index into `source_names`.
    pub last_source: Vec<u16>,
    /// Names of the sources `last_source` refers to.
    pub source_names: Vec<String>,
}

impl Tile {
    /// An unobserved tile of `cells` cells.
    pub fn empty(cells: usize) -> Self {
        Self {
            height_m: vec![f32::NAN; cells],
            variance_m2: vec![f32::NAN; cells],
            min_m: vec![f32::NAN; cells],
            max_m: vec![f32::NAN; cells],
            count: vec![0; cells],
            last_update_ns: vec![0; cells],
            intensity: vec![f32::NAN; cells],
            last_source: vec![0; cells],
            source_names: Vec::new(),
        }
    }

    /// Number of cells observed at least once.
    pub fn observed_cells(&self) -> usize {
        self.count.iter().filter(|&&c| c > 0).count()
    }
}

/// The indexes of the set bits of a bitset (bit `i` is `bits[i / 64] >> (i % 64) & 1`), ascending: how the
/// map's changed cells are listed.
pub fn bit_indexes(bits: &[u64]) -> Vec<u32> {
    let mut out = Vec::new();
    for (w, &word) in bits.iter().enumerate() {
        let mut rest = word;
        while rest != 0 {
            out.push(w as u32 * 64 + rest.trailing_zeros());
            rest &= rest - 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_agrees_with_integer_arithmetic() {
        for spec in [
            GridSpec {
                cell_size_m: 0.05,
                tile_cells: 64,
            },
            GridSpec {
                cell_size_m: 0.1,
                tile_cells: 100,
            },
            GridSpec {
                cell_size_m: 0.25,
                tile_cells: 1,
            },
        ] {
            let n = i64::from(spec.tile_cells);
            for i in -5000..5000 {
                let x = f64::from(i) * 0.0137 - 0.5;
                let y = f64::from(i) * -0.731 + 3.0;
                let (key, cell) = spec.locate(x, y);
                let (gx, gy) = (
                    (x / spec.cell_size_m).floor() as i64,
                    (y / spec.cell_size_m).floor() as i64,
                );
                let expected = TileKey {
                    ix: gx.div_euclid(n) as i32,
                    iy: gy.div_euclid(n) as i32,
                };
                assert_eq!(key, expected, "({x}, {y})");
                assert_eq!(cell as i64, gy.rem_euclid(n) * n + gx.rem_euclid(n));
            }
        }
    }

    #[test]
    fn floor_fast_equals_floor() {
        let specials = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            -1e-300,
            4.5e15,
            -4.5e15,
            1e300,
            f64::INFINITY,
        ];
        let mut v = -1e6;
        let steps = std::iter::from_fn(|| {
            v += 0.123_456_789;
            (v < 1e6).then_some(v)
        });
        for v in specials.into_iter().chain(steps.step_by(997)) {
            assert_eq!(floor_fast(v), v.floor(), "{v}");
        }
        assert!(floor_fast(f64::NAN).is_nan());
    }

    #[test]
    fn locate_handles_negative_coordinates() {
        let spec = GridSpec {
            cell_size_m: 0.5,
            tile_cells: 4,
        };
        let (key, cell) = spec.locate(-0.1, -0.1);
        assert_eq!(key, TileKey { ix: -1, iy: -1 });
        assert_eq!(
            cell, 15,
            "top-right cell of the tile below-left of the origin"
        );
        let (cx, cy) = spec.cell_center_m(key, cell);
        assert_eq!((cx, cy), (-0.25, -0.25));
    }
}
