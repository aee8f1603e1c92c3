//! A hub crash between snapshots loses nothing: the edge keeps every frame until a written snapshot holds
//! it (`FrameAck.durable_before_seq`), so the hub that restores the last snapshot gets the frames fused
//! after it again, and the final map is the map of a run without the crash, byte for byte.
//!
//! Real Zenoh sessions on TCP loopback: a router, the hub (killed mid-run, then a second one on the same
//! snapshot directory) and one edge agent simulating the loop scenario in real time.

use super::store_forward::{edge_config, start_agent, wait_until, SITE, SOURCE, TIMEOUT};
use sitetwin_bus::{Bus, ZenohConfig};
use sitetwin_fusion_hub::snapshot::format::{self, SnapshotMeta};
use sitetwin_fusion_hub::snapshot::SnapshotConfig;
use sitetwin_fusion_hub::{FusionHub, HubConfig, HubError, HubMetrics, HubReport, SourceCounters};
use sitetwin_tests::free_port;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;
use tokio::task::JoinHandle;

const DURATION_S: f64 = 8.0;
const FRAMES: u64 = 80;

struct Hub {
    bus: Bus,
    metrics: Arc<HubMetrics>,
    stop: watch::Sender<bool>,
    task: JoinHandle<Result<HubReport, HubError>>,
}

impl Hub {
    /// A hub on `router`, snapshotting into `dir` (none: no snapshots) every `interval_s`.
    async fn start(router: &str, dir: Option<&Path>, interval_s: f64) -> anyhow::Result<Self> {
        let bus = Bus::open(&ZenohConfig::client_of(router)).await?;
        let hub = FusionHub::new(
            HubConfig {
                site: SITE.into(),
                publish_interval_ms: 200,
                wait_for_subscribers_s: 0.0,
                zenoh: ZenohConfig::client_of(router),
                snapshot: SnapshotConfig {
                    dir: dir.map(Path::to_path_buf),
                    interval_s,
                    keep: 2,
                },
                ..HubConfig::default()
            },
            bus.clone(),
        );
        let metrics = hub.metrics();
        let (stop, stop_rx) = watch::channel(false);
        let task = tokio::spawn(hub.run(stop_rx));
        Ok(Self {
            bus,
            metrics,
            stop,
            task,
        })
    }

    fn counters(&self) -> SourceCounters {
        counters(&self.metrics)
    }

    async fn stop(self) -> anyhow::Result<(HubReport, SourceCounters)> {
        let _ = self.stop.send(true);
        let report = self.task.await??;
        let counters = counters(&self.metrics);
        self.bus.close().await?;
        Ok((report, counters))
    }
}

fn counters(metrics: &HubMetrics) -> SourceCounters {
    metrics.snapshot().get(SOURCE).cloned().unwrap_or_default()
}

/// The snapshot files in `dir`, oldest first.
fn snapshots(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.retain(|p| p.extension().is_some_and(|e| e == "snap"));
    files.sort();
    files
}

/// What the newest snapshot in `dir` holds of the source: every seq below this.
fn newest_holds(dir: &Path) -> anyhow::Result<u64> {
    let newest = snapshots(dir)
        .pop()
        .ok_or_else(|| anyhow::anyhow!("no snapshot"))?;
    let (_, meta) = format::decode(&std::fs::read(&newest)?)?;
    Ok(meta
        .streams
        .get(SOURCE)
        .map_or(0, |pos| pos.fused_before_seq))
}

