//! `sitetwin demo`: the whole pipeline in one process, over real Zenoh sessions on loopback.
//!
//! An embedded router listens on a free loopback port with multicast scouting off; edge, hub and analytics
//! each open their own client session to it, so every frame, tile and health message goes through Zenoh
//! put/subscribe as protobuf bytes. Shutdown is ordered: the edge finishes its scenario, the hub is stopped
//! once it has fused every frame the edge sent, and analytics once the hub's final health has arrived.

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use sitetwin_analytics::{Analytics, AnalyticsConfig};
use sitetwin_bus::{Bus, ZenohConfig};
use sitetwin_edge_agent::{EdgeAgent, EdgeConfig};
use sitetwin_fusion_hub::{FusionHub, HubConfig};
use sitetwin_sim::{Scenario, ScenarioConfig};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use tokio::sync::watch;

mod summary;

/// Arguments of `sitetwin demo`.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Where the Parquet archive goes.
    #[arg(long, default_value = "sitetwin-data")]
    pub out: PathBuf,
    /// Simulated duration, s.
    #[arg(long, default_value_t = 60.0)]
    pub duration_s: f64,
    /// Simulation seed.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,
    /// LiDAR rays per frame (10 frames/s).
    #[arg(long, default_value_t = 24_000)]
    pub points_per_frame: usize,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}

const SITE: &str = "demo";
const SOURCE: &str = "excavator1";
const STEP_TIMEOUT: Duration = Duration::from_secs(120);

fn free_loopback_port() -> anyhow::Result<u16> {
    let listener =
        std::net::TcpListener::bind("127.0.0.1:0").context("finding a free loopback port")?;
    Ok(listener.local_addr()?.port())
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

/// Runs the demo and prints its summary.
pub async fn run(args: DemoArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let endpoint = format!("tcp/127.0.0.1:{}", free_loopback_port()?);
    let router = Bus::open(&ZenohConfig::router_on(&endpoint))
        .await
        .context("starting the embedded router")?;
    let client = ZenohConfig::client_of(&endpoint);

    let sim = ScenarioConfig {
        seed: args.seed,
        duration_s: args.duration_s,
        points_per_frame: args.points_per_frame,
        ..ScenarioConfig::default()
    };
    let analytics_cfg = AnalyticsConfig {
        site: SITE.into(),
        out_dir: args.out.clone(),
        zenoh: client.clone(),
        ..AnalyticsConfig::default()
    };
    let hub_cfg = HubConfig {
        site: SITE.into(),
        zenoh: client.clone(),
        wait_for_subscribers_s: 30.0,
        ..HubConfig::default()
    };
    let edge_cfg = EdgeConfig {
        site: SITE.into(),
        source: SOURCE.into(),
        zenoh: client.clone(),
        sim: sim.clone(),
        ..EdgeConfig::default()
    };

    let analytics_bus = Bus::open(&analytics_cfg.zenoh).await?;
    let hub_bus = Bus::open(&hub_cfg.zenoh).await?;
    let edge_bus = Bus::open(&edge_cfg.zenoh).await?;

    let (stop_analytics, analytics_rx) = watch::channel(false);
    let (stop_hub, hub_rx) = watch::channel(false);
    let (_stop_edge, edge_rx) = watch::channel(false);

    let analytics = Analytics::new(analytics_cfg, analytics_bus.clone());
    let analytics_metrics = analytics.metrics();
    let analytics_task = tokio::spawn(analytics.run(analytics_rx));
    let hub = FusionHub::new(hub_cfg, hub_bus.clone());
    let hub_metrics = hub.metrics();
    let hub_task = tokio::spawn(hub.run(hub_rx));
    let edge = EdgeAgent::new(edge_cfg, edge_bus.clone());
    let edge_metrics = edge.metrics();
    let edge_task = tokio::spawn(edge.run(edge_rx));

    let frames_total = Scenario::new(sim.clone()).frame_count();
    let progress = if args.json {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(frames_total)
    };
    progress.set_style(
        ProgressStyle::with_template(
            "{spinner} simulating {pos}/{len} frames [{elapsed_precise}] {wide_bar} {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    while !edge_task.is_finished() {
        progress.set_position(edge_metrics.frames.load(Ordering::Relaxed));
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    progress.finish_and_clear();
    let edge_report = edge_task.await.context("edge task")??;

    wait_until("the hub to fuse every frame", STEP_TIMEOUT, || {
        hub_metrics.frames(SOURCE)
            + hub_metrics
                .snapshot()
                .get(SOURCE)
                .map_or(0, |c| c.decode_errors)
            >= edge_report.frames
    })
    .await?;
    let _ = stop_hub.send(true);
    let hub_report = hub_task.await.context("hub task")??;
    wait_until(
        "analytics to receive the hub's final state",
        STEP_TIMEOUT,
        || analytics_metrics.hub_stopped.load(Ordering::Acquire),
    )
    .await?;
    let _ = stop_analytics.send(true);
    let analytics_report = analytics_task.await.context("analytics task")??;

    let bytes_on_wire = edge_bus.bytes_out() + hub_bus.bytes_out() + analytics_bus.bytes_out();
    for bus in [&edge_bus, &hub_bus, &analytics_bus, &router] {
        bus.close().await?;
    }
    let truth = Scenario::new(sim);
    let summary = summary::Summary::new(
        &args,
        started.elapsed().as_secs_f64(),
        &edge_report,
        &hub_report,
        &analytics_report,
        bytes_on_wire,
        truth.terrain(),
    );
    if args.json {
        println!("{}", summary.to_json());
    } else {
        print!("{summary}");
    }
    Ok(())
}
