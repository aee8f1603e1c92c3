//! What the map reports as changed for its publication: per dirty tile, the cells whose estimate changed
//! and whether a terrain change reset one (the hub's map updates pace on both).

use super::ElevationMap;
use crate::grid::TileKey;

/// A dirty tile as [`ElevationMap::drain_dirty`] takes it.
struct Drained {
    key: TileKey,
    cells: Vec<u32>,
    terrain_changed: bool,
    resend: bool,
}

/// What [`ElevationMap::take_changed`] reports of one tile.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TileChanges {
    /// The tile.
    pub key: TileKey,
    /// Row-major indexes of the cells whose estimate changed, ascending (empty for a tile marked by
    /// [`ElevationMap::mark_all_dirty`]: all of them).
    pub cells: Vec<u32>,
    /// A cell was reset by a terrain change (digging, dumping, grading): the surface moved, where the
    /// other cells' changes only refine its estimate.
    pub terrain_changed: bool,
}

/// The set bits of `bits`, ascending, emptying it.
fn take_bits(bits: &mut [u64]) -> Vec<u32> {
    let out = crate::grid::bit_indexes(bits);
    bits.fill(0);
    out
}

impl ElevationMap {
    /// Marks every tile changed, so the next [`Self::take_dirty`] returns them all (a subscriber that may
    /// have missed updates gets the whole map again).
    pub fn mark_all_dirty(&mut self) {
        for tile in &mut self.tiles {
            tile.resend = true;
            if !tile.dirty {
                tile.dirty = true;
                self.dirty.push(tile.key);
            }
        }
    }

    /// Returns the tiles changed since the last call (of this or [`Self::take_changed`]), in key order,
    /// and clears the set: every tile a point reached, also one whose cells only gathered disagreement.
    pub fn take_dirty(&mut self) -> Vec<TileKey> {
        self.drain_dirty().into_iter().map(|t| t.key).collect()
    }

    /// Returns the tiles changed since the last call (of this or [`Self::take_dirty`]), in key order,
    /// each with the cells whose estimate changed (a point fused, or a terrain change) and whether a
    /// terrain change reset one, and clears the sets. A tile whose points were all gated (disagreement
    /// gathered for a terrain change, the estimate as it was) is not reported.
    pub fn take_changed(&mut self) -> Vec<TileChanges> {
        let mut tiles = self.drain_dirty();
        tiles.retain(|t| !t.cells.is_empty() || t.resend);
        tiles
            .into_iter()
            .map(|t| TileChanges {
                key: t.key,
                cells: if t.resend { Vec::new() } else { t.cells },
                terrain_changed: t.terrain_changed,
            })
            .collect()
    }

    fn drain_dirty(&mut self) -> Vec<Drained> {
        let mut keys = std::mem::take(&mut self.dirty);
        keys.sort_unstable();
        keys.into_iter()
            .map(|key| match self.index.get(&key) {
                Some(&t) => {
                    let tile = &mut self.tiles[t as usize];
                    tile.dirty = false;
                    Drained {
                        key,
                        cells: take_bits(&mut tile.changed),
                        terrain_changed: std::mem::take(&mut tile.terrain_changed),
                        resend: std::mem::take(&mut tile.resend),
                    }
                }
                None => Drained {
                    key,
                    cells: Vec::new(),
                    terrain_changed: false,
                    resend: true,
                },
            })
            .collect()
    }
}
