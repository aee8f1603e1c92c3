//! Fusing site-frame points into the Bayesian elevation map (issue #5): one frame of the foundation loop's
//! cab LiDAR, fused again and again with advancing capture time (forgetting, gate and eqs 4–5 all run).
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use sitetwin_core::elevation::{ElevationMap, FusionConfig, ScanFrame};
use sitetwin_core::grid::GridSpec;
use sitetwin_core::transform_cloud;
use sitetwin_sim::{Scenario, ScenarioConfig};
use std::hint::black_box;

fn fuse(c: &mut Criterion) {
    let mut sim = Scenario::new(ScenarioConfig {
        duration_s: 1.0,
        ..ScenarioConfig::default()
    });
    let frame = sim.next_frame().unwrap();
    let site_from_sensor = frame.site_from_machine * frame.machine_from_sensor;
    let site = transform_cloud(&site_from_sensor, &frame.cloud);
    let t = site_from_sensor.translation.vector;
    let mut group = c.benchmark_group("elevation_map");
    group.throughput(Throughput::Elements(site.len() as u64));
    group.bench_function("insert_frame_bayes", |b| {
        let mut map = ElevationMap::new(GridSpec::default(), &FusionConfig::default());
        let source = map.source_id("cab").unwrap();
        let mut stamp_ns = frame.stamp_ns;
        b.iter(|| {
            stamp_ns += 100_000_000;
            let scan = ScanFrame {
                intensity: site.intensity.as_deref(),
                ..ScanFrame::new(black_box(&site.xyz), [t.x, t.y, t.z], stamp_ns, source)
            };
            map.insert_frame(&scan).unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, fuse);
criterion_main!(benches);
