//! Region queries: the map cropped to a rectangle of the site and resampled to a coarser grid (issue #5:
//! the rectangle around the working area of \[Molaei\] §2.1.1, asked for by analyses and operators).
//!
//! A cell of the output grid belongs to the crop when its centre lies in the rectangle, min inclusive and
//! max exclusive, so a rectangle on cell edges gives exactly the cells covering it and adjacent rectangles
//! never share a cell. The output grid has cells of `resolution_m`, a whole multiple `k` of the map's cell,
//! aligned with the map's grid (output cell `i` covers map cells `k·i .. k·i + k − 1` on each axis), and the
//! map's tile edge in cells. Only tiles with an observed cell in the crop are returned.
//!
//! Aggregation over the `k × k` map cells of an output cell (unobserved ones ignored):
//! - height: the inverse-variance weighted mean `Σ(hᵢ/σᵢ²) / Σ(1/σᵢ²)` — \[Molaei\] eqs 4–5 applied to the
//!   cells as independent estimates of one surface; variance `1 / Σ(1/σᵢ²)`. It does not add the spread of
//!   heights inside the output cell: `min_m` and `max_m` carry that;
//! - min, max: of the cells' min and max; count: the sum; last update: the newest, with its source;
//! - intensity: the point-count weighted mean of the cells that have one.
//!
//! With `k = 1` every cell is copied unchanged.

use super::{Cell, ElevationMap};
use crate::grid::{GridSpec, Tile, TileKey};
use std::collections::BTreeMap;

/// An axis-aligned rectangle of the site plane, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SiteRect {
    /// Lowest x, m (inclusive).
    pub min_x_m: f64,
    /// Lowest y, m (inclusive).
    pub min_y_m: f64,
    /// Highest x, m (exclusive).
    pub max_x_m: f64,
    /// Highest y, m (exclusive).
    pub max_y_m: f64,
}

impl SiteRect {
    /// Whether site position `(x_m, y_m)` lies in the rectangle (min inclusive, max exclusive).
    pub fn contains(&self, x_m: f64, y_m: f64) -> bool {
        (self.min_x_m..self.max_x_m).contains(&x_m) && (self.min_y_m..self.max_y_m).contains(&y_m)
    }

    /// Finite corners with min below max on both axes.
    pub fn is_valid(&self) -> bool {
        let c = [self.min_x_m, self.min_y_m, self.max_x_m, self.max_y_m];
        c.iter().all(|v| v.is_finite())
            && self.min_x_m < self.max_x_m
            && self.min_y_m < self.max_y_m
    }
}

/// Most output cells a crop may span (4096², a 205 m square at 5 cm), bounding the size of a reply.
pub const MAX_CROP_CELLS: f64 = 16_777_216.0;

/// Largest resampling factor (output cell / map cell).
pub const MAX_RESAMPLE_FACTOR: u32 = 65_536;

/// Why a crop was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CropError {
    /// The rectangle is empty, inverted or not finite.
    #[error(
        "crop rectangle x [{}, {}) × y [{}, {}) m is empty, inverted or not finite",
        .0.min_x_m, .0.max_x_m, .0.min_y_m, .0.max_y_m
    )]
    BadRect(SiteRect),
    /// The resolution is not a whole multiple of the map's cell size.
    #[error("resolution {resolution_m} m is not a whole multiple (1 to {MAX_RESAMPLE_FACTOR}) of the map's {cell_size_m} m cells")]
    BadResolution {
        /// Requested output cell size, m.
        resolution_m: f64,
        /// The map's cell size, m.
        cell_size_m: f64,
    },
    /// The rectangle spans too many output cells.
    #[error("crop spans {cells} cells of {resolution_m} m, more than {MAX_CROP_CELLS}; ask for a smaller rectangle or a coarser resolution")]
    TooLarge {
        /// Output cells the rectangle spans.
        cells: f64,
        /// Output cell size, m.
        resolution_m: f64,
    },
}

/// The map cropped to a rectangle: tiles of `spec` in key order, each with an observed cell in the crop;
/// cells outside the crop or never observed hold [`Tile::empty`]'s values.
#[derive(Debug, Clone, PartialEq)]
pub struct Crop {
    /// Output grid: cells of the requested resolution, the map's tile edge in cells.
    pub spec: GridSpec,
    /// Output tiles with an observed cell, ascending by key.
    pub tiles: Vec<(TileKey, Tile)>,
}

/// The factor `k = resolution_m / cell_size_m`, which must be a whole number (within 1e-6) in
/// `1..=MAX_RESAMPLE_FACTOR`.
pub fn resample_factor(cell_size_m: f64, resolution_m: f64) -> Result<u32, CropError> {
    let bad = CropError::BadResolution {
        resolution_m,
        cell_size_m,
    };
    let ratio = resolution_m / cell_size_m;
    let k = ratio.round();
    let whole = ratio.is_finite() && (ratio - k).abs() <= 1e-6 * k.max(1.0);
    if !(whole && (1.0..=f64::from(MAX_RESAMPLE_FACTOR)).contains(&k)) {
        return Err(bad);
    }
    Ok(k as u32)
}

