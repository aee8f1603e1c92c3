//! The map as plain data, for saving and restoring it (the hub's snapshots; the file format is the hub's).
//!
//! [`ElevationMap::snapshot`] copies every allocated tile's [`Cell`]s in row-major order with the source
//! table; [`ElevationMap::from_snapshot`] rebuilds a map from that data, checking it against the grid the
//! caller expects. The round trip is exact: every field of every cell, including the terrain-change
//! detector's candidate surface, comes back bit for bit, and the source ids keep their meaning.

use super::cell::Cell;
use super::map::ElevationMap;
use super::{ElevationError, FusionConfig};
use crate::grid::{GridSpec, TileKey};

/// One tile of a [`MapSnapshot`]: its key and its cells in row-major order (`row = y`, `col = x`).
#[derive(Debug, Clone)]
pub struct TileSnapshot {
    /// Where the tile is.
    pub key: TileKey,
    /// `tile_cells²` cells, row-major.
    pub cells: Vec<Cell>,
}

/// Everything an [`ElevationMap`] holds, as plain data. Fusion settings are not part of it: they are the
/// restoring hub's configuration.
#[derive(Debug, Clone)]
pub struct MapSnapshot {
    /// The grid geometry the cells belong to.
    pub spec: GridSpec,
    /// The source table: `Cell::last_source` indexes it.
    pub source_names: Vec<String>,
    /// Every allocated tile, ascending by key.
    pub tiles: Vec<TileSnapshot>,
}

impl ElevationMap {
    /// A copy of the whole map as plain data, tiles ascending by key (so a map gives the same snapshot
    /// whatever order its tiles were allocated in). Costs one copy of every cell (64 bytes each).
    pub fn snapshot(&self) -> MapSnapshot {
        let mut tiles: Vec<TileSnapshot> = self
            .tiles()
            .map(|(key, cells)| TileSnapshot {
                key,
                cells: cells.iter().copied().collect(),
            })
            .collect();
        tiles.sort_unstable_by_key(|t| t.key);
        MapSnapshot {
            spec: self.spec(),
            source_names: self.source_names().to_vec(),
            tiles,
        }
    }

    /// The map saved in `snapshot`, fused on with `config` from now on. Every restored tile is dirty (so a
    /// hub republishes the whole map after a restart).
    ///
    /// Refused with a typed error when the snapshot's grid is not `spec`, a tile is duplicated or not
    /// `tile_cells²` cells, a source name repeats, or an observed cell names a source outside the table.
    pub fn from_snapshot(
        spec: GridSpec,
        config: &FusionConfig,
        snapshot: &MapSnapshot,
    ) -> Result<Self, ElevationError> {
        if snapshot.spec != spec {
            return Err(ElevationError::SnapshotGrid {
                cell_size_m: snapshot.spec.cell_size_m,
                tile_cells: snapshot.spec.tile_cells,
                expected_cell_size_m: spec.cell_size_m,
                expected_tile_cells: spec.tile_cells,
            });
        }
        let mut map = ElevationMap::new(spec, config);
        for (i, name) in snapshot.source_names.iter().enumerate() {
            if map.source_id(name)?.0 as usize != i {
                return Err(ElevationError::SnapshotDuplicateSource(name.clone()));
            }
        }
        let sources = snapshot.source_names.len();
        for tile in &snapshot.tiles {
            let bad_source = tile
                .cells
                .iter()
                .position(|c| c.is_observed() && usize::from(c.last_source) >= sources);
            if let Some(cell) = bad_source {
                return Err(ElevationError::SnapshotSource {
                    tile: tile.key,
                    cell,
                    source_id: tile.cells[cell].last_source,
                    sources,
                });
            }
            if !map.restore_tile(tile.key, &tile.cells) {
                return Err(ElevationError::SnapshotTile {
                    tile: tile.key,
                    cells: tile.cells.len(),
                });
            }
        }
        Ok(map)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::elevation::ScanFrame;

    /// Every field of a cell as raw bits, so NaN layers compare too.
    fn bits(c: &Cell) -> [u64; 15] {
        let f = |v: f32| u64::from(v.to_bits());
        [
            c.last_update_ns as u64,
            c.change_first_ns as u64,
            c.change_newest_ns as u64,
            f(c.height_m),
            f(c.variance_m2),
            f(c.min_m),
            f(c.max_m),
            f(c.intensity),
            f(c.change_height_m),
            f(c.change_variance_m2),
            u64::from(c.count),
            u64::from(c.last_source),
            u64::from(c.change_count),
            u64::from(c.change_agree),
            u64::from(c.change_other),
        ]
    }

    fn map_bits(map: &ElevationMap) -> Vec<(TileKey, Vec<[u64; 15]>)> {
        let s = map.snapshot();
        s.tiles
            .iter()
            .map(|t| (t.key, t.cells.iter().map(bits).collect()))
            .collect()
    }

    /// Two sources over two tiles, the second 25 cm higher (a candidate surface in some cells).
    fn fed_map() -> Result<ElevationMap, ElevationError> {
        let mut map = ElevationMap::default();
        let (a, b) = (map.source_id("mast")?, map.source_id("cab")?);
        for k in 0..6i64 {
            let z = if k < 4 { 0.1 } else { 0.35 };
            let points: Vec<[f32; 3]> = (0..400)
                .map(|i| {
                    let i = i as f32;
                    [
                        (i * 0.017) % 6.0 - 1.0,
                        (i * 0.031) % 3.0,
                        z + 0.003 * (i % 7.0),
                    ]
                })
                .collect();
            let intensity: Vec<f32> = (0..400).map(|i| (i % 50) as f32).collect();
            let frame = ScanFrame {
                intensity: Some(&intensity),
                ..ScanFrame::new(
                    &points,
                    [0.0, 0.0, 20.0],
                    k * 100_000_000,
                    [a, b][k as usize % 2],
                )
            };
            map.insert_frame(&frame)?;
        }
        Ok(map)
    }

    #[test]
    fn a_restored_map_equals_the_saved_one_bit_for_bit() -> Result<(), ElevationError> {
        let map = fed_map()?;
        let snap = map.snapshot();
        assert!(snap.tiles.len() >= 2 && map.observed_cells() > 100);
        assert!(snap
            .tiles
            .iter()
            .any(|t| t.cells.iter().any(|c| c.change_count > 0)));
        let back = ElevationMap::from_snapshot(map.spec(), map.config(), &snap)?;
        assert_eq!(back.source_names(), map.source_names());
        assert_eq!(map_bits(&back), map_bits(&map));
        assert_eq!(back.observed_cells(), map.observed_cells());
        let (x, y) = (0.5, 0.5);
        assert_eq!(back.height_at(x, y), map.height_at(x, y));
        Ok(())
    }

    /// Frame `k` of a mast or cab scanning the plane z = 0.2 m over tile (0, 0): 4 points a cell with
    /// σ = 1 cm noise (a deterministic uniform stand-in of that deviation), 0.1 s apart.
    fn plane_frame(k: u64) -> Vec<[f32; 3]> {
        let mut state = 0x9e37_79b9_7f4a_7c15u64.wrapping_mul(k + 1);
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f32 / (1u64 << 53) as f32
        };
        (0..64 * 64 * 4)
            .map(|i| {
                let (row, col) = ((i / 4) / 64, (i / 4) % 64);
                let z = 0.2 + (next() - 0.5) * 0.0346; // uniform of σ 1 cm
                [
                    (col as f32 + next()) * 0.05,
                    (row as f32 + next()) * 0.05,
                    z,
                ]
            })
            .collect()
    }

