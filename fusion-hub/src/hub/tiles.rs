//! The hub's map updates (schema 1.10, encodings of 1.11): per tile and layer group, the cells that
//! changed since the group's previous publication of the tile, quantised, on `hub/map/<group>/<ix>_<iy>`.
//!
//! Each group is paced on its own (`[map_updates]`: viewers want heights often, analyses can take the
//! rest less often, coalesced): its changed cells accumulate per tile until the tile is due, at most
//! once per interval of capture time, or within `change_interval_ms` where a terrain change reset a
//! cell (the surface moved: an analysis wants that soon, and the refinement of the rest can wait). Each
//! tile has its own phase in the interval (from its key), so a group's updates spread evenly over the
//! interval instead of all tiles going out at once: an analysis that evaluates more often than the
//! interval sees a share of the tiles fresh every time. A group's update is encoded and put only while
//! a subscriber matches its tile's key, so the map costs the wire what its readers read. Revisions count
//! per tile across groups: a group's update applies on the revision of that group's previous update of
//! the tile.

use super::overview::OverviewStream;
use super::HubError;
use crate::config::MapUpdatesConfig;
use sitetwin_bus::{Bus, Qos, TypedPublisher};
use sitetwin_core::elevation::ElevationMap;
use sitetwin_core::grid::{bit_indexes, TileKey};
use sitetwin_proto::keys;
use sitetwin_proto::msg::{MapGroup, MapTile};
use std::collections::hash_map::Entry;
use std::collections::{BTreeMap, HashMap};
use std::time::{Duration, Instant};

/// A tile publisher declared this recently may not know its subscribers yet (the router's answer to its
/// interest is on the way, slowly on a loaded machine): it puts while its group's probe, declared at start,
/// has a subscriber. (An update nobody got only costs a subscriber a region query.)
pub(crate) const MATCHING_GRACE: Duration = Duration::from_secs(10);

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

/// One group's pending changes of one tile: the cells changed since its last publication.
struct GroupTile {
    changed: Vec<u64>,
    /// List every observed cell on the empty tile next time (first publication, link back, restore).
    full: bool,
    /// Capture time at which the tile goes out: its next slot ([`next_slot_ns`]) after it changed.
    due_ns: i64,
    /// When it changed first since its last publication: it goes out an interval of wall time later at
    /// the latest (capture time may stall, or run slower than the wall).
    since: Instant,
}

/// One group's pacing and tiles.
struct Group {
    interval_ns: i64,
    /// A tile with a terrain change goes out within this (at most `interval_ns`).
    change_interval_ns: i64,
    pending: BTreeMap<TileKey, GroupTile>,
    published: HashMap<TileKey, u64>,
    probe: Option<TypedPublisher<MapTile>>,
}

/// The first capture time after `now_ns` at which tile `key` may go out: the slots of a tile are
/// `interval_ns` apart, at a phase in the interval that a hash of its key fixes.
pub(crate) fn next_slot_ns(key: TileKey, now_ns: i64, interval_ns: i64) -> i64 {
    if interval_ns <= 0 {
        return now_ns;
    }
    // splitmix64's finaliser on the packed key: neighbouring tiles get unrelated phases.
    let mut z = (u64::from(key.ix as u32) << 32 | u64::from(key.iy as u32))
        .wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    let interval = i128::from(interval_ns);
    let phase = i128::from(z % interval_ns as u64);
    let now = i128::from(now_ns);
    let slot = now - (now - phase).rem_euclid(interval) + interval;
    i64::try_from(slot).unwrap_or(i64::MAX)
}

/// Revisions, pacing, publishers and traffic of the map updates.
pub(crate) struct TileStream {
    /// The revision before a tile's first in this run: the hub's start time, s since the Unix epoch, in
    /// the high 32 bits, so a restarted hub publishes above every revision it published before.
    first_revision: u64,
    revisions: HashMap<TileKey, u64>,
    groups: [Group; 3],
    publishers: HashMap<(MapGroup, TileKey), (TypedPublisher<MapTile>, Instant)>,
    /// Tile revisions published (a tile published by two groups at once counts once).
    pub revisions_published: u64,
    /// Traffic per group, in [`MapGroup::FINE`] order.
    traffic: [GroupTraffic; 3],
    overview: OverviewStream,
}

