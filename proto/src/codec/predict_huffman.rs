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

use super::bits::BitReader;
use super::contexts::{ContextState, FINE_CONTEXTS_MIN_POINTS, INTENSITY_TABLES, XYZ_TABLES};
use super::fused::{
    self, emit, intensity_levels, pack_code, quantise, Symbols, INTENSITY_BASE, INTENSITY_SYMBOLS,
    SLOTS, SLOT_SPACE,
};
use super::huffman::{canonical_codes, read_family, write_family, HuffmanTable, LengthBuilder};
use super::predict::{join_residual, raw_bits_after, unzigzag, SpinPredictor, RESIDUAL_SYMBOLS};
use super::quant_delta::{bitmap, read_f32, read_u32, MAX_Q};
use super::{CodecError, CodecSpec};
use sitetwin_core::PointCloud;
use std::cell::RefCell;

const PAYLOAD_VERSION: u8 = 1;
const FLAG_MASK: u8 = 1;
const FLAG_INTENSITY: u8 = 2;
/// Set when the frame uses coarse contexts ([`FINE_CONTEXTS_MIN_POINTS`]).
const FLAG_COARSE: u8 = 4;
/// zstd level of the code-table block (a few kB of nibbles; level 3 is fast and near the best ratio here).
const TABLE_ZSTD_LEVEL: i32 = 3;
/// Residual tables, then intensity tables.
const TABLES: usize = XYZ_TABLES + INTENSITY_TABLES;
/// Largest serialised table block: every table full.
const MAX_TABLE_BYTES: usize = RESIDUAL_SYMBOLS / 8
    + 1
    + XYZ_TABLES * RESIDUAL_SYMBOLS / 2
    + INTENSITY_SYMBOLS / 8
    + INTENSITY_TABLES * INTENSITY_SYMBOLS / 2;

/// Buffers of the encoder, kept per thread between frames: a fresh multi-megabyte allocation per frame costs a
/// page fault per 4 kB (measured: ≈900 faults per 115 k-point frame, more time than the coding itself).
#[derive(Default)]
struct Scratch {
    q: Vec<[i64; 3]>,
    levels: Vec<u8>,
    symbols: Symbols,
    codes: Vec<u32>,
    lengths: Vec<u8>,
    builder: LengthBuilder,
    table_bytes: Vec<u8>,
    zstd: Option<zstd::bulk::Compressor<'static>>,
}

/// Frames above this many points do not keep their buffers (bounds the memory a thread holds on to).
const SCRATCH_MAX_POINTS: usize = 1 << 21;

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Encodes `cloud` (see the module docs for the layout) in the passes of [`super::fused`].
pub fn encode(cloud: &PointCloud, spec: &CodecSpec) -> Result<Vec<u8>, CodecError> {
    if cloud.len() > SCRATCH_MAX_POINTS {
        return encode_with(cloud, spec, &mut Scratch::default());
    }
    SCRATCH.with(|scratch| match scratch.try_borrow_mut() {
        Ok(mut scratch) => encode_with(cloud, spec, &mut scratch),
        Err(_) => encode_with(cloud, spec, &mut Scratch::default()),
    })
}

