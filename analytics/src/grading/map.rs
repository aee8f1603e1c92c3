//! Analytics' copy of the hub's elevation map, kept from the tiles it publishes: what the grading rule
//! reads (height and last observation per cell) and what the as-built surface is resampled from.

use sitetwin_core::grading::MapCell;
use sitetwin_core::grid::{GridSpec, TileKey};
use sitetwin_proto::msg::{LayerData, MapTile};
use std::collections::HashMap;

#[derive(Debug, Clone)]
struct MirrorTile {
    revision: u64,
    height_m: Vec<f32>,
    variance_m2: Vec<f32>,
    count: Vec<u32>,
    last_update_ns: Vec<i64>,
}

/// The newest revision of every tile.
#[derive(Debug, Clone, Default)]
pub struct MapMirror {
    spec: Option<GridSpec>,
    tiles: HashMap<TileKey, MirrorTile>,
}

impl MapMirror {
    /// Takes `tile` if it is newer than the copy held and has the grid of the tiles before it; returns
    /// whether it was taken.
    pub fn apply(&mut self, tile: &MapTile) -> bool {
        if self.spec.is_some_and(|s| s != tile.spec)
            || self
                .tiles
                .get(&tile.key)
                .is_some_and(|t| t.revision >= tile.revision)
        {
            return false;
        }
        let n = (tile.spec.tile_cells as usize).pow(2);
        let f32s = |name: &str| match tile.layer(name) {
            Some(LayerData::F32(v)) if v.len() == n => Some(v.clone()),
            _ => None,
        };
        let (Some(height_m), Some(LayerData::U32(count)), Some(LayerData::I64(last))) = (
            f32s("height_m"),
            tile.layer("count"),
            tile.layer("last_update_ns"),
        ) else {
            return false;
        };
        if count.len() != n || last.len() != n {
            return false;
        }
        self.spec = Some(tile.spec);
        self.tiles.insert(
            tile.key,
            MirrorTile {
                revision: tile.revision,
                variance_m2: f32s("variance_m2").unwrap_or_else(|| vec![f32::NAN; n]),
                height_m,
                count: count.clone(),
                last_update_ns: last.clone(),
            },
        );
        true
    }

    /// The map's cell size, m (`None` before the first tile).
    pub fn cell_m(&self) -> Option<f64> {
        self.spec.map(|s| s.cell_size_m)
    }

    /// Cell `(i, j)` by global index (cell `(i, j)` spans `[i·cell, (i+1)·cell) × [j·cell, (j+1)·cell)`).
    pub fn cell(&self, i: i64, j: i64) -> Option<MapCell> {
        let spec = self.spec?;
        let n = i64::from(spec.tile_cells);
        let key = TileKey {
            ix: i32::try_from(i.div_euclid(n)).ok()?,
            iy: i32::try_from(j.div_euclid(n)).ok()?,
        };
        let tile = self.tiles.get(&key)?;
        let k = (j.rem_euclid(n) * n + i.rem_euclid(n)) as usize;
        (tile.count[k] > 0).then(|| MapCell {
            z_m: f64::from(tile.height_m[k]),
            last_observed_ns: tile.last_update_ns[k],
        })
    }

    /// The observed map resampled to cells of `resolution_m` (a whole multiple of the map's cell, at
    /// least 1): per cell, the mean height, the root of the mean variance, the points and the newest
    /// observation of the map cells in it, as `(x_m, y_m, z_m, sigma_m, points, last_ns)` sorted by y, x.
    pub fn resampled(&self, resolution_m: f64) -> Vec<(f64, f64, f64, f64, u64, i64)> {
        let Some(spec) = self.spec else {
            return Vec::new();
        };
        let factor = (resolution_m / spec.cell_size_m).round().max(1.0) as i64;
        let n = i64::from(spec.tile_cells);
        #[derive(Default)]
        struct Acc {
            z: f64,
            var: f64,
            cells: u32,
            points: u64,
            last: i64,
        }
        let mut acc: HashMap<(i64, i64), Acc> = HashMap::new();
        for (key, tile) in &self.tiles {
            for (k, &count) in tile.count.iter().enumerate() {
                let z = f64::from(tile.height_m[k]);
                if count == 0 || !z.is_finite() {
                    continue;
                }
                let i = i64::from(key.ix) * n + k as i64 % n;
                let j = i64::from(key.iy) * n + k as i64 / n;
                let a = acc
                    .entry((i.div_euclid(factor), j.div_euclid(factor)))
                    .or_insert(Acc {
                        last: i64::MIN,
                        ..Acc::default()
                    });
                a.z += z;
                a.var += f64::from(tile.variance_m2[k]).max(0.0);
                a.cells += 1;
                a.points += u64::from(count);
                a.last = a.last.max(tile.last_update_ns[k]);
            }
        }
        let cell = spec.cell_size_m * factor as f64;
        let mut out: Vec<_> = acc
            .into_iter()
            .map(|((i, j), a)| {
                let c = f64::from(a.cells);
                (
                    (i as f64 + 0.5) * cell,
                    (j as f64 + 0.5) * cell,
                    a.z / c,
                    (a.var / c).sqrt(),
                    a.points,
                    a.last,
                )
            })
            .collect();
        out.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.total_cmp(&b.0)));
        out
    }
}
