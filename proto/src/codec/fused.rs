//! The encoder passes of `CODEC_ID_QUANT_PREDICT_HUFFMAN`, fused and allocation-free per point.
//!
//! 1. [`quantise`]: one pass over the input that checks validity, quantises and collects the grid points.
//! 2. [`intensity_levels`]: the frame's intensity range and the 8-bit level of every valid point.
//! 3. [`symbols`]: predict, zigzag, pick each code's context and histogram it, writing one compact `u16` slot
//!    (table and symbol) per code, so the bit writer never re-derives a context (the "symbol buffer" of
//!    two-pass static entropy coders, e.g. zlib's `deflate_slow` literal buffer).
//! 4. [`emit`]: one table lookup per code gives code, code length and raw-bit count; a point's codes and raw
//!    bits are merged into one field for a 64-bit accumulator that writes 8 bytes at a time into a buffer sized
//!    exactly from the histogram.

use super::contexts::{ContextState, XYZ_TABLES};
use super::predict::{round_to_i64, zigzag, SpinPredictor, CONTEXTS, RESIDUAL_SYMBOLS};
use super::quant_delta::MAX_Q;
use super::CodecError;

/// Symbols per intensity table.
pub const INTENSITY_SYMBOLS: usize = 256;
/// First slot of the intensity tables; residual table `t` holds slots `t · RESIDUAL_SYMBOLS + symbol`.
pub const INTENSITY_BASE: usize = XYZ_TABLES * RESIDUAL_SYMBOLS;
/// Every (table, symbol) pair of both families; fits a `u16`.
pub const SLOTS: usize = INTENSITY_BASE + super::contexts::INTENSITY_TABLES * INTENSITY_SYMBOLS;
const _: () = assert!(SLOTS <= SLOT_SPACE);
/// Length of the per-slot arrays: every `u16` is in range, so indexing them by a slot needs no bounds check.
pub const SLOT_SPACE: usize = 1 << 16;

/// Residuals below this are symbols of their own (see [`super::predict`]).
const DIRECT: u64 = 16;

/// Writes `round(x / r)` of every finite point into `q` (same bound `|q·r − x| ≤ r/2` and out-of-range rule as
/// the foundation codec; ties to even). A point with a non-finite coordinate is invalid and skipped; the
/// validity of every point is returned when any is invalid.
pub fn quantise(
    xyz: &[[f32; 3]],
    resolution_m: f64,
    q: &mut Vec<[i64; 3]>,
) -> Result<Option<Vec<bool>>, CodecError> {
    q.clear();
    q.reserve(xyz.len());
    for (index, p) in xyz.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite() && p[2].is_finite()) {
            continue;
        }
        let v = [
            f64::from(p[0]) / resolution_m,
            f64::from(p[1]) / resolution_m,
            f64::from(p[2]) / resolution_m,
        ];
        if v[0].abs() > MAX_Q || v[1].abs() > MAX_Q || v[2].abs() > MAX_Q {
            let k = (0..3).find(|&k| v[k].abs() > MAX_Q).unwrap_or(0);
            return Err(CodecError::OutOfRange {
                index,
                value: f64::from(p[k]),
                resolution_m,
            });
        }
        q.push([round_to_i64(v[0]), round_to_i64(v[1]), round_to_i64(v[2])]);
    }
    Ok((q.len() < xyz.len()).then(|| {
        xyz.iter()
            .map(|p| p.iter().all(|c| c.is_finite()))
            .collect()
    }))
}

/// `(min, step)`: the range of the finite intensities of valid points with `step = (max − min) / 255`; writes
/// each valid point's level `round((x − min) / step)` clamped to 0–255 (non-finite values → 0) into `levels`,
/// exactly as the foundation codec maps them.
pub fn intensity_levels(
    values: &[f32],
    valid: Option<&[bool]>,
    levels: &mut Vec<u8>,
) -> (f32, f32) {
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    let mut widen = |x: f32| {
        // `x` is finite here, so plain comparisons give `f32::min`/`max` without their NaN handling.
        if x < lo {
            lo = x;
        }
        if x > hi {
            hi = x;
        }
    };
    match valid {
        None => values
            .iter()
            .filter(|x| x.is_finite())
            .for_each(|&x| widen(x)),
        Some(v) => values
            .iter()
            .zip(v)
            .filter(|(x, &ok)| ok && x.is_finite())
            .for_each(|(&x, _)| widen(x)),
    }
    let (lo, step) = if lo > hi {
        (0.0, 0.0)
    } else {
        (lo, (hi - lo) / 255.0)
    };
    let level = |x: f32| -> u8 {
        if !x.is_finite() || step <= 0.0 {
            return 0;
        }
        round_to_i64(f64::from((x - lo) / step)).clamp(0, 255) as u8
    };
    levels.clear();
    match valid {
        None => levels.extend(values.iter().map(|&x| level(x))),
        Some(v) => levels.extend(
            values
                .iter()
                .zip(v)
                .filter(|(_, &ok)| ok)
                .map(|(&x, _)| level(x)),
        ),
    }
    (lo, step)
}

