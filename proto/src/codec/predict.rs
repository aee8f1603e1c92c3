//! The point predictor and residual alphabet of `CODEC_ID_QUANT_PREDICT_HUFFMAN`.
//!
//! **Spin predictor.** A spinning LiDAR emits a ring in azimuth order with a fixed angular step `Δ`, so the next
//! point is close to the previous one rotated by `Δ` about the sensor's z axis: `q̂_i = round(R_z(Δ) q_{i−1})`.
//! This is the rotation ("azimuth") predictor of ring-structured LiDAR coders such as MPEG G-PCC's predictive
//! geometry (ISO/IEC 23090-9 §10.5, angular mode), done in Cartesian grid units so the error bound of the grid
//! stays untouched. `Δ = 0` gives Cloudini's previous-point delta, which the encoder falls back to when it is
//! cheaper (e.g. a non-repetitive Livox pattern). The decoder evaluates the same two products and sums in
//! IEEE-754 f64 (no trigonometry, no fused multiply-add), so both sides agree bit for bit on any platform.
//!
//! **Residual alphabet.** A zigzag residual `v < 16` is its own symbol; larger ones are coded as their bit
//! length (JPEG's magnitude categories, ITU-T T.81 §F.1.2.1) followed by the bits under the leading one.

/// Residuals below `DIRECT = 2^DIRECT_BITS` are symbols of their own.
const DIRECT_BITS: u32 = 4;
const DIRECT: u64 = 1 << DIRECT_BITS;
/// Symbols of the residual alphabet: the direct values, then bit lengths `DIRECT_BITS + 1` to 64.
pub const RESIDUAL_SYMBOLS: usize = DIRECT as usize + 64 - DIRECT_BITS as usize;
/// Contexts per axis: the bit length of a neighbouring residual, capped.
pub const CONTEXTS: usize = 13;

/// A predictor `q̂ = round(R_z q_prev)` with `R_z = [[cos, −sin], [sin, cos]]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpinPredictor {
    /// `cos Δ`.
    pub cos: f64,
    /// `sin Δ`.
    pub sin: f64,
}

impl SpinPredictor {
    /// Previous-point delta (Δ = 0).
    pub const IDENTITY: Self = Self { cos: 1.0, sin: 0.0 };

    /// The predicted grid point after `prev`.
    #[inline(always)]
    pub fn predict(&self, prev: [i64; 3]) -> [i64; 3] {
        let (x, y) = (prev[0] as f64, prev[1] as f64);
        [
            round_to_i64(self.cos * x - self.sin * y),
            round_to_i64(self.sin * x + self.cos * y),
            prev[2],
        ]
    }

    /// Chooses between the identity and a spin of the median azimuth step of consecutive points, whichever
    /// leaves smaller residuals on a sample of pairs (a cost proxy: the sum of residual bit lengths).
    pub fn fit(q: &[[i64; 3]]) -> Self {
        const STRIDE: usize = 17;
        const MIN_RADIUS2: f64 = 64.0;
        let mut steps: Vec<f64> = q
            .windows(2)
            .step_by(STRIDE)
            .filter_map(|w| {
                let (a, b) = (w[0], w[1]);
                let (ax, ay, bx, by) = (a[0] as f64, a[1] as f64, b[0] as f64, b[1] as f64);
                let (cross, dot) = (ax * by - ay * bx, ax * bx + ay * by);
                // tan Δ of the pair; its median gives Δ without trigonometry per sample.
                (ax * ax + ay * ay > MIN_RADIUS2 && dot > 0.0).then(|| cross / dot)
            })
            .collect();
        if steps.is_empty() {
            return Self::IDENTITY;
        }
        let mid = steps.len() / 2;
        let (_, &mut tan, _) = steps.select_nth_unstable_by(mid, f64::total_cmp);
        if !(1e-6..0.5).contains(&tan.abs()) {
            return Self::IDENTITY;
        }
        let cos = 1.0 / (1.0 + tan * tan).sqrt();
        let spin = Self {
            cos,
            sin: tan * cos,
        };
        let cost = |p: &Self| -> u64 {
            q.windows(2)
                .step_by(STRIDE)
                .map(|w| {
                    let pred = p.predict(w[0]);
                    (0..3)
                        .map(|k| u64::from(bit_length(zigzag(w[1][k].wrapping_sub(pred[k])))))
                        .sum::<u64>()
                })
                .sum()
        };
        if cost(&spin) < cost(&Self::IDENTITY) {
            spin
        } else {
            Self::IDENTITY
        }
    }
}

