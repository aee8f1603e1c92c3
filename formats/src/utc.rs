//! Calendar date and time of a Unix timestamp, for the stamps that text formats carry.
//!
//! Writers take the time as an argument instead of reading a clock, so the same input always
//! gives the same bytes.

/// `(YYYY-MM-DD, hh:mm:ss)` in UTC for `unix_s` seconds since 1970-01-01T00:00:00Z.
pub fn date_time(unix_s: i64) -> (String, String) {
    let (days, secs) = (unix_s.div_euclid(86_400), unix_s.rem_euclid(86_400));
    let (y, m, d) = civil_from_days(days);
    let time = format!("{:02}:{:02}:{:02}", secs / 3600, secs / 60 % 60, secs % 60);
    (format!("{y:04}-{m:02}-{d:02}"), time)
}

/// Proleptic Gregorian `(year, month, day)` of a day count from 1970-01-01 (Howard Hinnant's
/// `civil_from_days`).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = yoe + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_dates() {
        assert_eq!(date_time(0), ("1970-01-01".into(), "00:00:00".into()));
        // `date -u -d @1709210096` = Thu Feb 29 12:34:56 UTC 2024 (a leap day).
        assert_eq!(
            date_time(1_709_210_096),
            ("2024-02-29".into(), "12:34:56".into())
        );
        assert_eq!(date_time(-1), ("1969-12-31".into(), "23:59:59".into()));
    }
}
