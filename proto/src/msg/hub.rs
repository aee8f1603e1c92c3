//! Messages published by the fusion hub.

use super::tile_update::{
    decode_cells, decode_update_layers, encode_cells, encode_update_layers, TileDelta,
};
use crate::convert::{wire_enum, wire_message};
use crate::{pb, ProtoError, SCHEMA_MAJOR, SCHEMA_MINOR};
use sitetwin_core::grid::{GridSpec, Tile, TileKey};

const ZSTD_LEVEL: i32 = 1;

/// The values of one per-cell layer, row-major, `tile_cells²` long.
#[derive(Debug, Clone, PartialEq)]
pub enum LayerData {
    /// 32-bit floats (heights, NaN where unobserved).
    F32(Vec<f32>),
    /// 32-bit unsigned counts.
    U32(Vec<u32>),
    /// 64-bit signed values (times in ns).
    I64(Vec<i64>),
}

impl LayerData {
    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            LayerData::F32(v) => v.len(),
            LayerData::U32(v) => v.len(),
            LayerData::I64(v) => v.len(),
        }
    }
}

/// A named layer of a tile.
#[derive(Debug, Clone, PartialEq)]
pub struct TileLayer {
    /// Layer name ("height_m", "variance_m2", "min_m", "max_m", "count", "last_update_ns", "intensity",
    /// "last_source").
    pub name: String,
    /// Cell values.
    pub data: LayerData,
}

/// A tile of the elevation map.
#[derive(Debug, Clone, PartialEq)]
pub struct MapTile {
    /// Site name.
    pub site: String,
    /// Layer group ("elevation").
    pub layer: String,
    /// Tile index.
    pub key: TileKey,
    /// Grid geometry.
    pub spec: GridSpec,
    /// Capture time of the newest fused point, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Publication count of this tile.
    pub revision: u64,
    /// Per-cell layers.
    pub layers: Vec<TileLayer>,
    /// Names of the sources the `last_source` layer indexes.
    pub source_names: Vec<String>,
    /// Set on a published update (schema 1.10): the layers hold the listed cells only. `None`: a full
    /// tile, one value per cell.
    pub delta: Option<TileDelta>,
}

impl MapTile {
    /// Builds the message for a core tile with all its layers.
    pub fn from_tile(
        site: &str,
        layer: &str,
        key: TileKey,
        spec: GridSpec,
        tile: &Tile,
        revision: u64,
    ) -> Self {
        let stamp_ns = tile.last_update_ns.iter().copied().max().unwrap_or(0);
        let f32_layer = |name: &str, v: &[f32]| TileLayer {
            name: name.to_string(),
            data: LayerData::F32(v.to_vec()),
        };
        Self {
            site: site.to_string(),
            layer: layer.to_string(),
            key,
            spec,
            stamp_ns,
            revision,
            layers: vec![
                f32_layer("height_m", &tile.height_m),
                f32_layer("variance_m2", &tile.variance_m2),
                f32_layer("min_m", &tile.min_m),
                f32_layer("max_m", &tile.max_m),
                TileLayer {
                    name: "count".into(),
                    data: LayerData::U32(tile.count.clone()),
                },
                TileLayer {
                    name: "last_update_ns".into(),
                    data: LayerData::I64(tile.last_update_ns.clone()),
                },
                f32_layer("intensity", &tile.intensity),
                TileLayer {
                    name: "last_source".into(),
                    data: LayerData::U32(tile.last_source.iter().map(|&s| u32::from(s)).collect()),
                },
            ],
            source_names: tile.source_names.clone(),
            delta: None,
        }
    }

    /// The layer called `name`, if present.
    pub fn layer(&self, name: &str) -> Option<&LayerData> {
        self.layers.iter().find(|l| l.name == name).map(|l| &l.data)
    }
}

fn compress(bytes: &[u8]) -> Vec<u8> {
    // zstd on an in-memory buffer only fails on allocation failure; fall back to an empty frame marker.
    zstd::bulk::compress(bytes, ZSTD_LEVEL).unwrap_or_default()
}

