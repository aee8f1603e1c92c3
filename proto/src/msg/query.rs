//! Region queries of the hub's map (schema 1.3): [`MapQuery`] in a Zenoh `get` on
//! `sitetwin/v1/<site>/hub/map/query`, [`MapQueryReply`] back, holding [`MapTile`]s (zstd-framed layers).

use super::hub::MapTile;
use crate::convert::wire_message;
use crate::{pb, ProtoError, SCHEMA_MAJOR, SCHEMA_MINOR};
use sitetwin_core::elevation::SiteRect;

/// A per-cell layer a query can ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MapLayer {
    /// Fused height (`height_m`).
    Elevation,
    /// Its variance (`variance_m2`).
    Variance,
    /// Lowest observed height (`min_m`).
    Min,
    /// Highest observed height (`max_m`).
    Max,
    /// Points in the fused height (`count`).
    Count,
    /// Mean intensity (`intensity`).
    Intensity,
    /// Capture time of the newest fused point (`last_update_ns`).
    LastUpdate,
    /// Source of the newest fused point (`last_source`).
    LastSource,
}

impl MapLayer {
    /// Every layer, in the order of a [`MapTile`]'s layers.
    pub const ALL: [MapLayer; 8] = [
        Self::Elevation,
        Self::Variance,
        Self::Min,
        Self::Max,
        Self::Count,
        Self::LastUpdate,
        Self::Intensity,
        Self::LastSource,
    ];

    /// The name a query uses ("elevation", "variance", ...).
    pub fn query_name(self) -> &'static str {
        match self {
            Self::Elevation => "elevation",
            Self::Variance => "variance",
            Self::Min => "min",
            Self::Max => "max",
            Self::Count => "count",
            Self::Intensity => "intensity",
            Self::LastUpdate => "last_update",
            Self::LastSource => "last_source",
        }
    }

    /// The name of the layer in a [`MapTile`] ("height_m", "variance_m2", ...).
    pub fn tile_name(self) -> &'static str {
        match self {
            Self::Elevation => "height_m",
            Self::Variance => "variance_m2",
            Self::Min => "min_m",
            Self::Max => "max_m",
            Self::Count => "count",
            Self::Intensity => "intensity",
            Self::LastUpdate => "last_update_ns",
            Self::LastSource => "last_source",
        }
    }

    /// The layer named `name`, by its query name or its tile name.
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|l| l.query_name() == name || l.tile_name() == name)
    }
}

impl MapTile {
    /// Keeps only the layers in `layers` (all of them when `layers` is empty).
    pub fn retain_layers(&mut self, layers: &[MapLayer]) {
        if !layers.is_empty() {
            self.layers
                .retain(|l| layers.iter().any(|w| w.tile_name() == l.name));
        }
    }
}

/// A region query: the cells of `bbox` at `resolution_m`, with the layers asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct MapQuery {
    /// The rectangle wanted, site frame, m.
    pub bbox: SiteRect,
    /// Layers wanted; empty: all.
    pub layers: Vec<MapLayer>,
    /// Output cell size, m: a whole multiple of the hub's cell size; 0: the hub's cell size.
    pub resolution_m: f64,
}

/// The hub's answer to a [`MapQuery`].
#[derive(Debug, Clone, PartialEq)]
pub struct MapQueryReply {
    /// Site name.
    pub site: String,
    /// The rectangle asked for.
    pub bbox: SiteRect,
    /// Cell size of the tiles, m.
    pub resolution_m: f64,
    /// Capture time of the newest point in the map when the hub answered, ns since the Unix epoch.
    pub data_stamp_ns: i64,
    /// Tiles with an observed cell in the rectangle, ascending by key; cells outside it unobserved.
    pub tiles: Vec<MapTile>,
}

fn rect_to_pb(r: &SiteRect) -> pb::SiteRect {
    pb::SiteRect {
        min_x_m: r.min_x_m,
        min_y_m: r.min_y_m,
        max_x_m: r.max_x_m,
        max_y_m: r.max_y_m,
    }
}

fn rect_from_pb(message: &'static str, r: Option<pb::SiteRect>) -> Result<SiteRect, ProtoError> {
    let r = r.ok_or(ProtoError::MissingField {
        message,
        field: "bbox",
    })?;
    Ok(SiteRect {
        min_x_m: r.min_x_m,
        min_y_m: r.min_y_m,
        max_x_m: r.max_x_m,
        max_y_m: r.max_y_m,
    })
}

impl From<&MapQuery> for pb::MapQuery {
    fn from(q: &MapQuery) -> Self {
        pb::MapQuery {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            bbox: Some(rect_to_pb(&q.bbox)),
            layers: q.layers.iter().map(|l| l.query_name().into()).collect(),
            resolution_m: q.resolution_m,
        }
    }
}

impl TryFrom<pb::MapQuery> for MapQuery {
    type Error = ProtoError;

    fn try_from(m: pb::MapQuery) -> Result<Self, ProtoError> {
        let layers = m
            .layers
            .iter()
            .map(|name| {
                MapLayer::parse(name).ok_or_else(|| ProtoError::InvalidField {
                    message: "MapQuery",
                    field: "layers",
                    reason: format!(
                        "unknown layer {name:?}; known: {}",
                        MapLayer::ALL.map(MapLayer::query_name).join(", ")
                    ),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            bbox: rect_from_pb("MapQuery", m.bbox)?,
            layers,
            resolution_m: m.resolution_m,
        })
    }
}
wire_message!(MapQuery, pb::MapQuery, "MapQuery");

impl From<&MapQueryReply> for pb::MapQueryReply {
    fn from(r: &MapQueryReply) -> Self {
        pb::MapQueryReply {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: r.site.clone(),
            bbox: Some(rect_to_pb(&r.bbox)),
            resolution_m: r.resolution_m,
            data_stamp_ns: r.data_stamp_ns,
            tiles: r.tiles.iter().map(pb::MapTile::from).collect(),
        }
    }
}

impl TryFrom<pb::MapQueryReply> for MapQueryReply {
    type Error = ProtoError;

    fn try_from(m: pb::MapQueryReply) -> Result<Self, ProtoError> {
        let tiles = m
            .tiles
            .into_iter()
            .map(MapTile::try_from)
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            site: m.site,
            bbox: rect_from_pb("MapQueryReply", m.bbox)?,
            resolution_m: m.resolution_m,
            data_stamp_ns: m.data_stamp_ns,
            tiles,
        })
    }
}
wire_message!(MapQueryReply, pb::MapQueryReply, "MapQueryReply");
