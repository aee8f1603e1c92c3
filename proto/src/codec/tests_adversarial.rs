//! Adversarial inputs for every codec: range limits, half steps, non-finite values, duplicates, tiny frames,
//! corrupted payloads and hostile point counts.
#![allow(clippy::unwrap_used)]

use super::tests::{assert_within_bound, ALL_CODECS};
use super::*;
use proptest::prelude::*;

fn spec(id: CodecId) -> CodecSpec {
    CodecSpec {
        id,
        ..CodecSpec::default()
    }
}

fn round_trip(cloud: &PointCloud, spec: &CodecSpec) -> PointCloud {
    let payload = encode(cloud, spec).unwrap();
    let decoded = decode(&payload, spec, cloud.len()).unwrap();
    assert_within_bound(cloud, &decoded, spec);
    decoded
}

#[test]
fn coordinates_at_the_range_limit_round_trip_and_beyond_it_are_out_of_range() {
    // At 1 cm the grid holds |q| ≤ 2^50, i.e. |x| ≤ 1.1e13 m; alternate signs force ~52-bit residuals.
    let limit = 1.0e13f32;
    let inside = PointCloud::from_xyz(vec![
        [limit, -limit, limit],
        [-limit, limit, -limit],
        [0.0, 0.0, 0.0],
        [limit, limit, -limit],
    ]);
    let outside = PointCloud::from_xyz(vec![[0.0, 0.0, 0.0], [0.0, 2.0e13, 0.0]]);
    for id in ALL_CODECS {
        round_trip(&inside, &spec(id));
        assert!(
            matches!(
                encode(&outside, &spec(id)),
                Err(CodecError::OutOfRange { index: 1, .. })
            ),
            "{id:?}"
        );
    }
}

#[test]
fn non_finite_points_stay_invalid_and_an_all_invalid_frame_round_trips() {
    let mixed = PointCloud {
        xyz: vec![
            [f32::NAN, 0.0, 0.0],
            [1.0, 2.0, 3.0],
            [f32::INFINITY, 1.0, 1.0],
            [1.0, f32::NEG_INFINITY, 1.0],
            [1.01, 2.02, 3.03],
        ],
        intensity: Some(vec![f32::NAN, 5.0, 7.0, f32::INFINITY, 9.0]),
    };
    let all_invalid = PointCloud::from_xyz(vec![[f32::NAN; 3]; 17]);
    for id in ALL_CODECS {
        let decoded = round_trip(&mixed, &spec(id));
        let levels = decoded.intensity.unwrap();
        assert!(
            (levels[1] - 5.0).abs() <= 4.0 / 255.0 * 0.5 + 1e-5,
            "{id:?}"
        );
        assert!(
            (levels[4] - 9.0).abs() <= 4.0 / 255.0 * 0.5 + 1e-5,
            "{id:?}"
        );
        let decoded = round_trip(&all_invalid, &spec(id));
        assert!((0..17).all(|i| !decoded.is_valid(i)), "{id:?}");
    }
}

#[test]
fn empty_single_and_duplicate_point_frames_round_trip() {
    let single = PointCloud {
        xyz: vec![[-3.25, 0.005, 1e4]],
        intensity: Some(vec![42.0]),
    };
    let duplicates = PointCloud {
        xyz: vec![[12.345, -6.789, 0.5]; 5000],
        intensity: Some(vec![3.0; 5000]),
    };
    for id in ALL_CODECS {
        let decoded = round_trip(&PointCloud::default(), &spec(id));
        assert!(decoded.is_empty());
        let decoded = round_trip(&single, &spec(id));
        assert_eq!(decoded.intensity, Some(vec![42.0]), "{id:?}");
        let decoded = round_trip(&duplicates, &spec(id));
        assert!(decoded.xyz.iter().all(|p| *p == decoded.xyz[0]), "{id:?}");
    }
}

#[test]
fn a_hostile_point_count_is_rejected_without_allocating_for_it() {
    let cloud = PointCloud::from_xyz(vec![[1.0, 2.0, 3.0]; 10]);
    for id in ALL_CODECS {
        let payload = encode(&cloud, &spec(id)).unwrap();
        assert!(decode(&payload, &spec(id), MAX_POINTS_PER_FRAME).is_err());
        assert_eq!(
            decode(&payload, &spec(id), MAX_POINTS_PER_FRAME + 1),
            Err(CodecError::TooManyPoints(MAX_POINTS_PER_FRAME + 1))
        );
    }
}

/// Rings of a spinning LiDAR: 2048 columns, range varying smoothly with 2 cm noise, 1 in 10 columns without
/// a return, noisy intensity.
fn synthetic_rings(columns: u32) -> PointCloud {
    let step = 2.0 * std::f64::consts::PI / 2048.0;
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut noise = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut xyz = Vec::new();
    let mut intensity = Vec::new();
    for i in (0..columns).filter(|i| i % 10 != 3) {
        let a = step * f64::from(i);
        let r = 18.0 + 3.0 * (a * 5.0).sin() + 0.04 * noise();
        let z = 0.8 + 0.5 * f64::from(i / 2048);
        xyz.push([(r * a.cos()) as f32, (r * a.sin()) as f32, z as f32]);
        intensity.push((40.0 + 30.0 * noise()) as f32);
    }
    PointCloud {
        xyz,
        intensity: Some(intensity),
    }
}

#[test]
fn the_spin_predictor_beats_the_previous_point_delta_on_rings() {
    // 4 096 columns use the coarse contexts, 40 960 the fine ones.
    for columns in [4096, 40_960] {
        beats_the_previous_point_delta(&synthetic_rings(columns));
    }
}

fn beats_the_previous_point_delta(cloud: &PointCloud) {
    let cloud = cloud.clone();
    let xyz_only = CodecSpec {
        intensity_bits: 0,
        ..CodecSpec::default()
    };
    let new = encode(&cloud, &xyz_only).unwrap();
    let old = encode(
        &cloud,
        &CodecSpec {
            id: CodecId::QuantDeltaZstd,
            ..xyz_only
        },
    )
    .unwrap();
    // At least 5 % smaller, tables included.
    assert!(
        new.len() * 20 < old.len() * 19,
        "{} vs {}",
        new.len(),
        old.len()
    );
    round_trip(&cloud, &CodecSpec::default());
}

#[test]
fn reused_encoder_buffers_leave_no_trace_between_frames() {
    // The encoder keeps its buffers per thread: a large, a small and an XYZ-only frame in between must not
    // change the bytes of a frame encoded again.
    let big = synthetic_rings(40_960);
    let small = synthetic_rings(300);
    let spec = CodecSpec::default();
    let first = encode(&big, &spec).unwrap();
    encode(&small, &spec).unwrap();
    let xyz_only = CodecSpec {
        intensity_bits: 0,
        ..spec
    };
    encode(&big, &xyz_only).unwrap();
    assert_eq!(encode(&big, &spec).unwrap(), first);
    round_trip(&small, &spec);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn corrupted_payloads_decode_to_an_error_or_a_cloud_never_a_panic(
        flips in prop::collection::vec((any::<prop::sample::Index>(), 0u8..8), 1..8),
        id in prop::sample::select(ALL_CODECS.to_vec()),
    ) {
        let cloud = synthetic_rings(4096);
        let payload = encode(&cloud, &spec(id)).unwrap();
        let mut bad = payload.clone();
        for (at, bit) in flips {
            let i = at.index(bad.len());
            bad[i] ^= 1 << bit;
        }
        if let Ok(decoded) = decode(&bad, &spec(id), cloud.len()) {
            prop_assert_eq!(decoded.len(), cloud.len());
        }
    }
}
