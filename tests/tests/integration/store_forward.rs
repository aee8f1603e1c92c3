//! Store-and-forward over a real link cut: edge → [`CutProxy`] → router ← hub, all real Zenoh sessions on
//! TCP loopback (the cut test sends every frame in chunks, the restart test whole). Every frame must reach the hub's map exactly once, in seq order, with its original stamp,
//! after the link comes back (30 s cut) and after the agent is killed with frames still queued.

use sitetwin_bus::{Bus, ZenohConfig};
use sitetwin_edge_agent::{EdgeAgent, EdgeConfig, EdgeMetrics, EdgeReport, QueueConfig};
use sitetwin_fusion_hub::chunks::Reassembly;
use sitetwin_fusion_hub::{FusionHub, HubConfig, HubMetrics, SourceCounters};
use sitetwin_proto::keys::{self, EdgeTopic};
use sitetwin_proto::msg::{CloudChunk, CloudFrame, Health, ServiceState};
use sitetwin_proto::WireMessage;
use sitetwin_sim::{ScenarioConfig, SIM_EPOCH_NS};
use sitetwin_tests::{free_port, CutProxy};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::watch;
use tokio::task::JoinHandle;

pub(crate) const SITE: &str = "sf";
pub(crate) const SOURCE: &str = "ex1";
const FRAME_HZ: f64 = 10.0;
/// Generous: a loaded two-core machine runs several builds beside these tests.
pub(crate) const TIMEOUT: Duration = Duration::from_secs(240);

/// Capture stamp of simulator frame `index` (the loop scenario's clock).
fn sim_stamp_ns(index: u64) -> i64 {
    SIM_EPOCH_NS + (index as f64 / FRAME_HZ * 1e9).round() as i64
}

