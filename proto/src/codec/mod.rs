//! Point-cloud codecs behind a [`CodecId`].
//!
//! A codec turns a [`PointCloud`] into the `payload` of a `CloudFrame` and back. The frame carries the codec
//! id and its parameters, so a new codec is added under a new id without changing the contract.

mod bits;
mod contexts;
mod fused;
mod huffman;
mod predict;
mod predict_huffman;
mod predict_huffman_decode;
mod quant_delta;
pub(crate) mod varint;

use sitetwin_core::PointCloud;

/// Identifies a payload encoding on the wire. Ids are never reused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CodecId {
    /// Quantise, delta-code in point order, zigzag varints, zstd (see [`CodecSpec`]); the foundation codec,
    /// Cloudini's algorithm. Still decoded; no longer the default.
    QuantDeltaZstd,
    /// Quantise, predict each point from the previous one rotated by the ring's azimuth step (plain delta when
    /// that is cheaper), code the residuals and 8-bit intensity with per-frame context Huffman tables. Keeps
    /// point order. The default.
    QuantPredictHuffman,
}

/// A codec and its parameters, as carried by a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CodecSpec {
    /// Which codec.
    pub id: CodecId,
    /// Quantisation step for x, y, z, metres. The XYZ error is at most `resolution_m / 2`
    /// (plus the float32 rounding of the decoded value).
    pub resolution_m: f64,
    /// Bits of intensity per point: 0 drops intensity, 8 keeps it on 256 levels over the frame's range.
    pub intensity_bits: u8,
}

impl CodecSpec {
    /// Checks the parameters: a positive finite resolution and 0 or 8 intensity bits.
    pub fn validate(&self) -> Result<(), CodecError> {
        validate(self)
    }
}

impl Default for CodecSpec {
    fn default() -> Self {
        Self {
            id: CodecId::QuantPredictHuffman,
            resolution_m: 0.01,
            intensity_bits: 8,
        }
    }
}

/// The largest number of points a single frame may hold (bounds memory on hostile input).
pub const MAX_POINTS_PER_FRAME: usize = 1 << 24;

/// What can go wrong encoding or decoding a payload.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CodecError {
    /// The resolution is not a positive finite number of metres.
    #[error("codec resolution must be positive and finite, got {0} m")]
    BadResolution(f64),
    /// Intensity bit depth other than 0 or 8.
    #[error("codec intensity_bits must be 0 or 8, got {0}")]
    BadIntensityBits(u32),
    /// A coordinate too large to quantise at the requested resolution.
    #[error("point {index} coordinate {value} m is out of range at resolution {resolution_m} m")]
    OutOfRange {
        /// Point index.
        index: usize,
        /// Offending value, metres.
        value: f64,
        /// Resolution in use.
        resolution_m: f64,
    },
    /// More points than [`MAX_POINTS_PER_FRAME`].
    #[error("frame has {0} points, more than the limit of {MAX_POINTS_PER_FRAME}")]
    TooManyPoints(usize),
    /// The payload ends early or is malformed.
    #[error("corrupt payload: {0}")]
    Corrupt(String),
    /// The payload's own format version is unknown.
    #[error("payload format version {0} is not supported")]
    UnsupportedPayloadVersion(u8),
}

/// Encodes `cloud` with `spec`.
pub fn encode(cloud: &PointCloud, spec: &CodecSpec) -> Result<Vec<u8>, CodecError> {
    validate(spec)?;
    if cloud.len() > MAX_POINTS_PER_FRAME {
        return Err(CodecError::TooManyPoints(cloud.len()));
    }
    match spec.id {
        CodecId::QuantDeltaZstd => quant_delta::encode(cloud, spec),
        CodecId::QuantPredictHuffman => predict_huffman::encode(cloud, spec),
    }
}

/// Decodes a payload of `point_count` points written with `spec`.
pub fn decode(
    payload: &[u8],
    spec: &CodecSpec,
    point_count: usize,
) -> Result<PointCloud, CodecError> {
    validate(spec)?;
    if point_count > MAX_POINTS_PER_FRAME {
        return Err(CodecError::TooManyPoints(point_count));
    }
    match spec.id {
        CodecId::QuantDeltaZstd => quant_delta::decode(payload, spec, point_count),
        CodecId::QuantPredictHuffman => predict_huffman_decode::decode(payload, spec, point_count),
    }
}

/// The guaranteed bound on `|decoded − original|` for one coordinate of magnitude `abs_m`.
///
/// `resolution_m / 2` from quantisation, plus half a float32 ulp at the decoded magnitude.
pub fn max_error_bound_m(spec: &CodecSpec, abs_m: f64) -> f64 {
    let half_ulp = (abs_m + spec.resolution_m) * f64::from(f32::EPSILON) * 0.5;
    spec.resolution_m * 0.5 * (1.0 + 1e-12) + half_ulp
}

/// Where `decoded` breaks the codec's guarantee for `original`: a point count that differs, an
/// invalid point that came back valid, or a coordinate off by more than [`max_error_bound_m`].
/// `None` when the guarantee holds (for tests and benchmarks of every codec).
pub fn error_bound_violation(
    original: &PointCloud,
    decoded: &PointCloud,
    spec: &CodecSpec,
) -> Option<String> {
    if original.len() != decoded.len() {
        return Some(format!(
            "{} points came back as {}",
            original.len(),
            decoded.len()
        ));
    }
    for (i, (a, b)) in original.xyz.iter().zip(&decoded.xyz).enumerate() {
        if !original.is_valid(i) {
            if decoded.is_valid(i) {
                return Some(format!("invalid point {i} came back valid"));
            }
            continue;
        }
        for k in 0..3 {
            let err = (f64::from(a[k]) - f64::from(b[k])).abs();
            let bound = max_error_bound_m(spec, f64::from(a[k]).abs());
            if err.is_nan() || err > bound {
                return Some(format!(
                    "point {i} axis {k}: {} → {} err {err} > {bound}",
                    a[k], b[k]
                ));
            }
        }
    }
    None
}

fn validate(spec: &CodecSpec) -> Result<(), CodecError> {
    if !(spec.resolution_m.is_finite() && spec.resolution_m > 0.0) {
        return Err(CodecError::BadResolution(spec.resolution_m));
    }
    if spec.intensity_bits != 0 && spec.intensity_bits != 8 {
        return Err(CodecError::BadIntensityBits(u32::from(spec.intensity_bits)));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_adversarial;
