//! Cost of each stage of fine registration on the small_gicp pair, without criterion:
//! `cargo run --release -p sitetwin-core --example align_cost [-- <source.ply> <target.ply>]`.
//!
//! Voxel centroids (0.25 m), k-d tree + k-NN covariances per cloud, then GICP and point-to-plane ICP on
//! the prepared clouds, one thread; prints the median and the minimum of 21 runs per stage. The files default to
//! `tests/data/real/small_gicp_{source,target}.ply` of the repository (binary little-endian float PLY).

use sitetwin_core::registration::covariance::prepare_cloud;
use sitetwin_core::registration::{gicp, icp, IcpConfig};
use sitetwin_core::voxel::voxel_centroids;
use sitetwin_core::Iso3;
use std::path::{Path, PathBuf};
use std::time::Instant;

const RUNS: usize = 21;

/// `tests/data/real/<file>` of the repository, or an error naming the file and the folder when it is missing.
fn real(file: &str) -> Result<PathBuf, String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/data/real")
        .join(file);
    if path.exists() {
        Ok(path)
    } else {
        Err(format!(
            "real test file {} is missing: it ships in tests/data/real (see its README)",
            path.display()
        ))
    }
}

/// The xyz of a binary little-endian PLY whose vertex properties are all `float`.
fn read_ply_xyz(path: &Path) -> Result<Vec<[f32; 3]>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let marker = b"end_header\n";
    let end = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .ok_or("no end_header")?
        + marker.len();
    let header = String::from_utf8_lossy(&bytes[..end]);
    let count: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("element vertex "))
        .and_then(|n| n.trim().parse().ok())
        .ok_or("no vertex count")?;
    let props = header
        .lines()
        .filter(|l| l.starts_with("property float"))
        .count();
    let body = bytes
        .get(end..end + 4 * props * count)
        .ok_or("truncated body")?;
    let f = |i: usize| {
        f32::from_le_bytes([
            body[4 * i],
            body[4 * i + 1],
            body[4 * i + 2],
            body[4 * i + 3],
        ])
    };
    Ok((0..count)
        .map(|i| [f(i * props), f(i * props + 1), f(i * props + 2)])
        .collect())
}

/// Median and minimum of the stage's wall time, ms: on a shared machine the minimum is the steadier
/// figure for comparing builds (it is the run least disturbed by other processes).
fn median_ms(mut f: impl FnMut()) -> (f64, f64) {
    let mut t: Vec<f64> = (0..RUNS)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    (t[RUNS / 2], t[0])
}

/// `median (min)` of a stage.
fn ms((median, min): (f64, f64)) -> String {
    format!("{median:>7.2} ms (min {min:.2})")
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (source_path, target_path) = match args.as_slice() {
        [s, t] => (PathBuf::from(s), PathBuf::from(t)),
        _ => (
            real("small_gicp_source.ply")?,
            real("small_gicp_target.ply")?,
        ),
    };
    let source = read_ply_xyz(&source_path)?;
    let target = read_ply_xyz(&target_path)?;
    let config = IcpConfig::gicp();
    let k = config.neighbours;
    let ms_voxel = median_ms(|| {
        std::hint::black_box(voxel_centroids(&source, config.voxel_m));
        std::hint::black_box(voxel_centroids(&target, config.voxel_m));
    });
    let (s, t) = (
        voxel_centroids(&source, config.voxel_m),
        voxel_centroids(&target, config.voxel_m),
    );
    let ms_prepare = median_ms(|| {
        std::hint::black_box(prepare_cloud(s.clone(), k, 1, "source").ok());
        std::hint::black_box(prepare_cloud(t.clone(), k, 1, "target").ok());
    });
    let ps = prepare_cloud(s.clone(), k, 1, "source").map_err(|e| e.to_string())?;
    let pt = prepare_cloud(t.clone(), k, 1, "target").map_err(|e| e.to_string())?;
    let mut iterations = 0;
    let ms_gicp = median_ms(|| {
        iterations = gicp::align_prepared(&ps, &pt, Iso3::identity(), &config).iterations
    });
    let icp_config = IcpConfig::default();
    let pt20 =
        prepare_cloud(t.clone(), icp_config.neighbours, 1, "target").map_err(|e| e.to_string())?;
    let mut icp_iterations = 0;
    let ms_icp = median_ms(|| {
        icp_iterations = icp::align_prepared(&s, &pt20, Iso3::identity(), &icp_config).iterations;
    });
    println!(
        "{} / {} points → {} / {} voxel centroids ({} m)",
        source.len(),
        target.len(),
        s.len(),
        t.len(),
        config.voxel_m
    );
    println!("voxel centroids, both clouds        {}", ms(ms_voxel));
    println!("trees + covariances (k = {k}), both  {}", ms(ms_prepare));
    println!(
        "GICP, {iterations} iterations                {}",
        ms(ms_gicp)
    );
    println!(
        "point-to-plane ICP, {icp_iterations} iterations  {}",
        ms(ms_icp)
    );
    Ok(())
}
