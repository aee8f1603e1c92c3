//! What the report draws, read from the archive: per design the productivity and graded-area series of
//! `grading_productivity` (machine rows summed), and a few `grading_cells` snapshots.

use sitetwin_analytics::archive::read;
use sitetwin_analytics::tables::{GradingCellRow, GradingRow, GRADING_CELLS};
use std::collections::BTreeMap;
use std::path::Path;

/// One design's numbers per update interval.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignSeries {
    /// Design id.
    pub design_id: String,
    /// End of each interval, ns.
    pub time_ns: Vec<i64>,
    /// Length of each interval, s.
    pub interval_s: Vec<f64>,
    /// (gained − lost) / interval over every machine, m²/s (\[Molaei\] eq 1).
    pub productivity_m2_per_s: Vec<f64>,
    /// Valid area at the end of each interval, m².
    pub graded_area_m2: Vec<f64>,
    /// Area of the design (its last row), m².
    pub design_area_m2: f64,
    /// Graded / design area at the last interval, %.
    pub percent_complete: f64,
    /// Material above the design at the last interval, m³.
    pub cut_remaining_m3: f64,
    /// Material missing below the design at the last interval, m³.
    pub fill_remaining_m3: f64,
}

/// The design points of one `grading_cells` snapshot.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSnapshot {
    /// Snapshot time, ns.
    pub time_ns: i64,
    /// Every design's points.
    pub cells: Vec<GradingCellRow>,
}

/// Per design, in id order, from `grading_productivity` rows: productivity summed over the machine rows
/// of an interval, the design-wide columns from its last row.
pub fn design_series(rows: &[GradingRow]) -> Vec<DesignSeries> {
    let mut by_design: BTreeMap<&str, BTreeMap<i64, Vec<&GradingRow>>> = BTreeMap::new();
    for r in rows {
        by_design
            .entry(r.design_id.as_str())
            .or_default()
            .entry(r.time_ns)
            .or_default()
            .push(r);
    }
    let mut out = Vec::new();
    for (design_id, intervals) in by_design {
        let mut s = DesignSeries {
            design_id: design_id.to_string(),
            time_ns: Vec::new(),
            interval_s: Vec::new(),
            productivity_m2_per_s: Vec::new(),
            graded_area_m2: Vec::new(),
            design_area_m2: f64::NAN,
            percent_complete: f64::NAN,
            cut_remaining_m3: f64::NAN,
            fill_remaining_m3: f64::NAN,
        };
        for (time_ns, machines) in intervals {
            let Some(last) = machines.last() else {
                continue;
            };
            s.time_ns.push(time_ns);
            s.interval_s.push(last.interval_s);
            let q: f64 = machines.iter().map(|r| r.productivity_m2_per_s).sum();
            s.productivity_m2_per_s.push(q);
            s.graded_area_m2.push(last.graded_area_m2);
            s.design_area_m2 = last.design_area_m2;
            s.percent_complete = last.percent_complete;
            s.cut_remaining_m3 = last.cut_remaining_m3;
            s.fill_remaining_m3 = last.fill_remaining_m3;
        }
        out.push(s);
    }
    out
}

/// Indices of `count` snapshots spread evenly over `n` (first and last included; fewer when `n` is
/// smaller).
pub fn spread(n: usize, count: usize) -> Vec<usize> {
    let mut picks: Vec<usize> = match (n, count) {
        (0, _) | (_, 0) => Vec::new(),
        (_, 1) => vec![n - 1],
        _ => (0..count)
            .map(|k| ((k * (n - 1)) as f64 / (count - 1) as f64).round() as usize)
            .collect(),
    };
    picks.dedup();
    picks
}

/// Up to four `grading_cells` snapshots spread over the run (for the status map) and the last one
/// (for cut/fill); only the snapshots' own part files are read in full.
pub fn cell_snapshots(
    root: &Path,
    site: &str,
) -> Result<(Vec<CellSnapshot>, Option<CellSnapshot>), read::ReadError> {
    let parts = read::list_parts(root, GRADING_CELLS.name, Some(site))?;
    let times = read::times_in(&parts)?;
    let mut picked = Vec::new();
    for k in spread(times.len(), 4) {
        let (time_ns, files) = &times[k];
        picked.push(CellSnapshot {
            time_ns: *time_ns,
            cells: read::rows_at(files, *time_ns)?,
        });
    }
    let last = picked.last().cloned();
    Ok((picked, last))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(time_ns: i64, machine: &str, q: f64, graded: f64) -> GradingRow {
        GradingRow {
            time_ns,
            site_id: "s".into(),
            design_id: "pad".into(),
            machine_id: machine.into(),
            interval_s: 5.0,
            area_gained_m2: q * 5.0,
            area_lost_m2: 0.0,
            productivity_m2_per_s: q,
            graded_area_m2: graded,
            design_area_m2: 8.0,
            percent_complete: graded / 8.0 * 100.0,
            cut_remaining_m3: 1.0,
            fill_remaining_m3: 0.5,
        }
    }

    #[test]
    fn machines_are_summed_per_interval_and_snapshots_spread() {
        let rows = [
            row(5, "ex1", 0.01, 0.1),
            row(5, "unattributed", 0.01, 0.1),
            row(10, "ex1", -0.004, 0.08),
            row(10, "unattributed", 0.0, 0.08),
        ];
        let s = design_series(&rows);
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].time_ns, vec![5, 10]);
        assert!((s[0].productivity_m2_per_s[0] - 0.02).abs() < 1e-12);
        assert_eq!(s[0].graded_area_m2, vec![0.1, 0.08]);
        assert_eq!(s[0].percent_complete, 1.0);
        assert_eq!(spread(10, 4), vec![0, 3, 6, 9]);
        assert_eq!(spread(2, 4), vec![0, 1]);
        assert_eq!(spread(1, 4), vec![0]);
        assert!(spread(0, 4).is_empty());
    }
}
