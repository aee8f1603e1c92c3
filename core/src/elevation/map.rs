//! The sparse tiled map of [`Cell`]s: tile allocation, the source table, and fusing a frame point by point.

use super::cell::{update_cell, Cell, CellParams, Observation, Outcome, OUTCOMES};
use super::noise::{measurement_variance, NoiseParams};
use super::rules::within_variance_bound;
use super::{ElevationError, FusionConfig};
use crate::grid::{GridSpec, Tile, TileKey};
use std::collections::HashMap;

mod changes;
pub use changes::TileChanges;

/// Points farther than this from the site origin in x or y are skipped (far beyond any site, and beyond
/// where [`GridSpec::locate`] is exact), m.
pub const MAX_HORIZONTAL_M: f32 = 1.0e7;

/// A multiply-rotate hasher for tile keys (two `i32`s): SipHash's flood resistance is not needed for keys
/// derived from registered sources' points, and its cost showed in fusion profiles.
#[derive(Debug, Clone, Copy, Default)]
struct TileKeyHasher(u64);

impl std::hash::Hasher for TileKeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u32(u32::from(b));
        }
    }

    fn write_u32(&mut self, v: u32) {
        self.0 = (self.0.rotate_left(5) ^ u64::from(v)).wrapping_mul(0x517c_c1b7_2722_0a95);
    }

    fn write_i32(&mut self, v: i32) {
        self.write_u32(v as u32);
    }
}

type TileIndex = HashMap<TileKey, u32, std::hash::BuildHasherDefault<TileKeyHasher>>;

/// Index of a source in the map's source table (see [`ElevationMap::source_id`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SourceId(pub u16);

/// One registered frame to fuse: site-frame points with what the rules need about them.
#[derive(Debug, Clone, Copy)]
pub struct ScanFrame<'a> {
    /// Points in the site frame, m. Non-finite points are skipped.
    pub site_xyz: &'a [[f32; 3]],
    /// Per-point intensity, if the source has it.
    pub intensity: Option<&'a [f32]>,
    /// Per-point keep mask; `false` (for example a point the edge's self-filter flagged) is never fused.
    pub keep: Option<&'a [bool]>,
    /// The sensor's origin in the site frame (the translation of `site_from_sensor`), for range and
    /// incidence, m.
    pub sensor_origin_m: [f64; 3],
    /// Capture time of the frame, ns since the Unix epoch (not its arrival time).
    pub stamp_ns: i64,
    /// Who measured it.
    pub source: SourceId,
}

impl<'a> ScanFrame<'a> {
    /// A frame of positions only, every point kept.
    pub fn new(
        site_xyz: &'a [[f32; 3]],
        sensor_origin_m: [f64; 3],
        stamp_ns: i64,
        source: SourceId,
    ) -> Self {
        Self {
            site_xyz,
            intensity: None,
            keep: None,
            sensor_origin_m,
            stamp_ns,
            source,
        }
    }
}

/// Cells of a tile are stored in 8 × 8-cell blocks of 4 KiB (one memory page each) when the tile edge is a
/// multiple of 8, so the points of a scan, which move in 2D, touch few pages; the wire and every accessor use
/// row-major order.
const BLOCK_EDGE: usize = 8;

/// Where the cell at row-major index `i` of a tile of `n × n` cells is stored.
#[inline]
fn storage_index(n: usize, i: usize) -> usize {
    if !n.is_multiple_of(BLOCK_EDGE) {
        return i;
    }
    // A shift and a mask for 2^k-cell tiles (the default 64): an integer division per point cost 5 %.
    let (row, col) = if n.is_power_of_two() {
        (i >> n.trailing_zeros(), i & (n - 1))
    } else {
        (i / n, i % n)
    };
    let block = (row / BLOCK_EDGE) * (n / BLOCK_EDGE) + col / BLOCK_EDGE;
    block * BLOCK_EDGE * BLOCK_EDGE + (row % BLOCK_EDGE) * BLOCK_EDGE + col % BLOCK_EDGE
}

/// The cells of one tile, read in row-major order (`row = y`, `col = x`, as [`GridSpec::cell_center_m`]).
#[derive(Debug, Clone, Copy)]
pub struct TileCells<'a> {
    cells: &'a [Cell],
    edge: usize,
}

impl<'a> TileCells<'a> {
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// True for a tile of no cells (never: tiles have at least one).
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// The cell at row-major index `i`.
    pub fn get(&self, i: usize) -> Option<&'a Cell> {
        (i < self.cells.len())
            .then(|| self.cells.get(storage_index(self.edge, i)))
            .flatten()
    }

    /// Every cell in row-major order.
    pub fn iter(&self) -> impl Iterator<Item = &'a Cell> + 'a {
        let (cells, edge) = (self.cells, self.edge);
        (0..cells.len()).filter_map(move |i| cells.get(storage_index(edge, i)))
    }
}

