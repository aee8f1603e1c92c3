//! SplitMix64 (Steele, Lea & Flood 2014): a tiny deterministic generator for sampling in RANSAC, so a fit
//! repeats bit for bit for the same seed and `core` needs no RNG crate.

/// SplitMix64 state.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator started from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform index in `0..n` (`n > 0`; Lemire's multiply-shift, bias below 2⁻³² for the sizes here).
    pub fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }

    /// `k` distinct indices in `0..n` (`k ≤ n`), by rejection: cheap for the small `k` of RANSAC.
    pub fn distinct<const K: usize>(&mut self, n: usize) -> [usize; K] {
        let mut out = [0; K];
        let mut filled = 0;
        while filled < K.min(n) {
            let i = self.below(n);
            if !out[..filled].contains(&i) {
                out[filled] = i;
                filled += 1;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_are_in_range_distinct_and_repeat_for_a_seed() {
        let mut a = SplitMix64::new(7);
        let mut b = SplitMix64::new(7);
        for _ in 0..1000 {
            let s: [usize; 4] = a.distinct(10);
            assert_eq!(s, b.distinct::<4>(10));
            assert!(s.iter().all(|&i| i < 10));
            for (j, x) in s.iter().enumerate() {
                assert!(!s[..j].contains(x));
            }
        }
        // Every index is drawn: no value of the range is unreachable.
        let mut seen = [false; 10];
        for _ in 0..1000 {
            seen[a.below(10)] = true;
        }
        assert!(seen.iter().all(|&s| s));
    }
}
