//! The hub's map updates (schema 1.10): per tile and layer group, the cells that changed since the
//! tile's previous revision, quantised, on `hub/map/<group>/<ix>_<iy>`. A group's update is encoded and
//! put only while a subscriber matches its tile's key, so the map costs the wire what its readers read.

use super::HubError;
use sitetwin_bus::{Bus, Qos, TypedPublisher};
use sitetwin_core::elevation::ElevationMap;
use sitetwin_core::grid::TileKey;
use sitetwin_proto::keys;
use sitetwin_proto::msg::{MapGroup, MapTile};
use std::collections::HashMap;
use std::time::{Duration, Instant};

/// A publisher declared this recently may not know its subscribers yet (the router's answer to its
/// interest is on the way): it puts regardless.
const MATCHING_GRACE: Duration = Duration::from_secs(2);

/// What went out per group.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GroupTraffic {
    /// Update messages put.
    pub messages: u64,
    /// Their encoded bytes.
    pub bytes: u64,
    /// Cells they listed.
    pub cells: u64,
    /// Updates not encoded because no subscriber matched.
    pub skipped: u64,
}

/// Revisions, publishers and traffic of the map updates.
#[derive(Default)]
pub(crate) struct TileStream {
    revisions: HashMap<TileKey, u64>,
    publishers: HashMap<(MapGroup, TileKey), (TypedPublisher<MapTile>, Instant)>,
    resend_all: bool,
    /// Tile revisions published.
    pub revisions_published: u64,
    /// Traffic per group, in [`MapGroup::ALL`] order.
    pub traffic: [GroupTraffic; 3],
}

impl TileStream {
    /// Every revision published, by tile.
    pub fn revisions(&self) -> &HashMap<TileKey, u64> {
        &self.revisions
    }

    /// The next publication lists every observed cell of every tile on the empty tile (base 0): after
    /// the link came back, a subscriber may have missed updates.
    pub fn resend_all(&mut self, map: &mut ElevationMap) {
        self.resend_all = true;
        map.mark_all_dirty();
    }

    /// Bytes of every update put.
    pub fn bytes(&self) -> u64 {
        self.traffic.iter().map(|t| t.bytes).sum()
    }

    /// Publishes the tiles `map` changed since the last call.
    pub async fn publish(
        &mut self,
        bus: &Bus,
        site: &str,
        map: &mut ElevationMap,
    ) -> Result<(), HubError> {
        let resend_all = std::mem::take(&mut self.resend_all);
        for (key, changed) in map.take_changed() {
            let Some(tile) = map.export_tile(key) else {
                continue;
            };
            let revision = self.revisions.entry(key).or_insert(0);
            let base = *revision;
            *revision += 1;
            let revision = *revision;
            self.revisions_published += 1;
            let (base, cells) = if resend_all || base == 0 || changed.is_empty() {
                let observed = (0..tile.count.len() as u32).filter(|&c| tile.count[c as usize] > 0);
                (0, observed.collect::<Vec<u32>>())
            } else {
                (base, changed)
            };
            for (g, group) in MapGroup::ALL.into_iter().enumerate() {
                let (publisher, declared) = match self.publishers.entry((group, key)) {
                    std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
                    std::collections::hash_map::Entry::Vacant(v) => {
                        let tile_key = keys::hub_map_tile(site, group.name(), key)?;
                        let p = bus.publisher(tile_key, Qos::BULK).await?;
                        v.insert((p, Instant::now()))
                    }
                };
                if declared.elapsed() > MATCHING_GRACE && !publisher.has_subscribers().await {
                    self.traffic[g].skipped += 1;
                    continue;
                }
                let msg =
                    MapTile::update(site, group, key, map.spec(), &tile, &cells, base, revision);
                let bytes = publisher.put(&msg).await?;
                let t = &mut self.traffic[g];
                t.messages += 1;
                t.bytes += bytes as u64;
                t.cells += cells.len() as u64;
            }
        }
        Ok(())
    }

    /// Health gauges: bytes and messages per group.
    pub fn gauges(&self) -> Vec<(String, f64)> {
        let mut out = vec![("map_update_bytes".to_string(), self.bytes() as f64)];
        for (group, t) in MapGroup::ALL.into_iter().zip(&self.traffic) {
            let name = group.name();
            out.push((format!("map_update_bytes_{name}"), t.bytes as f64));
            out.push((format!("map_update_messages_{name}"), t.messages as f64));
            out.push((format!("map_updates_skipped_{name}"), t.skipped as f64));
        }
        out
    }
}
