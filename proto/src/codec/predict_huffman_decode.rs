//! Decoder of `CODEC_ID_QUANT_PREDICT_HUFFMAN` (layout in [`super::predict_huffman`]).
//!
//! Hostile payloads are errors, never panics, and allocation is bounded before it happens: the point count is
//! checked against what the bit stream can hold (every point costs at least three code bits), the table block
//! against every table full. The loop reads one flat table array ([`DecodeTables`]) and checks the stream's
//! length once at the end (the zero bits past the end decode to something, but the count bounds the work).

use super::bits::BitReader;
use super::contexts::{ContextState, INTENSITY_TABLES, XYZ_TABLES};
use super::fused::INTENSITY_SYMBOLS;
use super::huffman::{read_family, DecodeTables};
use super::predict::{
    context_of, join_residual, raw_bits_after, unzigzag, SpinPredictor, RESIDUAL_SYMBOLS,
};
use super::predict_huffman::{
    FLAG_COARSE, FLAG_INTENSITY, FLAG_MASK, MAX_TABLE_BYTES, PAYLOAD_VERSION,
};
use super::quant_delta::{read_intensity_range, read_u32, read_version_and_flags, MAX_Q};
use super::{CodecError, CodecSpec};
use sitetwin_core::PointCloud;

/// Decodes a payload of `n` points.
pub fn decode(payload: &[u8], spec: &CodecSpec, n: usize) -> Result<PointCloud, CodecError> {
    let corrupt = |what: &str| CodecError::Corrupt(what.to_string());
    let known = FLAG_MASK | FLAG_INTENSITY | FLAG_COARSE;
    let (flags, mut rest) = read_version_and_flags(payload, PAYLOAD_VERSION, known)?;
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
    let intensity_params = read_intensity_range(flags & FLAG_INTENSITY != 0, &mut rest)?;
    let mask = if flags & FLAG_MASK != 0 {
        let bytes = rest
            .get(..n.div_ceil(8))
            .ok_or_else(|| corrupt("truncated validity mask"))?;
        rest = &rest[bytes.len()..];
        Some(bytes)
    } else {
        None
    };
    let is_valid = |i: usize| mask.is_none_or(|m| m[i / 8] & (1 << (i % 8)) != 0);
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
    let n_valid = match mask {
        Some(m) => (0..n).filter(|&i| m[i / 8] & (1 << (i % 8)) != 0).count(),
        None => n,
    };
    // Every point costs at least three code bits: reject a count the payload cannot hold before allocating.
    if n_valid > rest.len().saturating_mul(8) / 3 {
        return Err(corrupt("point count exceeds what the payload can hold"));
    }
    let mut cursor = table_bytes.as_slice();
    let mut tables = DecodeTables::default();
    for lengths in read_family(&mut cursor, XYZ_TABLES, RESIDUAL_SYMBOLS)? {
        tables.push(&lengths)?;
    }
    if intensity_params.is_some() {
        for lengths in read_family(&mut cursor, INTENSITY_TABLES, INTENSITY_SYMBOLS)? {
            tables.push(&lengths)?;
        }
    }
    if !cursor.is_empty() {
        return Err(corrupt("trailing bytes in the table block"));
    }

    let mut input = BitReader::new(rest);
    let mut xyz = vec![[f32::NAN; 3]; n];
    let mut intensity = intensity_params.map(|_| vec![f32::NAN; n]);
    let (lo, step) = intensity_params.unwrap_or((0.0, 0.0));
    let mut prev = [0i64; 3];
    let mut state = ContextState::new(flags & FLAG_COARSE != 0);
    let r = spec.resolution_m;
    let out_of_range = || corrupt("coordinate out of range");
    for (i, p) in xyz.iter_mut().enumerate() {
        if mask.is_some() && !is_valid(i) {
            continue;
        }
        let pred = spin.predict(prev);
        let vx = read_residual(&tables, state.x_table(), &mut input)?;
        let cx = context_of(vx);
        let vy = read_residual(&tables, state.y_table_of(cx), &mut input)?;
        let cy = context_of(vy);
        let vz = read_residual(&tables, state.z_table_of(cx.max(cy)), &mut input)?;
        let v = [vx, vy, vz];
        for k in 0..3 {
            let c = pred[k]
                .checked_add(unzigzag(v[k]))
                .filter(|c| c.unsigned_abs() <= MAX_Q as u64)
                .ok_or_else(out_of_range)?;
            prev[k] = c;
            p[k] = (c as f64 * r) as f32;
        }
        state.after_contexts([cx, cy, context_of(vz)]);
        if let Some(out) = intensity.as_mut() {
            let level = tables.get(state.intensity_table(), &mut input)? as u8;
            if let Some(slot) = out.get_mut(i) {
                *slot = lo + f32::from(level) * step;
            }
            state.after_level(level);
        }
    }
    if input.overran() || input.bytes_left() > 0 {
        return Err(corrupt("bit stream length does not match the points"));
    }
    Ok(PointCloud { xyz, intensity })
}

/// One residual: its symbol from table `table`, then the raw bits under the leading one when it has any.
#[inline(always)]
fn read_residual(
    tables: &DecodeTables,
    table: usize,
    input: &mut BitReader,
) -> Result<u64, CodecError> {
    let symbol = tables.get(table, input)?;
    if symbol < 16 {
        return Ok(symbol as u64);
    }
    let raw = input.get(raw_bits_after(symbol));
    Ok(join_residual(symbol, raw))
}

fn read_f64(buf: &mut &[u8]) -> Option<f64> {
    let (head, tail) = buf.split_first_chunk::<8>()?;
    *buf = tail;
    Some(f64::from_le_bytes(*head))
}