/// `v` rounded to the nearest integer, ties to even, for `|v| < 2^51`, in three instructions and no libm call:
/// adding `1.5 · 2^52` leaves the integer in the low mantissa bits (the "magic number" conversion, e.g. Hecker,
/// *Let's get to the (floating) point*, 1996). IEEE-754 addition rounds the same way on every platform.
#[inline(always)]
pub fn round_to_i64(v: f64) -> i64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 · 2^52
    ((v + MAGIC).to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64)
}

/// Zigzag maps a signed residual: 0, −1, 1, −2 → 0, 1, 2, 3.
#[inline(always)]
pub fn zigzag(v: i64) -> u64 {
    ((v << 1) ^ (v >> 63)) as u64
}

/// Inverse of [`zigzag`].
#[inline(always)]
pub fn unzigzag(u: u64) -> i64 {
    ((u >> 1) as i64) ^ -((u & 1) as i64)
}

/// Number of significant bits of `v` (0 for 0).
#[inline(always)]
pub fn bit_length(v: u64) -> u32 {
    64 - v.leading_zeros()
}

/// The context a residual sets for the next code: its bit length, capped at `CONTEXTS − 1`.
#[inline(always)]
pub fn context_of(v: u64) -> usize {
    (bit_length(v) as usize).min(CONTEXTS - 1)
}

/// `(symbol, raw bits, raw bit count)` of a zigzag residual (the reference split; the encoder's fused form is
/// in `fused.rs`).
#[cfg(test)]
pub fn split_residual(v: u64) -> (usize, u64, u32) {
    if v < DIRECT {
        return (v as usize, 0, 0);
    }
    let len = bit_length(v);
    let raw_count = len - 1;
    (
        (DIRECT as u32 + len - DIRECT_BITS - 1) as usize,
        v & ((1u64 << raw_count) - 1),
        raw_count,
    )
}

/// Raw bit count that follows `symbol`.
#[inline(always)]
pub fn raw_bits_after(symbol: usize) -> u32 {
    if symbol < DIRECT as usize {
        0
    } else {
        symbol as u32 - DIRECT as u32 + DIRECT_BITS
    }
}

/// The residual of `symbol` and its raw bits.
#[inline(always)]
pub fn join_residual(symbol: usize, raw: u64) -> u64 {
    if symbol < DIRECT as usize {
        symbol as u64
    } else {
        (1u64 << raw_bits_after(symbol)) | raw
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn residual_alphabet_round_trips_and_is_dense() {
        for v in [0u64, 1, 15, 16, 17, 31, 32, 33, 63, 64, 1 << 40, u64::MAX] {
            let (symbol, raw, count) = split_residual(v);
            assert!(symbol < RESIDUAL_SYMBOLS);
            assert_eq!(raw_bits_after(symbol), count);
            assert_eq!(join_residual(symbol, raw), v);
        }
        assert_eq!(split_residual(u64::MAX).0, RESIDUAL_SYMBOLS - 1);
        assert_eq!(unzigzag(zigzag(i64::MIN)), i64::MIN);
    }

    #[test]
    fn round_to_i64_is_nearest_with_ties_to_even() {
        for base in [0.0f64, 1.0, 7.0, 1e6, 1e12, 2.0e15] {
            for v in [
                base + 0.5,
                base - 0.5,
                base + 0.25,
                base + 0.75,
                base + 0.49999999999999994,
            ] {
                for x in [v, -v, v.next_up(), v.next_down(), -v.next_up()] {
                    assert_eq!(round_to_i64(x) as f64, x.round_ties_even(), "{x}");
                }
            }
        }
        assert_eq!(round_to_i64(-((1u64 << 50) as f64)), -(1i64 << 50));
    }

    #[test]
    fn fit_recovers_the_step_of_a_synthetic_ring() {
        let step = 2.0 * std::f64::consts::PI / 2048.0;
        let ring: Vec<[i64; 3]> = (0..4000)
            .map(|i| {
                let a = step * f64::from(i);
                let r = 1800.0 + 40.0 * (a * 7.0).sin();
                [
                    (r * a.cos()).round() as i64,
                    (r * a.sin()).round() as i64,
                    80,
                ]
            })
            .collect();
        let fitted = SpinPredictor::fit(&ring);
        assert!((fitted.sin.asin() - step).abs() < 1e-4, "{fitted:?}");
        // A cloud with no spin structure keeps the plain delta.
        let line: Vec<[i64; 3]> = (0..1000).map(|i| [i, 2 * i, 0]).collect();
        assert_eq!(SpinPredictor::fit(&line), SpinPredictor::IDENTITY);
    }
}
