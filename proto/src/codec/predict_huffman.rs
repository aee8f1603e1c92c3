//! `CODEC_ID_QUANT_PREDICT_HUFFMAN`: quantise, spin-predict in point order, context-coded static Huffman.
//!
//! 1. Quantise each coordinate to `q = round(x / r)` (so `|q·r − x| ≤ r/2`), exactly as the foundation codec.
//! 2. Predict each valid point from the previous one with the [`SpinPredictor`] and zigzag the residual.
//! 3. Code residual symbols (see [`super::predict`]) and 8-bit intensity levels (quantised as in the foundation
//!    codec) with one static Huffman table per context ([`super::contexts`]).
//! 4. Count the symbols, build the tables ([`LengthBuilder`]), then write one LSB-first bit stream; the passes
//!    are in [`super::fused`], the decoder in [`super::predict_huffman_decode`].
//!
//! Payload layout (little endian):
//! `version u8 = 1 | flags u8 (bit0 mask, bit1 intensity, bit2 coarse contexts) | cos f64 | sin f64 | [intensity_min f32,
//! intensity_step f32] | [validity bitmap] | packed_len u32 | raw_len u32 | zstd(195 residual code tables
//! [128 intensity code tables]) | bit stream`; each family of tables is a bitmap of the symbols in use, then
//! the 4-bit code lengths of those symbols per table.

use super::contexts::{FINE_CONTEXTS_MIN_POINTS, INTENSITY_TABLES, XYZ_TABLES};
use super::fused::{
    self, emit, intensity_levels, pack_code, quantise, Symbols, INTENSITY_BASE, INTENSITY_SYMBOLS,
    SLOTS, SLOT_SPACE,
};
use super::huffman::{canonical_codes, write_family, LengthBuilder};
use super::predict::{raw_bits_after, SpinPredictor, RESIDUAL_SYMBOLS};
use super::quant_delta::bitmap;
use super::{CodecError, CodecSpec};
use sitetwin_core::PointCloud;
use std::cell::RefCell;

pub(super) const PAYLOAD_VERSION: u8 = 1;
pub(super) const FLAG_MASK: u8 = 1;
pub(super) const FLAG_INTENSITY: u8 = 2;
/// Set when the frame uses coarse contexts ([`FINE_CONTEXTS_MIN_POINTS`]).
pub(super) const FLAG_COARSE: u8 = 4;
/// zstd level of the code-table block (a few kB of nibbles; level 3 is fast and near the best ratio here).
const TABLE_ZSTD_LEVEL: i32 = 3;
/// Largest serialised table block: every table full.
pub(super) const MAX_TABLE_BYTES: usize = RESIDUAL_SYMBOLS / 8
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

/// Frames above this many points do not keep their buffers: the scratch holds ≈ 56 bytes per point (grid
/// points, residuals, slots) plus ≈ 0.5 MB of tables, so a thread keeps at most ≈ 60 MB.
const SCRATCH_MAX_POINTS: usize = 1 << 20;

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