/// Runs the edge for the whole scenario against a hub that is never interrupted; returns its map's body.
async fn reference_map() -> anyhow::Result<Vec<u8>> {
    let port = free_port()?;
    let router_endpoint = format!("tcp/127.0.0.1:{port}");
    let router = Bus::open(&ZenohConfig::router_on(&router_endpoint)).await?;
    let hub = Hub::start(&router_endpoint, None, 60.0).await?;
    let queue = tempfile::tempdir()?;
    let agent = start_agent(edge_config(port, queue.path(), DURATION_S, 0.0), || {}).await?;
    let report = tokio::time::timeout(TIMEOUT, agent.task).await???;
    agent.bus.close().await?;
    anyhow::ensure!(report.frames == FRAMES, "{} frames", report.frames);
    wait_until("the reference hub to fuse every frame", || {
        hub.counters().frames >= FRAMES
    })
    .await?;
    let (report, _) = hub.stop().await?;
    router.close().await?;
    Ok(format::encode_body(
        &report.map.snapshot(),
        &SnapshotMeta::default(),
    ))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_hub_killed_between_snapshots_gets_the_lost_frames_again_and_ends_with_the_same_map(
) -> anyhow::Result<()> {
    let reference = reference_map().await?;

    let port = free_port()?;
    let router_endpoint = format!("tcp/127.0.0.1:{port}");
    let router = Bus::open(&ZenohConfig::router_on(&router_endpoint)).await?;
    let dir = tempfile::tempdir()?;
    let queue = tempfile::tempdir()?;
    let first = Hub::start(&router_endpoint, Some(dir.path()), 3.0).await?;
    // The edge connects to the router directly; real time, so frames keep coming across the crash.
    let agent = start_agent(edge_config(port, queue.path(), DURATION_S, 1.0), || {}).await?;

    // A snapshot holds some frames; once the hub has fused 5 more (half a second, far from the next save 3 s
    // on), it dies.
    wait_until("the first snapshot", || !snapshots(dir.path()).is_empty()).await?;
    let in_first = newest_holds(dir.path())?;
    wait_until("frames fused after the snapshot", || {
        first.counters().frames >= in_first + 5
    })
    .await?;
    first.task.abort(); // no orderly shutdown, no final snapshot: as if the process was killed
    let _ = first.task.await;
    let fused_by_first = counters(&first.metrics).frames;
    first.bus.close().await?;
    // A save already on its blocking thread still finishes after the abort (a killed process's would not):
    // wait until none is being written, so the newest file is the one the next hub restores.
    wait_until("no snapshot being written", || {
        !std::fs::read_dir(dir.path()).is_ok_and(|d| {
            d.flatten()
                .any(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        })
    })
    .await?;
    let in_snapshot = newest_holds(dir.path())?;
    eprintln!(
        "first hub fused {fused_by_first} frames; its last snapshot holds {in_snapshot}; queued at the edge: {}",
        agent.metrics.queue_frames.load(Ordering::Relaxed)
    );
    assert!(
        in_snapshot < fused_by_first,
        "the crash lost fused frames ({in_snapshot} in the snapshot of {fused_by_first}): the case under test"
    );
    assert!(
        agent.metrics.queue_frames.load(Ordering::Relaxed) >= fused_by_first - in_snapshot,
        "the edge still holds every frame the snapshot lacks"
    );

    tokio::time::sleep(Duration::from_millis(500)).await;
    let second = Hub::start(&router_endpoint, Some(dir.path()), 3.0).await?;
    let report = tokio::time::timeout(TIMEOUT, agent.task).await???;
    agent.bus.close().await?;
    drop(agent.stop);
    assert_eq!(report.frames, FRAMES);
    wait_until("the second hub to fuse the rest", || {
        second.counters().last_seq == Some(FRAMES - 1)
    })
    .await?;
    let (final_report, counters) = second.stop().await?;
    assert_eq!(
        counters.frames,
        FRAMES - in_snapshot,
        "the second hub fused every frame the snapshot lacks, once, and none it holds: {counters:?}"
    );
    assert_eq!(
        (counters.gaps, counters.out_of_order, counters.decode_errors),
        (0, 0, 0),
        "{counters:?}"
    );
    let restored_and_refilled =
        format::encode_body(&final_report.map.snapshot(), &SnapshotMeta::default());
    assert!(
        restored_and_refilled == reference,
        "the map after crash, restore and refill is the map of the uninterrupted run ({} vs {} bytes)",
        restored_and_refilled.len(),
        reference.len()
    );
    router.close().await?;
    Ok(())
}
