//! One update interval's numbers: area gained and lost, productivity (\[Molaei\] eq 1, Q = A/T), graded
//! and design area, and the cut and fill still to do.

use super::PointStatus;

/// A design point whose status changed during the interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointChange {
    /// Index in the design's points.
    pub index: usize,
    /// Status before.
    pub from: PointStatus,
    /// Status after.
    pub to: PointStatus,
}

impl PointChange {
    /// The graded area this change adds (positive) or removes (negative), m²: entering `Valid` adds a
    /// point's ROI area, leaving it removes it (Fig 8).
    pub fn area_delta_m2(&self, point_area_m2: f64) -> f64 {
        match (
            self.from == PointStatus::Valid,
            self.to == PointStatus::Valid,
        ) {
            (false, true) => point_area_m2,
            (true, false) => -point_area_m2,
            _ => 0.0,
        }
    }
}

/// Totals of one interval, for one design and one machine (or all of them).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IntervalTotals {
    /// Area that became valid, m².
    pub area_gained_m2: f64,
    /// Area that stopped being valid, m².
    pub area_lost_m2: f64,
}

impl IntervalTotals {
    /// Adds one change.
    pub fn add(&mut self, change: &PointChange, point_area_m2: f64) {
        let d = change.area_delta_m2(point_area_m2);
        if d > 0.0 {
            self.area_gained_m2 += d;
        } else {
            self.area_lost_m2 -= d;
        }
    }

    /// Net graded area of the interval, m² (A of eq 1; negative when more was lost than gained).
    pub fn net_m2(&self) -> f64 {
        self.area_gained_m2 - self.area_lost_m2
    }

    /// Q = A / T (eq 1), m²/s; may be negative, as the paper notes. Zero for an empty interval.
    pub fn productivity_m2_per_s(&self, interval_s: f64) -> f64 {
        if interval_s > 0.0 {
            self.net_m2() / interval_s
        } else {
            0.0
        }
    }
}

/// Cut and fill volumes still to do over points of `point_area_m2` with known `actual − design` errors,
/// m³: material above the design is cut, material missing below it is fill (the raw difference, as cut/fill
/// maps show it; the tolerance decides validity, not volume).
pub fn cut_fill_m3(errors_m: impl IntoIterator<Item = f64>, point_area_m2: f64) -> (f64, f64) {
    errors_m
        .into_iter()
        .filter(|e| e.is_finite())
        .fold((0.0, 0.0), |(cut, fill), e| {
            (
                cut + e.max(0.0) * point_area_m2,
                fill + (-e).max(0.0) * point_area_m2,
            )
        })
}

/// Share of the design graded, percent (0 for an empty design).
pub fn percent_complete(graded_area_m2: f64, design_area_m2: f64) -> f64 {
    if design_area_m2 > 0.0 {
        100.0 * graded_area_m2 / design_area_m2
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use PointStatus::*;

    #[test]
    fn gains_losses_and_productivity() {
        let mut t = IntervalTotals::default();
        let change = |from, to| PointChange { index: 0, from, to };
        for c in [
            change(Invalid, Valid),
            change(Unobserved, Valid),
            change(Stale, Valid),
            change(Valid, Invalid),
            change(Invalid, Stale),
            change(Unobserved, Invalid),
        ] {
            t.add(&c, 0.01);
        }
        assert!((t.area_gained_m2 - 0.03).abs() < 1e-12);
        assert!((t.area_lost_m2 - 0.01).abs() < 1e-12);
        assert!((t.productivity_m2_per_s(5.0) - 0.004).abs() < 1e-12);
        let mut losing = IntervalTotals::default();
        losing.add(&change(Valid, Stale), 0.01);
        assert!(losing.productivity_m2_per_s(5.0) < 0.0, "Q may be negative");
        assert_eq!(losing.productivity_m2_per_s(0.0), 0.0);
    }

    #[test]
    fn cut_and_fill_volumes() {
        let (cut, fill) = cut_fill_m3([0.2, -0.1, 0.0, f64::NAN, 0.05], 0.01);
        assert!((cut - 0.0025).abs() < 1e-12);
        assert!((fill - 0.001).abs() < 1e-12);
        assert!((percent_complete(2.0, 8.0) - 25.0).abs() < 1e-12);
        assert_eq!(percent_complete(1.0, 0.0), 0.0);
    }
}
