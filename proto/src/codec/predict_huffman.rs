//! `CODEC_ID_QUANT_PREDICT_HUFFMAN`: quantise, spin-predict in point order, context-coded static Huffman.
//!
//! 1. Quantise each coordinate to `q = round(x / r)` (so `|q·r − x| ≤ r/2`), exactly as the foundation codec.
//! 2. Predict each valid point from the previous one with the [`SpinPredictor`] and zigzag the residual.
//! 3. Code residual symbols (see [`split_residual`]) with one static Huffman table per context: x by the bit
//!    length of the previous point's x residual, y by this point's x residual, z by the larger of x and y (the
//!    conditional coding of correlated components, as in JPEG-LS's context modelling, Weinberger et al. 2000).
//!    Intensity is quantised to 8 bits as in the foundation codec and coded by one table per 16-level band of
//!    the previous point's intensity.
//! 4. Two passes: count symbols, build the tables ([`code_lengths`]), then write one LSB-first bit stream.
//!
//! Payload layout (little endian):
//! `version u8 = 1 | flags u8 (bit0 mask, bit1 intensity) | cos f64 | sin f64 | [intensity_min f32,
//! intensity_step f32] | [validity bitmap] | 39 xyz code tables | [16 intensity code tables] | bit stream`.

use super::bits::{BitReader, BitWriter};
use super::huffman::{code_lengths, read_lengths, write_lengths, HuffmanTable};
use super::predict::{
    context_of, join_residual, raw_bits_after, round_to_i64, split_residual, unzigzag, zigzag,
    SpinPredictor, CONTEXTS, RESIDUAL_SYMBOLS,
};
use super::quant_delta::{bitmap, intensity_range, read_f32, MAX_Q};
use super::{CodecError, CodecSpec};
use sitetwin_core::PointCloud;

const PAYLOAD_VERSION: u8 = 1;
const FLAG_MASK: u8 = 1;
const FLAG_INTENSITY: u8 = 2;
/// Intensity contexts: the previous code's top four bits.
const INTENSITY_CONTEXTS: usize = 16;
const INTENSITY_SYMBOLS: usize = 256;

/// Every table family is laid out with this stride in the flat count and code arrays.
const STRIDE: usize = INTENSITY_SYMBOLS;
/// Tables: x, y, z contexts, then intensity contexts.
const TABLES: usize = 3 * CONTEXTS + INTENSITY_CONTEXTS;

fn intensity_context(prev_code: u8) -> usize {
    usize::from(prev_code >> 4)
}

/// `round(x / r)` as in the foundation codec (same bound, same out-of-range rule), with a libm-free rounding.
fn quantize(x: f32, resolution_m: f64, index: usize) -> Result<i64, CodecError> {
    let v = f64::from(x) / resolution_m;
    if v.is_nan() || v.abs() > MAX_Q {
        return Err(CodecError::OutOfRange {
            index,
            value: f64::from(x),
            resolution_m,
        });
    }
    Ok(round_to_i64(v))
}

/// The 8-bit level of `x` on `lo + k·step`; non-finite values map to level 0 (as in the foundation codec).
fn intensity_level(x: f32, lo: f32, step: f32) -> u8 {
    if !x.is_finite() || step <= 0.0 {
        return 0;
    }
    round_to_i64(f64::from((x - lo) / step)).clamp(0, 255) as u8
}

