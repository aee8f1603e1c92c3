//! A sparse, tiled 2.5D grid in the site frame.
//!
//! The site plane is cut into square tiles of `tile_cells × tile_cells` cells; a tile is allocated the first
//! time a point lands in it, so memory grows with what was observed, not with the site's extent.
//! Per-cell layers are stored as parallel arrays (row-major, `row = y`, `col = x`).
//!
//! This module holds the layout and the plain-mean height rule; the Bayesian rule (seed 000 eqs 4–5)
//! plugs in as another `fuse_*` function over the same layers.

use std::collections::{BTreeSet, HashMap};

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
    /// Float arithmetic with an exact fix-up instead of integer `div_euclid` (four integer divisions per
    /// point dominated fusion).
    pub fn locate(&self, x_m: f64, y_m: f64) -> (TileKey, usize) {
        let n = f64::from(self.tile_cells);
        let split = |v: f64| {
            let g = (v / self.cell_size_m).floor();
            let mut t = (g / n).floor();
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

/// Index of a tile in the site plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TileKey {
    /// Tile column (x), may be negative.
    pub ix: i32,
    /// Tile row (y), may be negative.
    pub iy: i32,
}

/// The layers of one tile. A cell with `count == 0` has never been observed and holds NaN heights.
#[derive(Debug, Clone, PartialEq)]
pub struct Tile {
    /// Fused height, metres (NaN where unobserved).
    pub height_m: Vec<f32>,
    /// Lowest observed height, metres.
    pub min_m: Vec<f32>,
    /// Highest observed height, metres.
    pub max_m: Vec<f32>,
    /// Number of points fused.
    pub count: Vec<u32>,
    /// Capture time of the newest fused point, ns since the Unix epoch (0 where unobserved).
    pub last_update_ns: Vec<i64>,
}

impl Tile {
    /// An unobserved tile of `cells` cells.
    pub fn empty(cells: usize) -> Self {
        Self {
            height_m: vec![f32::NAN; cells],
            min_m: vec![f32::NAN; cells],
            max_m: vec![f32::NAN; cells],
            count: vec![0; cells],
            last_update_ns: vec![0; cells],
        }
    }

    /// Number of cells observed at least once.
    pub fn observed_cells(&self) -> usize {
        self.count.iter().filter(|&&c| c > 0).count()
    }
}

/// Fuses one height into a cell as a running mean: `h_n = h_{n-1} + (z − h_{n-1}) / n`.
///
/// The plain-mean rule of the foundation; O(1) per point.
pub fn fuse_mean(tile: &mut Tile, cell: usize, z_m: f32, stamp_ns: i64) {
    let n = tile.count[cell] + 1;
    tile.count[cell] = n;
    if n == 1 {
        tile.height_m[cell] = z_m;
        tile.min_m[cell] = z_m;
        tile.max_m[cell] = z_m;
    } else {
        tile.height_m[cell] += (z_m - tile.height_m[cell]) / n as f32;
        tile.min_m[cell] = tile.min_m[cell].min(z_m);
        tile.max_m[cell] = tile.max_m[cell].max(z_m);
    }
    tile.last_update_ns[cell] = tile.last_update_ns[cell].max(stamp_ns);
}

/// A sparse tiled elevation map in the site frame.
#[derive(Debug, Clone, Default)]
pub struct ElevationMap {
    spec: GridSpec,
    tiles: HashMap<TileKey, Tile>,
    dirty: BTreeSet<TileKey>,
}

impl ElevationMap {
    /// An empty map with the given geometry.
    pub fn new(spec: GridSpec) -> Self {
        Self {
            spec,
            tiles: HashMap::new(),
            dirty: BTreeSet::new(),
        }
    }

    /// The grid geometry.
    pub fn spec(&self) -> GridSpec {
        self.spec
    }

    /// Fuses site-frame points captured at `stamp_ns`; non-finite points are skipped.
    /// Returns how many points were fused.
    ///
    /// O(1) per point; consecutive points in the same tile (the usual case for a scan) reuse its lookup.
    pub fn insert_points(&mut self, site_xyz: &[[f32; 3]], stamp_ns: i64) -> usize {
        let cells = (self.spec.tile_cells * self.spec.tile_cells) as usize;
        let spec = self.spec;
        let locate = |p: &[f32; 3]| {
            p.iter()
                .all(|c| c.is_finite())
                .then(|| spec.locate(f64::from(p[0]), f64::from(p[1])))
        };
        let mut fused = 0;
        let mut i = 0;
        while i < site_xyz.len() {
            let Some((key, _)) = locate(&site_xyz[i]) else {
                i += 1;
                continue;
            };
            self.dirty.insert(key);
            let tile = self.tiles.entry(key).or_insert_with(|| Tile::empty(cells));
            // The run of points that stay in this tile.
            while let Some(p) = site_xyz.get(i) {
                match locate(p) {
                    Some((k, cell)) if k == key => {
                        fuse_mean(tile, cell, p[2], stamp_ns);
                        fused += 1;
                    }
                    Some(_) => break,
                    None => {}
                }
                i += 1;
            }
        }
        fused
    }

    /// The tile at `key`, if it was ever observed.
    pub fn tile(&self, key: TileKey) -> Option<&Tile> {
        self.tiles.get(&key)
    }

    /// Every allocated tile, in no particular order.
    pub fn tiles(&self) -> impl Iterator<Item = (TileKey, &Tile)> {
        self.tiles.iter().map(|(k, t)| (*k, t))
    }

    /// Number of allocated tiles.
    pub fn tile_count(&self) -> usize {
        self.tiles.len()
    }

    /// Number of cells observed at least once, over all tiles.
    pub fn observed_cells(&self) -> usize {
        self.tiles.values().map(Tile::observed_cells).sum()
    }

    /// Returns the tiles changed since the last call, in key order, and clears the set.
    pub fn take_dirty(&mut self) -> Vec<TileKey> {
        std::mem::take(&mut self.dirty).into_iter().collect()
    }

    /// Height at a site position, if that cell was observed.
    pub fn height_at(&self, x_m: f64, y_m: f64) -> Option<f32> {
        let (key, cell) = self.spec.locate(x_m, y_m);
        let tile = self.tiles.get(&key)?;
        (tile.count[cell] > 0).then(|| tile.height_m[cell])
    }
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

    #[test]
    fn mean_rule_matches_arithmetic_mean() {
        let mut map = ElevationMap::new(GridSpec::default());
        let pts = [[0.01, 0.01, 1.0], [0.02, 0.02, 2.0], [0.03, 0.01, 6.0]];
        assert_eq!(map.insert_points(&pts, 10), 3);
        assert_eq!(map.height_at(0.02, 0.02), Some(3.0));
        let (key, cell) = map.spec().locate(0.02, 0.02);
        let tile = map.tile(key).expect("tile allocated");
        assert_eq!(
            (tile.min_m[cell], tile.max_m[cell], tile.count[cell]),
            (1.0, 6.0, 3)
        );
        assert_eq!(map.observed_cells(), 1);
    }

    #[test]
    fn batch_insert_equals_point_by_point_insert_across_tiles() {
        let spec = GridSpec {
            cell_size_m: 0.5,
            tile_cells: 2,
        };
        // Points hopping between tiles, with invalid ones in the runs.
        let pts: Vec<[f32; 3]> = (0..200)
            .map(|i| {
                let f = i as f32;
                if i % 17 == 0 {
                    [f32::NAN, 0.0, 0.0]
                } else {
                    [(f * 0.37).sin() * 3.0, (f * 0.11).cos() * 3.0, f * 0.01]
                }
            })
            .collect();
        let mut batch = ElevationMap::new(spec);
        let mut single = ElevationMap::new(spec);
        assert_eq!(batch.insert_points(&pts, 5), 188);
        for p in &pts {
            single.insert_points(std::slice::from_ref(p), 5);
        }
        assert_eq!(batch.tile_count(), single.tile_count());
        // Compared as bits: unobserved cells are NaN.
        let bits = |t: &Tile| {
            (
                t.count.clone(),
                t.height_m.iter().map(|h| h.to_bits()).collect::<Vec<_>>(),
            )
        };
        for (key, tile) in single.tiles() {
            assert_eq!(batch.tile(key).map(bits), Some(bits(tile)));
        }
        assert_eq!(batch.take_dirty(), single.take_dirty());
    }

    #[test]
    fn tiles_are_allocated_only_where_observed_and_reported_dirty_once() {
        let mut map = ElevationMap::new(GridSpec::default());
        map.insert_points(&[[100.0, -50.0, 0.0], [f32::NAN, 0.0, 0.0]], 1);
        assert_eq!(map.tile_count(), 1);
        assert_eq!(map.take_dirty().len(), 1);
        assert!(map.take_dirty().is_empty());
        assert_eq!(map.height_at(0.0, 0.0), None);
    }
}
