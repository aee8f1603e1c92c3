//! Per-point time in a `PointCloud2`: which field holds it and in what unit.
//!
//! Drivers disagree. Ouster writes `t` as `uint32` nanoseconds after the sweep start, Livox
//! `offset_time` as `uint32` nanoseconds, Velodyne `time` as `float32` seconds relative to the
//! header, Hesai and RoboSense `timestamp` as `float64` seconds since the Unix epoch. [`TimeUnit::Auto`]
//! tells these apart by datatype and magnitude; a site config can name the unit instead.

/// Which fields carry intensity and time, and the time unit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PointOptions {
    /// Intensity field names, the first present wins.
    pub intensity_fields: Vec<String>,
    /// Per-point time field names, the first present wins.
    pub time_fields: Vec<String>,
    /// How time values become seconds after the header stamp.
    pub time_unit: TimeUnit,
}

/// Intensity field names looked for by default.
pub const INTENSITY_FIELDS: [&str; 3] = ["intensity", "reflectivity", "i"];
/// Per-point time field names looked for by default.
pub const TIME_FIELDS: [&str; 6] = ["t", "time", "timestamp", "offset_time", "time_offset", "ts"];

impl Default for PointOptions {
    fn default() -> Self {
        PointOptions {
            intensity_fields: INTENSITY_FIELDS.iter().map(|s| (*s).to_owned()).collect(),
            time_fields: TIME_FIELDS.iter().map(|s| (*s).to_owned()).collect(),
            time_unit: TimeUnit::Auto,
        }
    }
}

/// The unit of a per-point time field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TimeUnit {
    /// Integer fields are nanoseconds after the stamp; float fields are seconds since the epoch
    /// when their median exceeds 10⁶ (about 11.6 days), else seconds after the stamp.
    #[default]
    Auto,
    /// Seconds after the header stamp.
    Seconds,
    /// Milliseconds after the header stamp.
    Milliseconds,
    /// Microseconds after the header stamp.
    Microseconds,
    /// Nanoseconds after the header stamp.
    Nanoseconds,
    /// Seconds since the Unix epoch.
    EpochSeconds,
}

impl TimeUnit {
    /// The unit named in a config: `auto`, `s`, `ms`, `us`, `ns` or `epoch_s`.
    pub fn from_name(name: &str) -> Option<TimeUnit> {
        Some(match name {
            "auto" | "" => TimeUnit::Auto,
            "s" => TimeUnit::Seconds,
            "ms" => TimeUnit::Milliseconds,
            "us" => TimeUnit::Microseconds,
            "ns" => TimeUnit::Nanoseconds,
            "epoch_s" => TimeUnit::EpochSeconds,
            _ => return None,
        })
    }

    /// `values` of a field of `datatype` as seconds after `stamp_ns`. Epoch times are
    /// subtracted in `f64` before narrowing, so microsecond offsets survive.
    pub fn resolve(self, values: &[f64], datatype: u8, stamp_ns: i64) -> Vec<f32> {
        let unit = match self {
            TimeUnit::Auto => Self::detect(values, datatype),
            other => other,
        };
        let stamp_s = stamp_ns as f64 * 1e-9;
        let convert = |v: f64| -> f64 {
            match unit {
                TimeUnit::Milliseconds => v * 1e-3,
                TimeUnit::Microseconds => v * 1e-6,
                TimeUnit::Nanoseconds => v * 1e-9,
                TimeUnit::EpochSeconds => v - stamp_s,
                TimeUnit::Seconds | TimeUnit::Auto => v,
            }
        };
        values.iter().map(|v| convert(*v) as f32).collect()
    }

    fn detect(values: &[f64], datatype: u8) -> TimeUnit {
        use super::PointField;
        if !matches!(datatype, PointField::FLOAT32 | PointField::FLOAT64) {
            return TimeUnit::Nanoseconds;
        }
        let mut finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        if finite.is_empty() {
            return TimeUnit::Seconds;
        }
        let mid = finite.len() / 2;
        let (_, median, _) = finite.select_nth_unstable_by(mid, f64::total_cmp);
        match median.abs() > 1e6 {
            true => TimeUnit::EpochSeconds,
            false => TimeUnit::Seconds,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros2::PointField;

    #[test]
    fn auto_tells_the_common_driver_conventions_apart() {
        let stamp_ns = 1_700_000_000_000_000_000;
        // Ouster/Livox: uint32 nanoseconds.
        let ns = TimeUnit::Auto.resolve(&[0.0, 50_000_000.0], PointField::UINT32, stamp_ns);
        assert_eq!(ns, [0.0, 0.05]);
        // Velodyne: float32 seconds after the stamp.
        let s = TimeUnit::Auto.resolve(&[-0.1, 0.02], PointField::FLOAT32, stamp_ns);
        assert_eq!(s, [-0.1, 0.02]);
        // Hesai/RoboSense: float64 epoch seconds, microsecond offsets kept.
        let epoch = TimeUnit::Auto.resolve(
            &[1_700_000_000.000_012, 1_700_000_000.099_5],
            PointField::FLOAT64,
            stamp_ns,
        );
        assert!((epoch[0] - 12e-6).abs() < 1e-6, "{epoch:?}");
        assert!((epoch[1] - 0.0995).abs() < 1e-6, "{epoch:?}");
        // An explicit unit overrides the guess.
        let us = TimeUnit::Microseconds.resolve(&[1500.0], PointField::FLOAT32, 0);
        assert_eq!(us, [0.0015]);
        assert_eq!(TimeUnit::from_name("epoch_s"), Some(TimeUnit::EpochSeconds));
        assert_eq!(TimeUnit::from_name("fortnights"), None);
    }
}
