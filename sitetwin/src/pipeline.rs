//! Edge agents, hub and analytics in one process over real Zenoh sessions on loopback: what
//! `sitetwin demo` and `sitetwin replay` share.
//!
//! An embedded router listens on `--listen` (default tcp/127.0.0.1:7447) with multicast scouting off; every service
//! opens its own client session to it, so every frame, tile and health message goes through
//! Zenoh put/subscribe as protobuf bytes. Shutdown is ordered: the edges finish their input, the
//! hub is stopped once it has fused every frame the edges sent, and analytics once the hub's
//! final health has arrived.

use crate::live_foxglove;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use sitetwin_analytics::{Analytics, AnalyticsConfig, AnalyticsReport};
use sitetwin_bus::{Bus, ZenohConfig};
use sitetwin_edge_agent::lockstep::Lockstep;
use sitetwin_edge_agent::{EdgeAgent, EdgeConfig, EdgeReport};
use sitetwin_fusion_hub::calibration::CalibrationConfig;
use sitetwin_fusion_hub::{FusionHub, HubConfig, HubReport};
use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use tokio::sync::watch;

const STEP_TIMEOUT: Duration = Duration::from_secs(120);
/// While an edge has frames waiting for the hub, some edge counter (frames queued, acknowledged, resent)
/// must move within this long; otherwise the run ends with an error naming each edge's state instead of
/// hanging. An edge with an empty queue waiting for its input (a paced replay between hourly scans) is
/// not stalled. Longer than an edge's own drain timeout, which reports the better error first.
const EDGE_STALL_TIMEOUT: Duration = Duration::from_secs(300);
/// How far one edge's capture time may run ahead of the slowest edge's, s: less than a mast's scan
/// period, so the hub and analytics see the sources' frames about in capture order.
const LOCKSTEP_SLACK_S: f64 = 0.5;

/// What a pipeline run produced.
pub struct Outcome {
    /// One report per edge agent, in the order of the configs.
    pub edges: Vec<EdgeReport>,
    /// The hub's.
    pub hub: HubReport,
    /// Analytics'.
    pub analytics: AnalyticsReport,
    /// Bytes every session put on Zenoh.
    pub bytes_on_wire: u64,
    /// Times the hub's and analytics' sessions lost their router link.
    pub service_transport_closures: u64,
    /// Times they got it back.
    pub service_transport_reopens: u64,
}

/// The default of `--listen`: the port outside clients join a demo or replay on.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

/// Resolves a `--listen` endpoint, `tcp/<ip>:<port>`: port 0 is a free port, chosen here so it can be
/// printed. A port already taken is an error naming the flag, before any service starts.
pub fn listen_endpoint(listen: &str) -> anyhow::Result<String> {
    let addr: std::net::SocketAddr = listen
        .strip_prefix("tcp/")
        .and_then(|a| a.parse().ok())
        .with_context(|| {
            format!("--listen {listen:?}: expected tcp/<ip>:<port>, e.g. {DEFAULT_LISTEN}")
        })?;
    let listener = std::net::TcpListener::bind(addr).with_context(|| {
        format!(
            "--listen {listen}: cannot listen there (is another sitetwin or zenohd running? \
             pass --listen tcp/127.0.0.1:0 for a free port)"
        )
    })?;
    Ok(format!("tcp/{}", listener.local_addr()?))
}

