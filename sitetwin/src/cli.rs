//! Command-line arguments and dispatch.

use crate::{
    align, bench, calibrate, certs, demo, export, import, inspect, live_foxglove, record, replay,
    report, services,
};
use clap::{Parser, Subcommand};

/// sitetwin — a live, measured twin of a construction site.
#[derive(Debug, Parser)]
#[command(name = "sitetwin", version, about)]
pub struct Cli {
    /// More log output (-v info, -vv debug, -vvv trace). RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run edge, hub and analytics in one process over an embedded Zenoh network on loopback.
    Demo(demo::DemoArgs),
    /// Run an edge agent.
    Edge(services::ServiceArgs),
    /// Run the fusion hub until SIGINT/SIGTERM.
    Hub(services::ServiceArgs),
    /// Run the analytics service until SIGINT/SIGTERM.
    Analytics(services::AnalyticsArgs),
    /// Run a Zenoh router for a site.
    Router(services::RouterArgs),
    /// Replay a ROS 2 bag (MCAP) through edge agents, hub and analytics into a Parquet archive.
    Replay(replay::ReplayArgs),
    /// Publish one point-cloud file (LAS/LAZ/PLY/PCD in the site frame) into a running site as one frame
    /// of an edge source; exits once the hub acknowledged it.
    ImportCloud(import::ImportCloudArgs),
    /// Print what a file holds (a bag or rosbag2 folder, a point cloud, LandXML, IFC) and the damage
    /// found in it, without running the pipeline.
    Inspect(inspect::InspectArgs),
    /// Fine registration of two point-cloud files: prints target_from_source, fitness, RMSE and time.
    Align(align::AlignArgs),
    /// Measure speed and size on your hardware.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Record simulated scenarios as ROS 2 bags with designs and ground truth.
    #[command(subcommand)]
    Sim(record::SimCommand),
    /// Export archived tables as files other tools open (GeoTIFF, LandXML, XYZ, MCAP for Foxglove).
    #[command(subcommand)]
    Export(export::ExportCommand),
    /// Render an archive's grading as PNG charts and maps with an index.html.
    Report(report::ReportArgs),
    /// Solve a site calibration (localisation) from control points known in WGS 84 and in the site grid;
    /// print every point's residual and write it as `[site_calibration]`.
    CalibrateSite(calibrate::CalibrateArgs),
    /// Generate a test CA and device certificates for the `site` and `hardened` security profiles
    /// (deploy/security/): ca.pem, router.pem and one certificate per device common name.
    Certs(certs::CertsArgs),
    /// Serve a running site live to Foxglove on a WebSocket: the hub's clouds, the map's overview,
    /// the poses (the demo's and replay's `--foxglove` does the same in process).
    Foxglove(live_foxglove::FoxgloveArgs),
}

impl Command {
    /// How many Zenoh client sessions the command opens in this process, for the commands that host the
    /// whole pipeline (edge agents, hub, analytics and their router); `None` for the others.
    pub fn sessions_in_process(&self) -> Option<usize> {
        match self {
            // The largest named scenario runs a dozen sources; 16 leaves room.
            Command::Demo(_) => Some(16 + 2),
            Command::Replay(args) => Some(replay::sources_in(args).unwrap_or(16) + 2),
            _ => None,
        }
    }
}

/// Runs one command.
pub async fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Demo(args) => demo::run(args).await,
        Command::Edge(args) => services::edge(args).await,
        Command::Hub(args) => services::hub(args).await,
        Command::Analytics(args) => services::analytics(args).await,
        Command::Router(args) => services::router(args).await,
        Command::Replay(args) => replay::run(args).await,
        Command::ImportCloud(args) => import::run(args).await,
        Command::Inspect(args) => inspect::run(&args),
        Command::Align(args) => align::run(&args),
        Command::Bench(cmd) => bench::run(cmd),
        Command::Sim(cmd) => record::run(cmd),
        Command::Export(cmd) => export::run(cmd),
        Command::Report(args) => report::run(&args),
        Command::Foxglove(args) => live_foxglove::run(args).await,
        Command::CalibrateSite(args) => calibrate::run(&args),
        Command::Certs(args) => certs::run(&args),
    }
}
