//! `sitetwin replay <bag.mcap> --site <site.toml> --out <dir>`: a recorded ROS 2 bag through the
//! whole pipeline — one edge agent per LiDAR source named in the site file, the hub and analytics
//! over real Zenoh sessions on loopback — with the Parquet archive written to `--out`.

mod site;

use crate::pipeline;
use sitetwin_edge_agent::{EdgeConfig, EdgeReport};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `sitetwin replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The ROS 2 bag (MCAP, CDR messages).
    pub bag: PathBuf,
    /// The site file: sources (topic, mount) and machines (topics, model); `sitetwin sim record`
    /// writes one beside each recording.
    #[arg(long)]
    pub site: PathBuf,
    /// Where the Parquet archive goes.
    #[arg(long, default_value = "sitetwin-data")]
    pub out: PathBuf,
    /// Pace: 0 as fast as possible, 1 as recorded, any other factor × real time.
    #[arg(long, default_value_t = 0.0)]
    pub speed: f64,
    /// Replay only these sources (repeatable; default all).
    #[arg(long)]
    pub source: Vec<String>,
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

/// How many sources a replay of `args` runs (for sizing zenoh's receive pool before it starts); `None`
/// if the site file does not read (the replay itself reports why).
pub fn sources_in(args: &ReplayArgs) -> Option<usize> {
    let site = site::ReplaySite::read(&args.site).ok()?;
    Some(
        site.sources
            .iter()
            .filter(|s| args.source.is_empty() || args.source.contains(&s.source))
            .count(),
    )
}

/// Replays the bag and prints a summary.
pub async fn run(args: ReplayArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    anyhow::ensure!(
        args.speed.is_finite() && args.speed >= 0.0,
        "--speed must be ≥ 0, got {}",
        args.speed
    );
    let listen = pipeline::listen_endpoint(&args.listen)?;
    let site = site::ReplaySite::read(&args.site)?;
    let mut edge_cfgs = Vec::new();
    for r in site.inputs(&args.bag)? {
        if !args.source.is_empty() && !args.source.contains(&r.source) {
            continue;
        }
        let cfg = EdgeConfig {
            source: r.source,
            input: r.input,
            self_filter: r.self_filter,
            pose: r.pose,
            speed_factor: args.speed,
            ..EdgeConfig::default()
        };
        cfg.validate()?;
        edge_cfgs.push(cfg);
    }
    anyhow::ensure!(!edge_cfgs.is_empty(), "no source of the site file selected");
    let sources: Vec<String> = edge_cfgs.iter().map(|c| c.source.clone()).collect();
    let calibration = site.calibration(&sources);
    let spheres = calibration.spheres.clone();
    let analytics = site.analytics(&args.site)?;
    let outcome = pipeline::run(
        "replay",
        edge_cfgs,
        calibration,
        analytics,
        &args.out,
        &listen,
        args.foxglove,
        0,
        args.json,
    )
    .await?;
    let wall_s = started.elapsed().as_secs_f64();
    let per_source: Vec<serde_json::Value> = sources
        .iter()
        .zip(&outcome.edges)
        .map(|(s, r)| source_json(s, r))
        .collect();
    let sum = |f: fn(&EdgeReport) -> u64| outcome.edges.iter().map(f).sum::<u64>();
    let cell = outcome.hub.map.spec().cell_size_m;
    let map_update_bytes: u64 = outcome.hub.map_updates.iter().map(|t| t.bytes).sum();
    let summary = serde_json::json!({
        "bag": args.bag.display().to_string(),
        "scenario": site.scenario,
        "sources": per_source,
        "frames": sum(|r| r.frames),
        "points": sum(|r| r.points),
        "cloud_bytes": sum(|r| r.cloud_bytes),
        "input_errors": sum(|r| r.input_errors),
        "input_loss": loss_json(&sitetwin_edge_agent::InputLoss::sum(outcome.edges.iter().map(|r| &r.input_loss))),
        "frames_without_pose": sum(|r| r.frames_without_pose),
        "self_filtered_points": sum(|r| r.self_filtered_points),
        "self_filter_unposed_frames": sum(|r| r.self_filter_unposed_frames),
        "hub_frames": outcome.hub.frames,
        "decode_errors": outcome.hub.decode_errors,
        "map_cells": outcome.hub.observed_cells,
        "map_area_m2": outcome.hub.observed_cells as f64 * cell * cell,
        "rows_written": outcome.analytics.rows_written,
        "files_written": outcome.analytics.files.len(),
        "bytes_on_wire": outcome.bytes_on_wire,
        "map_update_bytes": map_update_bytes,
        "map_update_bytes_by_group": crate::wire::by_group_json(&outcome.hub.map_updates),
        "map_update_to_cloud": map_update_bytes as f64 / sum(|r| r.cloud_bytes).max(1) as f64,
        "site_cloud_bytes": outcome.hub.site_cloud_bytes,
        "resent_frames": sum(|r| r.resent_frames),
        "transport_closures": sum(|r| r.transport_closures) + outcome.service_transport_closures,
        "transport_reopens": sum(|r| r.transport_reopens) + outcome.service_transport_reopens,
        // A recording carries no truth: the error fields are null.
        "registration": crate::registration::to_json(&outcome.hub.calibrations, &spheres, &[]),
        "wall_s": wall_s,
        "out": args.out.display().to_string(),
    });
    if args.json {
        println!("{summary}");
    } else {
        println!(
            "sitetwin replay: {} in {wall_s:.1} s — {} sources, {} frames, {:.2} M points, {} hub frames, {} map cells, {} rows to {}; {} resent, {} link closures",
            args.bag.display(),
            sources.len(),
            summary["frames"],
            sum(|r| r.points) as f64 / 1e6,
            outcome.hub.frames,
            outcome.hub.observed_cells,
            outcome.analytics.rows_written,
            args.out.display(),
            summary["resent_frames"],
            summary["transport_closures"]
        );
        for s in &per_source {
            println!("  {s}");
        }
        for (source, r) in sources.iter().zip(&outcome.edges) {
            let l = &r.input_loss;
            if l.regions > 0 {
                let counted = if l.counted { "" } else { "at least " };
                println!(
                    "  {source}: damaged input, read as far as it goes: {} messages read; lost {counted}{} messages, {} bytes, {:.1} s of log time in {} damaged regions",
                    l.messages_read, l.messages, l.bytes, l.span_s, l.regions
                );
            }
        }
        let mut lines = String::new();
        // Writing to a String cannot fail.
        let _ =
            crate::registration::write_lines(&mut lines, &outcome.hub.calibrations, &spheres, &[]);
        print!("{lines}");
    }
    Ok(())
}

fn source_json(source: &str, r: &EdgeReport) -> serde_json::Value {
    serde_json::json!({
        "source": source,
        "frames": r.frames,
        "points": r.points,
        "cloud_bytes": r.cloud_bytes,
        "input_errors": r.input_errors,
        "input_loss": loss_json(&r.input_loss),
        "frames_without_pose": r.frames_without_pose,
        "self_filtered_points": r.self_filtered_points,
        "self_filter_unposed_frames": r.self_filter_unposed_frames,
        "resent_frames": r.resent_frames,
        "transport_closures": r.transport_closures,
        "wall_s": r.wall_s,
    })
}

/// What damaged input lost, for the summary: `messages` counts every lost message only where
/// `messages_counted` (a bag cut short does not say how many messages its lost tail held).
fn loss_json(l: &sitetwin_edge_agent::InputLoss) -> serde_json::Value {
    serde_json::json!({
        "damaged_regions": l.regions,
        "messages_read": l.messages_read,
        "messages_lost": l.messages,
        "messages_counted": l.counted,
        "bytes_lost": l.bytes,
        "span_lost_s": l.span_s,
    })
}
