//! `sitetwin demo`: the whole pipeline in one process, over real Zenoh sessions on loopback (see
//! [`crate::pipeline`]), on the embedded simulator: the foundation loop or a named site scenario.

use crate::pipeline;
use sitetwin_edge_agent::{EdgeConfig, FullPolicy, PoseConfig, PoseMode, QueueConfig};
use std::path::PathBuf;
use std::time::Instant;

mod columns;
mod grading;
mod loading;
mod plan;
mod smtp;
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
    /// Simulated duration, s (default: 60 for the loop, the scenario's own duration otherwise); 0 runs
    /// until Ctrl-C. Ctrl-C ends any run early the same way: the inputs stop, everything read is
    /// fused, archived and summarised.
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Simulated seconds per wall second: 1 runs the site at real time, 0 as fast as the pipeline goes.
    /// Default: 1 with `--duration-s 0` (a live site to join), 0 otherwise.
    #[arg(long)]
    pub speed: Option<f64>,
    /// Simulation seed.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,
    /// LiDAR rays per frame of the loop's cab LiDAR (10 frames/s).
    #[arg(long, default_value_t = 24_000)]
    pub points_per_frame: usize,
    /// Where each machine's pose comes from: `ekf` (fuse the simulated GNSS and IMU), `source` or
    /// `truth` (the simulator's true pose).
    #[arg(long, default_value = "ekf", value_parser = parse_pose_mode)]
    pub pose: PoseMode,
    /// The site frame a named scenario runs in: a TOML file with `[site_crs]` and the true
    /// `[site_calibration]` of the simulated GNSS (other tables are ignored). The services get the
    /// `[site_crs]` and a calibration solved from the site's simulated control points, not the truth.
    #[arg(long, requires = "scenario")]
    pub site_frame: Option<PathBuf>,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Where outside clients join the running site (the embedded Zenoh router's endpoint, printed at
    /// start); port 0 picks a free port.
    #[arg(long, env = "SITETWIN_LISTEN", default_value = pipeline::DEFAULT_LISTEN)]
    pub listen: String,
    /// Also serve the site live to Foxglove on a WebSocket at this address (e.g. 127.0.0.1:8765): the
    /// hub's clouds, the map's overview and the poses (port 0 picks a free port, printed at start).
    #[arg(long, value_name = "IP:PORT")]
    pub foxglove: Option<std::net::SocketAddr>,
}

/// `ekf`, `source` or `truth`.
pub fn parse_pose_mode(name: &str) -> Result<PoseMode, String> {
    match name {
        "ekf" => Ok(PoseMode::Ekf),
        "source" => Ok(PoseMode::Source),
        "truth" => Ok(PoseMode::Truth),
        other => Err(format!("{other:?} is not one of ekf, source, truth")),
    }
}

const SITE: &str = "demo";

/// Each edge's queue in the demo, bytes: the simulator renders faster than the hub fuses, and an input
/// that can wait is paced by the hub's acknowledgements (the queue blocks when full) instead of queueing
/// the whole run in memory — 432 HAP frames (41 MB) per mast on `columns`, where the hub then fell so far
/// behind that links closed.
const DEMO_QUEUE_BYTES: u64 = 16 << 20;

/// Runs the demo and prints its summary.
pub async fn run(args: DemoArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let listen = pipeline::listen_endpoint(&args.listen)?;
    let mut plan = plan::Plan::new(&args)?;
    if plan.until_interrupted {
        eprintln!("site {SITE}: running until Ctrl-C");
    }
    let speed_factor = args
        .speed
        .unwrap_or(if plan.until_interrupted { 1.0 } else { 0.0 });
    anyhow::ensure!(
        speed_factor.is_finite() && speed_factor >= 0.0,
        "--speed must be ≥ 0, got {speed_factor}"
    );
    let edge_cfgs: Vec<EdgeConfig> = plan
        .sources
        .iter()
        .zip(&plan.self_filters)
        .map(|(source, self_filter)| EdgeConfig {
            source: source.clone(),
            self_filter: self_filter.clone(),
            scenario: plan.scenario.clone().unwrap_or_default(),
            sim: plan.sim.clone(),
            pose: PoseConfig {
                mode: args.pose,
                site_crs: plan.services_frame.site_crs,
                site_calibration: plan.services_frame.site_calibration,
                ..PoseConfig::default()
            },
            queue: QueueConfig {
                max_bytes: DEMO_QUEUE_BYTES,
                policy_when_full: FullPolicy::Block,
                ..QueueConfig::default()
            },
            speed_factor,
            ..EdgeConfig::default()
        })
        .collect();
    let mut analytics = plan.analytics(&args.out)?;
    // Column notifications go by real SMTP to a server the demo runs on loopback.
    let smtp = if analytics.columns.is_active() {
        let sink = smtp::SmtpSink::start().await?;
        analytics.notify.smtp = Some(sitetwin_analytics::notify::SmtpConfig {
            host: "127.0.0.1".into(),
            port: Some(sink.port),
            security: sitetwin_analytics::notify::SmtpSecurity::Plain,
            username: None,
            password: None,
            password_env: None,
            from: "sitetwin demo <sitetwin@demo.invalid>".into(),
            to: vec!["site-manager@demo.invalid".into()],
        });
        tracing::info!(
            port = sink.port,
            "column notifications go to the demo's SMTP server"
        );
        Some(sink)
    } else {
        None
    };
    let outcome = pipeline::run(
        SITE,
        edge_cfgs,
        plan.calibration.clone(),
        analytics,
        &args.out,
        &listen,
        args.foxglove,
        plan.frames,
        args.json,
    )
    .await?;
    let edges = summary::sum_edges(&outcome.edges);
    if plan.until_interrupted {
        // The truth and the summary are of the span the run reached.
        plan.duration_s = edges
            .last_stamp_ns
            .map_or(0.0, |t| (t - sitetwin_sim::SIM_EPOCH_NS) as f64 * 1e-9)
            .max(0.0);
    }
    let truth = plan.truth()?;
    let summary = summary::Summary::new(
        &args,
        &plan,
        started.elapsed().as_secs_f64(),
        &edges,
        &outcome.hub,
        &outcome.analytics,
        outcome.bytes_on_wire,
        &truth,
    );
    let mails = smtp.as_ref().map(smtp::SmtpSink::mails).unwrap_or_default();
    let summary = summary.with_columns(truth.world.as_ref().map(|w| {
        columns::columns_report(
            &outcome.analytics.columns,
            &outcome.analytics.notifications,
            &mails,
            w,
        )
    }));
    if args.json {
        println!("{}", summary.to_json());
    } else {
        print!("{summary}");
    }
    Ok(())
}
