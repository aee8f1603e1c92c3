//! Registration's stages on the small_gicp pair (`tests/data/real/small_gicp_{source,target}.ply`,
//! voxelised at 0.25 m as in BENCHMARKS.md's "Registration (issue #5)"): the voxel centroids, the
//! covariances (trees + k-NN) alone, GICP and point-to-plane ICP on prepared clouds and end to end, a
//! RANSAC sphere fit on a synthetic sphere crop, and the FPFH + RANSAC template search of the source
//! scan in the target (`sitetwin align --method ransac`).
//!
//! `cargo bench --offline -p sitetwin-bench --bench registration` (one thread throughout; the peers are
//! compared in `bench/align_peers.sh`).
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Point3;
use sitetwin_core::registration::covariance::prepare_cloud;
use sitetwin_core::registration::features::NormalOrientation;
use sitetwin_core::registration::rng::SplitMix64;
use sitetwin_core::registration::sphere::{fit_sphere, SphereFitConfig};
use sitetwin_core::registration::template::{TemplateConfig, TemplateModel};
use sitetwin_core::registration::{gicp, icp, IcpConfig};
use sitetwin_core::voxel::voxel_centroids;
use sitetwin_core::{Iso3, PointCloud};
use std::hint::black_box;
use std::time::Duration;

fn load(file: &str) -> PointCloud {
    let path = sitetwin_bench::real_data(file).unwrap_or_else(|e| panic!("{e}"));
    sitetwin_formats::read_cloud(&path).unwrap().cloud
}

fn fine(c: &mut Criterion) {
    let (source, target) = (load("small_gicp_source.ply"), load("small_gicp_target.ply"));
    let gicp_config = IcpConfig::gicp();
    let icp_config = IcpConfig::default();
    let voxel_m = gicp_config.voxel_m;
    let (s, t) = (
        voxel_centroids(&source.xyz, voxel_m),
        voxel_centroids(&target.xyz, voxel_m),
    );
    let mut group = c.benchmark_group("registration");
    group.sample_size(30);
    group.bench_function("voxel_centroids_both_0.25m", |b| {
        b.iter(|| {
            (
                voxel_centroids(black_box(&source.xyz), voxel_m),
                voxel_centroids(black_box(&target.xyz), voxel_m),
            )
        })
    });
    group.bench_function("covariances_both_k10", |b| {
        b.iter(|| {
            (
                prepare_cloud(s.clone(), 10, 1, "source").unwrap(),
                prepare_cloud(t.clone(), 10, 1, "target").unwrap(),
            )
        })
    });
    let (ps, pt) = (
        prepare_cloud(s.clone(), 10, 1, "source").unwrap(),
        prepare_cloud(t.clone(), 10, 1, "target").unwrap(),
    );
    let pt20 = prepare_cloud(t.clone(), icp_config.neighbours, 1, "target").unwrap();
    group.bench_function("gicp_prepared", |b| {
        b.iter(|| gicp::align_prepared(&ps, &pt, Iso3::identity(), &gicp_config))
    });
    group.bench_function("point_to_plane_prepared", |b| {
        b.iter(|| icp::align_prepared(&s, &pt20, Iso3::identity(), &icp_config))
    });
    group.bench_function("gicp_end_to_end", |b| {
        b.iter(|| gicp::align(&source, &target, Iso3::identity(), &gicp_config).unwrap())
    });
    group.bench_function("point_to_plane_end_to_end", |b| {
        b.iter(|| icp::align(&source, &target, Iso3::identity(), &icp_config).unwrap())
    });
    group.finish();

    let mut group = c.benchmark_group("registration_global");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(10));
    let config = TemplateConfig::default();
    let model = TemplateModel::from_scan(
        &source.xyz,
        NormalOrientation::TowardViewpoint(Point3::origin()),
        &config,
    )
    .unwrap();
    group.bench_function("template_scan_in_scan", |b| {
        b.iter(|| {
            model
                .find(
                    black_box(&target.xyz),
                    NormalOrientation::TowardViewpoint(Point3::origin()),
                )
                .unwrap()
        })
    });
    group.finish();
}

/// A sphere of radius 0.25 m seen from one side by a 1 cm-noise sensor (≈ 400 points), with 30 %
/// clutter in the crop ball, as a calibration target's crop.
fn sphere_crop() -> Vec<Point3<f64>> {
    let mut rng = SplitMix64::new(7);
    let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    let center = Point3::new(12.0, 3.0, 1.6);
    let mut points = Vec::new();
    while points.len() < 400 {
        let (z, phi) = (2.0 * u() - 1.0, std::f64::consts::TAU * u());
        let r = (1.0 - z * z).sqrt();
        let n = nalgebra::Vector3::new(r * phi.cos(), r * phi.sin(), z);
        if n.x > 0.0 {
            continue; // the far side is hidden from a sensor at the origin
        }
        let noise = 0.01 * (u() + u() + u() - 1.5) * 2.0;
        points.push(center + n * (0.25 + noise));
    }
    for _ in 0..170 {
        let v = nalgebra::Vector3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 1.0;
        points.push(center + v);
    }
    points
}

fn sphere(c: &mut Criterion) {
    let points = sphere_crop();
    let config = SphereFitConfig::default();
    let mut group = c.benchmark_group("registration_sphere");
    group.bench_function("fit_sphere_ransac_570_points", |b| {
        b.iter(|| fit_sphere(black_box(&points), Some(0.25), &config).unwrap())
    });
    group.finish();
}

criterion_group!(benches, fine, sphere);
criterion_main!(benches);
