//! The hub's map queryable: region queries (issue #5) answered from the current map.
//!
//! A `get` on `sitetwin/v1/<site>/hub/map/query` with a [`MapQuery`] payload is answered with one
//! [`MapQueryReply`]: the map cropped to the rectangle and resampled by [`crop_map`], the tiles holding the
//! layers asked for. A query that cannot be answered (no or undecodable payload, unknown layer, bad
//! rectangle or resolution, too large) gets an error reply naming the problem and is counted
//! (`map_query_errors` in the hub's Health); it never stops the hub.

use crate::hub::ELEVATION_LAYER;
use sitetwin_bus::Bus;
use sitetwin_core::elevation::{crop_map, CropError, ElevationMap};
use sitetwin_core::grid::TileKey;
use sitetwin_proto::msg::{MapQuery, MapQueryReply, MapTile};
use sitetwin_proto::{ProtoError, WireMessage};
use std::collections::HashMap;
use zenoh::query::Query;

/// Why a map query got an error reply.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapQueryError {
    /// The query had no payload.
    #[error("map query without a payload: send a sitetwin.v1.MapQuery")]
    NoPayload,
    /// The payload is not a valid `MapQuery`.
    #[error("bad map query: {0}")]
    Decode(#[from] ProtoError),
    /// The rectangle or resolution cannot be served.
    #[error("bad map query: {0}")]
    Crop(#[from] CropError),
}

/// Answers a query's payload from `map`: the map of `site` cropped to the query's rectangle at its
/// resolution (0: the map's cell size), with only the layers asked for; `data_stamp_ns` is the newest
/// capture time fused. At the map's own resolution each tile carries the revision last published
/// (`revisions`), so a subscriber can apply the updates after it.
pub fn answer_map_query(
    site: &str,
    map: &ElevationMap,
    revisions: &HashMap<TileKey, u64>,
    data_stamp_ns: i64,
    payload: &[u8],
) -> Result<MapQueryReply, MapQueryError> {
    if payload.is_empty() {
        return Err(MapQueryError::NoPayload);
    }
    let query = MapQuery::decode(payload)?;
    let resolution_m = if query.resolution_m == 0.0 {
        map.spec().cell_size_m
    } else {
        query.resolution_m
    };
    let crop = crop_map(map, &query.bbox, resolution_m)?;
    let tiles = crop
        .tiles
        .iter()
        .map(|(key, tile)| {
            let revision = match crop.spec == map.spec() {
                true => revisions.get(key).copied().unwrap_or(0),
                false => 0,
            };
            let mut msg =
                MapTile::from_tile(site, ELEVATION_LAYER, *key, crop.spec, tile, revision);
            msg.retain_layers(&query.layers);
            msg
        })
        .collect();
    Ok(MapQueryReply {
        site: site.to_string(),
        bbox: query.bbox,
        resolution_m: crop.spec.cell_size_m,
        data_stamp_ns,
        tiles,
    })
}

/// The counters of the queryable, reported as Health gauges.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct MapQueryStats {
    /// Queries answered with a reply.
    pub answered: u64,
    /// Queries answered with an error reply.
    pub errors: u64,
}

/// The hub's map as a query sees it: the map, the revision last published of each tile, and the newest
/// capture time fused.
pub(crate) struct MapView<'a> {
    pub map: &'a ElevationMap,
    pub revisions: &'a HashMap<TileKey, u64>,
    pub data_stamp_ns: i64,
}

impl MapQueryStats {
    /// Answers `query` on `key` (the hub's query key) from `view`, or sends an error reply. A failure to
    /// send (the querier gone) is logged, never an error of the hub.
    pub(crate) async fn answer(
        &mut self,
        bus: &Bus,
        key: &str,
        site: &str,
        view: MapView<'_>,
        query: &Query,
    ) {
        let MapView {
            map,
            revisions,
            data_stamp_ns,
        } = view;
        let payload = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        let sent = match answer_map_query(site, map, revisions, data_stamp_ns, &payload) {
            Ok(reply) => {
                self.answered += 1;
                tracing::debug!(tiles = reply.tiles.len(), "map query answered");
                bus.reply(query, key, &reply).await.map(|_| ())
            }
            Err(reason) => {
                self.errors += 1;
                tracing::warn!("map query refused: {reason}");
                bus.reply_err(query, &reason.to_string()).await
            }
        };
        if let Err(reason) = sent {
            tracing::warn!("cannot send map query reply: {reason}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sitetwin_core::elevation::{FusionConfig, ScanFrame, SiteRect};
    use sitetwin_core::grid::GridSpec;
    use sitetwin_proto::msg::{LayerData, MapLayer};

    #[test]
    fn a_query_is_answered_with_the_layers_asked_for_and_bad_ones_are_typed_errors() {
        let mut map = ElevationMap::new(GridSpec::default(), &FusionConfig::default());
        let source = map.source_id("mast").expect("first source");
        let points = [[1.02f32, 1.02, 0.5], [3.0, 3.0, 0.7]];
        let frame = ScanFrame::new(&points, [2.0, 2.0, 10.0], 5, source);
        map.insert_frame(&frame).expect("valid frame");
        let query = MapQuery {
            bbox: SiteRect {
                min_x_m: 0.0,
                min_y_m: 0.0,
                max_x_m: 2.0,
                max_y_m: 2.0,
            },
            layers: vec![MapLayer::Elevation],
            resolution_m: 0.0,
        };
        let reply =
            answer_map_query("s", &map, &HashMap::new(), 5, &query.encode()).expect("answered");
        assert_eq!((reply.resolution_m, reply.tiles.len()), (0.05, 1));
        let tile = &reply.tiles[0];
        assert_eq!(tile.layers.len(), 1);
        let heights = match tile.layer("height_m") {
            Some(LayerData::F32(v)) => v.iter().filter(|h| h.is_finite()).copied().collect(),
            _ => Vec::new(),
        };
        assert_eq!(heights, [0.5], "only the point inside the rectangle");

        assert_eq!(
            answer_map_query("s", &map, &HashMap::new(), 5, &[]),
            Err(MapQueryError::NoPayload)
        );
        let garbage = answer_map_query("s", &map, &HashMap::new(), 5, &[0xff, 0x01]);
        assert!(
            matches!(garbage, Err(MapQueryError::Decode(_))),
            "{garbage:?}"
        );
        let coarse = MapQuery {
            resolution_m: 0.07,
            ..query
        };
        let err = answer_map_query("s", &map, &HashMap::new(), 5, &coarse.encode());
        assert!(
            matches!(
                err,
                Err(MapQueryError::Crop(CropError::BadResolution { .. }))
            ),
            "{err:?}"
        );
    }
}
