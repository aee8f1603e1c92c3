//! Encode and decode of the real Livox frame (`../shared/data/real/livox_frame.pcd`).
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use sitetwin_proto::codec::{decode, encode, CodecSpec};
use std::hint::black_box;
use std::path::Path;

fn livox() -> sitetwin_core::PointCloud {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/real/livox_frame.pcd");
    sitetwin_formats::read_cloud(&path).unwrap().cloud
}

fn codec(c: &mut Criterion) {
    let cloud = livox();
    let mut group = c.benchmark_group("quant_delta_zstd_livox");
    group.throughput(Throughput::Elements(cloud.len() as u64));
    for bits in [0u8, 8] {
        let spec = CodecSpec {
            intensity_bits: bits,
            ..CodecSpec::default()
        };
        let payload = encode(&cloud, &spec).unwrap();
        group.bench_function(format!("encode_i{bits}"), |b| {
            b.iter(|| encode(black_box(&cloud), &spec).unwrap())
        });
        group.bench_function(format!("decode_i{bits}"), |b| {
            b.iter(|| decode(black_box(&payload), &spec, cloud.len()).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, codec);
criterion_main!(benches);
