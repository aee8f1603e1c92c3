//! A live Foxglove WebSocket of a running site (Foxglove's SDK, protocol `foxglove.sdk.v1`): what
//! `export mcap` writes from an archive, as it happens.
//!
//! - `/site/cloud/<source>`: the hub's registered clouds (`hub/cloud/<source>`) as `foxglove.PointCloud`;
//!   the hub puts them only while someone subscribes, so they flow while this server runs;
//! - `/site/map`: the map's coarse overview (`hub/map/overview/*`, 0.5 m cells) as one `foxglove.Grid`
//!   over every overview tile, at most once per `MAP_INTERVAL` when a tile changed;
//! - `/tf`: each edge's pose (`edge/<source>/pose`) as a `foxglove.FrameTransform` from `site`.
//!
//! Log times are capture times. Schemas travel with each channel's advertisement. A message that does
//! not decode is counted and logged; the server keeps going.

use crate::scene;
use anyhow::Context as _;
use foxglove::messages::{FrameTransform, Grid, PointCloud};
use foxglove::{Channel, Context, WebSocketServer};
use sitetwin_bus::Bus;
use sitetwin_core::grid::TileKey;
use sitetwin_proto::keys::{self, EdgeTopic};
use sitetwin_proto::msg::{CloudFrame, LayerData, MachinePose, MapReplica, MapTile};
use sitetwin_proto::WireMessage;
use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;

/// Least wall time between two `/site/map` grids.
const MAP_INTERVAL: Duration = Duration::from_secs(1);
/// Most cells of one `/site/map` grid (a 2 km square at 0.5 m); a larger overview is left out, logged.
const MAX_GRID_CELLS: usize = 4000 * 4000;

/// What the server sent and refused.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct FoxgloveReport {
    /// Clouds logged.
    pub clouds: u64,
    /// Map grids logged.
    pub grids: u64,
    /// Transforms logged.
    pub transforms: u64,
    /// Samples that did not decode.
    pub decode_errors: u64,
}

/// The channels and the overview held.
struct Scene {
    ctx: Arc<Context>,
    map: Channel<Grid>,
    tf: Channel<FrameTransform>,
    clouds: HashMap<String, Channel<PointCloud>>,
    overview: MapReplica,
    map_changed: bool,
    report: FoxgloveReport,
}

impl Scene {
    fn new(ctx: Arc<Context>) -> Self {
        Self {
            map: ctx.channel_builder("/site/map").build(),
            tf: ctx.channel_builder("/tf").build(),
            ctx,
            clouds: HashMap::new(),
            overview: MapReplica::default(),
            map_changed: false,
            report: FoxgloveReport::default(),
        }
    }

    fn failed(&mut self, key: &str, e: impl std::fmt::Display) {
        self.report.decode_errors += 1;
        tracing::warn!(%key, "foxglove: sample left out: {e:#}");
    }

    fn cloud(&mut self, key: &str, bytes: &[u8]) -> anyhow::Result<()> {
        let frame = CloudFrame::decode(bytes)?;
        let ctx = &self.ctx;
        let channel = self.clouds.entry(frame.source.clone()).or_insert_with(|| {
            ctx.channel_builder(format!("/site/cloud/{}", frame.source))
                .build()
        });
        if !channel.has_sinks() {
            return Ok(()); // nobody watches this source: no decoding
        }
        let cloud = frame
            .points()
            .with_context(|| format!("{key}: frame {}", frame.seq))?;
        let intensity = cloud.intensity.as_deref();
        let points = cloud
            .xyz
            .iter()
            .enumerate()
            .map(|(i, p)| (*p, intensity.and_then(|v| v.get(i)).copied().unwrap_or(0.0)));
        let msg = scene::point_cloud(points, frame.stamp_ns)?;
        channel.log_with_time(&msg, scene::log_time(frame.stamp_ns)?);
        self.report.clouds += 1;
        Ok(())
    }

