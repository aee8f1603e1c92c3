//! The coarse overview of the map for dashboards and WAN links (`hub/map/overview/<ix>_<iy>`): the map
//! resampled to `[map_updates] overview_cell_m` cells (0.5 m) as the region query resamples it — per
//! coarse cell the inverse-variance weighted mean height of its map cells (`core::elevation::crop_map`)
//! — in tiles of the map's tile edge in coarse cells (64 × 0.5 m = 32 m).
//!
//! A coarse tile goes out when a map tile in it changed, at most once per `overview_interval_ms` of
//! capture time, at its own phase of the interval. Each update lists every observed coarse cell of the
//! tile (`base_revision` 0), so it stands alone: a subscriber over a link that drops messages needs no
//! base and never asks the region query again; one that joins late asks it once (at the overview's
//! resolution) for the tiles that do not change. Put only while a subscriber matches.

use super::tiles::{next_slot_ns, GroupTraffic, MATCHING_GRACE};
use super::HubError;
use sitetwin_bus::{Bus, Qos, TypedPublisher};
use sitetwin_core::elevation::crop::resample_factor;
use sitetwin_core::elevation::{crop_map, ElevationMap, SiteRect};
use sitetwin_core::grid::TileKey;
use sitetwin_proto::keys;
use sitetwin_proto::msg::{MapGroup, MapTile};
use std::collections::{BTreeMap, HashMap};
use std::time::Instant;

/// The overview's pacing, publishers and traffic.
pub(crate) struct OverviewStream {
    cell_m: f64,
    interval_ns: i64,
    /// Coarse tiles with a changed map tile, and the capture time they are due at.
    pending: BTreeMap<TileKey, i64>,
    revisions: HashMap<TileKey, u64>,
    first_revision: u64,
    publishers: HashMap<TileKey, (TypedPublisher<MapTile>, Instant)>,
    probe: Option<TypedPublisher<MapTile>>,
    /// What went out.
    pub traffic: GroupTraffic,
}

impl OverviewStream {
    /// An overview of `cell_m` cells every `interval_ms`; revisions start above `first_revision`.
    pub fn new(cell_m: f64, interval_ms: u64, first_revision: u64) -> Self {
        Self {
            cell_m,
            interval_ns: i64::try_from(interval_ms.saturating_mul(1_000_000)).unwrap_or(i64::MAX),
            pending: BTreeMap::new(),
            revisions: HashMap::new(),
            first_revision,
            publishers: HashMap::new(),
            probe: None,
            traffic: GroupTraffic::default(),
        }
    }

    /// Declares the overview's probe (at start, so it knows its subscribers by the first publication).
    pub async fn declare_probe(&mut self, bus: &Bus, site: &str) -> Result<(), HubError> {
        let key = keys::hub_map_probe(site, MapGroup::Overview.name())?;
        self.probe = Some(bus.publisher(key, Qos::BULK).await?);
        Ok(())
    }

    /// Notes that map tile `key` of `map` changed at capture time `newest_ns`.
    pub fn changed(&mut self, map: &ElevationMap, key: TileKey, newest_ns: i64) {
        let Ok(k) = resample_factor(map.spec().cell_size_m, self.cell_m) else {
            return;
        };
        let k = i32::try_from(k).unwrap_or(i32::MAX);
        let coarse = TileKey {
            ix: key.ix.div_euclid(k),
            iy: key.iy.div_euclid(k),
        };
        let interval = self.interval_ns;
        self.pending
            .entry(coarse)
            .or_insert_with(|| next_slot_ns(coarse, newest_ns, interval));
    }

    /// Publishes the coarse tiles that are due at capture time `newest_ns` (all of them on `flush`).
    pub async fn publish(
        &mut self,
        bus: &Bus,
        site: &str,
        map: &ElevationMap,
        newest_ns: i64,
        flush: bool,
    ) -> Result<(), HubError> {
        let due: Vec<TileKey> = self
            .pending
            .iter()
            .filter(|(_, &due)| flush || newest_ns >= due)
            .map(|(key, _)| *key)
            .collect();
        if due.is_empty() {
            return Ok(());
        }
        let probed = match &self.probe {
            Some(p) => p.has_subscribers().await,
            None => false,
        };
        for key in due {
            self.pending.remove(&key);
            let (publisher, declared) = match self.publishers.entry(key) {
                std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
                std::collections::hash_map::Entry::Vacant(v) => {
                    let tile_key = keys::hub_map_tile(site, MapGroup::Overview.name(), key)?;
                    v.insert((bus.publisher(tile_key, Qos::BULK).await?, Instant::now()))
                }
            };
            let young = declared.elapsed() <= MATCHING_GRACE;
            if !(publisher.has_subscribers().await || (young && probed)) {
                self.traffic.skipped += 1;
                continue;
            }
            let Some(msg) = overview_tile(site, map, key, self.cell_m, {
                let r = self.revisions.entry(key).or_insert(self.first_revision);
                *r += 1;
                *r
            }) else {
                continue;
            };
            let cells = msg.delta.as_ref().map_or(0, |d| d.cells.len());
            let bytes = publisher.put(&msg).await?;
            self.traffic.messages += 1;
            self.traffic.bytes += bytes as u64;
            self.traffic.cells += cells as u64;
        }
        Ok(())
    }
}

/// Coarse tile `key` of `map` at `cell_m` as an overview update listing every observed coarse cell
/// (`None`: nothing observed in it, or a cell the map's cannot be resampled to).
fn overview_tile(
    site: &str,
    map: &ElevationMap,
    key: TileKey,
    cell_m: f64,
    revision: u64,
) -> Option<MapTile> {
    let edge_m = cell_m * f64::from(map.spec().tile_cells);
    let rect = SiteRect {
        min_x_m: f64::from(key.ix) * edge_m,
        min_y_m: f64::from(key.iy) * edge_m,
        max_x_m: f64::from(key.ix + 1) * edge_m,
        max_y_m: f64::from(key.iy + 1) * edge_m,
    };
    let crop = crop_map(map, &rect, cell_m).ok()?;
    let (_, tile) = crop.tiles.iter().find(|(k, _)| *k == key)?;
    let observed: Vec<u32> = (0..tile.count.len() as u32)
        .filter(|&c| tile.count[c as usize] > 0)
        .collect();
    Some(MapTile::update(
        site,
        MapGroup::Overview,
        key,
        crop.spec,
        tile,
        &observed,
        0,
        revision,
    ))
}
