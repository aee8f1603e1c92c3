//! The whole pipeline in one process, as `sitetwin demo` and `sitetwin replay` run it: a router, seven
//! edge agents, the hub and analytics, each on its own real Zenoh session over TCP loopback, all puts
//! reliable with `CongestionControl::Block`, on a two-worker Tokio runtime (one per core of the CI
//! machine, the CLI's default).
//!
//! - Seven agents publishing as fast as they can must all finish, with every frame fused once and the
//!   hub's final state at analytics. Before puts left the async workers, a blocked put parked a worker
//!   and the run hung (a 600 s `loading` replay, issue "a long replay hangs").
//! - A transport closed mid-run (the hub's link through a [`CutProxy`]) is detected and counted, and every
//!   service still finishes: the edges resend, the hub acknowledges everyone and publishes its whole map
//!   again once the link is back, so analytics ends with the hub's map.
//!
//! Its own test binary: zenoh's receive pool is sized for the process (`sitetwin_bus::size_rx_pool`, as
//! the CLI does) before the first session exists.

use sitetwin_analytics::{Analytics, AnalyticsConfig, AnalyticsMetrics, AnalyticsReport};
use sitetwin_bus::{Bus, ZenohConfig};
use sitetwin_edge_agent::{EdgeAgent, EdgeConfig, EdgeMetrics, EdgeReport, QueueConfig};
use sitetwin_fusion_hub::{FusionHub, HubConfig, HubMetrics, HubReport};
use sitetwin_sim::ScenarioConfig;
use sitetwin_tests::{free_port, CutProxy};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::watch;

const SITE: &str = "bp";
/// Generous: a loaded two-core machine runs builds beside these tests.
const TIMEOUT: Duration = Duration::from_secs(300);

fn size_pool() {
    // Both tests of this binary together: 7 edges + hub + analytics, and a spare.
    sitetwin_bus::size_rx_pool(10);
}

