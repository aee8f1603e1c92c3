//! Round-trip and adversarial tests of the codecs.
#![allow(clippy::unwrap_used)]

use super::*;
use proptest::prelude::*;

pub(super) fn assert_within_bound(original: &PointCloud, decoded: &PointCloud, spec: &CodecSpec) {
    if let Some(violation) = error_bound_violation(original, decoded, spec) {
        panic!("{violation}");
    }
}

fn coordinate() -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => -500.0f32..500.0,
        1 => -20_000.0f32..20_000.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
    ]
}

/// Every codec id, oldest first.
pub(super) const ALL_CODECS: [CodecId; 2] = [CodecId::QuantDeltaZstd, CodecId::QuantPredictHuffman];

fn codec_id() -> impl Strategy<Value = CodecId> {
    prop::sample::select(ALL_CODECS.to_vec())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn round_trip_error_is_bounded(
        pts in prop::collection::vec((coordinate(), coordinate(), coordinate(), 0.0f32..1000.0), 0..400),
        res_exp in -4i32..0,
        id in codec_id(),
    ) {
        let spec = CodecSpec { id, resolution_m: 10f64.powi(res_exp) * 5.0, ..CodecSpec::default() };
        let cloud = PointCloud {
            xyz: pts.iter().map(|p| [p.0, p.1, p.2]).collect(),
            intensity: Some(pts.iter().map(|p| p.3).collect()),
        };
        let payload = encode(&cloud, &spec).unwrap();
        let decoded = decode(&payload, &spec, cloud.len()).unwrap();
        assert_within_bound(&cloud, &decoded, &spec);
        let (lo, hi) = pts.iter().filter(|p| p.0.is_finite() && p.1.is_finite() && p.2.is_finite())
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), p| (lo.min(p.3), hi.max(p.3)));
        let step = if lo <= hi { (hi - lo) / 255.0 } else { 0.0 };
        for (i, (a, b)) in cloud.intensity.as_ref().unwrap().iter()
            .zip(decoded.intensity.as_ref().unwrap()).enumerate() {
            if cloud.is_valid(i) {
                prop_assert!((a - b).abs() <= step * 0.5 + 1e-3 * hi.abs().max(1.0), "intensity {a} → {b}");
            }
        }
    }

    #[test]
    fn decoding_garbage_never_panics(
        bytes in prop::collection::vec(any::<u8>(), 0..200),
        n in 0usize..300,
        id in codec_id(),
    ) {
        let _ = decode(&bytes, &CodecSpec { id, ..CodecSpec::default() }, n);
    }
}

#[test]
fn adversarial_half_step_values_stay_within_bound() {
    // Values exactly between two quantisation steps, and next to them, at several magnitudes.
    let spec = CodecSpec::default();
    let mut xyz = Vec::new();
    for base in [0.0f64, 1.0, 143.995, 1024.0, 9_999.0] {
        for k in -3i32..=3 {
            let x = base + 0.005 + f64::from(k) * 1e-7;
            xyz.push([x as f32, -(x as f32), (x * 0.5) as f32]);
        }
    }
    let cloud = PointCloud::from_xyz(xyz);
    let decoded = decode(&encode(&cloud, &spec).unwrap(), &spec, cloud.len()).unwrap();
    assert_within_bound(&cloud, &decoded, &spec);
}

#[test]
fn intensity_is_dropped_at_zero_bits() {
    let spec = CodecSpec {
        intensity_bits: 0,
        ..CodecSpec::default()
    };
    let cloud = PointCloud {
        xyz: vec![[1.0, 2.0, 3.0]],
        intensity: Some(vec![7.0]),
    };
    let decoded = decode(&encode(&cloud, &spec).unwrap(), &spec, 1).unwrap();
    assert_eq!(decoded.intensity, None);
}

#[test]
fn every_truncation_is_an_error_not_a_panic() {
    let cloud = PointCloud {
        xyz: (0..500)
            .map(|i| [i as f32 * 0.1, (i % 7) as f32, f32::NAN.min(i as f32)])
            .collect(),
        intensity: Some((0..500).map(|i| i as f32).collect()),
    };
    let spec = CodecSpec::default();
    let payload = encode(&cloud, &spec).unwrap();
    for cut in 0..payload.len() {
        assert!(
            decode(&payload[..cut], &spec, cloud.len()).is_err(),
            "cut at {cut}"
        );
    }
    assert!(
        decode(&payload, &spec, cloud.len() + 1).is_err(),
        "wrong point count"
    );
}

#[test]
fn rejects_bad_parameters_and_huge_coordinates() {
    let cloud = PointCloud::from_xyz(vec![[1.0e30, 0.0, 0.0]]);
    assert!(matches!(
        encode(&cloud, &CodecSpec::default()),
        Err(CodecError::OutOfRange { index: 0, .. })
    ));
    let bad = CodecSpec {
        resolution_m: 0.0,
        ..CodecSpec::default()
    };
    assert_eq!(
        encode(&PointCloud::default(), &bad),
        Err(CodecError::BadResolution(0.0))
    );
    let bad = CodecSpec {
        intensity_bits: 4,
        ..CodecSpec::default()
    };
    assert_eq!(decode(&[], &bad, 0), Err(CodecError::BadIntensityBits(4)));
}