impl From<&TileLayer> for pb::TileLayer {
    fn from(l: &TileLayer) -> Self {
        let (encoding, raw): (pb::TileEncoding, Vec<u8>) = match &l.data {
            LayerData::F32(v) => (
                pb::TileEncoding::F32LeZstd,
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
            LayerData::U32(v) => (
                pb::TileEncoding::U32LeZstd,
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
            LayerData::I64(v) => (
                pb::TileEncoding::I64LeZstd,
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
        };
        pb::TileLayer {
            name: l.name.clone(),
            encoding: encoding as i32,
            data: compress(&raw),
        }
    }
}

fn decode_layer(l: pb::TileLayer, cells: usize) -> Result<TileLayer, ProtoError> {
    let invalid = |reason: String| ProtoError::InvalidField {
        message: "MapTile",
        field: "layers",
        reason,
    };
    let encoding = wire_enum!(pb::TileEncoding, l.encoding, "MapTile", "layers.encoding")?;
    let width = match encoding {
        pb::TileEncoding::F32LeZstd | pb::TileEncoding::U32LeZstd => 4,
        pb::TileEncoding::I64LeZstd => 8,
        pb::TileEncoding::Unspecified => {
            return Err(invalid(format!("layer {} has no encoding", l.name)))
        }
        other => {
            return Err(invalid(format!(
                "layer {} of a full tile has the update encoding {other:?}",
                l.name
            )))
        }
    };
    let raw = zstd::bulk::decompress(&l.data, cells * width)
        .map_err(|e| invalid(format!("layer {}: zstd: {e}", l.name)))?;
    if raw.len() != cells * width {
        return Err(invalid(format!(
            "layer {} has {} bytes, expected {}",
            l.name,
            raw.len(),
            cells * width
        )));
    }
    let data = match encoding {
        pb::TileEncoding::F32LeZstd => LayerData::F32(
            raw.chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        ),
        pb::TileEncoding::U32LeZstd => LayerData::U32(
            raw.chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        ),
        _ => LayerData::I64(
            raw.chunks_exact(8)
                .map(|c| i64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect(),
        ),
    };
    debug_assert_eq!(data.len(), cells);
    Ok(TileLayer { name: l.name, data })
}

impl From<&MapTile> for pb::MapTile {
    fn from(t: &MapTile) -> Self {
        pb::MapTile {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: t.site.clone(),
            layer: t.layer.clone(),
            ix: t.key.ix,
            iy: t.key.iy,
            cell_size_m: t.spec.cell_size_m,
            tile_cells: t.spec.tile_cells,
            stamp_ns: t.stamp_ns,
            revision: t.revision,
            layers: match t.delta {
                None => t.layers.iter().map(pb::TileLayer::from).collect(),
                Some(_) => encode_update_layers(&t.layers),
            },
            source_names: t.source_names.clone(),
            base_revision: t.delta.as_ref().map(|d| d.base_revision),
            cells: t
                .delta
                .as_ref()
                .map(|d| encode_cells(&d.cells))
                .unwrap_or_default(),
        }
    }
}

/// Largest tile edge accepted, in cells (bounds memory on hostile input).
const MAX_TILE_CELLS: u32 = 1024;

impl TryFrom<pb::MapTile> for MapTile {
    type Error = ProtoError;

    fn try_from(m: pb::MapTile) -> Result<Self, ProtoError> {
        let invalid = |field, reason: String| ProtoError::InvalidField {
            message: "MapTile",
            field,
            reason,
        };
        if !(m.cell_size_m.is_finite() && m.cell_size_m > 0.0) {
            return Err(invalid(
                "cell_size_m",
                format!("{} is not a positive size", m.cell_size_m),
            ));
        }
        if m.tile_cells == 0 || m.tile_cells > MAX_TILE_CELLS {
            return Err(invalid(
                "tile_cells",
                format!("{} is outside 1..={MAX_TILE_CELLS}", m.tile_cells),
            ));
        }
        let cells = (m.tile_cells * m.tile_cells) as usize;
        let (layers, delta) = match m.base_revision {
            None => {
                let layers = m
                    .layers
                    .into_iter()
                    .map(|l| decode_layer(l, cells))
                    .collect::<Result<Vec<_>, _>>()?;
                (layers, None)
            }
            Some(base_revision) => {
                let listed = decode_cells(&m.cells, cells).map_err(|r| invalid("cells", r))?;
                let encodings = m
                    .layers
                    .iter()
                    .map(|l| wire_enum!(pb::TileEncoding, l.encoding, "MapTile", "layers.encoding"))
                    .collect::<Result<Vec<_>, ProtoError>>()?;
                let wire: Vec<_> = m.layers.iter().zip(encodings).collect();
                let data =
                    decode_update_layers(&wire, listed.len()).map_err(|r| invalid("layers", r))?;
                let layers = m
                    .layers
                    .into_iter()
                    .zip(data)
                    .map(|(l, data)| TileLayer { name: l.name, data })
                    .collect();
                let delta = TileDelta {
                    base_revision,
                    cells: listed,
                };
                (layers, Some(delta))
            }
        };
        Ok(Self {
            site: m.site,
            layer: m.layer,
            key: TileKey { ix: m.ix, iy: m.iy },
            spec: GridSpec {
                cell_size_m: m.cell_size_m,
                tile_cells: m.tile_cells,
            },
            stamp_ns: m.stamp_ns,
            revision: m.revision,
            layers,
            source_names: m.source_names,
            delta,
        })
    }
}
wire_message!(MapTile, pb::MapTile, "MapTile");
