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
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use tokio::sync::watch;

mod plan;
mod summary;

/// Arguments of `sitetwin demo`.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Where the Parquet archive goes.
    #[arg(long, default_value = "sitetwin-data")]
    pub out: PathBuf,
    /// A named site scenario (grading, loading, columns, site): one edge agent per sensor. Without it, the
    /// foundation loop: one excavator with a cab LiDAR.
    #[arg(long)]
    pub scenario: Option<String>,
    /// Simulated duration, s (default: 60 for the loop, the scenario's own duration otherwise).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Simulation seed.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,
    /// LiDAR rays per frame of the loop's cab LiDAR (10 frames/s).
    #[arg(long, default_value_t = 24_000)]
    pub points_per_frame: usize,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}

const SITE: &str = "demo";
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

    let plan = plan::Plan::new(&args)?;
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
    let edge_cfgs: Vec<EdgeConfig> = plan
        .sources
        .iter()
        .zip(&plan.self_filters)
        .map(|(source, self_filter)| EdgeConfig {
            site: SITE.into(),
            source: source.clone(),
            self_filter: self_filter.clone(),
            zenoh: client.clone(),
            scenario: plan.scenario.clone().unwrap_or_default(),
            sim: plan.sim.clone(),
            ..EdgeConfig::default()
        })
        .collect();

    let analytics_bus = Bus::open(&analytics_cfg.zenoh).await?;
    let hub_bus = Bus::open(&hub_cfg.zenoh).await?;
    let mut edge_buses = Vec::new();
    for cfg in &edge_cfgs {
        edge_buses.push(Bus::open(&cfg.zenoh).await?);
    }

    let (stop_analytics, analytics_rx) = watch::channel(false);
    let (stop_hub, hub_rx) = watch::channel(false);
    let (_stop_edges, edge_rx) = watch::channel(false);

    let analytics = Analytics::new(analytics_cfg, analytics_bus.clone());
    let analytics_metrics = analytics.metrics();
    let analytics_task = tokio::spawn(analytics.run(analytics_rx));
    let hub = FusionHub::new(hub_cfg, hub_bus.clone());
    let hub_metrics = hub.metrics();
    let hub_task = tokio::spawn(hub.run(hub_rx));
    let mut edge_tasks = Vec::new();
    let mut edge_metrics = Vec::new();
    for (cfg, bus) in edge_cfgs.into_iter().zip(&edge_buses) {
        let edge = EdgeAgent::new(cfg, bus.clone());
        edge_metrics.push(edge.metrics());
        edge_tasks.push(tokio::spawn(edge.run(edge_rx.clone())));
    }

    let progress = if args.json {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(plan.frames)
    };
    progress.set_style(
        ProgressStyle::with_template(
            "{spinner} simulating {pos}/{len} frames [{elapsed_precise}] {wide_bar} {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    while !edge_tasks.iter().all(|t| t.is_finished()) {
        let sent: u64 = edge_metrics
            .iter()
            .map(|m| m.frames.load(Ordering::Relaxed))
            .sum();
        progress.set_position(sent);
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    progress.finish_and_clear();
    let mut edge_reports = Vec::new();
    for task in edge_tasks {
        edge_reports.push(task.await.context("edge task")??);
    }

    wait_until("the hub to fuse every frame", STEP_TIMEOUT, || {
        let fused = hub_metrics.snapshot();
        plan.sources
            .iter()
            .zip(&edge_reports)
            .all(|(source, report)| {
                hub_metrics.frames(source) + fused.get(source).map_or(0, |c| c.decode_errors)
                    >= report.frames
            })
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

    let edge_bytes: u64 = edge_buses.iter().map(|b| b.bytes_out()).sum();
    let bytes_on_wire = edge_bytes + hub_bus.bytes_out() + analytics_bus.bytes_out();
    for bus in edge_buses.iter().chain([&hub_bus, &analytics_bus, &router]) {
        bus.close().await?;
    }
    let truth = plan.truth()?;
    let summary = summary::Summary::new(
        &args,
        &plan,
        started.elapsed().as_secs_f64(),
        &summary::sum_edges(&edge_reports),
        &hub_report,
        &analytics_report,
        bytes_on_wire,
        &truth,
    );
    if args.json {
        println!("{}", summary.to_json());
    } else {
        print!("{summary}");
    }
    Ok(())
}