async fn wait_until(what: &str, mut done: impl FnMut() -> bool) -> anyhow::Result<()> {
    let deadline = Instant::now() + TIMEOUT;
    while !done() {
        anyhow::ensure!(Instant::now() < deadline, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    Ok(())
}

/// Small, fast frames: `frame_hz` × `duration_s` frames of `points` points, as fast as possible.
fn edge_config(
    source: &str,
    endpoint: &str,
    seed: u64,
    duration_s: f64,
    frame_hz: f64,
) -> EdgeConfig {
    EdgeConfig {
        site: SITE.into(),
        source: source.into(),
        speed_factor: 0.0,
        wait_for_subscribers_s: 10.0,
        queue: QueueConfig {
            drain_timeout_s: 60.0,
            ..QueueConfig::default()
        },
        zenoh: ZenohConfig::client_of(endpoint),
        sim: ScenarioConfig {
            seed,
            duration_s,
            frame_hz,
            points_per_frame: 600,
            ..ScenarioConfig::default()
        },
        ..EdgeConfig::default()
    }
}

type Task<T, E> = tokio::task::JoinHandle<Result<T, E>>;

/// Router, hub (on `hub_endpoint`, which may be a proxy of the router) and analytics.
struct Services {
    endpoint: String,
    buses: Vec<Bus>,
    hub_bus: Bus,
    hub: Task<HubReport, sitetwin_fusion_hub::HubError>,
    hub_metrics: Arc<HubMetrics>,
    stop_hub: watch::Sender<bool>,
    analytics: Task<AnalyticsReport, sitetwin_analytics::AnalyticsError>,
    analytics_metrics: Arc<AnalyticsMetrics>,
    stop_analytics: watch::Sender<bool>,
    _out: tempfile::TempDir,
}

impl Services {
    /// Starts the router; `hub_via` turns the router's endpoint into the hub's (a proxy, or itself).
    async fn start(hub_via: impl FnOnce(u16) -> anyhow::Result<u16>) -> anyhow::Result<Self> {
        let port = free_port()?;
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
        let hub_endpoint = format!("tcp/127.0.0.1:{}", hub_via(port)?);
        let out = tempfile::tempdir()?;
        let analytics_cfg = AnalyticsConfig {
            site: SITE.into(),
            out_dir: out.path().to_path_buf(),
            zenoh: ZenohConfig::client_of(&endpoint),
            ..AnalyticsConfig::default()
        };
        let analytics_bus = Bus::open(&analytics_cfg.zenoh).await?;
        let analytics = Analytics::new(analytics_cfg, analytics_bus.clone());
        let analytics_metrics = analytics.metrics();
        let (stop_analytics, rx) = watch::channel(false);
        let analytics = tokio::spawn(analytics.run(rx));
        let hub_cfg = HubConfig {
            site: SITE.into(),
            publish_interval_ms: 200,
            wait_for_subscribers_s: 10.0,
            zenoh: ZenohConfig::client_of(&hub_endpoint),
            ..HubConfig::default()
        };
        let hub_bus = Bus::open(&hub_cfg.zenoh).await?;
        let hub = FusionHub::new(hub_cfg, hub_bus.clone());
        let hub_metrics = hub.metrics();
        let (stop_hub, rx) = watch::channel(false);
        let hub = tokio::spawn(hub.run(rx));
        Ok(Self {
            endpoint,
            buses: vec![analytics_bus, router],
            hub_bus,
            hub,
            hub_metrics,
            stop_hub,
            analytics,
            analytics_metrics,
            stop_analytics,
            _out: out,
        })
    }

    /// Frames of `source` the hub has fused.
    fn fused(&self, source: &str) -> u64 {
        self.hub_metrics
            .snapshot()
            .get(source)
            .map_or(0, |c| c.frames)
    }

    /// Stops the hub once it has fused `frames` of each source, then analytics once the hub's final
    /// health has arrived; closes every session.
    async fn finish(
        self,
        frames: &[(String, u64)],
    ) -> anyhow::Result<(HubReport, AnalyticsReport)> {
        wait_until("the hub to fuse every frame", || {
            frames.iter().all(|(s, n)| self.fused(s) >= *n)
        })
        .await?;
        let _ = self.stop_hub.send(true);
        let hub = tokio::time::timeout(TIMEOUT, self.hub).await???;
        wait_until("analytics to receive the hub's final health", || {
            self.analytics_metrics.hub_stopped.load(Ordering::Acquire)
        })
        .await?;
        let _ = self.stop_analytics.send(true);
        let analytics = tokio::time::timeout(TIMEOUT, self.analytics).await???;
        for bus in self.buses.iter().chain([&self.hub_bus]) {
            bus.close().await?;
        }
        Ok((hub, analytics))
    }
}

struct Agent {
    source: String,
    bus: Bus,
    metrics: Arc<EdgeMetrics>,
    task: Task<EdgeReport, sitetwin_edge_agent::EdgeError>,
    _stop: watch::Sender<bool>,
}

async fn start_agents(
    endpoint: &str,
    count: usize,
    duration_s: f64,
    frame_hz: f64,
) -> anyhow::Result<Vec<Agent>> {
    let mut agents = Vec::new();
    for i in 0..count {
        let source = format!("ex{i}");
        let config = edge_config(&source, endpoint, 100 + i as u64, duration_s, frame_hz);
        agents.push(start_agent(config).await?);
    }
    Ok(agents)
}

/// Opens the agent's session and starts it.
async fn start_agent(config: EdgeConfig) -> anyhow::Result<Agent> {
    let bus = Bus::open(&config.zenoh).await?;
    let source = config.source.clone();
    let agent = EdgeAgent::new(config, bus.clone());
    let metrics = agent.metrics();
    let (stop, rx) = watch::channel(false);
    let task = tokio::spawn(agent.run(rx));
    Ok(Agent {
        source,
        bus,
        metrics,
        task,
        _stop: stop,
    })
}

/// Waits for every agent to end (each within the timeout); returns (source, report) in order.
async fn join_agents(
    agents: Vec<Agent>,
) -> anyhow::Result<Vec<(String, EdgeReport, Arc<EdgeMetrics>)>> {
    let mut reports = Vec::new();
    for a in agents {
        let report = tokio::time::timeout(TIMEOUT, a.task).await.map_err(|_| {
            anyhow::anyhow!("edge {} did not finish within {TIMEOUT:?}", a.source)
        })???;
        a.bus.close().await?;
        reports.push((a.source, report, a.metrics));
    }
    Ok(reports)
}

/// Every agent queued all `frames` simulated frames, dropped none and ended with an empty queue.
fn assert_every_agent_drained(reports: &[(String, EdgeReport, Arc<EdgeMetrics>)], frames: u64) {
    for (source, report, metrics) in reports {
        assert_eq!(
            report.frames, frames,
            "{source} queued every simulated frame"
        );
        assert_eq!(
            metrics.queue_frames.load(Ordering::Relaxed),
            0,
            "{source} drained"
        );
        assert_eq!(metrics.dropped_frames.load(Ordering::Relaxed), 0);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn seven_agents_with_blocking_puts_finish_a_long_run_on_two_workers() -> anyhow::Result<()> {
    size_pool();
    const DURATION_S: f64 = 30.0;
    const FRAME_HZ: f64 = 40.0;
    let frames = (DURATION_S * FRAME_HZ) as u64;
    let services = Services::start(Ok).await?;
    let started = Instant::now();
    let agents = start_agents(&services.endpoint, 7, DURATION_S, FRAME_HZ).await?;
    let reports = join_agents(agents).await?;
    let expected: Vec<(String, u64)> = reports
        .iter()
        .map(|(s, r, _)| (s.clone(), r.frames))
        .collect();
    let (hub, analytics) = services.finish(&expected).await?;
    let resent: u64 = reports.iter().map(|(_, r, _)| r.resent_frames).sum();
    eprintln!(
        "7 agents × {frames} frames in {:.1} s: hub fused {}, {} tiles published, analytics got {} tile updates; {resent} resends",
        started.elapsed().as_secs_f64(),
        hub.frames,
        hub.tiles_published,
        analytics.tiles_received
    );
    assert_every_agent_drained(&reports, frames);
    assert_eq!(hub.frames, 7 * frames, "every frame fused once");
    assert_eq!(hub.decode_errors, 0);
    // Resends stay proportional: a slow hub gets its frames late, not again and again.
    assert!(
        resent <= 7 * frames / 10,
        "{resent} resends for {} frames",
        7 * frames
    );
    assert_eq!(
        analytics.coverage.observed_cells as usize, hub.observed_cells,
        "analytics ends with the hub's map"
    );
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_transport_closed_mid_run_is_counted_and_every_service_still_finishes(
) -> anyhow::Result<()> {
    size_pool();
    const DURATION_S: f64 = 40.0;
    const FRAME_HZ: f64 = 10.0;
    let frames = (DURATION_S * FRAME_HZ) as u64;
    let mut proxy = None;
    let services = Services::start(|port| {
        let p = CutProxy::start(([127, 0, 0, 1], port).into())?;
        let hub_port = p.port();
        proxy = Some(p);
        Ok(hub_port)
    })
    .await?;
    let proxy = proxy.ok_or_else(|| anyhow::anyhow!("no proxy"))?;
    // Two agents at twice real time, so frames keep coming while the hub is cut off.
    let mut agents = Vec::new();
    for i in 0..2 {
        let source = format!("ex{i}");
        let mut config = edge_config(&source, &services.endpoint, 200 + i, DURATION_S, FRAME_HZ);
        config.speed_factor = 2.0;
        config.queue.resend_after_s = 1.0;
        agents.push(start_agent(config).await?);
    }
    wait_until("the hub to fuse the first frames", || {
        services.fused("ex0") >= 20 && services.fused("ex1") >= 20
    })
    .await?;
    proxy.cut();
    wait_until("the hub to see its link closed", || {
        services.hub_bus.link().closures() >= 1
    })
    .await?;
    tokio::time::sleep(Duration::from_secs(3)).await;
    let fused_in_cut = services.fused("ex0");
    proxy.restore();
    wait_until("the hub to see its link back", || {
        services.hub_bus.link().reopens() >= 1
    })
    .await?;
    let reports = join_agents(agents).await?;
    let expected: Vec<(String, u64)> = reports
        .iter()
        .map(|(s, r, _)| (s.clone(), r.frames))
        .collect();
    let closures = services.hub_bus.link().closures();
    let reopens = services.hub_bus.link().reopens();
    let (hub, analytics) = services.finish(&expected).await?;
    let resent: u64 = reports.iter().map(|(_, r, _)| r.resent_frames).sum();
    eprintln!(
        "cut: hub link closed {closures}×, reopened {reopens}×; {fused_in_cut} of ex0 fused by the cut; \
         {resent} resends; hub fused {}, {} tiles published; analytics {} cells, hub {}",
        hub.frames, hub.tiles_published, analytics.coverage.observed_cells, hub.observed_cells
    );
    assert_every_agent_drained(&reports, frames);
    assert!(closures >= 1 && reopens >= 1, "closure and reopen counted");
    assert!(
        resent > 0,
        "frames lost with the old transport were sent again"
    );
    assert_eq!(hub.frames, 2 * frames, "every frame fused once");
    assert_eq!(
        analytics.coverage.observed_cells as usize, hub.observed_cells,
        "analytics ends with the hub's map: the tiles lost in the cut were published again"
    );
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_edge_whose_hub_never_answers_stops_with_an_error_naming_what_is_undelivered(
) -> anyhow::Result<()> {
    size_pool();
    let port = free_port()?;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
    let mut config = edge_config("lonely", &endpoint, 7, 2.0, 10.0);
    config.wait_for_subscribers_s = 0.0;
    config.queue.resend_after_s = 0.5;
    config.queue.drain_timeout_s = 3.0;
    let bus = Bus::open(&config.zenoh).await?;
    let (_stop, rx) = watch::channel(false);
    let started = Instant::now();
    let outcome =
        tokio::time::timeout(TIMEOUT, EdgeAgent::new(config, bus.clone()).run(rx)).await?;
    let waited = started.elapsed();
    bus.close().await?;
    router.close().await?;
    match outcome {
        Err(sitetwin_edge_agent::EdgeError::Undelivered {
            source_name,
            frames,
            oldest_seq,
            ..
        }) => {
            assert_eq!(source_name, "lonely");
            assert_eq!(frames, 20, "every frame is undelivered");
            assert_eq!(oldest_seq, 0);
        }
        other => panic!("expected Undelivered, got {other:?}"),
    }
    assert!(
        waited >= Duration::from_secs(3),
        "it waited the drain timeout: {waited:?}"
    );
    Ok(())
}
