//! `sitetwin align <source> <target> [--method icp|gicp|ransac] [--voxel-m V] [--threads N] [--json]`:
//! fine registration of two point-cloud files (PLY, PCD, LAS, LAZ), printing `target_from_source`.

use anyhow::Context;
use nalgebra::Point3;
use sitetwin_core::registration::features::NormalOrientation;
use sitetwin_core::registration::template::{TemplateConfig, TemplateModel};
use sitetwin_core::registration::{gicp, icp, IcpConfig, RegistrationResult};
use sitetwin_core::{Iso3, PointCloud};
use sitetwin_edge_agent::source::files::metres_per_unit;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Registration methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Point-to-plane ICP with a Geman–McClure kernel.
    Icp,
    /// Generalized-ICP with plane-like covariances (small_gicp's settings).
    Gicp,
    /// Global registration: FPFH + RANSAC (normals toward each file's origin, its sensor), then GICP.
    Ransac,
}

/// Arguments of `sitetwin align`.
#[derive(Debug, clap::Args)]
pub struct AlignArgs {
    /// The cloud to move (.ply, .pcd, .las or .laz).
    pub source: PathBuf,
    /// The cloud to align it to.
    pub target: PathBuf,
    /// Registration method: `icp` and `gicp` refine from the identity, `ransac` needs no initial guess.
    #[arg(long, value_enum, default_value_t = Method::Gicp)]
    pub method: Method,
    /// Voxel size of the centroid downsampling applied to both clouds, m (0: none).
    #[arg(long, default_value_t = 0.25)]
    pub voxel_m: f64,
    /// Worker threads.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Timed repetitions; `time_ms` is their median (file reading is not timed).
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// Print one JSON object: target_from_source (16 numbers, row-major), fitness, rmse_m,
    /// iterations, converged, time_ms.
    #[arg(long)]
    pub json: bool,
}

/// A cloud in metres with its world origin, m (`world = origin + xyz`; zero for PLY/PCD).
fn load(path: &Path) -> anyhow::Result<(PointCloud, [f64; 3])> {
    // The error names the file.
    let loaded = sitetwin_formats::read_cloud(path)?;
    let scale = metres_per_unit(loaded.units.as_deref());
    let mut cloud = loaded.cloud;
    if scale != 1.0 {
        let s = scale as f32;
        cloud.xyz.iter_mut().flatten().for_each(|v| *v *= s);
    }
    Ok((cloud, loaded.origin.map(|o| o * scale)))
}

/// Runs one registration; the error names the method and what was wrong with the input.
fn register(
    args: &AlignArgs,
    source: &PointCloud,
    target: &PointCloud,
) -> anyhow::Result<RegistrationResult> {
    let base = match args.method {
        Method::Icp => IcpConfig::default(),
        Method::Gicp | Method::Ransac => IcpConfig::gicp(),
    };
    let initial = match args.method {
        Method::Ransac => global_guess(args, source, target)?,
        _ => Iso3::identity(),
    };
    let config = IcpConfig {
        voxel_m: args.voxel_m,
        threads: args.threads.max(1),
        ..base
    };
    let result = match args.method {
        Method::Icp => icp::align(source, target, initial, &config),
        _ => gicp::align(source, target, initial, &config),
    };
    result.with_context(|| format!("{:?} registration", args.method))
}

/// FPFH + RANSAC on the two scans (template registration's search, with the source as the template),
/// at the `--voxel-m` resolution (0: the template default).
fn global_guess(
    args: &AlignArgs,
    source: &PointCloud,
    target: &PointCloud,
) -> anyhow::Result<Iso3> {
    let defaults = TemplateConfig::default();
    let config = if args.voxel_m > 0.0 {
        let k = args.voxel_m / defaults.voxel_m;
        TemplateConfig {
            voxel_m: args.voxel_m,
            normal_radius_m: defaults.normal_radius_m * k,
            feature_radius_m: defaults.feature_radius_m * k,
            inlier_distance_m: defaults.inlier_distance_m * k,
            ..defaults
        }
    } else {
        defaults
    };
    let toward_sensor = NormalOrientation::TowardViewpoint(Point3::origin());
    let found = TemplateModel::from_scan(&source.xyz, toward_sensor, &config)
        .and_then(|model| model.find(&target.xyz, toward_sensor))
        .context("FPFH + RANSAC")?;
    tracing::info!(
        fitness = found.fitness,
        correspondences = found.correspondences,
        ransac_iterations = found.ransac_iterations,
        "global guess"
    );
    Ok(found.target_from_template)
}

/// Loads both files, registers them and prints the result.
pub fn run(args: &AlignArgs) -> anyhow::Result<()> {
    let (source, source_origin_m) = load(&args.source)?;
    let (mut target, target_origin_m) = load(&args.target)?;
    // Register in the source's local frame: shift the target by the difference of the origins.
    let shift: Vec<f64> = (0..3)
        .map(|k| target_origin_m[k] - source_origin_m[k])
        .collect();
    if shift.iter().any(|s| *s != 0.0) {
        for p in &mut target.xyz {
            for k in 0..3 {
                p[k] = (f64::from(p[k]) + shift[k]) as f32;
            }
        }
    }
    let mut times_ms = Vec::with_capacity(args.repeat.max(1));
    let mut result = None;
    for _ in 0..args.repeat.max(1) {
        let start = Instant::now();
        result = Some(register(args, &source, &target)?);
        times_ms.push(start.elapsed().as_secs_f64() * 1e3);
    }
    let result = result.context("no registration ran")?;
    times_ms.sort_by(f64::total_cmp);
    let time_ms = times_ms[times_ms.len() / 2];
    // Back to the files' own coordinates: T = Tr(o_s) · T_local · Tr(−o_s).
    let o = Iso3::translation(source_origin_m[0], source_origin_m[1], source_origin_m[2]);
    let target_from_source = o * result.target_from_source * o.inverse();
    let m = target_from_source.to_homogeneous();
    let row_major: Vec<f64> = (0..4)
        .flat_map(|r| (0..4).map(move |c| m[(r, c)]))
        .collect();
    if args.json {
        let out = serde_json::json!({
            "target_from_source": row_major,
            "fitness": result.fitness,
            "rmse_m": if result.rmse_m.is_finite() { serde_json::json!(result.rmse_m) } else { serde_json::Value::Null },
            "iterations": result.iterations,
            "converged": result.converged,
            "time_ms": time_ms,
        });
        println!("{out}");
    } else {
        println!("target_from_source:");
        for r in 0..4 {
            println!(
                "  {:>12.6} {:>12.6} {:>12.6} {:>12.6}",
                m[(r, 0)],
                m[(r, 1)],
                m[(r, 2)],
                m[(r, 3)]
            );
        }
        println!(
            "fitness {:.3}  rmse {:.4} m  iterations {}  converged {}  degenerate dofs {}  time {:.1} ms",
            result.fitness, result.rmse_m, result.iterations, result.converged, result.degenerate_dofs, time_ms
        );
    }
    Ok(())
}
