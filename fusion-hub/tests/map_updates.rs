//! The hub's compact map updates over real Zenoh sessions on loopback: a subscriber that follows
//! `hub/map/surface/*` from the start and one that joins halfway (and asks the region query for each
//! tile's base) both rebuild the map the hub ends with, cell for cell within the quantisation — heights
//! to 0.5 mm, variances to half a log step (2^(1/32)), counts and times exactly — and the updates
//! weigh a fraction of the full tiles they replace; a terrain change goes out within the change interval
//! while refinement waits for its tile's slot; and the coarse overview holds whole tiles equal to the
//! region query at its resolution.

mod common;
use common::{free_port, wait_until};

use sitetwin_bus::{Bus, Qos, Reply, ZenohConfig};
use sitetwin_core::elevation::SiteRect;
use sitetwin_core::grid::TileKey;
use sitetwin_core::{Iso3, PointCloud};
use sitetwin_fusion_hub::{FusionHub, HubConfig, MapUpdatesConfig};
use sitetwin_proto::codec::CodecSpec;
use sitetwin_proto::keys::{self, EdgeTopic};
use sitetwin_proto::msg::{
    Applied, CloudFrame, LayerData, MapGroup, MapLayer, MapQuery, MapQueryReply, MapReplica,
    MapTile, LOG2_STEPS,
};
use sitetwin_proto::WireMessage;
use std::time::Duration;

const SITE: &str = "u";
const TIMEOUT: Duration = Duration::from_secs(20);
const FRAMES: u64 = 12;
/// Capture time between frames, ns: more than the publish interval, so every frame is a revision.
const STEP_NS: i64 = 300_000_000;

/// Frame `k`: a 3 m × 3 m patch of points every 2 cm that moves 0.4 m east per frame over a gentle
/// surface that rises 2 mm per frame (so cells seen again change), from a sensor 10 m above.
fn frame(k: u64) -> CloudFrame {
    let x0 = 0.4 * k as f64;
    let mut xyz = Vec::new();
    for j in 0..150 {
        for i in 0..150 {
            let (x, y) = (
                x0 + 0.02 * f64::from(i) + 0.007,
                0.02 * f64::from(j) + 0.013,
            );
            let z = 0.3 + 0.05 * (x * 0.7).sin() + 0.03 * y + 0.002 * k as f64;
            xyz.push([(x - 2.0) as f32, (y - 2.0) as f32, (z - 10.0) as f32]);
        }
    }
    let codec = CodecSpec {
        resolution_m: 0.001,
        ..CodecSpec::default()
    };
    let stamp = 1_700_000_000_000_000_000 + k as i64 * STEP_NS;
    CloudFrame::with_cloud(
        SITE,
        "mast",
        "l",
        k,
        stamp,
        &PointCloud::from_xyz(xyz),
        codec,
        Some(Iso3::translation(2.0, 2.0, 10.0)),
    )
    .expect("a valid frame")
}

/// Applies every update waiting on `sub` to `replica`; returns the tiles needing a base.
fn drain(
    sub: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    replica: &mut MapReplica,
    bytes: &mut usize,
) -> Vec<MapTile> {
    let mut need = Vec::new();
    while let Ok(Some(s)) = sub.try_recv() {
        let payload = s.payload().to_bytes();
        *bytes += payload.len();
        let update = MapTile::decode(&payload).expect("a valid update");
        assert!(update.delta.is_some(), "published tiles are updates");
        if let Applied::NeedsBase { .. } = replica.apply(&update) {
            need.push(update);
        }
    }
    need
}