/// The residual symbols of a frame: per valid point its zigzag residuals and `PER` slots (x, y, z and, when
/// `PER == 4`, the intensity level), plus the histogram of the slots.
#[derive(Debug, Default)]
pub struct Symbols {
    /// Zigzag residuals per valid point (the raw bits come from here).
    pub residuals: Vec<[u64; 3]>,
    /// `PER` slots per valid point.
    pub slots: Vec<u16>,
    /// Uses of each slot.
    pub counts: Vec<u32>,
}

/// `(symbol, context)` of a zigzag residual from one bit-length computation: the symbol is the residual itself
/// below 16, else 16 + its bit length − 5 (see [`super::predict`]); the context is the bit length capped at
/// `CONTEXTS − 1` (see [`super::contexts`]).
#[inline(always)]
fn symbol_and_context(v: u64) -> (usize, usize) {
    let bits = 64 - v.leading_zeros() as usize;
    let symbol = if v < DIRECT { v as usize } else { bits + 11 };
    (symbol, bits.min(CONTEXTS - 1))
}

/// Predict, zigzag, choose contexts and count, in one pass (step 3 of the module docs). `levels` must hold one
/// level per point when `PER == 4` and is ignored when `PER == 3`.
pub fn symbols<const PER: usize>(
    q: &[[i64; 3]],
    levels: &[u8],
    spin: SpinPredictor,
    coarse: bool,
    out: &mut Symbols,
) {
    let Symbols {
        residuals,
        slots,
        counts,
    } = out;
    residuals.clear();
    residuals.resize(q.len(), [0; 3]);
    slots.clear();
    slots.resize(q.len() * PER, 0);
    counts.clear();
    counts.resize(SLOT_SPACE, 0);
    let counts = &mut counts[..SLOT_SPACE];
    let mut state = ContextState::new(coarse);
    let mut prev = [0i64; 3];
    let levels = levels.iter().copied().chain(std::iter::repeat(0));
    let rows = q
        .iter()
        .zip(residuals.iter_mut())
        .zip(slots.chunks_exact_mut(PER));
    for (((&point, out), slot), level) in rows.zip(levels) {
        let pred = spin.predict(prev);
        prev = point;
        let v = [
            zigzag(point[0].wrapping_sub(pred[0])),
            zigzag(point[1].wrapping_sub(pred[1])),
            zigzag(point[2].wrapping_sub(pred[2])),
        ];
        *out = v;
        let (sx, cx) = symbol_and_context(v[0]);
        let (sy, cy) = symbol_and_context(v[1]);
        let (sz, cz) = symbol_and_context(v[2]);
        let s = [
            state.x_table() * RESIDUAL_SYMBOLS + sx,
            state.y_table_of(cx) * RESIDUAL_SYMBOLS + sy,
            state.z_table_of(cx.max(cy)) * RESIDUAL_SYMBOLS + sz,
        ];
        state.after_contexts([cx, cy, cz]);
        for k in 0..3 {
            slot[k] = s[k] as u16;
            counts[usize::from(s[k] as u16)] += 1;
        }
        if PER == 4 {
            let s =
                INTENSITY_BASE + state.intensity_index() * INTENSITY_SYMBOLS + usize::from(level);
            slot[PER - 1] = s as u16;
            counts[usize::from(s as u16)] += 1;
            state.after_level(level);
        }
    }
}

/// A code table entry for [`emit`]: `reversed code | code length << 16 | raw-bit count << 24`.
#[inline(always)]
pub fn pack_code(reversed: u32, len: u32, raw_bits: u32) -> u32 {
    reversed | len << 16 | raw_bits << 24
}

/// A 64-bit accumulator that holds at most 7 bits between writes: every [`Self::put`] stores all 8 bytes at
/// the byte cursor and advances by the whole bytes it completed (the branch-free "write 8, advance by
/// consumed" bit writer of Giesen's *Reading bits in far too many ways*, part 3).
struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
    acc: u64,
    used: u32,
}