/// What fusing one frame did, point by point.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FuseStats {
    /// Points given to the rules (finite, kept, on the site).
    pub points: u64,
    /// Points not considered: non-finite, masked out, or off the site.
    pub skipped: u64,
    /// Fused in capture order.
    pub fused: u64,
    /// Fused late, with an age-inflated variance.
    pub stale_fused: u64,
    /// Rejected by the variance bound.
    pub rejected_variance: u64,
    /// Outside the gate (candidate terrain change).
    pub gated: u64,
    /// Late and outside the gate: dropped.
    pub stale_gated: u64,
    /// Cells reset by a terrain change.
    pub changed: u64,
}

impl FuseStats {
    fn from_outcomes(counts: &[u64; OUTCOMES], skipped: u64) -> Self {
        Self {
            points: counts.iter().sum(),
            skipped,
            fused: counts[Outcome::Fused as usize],
            stale_fused: counts[Outcome::FusedStale as usize],
            rejected_variance: counts[Outcome::RejectedVariance as usize],
            gated: counts[Outcome::Gated as usize],
            stale_gated: counts[Outcome::StaleGated as usize],
            changed: counts[Outcome::Changed as usize],
        }
    }

    /// Adds another frame's counts.
    pub fn add(&mut self, o: &FuseStats) {
        self.points += o.points;
        self.skipped += o.skipped;
        self.fused += o.fused;
        self.stale_fused += o.stale_fused;
        self.rejected_variance += o.rejected_variance;
        self.gated += o.gated;
        self.stale_gated += o.stale_gated;
        self.changed += o.changed;
    }
}

#[derive(Debug, Clone)]
struct CellTile {
    key: TileKey,
    cells: Box<[Cell]>,
    dirty: bool,
    /// Cells a point reached since the last [`ElevationMap::take_changed`], by row-major index, one bit
    /// each.
    changed: Box<[u64]>,
    /// A cell was reset by a terrain change since the last [`ElevationMap::take_changed`].
    terrain_changed: bool,
    /// Marked by [`ElevationMap::mark_all_dirty`]: reported with no cells (all of them).
    resend: bool,
}

fn changed_bits(cells: usize) -> Box<[u64]> {
    vec![0u64; cells.div_ceil(64)].into_boxed_slice()
}

/// Points located ahead of their update (see [`ElevationMap::insert_frame`]).
const BLOCK: usize = 128;

/// A point of the current block that passed the variance bound, located in its tile.
#[derive(Debug, Clone, Copy, Default)]
struct Located {
    point: u32,
    tile: u32,
    cell: u32,
    row_major: u32,
    variance_m2: f32,
}

/// The site's Bayesian elevation map: sparse tiles of [`Cell`]s in the site frame.
#[derive(Debug, Clone)]
pub struct ElevationMap {
    spec: GridSpec,
    config: FusionConfig,
    params: CellParams,
    noise: NoiseParams,
    /// Tiles in allocation order; `index` finds them by key.
    tiles: Vec<CellTile>,
    index: TileIndex,
    dirty: Vec<TileKey>,
    sources: Vec<String>,
}

impl Default for ElevationMap {
    fn default() -> Self {
        Self::new(GridSpec::default(), &FusionConfig::default())
    }
}

impl ElevationMap {
    /// An empty map. `config` should have passed [`FusionConfig::validate`].
    pub fn new(spec: GridSpec, config: &FusionConfig) -> Self {
        Self {
            spec,
            config: *config,
            params: config.cell_params(),
            noise: NoiseParams::from(&config.noise),
            tiles: Vec::new(),
            index: TileIndex::default(),
            dirty: Vec::new(),
            sources: Vec::new(),
        }
    }

    /// The grid geometry.
    pub fn spec(&self) -> GridSpec {
        self.spec
    }

    /// The fusion settings.
    pub fn config(&self) -> &FusionConfig {
        &self.config
    }

    /// The id of source `name`, added to the table on first use.
    pub fn source_id(&mut self, name: &str) -> Result<SourceId, ElevationError> {
        if let Some(i) = self.sources.iter().position(|s| s == name) {
            return Ok(SourceId(i as u16));
        }
        let id = u16::try_from(self.sources.len()).map_err(|_| ElevationError::TooManySources {
            name: name.to_string(),
            max: usize::from(u16::MAX) + 1,
        })?;
        self.sources.push(name.to_string());
        Ok(SourceId(id))
    }

    /// Source names, indexed by [`SourceId`] (and by [`Cell::last_source`]).
    pub fn source_names(&self) -> &[String] {
        &self.sources
    }

