//! `CODEC_ID_QUANT_PREDICT_HUFFMAN`: quantise, spin-predict in point order, context-coded static Huffman.
//!
//! 1. Quantise each coordinate to `q = round(x / r)` (so `|q·r − x| ≤ r/2`), exactly as the foundation codec.
//! 2. Predict each valid point from the previous one with the [`SpinPredictor`] and zigzag the residual.
//! 3. Code residual symbols (see [`split_residual`]) and 8-bit intensity levels (quantised as in the foundation
//!    codec) with one static Huffman table per context ([`ContextState`]).
//! 4. Two passes: count symbols, build the tables ([`code_lengths`]), then write one LSB-first bit stream.
//!
//! Payload layout (little endian):
//! `version u8 = 1 | flags u8 (bit0 mask, bit1 intensity, bit2 coarse contexts) | cos f64 | sin f64 | [intensity_min f32,
//! intensity_step f32] | [validity bitmap] | packed_len u32 | raw_len u32 | zstd(195 residual code tables
//! [128 intensity code tables]) | bit stream`; each family of tables is a bitmap of the symbols in use, then
//! the 4-bit code lengths of those symbols per table.

use super::bits::{BitReader, BitWriter};
use super::contexts::{ContextState, FINE_CONTEXTS_MIN_POINTS, INTENSITY_TABLES, XYZ_TABLES};
use super::huffman::{code_lengths, read_family, write_family, HuffmanTable};
use super::predict::{
    join_residual, raw_bits_after, round_to_i64, split_residual, unzigzag, zigzag, SpinPredictor,
    RESIDUAL_SYMBOLS,
};
use super::quant_delta::{bitmap, intensity_range, read_f32, read_u32, MAX_Q};
use super::{CodecError, CodecSpec};
use sitetwin_core::PointCloud;

const PAYLOAD_VERSION: u8 = 1;
const FLAG_MASK: u8 = 1;
const FLAG_INTENSITY: u8 = 2;
/// Set when the frame uses coarse contexts ([`FINE_CONTEXTS_MIN_POINTS`]).
const FLAG_COARSE: u8 = 4;
/// zstd level of the code-table block (a few kB of nibbles; level 3 is fast and near the best ratio here).
const TABLE_ZSTD_LEVEL: i32 = 3;
const INTENSITY_SYMBOLS: usize = 256;
/// Every table is laid out with this stride in the flat count and code arrays.
const STRIDE: usize = INTENSITY_SYMBOLS;
/// Residual tables, then intensity tables.
const TABLES: usize = XYZ_TABLES + INTENSITY_TABLES;
/// Largest serialised table block: every table full.
const MAX_TABLE_BYTES: usize = RESIDUAL_SYMBOLS / 8
    + 1
    + XYZ_TABLES * RESIDUAL_SYMBOLS / 2
    + INTENSITY_SYMBOLS / 8
    + INTENSITY_TABLES * INTENSITY_SYMBOLS / 2;

fn alphabet(table: usize) -> usize {
    if table < XYZ_TABLES {
        RESIDUAL_SYMBOLS
    } else {
        INTENSITY_SYMBOLS
    }
}

/// `round(x / r)` as in the foundation codec (same bound `|q·r − x| ≤ r/2`, same out-of-range rule), with a
/// libm-free rounding (ties to even instead of away from zero, which the bound does not care about).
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

    let coarse = q.len() < FINE_CONTEXTS_MIN_POINTS;
    let v = residuals(&q, spin);
    let mut counts = vec![0u32; TABLES * STRIDE];
    walk(&v, levels, coarse, |slot, _, _| counts[slot] += 1);

    let mut out = vec![PAYLOAD_VERSION, 0];
    out.extend(spin.cos.to_le_bytes());
    out.extend(spin.sin.to_le_bytes());
    let mut flags = 0;
    if let Some((lo, step, _)) = &intensity {
        flags |= FLAG_INTENSITY;
        out.extend(lo.to_le_bytes());
        out.extend(step.to_le_bytes());
    }
    if coarse {
        flags |= FLAG_COARSE;
    }
    if q.len() < n {
        flags |= FLAG_MASK;
        out.extend(bitmap(&valid));
    }
    out[1] = flags;
    let used_tables = if levels.is_some() { TABLES } else { XYZ_TABLES };
    let mut codes = vec![0u32; TABLES * STRIDE];
    let mut all_lengths = Vec::with_capacity(used_tables);
    for t in 0..used_tables {
        let alphabet = alphabet(t);
        let lengths = code_lengths(&counts[t * STRIDE..t * STRIDE + alphabet]);
        let table = HuffmanTable::from_lengths(&lengths)?;
        codes[t * STRIDE..t * STRIDE + alphabet].copy_from_slice(table.codes());
        all_lengths.push(lengths);
    }
    let mut table_bytes = Vec::with_capacity(MAX_TABLE_BYTES);
    let (xyz_lengths, intensity_lengths) = all_lengths.split_at(XYZ_TABLES);
    write_family(&mut table_bytes, xyz_lengths, RESIDUAL_SYMBOLS);
    if !intensity_lengths.is_empty() {
        write_family(&mut table_bytes, intensity_lengths, INTENSITY_SYMBOLS);
    }
    let packed = zstd::bulk::compress(&table_bytes, TABLE_ZSTD_LEVEL)
        .map_err(|e| CodecError::Corrupt(format!("zstd compression failed: {e}")))?;
    out.extend((packed.len() as u32).to_le_bytes());
    out.extend((table_bytes.len() as u32).to_le_bytes());
    out.extend(packed);

    let mut bits = BitWriter::with_capacity(q.len() * 2 + 64);
    walk(&v, levels, coarse, |slot, raw, raw_count| {
        let code = codes[slot];
        bits.put(u64::from(code & 0xffff), code >> 16);
        bits.put_long(raw, raw_count);
    });
    out.extend(bits.finish());
    Ok(out)
}

