//! A subscriber's copy of the hub's map, rebuilt from its updates (schema 1.10): the reference for how a
//! client applies `MapTile`s, full or update, that other languages' clients follow.

use super::hub::{LayerData, MapTile, TileLayer};
use sitetwin_core::grid::{GridSpec, TileKey};
use std::collections::HashMap;

/// What [`TileReplica::apply`] did with a tile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Applied {
    /// The tile now holds the message's revision.
    Taken,
    /// The message is not newer than what is held (or has another grid); nothing changed.
    Stale,
    /// The update applies on a revision newer than the one held: ask `hub/map/query` for the tile.
    NeedsBase {
        /// Revision held (0: none).
        held: u64,
        /// Revision the update needs.
        base: u64,
    },
}

/// One tile of one layer group, full: every layer one value per cell.
#[derive(Debug, Clone, PartialEq)]
pub struct TileReplica {
    tile: MapTile,
}

fn empty_like(data: &LayerData, cells: usize) -> LayerData {
    match data {
        LayerData::F32(_) => LayerData::F32(vec![f32::NAN; cells]),
        LayerData::U32(_) => LayerData::U32(vec![0; cells]),
        LayerData::I64(_) => LayerData::I64(vec![0; cells]),
    }
}

/// Writes `values` (one per listed cell) into `full` at `cells`; false when the types differ.
fn scatter(full: &mut LayerData, cells: &[u32], values: &LayerData) -> bool {
    fn put<T: Copy>(full: &mut [T], cells: &[u32], values: &[T]) -> bool {
        let fits = cells.len() == values.len() && cells.iter().all(|&c| (c as usize) < full.len());
        if fits {
            for (&c, &v) in cells.iter().zip(values) {
                full[c as usize] = v;
            }
        }
        fits
    }
    match (full, values) {
        (LayerData::F32(f), LayerData::F32(v)) => put(f, cells, v),
        (LayerData::U32(f), LayerData::U32(v)) => put(f, cells, v),
        (LayerData::I64(f), LayerData::I64(v)) => put(f, cells, v),
        _ => false,
    }
}

impl TileReplica {
    /// The tile held.
    pub fn tile(&self) -> &MapTile {
        &self.tile
    }

    /// A replica from a message: a full tile as it is, an update on the empty tile (base 0) with its
    /// cells written; `None` for an update on another revision.
    pub fn new(msg: &MapTile) -> Option<Self> {
        let cells = (msg.spec.tile_cells as usize).pow(2);
        match &msg.delta {
            None => Some(Self { tile: msg.clone() }),
            Some(d) if d.base_revision == 0 => {
                let mut tile = MapTile {
                    layers: msg
                        .layers
                        .iter()
                        .map(|l| TileLayer {
                            name: l.name.clone(),
                            data: empty_like(&l.data, cells),
                        })
                        .collect(),
                    delta: None,
                    revision: 0,
                    ..msg.clone()
                };
                for (full, l) in tile.layers.iter_mut().zip(&msg.layers) {
                    if !scatter(&mut full.data, &d.cells, &l.data) {
                        return None;
                    }
                }
                tile.revision = msg.revision;
                Some(Self { tile })
            }
            Some(_) => None,
        }
    }

    /// Applies `msg`: a full tile newer than the one held replaces it; an update whose base the replica
    /// holds (or has passed: its values are absolute) writes its cells.
    pub fn apply(&mut self, msg: &MapTile) -> Applied {
        let held = self.tile.revision;
        if msg.spec != self.tile.spec || msg.revision <= held {
            return Applied::Stale;
        }
        let Some(d) = &msg.delta else {
            self.tile = msg.clone();
            return Applied::Taken;
        };
        if d.base_revision == 0 {
            return match Self::new(msg) {
                Some(fresh) => {
                    *self = fresh;
                    Applied::Taken
                }
                None => Applied::Stale,
            };
        }
        if d.base_revision > held {
            return Applied::NeedsBase {
                held,
                base: d.base_revision,
            };
        }
        let cells = (msg.spec.tile_cells as usize).pow(2);
        for l in &msg.layers {
            let full = match self.tile.layers.iter().position(|h| h.name == l.name) {
                Some(i) => &mut self.tile.layers[i],
                None => {
                    self.tile.layers.push(TileLayer {
                        name: l.name.clone(),
                        data: empty_like(&l.data, cells),
                    });
                    let last = self.tile.layers.len() - 1;
                    &mut self.tile.layers[last]
                }
            };
            if !scatter(&mut full.data, &d.cells, &l.data) {
                return Applied::Stale;
            }
        }
        self.tile.revision = msg.revision;
        self.tile.stamp_ns = self.tile.stamp_ns.max(msg.stamp_ns);
        if !msg.source_names.is_empty() {
            self.tile.source_names = msg.source_names.clone();
        }
        Applied::Taken
    }
}

/// Every tile of one layer group, by key.
#[derive(Debug, Clone, Default)]
pub struct MapReplica {
    spec: Option<GridSpec>,
    tiles: HashMap<TileKey, TileReplica>,
}

impl MapReplica {
    /// Applies one message (an update from `hub/map/<group>/*`, or a tile of a query reply at the map's
    /// resolution); returns what it did. A first message of another grid than the tiles held is stale.
    pub fn apply(&mut self, msg: &MapTile) -> Applied {
        if self.spec.is_some_and(|s| s != msg.spec) {
            return Applied::Stale;
        }
        let applied = match self.tiles.get_mut(&msg.key) {
            Some(t) => t.apply(msg),
            None => match TileReplica::new(msg) {
                Some(t) => {
                    self.tiles.insert(msg.key, t);
                    Applied::Taken
                }
                None => Applied::NeedsBase {
                    held: 0,
                    base: msg.delta.as_ref().map_or(0, |d| d.base_revision),
                },
            },
        };
        if applied == Applied::Taken {
            self.spec = Some(msg.spec);
        }
        applied
    }

    /// The tile at `key`, full.
    pub fn get(&self, key: TileKey) -> Option<&MapTile> {
        self.tiles.get(&key).map(TileReplica::tile)
    }

    /// Every tile held.
    pub fn tiles(&self) -> impl Iterator<Item = &MapTile> {
        self.tiles.values().map(TileReplica::tile)
    }

    /// The grid of the tiles held.
    pub fn spec(&self) -> Option<GridSpec> {
        self.spec
    }
}
