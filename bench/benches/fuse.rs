//! Fusing site-frame points into the tiled elevation map (plain-mean rule).
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use sitetwin_core::grid::{ElevationMap, GridSpec};
use sitetwin_core::transform_cloud;
use sitetwin_sim::{Scenario, ScenarioConfig};
use std::hint::black_box;

fn fuse(c: &mut Criterion) {
    let mut sim = Scenario::new(ScenarioConfig {
        duration_s: 1.0,
        ..ScenarioConfig::default()
    });
    let frame = sim.next_frame().unwrap();
    let site = transform_cloud(
        &(frame.site_from_machine * frame.machine_from_sensor),
        &frame.cloud,
    );
    let mut group = c.benchmark_group("elevation_map");
    group.throughput(Throughput::Elements(site.len() as u64));
    group.bench_function("insert_points_mean", |b| {
        let mut map = ElevationMap::new(GridSpec::default());
        b.iter(|| map.insert_points(black_box(&site.xyz), frame.stamp_ns))
    });
    group.finish();
}

criterion_group!(benches, fuse);
criterion_main!(benches);
