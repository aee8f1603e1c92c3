//! `sitetwin bench …`: speed and size on your own hardware. Each prints a table, or with `--json` one
//! JSON object as its last line.

mod codec;
mod edge;
mod fuse;
mod raycast;

/// The benchmarks.
#[derive(Debug, clap::Subcommand)]
pub enum BenchCommand {
    /// Point-cloud codec: size, error and speed on a real file.
    Codec(codec::CodecArgs),
    /// The edge pipeline (de-skew, filters, voxel grid, encode) on one core, and its wire rate.
    Edge(edge::EdgeArgs),
    /// Points per second fused into the Bayesian elevation map (issue #5).
    Fuse(fuse::FuseArgs),
    /// Simulator raycasts per second on a site scene.
    Raycast(raycast::RaycastArgs),
}

/// Runs one benchmark.
pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Codec(args) => codec::run(&args),
        BenchCommand::Edge(args) => edge::run(&args),
        BenchCommand::Fuse(args) => fuse::run(&args),
        BenchCommand::Raycast(args) => raycast::run(&args),
    }
}
