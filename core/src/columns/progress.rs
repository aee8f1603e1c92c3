//! Progress against the schedule (\[Photogrammetry\] §5): the height the plan expects at a time, the delay
//! that the measured height means, and the status a deviation earns.

/// One planned activity of a column: from `start_ns` to `finish_ns` its planned height rises linearly from
/// the previous activity's top to `top_m` (a pour planned as an instant has `start_ns == finish_ns`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedLift {
    /// Planned start, ns since the Unix epoch.
    pub start_ns: i64,
    /// Planned finish, ns since the Unix epoch.
    pub finish_ns: i64,
    /// Planned height at the finish, m.
    pub top_m: f64,
}

/// Where a column stands against its plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColumnStatus {
    /// Nothing built, and nothing planned yet (or behind thresholds not reached).
    NotStarted,
    /// Within the thresholds of the plan.
    OnSchedule,
    /// Higher than planned by more than `ahead_percent`.
    Ahead,
    /// Lower than planned by more than `behind_percent`.
    Behind,
    /// Built to its design height.
    Complete,
}

impl ColumnStatus {
    /// The name used in tables, messages and notifications.
    pub fn name(self) -> &'static str {
        match self {
            ColumnStatus::NotStarted => "not_started",
            ColumnStatus::OnSchedule => "on_schedule",
            ColumnStatus::Ahead => "ahead",
            ColumnStatus::Behind => "behind",
            ColumnStatus::Complete => "complete",
        }
    }

    /// The status named `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        [
            ColumnStatus::NotStarted,
            ColumnStatus::OnSchedule,
            ColumnStatus::Ahead,
            ColumnStatus::Behind,
            ColumnStatus::Complete,
        ]
        .into_iter()
        .find(|s| s.name() == name)
    }
}

/// Thresholds of [`status`], in percent of the design height.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StatusThresholds {
    /// Measured minus planned above this is ahead (default 10).
    pub ahead_percent: f64,
    /// Planned minus measured above this is behind (default 10).
    pub behind_percent: f64,
    /// Measured at or above this is complete (default 99).
    pub complete_percent: f64,
}

impl Default for StatusThresholds {
    fn default() -> Self {
        Self {
            ahead_percent: 10.0,
            behind_percent: 10.0,
            complete_percent: 99.0,
        }
    }
}

/// The planned height at `t_ns` (0 before the first activity, the last top after the last).
pub fn planned_height_m(lifts: &[PlannedLift], t_ns: i64) -> f64 {
    let mut below_m = 0.0;
    for lift in lifts {
        if t_ns >= lift.finish_ns {
            below_m = lift.top_m;
            continue;
        }
        if t_ns > lift.start_ns {
            let f = (t_ns - lift.start_ns) as f64 / (lift.finish_ns - lift.start_ns) as f64;
            return below_m + f * (lift.top_m - below_m);
        }
        return below_m;
    }
    below_m
}

/// The first time the plan reaches `height_m` (`None` if it never does).
pub fn planned_time_ns(lifts: &[PlannedLift], height_m: f64) -> Option<i64> {
    let mut below_m = 0.0;
    if height_m <= 0.0 {
        return lifts.first().map(|l| l.start_ns);
    }
    for lift in lifts {
        if lift.top_m >= height_m - 1e-9 && lift.top_m > below_m {
            let f = ((height_m - below_m) / (lift.top_m - below_m)).clamp(0.0, 1.0);
            return Some(lift.start_ns + (f * (lift.finish_ns - lift.start_ns) as f64) as i64);
        }
        below_m = below_m.max(lift.top_m);
    }
    None
}

/// Days the column is behind plan at `t_ns` (negative: ahead): `t_ns` minus the time the plan reaches the
/// measured height. A column not started before its plan starts is not late; one higher than the plan ever
/// reaches counts from the plan's finish.
pub fn delay_days(lifts: &[PlannedLift], measured_m: f64, t_ns: i64) -> f64 {
    const DAY_NS: f64 = 86_400e9;
    let Some(first) = lifts.first() else {
        return 0.0;
    };
    if measured_m <= 0.0 && t_ns <= first.start_ns {
        return 0.0;
    }
    let reached = planned_time_ns(lifts, measured_m)
        .or_else(|| lifts.last().map(|l| l.finish_ns))
        .unwrap_or(t_ns);
    (t_ns - reached) as f64 / DAY_NS
}

