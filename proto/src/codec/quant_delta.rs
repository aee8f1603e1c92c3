//! `CODEC_ID_QUANT_DELTA_ZSTD`: the foundation codec.
//!
//! Each coordinate is quantised to `q = round(x / r)`, so `|q·r − x| ≤ r/2`. Valid points are delta-coded in
//! point order (`q_i − q_{i−1}`), zigzag-mapped and written as LEB128 varints; intensity is mapped linearly onto
//! 256 levels over the frame's range. Invalid (non-finite) points are kept in place by a validity bitmap and
//! decode as NaN. The body is one zstd frame.
//!
//! Payload layout (little endian):
//! `version u8 = 1 | flags u8 (bit0 mask, bit1 intensity) | [intensity_min f32, intensity_step f32] |
//! body_len u32 | zstd(body)` with `body = [bitmap] varints(dx dy dz)… [intensity u8…]`.

use super::varint::{get_u64, put_u64, unzigzag, zigzag};
use super::{CodecError, CodecSpec};
use sitetwin_core::PointCloud;

const PAYLOAD_VERSION: u8 = 1;
const FLAG_MASK: u8 = 1;
const FLAG_INTENSITY: u8 = 2;
const ZSTD_LEVEL: i32 = 1;
/// Largest quantised magnitude accepted (keeps deltas and `q·r` exact in f64).
pub(super) const MAX_Q: f64 = (1u64 << 50) as f64;

pub fn encode(cloud: &PointCloud, spec: &CodecSpec) -> Result<Vec<u8>, CodecError> {
    let n = cloud.len();
    let valid: Vec<bool> = (0..n).map(|i| cloud.is_valid(i)).collect();
    let n_valid = valid.iter().filter(|&&v| v).count();
    let intensity = match (&cloud.intensity, spec.intensity_bits) {
        (Some(values), 8) if values.len() == n => Some(values.as_slice()),
        (Some(values), 8) => {
            return Err(CodecError::Corrupt(format!(
                "intensity has {} values for {n} points",
                values.len()
            )))
        }
        _ => None,
    };

    let mut flags = 0;
    let mut header = vec![PAYLOAD_VERSION, 0];
    let mut body = Vec::with_capacity(n_valid * 4 + n / 8 + 1);
    if n_valid < n {
        flags |= FLAG_MASK;
        body.extend(bitmap(&valid));
    }

    let mut prev = [0i64; 3];
    for (i, p) in cloud.xyz.iter().enumerate().filter(|(i, _)| valid[*i]) {
        for k in 0..3 {
            let q = quantize(f64::from(p[k]), spec.resolution_m, i)?;
            put_u64(&mut body, zigzag(q - prev[k]));
            prev[k] = q;
        }
    }

    if let Some(values) = intensity {
        flags |= FLAG_INTENSITY;
        let (lo, step) = intensity_range(values, &valid);
        header.extend(lo.to_le_bytes());
        header.extend(step.to_le_bytes());
        body.extend(
            values
                .iter()
                .zip(&valid)
                .filter(|(_, &v)| v)
                .map(|(&x, _)| intensity_code(x, lo, step)),
        );
    }
    header[1] = flags;

    let body_len = u32::try_from(body.len())
        .map_err(|_| CodecError::Corrupt(format!("body of {} bytes is too large", body.len())))?;
    header.extend(body_len.to_le_bytes());
    let compressed = zstd::bulk::compress(&body, ZSTD_LEVEL)
        .map_err(|e| CodecError::Corrupt(format!("zstd compression failed: {e}")))?;
    header.extend(compressed);
    Ok(header)
}