/// Crops `map` to `rect` at `resolution_m` (a whole multiple of its cell size), aggregating as the module
/// doc says. Cost: O(observed cells of the tiles touching the rectangle).
pub fn crop_map(map: &ElevationMap, rect: &SiteRect, resolution_m: f64) -> Result<Crop, CropError> {
    if !rect.is_valid() {
        return Err(CropError::BadRect(*rect));
    }
    let fine = map.spec();
    let k = resample_factor(fine.cell_size_m, resolution_m)?;
    let spec = GridSpec {
        cell_size_m: fine.cell_size_m * f64::from(k),
        tile_cells: fine.tile_cells,
    };
    let span = |lo: f64, hi: f64| ((hi - lo) / spec.cell_size_m).ceil();
    let cells = span(rect.min_x_m, rect.max_x_m) * span(rect.min_y_m, rect.max_y_m);
    if cells > MAX_CROP_CELLS {
        return Err(CropError::TooLarge {
            cells,
            resolution_m: spec.cell_size_m,
        });
    }
    let out_cells = (spec.tile_cells * spec.tile_cells) as usize;
    let mut out: BTreeMap<TileKey, Vec<Aggregate>> = BTreeMap::new();
    // A map cell belongs to an output cell up to one output cell beyond the tile's edge.
    let margin_m = spec.cell_size_m;
    for (key, tile) in map.tiles() {
        let (ox, oy) = fine.tile_origin_m(key);
        let s = fine.tile_size_m();
        let touches = ox - margin_m < rect.max_x_m
            && ox + s + margin_m > rect.min_x_m
            && oy - margin_m < rect.max_y_m
            && oy + s + margin_m > rect.min_y_m;
        if !touches {
            continue;
        }
        for (i, cell) in tile.iter().enumerate().filter(|(_, c)| c.is_observed()) {
            let (x, y) = fine.cell_center_m(key, i);
            let (out_key, j) = spec.locate(x, y);
            let (cx, cy) = spec.cell_center_m(out_key, j);
            if !rect.contains(cx, cy) {
                continue;
            }
            let aggregates = out
                .entry(out_key)
                .or_insert_with(|| vec![Aggregate::default(); out_cells]);
            if let Some(a) = aggregates.get_mut(j) {
                a.add(cell);
            }
        }
    }
    let tiles = out
        .into_iter()
        .map(|(key, aggregates)| (key, finish_tile(&aggregates, map.source_names())))
        .collect();
    Ok(Crop { spec, tiles })
}

/// The output tile of one tile's aggregates.
fn finish_tile(aggregates: &[Aggregate], source_names: &[String]) -> Tile {
    let mut tile = Tile::empty(aggregates.len());
    for (i, a) in aggregates.iter().enumerate() {
        let Some(first) = a.first else {
            continue;
        };
        let (height_m, variance_m2, intensity) = if a.cells == 1 {
            (first.height_m, first.variance_m2, first.intensity)
        } else {
            let intensity = if a.intensity_points > 0.0 {
                (a.intensity_sum / a.intensity_points) as f32
            } else {
                f32::NAN
            };
            (
                (a.weighted_height / a.weight) as f32,
                (1.0 / a.weight) as f32,
                intensity,
            )
        };
        tile.height_m[i] = height_m;
        tile.variance_m2[i] = variance_m2;
        tile.min_m[i] = a.min_m;
        tile.max_m[i] = a.max_m;
        tile.count[i] = a.count;
        tile.last_update_ns[i] = a.last_update_ns;
        tile.intensity[i] = intensity;
        tile.last_source[i] = a.last_source;
    }
    tile.source_names = source_names.to_vec();
    tile
}

/// The running sums of one output cell.
#[derive(Debug, Clone, Copy, Default)]
struct Aggregate {
    /// The first map cell added (copied unchanged when it is the only one).
    first: Option<Cell>,
    cells: u32,
    weight: f64,
    weighted_height: f64,
    min_m: f32,
    max_m: f32,
    count: u32,
    last_update_ns: i64,
    last_source: u16,
    intensity_sum: f64,
    intensity_points: f64,
}

impl Aggregate {
    fn add(&mut self, c: &Cell) {
        // An observed cell always has a positive variance; a zero one counts as the smallest positive.
        let variance = f64::from(c.variance_m2);
        let variance = if variance > 0.0 {
            variance
        } else {
            f64::from(f32::MIN_POSITIVE)
        };
        if self.first.is_none() {
            self.first = Some(*c);
            (self.min_m, self.max_m) = (c.min_m, c.max_m);
            (self.last_update_ns, self.last_source) = (c.last_update_ns, c.last_source);
        }
        self.cells += 1;
        self.weight += 1.0 / variance;
        self.weighted_height += f64::from(c.height_m) / variance;
        self.min_m = self.min_m.min(c.min_m);
        self.max_m = self.max_m.max(c.max_m);
        self.count = self.count.saturating_add(c.count);
        if c.last_update_ns > self.last_update_ns {
            (self.last_update_ns, self.last_source) = (c.last_update_ns, c.last_source);
        }
        if c.intensity.is_finite() {
            self.intensity_sum += f64::from(c.intensity) * f64::from(c.count);
            self.intensity_points += f64::from(c.count);
        }
    }
}

#[cfg(test)]
#[path = "crop_tests.rs"]
mod tests;