/// The status of a column measured at `percent_complete` when the plan expects `planned_percent`.
pub fn status(percent_complete: f64, planned_percent: f64, t: &StatusThresholds) -> ColumnStatus {
    let deviation = percent_complete - planned_percent;
    if percent_complete >= t.complete_percent {
        ColumnStatus::Complete
    } else if deviation > t.ahead_percent {
        ColumnStatus::Ahead
    } else if -deviation > t.behind_percent {
        ColumnStatus::Behind
    } else if percent_complete <= 0.0 && planned_percent <= 0.0 {
        ColumnStatus::NotStarted
    } else {
        ColumnStatus::OnSchedule
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DAY: i64 = 86_400_000_000_000;

    fn plan() -> Vec<PlannedLift> {
        // Three instant pours of 1.2 m on days 1, 2, 3, then a ramp to 4.0 m over day 4.
        vec![
            PlannedLift {
                start_ns: DAY,
                finish_ns: DAY,
                top_m: 1.2,
            },
            PlannedLift {
                start_ns: 2 * DAY,
                finish_ns: 2 * DAY,
                top_m: 2.4,
            },
            PlannedLift {
                start_ns: 3 * DAY,
                finish_ns: 3 * DAY,
                top_m: 3.6,
            },
            PlannedLift {
                start_ns: 4 * DAY,
                finish_ns: 5 * DAY,
                top_m: 4.0,
            },
        ]
    }

    #[test]
    fn planned_height_steps_and_ramps() {
        let p = plan();
        assert_eq!(planned_height_m(&p, 0), 0.0);
        assert_eq!(planned_height_m(&p, DAY), 1.2);
        assert_eq!(planned_height_m(&p, DAY + DAY / 2), 1.2);
        assert_eq!(planned_height_m(&p, 3 * DAY), 3.6);
        assert!((planned_height_m(&p, 4 * DAY + DAY / 2) - 3.8).abs() < 1e-12);
        assert_eq!(planned_height_m(&p, 9 * DAY), 4.0);
    }

    #[test]
    fn delay_is_the_time_since_the_plan_reached_the_measured_height() {
        let p = plan();
        // 1.2 m on day 2.5: the plan reached 1.2 m on day 1 and 2.4 m on day 2 — 1.5 days behind.
        assert!((delay_days(&p, 1.2, 2 * DAY + DAY / 2) - 1.5).abs() < 1e-9);
        // 2.4 m on day 1.5: planned for day 2 — half a day ahead.
        assert!((delay_days(&p, 2.4, DAY + DAY / 2) + 0.5).abs() < 1e-9);
        // Nothing built before the plan starts: not late; after: late since the start.
        assert_eq!(delay_days(&p, 0.0, DAY / 2), 0.0);
        assert!((delay_days(&p, 0.0, DAY + DAY / 4) - 0.25).abs() < 1e-9);
        assert!((delay_days(&p, 3.8, 5 * DAY) - 0.5).abs() < 1e-9);
        assert_eq!(delay_days(&[], 1.0, DAY), 0.0);
    }

    #[test]
    fn status_by_thresholds() {
        let t = StatusThresholds::default();
        assert_eq!(status(0.0, 0.0, &t), ColumnStatus::NotStarted);
        assert_eq!(status(0.0, 33.3, &t), ColumnStatus::Behind);
        assert_eq!(status(33.3, 33.3, &t), ColumnStatus::OnSchedule);
        assert_eq!(status(38.0, 33.3, &t), ColumnStatus::OnSchedule);
        assert_eq!(status(66.7, 33.3, &t), ColumnStatus::Ahead);
        assert_eq!(status(99.5, 66.7, &t), ColumnStatus::Complete);
        for s in ["not_started", "on_schedule", "ahead", "behind", "complete"] {
            assert_eq!(ColumnStatus::from_name(s).map(ColumnStatus::name), Some(s));
        }
    }
}
