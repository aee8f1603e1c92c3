//! `sitetwin bench edge [--scenario S] [--source X] [--from-s T] [--frames N] [--voxel-m V] [--json]`:
//! the edge pipeline on one core — de-skew, range filter, kinematic self-filter, voxel grid and
//! encoding — over simulator frames held in memory (the simulation itself is not timed), with the
//! wire rate that stream needs at its sensor's real frame rate.

use sitetwin_edge_agent::process::FrameFilter;
use sitetwin_edge_agent::source::{SiteSource, SourceFrame};
use sitetwin_edge_agent::{
    EdgeConfig, FilterConfig, PoseConfig, PoseEstimator, PoseMode, SelfFilterConfig,
};
use sitetwin_proto::codec;
use sitetwin_sim::site::SiteSim;
use std::time::Instant;

/// Arguments of the edge benchmark.
#[derive(Debug, clap::Args)]
pub struct EdgeArgs {
    /// Named scenario.
    #[arg(long, default_value = "grading")]
    pub scenario: String,
    /// Sensor (source name); the default cab LiDAR sees its own arm and bucket.
    #[arg(long, default_value = "excavator1")]
    pub source: String,
    /// Scenario time of the first frame, s (the excavator is digging by then).
    #[arg(long, default_value_t = 20.0)]
    pub from_s: f64,
    /// Frames to push through the pipeline per pass.
    #[arg(long, default_value_t = 50)]
    pub frames: usize,
    /// Voxel grid, m (0: off).
    #[arg(long, default_value_t = 0.05)]
    pub voxel_m: f64,
    /// Self-filter machine model (empty: off).
    #[arg(long, default_value = "pc138us")]
    pub machine: String,
    /// Passes over the frames; the median is reported.
    #[arg(long, default_value_t = 5)]
    pub repeat: usize,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

/// Seconds per stage over one pass.
#[derive(Default, Clone, Copy)]
struct Pass {
    deskew_s: f64,
    filter_s: f64,
    encode_s: f64,
    points_out: u64,
    self_filtered: u64,
    voxel_removed: u64,
    bytes: u64,
}

/// Runs the benchmark.
pub fn run(args: &EdgeArgs) -> anyhow::Result<()> {
    let duration_s = args.from_s + args.frames as f64 + 10.0;
    let mut sim =
        SiteSim::named(&args.scenario, 42, Some(duration_s))?.only(&[args.source.as_str()])?;
    let frame_hz = sim.sensors().first().map_or(10.0, |s| s.lidar.frame_hz);
    let mut frames = Vec::with_capacity(args.frames);
    let mut poses = PoseEstimator::new(PoseConfig {
        mode: PoseMode::Source,
        ..PoseConfig::default()
    })?;
    while frames.len() < args.frames {
        let Some(f) = sim.next_frame() else { break };
        // The true trajectory as the machine's own fused pose, at 200 Hz steps between frames.
        poses.ingest_source_pose(f.stamp_ns, f.site_from_machine);
        if ((f.stamp_ns - sitetwin_sim::SIM_EPOCH_NS) as f64) * 1e-9 < args.from_s {
            continue;
        }
        let (mut frame, times) = SiteSource::frame(f, args.source.clone());
        // Timed here as if the sensor had moved through the sweep (the simulator casts from one pose).
        frame.time_offset_s = Some(times);
        frames.push(frame);
    }
    anyhow::ensure!(
        !frames.is_empty(),
        "no frames of {} after {} s",
        args.source,
        args.from_s
    );
    let config = EdgeConfig {
        filter: FilterConfig {
            voxel_m: args.voxel_m,
            ..FilterConfig::default()
        },
        self_filter: SelfFilterConfig {
            enabled: !args.machine.is_empty(),
            machine: args.machine.clone(),
            ..SelfFilterConfig::default()
        },
        ..EdgeConfig::default()
    };
    config.validate()?;
    let filter = FrameFilter::new(&config);
    let spec = config.codec.spec();
    let points_in: u64 = frames.iter().map(|f| f.cloud.len() as u64).sum();

    let mut passes = Vec::new();
    for _ in 0..args.repeat.max(1) {
        let mut pass = Pass::default();
        for frame in &frames {
            let t0 = Instant::now();
            let times = frame.time_offset_s.as_deref().unwrap_or(&[]);
            let cloud = poses.deskew_frame(
                &frame.cloud,
                times,
                frame.stamp_ns,
                &frame.machine_from_sensor,
            )?;
            let t1 = Instant::now();
            let deskewed = SourceFrame {
                cloud,
                ..frame.clone()
            };
            let out = filter.apply(&deskewed);
            let t2 = Instant::now();
            let bytes = codec::encode(&out.cloud, &spec)?;
            let t3 = Instant::now();
            pass.deskew_s += (t1 - t0).as_secs_f64();
            pass.filter_s += (t2 - t1).as_secs_f64();
            pass.encode_s += (t3 - t2).as_secs_f64();
            pass.points_out += out.cloud.len() as u64;
            pass.self_filtered += out.self_filtered;
            pass.voxel_removed += out.voxel_removed;
            pass.bytes += bytes.len() as u64;
        }
        passes.push(pass);
    }
    let total = |p: &Pass| p.deskew_s + p.filter_s + p.encode_s;
    passes.sort_by(|a, b| total(a).total_cmp(&total(b)));
    let p = passes[passes.len() / 2];
    let mpts = |s: f64| points_in as f64 / s.max(1e-12) / 1e6;
    let n = frames.len() as f64;
    let mbit_s = p.bytes as f64 / n * frame_hz * 8.0 / 1e6;
    let json = serde_json::json!({
        "scenario": args.scenario,
        "source": args.source,
        "frames": frames.len(),
        "points": points_in,
        "mpts_per_s": mpts(total(&p)),
        "removed_share": p.self_filtered as f64 / points_in.max(1) as f64,
        "voxel_m": args.voxel_m,
        "voxel_removed_share": p.voxel_removed as f64 / points_in.max(1) as f64,
        "points_out": p.points_out,
        "deskew_mpts_per_s": mpts(p.deskew_s),
        "filter_mpts_per_s": mpts(p.filter_s),
        "encode_mpts_per_s": mpts(p.encode_s),
        "bytes_per_point_out": p.bytes as f64 / p.points_out.max(1) as f64,
        "sensor_pts_per_s": points_in as f64 / n * frame_hz,
        "mbit_per_s": mbit_s,
    });
    if args.json {
        println!("{json}");
    } else {
        println!(
            "edge pipeline, {} × {} frames ({} points): {:.1} M pts/s (de-skew {:.1}, filters {:.1}, encode {:.1}); \
             self-filter removed {:.2} %, voxel {:.2} % → {:.2} B/pt out, {:.2} Mbit/s at {:.0} Hz",
            args.source,
            frames.len(),
            points_in,
            mpts(total(&p)),
            mpts(p.deskew_s),
            mpts(p.filter_s),
            mpts(p.encode_s),
            100.0 * p.self_filtered as f64 / points_in.max(1) as f64,
            100.0 * p.voxel_removed as f64 / points_in.max(1) as f64,
            p.bytes as f64 / p.points_out.max(1) as f64,
            mbit_s,
            frame_hz
        );
    }
    Ok(())
}
