//! The vessel's surface over the recent scans of every mast that sees it, robust to what passes over it.
//!
//! Each scan (one frame of one mast, binned by [`super::vessel::VesselModel::bin`]) gives per cell the mean
//! and the highest of its points. The surface of a cell is the **median over the scans** of the scans'
//! means: an arm or bucket swinging over the vessel, a worker's head or a bird is in a few scans of a cell,
//! never in most, so it moves the median by nothing and the mean of the points not at all. Scans are kept
//! while the load is unchanged. A scan is compared with the same source's earlier scans of the window on
//! the cells both observe: the load changed when the mean difference exceeds `mean_change_m` (a bucket of
//! soil raises the whole vessel's mean by about 10 cm) or more than `change_share` of the cells differ by
//! more than `cell_change_m` (a levelled heap keeps its mean; a bucket in view stands 30 cm and more above
//! the load). Then the window restarts with the scan, and a scan that held a bucket is replaced by the next
//! the same way. Per cell, a flank's mean moves by several centimetres from scan to scan as a non-repeating
//! pattern samples different parts of it, so no per-cell rule finer than that tells a change; and only a
//! source's own scans are compared, as two masts see different parts of a flank's cell.

use super::height_grid::{CellRule, HeightGrid};
use std::collections::VecDeque;

/// When a scan starts a new window.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SurveyConfig {
    /// The load changed when the mean difference over the co-observed cells exceeds this, m (default 0.03;
    /// on the simulator's heaps a mast's successive scans differ by at most 1.5 cm, a dumped bucket by 4–20).
    pub mean_change_m: f64,
    /// A cell changed when its scan mean and the surface differ by more than this, m (default 0.15).
    pub cell_change_m: f64,
    /// ... and the load changed when more than this share of the co-observed cells did (default 0.3; on heaps
    /// up to 16 % of a flank's cells differ that much from one scan to the next).
    pub change_share: f64,
    /// ... among at least this many co-observed cells (default 20).
    pub min_common_cells: usize,
    /// Scans kept at most (default 40: 20 s of four masts scanning every 2 s).
    pub max_scans: usize,
}

impl Default for SurveyConfig {
    fn default() -> Self {
        Self {
            mean_change_m: 0.03,
            cell_change_m: 0.15,
            change_share: 0.3,
            min_common_cells: 20,
            max_scans: 40,
        }
    }
}

/// The scans of the current window.
#[derive(Debug, Clone, PartialEq)]
pub struct VesselSurvey {
    config: SurveyConfig,
    scans: VecDeque<Scan>,
}

#[derive(Debug, Clone, PartialEq)]
struct Scan {
    t_s: f64,
    source: String,
    grid: HeightGrid,
}

/// How a scan differs from its source's earlier scans.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanDifference {
    /// Cells both observe.
    pub common_cells: usize,
    /// Mean difference (scan − earlier), m.
    pub mean_m: f64,
    /// Share of the common cells differing by more than `cell_change_m`.
    pub changed_share: f64,
}

/// What adding a scan did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanOutcome {
    /// It agreed with the surface (or overlapped too little to tell) and joined the window.
    Joined,
    /// It differed: the window restarted with it.
    Changed,
}

impl VesselSurvey {
    /// An empty survey.
    pub fn new(config: SurveyConfig) -> Self {
        Self {
            config,
            scans: VecDeque::new(),
        }
    }

    /// Scans in the window.
    pub fn len(&self) -> usize {
        self.scans.len()
    }

    /// True without scans.
    pub fn is_empty(&self) -> bool {
        self.scans.is_empty()
    }

    /// Capture time of the window's first scan, s.
    pub fn since_s(&self) -> Option<f64> {
        self.scans.front().map(|s| s.t_s)
    }

    /// Adds `source`'s scan captured at `t_s` (same layout as the others).
    pub fn add(&mut self, t_s: f64, source: &str, grid: HeightGrid) -> ScanOutcome {
        let outcome = if self.differs(source, &grid) {
            self.scans.clear();
            ScanOutcome::Changed
        } else {
            ScanOutcome::Joined
        };
        self.scans.push_back(Scan {
            t_s,
            source: source.to_owned(),
            grid,
        });
        while self.scans.len() > self.config.max_scans.max(1) {
            self.scans.pop_front();
        }
        outcome
    }

    /// Drops the scans captured before `t_s`: another source saw the load change then, so this one's
    /// earlier scans show a load that is gone, though its own view of the change was too small to tell.
    pub fn forget_before(&mut self, t_s: f64) {
        self.scans.retain(|s| s.t_s >= t_s);
    }

    fn differs(&self, source: &str, scan: &HeightGrid) -> bool {
        let c = &self.config;
        self.compare(source, scan).is_some_and(|d| {
            d.common_cells >= c.min_common_cells
                && (d.mean_m.abs() > c.mean_change_m || d.changed_share > c.change_share)
        })
    }

