//! Every codec round-trips every real file in `tests/data/real/` within its guaranteed error bound.
//!
//! Lives here, not in `proto/`, because it needs the readers of `sitetwin-formats` (proto stays below formats).
#![allow(missing_docs, clippy::unwrap_used)]

use sitetwin_core::PointCloud;
use sitetwin_proto::codec::{decode, encode, error_bound_violation, CodecId, CodecSpec};
use std::path::PathBuf;

const FILES: [&str; 6] = [
    "livox_frame.pcd",
    "small_gicp_source.ply",
    "small_gicp_target.ply",
    "autzen_trim.laz",
    "simple.las",
    "simple.laz",
];

/// `tests/data/real/<file>` through the crate's one helper; panics with its message when the file is missing.
fn real(file: &str) -> PathBuf {
    sitetwin_bench::real_data(file).unwrap_or_else(|e| panic!("{e}"))
}

fn check(file: &str, cloud: &PointCloud, spec: &CodecSpec) -> usize {
    let payload = encode(cloud, spec).unwrap();
    let decoded = decode(&payload, spec, cloud.len()).unwrap();
    if let Some(violation) = error_bound_violation(cloud, &decoded, spec) {
        panic!("{file} {spec:?}: {violation}");
    }
    if let (Some(original), Some(levels), 8) =
        (&cloud.intensity, &decoded.intensity, spec.intensity_bits)
    {
        let finite = || original.iter().filter(|x| x.is_finite());
        let lo = finite().fold(f32::INFINITY, |a, &b| a.min(b));
        let hi = finite().fold(f32::NEG_INFINITY, |a, &b| a.max(b));
        // Half a level plus float32 rounding of `lo + k·step`.
        let tolerance = (hi - lo) / 255.0 * 0.5 + 1e-5 * hi.abs().max(1.0);
        for (i, (a, b)) in original.iter().zip(levels).enumerate() {
            if cloud.is_valid(i) && a.is_finite() {
                assert!(
                    (a - b).abs() <= tolerance,
                    "{file} intensity {i}: {a} → {b}"
                );
            }
        }
    }
    payload.len()
}

#[test]
fn every_codec_round_trips_every_real_file_within_the_bound() {
    for file in FILES {
        let cloud = sitetwin_formats::read_cloud(&real(file)).unwrap().cloud;
        assert!(!cloud.is_empty(), "{file}");
        for id in [CodecId::QuantDeltaZstd, CodecId::QuantPredictHuffman] {
            for (resolution_m, intensity_bits) in [(0.01, 8), (0.01, 0), (0.001, 8)] {
                let spec = CodecSpec {
                    id,
                    resolution_m,
                    intensity_bits,
                };
                check(file, &cloud, &spec);
            }
        }
    }
}

#[test]
fn the_default_codec_is_smaller_than_the_foundation_one_on_the_livox_frame() {
    let cloud = sitetwin_formats::read_cloud(&real("livox_frame.pcd"))
        .unwrap()
        .cloud;
    for intensity_bits in [0, 8] {
        let new = CodecSpec {
            intensity_bits,
            ..CodecSpec::default()
        };
        let old = CodecSpec {
            id: CodecId::QuantDeltaZstd,
            ..new
        };
        let (new_bytes, old_bytes) = (check("livox", &cloud, &new), check("livox", &cloud, &old));
        // The size target: at most 0.85 × the Cloudini-algorithm codec.
        assert!(
            new_bytes * 100 <= old_bytes * 85,
            "{intensity_bits}-bit intensity: {new_bytes} B vs {old_bytes} B"
        );
    }
}
