//! Bucket passes from the volume series of one truck: a pass is a rise of the load by at least
//! `min_step_m3` that holds for `confirm` consecutive estimates (one scan seeing a bucket or a gap in the view
//! does not count), and the cycle time of a pass is the time since the previous one. Estimates within
//! `min_step_m3` of the current level refine it (a running mean), so the level a pass is measured from is
//! the settled load, not one noisy scan.

/// One detected pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pass {
    /// Capture time of the first estimate at the new level, s.
    pub t_s: f64,
    /// Load before, m³.
    pub volume_before_m3: f64,
    /// Load after (mean of the confirming estimates), m³.
    pub volume_after_m3: f64,
    /// Time since the previous pass, s (`None` for the first).
    pub cycle_s: Option<f64>,
}

/// Detects passes in a stream of (time, volume) estimates.
#[derive(Debug, Clone, PartialEq)]
pub struct PassDetector {
    min_step_m3: f64,
    confirm: usize,
    level: Option<(f64, usize)>,
    pending: Vec<(f64, f64)>,
    last_pass_s: Option<f64>,
}

/// Estimates a level's running mean keeps at most (so it follows slow settling).
const LEVEL_MEMORY: usize = 20;

impl PassDetector {
    /// A detector counting rises of at least `min_step_m3` held for `confirm` estimates (at least 1).
    pub fn new(min_step_m3: f64, confirm: usize) -> Self {
        Self {
            min_step_m3: min_step_m3.max(0.0),
            confirm: confirm.max(1),
            level: None,
            pending: Vec::new(),
            last_pass_s: None,
        }
    }

    /// The settled load, m³ (`None` before the first estimate).
    pub fn level_m3(&self) -> Option<f64> {
        self.level.map(|(v, _)| v)
    }

    /// Ends the series (the truck left): a run of at least `min` agreeing estimates above the level, too
    /// short to confirm, is taken as the last pass — the truck drove off before it could hold.
    pub fn finish(&mut self, min: usize) -> Option<Pass> {
        let level = self.level_m3()?;
        let pending = std::mem::take(&mut self.pending);
        if pending.len() < min.max(1) {
            return None;
        }
        let after = pending.iter().map(|p| p.1).sum::<f64>() / pending.len() as f64;
        if after <= level + self.min_step_m3 {
            return None;
        }
        self.adopt(level, &pending)
    }

    /// Makes the mean of `run` (agreeing estimates, oldest first) the level; the pass from `level` when it
    /// rose by more than `min_step_m3` (a lower level is the load settling: levelled, spilled).
    fn adopt(&mut self, level: f64, run: &[(f64, f64)]) -> Option<Pass> {
        let (first_s, _) = *run.first()?;
        let after = run.iter().map(|p| p.1).sum::<f64>() / run.len() as f64;
        self.level = Some((after, run.len()));
        if after <= level + self.min_step_m3 {
            return None;
        }
        let cycle_s = self.last_pass_s.map(|t| first_s - t);
        self.last_pass_s = Some(first_s);
        Some(Pass {
            t_s: first_s,
            volume_before_m3: level,
            volume_after_m3: after,
            cycle_s,
        })
    }

    /// Feeds one estimate; returns the pass it confirms, if any.
    pub fn update(&mut self, t_s: f64, volume_m3: f64) -> Option<Pass> {
        if !(t_s.is_finite() && volume_m3.is_finite()) {
            return None;
        }
        let Some((level, n)) = self.level else {
            self.level = Some((volume_m3, 1));
            return None;
        };
        if (volume_m3 - level).abs() <= self.min_step_m3 {
            let n = n.min(LEVEL_MEMORY);
            self.level = Some(((level * n as f64 + volume_m3) / (n + 1) as f64, n + 1));
            self.pending.clear();
            return None;
        }
        self.pending.push((t_s, volume_m3));
        // The pending estimates must agree among themselves; drop the oldest until they do.
        while self.pending.len() > 1 && spread(&self.pending) > self.min_step_m3 {
            self.pending.remove(0);
        }
        if self.pending.len() < self.confirm {
            return None;
        }
        let run = std::mem::take(&mut self.pending);
        self.adopt(level, &run)
    }
}

fn spread(values: &[(f64, f64)]) -> f64 {
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
    hi - lo
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_cut_short_by_the_end_counts_only_from_enough_agreeing_estimates() {
        let mut d = PassDetector::new(0.2, 5);
        for k in 0..6 {
            assert_eq!(d.update(f64::from(k), 1.0), None);
        }
        // The last dump: three estimates at the new level before the truck leaves, fewer than `confirm`.
        for k in 6..9 {
            assert_eq!(d.update(f64::from(k), 2.0 + 0.01 * f64::from(k - 6)), None);
        }
        let mut short = d.clone();
        assert_eq!(short.finish(4), None, "three estimates are not four");
        let last = d.finish(2).expect("the step that held to the end");
        assert!((last.volume_after_m3 - 2.01).abs() < 1e-9, "{last:?}");
        assert_eq!(last.t_s, 6.0);
        assert_eq!(d.level_m3(), Some(last.volume_after_m3));
        assert_eq!(d.finish(2), None, "finished once");
    }

    #[test]
    fn steps_that_hold_are_passes_with_cycle_times_and_noise_is_not() {
        let mut d = PassDetector::new(0.2, 2);
        let mut passes = Vec::new();
        // 0 m³, then 0.8 m³ steps every 20 s, estimates every 2 s with ±5 cm³-scale noise and one outlier.
        for k in 0..60 {
            let t = f64::from(k) * 2.0;
            let level = 0.8 * (t / 20.0).floor();
            let noise = if k % 2 == 0 { 0.03 } else { -0.03 };
            let v = if k == 15 { level + 1.5 } else { level + noise };
            passes.extend(d.update(t, v));
        }
        let times: Vec<f64> = passes.iter().map(|p| p.t_s).collect();
        assert_eq!(times, [20.0, 40.0, 60.0, 80.0, 100.0]);
        assert_eq!(passes[0].cycle_s, None);
        assert!(passes[1..].iter().all(|p| p.cycle_s == Some(20.0)));
        let last = passes[4];
        assert!((last.volume_after_m3 - 4.0).abs() < 0.05, "{last:?}");
        assert!((d.level_m3().unwrap_or(0.0) - 4.0).abs() < 0.05);
    }

    #[test]
    fn a_load_levelled_lower_is_a_new_level_not_a_pass() {
        let mut d = PassDetector::new(0.2, 2);
        assert_eq!(d.update(0.0, 3.0), None);
        assert_eq!(d.update(2.0, 2.6), None);
        assert_eq!(d.update(4.0, 2.6), None);
        assert!((d.level_m3().unwrap_or(0.0) - 2.6).abs() < 1e-9);
        assert!(d.update(6.0, f64::NAN).is_none());
    }
}