impl TileStream {
    /// Map updates paced by `config`.
    pub fn new(config: &MapUpdatesConfig) -> Self {
        let start_s = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let ns = |ms: u64| i64::try_from(ms.saturating_mul(1_000_000)).unwrap_or(i64::MAX);
        let group = |interval_ms: u64| Group {
            interval_ns: ns(interval_ms),
            change_interval_ns: ns(interval_ms.min(config.change_interval_ms)),
            pending: BTreeMap::new(),
            published: HashMap::new(),
            probe: None,
        };
        Self {
            first_revision: start_s << 32,
            revisions: HashMap::new(),
            groups: [
                group(config.elevation_interval_ms),
                group(config.surface_interval_ms),
                group(config.detail_interval_ms),
            ],
            publishers: HashMap::new(),
            revisions_published: 0,
            traffic: [GroupTraffic::default(); 3],
            overview: OverviewStream::new(
                config.overview_cell_m,
                config.overview_interval_ms,
                start_s << 32,
            ),
        }
    }

    /// Declares each group's probe (at start, so it knows its subscribers by the first publication).
    pub async fn declare_probes(&mut self, bus: &Bus, site: &str) -> Result<(), HubError> {
        for (group, state) in MapGroup::FINE.into_iter().zip(&mut self.groups) {
            let key = keys::hub_map_probe(site, group.name())?;
            state.probe = Some(bus.publisher(key, Qos::BULK).await?);
        }
        self.overview.declare_probe(bus, site).await
    }

    /// The newest revision published of every tile (any group).
    pub fn revisions(&self) -> &HashMap<TileKey, u64> {
        &self.revisions
    }

    /// Every group's next update of every tile lists every observed cell on the empty tile (base 0):
    /// after the link came back, a subscriber may have missed updates.
    pub fn resend_all(&mut self, map: &mut ElevationMap) {
        map.mark_all_dirty();
    }

    /// Bytes of every update put.
    pub fn bytes(&self) -> u64 {
        self.traffic().iter().map(|t| t.bytes).sum()
    }

    /// Traffic per group, in [`MapGroup::ALL`] order.
    pub fn traffic(&self) -> [GroupTraffic; 4] {
        let [e, s, d] = self.traffic;
        [e, s, d, self.overview.traffic]
    }