pub fn decode(payload: &[u8], spec: &CodecSpec, n: usize) -> Result<PointCloud, CodecError> {
    let corrupt = |what: &str| CodecError::Corrupt(what.to_string());
    let (flags, mut rest) =
        read_version_and_flags(payload, PAYLOAD_VERSION, FLAG_MASK | FLAG_INTENSITY)?;
    let intensity_params = read_intensity_range(flags & FLAG_INTENSITY != 0, &mut rest)?;
    let body_len = read_u32(&mut rest).ok_or_else(|| corrupt("truncated body length"))? as usize;
    // Each valid point takes at most 3 × 10 varint bytes plus one intensity byte.
    let bound = n.div_ceil(8) + n * 31;
    if body_len > bound {
        return Err(corrupt("body length exceeds what the point count allows"));
    }
    let body = zstd::bulk::decompress(rest, body_len)
        .map_err(|e| CodecError::Corrupt(format!("zstd: {e}")))?;
    if body.len() != body_len {
        return Err(corrupt("body length does not match header"));
    }

    let mut pos = 0;
    let valid: Vec<bool> = if flags & FLAG_MASK != 0 {
        let bytes = body
            .get(..n.div_ceil(8))
            .ok_or_else(|| corrupt("truncated validity mask"))?;
        pos = bytes.len();
        (0..n).map(|i| bytes[i / 8] & (1 << (i % 8)) != 0).collect()
    } else {
        vec![true; n]
    };

    let mut xyz = vec![[f32::NAN; 3]; n];
    let mut q = [0i64; 3];
    for (p, _) in xyz.iter_mut().zip(&valid).filter(|(_, &v)| v) {
        for k in 0..3 {
            let delta = get_u64(&body, &mut pos).ok_or_else(|| corrupt("truncated coordinates"))?;
            q[k] = q[k]
                .checked_add(unzigzag(delta))
                .ok_or_else(|| corrupt("coordinate overflow"))?;
            p[k] = (q[k] as f64 * spec.resolution_m) as f32;
        }
    }

    let intensity = match intensity_params {
        Some((lo, step)) => {
            let mut out = vec![f32::NAN; n];
            for (slot, _) in out.iter_mut().zip(&valid).filter(|(_, &v)| v) {
                let code = *body
                    .get(pos)
                    .ok_or_else(|| corrupt("truncated intensity"))?;
                pos += 1;
                *slot = lo + f32::from(code) * step;
            }
            Some(out)
        }
        None => None,
    };
    if pos != body.len() {
        return Err(corrupt("trailing bytes after the last point"));
    }
    Ok(PointCloud { xyz, intensity })
}

fn quantize(x: f64, resolution_m: f64, index: usize) -> Result<i64, CodecError> {
    let q = (x / resolution_m).round();
    if q.abs() > MAX_Q {
        return Err(CodecError::OutOfRange {
            index,
            value: x,
            resolution_m,
        });
    }
    Ok(q as i64)
}

pub(super) fn bitmap(valid: &[bool]) -> Vec<u8> {
    let mut bytes = vec![0u8; valid.len().div_ceil(8)];
    for (i, _) in valid.iter().enumerate().filter(|(_, &v)| v) {
        bytes[i / 8] |= 1 << (i % 8);
    }
    bytes
}

/// Range of the finite intensities of valid points as `(min, step)` with `step = (max − min) / 255`.
pub(super) fn intensity_range(values: &[f32], valid: &[bool]) -> (f32, f32) {
    let (lo, hi) = values
        .iter()
        .zip(valid)
        .filter(|(x, &v)| v && x.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), (&x, _)| {
            (lo.min(x), hi.max(x))
        });
    if lo > hi {
        return (0.0, 0.0);
    }
    (lo, (hi - lo) / 255.0)
}

/// Non-finite intensities map to the lowest level.
fn intensity_code(x: f32, lo: f32, step: f32) -> u8 {
    if !x.is_finite() || step <= 0.0 {
        return 0;
    }
    ((x - lo) / step).round().clamp(0.0, 255.0) as u8
}

/// The first two bytes every payload of codecs 1 and 2 starts with: the codec's format `version`
/// and flags, none outside `known_flags`. Returns the flags and the bytes after them.
pub(super) fn read_version_and_flags(
    payload: &[u8],
    version: u8,
    known_flags: u8,
) -> Result<(u8, &[u8]), CodecError> {
    let corrupt = |what: &str| CodecError::Corrupt(what.to_string());
    let (&found, rest) = payload
        .split_first()
        .ok_or_else(|| corrupt("empty payload"))?;
    if found != version {
        return Err(CodecError::UnsupportedPayloadVersion(found));
    }
    let (&flags, rest) = rest.split_first().ok_or_else(|| corrupt("missing flags"))?;
    if flags & !known_flags != 0 {
        return Err(corrupt("unknown flags"));
    }
    Ok((flags, rest))
}

/// The intensity quantisation `(lo, step)` that follows the flags when the payload has intensity.
pub(super) fn read_intensity_range(
    has_intensity: bool,
    rest: &mut &[u8],
) -> Result<Option<(f32, f32)>, CodecError> {
    if !has_intensity {
        return Ok(None);
    }
    let truncated = || CodecError::Corrupt("truncated intensity range".into());
    let lo = read_f32(rest).ok_or_else(truncated)?;
    let step = read_f32(rest).ok_or_else(truncated)?;
    Ok(Some((lo, step)))
}

pub(super) fn read_f32(buf: &mut &[u8]) -> Option<f32> {
    let (head, tail) = buf.split_first_chunk::<4>()?;
    *buf = tail;
    Some(f32::from_le_bytes(*head))
}

pub(super) fn read_u32(buf: &mut &[u8]) -> Option<u32> {
    let (head, tail) = buf.split_first_chunk::<4>()?;
    *buf = tail;
    Some(u32::from_le_bytes(*head))
}