    /// Fuses one frame by its capture time. O(1) per point (see the module doc); points in a run within
    /// one tile share its lookup. Points are handled in blocks of 128: located, their cells loaded in a
    /// tight loop (so the cache misses of a block overlap; 64 and 256 were slower), then updated in order,
    /// which gives the same result as one at a time.
    pub fn insert_frame(&mut self, frame: &ScanFrame) -> Result<FuseStats, ElevationError> {
        let n = frame.site_xyz.len();
        for (field, len) in [
            ("intensity", frame.intensity.map(<[f32]>::len)),
            ("keep", frame.keep.map(<[bool]>::len)),
        ] {
            if let Some(len) = len.filter(|&len| len != n) {
                return Err(ElevationError::LengthMismatch {
                    field,
                    len,
                    points: n,
                });
            }
        }
        if usize::from(frame.source.0) >= self.sources.len() {
            return Err(ElevationError::UnknownSource(frame.source.0));
        }
        let (params, noise) = (self.params, self.noise);
        let o = frame.sensor_origin_m;
        let origin_m = [o[0] as f32, o[1] as f32, o[2] as f32];
        let mut counts = [0u64; OUTCOMES];
        let mut skipped = 0u64;
        let mut block = [Located::default(); BLOCK];
        let mut current: Option<(TileKey, u32)> = None;
        for (b, points) in frame.site_xyz.chunks(BLOCK).enumerate() {
            // Pass 1: validity, the noise model, the variance bound, the tile (one hash lookup per run of
            // points in the same tile) and the cell.
            let mut located = 0;
            for (j, p) in points.iter().enumerate() {
                let i = b * BLOCK + j;
                let usable = p[2].is_finite()
                    && p[0].abs() <= MAX_HORIZONTAL_M
                    && p[1].abs() <= MAX_HORIZONTAL_M
                    && frame.keep.is_none_or(|k| k[i]);
                if !usable {
                    skipped += 1;
                    continue;
                }
                let variance_m2 = measurement_variance(&noise, origin_m, *p);
                // Checked before a tile is allocated: a rejected point costs no memory.
                if !within_variance_bound(variance_m2, params.max_variance_m2) {
                    counts[Outcome::RejectedVariance as usize] += 1;
                    continue;
                }
                let (key, row_major) = self.spec.locate(f64::from(p[0]), f64::from(p[1]));
                let cell = storage_index(self.spec.tile_cells as usize, row_major);
                let tile = match current {
                    Some((k, t)) if k == key => t,
                    _ => {
                        let t = self.tile_index(key);
                        current = Some((key, t));
                        t
                    }
                };
                block[located] = Located {
                    point: i as u32,
                    tile,
                    cell: cell as u32,
                    row_major: row_major as u32,
                    variance_m2,
                };
                located += 1;
            }
            // Pass 2: touch every located cell in a tight loop, so their cache misses overlap.
            for l in &block[..located] {
                std::hint::black_box(self.tiles[l.tile as usize].cells[l.cell as usize].count);
            }
            // Pass 3: the rules, in point order.
            for l in &block[..located] {
                let i = l.point as usize;
                let p = frame.site_xyz[i];
                let obs = Observation {
                    z_m: p[2],
                    variance_m2: l.variance_m2,
                    intensity: frame.intensity.map_or(f32::NAN, |v| v[i]),
                    stamp_ns: frame.stamp_ns,
                    source: frame.source.0,
                };
                let tile = &mut self.tiles[l.tile as usize];
                let outcome = update_cell(&mut tile.cells[l.cell as usize], &obs, &params);
                // A gated point only feeds the terrain-change candidate: the cell's estimate is the same.
                if matches!(
                    outcome,
                    Outcome::Fused | Outcome::FusedStale | Outcome::Changed
                ) {
                    tile.changed[l.row_major as usize / 64] |= 1 << (l.row_major % 64);
                }
                tile.terrain_changed |= outcome == Outcome::Changed;
                counts[outcome as usize] += 1;
            }
        }
        Ok(FuseStats::from_outcomes(&counts, skipped))
    }

    /// The index of the tile at `key`, allocated on first use and marked dirty.
    fn tile_index(&mut self, key: TileKey) -> u32 {
        if let Some(&t) = self.index.get(&key) {
            let tile = &mut self.tiles[t as usize];
            if !tile.dirty {
                tile.dirty = true;
                self.dirty.push(key);
            }
            return t;
        }
        let next = self.tiles.len() as u32;
        let t = *self.index.entry(key).or_insert(next);
        if t == next {
            let cells = (self.spec.tile_cells * self.spec.tile_cells) as usize;
            self.tiles.push(CellTile {
                key,
                cells: vec![Cell::EMPTY; cells].into_boxed_slice(),
                dirty: false,
                changed: changed_bits(cells),
                terrain_changed: false,
                resend: false,
            });
        }
        let tile = &mut self.tiles[t as usize];
        if !tile.dirty {
            tile.dirty = true;
            self.dirty.push(key);
        }
        t
    }