fn encode_with(
    cloud: &PointCloud,
    spec: &CodecSpec,
    scratch: &mut Scratch,
) -> Result<Vec<u8>, CodecError> {
    let n = cloud.len();
    let q = &mut scratch.q;
    let valid = quantise(&cloud.xyz, spec.resolution_m, q)?;
    let intensity = match (&cloud.intensity, spec.intensity_bits) {
        (Some(values), 8) if values.len() == n => Some(intensity_levels(
            values,
            valid.as_deref(),
            &mut scratch.levels,
        )),
        (Some(values), 8) => {
            return Err(CodecError::Corrupt(format!(
                "intensity has {} values for {n} points",
                values.len()
            )))
        }
        _ => None,
    };
    let spin = SpinPredictor::fit(q);
    let coarse = q.len() < FINE_CONTEXTS_MIN_POINTS;
    let symbols = &mut scratch.symbols;
    match intensity {
        Some(_) => fused::symbols::<4>(q, &scratch.levels, spin, coarse, symbols),
        None => fused::symbols::<3>(q, &[], spin, coarse, symbols),
    }

    let mut out = Vec::with_capacity(q.len() * 2 + 4096);
    out.extend([PAYLOAD_VERSION, 0]);
    out.extend(spin.cos.to_le_bytes());
    out.extend(spin.sin.to_le_bytes());
    let mut flags = 0;
    if let Some((lo, step)) = intensity {
        flags |= FLAG_INTENSITY;
        out.extend(lo.to_le_bytes());
        out.extend(step.to_le_bytes());
    }
    if coarse {
        flags |= FLAG_COARSE;
    }
    if let Some(valid) = &valid {
        flags |= FLAG_MASK;
        out.extend(bitmap(valid));
    }
    out[1] = flags;

    let used_slots = if intensity.is_some() {
        SLOTS
    } else {
        INTENSITY_BASE
    };
    let total_bits = build_codes(
        &symbols.counts[..used_slots],
        &mut scratch.codes,
        &mut scratch.lengths,
        &mut scratch.builder,
    );
    let table_bytes = &mut scratch.table_bytes;
    table_bytes.clear();
    write_family(
        table_bytes,
        &scratch.lengths[..INTENSITY_BASE],
        RESIDUAL_SYMBOLS,
    );
    if intensity.is_some() {
        write_family(
            table_bytes,
            &scratch.lengths[INTENSITY_BASE..],
            INTENSITY_SYMBOLS,
        );
    }
    let zstd_error =
        |e: std::io::Error| CodecError::Corrupt(format!("zstd compression failed: {e}"));
    let compressor = match &mut scratch.zstd {
        Some(c) => c,
        slot => slot.insert(zstd::bulk::Compressor::new(TABLE_ZSTD_LEVEL).map_err(zstd_error)?),
    };
    let packed = compressor.compress(table_bytes).map_err(zstd_error)?;
    out.extend((packed.len() as u32).to_le_bytes());
    out.extend((table_bytes.len() as u32).to_le_bytes());
    out.extend(packed);
    match intensity {
        Some(_) => emit::<4>(&mut out, symbols, &scratch.codes, total_bits),
        None => emit::<3>(&mut out, symbols, &scratch.codes, total_bits),
    }
    Ok(out)
}

/// Per slot the packed code ([`pack_code`]) and code length of every table of `counts` (residual tables, then
/// intensity tables if present), into the scratch; returns the exact bit length of the stream they give.
fn build_codes(
    counts: &[u32],
    codes: &mut Vec<u32>,
    lengths: &mut Vec<u8>,
    builder: &mut LengthBuilder,
) -> u64 {
    codes.clear();
    codes.resize(SLOT_SPACE, 0);
    lengths.clear();
    lengths.resize(counts.len(), 0);
    let mut total_bits = 0u64;
    let tables = counts
        .chunks_exact(RESIDUAL_SYMBOLS)
        .take(XYZ_TABLES)
        .map(|c| (c, true))
        .chain(
            counts[INTENSITY_BASE.min(counts.len())..]
                .chunks_exact(INTENSITY_SYMBOLS)
                .map(|c| (c, false)),
        );
    let mut start = 0;
    for (table_counts, residual) in tables {
        let end = start + table_counts.len();
        if table_counts.iter().all(|&c| c == 0) {
            start = end;
            continue;
        }
        let table_lengths = &mut lengths[start..end];
        builder.build(table_counts, table_lengths);
        let table_codes = &mut codes[start..end];
        canonical_codes(table_lengths, |symbol, reversed, len| {
            let raw = if residual { raw_bits_after(symbol) } else { 0 };
            table_codes[symbol] = pack_code(reversed, len, raw);
            total_bits += u64::from(table_counts[symbol]) * u64::from(len + raw);
        });
        start = end;
    }
    total_bits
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
