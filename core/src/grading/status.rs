//! The status of a design point and the rule that moves it (\[Molaei\] §2.3, Fig 8).

/// Where a design point stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum PointStatus {
    /// The map has never seen its ROI. Not the same as invalid: nothing is known.
    #[default]
    Unobserved,
    /// Seen, and the actual height is outside the tolerance (the seed's "not yet valid" and
    /// "unaccepted").
    Invalid,
    /// Seen, within tolerance: its ROI area counts as graded.
    Valid,
    /// A bucket passed over it after the map last saw it (the sensor's view was blocked after the
    /// change): what the map holds may be out of date, so it is never counted as valid.
    Stale,
}

impl PointStatus {
    /// The name stored in the archive (`grading_cells.status`).
    pub fn as_str(self) -> &'static str {
        match self {
            PointStatus::Unobserved => "unobserved",
            PointStatus::Invalid => "invalid",
            PointStatus::Valid => "valid",
            PointStatus::Stale => "stale",
        }
    }
}

/// What the map says about a point at this update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Evidence {
    /// Its ROI was observed since the last bucket pass: actual − design height, m.
    Fresh {
        /// Z_actual − Z_desired, m.
        error_m: f64,
    },
    /// A bucket passed over it after the map last saw it.
    Stale,
    /// No observation of its ROI at all.
    None,
}

/// The next status of a point (Fig 8): within tolerance → valid; outside → invalid; a valid point that
/// leaves the tolerance becomes invalid ("unaccepted"); stale evidence makes it stale; no evidence keeps
/// what it was.
pub fn next_status(previous: PointStatus, evidence: Evidence, tolerance_m: f64) -> PointStatus {
    match evidence {
        Evidence::Fresh { error_m } if error_m.abs() <= tolerance_m => PointStatus::Valid,
        Evidence::Fresh { .. } => PointStatus::Invalid,
        Evidence::Stale => PointStatus::Stale,
        Evidence::None => previous,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use PointStatus::*;

    #[test]
    fn the_fig_8_rule() {
        let fresh = |e| Evidence::Fresh { error_m: e };
        assert_eq!(next_status(Unobserved, fresh(0.3), 0.1), Invalid);
        assert_eq!(
            next_status(Invalid, fresh(-0.1), 0.1),
            Valid,
            "the bound counts"
        );
        assert_eq!(next_status(Valid, fresh(0.05), 0.1), Valid);
        assert_eq!(
            next_status(Valid, fresh(0.1001), 0.1),
            Invalid,
            "unaccepted"
        );
        assert_eq!(next_status(Valid, Evidence::Stale, 0.1), Stale);
        assert_eq!(next_status(Stale, fresh(0.0), 0.1), Valid);
        assert_eq!(next_status(Unobserved, Evidence::None, 0.1), Unobserved);
        assert_eq!(next_status(Valid, Evidence::None, 0.1), Valid);
        assert_eq!(next_status(Valid, fresh(f64::NAN), 0.1), Invalid);
    }
}