    /// Adds a tile from its cells in row-major order, marked dirty (see [`ElevationMap::from_snapshot`]).
    /// Returns false, changing nothing, if the tile exists or `row_major` is not one tile of cells.
    pub(super) fn restore_tile(&mut self, key: TileKey, row_major: &[Cell]) -> bool {
        let n = self.spec.tile_cells as usize;
        if row_major.len() != n * n || self.index.contains_key(&key) {
            return false;
        }
        let mut cells = vec![Cell::EMPTY; n * n].into_boxed_slice();
        for (i, cell) in row_major.iter().enumerate() {
            cells[storage_index(n, i)] = *cell;
        }
        self.index.insert(key, self.tiles.len() as u32);
        let mut changed = changed_bits(n * n);
        for (i, cell) in row_major.iter().enumerate() {
            if cell.is_observed() {
                changed[i / 64] |= 1 << (i % 64);
            }
        }
        self.tiles.push(CellTile {
            key,
            cells,
            dirty: true,
            changed,
            terrain_changed: false,
            resend: false,
        });
        self.dirty.push(key);
        true
    }

    /// The cells of the tile at `key`, if it was ever observed.
    pub fn tile_cells(&self, key: TileKey) -> Option<TileCells<'_>> {
        let t = *self.index.get(&key)?;
        let tile = self.tiles.get(t as usize)?;
        Some(TileCells {
            cells: &tile.cells,
            edge: self.spec.tile_cells as usize,
        })
    }

    /// Every allocated tile with its cells, in no particular order.
    pub fn tiles(&self) -> impl Iterator<Item = (TileKey, TileCells<'_>)> {
        let edge = self.spec.tile_cells as usize;
        self.tiles.iter().map(move |t| {
            let cells = TileCells {
                cells: &t.cells,
                edge,
            };
            (t.key, cells)
        })
    }

    /// The tile at `key` as per-layer arrays (the wire's form), with the source table.
    pub fn export_tile(&self, key: TileKey) -> Option<Tile> {
        let cells = self.tile_cells(key)?;
        let layer = |f: fn(&Cell) -> f32| cells.iter().map(f).collect::<Vec<f32>>();
        Some(Tile {
            height_m: layer(|c| c.height_m),
            variance_m2: layer(|c| c.variance_m2),
            min_m: layer(|c| c.min_m),
            max_m: layer(|c| c.max_m),
            count: cells.iter().map(|c| c.count).collect(),
            last_update_ns: cells.iter().map(|c| c.last_update_ns).collect(),
            intensity: layer(|c| c.intensity),
            last_source: cells.iter().map(|c| c.last_source).collect(),
            source_names: self.sources.clone(),
        })
    }

    /// Number of allocated tiles.
    pub fn tile_count(&self) -> usize {
        self.tiles.len()
    }

    /// Number of cells observed at least once, over all tiles.
    pub fn observed_cells(&self) -> usize {
        self.tiles
            .iter()
            .map(|t| t.cells.iter().filter(|c| c.is_observed()).count())
            .sum()
    }

    /// The cell at a site position, if it was observed.
    pub fn cell_at(&self, x_m: f64, y_m: f64) -> Option<&Cell> {
        let (key, cell) = self.spec.locate(x_m, y_m);
        let cell = self.tile_cells(key)?.get(cell)?;
        cell.is_observed().then_some(cell)
    }

    /// Fused height at a site position, if that cell was observed.
    pub fn height_at(&self, x_m: f64, y_m: f64) -> Option<f32> {
        self.cell_at(x_m, y_m).map(|c| c.height_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_blocked_layout_is_a_permutation_keeping_8_by_8_blocks_in_one_page() {
        for n in [1usize, 4, 8, 64, 100] {
            let mut seen = vec![false; n * n];
            for i in 0..n * n {
                let s = storage_index(n, i);
                assert!(!seen[s], "n {n}: {i} → {s} twice");
                seen[s] = true;
            }
        }
        // Cells (row 0..8, col 8..16) of a 64-cell tile: the second 4 KiB block.
        let block: Vec<usize> = (0..8)
            .flat_map(|r| (8..16).map(move |c| storage_index(64, r * 64 + c)))
            .collect();
        assert!(block.iter().all(|&s| (64..128).contains(&s)), "{block:?}");
    }
}
