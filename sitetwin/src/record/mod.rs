//! `sitetwin sim …`: the simulator's named scenarios as files other tools open.
//!
//! - `sim record` writes a ROS 2 bag (MCAP, CDR) as a machine running ROS 2 would record it, the
//!   `site.toml` that replays it, the design inputs (LandXML, IFC4, CSV, PLY) and the ground truth
//!   as Parquet. The layout, topics and tables are documented in `docs/recording.md`.
//! - `sim frame` writes one frame of one sensor as binary PLY, to compare a bag's clouds with.
//!
//! Same scenario and seed, same bytes: every file is stamped with the simulation epoch, never the
//! wall clock.

mod bag;
pub(crate) mod designs;
mod messages;
mod recorder;
mod sampler;
pub mod site_toml;
mod tables;
mod truth;

use anyhow::{bail, Context};
use sitetwin_sim::site::SiteSim;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The simulator subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum SimCommand {
    /// Record a scenario: ROS 2 bag (MCAP), site.toml, design files and ground truth (Parquet).
    Record(RecordArgs),
    /// Write frame k of one sensor of a scenario as binary PLY (x y z intensity float32).
    Frame(FrameArgs),
}

/// Which run of which scenario (shared by `sim record` and `sim frame`).
#[derive(Debug, clap::Args)]
pub struct ScenarioArgs {
    /// Scenario name: grading, loading, columns or site.
    #[arg(long)]
    pub scenario: String,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,
    /// Simulated duration, s (default: the scenario's own); frames end there.
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// The site frame the simulated GNSS works in: a TOML file with `[site_crs]` and the true
    /// `[site_calibration]` (other tables are ignored). `sim record` then writes the site's control
    /// points (`control_points.csv`) and a site file with the calibration solved from them.
    #[arg(long)]
    pub site_frame: Option<PathBuf>,
}

impl ScenarioArgs {
    /// The named scenario, or an error listing the known names.
    fn open(&self) -> anyhow::Result<SiteSim> {
        SiteSim::named_in(&self.scenario, self.seed, self.duration_s, &self.frame()?)
            .with_context(|| format!("scenario {:?}", self.scenario))
    }

    /// The `--site-frame` tables (none: ENU at the site origin).
    fn frame(&self) -> anyhow::Result<sitetwin_core::crs::SiteFrameTables> {
        self.site_frame
            .as_deref()
            .map(crate::site_frame::read_site_frame)
            .transpose()
            .map(Option::unwrap_or_default)
    }
}

/// Arguments of `sim record`.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    #[command(flatten)]
    pub run: ScenarioArgs,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Print one JSON object as the last line instead of the summary table.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `sim frame`.
#[derive(Debug, clap::Args)]
pub struct FrameArgs {
    #[command(flatten)]
    pub run: ScenarioArgs,
    /// Source name of the sensor, e.g. `mast_pit1` or `excavator1-arm`.
    #[arg(long)]
    pub source: String,
    /// Frame index of that sensor, from 0.
    #[arg(long)]
    pub index: u64,
    /// The PLY file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs one simulator command.
pub fn run(cmd: SimCommand) -> anyhow::Result<()> {
    match cmd {
        SimCommand::Record(args) => recorder::run(&args),
        SimCommand::Frame(args) => frame(&args),
    }
}

fn frame(args: &FrameArgs) -> anyhow::Result<()> {
    let sim = args.run.open()?;
    let sources: Vec<&str> = sim.sensors().iter().map(|s| s.source.as_str()).collect();
    if !sources.contains(&args.source.as_str()) {
        bail!(
            "scenario {:?} has no source {:?}; its sources are {sources:?}",
            args.run.scenario,
            args.source
        );
    }
    let mut sim = sim.only(&[args.source.as_str()])?;
    let frames = sim.frame_count();
    if args.index >= frames {
        bail!(
            "source {:?} has {frames} frames in {} s of {:?}; index {} is past the end",
            args.source,
            sim.world().config().duration_s,
            args.run.scenario,
            args.index
        );
    }
    let frame = std::iter::from_fn(|| sim.next_frame())
        .find(|f| f.index == args.index)
        .with_context(|| format!("frame {} of {:?} was not produced", args.index, args.source))?;
    let ply = sitetwin_formats::write_ply_binary(&frame.cloud);
    std::fs::write(&args.out, ply).with_context(|| format!("writing {}", args.out.display()))?;
    println!(
        "{}: frame {} of {} ({} points, stamp {} ns) → {}",
        args.run.scenario,
        frame.index,
        args.source,
        frame.cloud.len(),
        frame.stamp_ns,
        args.out.display()
    );
    Ok(())
}

/// What a recording wrote.
#[derive(Debug, Clone, serde::Serialize)]
struct Summary {
    scenario: String,
    seed: u64,
    duration_s: f64,
    out: String,
    bag: String,
    bag_bytes: u64,
    frames: u64,
    topics: BTreeMap<String, u64>,
    truth_rows: BTreeMap<String, usize>,
    wall_s: f64,
}

impl Summary {
    fn print(&self, json: bool) {
        if json {
            println!("{}", serde_json::to_string(self).unwrap_or_default());
            return;
        }
        let messages: u64 = self.topics.values().sum();
        println!(
            "recorded {} (seed {}, {} s simulated) into {} in {:.1} s",
            self.scenario, self.seed, self.duration_s, self.out, self.wall_s
        );
        println!(
            "{}: {:.1} MB, {} frames, {messages} messages",
            self.bag,
            self.bag_bytes as f64 / 1e6,
            self.frames
        );
        for (topic, n) in &self.topics {
            println!("  {topic:<32} {n:>8}");
        }
        let rows: Vec<String> = self
            .truth_rows
            .iter()
            .map(|(t, n)| format!("{t} {n}"))
            .collect();
        println!("truth rows: {}", rows.join(", "));
    }
}