    /// Takes what `map` changed into every group, then publishes the tiles that are due: their slot of
    /// capture time (`newest_ns`) or an interval of wall time since they changed has passed, or `flush`
    /// (shutdown).
    pub async fn publish(
        &mut self,
        bus: &Bus,
        site: &str,
        map: &mut ElevationMap,
        newest_ns: i64,
        flush: bool,
    ) -> Result<(), HubError> {
        let words = (map.spec().tile_cells as usize).pow(2).div_ceil(64);
        for change in map.take_changed() {
            let (key, changed) = (change.key, change.cells);
            self.overview.changed(map, key, newest_ns);
            for group in &mut self.groups {
                // Never published to anyone (or not since a skip): whole on the empty tile.
                let first = !group.published.contains_key(&key);
                let interval_ns = group.interval_ns;
                let t = group.pending.entry(key).or_insert_with(|| GroupTile {
                    changed: Vec::new(),
                    full: false,
                    due_ns: next_slot_ns(key, newest_ns, interval_ns),
                    since: Instant::now(),
                });
                if change.terrain_changed {
                    let soon = next_slot_ns(key, newest_ns, group.change_interval_ns);
                    t.due_ns = t.due_ns.min(soon);
                }
                t.changed.resize(words, 0);
                t.full |= first || changed.is_empty();
                for c in &changed {
                    t.changed[*c as usize / 64] |= 1 << (c % 64);
                }
            }
        }
        let mut bumped: HashMap<TileKey, u64> = HashMap::new();
        for (g, group) in MapGroup::FINE.into_iter().enumerate() {
            let interval = self.groups[g].interval_ns;
            let due: Vec<TileKey> = self.groups[g]
                .pending
                .iter()
                .filter(|(_, t)| {
                    flush
                        || newest_ns >= t.due_ns
                        || t.since.elapsed().as_nanos() >= interval as u128
                })
                .map(|(key, _)| *key)
                .collect();
            if due.is_empty() {
                continue;
            }
            let probed = match &self.groups[g].probe {
                Some(p) => p.has_subscribers().await,
                None => false,
            };
            let tiles: Vec<_> = due
                .into_iter()
                .filter_map(|key| Some((key, self.groups[g].pending.remove(&key)?)))
                .collect();
            for (key, t) in tiles {
                let Some(tile) = map.export_tile(key) else {
                    continue;
                };
                let revision = *bumped.entry(key).or_insert_with(|| {
                    let r = self.revisions.entry(key).or_insert(self.first_revision);
                    *r += 1;
                    self.revisions_published += 1;
                    *r
                });
                let previous = self.groups[g].published.get(&key).copied();
                let (base, cells) = match (t.full, previous) {
                    (false, Some(base)) => (base, bit_indexes(&t.changed)),
                    _ => {
                        let observed =
                            (0..tile.count.len() as u32).filter(|&c| tile.count[c as usize] > 0);
                        (0, observed.collect())
                    }
                };
                let (publisher, declared) = match self.publishers.entry((group, key)) {
                    Entry::Occupied(e) => e.into_mut(),
                    Entry::Vacant(v) => {
                        let tile_key = keys::hub_map_tile(site, group.name(), key)?;
                        v.insert((bus.publisher(tile_key, Qos::BULK).await?, Instant::now()))
                    }
                };
                let young = declared.elapsed() <= MATCHING_GRACE;
                if !(publisher.has_subscribers().await || (young && probed)) {
                    // Nobody got it: the group's next update of the tile lists it whole (base 0).
                    self.groups[g].published.remove(&key);
                    self.traffic[g].skipped += 1;
                    continue;
                }
                self.groups[g].published.insert(key, revision);
                let spec = map.spec();
                let msg = MapTile::update(site, group, key, spec, &tile, &cells, base, revision);
                let bytes = publisher.put(&msg).await?;
                let traffic = &mut self.traffic[g];
                traffic.messages += 1;
                traffic.bytes += bytes as u64;
                traffic.cells += cells.len() as u64;
            }
        }
        self.overview
            .publish(bus, site, map, newest_ns, flush)
            .await
    }

    /// Health gauges: bytes, messages and skipped updates per group.
    pub fn gauges(&self) -> Vec<(String, f64)> {
        let mut out = vec![("map_update_bytes".to_string(), self.bytes() as f64)];
        for (group, t) in MapGroup::ALL.into_iter().zip(&self.traffic()) {
            let name = group.name();
            out.push((format!("map_update_bytes_{name}"), t.bytes as f64));
            out.push((format!("map_update_messages_{name}"), t.messages as f64));
            out.push((format!("map_updates_skipped_{name}"), t.skipped as f64));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tile_goes_out_once_per_interval_at_its_own_phase_and_tiles_spread_over_the_interval() {
        let interval = 10_000_000_000i64;
        let key = TileKey { ix: -3, iy: 7 };
        let first = next_slot_ns(key, 123_456_789, interval);
        assert!(first > 123_456_789 && first <= 123_456_789 + interval);
        // Asked again from its slot (just published) or anywhere before the next: the next slot.
        assert_eq!(next_slot_ns(key, first, interval), first + interval);
        assert_eq!(
            next_slot_ns(key, first + interval - 1, interval),
            first + interval
        );
        assert_eq!(
            next_slot_ns(key, first - 12 * interval, interval),
            first - 11 * interval
        );
        // 400 tiles over ten tenths of the interval: none holds more than twice its share.
        let mut per_tenth = [0u32; 10];
        for ix in -10..10 {
            for iy in -10..10 {
                let slot = next_slot_ns(TileKey { ix, iy }, 0, interval);
                per_tenth[(slot * 10 / interval).clamp(0, 9) as usize] += 1;
            }
        }
        assert!(
            per_tenth.iter().all(|&n| (20..=80).contains(&n)),
            "{per_tenth:?}"
        );
        assert_eq!(next_slot_ns(key, 5, 0), 5);
        assert!(next_slot_ns(key, i64::MAX - 3, i64::MAX) > 0);
    }
}
