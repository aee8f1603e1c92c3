//! Encode and decode of the real Livox frame (`tests/data/real/livox_frame.pcd`).
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use sitetwin_proto::codec::{decode, encode, CodecId, CodecSpec};
use std::hint::black_box;

fn livox() -> sitetwin_core::PointCloud {
    let path = sitetwin_bench::real_data("livox_frame.pcd").unwrap_or_else(|e| panic!("{e}"));
    sitetwin_formats::read_cloud(&path).unwrap().cloud
}

fn codec(c: &mut Criterion) {
    let cloud = livox();
    for (id, name) in [
        (CodecId::QuantPredictHuffman, "quant_predict_huffman_livox"),
        (CodecId::QuantDeltaZstd, "quant_delta_zstd_livox"),
    ] {
        codec_group(c, &cloud, id, name);
    }
}

fn codec_group(c: &mut Criterion, cloud: &sitetwin_core::PointCloud, id: CodecId, name: &str) {
    let mut group = c.benchmark_group(name);
    group.throughput(Throughput::Elements(cloud.len() as u64));
    for bits in [0u8, 8] {
        let spec = CodecSpec {
            id,
            intensity_bits: bits,
            ..CodecSpec::default()
        };
        let payload = encode(cloud, &spec).unwrap();
        group.bench_function(format!("encode_i{bits}"), |b| {
            b.iter(|| encode(black_box(cloud), &spec).unwrap())
        });
        group.bench_function(format!("decode_i{bits}"), |b| {
            b.iter(|| decode(black_box(&payload), &spec, cloud.len()).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, codec);
criterion_main!(benches);
