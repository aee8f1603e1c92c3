//! How much of the site the map has seen, from the tiles the hub publishes.

use sitetwin_core::grid::TileKey;
use sitetwin_proto::msg::{LayerData, MapTile};
use std::collections::HashMap;

#[derive(Debug, Clone, Copy, Default)]
struct TileSummary {
    observed_cells: u64,
    height_sum_m: f64,
    cell_area_m2: f64,
    revision: u64,
}

/// Keeps the latest summary of every tile; a tile replaces its older revisions.
#[derive(Debug, Clone, Default)]
pub struct CoverageTracker {
    tiles: HashMap<TileKey, TileSummary>,
    newest_stamp_ns: i64,
    updates: u64,
}

/// Coverage of the map at one moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coverage {
    /// Newest capture time in any tile, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Tiles seen.
    pub tiles: u64,
    /// Observed cells.
    pub observed_cells: u64,
    /// Observed area, m².
    pub observed_area_m2: f64,
    /// Mean fused height over observed cells, m (NaN when none).
    pub mean_height_m: f64,
    /// Tile messages applied so far.
    pub tile_updates: u64,
}

impl CoverageTracker {
    /// Applies a tile; an older revision than the one held is ignored. Returns false when ignored.
    pub fn apply(&mut self, tile: &MapTile) -> bool {
        if self
            .tiles
            .get(&tile.key)
            .is_some_and(|t| t.revision >= tile.revision)
        {
            return false;
        }
        let counts = match tile.layer("count") {
            Some(LayerData::U32(c)) => c.as_slice(),
            _ => &[],
        };
        let heights = match tile.layer("height_m") {
            Some(LayerData::F32(h)) => h.as_slice(),
            _ => &[],
        };
        let mut summary = TileSummary {
            cell_area_m2: tile.spec.cell_size_m * tile.spec.cell_size_m,
            revision: tile.revision,
            ..Default::default()
        };
        for (i, _) in counts.iter().enumerate().filter(|(_, &c)| c > 0) {
            summary.observed_cells += 1;
            if let Some(h) = heights.get(i).filter(|h| h.is_finite()) {
                summary.height_sum_m += f64::from(*h);
            }
        }
        self.tiles.insert(tile.key, summary);
        self.newest_stamp_ns = self.newest_stamp_ns.max(tile.stamp_ns);
        self.updates += 1;
        true
    }

    /// Newest capture time seen.
    pub fn newest_stamp_ns(&self) -> i64 {
        self.newest_stamp_ns
    }

    /// The current coverage.
    pub fn coverage(&self) -> Coverage {
        let cells: u64 = self.tiles.values().map(|t| t.observed_cells).sum();
        let heights: f64 = self.tiles.values().map(|t| t.height_sum_m).sum();
        Coverage {
            stamp_ns: self.newest_stamp_ns,
            tiles: self.tiles.len() as u64,
            observed_cells: cells,
            observed_area_m2: self
                .tiles
                .values()
                .map(|t| t.observed_cells as f64 * t.cell_area_m2)
                .sum(),
            mean_height_m: if cells > 0 {
                heights / cells as f64
            } else {
                f64::NAN
            },
            tile_updates: self.updates,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sitetwin_core::grid::{GridSpec, Tile};

    fn tile(revision: u64, observed: &[usize]) -> MapTile {
        let mut t = Tile::empty(16);
        for &i in observed {
            t.count[i] = 1;
            t.height_m[i] = 2.0;
            t.last_update_ns[i] = 10 * revision as i64;
        }
        let spec = GridSpec {
            cell_size_m: 0.5,
            tile_cells: 4,
        };
        MapTile::from_tile(
            "s",
            "elevation",
            TileKey { ix: 0, iy: 0 },
            spec,
            &t,
            revision,
        )
    }

    #[test]
    fn newer_revisions_replace_older_and_stale_ones_are_ignored() {
        let mut tracker = CoverageTracker::default();
        assert!(tracker.apply(&tile(1, &[0, 1])));
        assert!(tracker.apply(&tile(3, &[0, 1, 2, 3])));
        assert!(
            !tracker.apply(&tile(2, &[0])),
            "a late older revision must not shrink coverage"
        );
        let c = tracker.coverage();
        assert_eq!((c.tiles, c.observed_cells, c.tile_updates), (1, 4, 2));
        assert_eq!(c.observed_area_m2, 1.0);
        assert_eq!(c.mean_height_m, 2.0);
        assert_eq!(c.stamp_ns, 30);
    }
}