    /// How `scan` differs from `source`'s earlier scans of the window (their per-cell median), on the cells
    /// both observe; `None` when the window has none of `source`'s scans.
    pub fn compare(&self, source: &str, scan: &HeightGrid) -> Option<ScanDifference> {
        let own: Vec<&HeightGrid> = self
            .scans
            .iter()
            .filter(|s| s.source == source)
            .map(|s| &s.grid)
            .collect();
        if own.is_empty() {
            return None;
        }
        let surface = median_of(&own, CellRule::Mean);
        let (mut common, mut changed, mut sum) = (0usize, 0usize, 0.0);
        for (i, s) in surface.iter().enumerate() {
            if let (Some(s), Some(z)) = (s, scan.height(i, CellRule::Mean)) {
                common += 1;
                sum += z - s;
                if (z - s).abs() > self.config.cell_change_m {
                    changed += 1;
                }
            }
        }
        let n = common.max(1) as f64;
        Some(ScanDifference {
            common_cells: common,
            mean_m: sum / n,
            changed_share: changed as f64 / n,
        })
    }

    /// Per cell the median over the window's scans of the scans' mean heights (`None`: no scan saw it).
    pub fn surface(&self) -> Vec<Option<f64>> {
        self.median_of(CellRule::Mean)
    }

    /// Per cell the median over the scans of the scans' highest points (the seed's highest-point map, robust
    /// to one scan's bucket).
    pub fn highest(&self) -> Vec<Option<f64>> {
        self.median_of(CellRule::Highest)
    }

    /// The layout the scans share (`None` without scans).
    pub fn layout(&self) -> Option<&HeightGrid> {
        self.scans.front().map(|s| &s.grid)
    }

    fn median_of(&self, rule: CellRule) -> Vec<Option<f64>> {
        let grids: Vec<&HeightGrid> = self.scans.iter().map(|s| &s.grid).collect();
        median_of(&grids, rule)
    }
}

/// Per cell the median over `grids` of their heights by `rule`.
fn median_of(grids: &[&HeightGrid], rule: CellRule) -> Vec<Option<f64>> {
    let Some(first) = grids.first() else {
        return Vec::new();
    };
    let mut values = Vec::with_capacity(grids.len());
    (0..first.len())
        .map(|i| {
            values.clear();
            values.extend(grids.iter().filter_map(|g| g.height(i, rule)));
            median(&mut values)
        })
        .collect()
}

/// The median of `values` (mean of the middle two for an even count), `None` when empty.
fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    Some(if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(z: f64, with_bucket: bool) -> HeightGrid {
        let mut g = HeightGrid::covering(0.0, 1.0, 0.0, 1.0, 0.1);
        for i in 0..g.len() {
            let [x, y] = g.centre(i);
            let bucket = with_bucket && x < 0.3;
            g.insert(x, y, if bucket { z + 1.0 } else { z });
        }
        g
    }

    #[test]
    fn a_bucket_in_one_scan_does_not_move_the_surface_and_a_new_level_restarts_the_window() {
        let mut s = VesselSurvey::new(SurveyConfig::default());
        assert_eq!(s.add(0.0, "a", flat(0.2, false)), ScanOutcome::Joined);
        assert_eq!(s.add(1.0, "a", flat(0.2, false)), ScanOutcome::Joined);
        // Another source's first scan is not compared, whatever it holds.
        assert_eq!(s.add(1.5, "b", flat(0.25, true)), ScanOutcome::Joined);
        // A bucket 1 m up over 30 % of the cells: a change by the rule, the window restarts with it...
        assert_eq!(s.add(2.0, "a", flat(0.2, true)), ScanOutcome::Changed);
        // ... and the next clean scan restarts it again, without the bucket.
        assert_eq!(s.add(3.0, "a", flat(0.2, false)), ScanOutcome::Changed);
        assert_eq!(s.add(4.0, "a", flat(0.2, false)), ScanOutcome::Joined);
        assert!(s
            .surface()
            .iter()
            .all(|h| h.is_some_and(|h| (h - 0.2).abs() < 1e-12)));
        // In a longer window a bucket in a minority of scans is outvoted.
        let mut long = VesselSurvey::new(SurveyConfig {
            mean_change_m: 0.5,
            change_share: 0.5,
            ..SurveyConfig::default()
        });
        for t in 0..4 {
            long.add(f64::from(t), "a", flat(0.2, t == 2));
        }
        assert_eq!(long.len(), 4);
        assert!(long
            .surface()
            .iter()
            .all(|h| h.is_some_and(|h| (h - 0.2).abs() < 1e-12)));
        // A new load level restarts it.
        assert_eq!(long.add(5.0, "a", flat(0.5, false)), ScanOutcome::Changed);
        assert_eq!((long.len(), long.since_s()), (1, Some(5.0)));
    }

    #[test]
    fn forgetting_before_a_change_keeps_only_the_later_scans() {
        let mut s = VesselSurvey::new(SurveyConfig::default());
        for t in 0..4 {
            s.add(f64::from(t), "a", flat(0.2, false));
        }
        s.forget_before(2.0);
        assert_eq!((s.len(), s.since_s()), (2, Some(2.0)));
        s.forget_before(10.0);
        assert!(s.is_empty());
        // The next scan starts a window of its own, compared with nothing.
        assert_eq!(s.add(11.0, "a", flat(0.6, false)), ScanOutcome::Joined);
        assert_eq!(s.len(), 1);
    }
}
