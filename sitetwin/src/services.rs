//! `sitetwin edge | hub | analytics | router`: each service as its own process.

use crate::{config, ops};
use anyhow::Context;
use sitetwin_analytics::{Analytics, AnalyticsConfig};
use sitetwin_bus::{Bus, Mode, ZenohConfig};
use sitetwin_edge_agent::{EdgeAgent, EdgeConfig};
use sitetwin_fusion_hub::{FusionHub, HubConfig};
use std::path::PathBuf;
use std::sync::Arc;
use tokio::sync::watch;

/// Arguments shared by the services.
#[derive(Debug, clap::Args)]
pub struct ServiceArgs {
    /// TOML config file (see deploy/); defaults apply without one.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Zenoh endpoint to connect to, replacing the config's list (repeatable), e.g. tcp/127.0.0.1:7447.
    #[arg(long)]
    pub connect: Vec<String>,
    /// Serve Prometheus metrics on http://IP:PORT/metrics and liveness on /health (port 0 picks one,
    /// printed at start); off by default.
    #[arg(long, env = "SITETWIN_METRICS_LISTEN", value_name = "IP:PORT")]
    pub metrics_listen: Option<std::net::SocketAddr>,
}

impl ServiceArgs {
    /// Puts `--connect` into `zenoh` (when given).
    pub fn apply(&self, zenoh: &mut ZenohConfig) {
        if !self.connect.is_empty() {
            zenoh.connect.clone_from(&self.connect);
        }
    }
}

/// Arguments of `sitetwin analytics`.
#[derive(Debug, clap::Args)]
pub struct AnalyticsArgs {
    #[command(flatten)]
    pub common: ServiceArgs,
    /// Archive directory, replacing the config's `out_dir`.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Arguments of `sitetwin router`.
#[derive(Debug, clap::Args)]
pub struct RouterArgs {
    /// Endpoint to listen on (repeatable; default the config's endpoints, else tcp/127.0.0.1:7447).
    #[arg(long)]
    pub listen: Vec<String>,
    /// A zenohd-style JSON5 config (a security profile of deploy/security/: TLS, authentication, access
    /// control); --listen overrides its endpoints.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// A watch channel that turns true on SIGINT or SIGTERM.
fn stop_on_signal() -> watch::Receiver<bool> {
    let (tx, rx) = watch::channel(false);
    tokio::spawn(async move {
        wait_for_signal().await;
        tracing::info!("stop signal received; finishing");
        let _ = tx.send(true);
    });
    rx
}

pub(crate) async fn wait_for_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = term.recv() => {}
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

/// `sitetwin edge`.
pub async fn edge(args: ServiceArgs) -> anyhow::Result<()> {
    let mut cfg: EdgeConfig = config::load(args.config.as_deref())?;
    args.apply(&mut cfg.zenoh);
    cfg.validate()?;
    let bus = Bus::open(&cfg.zenoh).await?;
    let source = cfg.source.clone();
    let agent = EdgeAgent::new(cfg, bus.clone());
    if let Some(addr) = args.metrics_listen {
        let (m, source) = (agent.metrics(), source.clone());
        ops::serve(
            addr,
            "edge",
            Arc::new(move || ops::edge_families(&source, &m)),
        )
        .await?;
    }
    let report = agent.run(stop_on_signal()).await?;
    bus.close().await?;
    println!(
        "edge {source}: {} frames, {} points, {} bytes on the wire in {:.1} s",
        report.frames, report.points, report.bytes_on_wire, report.wall_s
    );
    Ok(())
}

/// `sitetwin hub`.
pub async fn hub(args: ServiceArgs) -> anyhow::Result<()> {
    let mut cfg: HubConfig = config::load(args.config.as_deref())?;
    args.apply(&mut cfg.zenoh);
    cfg.validate()?;
    let bus = Bus::open(&cfg.zenoh).await?;
    let hub = FusionHub::new(cfg, bus.clone());
    if let Some(addr) = args.metrics_listen {
        let m = hub.metrics();
        ops::serve(addr, "hub", Arc::new(move || ops::hub_families(&m))).await?;
    }
    let report = hub.run(stop_on_signal()).await?;
    bus.close().await?;
    println!(
        "hub: {} frames, {} points fused, {} decode errors, {} cells observed, {} tiles published",
        report.frames,
        report.points,
        report.decode_errors,
        report.observed_cells,
        report.tiles_published
    );
    Ok(())
}

/// `sitetwin analytics`.
pub async fn analytics(args: AnalyticsArgs) -> anyhow::Result<()> {
    let mut cfg: AnalyticsConfig = config::load(args.common.config.as_deref())?;
    args.common.apply(&mut cfg.zenoh);
    if let Some(out) = args.out {
        cfg.out_dir = out;
    }
    cfg.validate()?;
    let bus = Bus::open(&cfg.zenoh).await?;
    let out = cfg.out_dir.clone();
    let analytics = Analytics::new(cfg, bus.clone());
    if let Some(addr) = args.common.metrics_listen {
        let m = analytics.metrics();
        ops::serve(
            addr,
            "analytics",
            Arc::new(move || ops::analytics_families(&m)),
        )
        .await?;
    }
    let report = analytics.run(stop_on_signal()).await?;
    bus.close().await?;
    println!(
        "analytics: {} tiles received, {} rows written under {}",
        report.tiles_received,
        report.rows_written,
        out.display()
    );
    Ok(())
}

/// `sitetwin router`.
pub async fn router(args: RouterArgs) -> anyhow::Result<()> {
    let listen = match (&args.config, args.listen.is_empty()) {
        (None, true) => vec![sitetwin_bus::DEFAULT_ROUTER.to_string()],
        _ => args.listen.clone(),
    };
    let cfg = ZenohConfig {
        mode: Mode::Router,
        connect: Vec::new(),
        listen,
        multicast_scouting: false,
        config_file: args.config.clone(),
    };
    let zenoh = cfg.to_zenoh().context("the router's config")?;
    let endpoints = zenoh
        .get_json("listen/endpoints")
        .unwrap_or_else(|_| "?".into());
    let session = zenoh::open(zenoh)
        .await
        .map_err(|e| anyhow::anyhow!("starting the router: {e}"))?;
    println!("router {} listening on {endpoints}", session.zid());
    wait_for_signal().await;
    session
        .close()
        .await
        .map_err(|e| anyhow::anyhow!("closing router: {e}"))?;
    Ok(())
}