/// The region query of one tile at the map's resolution, the surface group's layers.
fn tile_query(t: &MapTile) -> MapQuery {
    let s = t.spec.cell_size_m * f64::from(t.spec.tile_cells);
    let (x, y) = (f64::from(t.key.ix) * s, f64::from(t.key.iy) * s);
    MapQuery {
        bbox: SiteRect {
            min_x_m: x,
            min_y_m: y,
            max_x_m: x + s,
            max_y_m: y + s,
        },
        layers: MapGroup::Surface
            .layers()
            .iter()
            .filter_map(|n| MapLayer::parse(n))
            .collect(),
        resolution_m: 0.0,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn subscribers_from_the_start_and_late_rebuild_the_hubs_map_within_the_quantisation(
) -> Result<(), Box<dyn std::error::Error>> {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port(17449));
    let router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
    let hub_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let edge_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let early_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let late_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let group_key = keys::hub_map_group(SITE, MapGroup::Surface.name())?;
    let early = early_bus.subscribe(&group_key).await?;
    let config = HubConfig {
        site: SITE.into(),
        wait_for_subscribers_s: 0.0,
        publish_interval_ms: 100,
        map_updates: MapUpdatesConfig {
            surface_interval_ms: 100,
            ..MapUpdatesConfig::default()
        },
        ..HubConfig::default()
    };
    let hub = FusionHub::new(config, hub_bus.clone());
    let metrics = hub.metrics();
    let (stop, stop_rx) = tokio::sync::watch::channel(false);
    let task = tokio::spawn(hub.run(stop_rx));
    let edge = edge_bus
        .publisher::<CloudFrame>(keys::edge(SITE, "mast", EdgeTopic::Cloud)?, Qos::BULK)
        .await?;
    assert!(edge.wait_for_subscribers(TIMEOUT).await, "hub subscribed");

    let (mut early_map, mut late_map) = (MapReplica::default(), MapReplica::default());
    let (mut early_bytes, mut late_bytes) = (0usize, 0usize);
    let mut late = None;
    let mut base_queries = 0;
    let query_key = keys::hub_map_query(SITE)?;
    for k in 0..FRAMES {
        edge.put(&frame(k)).await?;
        assert!(
            wait_until(TIMEOUT, || metrics.frames("mast") == k + 1).await,
            "frame {k} fused"
        );
        // Past the publish interval of capture time: the next frame publishes this one's tiles.
        tokio::time::sleep(Duration::from_millis(150)).await;
        assert!(drain(&early, &mut early_map, &mut early_bytes).is_empty());
        if k == FRAMES / 2 {
            late = Some(late_bus.subscribe(&group_key).await?);
        }
        if let Some(sub) = &late {
            for update in drain(sub, &mut late_map, &mut late_bytes) {
                base_queries += 1;
                let replies = late_bus
                    .get::<MapQuery, MapQueryReply>(&query_key, &tile_query(&update), TIMEOUT)
                    .await?;
                let Some(Reply::Ok(reply)) = replies.into_iter().next() else {
                    panic!("no reply to the base query of {:?}", update.key);
                };
                for tile in &reply.tiles {
                    assert!(
                        tile.revision > 0,
                        "a native-resolution reply carries its revision"
                    );
                    late_map.apply(tile);
                }
                // The update that needed the base applies now, or the base is already newer.
                let applied = late_map.apply(&update);
                assert!(!matches!(applied, Applied::NeedsBase { .. }), "{applied:?}");
            }
        }
    }
    stop.send(true)?;
    let report = task.await??;
    tokio::time::sleep(Duration::from_millis(300)).await;
    drain(&early, &mut early_map, &mut early_bytes);
    if let Some(sub) = &late {
        assert!(drain(sub, &mut late_map, &mut late_bytes).is_empty());
    }
    assert!(base_queries > 0, "the late subscriber asked for bases");

    // Cell for cell, against the map the hub ended with.
    let spec = report.map.spec();
    let keys: Vec<TileKey> = report.map.tiles().map(|(key, _)| key).collect();
    let step = (0.5 / LOG2_STEPS).exp2() * 1.000_001;
    let mut full_bytes = 0usize;
    for (name, replica) in [("early", &early_map), ("late", &late_map)] {
        let mut cells = 0;
        for &key in &keys {
            let Some(tile) = report.map.export_tile(key) else {
                continue;
            };
            full_bytes += MapTile::from_tile(SITE, "elevation", key, spec, &tile, 1)
                .encode()
                .len();
            let got = replica
                .get(key)
                .unwrap_or_else(|| panic!("{name}: no tile {key:?}"));
            let f32s = |n: &str| match got.layer(n) {
                Some(LayerData::F32(v)) => v.clone(),
                other => panic!("{name}: {n}: {other:?}"),
            };
            let (h, var) = (f32s("height_m"), f32s("variance_m2"));
            let (Some(LayerData::U32(count)), Some(LayerData::I64(last))) =
                (got.layer("count"), got.layer("last_update_ns"))
            else {
                panic!("{name}: count and last_update_ns");
            };
            assert_eq!(count, &tile.count, "{name} {key:?}: counts");
            assert_eq!(last, &tile.last_update_ns, "{name} {key:?}: times");
            for c in (0..tile.count.len()).filter(|&c| tile.count[c] > 0) {
                cells += 1;
                assert!(
                    (h[c] - tile.height_m[c]).abs() <= 0.0005 + 1e-5,
                    "{name} {key:?} cell {c}: {} vs {}",
                    h[c],
                    tile.height_m[c]
                );
                let ratio = f64::from(var[c]) / f64::from(tile.variance_m2[c]);
                assert!(
                    ratio <= step && ratio * step >= 1.0,
                    "{name}: variance ratio {ratio}"
                );
            }
        }
        assert!(cells > 8_000, "{name}: {cells} cells compared");
    }
    // What the hub counts as put is what a subscriber from the start received.
    let surface = report.map_updates[1];
    assert_eq!(surface.bytes as usize, early_bytes);
    // Every revision as a full tile of all layers would have cost far more than the updates did.
    let full_per_revision = full_bytes as f64 / 2.0 / keys.len() as f64;
    let updates_per_tile = report.tiles_published as f64 / keys.len() as f64;
    let ratio = early_bytes as f64 / (full_per_revision * updates_per_tile * keys.len() as f64);
    eprintln!(
        "surface updates: {early_bytes} B for {} revisions of {} tiles; as full tiles ≈ {:.0} B ({ratio:.3}×)",
        report.tiles_published,
        keys.len(),
        full_per_revision * updates_per_tile * keys.len() as f64
    );
    assert!(ratio < 0.5, "updates at {ratio:.3}× of full tiles");
    for bus in [&hub_bus, &edge_bus, &early_bus, &late_bus, &router] {
        bus.close().await?;
    }
    Ok(())
}

/// A router on loopback, a hub with `map_updates` (publishing every 50 ms), an edge publisher of source
/// `mast` the hub subscribes to, and a subscriber to `group`'s tiles declared before the hub starts.
struct Site {
    router: Bus,
    buses: [Bus; 3],
    edge: sitetwin_bus::TypedPublisher<CloudFrame>,
    sub: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    metrics: std::sync::Arc<sitetwin_fusion_hub::HubMetrics>,
    stop: tokio::sync::watch::Sender<bool>,
    task: Option<
        tokio::task::JoinHandle<
            Result<sitetwin_fusion_hub::HubReport, sitetwin_fusion_hub::HubError>,
        >,
    >,
}

type TestResult<T> = Result<T, Box<dyn std::error::Error>>;

impl Site {
    async fn start(port: u16, group: MapGroup, map_updates: MapUpdatesConfig) -> TestResult<Self> {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port(port));
        let router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
        let client = ZenohConfig::client_of(&endpoint);
        let (hub_bus, edge_bus, sub_bus) = (
            Bus::open(&client).await?,
            Bus::open(&client).await?,
            Bus::open(&client).await?,
        );
        let sub = sub_bus
            .subscribe(&keys::hub_map_group(SITE, group.name())?)
            .await?;
        let config = HubConfig {
            site: SITE.into(),
            wait_for_subscribers_s: 0.0,
            publish_interval_ms: 50,
            map_updates,
            ..HubConfig::default()
        };
        let hub = FusionHub::new(config, hub_bus.clone());
        let metrics = hub.metrics();
        let (stop, stop_rx) = tokio::sync::watch::channel(false);
        let task = tokio::spawn(hub.run(stop_rx));
        let edge = edge_bus
            .publisher::<CloudFrame>(keys::edge(SITE, "mast", EdgeTopic::Cloud)?, Qos::BULK)
            .await?;
        assert!(edge.wait_for_subscribers(TIMEOUT).await, "hub subscribed");
        Ok(Self {
            router,
            buses: [hub_bus, edge_bus, sub_bus],
            edge,
            sub,
            metrics,
            stop,
            task: Some(task),
        })
    }

    /// Stops the hub; its report.
    async fn stop_hub(&mut self) -> TestResult<sitetwin_fusion_hub::HubReport> {
        self.stop.send(true)?;
        let task = self.task.take().ok_or("the hub was stopped already")?;
        Ok(task.await??)
    }

    /// Closes every session.
    async fn close(self) -> TestResult<()> {
        for bus in self.buses.iter().chain([&self.router]) {
            bus.close().await?;
        }
        Ok(())
    }

    /// Stops the hub and closes every session.
    async fn stop(mut self) -> TestResult<()> {
        self.stop_hub().await?;
        self.close().await
    }
}

