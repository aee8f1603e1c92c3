//! Calendar date and time of a Unix timestamp, for the stamps that text formats carry, and
//! the other way: [`parse_datetime_ns`] for the dates of schedules.
//!
//! Writers take the time as an argument instead of reading a clock, so the same input always
//! gives the same bytes.

/// A date or time that [`parse_datetime_ns`] cannot read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("bad date `{text}`: {reason}")]
pub struct DateTimeError {
    /// The text given.
    pub text: String,
    /// What is wrong with it.
    pub reason: String,
}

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

/// Days from 1970-01-01 of a proleptic Gregorian date (Howard Hinnant's `days_from_civil`).
fn days_from_civil(year: i64, month: u32, day: u32) -> i64 {
    let y = year - i64::from(month <= 2);
    let era = y.div_euclid(400);
    let yoe = y.rem_euclid(400);
    let mp = i64::from((month + 9) % 12);
    let doy = (153 * mp + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

fn days_in_month(year: i64, month: u32) -> u32 {
    let leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
    match month {
        2 if leap => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

/// The digits of `s` as a number, `None` unless `s` is all ASCII digits of length `len`.
fn digits(s: &str, len: usize) -> Option<u32> {
    match s.len() == len && s.bytes().all(|b| b.is_ascii_digit()) {
        true => s.parse().ok(),
        false => None,
    }
}

/// Seconds east of UTC of a `Z`, `±hh:mm`, `±hhmm` or `±hh` suffix.
fn offset_s(zone: &str) -> Option<i64> {
    if zone.eq_ignore_ascii_case("z") {
        return Some(0);
    }
    let sign = match zone.as_bytes().first()? {
        b'+' => 1,
        b'-' => -1,
        _ => return None,
    };
    let hm = zone[1..].replace(':', "");
    let (h, m) = match hm.len() {
        2 => (digits(&hm, 2)?, 0),
        4 => (digits(hm.get(..2)?, 2)?, digits(hm.get(2..)?, 2)?),
        _ => return None,
    };
    (h <= 23 && m <= 59).then(|| sign * i64::from(h * 3600 + m * 60))
}

/// Nanoseconds of `hh:mm[:ss[.fraction]]`, `None` when malformed or out of range.
fn time_of_day_ns(t: &str) -> Option<i64> {
    let mut parts = t.splitn(3, ':');
    let h = digits(parts.next()?, 2)?;
    let m = digits(parts.next()?, 2)?;
    let (s, frac_ns) = match parts.next() {
        None => (0, 0),
        Some(sec) => {
            let (whole, frac) = sec.split_once(['.', ',']).unwrap_or((sec, ""));
            let digits_ok = frac.bytes().all(|b| b.is_ascii_digit()) && frac.len() <= 9;
            if !digits_ok {
                return None;
            }
            let padded = format!("{frac:0<9}");
            (digits(whole, 2)?, padded.parse::<i64>().ok()?)
        }
    };
    (h <= 23 && m <= 59 && s <= 59)
        .then(|| i64::from(h * 3600 + m * 60 + s) * 1_000_000_000 + frac_ns)
}

/// Nanoseconds since the Unix epoch of an RFC 3339 / ISO 8601 date-time:
/// `2026-01-03T08:00:00Z`, `2026-01-03T08:00:00.5+02:00`, `2026-01-03 08:00` (no offset:
/// UTC), or a bare date `2026-01-03` (midnight UTC). Fractions of a second to 1 ns.
///
/// # Errors
/// [`DateTimeError`] naming the text and what is wrong (layout, a field out of range).
pub fn parse_datetime_ns(text: &str) -> Result<i64, DateTimeError> {
    let t = text.trim();
    let bad = |reason: &str| DateTimeError {
        text: text.into(),
        reason: reason.into(),
    };
    let date = t.get(..10).ok_or_else(|| bad("expected YYYY-MM-DD"))?;
    let fields = (
        digits(date.get(..4).unwrap_or_default(), 4),
        date.get(4..5),
        date.get(7..8),
    );
    let (Some(year), Some("-"), Some("-")) = fields else {
        return Err(bad("expected YYYY-MM-DD"));
    };
    let month = date
        .get(5..7)
        .and_then(|m| digits(m, 2))
        .ok_or_else(|| bad("bad month"))?;
    let day = date
        .get(8..10)
        .and_then(|d| digits(d, 2))
        .ok_or_else(|| bad("bad day"))?;
    let year = i64::from(year);
    if !(1..=12).contains(&month) || day == 0 || day > days_in_month(year, month) {
        return Err(bad("no such day"));
    }
    let days = days_from_civil(year, month, day);
    let rest = &t[10..];
    let (time_ns, offset) = match rest.chars().next() {
        None => (0, 0),
        Some('T' | 't' | ' ') => {
            let body = &rest[1..];
            let zone_at = body.find(['Z', 'z', '+', '-']).unwrap_or(body.len());
            let (time, zone) = body.split_at(zone_at);
            let offset = match zone.is_empty() {
                true => 0,
                false => offset_s(zone).ok_or_else(|| bad("bad UTC offset"))?,
            };
            let ns = time_of_day_ns(time.trim()).ok_or_else(|| bad("expected hh:mm[:ss[.f]]"))?;
            (ns, offset)
        }
        Some(_) => return Err(bad("expected `T` or a space after the date")),
    };
    Ok((days * 86_400 - offset) * 1_000_000_000 + time_ns)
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

    #[test]
    fn parsed_dates_agree_with_date_time() {
        let s = 1_000_000_000_i64;
        let at = |t: &str| parse_datetime_ns(t).map(|ns| ns / s);
        assert_eq!(at("2024-02-29T12:34:56Z"), Ok(1_709_210_096));
        assert_eq!(at("2024-02-29t12:34:56z"), Ok(1_709_210_096));
        assert_eq!(at("2024-02-29T14:34:56+02:00"), Ok(1_709_210_096));
        assert_eq!(at("2024-02-29T07:04:56-0530"), Ok(1_709_210_096));
        assert_eq!(at("2024-02-29 12:34"), Ok(1_709_210_040));
        assert_eq!(at("2024-02-29"), Ok(1_709_164_800));
        assert_eq!(at("1969-12-31T23:59:59Z"), Ok(-1));
        assert_eq!(
            parse_datetime_ns("2026-01-03T08:00:00.25Z"),
            Ok(1_767_427_200_250_000_000)
        );
        for (k, d) in [0, 59, 365, 20_000, -1, -800].into_iter().enumerate() {
            let (date, time) = date_time(d * 86_400 + 3_723 + k as i64);
            assert_eq!(
                at(&format!("{date}T{time}")),
                Ok(d * 86_400 + 3_723 + k as i64)
            );
        }
        for bad in [
            "2026-02-29",
            "2026-13-01",
            "2026-1-01",
            "26-01-01",
            "2026-01-01T25:00",
            "2026-01-01T08",
            "2026-01-01T08:00+2",
            "2026-01-01X08:00",
            "2026-01-01T08:00:00.1234567890Z",
            "",
            "2026-01-01T08:00:5",
        ] {
            assert!(parse_datetime_ns(bad).is_err(), "{bad}");
        }
    }
}