/// Polls `done` every 10 ms until it holds or `timeout` passes.
async fn wait_until(
    what: &str,
    timeout: Duration,
    mut done: impl FnMut() -> bool,
) -> anyhow::Result<()> {
    let deadline = Instant::now() + timeout;
    while !done() {
        anyhow::ensure!(
            Instant::now() < deadline,
            "timed out after {timeout:?} waiting for {what}"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    Ok(())
}

/// Like [`wait_until`], but also stops once `task` has ended: a service that failed or panicked is then
/// awaited at once and its error reported, rather than waited for until `timeout` says only "timed out".
async fn wait_for_service<T>(
    what: &str,
    timeout: Duration,
    task: &tokio::task::JoinHandle<T>,
    mut done: impl FnMut() -> bool,
) -> anyhow::Result<()> {
    wait_until(what, timeout, || done() || task.is_finished()).await
}

/// Runs one edge agent per config (their `site`, `zenoh` are set here), a hub (registering the
/// sources `calibration` names from its spheres) and analytics (`analytics`'s designs and machines)
/// archiving to `out` until every edge has finished its input, with the router on `listen` (from
/// [`listen_endpoint`]) for outside clients, and a Foxglove WebSocket on `foxglove` if given.
/// `expected_frames` sizes the progress bar (0: unknown); `quiet` hides it.
#[allow(clippy::too_many_arguments)] // two call sites (demo, replay), every argument a distinct thing
pub async fn run(
    site: &str,
    mut edge_cfgs: Vec<EdgeConfig>,
    calibration: CalibrationConfig,
    analytics: AnalyticsConfig,
    out: &Path,
    listen: &str,
    foxglove: Option<std::net::SocketAddr>,
    expected_frames: u64,
    quiet: bool,
) -> anyhow::Result<Outcome> {
    let endpoint = listen.to_string();
    let router = Bus::open(&ZenohConfig::router_on(&endpoint))
        .await
        .with_context(|| format!("starting the embedded router on --listen {endpoint}"))?;
    eprintln!("site {site}: Zenoh router listening on {endpoint}");
    let client = ZenohConfig::client_of(&endpoint);
    let analytics_cfg = AnalyticsConfig {
        site: site.into(),
        out_dir: out.to_path_buf(),
        zenoh: client.clone(),
        ..analytics
    };
    let hub_cfg = HubConfig {
        site: site.into(),
        zenoh: client.clone(),
        wait_for_subscribers_s: 30.0,
        calibration,
        ..HubConfig::default()
    };
    for cfg in &mut edge_cfgs {
        cfg.site = site.into();
        cfg.zenoh = client.clone();
    }
    let sources: Vec<String> = edge_cfgs.iter().map(|c| c.source.clone()).collect();
    sitetwin_bus::check_rx_pool(sources.len() + 2);

    let analytics_bus = Bus::open(&analytics_cfg.zenoh).await?;
    let hub_bus = Bus::open(&hub_cfg.zenoh).await?;
    let mut edge_buses = Vec::new();
    for cfg in &edge_cfgs {
        edge_buses.push(Bus::open(&cfg.zenoh).await?);
    }

    let (stop_analytics, analytics_rx) = watch::channel(false);
    let (stop_hub, hub_rx) = watch::channel(false);
    let (_stop_edges, edge_rx) = watch::channel(false);
    let (end_inputs_tx, end_inputs) = watch::channel(false);
    let interrupt = tokio::spawn(end_inputs_on_ctrl_c(end_inputs_tx));

    let (stop_foxglove, foxglove_rx) = watch::channel(false);
    let foxglove = match foxglove {
        Some(addr) => {
            let bus = Bus::open(&client).await?;
            let server = live_foxglove::start(&bus, site, addr).await?;
            Some((bus, tokio::spawn(server.run(foxglove_rx))))
        }
        None => None,
    };

    let analytics = Analytics::new(analytics_cfg, analytics_bus.clone());
    let analytics_metrics = analytics.metrics();
    let analytics_task = tokio::spawn(analytics.run(analytics_rx));
    let hub = FusionHub::new(hub_cfg, hub_bus.clone());
    let hub_metrics = hub.metrics();
    let hub_task = tokio::spawn(hub.run(hub_rx));
    let mut edge_tasks = Vec::new();
    let mut edge_metrics = Vec::new();
    // Inputs read faster than real time keep one capture clock, as sensors on a site do.
    let clock = Lockstep::new(LOCKSTEP_SLACK_S);
    let members: Vec<_> = edge_cfgs.iter().map(|_| clock.join()).collect();
    for ((cfg, bus), member) in edge_cfgs.into_iter().zip(&edge_buses).zip(members) {
        let edge = EdgeAgent::new(cfg, bus.clone())
            .in_lockstep(member)
            .ending_input_on(end_inputs.clone());
        edge_metrics.push(edge.metrics());
        edge_tasks.push(tokio::spawn(edge.run(edge_rx.clone())));
    }

    let progress = match quiet {
        true => ProgressBar::hidden(),
        false if expected_frames == 0 => ProgressBar::new_spinner(),
        false => ProgressBar::new(expected_frames),
    };
    progress.set_style(
        ProgressStyle::with_template(
            "{spinner} {pos}/{len} frames [{elapsed_precise}] {wide_bar} {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut last_counts = Vec::new();
    let mut last_change = Instant::now();
    while !edge_tasks.iter().all(|t| t.is_finished()) {
        let counts: Vec<[u64; 3]> = edge_metrics
            .iter()
            .map(|m| {
                [&m.frames, &m.acked_frames, &m.resent_frames].map(|c| c.load(Ordering::Relaxed))
            })
            .collect();
        progress.set_position(counts.iter().map(|c| c[0]).sum());
        let waiting_for_hub = edge_metrics
            .iter()
            .any(|m| m.queue_frames.load(Ordering::Relaxed) > 0);
        if counts != last_counts || !waiting_for_hub {
            last_counts = counts;
            last_change = Instant::now();
        } else if last_change.elapsed() > EDGE_STALL_TIMEOUT {
            progress.finish_and_clear();
            anyhow::bail!(
                "no edge agent made progress for {EDGE_STALL_TIMEOUT:?}: {}",
                edge_states(&sources, &edge_metrics, &edge_tasks)
            );
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    progress.finish_and_clear();
    let mut edges = Vec::new();
    for (task, source) in edge_tasks.into_iter().zip(&sources) {
        edges.push(
            task.await
                .with_context(|| format!("edge task of {source}"))?
                .with_context(|| format!("edge agent {source}"))?,
        );
    }

    let not_fused = || {
        let fused = hub_metrics.snapshot();
        sources
            .iter()
            .zip(&edges)
            .filter_map(|(source, report)| {
                // Every frame sent is fused, refused as undecodable, held back without a pose, or held
                // while its source is registered from spheres (fused when the hub stops at the latest).
                let seen = fused
                    .get(source)
                    .map_or(0, |c| c.frames + c.decode_errors + c.unregistered + c.held);
                (seen < report.frames).then(|| format!("{source} {seen} of {}", report.frames))
            })
            .collect::<Vec<_>>()
    };
    if let Err(e) = wait_for_service(
        "the hub to fuse every frame",
        STEP_TIMEOUT,
        &hub_task,
        || not_fused().is_empty(),
    )
    .await
    {
        anyhow::bail!("{e}; frames seen by the hub: {}", not_fused().join(", "));
    }
    let _ = stop_hub.send(true);
    let hub = hub_task.await.context("hub task")??;
    wait_for_service(
        "analytics to receive the hub's final Health (state Stopped, sent after its last tiles)",
        STEP_TIMEOUT,
        &analytics_task,
        || analytics_metrics.hub_stopped.load(Ordering::Acquire),
    )
    .await?;
    let _ = stop_analytics.send(true);
    let analytics = analytics_task.await.context("analytics task")??;

    if let Some((bus, task)) = foxglove {
        let _ = stop_foxglove.send(true);
        task.await.context("Foxglove task")??;
        bus.close().await?;
    }

    let edge_bytes: u64 = edge_buses.iter().map(|b| b.bytes_out()).sum();
    let bytes_on_wire = edge_bytes + hub_bus.bytes_out() + analytics_bus.bytes_out();
    // Counted before closing: closing the sessions drops their links on purpose.
    let services = [&hub_bus, &analytics_bus];
    let service_transport_closures = services.iter().map(|b| b.link().closures()).sum();
    let service_transport_reopens = services.iter().map(|b| b.link().reopens()).sum();
    for bus in edge_buses.iter().chain([&hub_bus, &analytics_bus, &router]) {
        bus.close().await?;
    }
    interrupt.abort();
    Ok(Outcome {
        edges,
        hub,
        analytics,
        bytes_on_wire,
        service_transport_closures,
        service_transport_reopens,
    })
}

/// On the first Ctrl-C, ends every edge's input: the run then finishes as at the inputs' end (queues
/// acknowledged, the hub's and analytics' last tiles and rows written, the summary printed). A second
/// Ctrl-C quits at once.
async fn end_inputs_on_ctrl_c(end: watch::Sender<bool>) {
    if tokio::signal::ctrl_c().await.is_err() {
        return; // no signal handler here: the run ends with its inputs
    }
    eprintln!("Ctrl-C: ending the inputs; the services finish what they hold (Ctrl-C again quits at once)");
    let _ = end.send(true);
    if tokio::signal::ctrl_c().await.is_ok() {
        eprintln!("Ctrl-C again: quitting without finishing");
        std::process::exit(130);
    }
}

/// Each edge's counters, for an error that says where a stalled run stands.
fn edge_states(
    sources: &[String],
    metrics: &[std::sync::Arc<sitetwin_edge_agent::EdgeMetrics>],
    tasks: &[tokio::task::JoinHandle<Result<EdgeReport, sitetwin_edge_agent::EdgeError>>],
) -> String {
    let load = |c: &std::sync::atomic::AtomicU64| c.load(Ordering::Relaxed);
    sources
        .iter()
        .zip(metrics)
        .zip(tasks)
        .map(|((source, m), task)| {
            format!(
                "{source}: {} ({} frames queued, {} acknowledged, {} resent, {} waiting in the queue)",
                if task.is_finished() { "finished" } else { "running" },
                load(&m.frames),
                load(&m.acked_frames),
                load(&m.resent_frames),
                load(&m.queue_frames)
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_service_that_panicked_is_reported_not_waited_for() {
        // Regression: a panic in the analytics task left the run waiting its full step timeout for the
        // hub's final Health, then reporting only "timed out".
        let task = tokio::spawn(async { panic!("analytics fell over") });
        let waited =
            wait_for_service("a flag never set", Duration::from_secs(2), &task, || false).await;
        assert!(waited.is_ok(), "{waited:?}");
        let outcome = task.await;
        assert!(outcome.is_err_and(|e| e.is_panic()));
    }
}