    fn pose(&mut self, bytes: &[u8]) -> anyhow::Result<()> {
        let pose = MachinePose::decode(bytes)?;
        let t = pose.site_from_machine.translation.vector;
        let q = pose.site_from_machine.rotation;
        let msg = scene::frame_transform(
            &pose.source,
            [t.x, t.y, t.z],
            [q.w, q.i, q.j, q.k],
            pose.stamp_ns,
        )?;
        self.tf.log_with_time(&msg, scene::log_time(pose.stamp_ns)?);
        self.report.transforms += 1;
        Ok(())
    }

    fn overview(&mut self, bytes: &[u8]) -> anyhow::Result<()> {
        let tile = MapTile::decode(bytes)?;
        self.overview.apply(&tile);
        self.map_changed = true;
        Ok(())
    }

    /// Logs the overview as one grid, if it changed since the last.
    fn publish_map(&mut self) -> anyhow::Result<()> {
        if !std::mem::take(&mut self.map_changed) {
            return Ok(());
        }
        let Some((msg, time_ns)) = mosaic(&self.overview)? else {
            return Ok(());
        };
        self.map.log_with_time(&msg, scene::log_time(time_ns)?);
        self.report.grids += 1;
        Ok(())
    }
}

/// Every tile of `replica` as one grid of its heights (NaN where no tile), with the newest tile's time.
fn mosaic(replica: &MapReplica) -> anyhow::Result<Option<(Grid, i64)>> {
    let Some(spec) = replica.spec() else {
        return Ok(None);
    };
    let keys: Vec<TileKey> = replica.tiles().map(|t| t.key).collect();
    let (Some(x0), Some(x1), Some(y0), Some(y1)) = (
        keys.iter().map(|k| k.ix).min(),
        keys.iter().map(|k| k.ix).max(),
        keys.iter().map(|k| k.iy).min(),
        keys.iter().map(|k| k.iy).max(),
    ) else {
        return Ok(None);
    };
    let n = spec.tile_cells as usize;
    let cols = (x1 - x0 + 1) as usize * n;
    let rows = (y1 - y0 + 1) as usize * n;
    if rows * cols > MAX_GRID_CELLS {
        tracing::warn!(
            rows,
            cols,
            "foxglove: the overview is too large for one grid; left out"
        );
        return Ok(None);
    }
    let mut heights = vec![f32::NAN; rows * cols];
    let mut newest_ns = 0;
    for tile in replica.tiles() {
        let Some(LayerData::F32(h)) = tile.layer("height_m") else {
            continue;
        };
        newest_ns = newest_ns.max(tile.stamp_ns);
        let (c0, r0) = (
            (tile.key.ix - x0) as usize * n,
            (tile.key.iy - y0) as usize * n,
        );
        for (r, row) in h.chunks(n).enumerate() {
            let at = (r0 + r) * cols + c0;
            heights[at..at + row.len()].copy_from_slice(row);
        }
    }
    let size_m = spec.cell_size_m * n as f64;
    let corner = [f64::from(x0) * size_m, f64::from(y0) * size_m];
    let grid = scene::grid(corner, spec.cell_size_m, cols, &heights, newest_ns)?;
    Ok(Some((grid, newest_ns)))
}

/// A Zenoh subscription as the bus declares it.
type Samples =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// A started server, subscribed to its site, not yet serving.
pub struct LiveFoxglove {
    site: String,
    server: foxglove::WebSocketServerHandle,
    scene: Scene,
    subscribers: [Samples; 3],
}