/// The updates waiting on `sub`.
fn updates(
    sub: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
) -> Vec<MapTile> {
    let mut out = Vec::new();
    while let Ok(Some(s)) = sub.try_recv() {
        out.push(MapTile::decode(&s.payload().to_bytes()).expect("a valid update"));
    }
    out
}

/// Frame `seq` at `stamp_ns`: a 1 m square of points every 2 cm at height `z_m`, from a sensor 10 m above.
fn flat(seq: u64, stamp_ns: i64, z_m: f64) -> CloudFrame {
    let mut xyz = Vec::new();
    for j in 0..50 {
        for i in 0..50 {
            let (x, y) = (0.02 * f64::from(i) + 0.011, 0.02 * f64::from(j) + 0.013);
            xyz.push([(x - 0.5) as f32, (y - 0.5) as f32, (z_m - 10.0) as f32]);
        }
    }
    let codec = CodecSpec {
        resolution_m: 0.001,
        ..CodecSpec::default()
    };
    CloudFrame::with_cloud(
        SITE,
        "mast",
        "l",
        seq,
        stamp_ns,
        &PointCloud::from_xyz(xyz),
        codec,
        Some(Iso3::translation(0.5, 0.5, 10.0)),
    )
    .expect("a valid frame")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_terrain_change_goes_out_within_the_change_interval_and_refinement_waits_for_its_slot(
) -> Result<(), Box<dyn std::error::Error>> {
    let site = Site::start(
        17459,
        MapGroup::Surface,
        MapUpdatesConfig {
            surface_interval_ms: 60_000,
            change_interval_ms: 500,
            ..MapUpdatesConfig::default()
        },
    )
    .await?;
    let (edge, sub, metrics) = (&site.edge, &site.sub, &site.metrics);
    let t0 = 1_700_000_000_000_000_000i64;
    let s = 1_000_000_000i64;
    let mut seq = 0;
    let mut send = |stamp_ns: i64, z_m: f64| {
        let frame = flat(seq, stamp_ns, z_m);
        seq += 1;
        (frame, seq)
    };
    // The ground, then a frame past the tile's first slot (at most 60 s of capture time later).
    for (stamp, z) in [(t0, 0.3), (t0 + 61 * s, 0.3)] {
        let (frame, n) = send(stamp, z);
        edge.put(&frame).await?;
        assert!(wait_until(TIMEOUT, || metrics.frames("mast") == n).await);
        tokio::time::sleep(Duration::from_millis(300)).await;
    }
    let first = updates(sub);
    assert!(
        !first.is_empty(),
        "the first slot passed: the tile went out"
    );
    // Refinement for 3 s of capture time: the tile waits for its next slot (60 s after its first).
    for k in 1..=3 {
        let (frame, n) = send(t0 + (61 + k) * s, 0.3);
        edge.put(&frame).await?;
        assert!(wait_until(TIMEOUT, || metrics.frames("mast") == n).await);
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(updates(sub).len(), 0, "refinement waits for the slot");
    // The ground drops 0.3 m (digging) over a second: a terrain change, out within 0.5 s of capture time.
    for k in 0..5 {
        let (frame, n) = send(t0 + 65 * s + k * s / 4, 0.0);
        edge.put(&frame).await?;
        assert!(wait_until(TIMEOUT, || metrics.frames("mast") == n).await);
    }
    let (frame, n) = send(t0 + 67 * s, 0.0);
    edge.put(&frame).await?;
    assert!(wait_until(TIMEOUT, || metrics.frames("mast") == n).await);
    let mut dug = Vec::new();
    assert!(
        wait_until(TIMEOUT, || {
            dug.extend(updates(sub));
            !dug.is_empty()
        })
        .await,
        "the terrain change went out"
    );
    let Some(LayerData::F32(h)) = dug[0].layer("height_m") else {
        panic!("heights");
    };
    let lowered = h.iter().filter(|z| (**z - 0.0).abs() < 0.02).count();
    assert!(
        lowered * 2 > h.len(),
        "{lowered} of {} cells at the new ground",
        h.len()
    );
    site.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_overview_holds_whole_coarse_tiles_equal_to_the_region_query_at_its_resolution(
) -> Result<(), Box<dyn std::error::Error>> {
    let mut site = Site::start(
        17469,
        MapGroup::Overview,
        MapUpdatesConfig {
            overview_interval_ms: 200,
            ..MapUpdatesConfig::default()
        },
    )
    .await?;
    let (edge, sub, metrics) = (&site.edge, &site.sub, &site.metrics);
    // The moving patch of the first test (x 0–7.4 m, y 0–3 m): one 32 m coarse tile, updated as it moves.
    let mut latest: std::collections::BTreeMap<TileKey, MapTile> = Default::default();
    for k in 0..FRAMES {
        edge.put(&frame(k)).await?;
        assert!(wait_until(TIMEOUT, || metrics.frames("mast") == k + 1).await);
        tokio::time::sleep(Duration::from_millis(100)).await;
        for t in updates(sub) {
            latest.insert(t.key, t);
        }
    }
    let report = site.stop_hub().await?;
    tokio::time::sleep(Duration::from_millis(300)).await;
    for t in updates(&site.sub) {
        latest.insert(t.key, t);
    }
    let keys: Vec<TileKey> = latest.keys().copied().collect();
    assert_eq!(keys, vec![TileKey { ix: 0, iy: 0 }]);
    let overview = report.map_updates[3];
    assert!(overview.messages >= 3 && overview.bytes > 0, "{overview:?}");
    let mut compared = 0;
    for (key, got) in &latest {
        assert_eq!(got.spec.cell_size_m, 0.5);
        let delta = got.delta.as_ref().expect("an update");
        assert_eq!(delta.base_revision, 0, "overview updates stand alone");
        let edge_m = 32.0;
        let rect = SiteRect {
            min_x_m: f64::from(key.ix) * edge_m,
            min_y_m: f64::from(key.iy) * edge_m,
            max_x_m: f64::from(key.ix + 1) * edge_m,
            max_y_m: f64::from(key.iy + 1) * edge_m,
        };
        let crop = sitetwin_core::elevation::crop_map(&report.map, &rect, 0.5)?;
        let (_, want) = crop
            .tiles
            .iter()
            .find(|(k, _)| k == key)
            .expect("the hub's map has the tile");
        let observed: Vec<u32> = (0..want.count.len() as u32)
            .filter(|&c| want.count[c as usize] > 0)
            .collect();
        assert_eq!(delta.cells, observed, "{key:?}: every observed coarse cell");
        let Some(LayerData::F32(h)) = got.layer("height_m") else {
            panic!("heights");
        };
        for (i, &c) in delta.cells.iter().enumerate() {
            compared += 1;
            let d = (h[i] - want.height_m[c as usize]).abs();
            assert!(d <= 0.0005 + 1e-5, "{key:?} cell {c}: {d} m off");
        }
    }
    // 7.4 m × 3 m of 0.5 m cells.
    assert!(compared >= 85, "{compared} coarse cells compared");
    site.close().await?;
    Ok(())
}