    #[test]
    fn refusing_resent_frames_after_a_restore_keeps_heights_within_2_mm_of_before(
    ) -> Result<(), ElevationError> {
        let mut map = ElevationMap::default();
        let ids = [map.source_id("mast")?, map.source_id("cab")?];
        let frames: Vec<Vec<[f32; 3]>> = (0..10).map(plane_frame).collect();
        let fuse = |map: &mut ElevationMap, k: usize| {
            let frame = ScanFrame::new(
                &frames[k],
                [1.6, 1.6, 30.0],
                k as i64 * 100_000_000,
                ids[k % 2],
            );
            map.insert_frame(&frame)
        };
        for k in 0..10 {
            fuse(&mut map, k)?;
        }
        let before = ElevationMap::from_snapshot(map.spec(), map.config(), &map.snapshot())?;
        let mut after = ElevationMap::from_snapshot(map.spec(), map.config(), &map.snapshot())?;
        // After a hub restart the edges resend the frames they hold, fused already before the snapshot.
        let mut late = 0;
        for k in 4..10 {
            late += fuse(&mut after, k)?.stale_fused;
        }
        assert!(
            late > 0,
            "resends older than a cell's last update take the out-of-order rule"
        );
        let key = TileKey { ix: 0, iy: 0 };
        let (b, a) = (before.export_tile(key), after.export_tile(key));
        let (Some(b), Some(a)) = (b, a) else {
            panic!("tile (0, 0) observed");
        };
        let mut worst_shift_m = 0.0f32;
        let mut worst_error_m = 0.0f32;
        for (hb, ha) in b.height_m.iter().zip(&a.height_m) {
            worst_shift_m = worst_shift_m.max((hb - ha).abs());
            worst_error_m = worst_error_m.max((ha - 0.2).abs());
        }
        // 40 points of σ 1 cm: σ/√40 = 1.6 mm; repeating 24 of them moves a cell's mean by at most ~2 mm.
        assert!(worst_shift_m < 0.002, "shift {worst_shift_m} m");
        assert!(
            worst_error_m < 0.01,
            "error {worst_error_m} m against the 0.2 m plane"
        );
        Ok(())
    }

    #[test]
    fn a_snapshot_that_does_not_fit_is_a_typed_error() -> Result<(), ElevationError> {
        let map = fed_map()?;
        let config = FusionConfig::default();
        let other = GridSpec {
            cell_size_m: 0.1,
            ..GridSpec::default()
        };
        let err = ElevationMap::from_snapshot(other, &config, &map.snapshot()).err();
        assert!(
            matches!(err, Some(ElevationError::SnapshotGrid { .. })),
            "{err:?}"
        );
        let mut snap = map.snapshot();
        snap.tiles[0].cells.pop();
        let err = ElevationMap::from_snapshot(map.spec(), &config, &snap).err();
        assert!(
            matches!(err, Some(ElevationError::SnapshotTile { .. })),
            "{err:?}"
        );
        let mut snap = map.snapshot();
        snap.source_names.pop();
        let err = ElevationMap::from_snapshot(map.spec(), &config, &snap).err();
        assert!(
            matches!(err, Some(ElevationError::SnapshotSource { .. })),
            "{err:?}"
        );
        let mut snap = map.snapshot();
        snap.source_names[1] = snap.source_names[0].clone();
        let err = ElevationMap::from_snapshot(map.spec(), &config, &snap).err();
        assert!(
            matches!(err, Some(ElevationError::SnapshotDuplicateSource(_))),
            "{err:?}"
        );
        Ok(())
    }
}