impl Writer<'_> {
    /// Appends the low `count ≤ 56` bits of `bits` (higher bits must be zero). `buf` keeps 8 bytes of slack.
    #[inline(always)]
    fn put(&mut self, bits: u64, count: u32) {
        self.acc |= bits << self.used;
        self.used += count;
        if let Some(word) = self.buf.get_mut(self.pos..self.pos + 8) {
            word.copy_from_slice(&self.acc.to_le_bytes());
        }
        let whole = self.used >> 3;
        self.pos += whole as usize;
        self.acc >>= whole * 8;
        self.used &= 7;
    }

    /// Appends a code and raw bits of any length (`raw_count ≤ 63`), in fields of at most 56 bits.
    #[cold]
    fn put_long(&mut self, code: u64, len: u32, raw: u64, raw_count: u32) {
        self.put(code, len);
        if raw_count > 32 {
            self.put(raw & 0xffff_ffff, 32);
            self.put(raw >> 32, raw_count - 32);
        } else {
            self.put(raw, raw_count);
        }
    }
}

/// Appends the bit stream of `symbols` to `out` (`codes` holds [`SLOT_SPACE`] entries): `total_bits` must be
/// the exact length the histogram and the
/// code lengths give (the buffer is sized from it). A point whose codes and raw bits fit 56 bits (nearly all)
/// is merged into one field and written with a single [`Writer::put`].
pub fn emit<const PER: usize>(
    out: &mut Vec<u8>,
    symbols: &Symbols,
    codes: &[u32],
    total_bits: u64,
) {
    let start = out.len();
    let bytes = total_bits.div_ceil(8) as usize;
    out.resize(start + bytes + 8, 0);
    let mut w = Writer {
        buf: &mut out[start..],
        pos: 0,
        acc: 0,
        used: 0,
    };
    let codes = &codes[..SLOT_SPACE];
    let code = |slot: u16| codes[usize::from(slot)];
    for (v, slot) in symbols
        .residuals
        .iter()
        .zip(symbols.slots.chunks_exact(PER))
    {
        let c = [code(slot[0]), code(slot[1]), code(slot[2])];
        let len = c.map(|c| (c >> 16) & 0xff);
        let raw_count = c.map(|c| c >> 24);
        let ci = if PER == 4 { code(slot[PER - 1]) } else { 0 };
        let li = (ci >> 16) & 0xff;
        let n0 = len[0] + raw_count[0];
        let n1 = n0 + len[1] + raw_count[1];
        let n2 = n1 + len[2] + raw_count[2];
        if n2 + li <= 56 {
            let field = |k: usize| {
                u64::from(c[k] & 0xffff) | (v[k] & ((1u64 << raw_count[k]) - 1)) << len[k]
            };
            let bits = field(0) | field(1) << n0 | field(2) << n1 | u64::from(ci & 0xffff) << n2;
            w.put(bits, n2 + li);
        } else {
            for k in 0..3 {
                let raw = v[k] & ((1u64 << raw_count[k]) - 1);
                w.put_long(u64::from(c[k] & 0xffff), len[k], raw, raw_count[k]);
            }
            w.put(u64::from(ci & 0xffff), li);
        }
    }
    debug_assert_eq!(w.pos as u64 * 8 + u64::from(w.used), total_bits);
    out.truncate(start + bytes);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::bits::BitReader;
    use crate::codec::predict::{join_residual, raw_bits_after};

    #[test]
    fn emit_writes_every_code_and_its_raw_bits_in_order_including_fields_past_56_bits() {
        let residuals: Vec<[u64; 3]> = (0..300u64)
            .map(|i| {
                let wide = i.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> (i % 61);
                [i % 20, 1u64 << (i % 64), wide]
            })
            .collect();
        let slots: Vec<u16> = residuals
            .iter()
            .flat_map(|v| v.map(|x| symbol_and_context(x).0 as u16))
            .collect();
        let mut codes = vec![0u32; SLOT_SPACE];
        let code_of = |s: usize| (s as u32 * 37) & 0x3ff;
        for (s, c) in codes.iter_mut().enumerate().take(RESIDUAL_SYMBOLS) {
            *c = pack_code(code_of(s), 10, raw_bits_after(s));
        }
        let total_bits: u64 = slots
            .iter()
            .map(|&s| 10 + u64::from(raw_bits_after(usize::from(s))))
            .sum();
        let symbols = Symbols {
            residuals: residuals.clone(),
            slots,
            counts: Vec::new(),
        };
        let mut out = vec![0xaa];
        emit::<3>(&mut out, &symbols, &codes, total_bits);
        assert_eq!(out.len() as u64, 1 + total_bits.div_ceil(8));
        let mut reader = BitReader::new(&out[1..]);
        for v in residuals.iter().flatten() {
            let symbol = symbol_and_context(*v).0;
            assert_eq!(reader.get(10), u64::from(code_of(symbol)));
            let raw = reader.get(raw_bits_after(symbol));
            assert_eq!(join_residual(symbol, raw), *v);
        }
        assert!(!reader.overran());
        assert_eq!(reader.bytes_left(), 0);
    }
}