/// Zigzag residuals of every valid point against the spin prediction from the previous one.
fn residuals(q: &[[i64; 3]], spin: SpinPredictor) -> Vec<[u64; 3]> {
    let mut prev = [0i64; 3];
    q.iter()
        .map(|&point| {
            let pred = spin.predict(prev);
            prev = point;
            [0, 1, 2].map(|k| zigzag(point[k].wrapping_sub(pred[k])))
        })
        .collect()
}

/// Visits every code of the stream in order as `(table · STRIDE + symbol, raw bits, raw count)`.
#[inline(always)]
fn walk(
    residuals: &[[u64; 3]],
    levels: Option<&[u8]>,
    coarse: bool,
    mut emit: impl FnMut(usize, u64, u32),
) {
    let mut state = ContextState::new(coarse);
    for (i, &v) in residuals.iter().enumerate() {
        let tables = [
            state.x_table(),
            state.y_table(v[0]),
            state.z_table(v[0], v[1]),
        ];
        for k in 0..3 {
            let (symbol, raw, raw_count) = split_residual(v[k]);
            emit(tables[k] * STRIDE + symbol, raw, raw_count);
        }
        state.after_point(v);
        if let Some(level) = levels.and_then(|l| l.get(i)).copied() {
            emit(state.intensity_table() * STRIDE + usize::from(level), 0, 0);
            state.after_level(level);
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
    if flags & !(FLAG_MASK | FLAG_INTENSITY | FLAG_COARSE) != 0 {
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
    let packed_len = read_u32(&mut rest).ok_or_else(|| corrupt("truncated table block"))? as usize;
    let raw_len = read_u32(&mut rest).ok_or_else(|| corrupt("truncated table block"))? as usize;
    if raw_len > MAX_TABLE_BYTES {
        return Err(corrupt("table block larger than every table full"));
    }
    let packed = rest
        .get(..packed_len)
        .ok_or_else(|| corrupt("truncated table block"))?;
    rest = &rest[packed_len..];
    let table_bytes = zstd::bulk::decompress(packed, raw_len)
        .map_err(|e| CodecError::Corrupt(format!("zstd: {e}")))?;
    let mut cursor = table_bytes.as_slice();
    let mut tables = Vec::with_capacity(TABLES);
    let used_tables = if intensity_params.is_some() {
        TABLES
    } else {
        XYZ_TABLES
    };
    let mut families = read_family(&mut cursor, XYZ_TABLES, RESIDUAL_SYMBOLS)?;
    if used_tables > XYZ_TABLES {
        families.extend(read_family(
            &mut cursor,
            INTENSITY_TABLES,
            INTENSITY_SYMBOLS,
        )?);
    }
    for lengths in &families {
        tables.push(HuffmanTable::from_lengths(lengths)?);
    }
    if !cursor.is_empty() {
        return Err(corrupt("trailing bytes in the table block"));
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
    let mut state = ContextState::new(flags & FLAG_COARSE != 0);
    for i in (0..n).filter(|&i| valid[i]) {
        let pred = spin.predict(prev);
        let vx = read_residual(&tables[state.x_table()], &mut input)?;
        let vy = read_residual(&tables[state.y_table(vx)], &mut input)?;
        let vz = read_residual(&tables[state.z_table(vx, vy)], &mut input)?;
        let mut point = [0i64; 3];
        for (k, v) in [vx, vy, vz].into_iter().enumerate() {
            point[k] = pred[k]
                .checked_add(unzigzag(v))
                .filter(|c| (*c as f64).abs() <= MAX_Q)
                .ok_or_else(|| corrupt("coordinate out of range"))?;
            xyz[i][k] = (point[k] as f64 * spec.resolution_m) as f32;
        }
        state.after_point([vx, vy, vz]);
        prev = point;
        if let Some(out) = intensity.as_mut() {
            let level = tables[state.intensity_table()].get(&mut input)? as u8;
            out[i] = lo + f32::from(level) * step;
            state.after_level(level);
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

#[inline(always)]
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
