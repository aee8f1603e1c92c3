//! Small streaming statistics used by the services' metrics.

/// A log-bucketed histogram of non-negative values (e.g. latencies in ms) with bounded memory.
///
/// Buckets grow by 5 % from `1e-3`; a quantile is answered with its bucket's upper edge, so it
/// over-estimates by at most 5 %.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LogHistogram {
    counts: Vec<u64>,
    total: u64,
    max: f64,
}

const FIRST_EDGE: f64 = 1e-3;
const GROWTH: f64 = 1.05;

impl LogHistogram {
    /// Records one value; negative and non-finite values are counted in the lowest bucket.
    pub fn record(&mut self, value: f64) {
        let v = if value.is_finite() {
            value.max(0.0)
        } else {
            0.0
        };
        let bucket = if v <= FIRST_EDGE {
            0
        } else {
            ((v / FIRST_EDGE).ln() / GROWTH.ln()).ceil() as usize
        };
        if self.counts.len() <= bucket {
            self.counts.resize(bucket + 1, 0);
        }
        self.counts[bucket] += 1;
        self.total += 1;
        self.max = self.max.max(v);
    }

    /// Number of recorded values.
    pub fn count(&self) -> u64 {
        self.total
    }

    /// Largest recorded value (0 when empty).
    pub fn max(&self) -> f64 {
        self.max
    }

    /// The `q`-quantile (`0 ≤ q ≤ 1`), or `None` when empty.
    pub fn quantile(&self, q: f64) -> Option<f64> {
        if self.total == 0 {
            return None;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Some((FIRST_EDGE * GROWTH.powi(i as i32)).min(self.max));
            }
        }
        Some(self.max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_within_bucket_error() {
        let mut h = LogHistogram::default();
        for i in 1..=1000 {
            h.record(f64::from(i));
        }
        let p50 = h.quantile(0.5).expect("non-empty");
        assert!((500.0..=525.0).contains(&p50), "p50 = {p50}");
        assert_eq!(h.quantile(1.0), Some(1000.0));
        assert_eq!(h.count(), 1000);
        assert_eq!(LogHistogram::default().quantile(0.5), None);
    }
}