pub(crate) async fn wait_until(what: &str, mut done: impl FnMut() -> bool) -> anyhow::Result<()> {
    let deadline = Instant::now() + TIMEOUT;
    while !done() {
        anyhow::ensure!(Instant::now() < deadline, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    Ok(())
}

/// Router, hub and a tap that records every complete copy of every cloud (seq → stamps), whole or
/// reassembled from chunks, as the router sees it.
struct Site {
    router_port: u16,
    buses: Vec<Bus>,
    hub: Option<JoinHandle<Result<sitetwin_fusion_hub::HubReport, sitetwin_fusion_hub::HubError>>>,
    stop_hub: watch::Sender<bool>,
    hub_metrics: Arc<HubMetrics>,
    seen: Arc<Mutex<BTreeMap<u64, Vec<i64>>>>,
    /// The edge's last `Stopped` health.
    edge_stopped: Arc<Mutex<Option<Health>>>,
}

impl Site {
    async fn start() -> anyhow::Result<Self> {
        let router_port = free_port()?;
        let endpoint = format!("tcp/127.0.0.1:{router_port}");
        let router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
        let hub_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
        let tap_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
        let hub = FusionHub::new(
            HubConfig {
                site: SITE.into(),
                publish_interval_ms: 200,
                wait_for_subscribers_s: 0.0,
                zenoh: ZenohConfig::client_of(&endpoint),
                ..HubConfig::default()
            },
            hub_bus.clone(),
        );
        let hub_metrics = hub.metrics();
        let (stop_hub, stop_rx) = watch::channel(false);
        let hub = tokio::spawn(hub.run(stop_rx));
        let whole = tap_bus
            .subscribe(&keys::edge(SITE, SOURCE, EdgeTopic::Cloud)?)
            .await?;
        let chunks = tap_bus
            .subscribe(&keys::edge(SITE, SOURCE, EdgeTopic::CloudChunk)?)
            .await?;
        let health = tap_bus
            .subscribe(&keys::edge(SITE, SOURCE, EdgeTopic::Health)?)
            .await?;
        let edge_stopped = Arc::new(Mutex::new(None));
        let tap_stopped = Arc::clone(&edge_stopped);
        tokio::spawn(async move {
            while let Ok(s) = health.recv_async().await {
                if let Ok(h) = Health::decode(&s.payload().to_bytes()) {
                    if h.state == ServiceState::Stopped {
                        *tap_stopped.lock().unwrap_or_else(|p| p.into_inner()) = Some(h);
                    }
                }
            }
        });
        let seen = Arc::new(Mutex::new(BTreeMap::<u64, Vec<i64>>::new()));
        let tap_seen = Arc::clone(&seen);
        tokio::spawn(async move {
            let mut reassembly = Reassembly::default();
            loop {
                let frame = tokio::select! {
                    s = whole.recv_async() => match s {
                        Ok(s) => Some(s.payload().to_bytes().to_vec()),
                        Err(_) => break,
                    },
                    s = chunks.recv_async() => match s {
                        Ok(s) => CloudChunk::decode(&s.payload().to_bytes())
                            .ok()
                            .and_then(|c| reassembly.add(c).ok().flatten()),
                        Err(_) => break,
                    },
                };
                if let Some(f) = frame.and_then(|b| CloudFrame::decode(&b).ok()) {
                    let mut seen = tap_seen.lock().unwrap_or_else(|p| p.into_inner());
                    seen.entry(f.seq).or_default().push(f.stamp_ns);
                }
            }
        });
        Ok(Self {
            router_port,
            buses: vec![tap_bus, hub_bus, router],
            hub: Some(hub),
            stop_hub,
            hub_metrics,
            seen,
            edge_stopped,
        })
    }

    fn counters(&self) -> SourceCounters {
        self.hub_metrics
            .snapshot()
            .get(SOURCE)
            .cloned()
            .unwrap_or_default()
    }

    /// Stops the hub and closes every session; returns the hub's final counters for the source.
    async fn stop(mut self) -> anyhow::Result<SourceCounters> {
        let _ = self.stop_hub.send(true);
        if let Some(hub) = self.hub.take() {
            hub.await??;
        }
        for bus in &self.buses {
            bus.close().await?;
        }
        Ok(self.counters())
    }

    /// Asserts that the tap saw exactly `expected` (seq → original stamp), every copy with that stamp.
    fn assert_seen(&self, expected: &BTreeMap<u64, i64>) {
        let seen = self.seen.lock().unwrap_or_else(|p| p.into_inner()).clone();
        let seqs: Vec<u64> = seen.keys().copied().collect();
        let want: Vec<u64> = expected.keys().copied().collect();
        assert_eq!(seqs, want, "every seq went over the link");
        for (seq, stamps) in &seen {
            assert!(
                stamps.iter().all(|s| Some(s) == expected.get(seq)),
                "seq {seq} keeps its capture stamp on every send: {stamps:?} vs {:?}",
                expected.get(seq)
            );
        }
    }
}

pub(crate) fn edge_config(
    proxy_port: u16,
    queue_dir: &Path,
    duration_s: f64,
    speed: f64,
) -> EdgeConfig {
    EdgeConfig {
        site: SITE.into(),
        source: SOURCE.into(),
        speed_factor: speed,
        wait_for_subscribers_s: 0.0,
        queue: QueueConfig {
            dir: queue_dir.to_path_buf(),
            resend_after_s: 1.0,
            ..QueueConfig::default()
        },
        zenoh: ZenohConfig::client_of(&format!("tcp/127.0.0.1:{proxy_port}")),
        sim: ScenarioConfig {
            duration_s,
            frame_hz: FRAME_HZ,
            points_per_frame: 1500,
            ..ScenarioConfig::default()
        },
        ..EdgeConfig::default()
    }
}

pub(crate) struct Agent {
    pub bus: Bus,
    pub metrics: Arc<EdgeMetrics>,
    pub stop: watch::Sender<bool>,
    pub task: JoinHandle<Result<EdgeReport, sitetwin_edge_agent::EdgeError>>,
}

/// Opens the agent's session (which waits for the router) and, once `before_run` has run, starts it.
pub(crate) async fn start_agent(
    config: EdgeConfig,
    before_run: impl FnOnce(),
) -> anyhow::Result<Agent> {
    let bus = Bus::open(&config.zenoh).await?;
    before_run();
    let agent = EdgeAgent::new(config, bus.clone());
    let metrics = agent.metrics();
    let (stop, stop_rx) = watch::channel(false);
    let task = tokio::spawn(agent.run(stop_rx));
    Ok(Agent {
        bus,
        metrics,
        stop,
        task,
    })
}

fn assert_fused_in_order_once(c: &SourceCounters, frames: u64) {
    assert_eq!(c.frames, frames, "every frame fused once: {c:?}");
    assert_eq!(c.last_seq, Some(frames - 1), "{c:?}");
    assert_eq!(
        (c.gaps, c.out_of_order, c.decode_errors, c.unregistered),
        (0, 0, 0, 0),
        "no gap, nothing out of seq order: {c:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn frames_produced_during_a_30_s_link_cut_all_arrive_in_order_after_it() -> anyhow::Result<()>
{
    const DURATION_S: f64 = 36.0;
    let frames = (DURATION_S * FRAME_HZ) as u64;
    let site = Site::start().await?;
    let proxy = CutProxy::start(([127, 0, 0, 1], site.router_port).into())?;
    let queue = tempfile::tempdir()?;
    // Real time, so frames keep coming while the link is down; 2 KiB chunks, so every frame (≈5 kB) travels
    // as several CloudChunks and a cut splits some of them.
    let mut config = edge_config(proxy.port(), queue.path(), DURATION_S, 1.0);
    config.queue.chunk_bytes = 2048;
    let agent = start_agent(config, || {}).await?;

    wait_until("the hub to fuse the first frames", || {
        site.counters().frames >= 20
    })
    .await?;
    proxy.cut();
    let fused_at_cut = site.counters().frames;
    tokio::time::sleep(Duration::from_secs(30)).await; // the link cut the issue asks for
    let queued_in_cut = agent.metrics.queue_frames.load(Ordering::Relaxed);
    let fused_in_cut = site.counters().frames - fused_at_cut;
    proxy.restore();

    let report = tokio::time::timeout(TIMEOUT, agent.task).await???;
    agent.bus.close().await?;
    let m = &agent.metrics;
    eprintln!(
        "cut: {queued_in_cut} frames queued, {fused_in_cut} fused during it; resent {}, acked {}, proxy {:?}",
        m.resent_frames.load(Ordering::Relaxed),
        m.acked_frames.load(Ordering::Relaxed),
        proxy.counts()
    );
    assert_eq!(
        report.frames, frames,
        "the agent queued every simulated frame"
    );
    assert!(
        queued_in_cut > 0,
        "frames waited in the queue during the cut"
    );
    assert!(
        m.resent_frames.load(Ordering::Relaxed) > 0,
        "lost puts were sent again"
    );
    assert_eq!(m.dropped_frames.load(Ordering::Relaxed), 0);
    assert_eq!(
        m.queue_frames.load(Ordering::Relaxed),
        0,
        "the queue drained"
    );
    assert!(
        proxy.counts().1 > 0,
        "the edge tried to reconnect during the cut"
    );

    // The agent ends only when everything is acknowledged, i.e. fused or held by the hub.
    wait_until("the hub to fuse every frame", || {
        site.counters().frames >= frames
    })
    .await?;
    // The queue's metrics travel in the edge's Health.
    wait_until("the edge's final health", || {
        site.edge_stopped
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .is_some()
    })
    .await?;
    let stopped = site
        .edge_stopped
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .clone();
    let gauge = |name: &str| {
        stopped
            .as_ref()
            .and_then(|h| h.gauges.get(name).copied())
            .unwrap_or(f64::NAN)
    };
    assert_eq!(gauge("acked_frames"), frames as f64);
    assert_eq!((gauge("queue_frames"), gauge("queue_bytes")), (0.0, 0.0));
    assert_eq!(gauge("dropped_frames"), 0.0);
    assert!(gauge("resent_frames") > 0.0);
    assert_eq!(gauge("acked_below_seq"), frames as f64);
    let expected: BTreeMap<u64, i64> = (0..frames).map(|s| (s, sim_stamp_ns(s))).collect();
    site.assert_seen(&expected);
    let counters = site.stop().await?;
    assert_fused_in_order_once(&counters, frames);
    assert_eq!(counters.points, report.points, "every point fused");
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn frames_queued_when_the_agent_is_killed_are_sent_by_the_next_one() -> anyhow::Result<()> {
    const DURATION_S: f64 = 3.0;
    let per_run = (DURATION_S * FRAME_HZ) as u64;
    let site = Site::start().await?;
    let proxy = CutProxy::start(([127, 0, 0, 1], site.router_port).into())?;
    let queue = tempfile::tempdir()?;

    // The hub is unreachable (the cut comes once the session is open: opening a client session waits
    // for its router): the first agent queues its whole run on disk, then is killed.
    let first = start_agent(
        edge_config(proxy.port(), queue.path(), DURATION_S, 0.0),
        || proxy.cut(),
    )
    .await?;
    wait_until("the first agent to queue every frame", || {
        first.metrics.queue_frames.load(Ordering::Relaxed) >= per_run
    })
    .await?;
    first.task.abort(); // no orderly shutdown: as if the process was killed
    let _ = first.task.await;
    drop(first.stop);
    first.bus.close().await?;
    assert_eq!(site.counters().frames, 0, "nothing got through the cut");

    // A new agent on the same queue directory, with the link back: the old frames go first, then its
    // own, whose seqs continue where the first agent stopped.
    proxy.restore();
    let second = start_agent(
        edge_config(proxy.port(), queue.path(), DURATION_S, 0.0),
        || {},
    )
    .await?;
    let report = tokio::time::timeout(TIMEOUT, second.task).await???;
    second.bus.close().await?;
    drop(second.stop);
    assert_eq!(
        report.frames, per_run,
        "the second agent queued its own run"
    );
    assert_eq!(second.metrics.queue_frames.load(Ordering::Relaxed), 0);

    wait_until("the hub to fuse both runs", || {
        site.counters().frames >= 2 * per_run
    })
    .await?;
    // Both runs simulate the same loop from its start: seq k and k + per_run share a capture stamp.
    let expected: BTreeMap<u64, i64> = (0..2 * per_run)
        .map(|s| (s, sim_stamp_ns(s % per_run)))
        .collect();
    site.assert_seen(&expected);
    let counters = site.stop().await?;
    assert_fused_in_order_once(&counters, 2 * per_run);
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn an_agent_restarted_with_an_in_memory_queue_is_fused_not_taken_for_resends(
) -> anyhow::Result<()> {
    const DURATION_S: f64 = 2.0;
    let per_run = (DURATION_S * FRAME_HZ) as u64;
    let site = Site::start().await?;
    let proxy = CutProxy::start(([127, 0, 0, 1], site.router_port).into())?;
    // An empty queue dir: the queue lives in memory, so the second agent's seqs start at 0 again.
    for run in 1..=2 {
        let agent = start_agent(
            edge_config(proxy.port(), Path::new(""), DURATION_S, 0.0),
            || {},
        )
        .await?;
        let report = tokio::time::timeout(TIMEOUT, agent.task).await???;
        agent.bus.close().await?;
        drop(agent.stop);
        assert_eq!(report.frames, per_run);
        wait_until("the hub to fuse the run", || {
            site.counters().frames >= run * per_run
        })
        .await?;
    }
    let counters = site.stop().await?;
    assert_eq!(
        counters.frames,
        2 * per_run,
        "both runs fused, though their seqs overlap: {counters:?}"
    );
    // Duplicates may occur (a resend when an acknowledgement is slow); gaps may not.
    assert_eq!(
        (
            counters.stream_restarts,
            counters.gaps,
            counters.out_of_order
        ),
        (1, 0, 0),
        "{counters:?}"
    );
    Ok(())
}