/// Encodes `cloud` (see the module docs for the layout).
pub fn encode(cloud: &PointCloud, spec: &CodecSpec) -> Result<Vec<u8>, CodecError> {
    let n = cloud.len();
    let valid: Vec<bool> = cloud
        .xyz
        .iter()
        .map(|p| p.iter().all(|c| c.is_finite()))
        .collect();
    let mut q = Vec::with_capacity(n);
    for (i, p) in cloud.xyz.iter().enumerate().filter(|(i, _)| valid[*i]) {
        let r = spec.resolution_m;
        q.push([
            quantize(p[0], r, i)?,
            quantize(p[1], r, i)?,
            quantize(p[2], r, i)?,
        ]);
    }
    let intensity = match (&cloud.intensity, spec.intensity_bits) {
        (Some(values), 8) if values.len() == n => {
            let (lo, step) = intensity_range(values, &valid);
            let levels: Vec<u8> = values
                .iter()
                .zip(&valid)
                .filter(|(_, &v)| v)
                .map(|(&x, _)| intensity_level(x, lo, step))
                .collect();
            Some((lo, step, levels))
        }
        (Some(values), 8) => {
            return Err(CodecError::Corrupt(format!(
                "intensity has {} values for {n} points",
                values.len()
            )))
        }
        _ => None,
    };
    let spin = SpinPredictor::fit(&q);
    let levels = intensity.as_ref().map(|(_, _, l)| l.as_slice());

    let mut counts = vec![0u32; TABLES * STRIDE];
    walk(&q, levels, spin, |slot, _, _| counts[slot] += 1);

    let mut out = vec![PAYLOAD_VERSION, 0];
    out.extend(spin.cos.to_le_bytes());
    out.extend(spin.sin.to_le_bytes());
    let mut flags = 0;
    if let Some((lo, step, _)) = &intensity {
        flags |= FLAG_INTENSITY;
        out.extend(lo.to_le_bytes());
        out.extend(step.to_le_bytes());
    }
    if q.len() < n {
        flags |= FLAG_MASK;
        out.extend(bitmap(&valid));
    }
    out[1] = flags;
    let used_tables = if levels.is_some() {
        TABLES
    } else {
        3 * CONTEXTS
    };
    let mut codes = vec![0u32; TABLES * STRIDE];
    for t in 0..used_tables {
        let alphabet = if t < 3 * CONTEXTS {
            RESIDUAL_SYMBOLS
        } else {
            INTENSITY_SYMBOLS
        };
        let lengths = code_lengths(&counts[t * STRIDE..t * STRIDE + alphabet]);
        write_lengths(&mut out, &lengths);
        let table = HuffmanTable::from_lengths(&lengths)?;
        codes[t * STRIDE..t * STRIDE + alphabet].copy_from_slice(table.codes());
    }

    let mut bits = BitWriter::with_capacity(q.len() * 2 + 64);
    walk(&q, levels, spin, |slot, raw, raw_count| {
        let code = codes[slot];
        bits.put(u64::from(code & 0xffff), code >> 16);
        bits.put_long(raw, raw_count);
    });
    out.extend(bits.finish());
    Ok(out)
}

/// Visits every code of the stream in order as `(table · STRIDE + symbol, raw bits, raw count)`.
#[inline(always)]
fn walk(
    q: &[[i64; 3]],
    levels: Option<&[u8]>,
    spin: SpinPredictor,
    mut emit: impl FnMut(usize, u64, u32),
) {
    let mut prev = [0i64; 3];
    let mut ctx_x = 0;
    let mut prev_level = 0u8;
    for (i, &point) in q.iter().enumerate() {
        let pred = spin.predict(prev);
        let v = [0, 1, 2].map(|k| zigzag(point[k].wrapping_sub(pred[k])));
        let ctx = [ctx_x, context_of(v[0]), context_of(v[0].max(v[1]))];
        for k in 0..3 {
            let (symbol, raw, raw_count) = split_residual(v[k]);
            emit((k * CONTEXTS + ctx[k]) * STRIDE + symbol, raw, raw_count);
        }
        ctx_x = ctx[1];
        prev = point;
        if let Some(level) = levels.and_then(|l| l.get(i)).copied() {
            let table = 3 * CONTEXTS + intensity_context(prev_level);
            emit(table * STRIDE + usize::from(level), 0, 0);
            prev_level = level;
        }
    }
}

