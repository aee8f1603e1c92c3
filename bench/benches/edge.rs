//! The edge pipeline's stages on one grading cab frame (the excavator digging, its arm in view):
//! the filters (range + kinematic self-filter + voxel grid), the voxel grid alone, and de-skew.
//! `sitetwin bench edge` times the whole pipeline over many frames.
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use sitetwin_edge_agent::process::FrameFilter;
use sitetwin_edge_agent::source::SiteSource;
use sitetwin_edge_agent::{
    EdgeConfig, FilterConfig, PoseConfig, PoseEstimator, PoseMode, SelfFilterConfig,
};
use sitetwin_sim::site::SiteSim;
use std::hint::black_box;

fn edge(c: &mut Criterion) {
    let mut sim = SiteSim::named("grading", 42, Some(30.0))
        .unwrap()
        .only(&["excavator1"])
        .unwrap();
    let mut poses = PoseEstimator::new(PoseConfig {
        mode: PoseMode::Source,
        ..PoseConfig::default()
    })
    .unwrap();
    let mut frame = None;
    while let Some(f) = sim.next_frame() {
        poses.ingest_source_pose(f.stamp_ns, f.site_from_machine);
        if (f.stamp_ns - sitetwin_sim::SIM_EPOCH_NS) as f64 * 1e-9 > 20.0 && frame.is_none() {
            frame = Some(SiteSource::frame(f, "excavator1/lidar".into()));
        } else if frame.is_some() {
            break; // one pose past the frame, for de-skew's interpolation
        }
    }
    let (frame, times) = frame.unwrap();
    let config = |voxel_m| EdgeConfig {
        filter: FilterConfig {
            voxel_m,
            ..FilterConfig::default()
        },
        self_filter: SelfFilterConfig {
            enabled: true,
            ..SelfFilterConfig::default()
        },
        ..EdgeConfig::default()
    };
    let mut group = c.benchmark_group("edge");
    group.throughput(Throughput::Elements(frame.cloud.len() as u64));
    for voxel_m in [0.0, 0.1] {
        let filter = FrameFilter::new(&config(voxel_m));
        group.bench_function(format!("filters_voxel_{voxel_m}m"), |b| {
            b.iter(|| filter.apply(black_box(&frame)))
        });
    }
    group.bench_function("voxel_keep_0.1m", |b| {
        b.iter(|| sitetwin_core::voxel::voxel_keep(black_box(&frame.cloud.xyz), 0.1))
    });
    group.bench_function("deskew_5ms_knots", |b| {
        b.iter(|| {
            poses
                .deskew_frame(
                    black_box(&frame.cloud),
                    &times,
                    frame.stamp_ns,
                    &frame.machine_from_sensor,
                )
                .unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, edge);
criterion_main!(benches);
