//! Analytics' copy of the hub's map from its compact updates (schema 1.10) on `hub/map/surface/*`.
//!
//! Each update is applied to a [`MapReplica`]; the tile it completes goes on to grading and coverage
//! whole. An update on a revision this copy never held (analytics started after the hub, or the group
//! had no subscriber for a while) asks the hub's region query for that tile at the map's resolution;
//! the reply carries the tile's revision, so the updates after it apply. Queries run on their own task
//! and report back by channel: the service loop never waits on the hub while the hub may wait on it.

use sitetwin_bus::{Bus, Reply};
use sitetwin_core::elevation::SiteRect;
use sitetwin_core::grid::TileKey;
use sitetwin_proto::keys;
use sitetwin_proto::msg::{
    Applied, MapGroup, MapLayer, MapQuery, MapQueryReply, MapReplica, MapTile,
};
use std::collections::HashSet;
use std::time::Duration;
use tokio::sync::mpsc;

/// The layer group analytics follows.
pub const GROUP: MapGroup = MapGroup::Surface;
const QUERY_TIMEOUT: Duration = Duration::from_secs(10);

/// What a base query brought back.
pub struct BaseReply {
    key: TileKey,
    reply: Result<MapQueryReply, String>,
}

/// The replica, the tiles whose base was asked for, and the channel the answers come back on.
pub struct MapFeed {
    replica: MapReplica,
    pending: HashSet<TileKey>,
    tx: mpsc::UnboundedSender<BaseReply>,
    /// Base queries sent.
    pub base_queries: u64,
    /// Base queries that failed (no reply, an error reply, an undecodable one).
    pub base_query_errors: u64,
}

impl MapFeed {
    /// An empty feed, and where its base replies arrive (the service selects on it).
    pub fn new() -> (Self, mpsc::UnboundedReceiver<BaseReply>) {
        let (tx, rx) = mpsc::unbounded_channel();
        let feed = Self {
            replica: MapReplica::default(),
            pending: HashSet::new(),
            tx,
            base_queries: 0,
            base_query_errors: 0,
        };
        (feed, rx)
    }

    /// Applies an update; returns the whole tile it changed, or `None` (stale, or its base asked for).
    pub fn on_update(&mut self, bus: &Bus, site: &str, update: &MapTile) -> Option<MapTile> {
        match self.replica.apply(update) {
            Applied::Taken => self.replica.get(update.key).cloned(),
            Applied::Stale => None,
            Applied::NeedsBase { held, base } => {
                if self.pending.insert(update.key) {
                    tracing::debug!(key = ?update.key, held, base, "asking the hub for a tile's base");
                    self.ask_base(bus, site, update);
                }
                None
            }
        }
    }

    /// Applies a base reply; returns the tiles it brought.
    pub fn on_base(&mut self, base: BaseReply) -> Vec<MapTile> {
        self.pending.remove(&base.key);
        match base.reply {
            Ok(reply) => {
                let mut taken = Vec::new();
                for t in reply.tiles.iter().filter(|t| t.key == base.key) {
                    if self.replica.apply(t) == Applied::Taken {
                        taken.extend(self.replica.get(t.key).cloned());
                    }
                }
                taken
            }
            Err(reason) => {
                self.base_query_errors += 1;
                tracing::warn!(key = ?base.key, "no base for a map tile: {reason}");
                Vec::new()
            }
        }
    }

    fn ask_base(&mut self, bus: &Bus, site: &str, update: &MapTile) {
        self.base_queries += 1;
        let size_m = update.spec.cell_size_m * f64::from(update.spec.tile_cells);
        let (x, y) = (
            f64::from(update.key.ix) * size_m,
            f64::from(update.key.iy) * size_m,
        );
        let query = MapQuery {
            bbox: SiteRect {
                min_x_m: x,
                min_y_m: y,
                max_x_m: x + size_m,
                max_y_m: y + size_m,
            },
            layers: GROUP
                .layers()
                .iter()
                .filter_map(|name| MapLayer::parse(name))
                .collect(),
            resolution_m: 0.0,
        };
        let (bus, tx, key) = (bus.clone(), self.tx.clone(), update.key);
        let query_key = keys::hub_map_query(site);
        tokio::spawn(async move {
            let reply = match query_key {
                Err(e) => Err(e.to_string()),
                Ok(k) => match bus
                    .get::<MapQuery, MapQueryReply>(&k, &query, QUERY_TIMEOUT)
                    .await
                {
                    Err(e) => Err(e.to_string()),
                    Ok(replies) => match replies.into_iter().next() {
                        Some(Reply::Ok(r)) => Ok(r),
                        Some(Reply::Err(m)) | Some(Reply::Undecodable(m)) => Err(m),
                        None => Err("no reply within the timeout".into()),
                    },
                },
            };
            let _ = tx.send(BaseReply { key, reply });
        });
    }
}