/// Starts the WebSocket server at `addr` for site `site`, read through `bus`: errors (a port in use)
/// come here, before the run.
pub async fn start(bus: &Bus, site: &str, addr: SocketAddr) -> anyhow::Result<LiveFoxglove> {
    let ctx = Context::new();
    let server = WebSocketServer::new()
        .name(format!("sitetwin {site}"))
        .bind(addr.ip().to_string(), addr.port())
        .context(&ctx)
        .start()
        .await
        .with_context(|| format!("--foxglove {addr}: cannot serve a WebSocket there"))?;
    eprintln!(
        "site {site}: Foxglove WebSocket on ws://{}:{} (in Foxglove: Open connection, Foxglove WebSocket)",
        addr.ip(),
        server.port()
    );
    let subscribers = [
        bus.subscribe(&keys::hub_site_cloud_all(site)?).await?,
        bus.subscribe(&keys::hub_map_group(site, "overview")?)
            .await?,
        bus.subscribe(&keys::edge_all(site, EdgeTopic::Pose)?)
            .await?,
    ];
    Ok(LiveFoxglove {
        site: site.to_string(),
        server,
        scene: Scene::new(ctx),
        subscribers,
    })
}

impl LiveFoxglove {
    /// Serves until `stop` turns true (or the session closes), then stops the server.
    pub async fn run(self, mut stop: watch::Receiver<bool>) -> anyhow::Result<FoxgloveReport> {
        let Self {
            site,
            server,
            mut scene,
            subscribers: [clouds, overview, poses],
        } = self;
        let mut tick = tokio::time::interval(MAP_INTERVAL);
        loop {
            let (key, result) = tokio::select! {
                _ = stop.changed() => break,
                _ = tick.tick() => ("map".to_string(), scene.publish_map()),
                s = clouds.recv_async() => match s {
                    Ok(s) => (s.key_expr().to_string(), scene.cloud(s.key_expr().as_str(), &s.payload().to_bytes())),
                    Err(_) => break,
                },
                s = overview.recv_async() => match s {
                    Ok(s) => (s.key_expr().to_string(), scene.overview(&s.payload().to_bytes())),
                    Err(_) => break,
                },
                s = poses.recv_async() => match s {
                    Ok(s) => (s.key_expr().to_string(), scene.pose(&s.payload().to_bytes())),
                    Err(_) => break,
                },
            };
            if let Err(e) = result {
                scene.failed(&key, e);
            }
            if *stop.borrow() {
                break;
            }
        }
        if let Err(e) = scene.publish_map() {
            scene.failed("map", e);
        }
        server.stop().wait().await;
        tracing::info!(%site, report = ?scene.report, "Foxglove WebSocket stopped");
        Ok(scene.report)
    }
}

/// Arguments of `sitetwin foxglove`.
#[derive(Debug, clap::Args)]
pub struct FoxgloveArgs {
    /// The site's router (a demo's or replay's `--listen`, a `sitetwin router`).
    #[arg(long, default_value = crate::pipeline::DEFAULT_LISTEN)]
    pub connect: String,
    /// The site's name (`demo` for `sitetwin demo`, `replay` for `sitetwin replay`).
    #[arg(long)]
    pub site: String,
    /// Where Foxglove connects (port 0 picks a free port, printed at start).
    #[arg(long, default_value = "127.0.0.1:8765")]
    pub listen: SocketAddr,
}

/// `sitetwin foxglove`: joins a running site as a client and serves it to Foxglove until SIGINT/SIGTERM.
pub async fn run(args: FoxgloveArgs) -> anyhow::Result<()> {
    keys::check_name("site", &args.site)?;
    let bus = Bus::open(&sitetwin_bus::ZenohConfig::client_of(&args.connect))
        .await
        .with_context(|| format!("joining the site at --connect {}", args.connect))?;
    let server = start(&bus, &args.site, args.listen).await?;
    let (stop, stopped) = watch::channel(false);
    let task = tokio::spawn(server.run(stopped));
    crate::services::wait_for_signal().await;
    let _ = stop.send(true);
    let report = task.await.context("Foxglove task")??;
    println!(
        "foxglove: {} clouds, {} map grids, {} transforms sent; {} samples did not decode",
        report.clouds, report.grids, report.transforms, report.decode_errors
    );
    bus.close().await?;
    Ok(())
}