/// Decodes a payload of `n` points.
pub fn decode(payload: &[u8], spec: &CodecSpec, n: usize) -> Result<PointCloud, CodecError> {
    let corrupt = |what: &str| CodecError::Corrupt(what.to_string());
    let (&version, rest) = payload
        .split_first()
        .ok_or_else(|| corrupt("empty payload"))?;
    if version != PAYLOAD_VERSION {
        return Err(CodecError::UnsupportedPayloadVersion(version));
    }
    let (&flags, mut rest) = rest.split_first().ok_or_else(|| corrupt("missing flags"))?;
    if flags & !(FLAG_MASK | FLAG_INTENSITY) != 0 {
        return Err(corrupt("unknown flags"));
    }
    let spin = SpinPredictor {
        cos: read_f64(&mut rest).ok_or_else(|| corrupt("truncated predictor"))?,
        sin: read_f64(&mut rest).ok_or_else(|| corrupt("truncated predictor"))?,
    };
    if ![spin.cos, spin.sin]
        .iter()
        .all(|c| (-1.0..=1.0).contains(c))
    {
        return Err(corrupt("predictor rotation out of range"));
    }
    let intensity_params = if flags & FLAG_INTENSITY != 0 {
        let lo = read_f32(&mut rest).ok_or_else(|| corrupt("truncated intensity range"))?;
        let step = read_f32(&mut rest).ok_or_else(|| corrupt("truncated intensity range"))?;
        Some((lo, step))
    } else {
        None
    };
    let valid: Vec<bool> = if flags & FLAG_MASK != 0 {
        let bytes = rest
            .get(..n.div_ceil(8))
            .ok_or_else(|| corrupt("truncated validity mask"))?;
        rest = &rest[bytes.len()..];
        (0..n).map(|i| bytes[i / 8] & (1 << (i % 8)) != 0).collect()
    } else {
        // Every point costs at least three code bits: reject a count the payload cannot hold before allocating.
        if n > rest.len().saturating_mul(8) / 3 {
            return Err(corrupt("point count exceeds what the payload can hold"));
        }
        vec![true; n]
    };
    let mut tables = Vec::with_capacity(TABLES);
    for _ in 0..3 * CONTEXTS {
        tables.push(HuffmanTable::from_lengths(&read_lengths(
            &mut rest,
            RESIDUAL_SYMBOLS,
        )?)?);
    }
    if intensity_params.is_some() {
        for _ in 0..INTENSITY_CONTEXTS {
            tables.push(HuffmanTable::from_lengths(&read_lengths(
                &mut rest,
                INTENSITY_SYMBOLS,
            )?)?);
        }
    }
    let n_valid = valid.iter().filter(|&&v| v).count();
    if n_valid > rest.len().saturating_mul(8) / 3 {
        return Err(corrupt("point count exceeds what the payload can hold"));
    }

    let mut input = BitReader::new(rest);
    let mut xyz = vec![[f32::NAN; 3]; n];
    let mut intensity = intensity_params.map(|_| vec![f32::NAN; n]);
    let (lo, step) = intensity_params.unwrap_or((0.0, 0.0));
    let mut prev = [0i64; 3];
    let mut ctx_x = 0;
    let mut prev_level = 0u8;
    for i in (0..n).filter(|&i| valid[i]) {
        let pred = spin.predict(prev);
        let vx = read_residual(&tables[ctx_x], &mut input)?;
        let vy = read_residual(&tables[CONTEXTS + context_of(vx)], &mut input)?;
        let vz = read_residual(&tables[2 * CONTEXTS + context_of(vx.max(vy))], &mut input)?;
        let mut point = [0i64; 3];
        for (k, v) in [vx, vy, vz].into_iter().enumerate() {
            point[k] = pred[k]
                .checked_add(unzigzag(v))
                .filter(|c| (*c as f64).abs() <= MAX_Q)
                .ok_or_else(|| corrupt("coordinate out of range"))?;
            xyz[i][k] = (point[k] as f64 * spec.resolution_m) as f32;
        }
        ctx_x = context_of(vx);
        prev = point;
        if let Some(out) = intensity.as_mut() {
            let table = &tables[3 * CONTEXTS + intensity_context(prev_level)];
            let level = table.get(&mut input)? as u8;
            out[i] = lo + f32::from(level) * step;
            prev_level = level;
        }
        if input.overran() {
            return Err(corrupt("truncated bit stream"));
        }
    }
    if input.overran() || input.bytes_left() > 0 {
        return Err(corrupt("bit stream length does not match the points"));
    }
    Ok(PointCloud { xyz, intensity })
}

fn read_residual(table: &HuffmanTable, input: &mut BitReader) -> Result<u64, CodecError> {
    let symbol = table.get(input)?;
    let raw = input.get(raw_bits_after(symbol));
    Ok(join_residual(symbol, raw))
}

fn read_f64(buf: &mut &[u8]) -> Option<f64> {
    let (head, tail) = buf.split_first_chunk::<8>()?;
    *buf = tail;
    Some(f64::from_le_bytes(*head))
}
