//! What `export` and `report` share about reading an archive: which site, and times as people write
//! them (RFC 3339, UTC).

use anyhow::{bail, Context};
use sitetwin_analytics::archive::read;
use std::path::Path;

/// The site to read `table` of: `site` when given (it must exist), else the archive's only site.
pub fn pick_site(root: &Path, table: &str, site: Option<&str>) -> anyhow::Result<String> {
    let sites = read::sites(root, table)?;
    match site {
        Some(s) if sites.iter().any(|x| x == s) => Ok(s.to_string()),
        Some(s) => bail!(
            "{table} under {} has no site {s:?}; it has {}",
            root.display(),
            list(&sites)
        ),
        None => match sites.as_slice() {
            [only] => Ok(only.clone()),
            [] => bail!("{table} under {} has no site partitions", root.display()),
            _ => bail!(
                "{table} under {} has sites {}; pick one with --site",
                root.display(),
                list(&sites)
            ),
        },
    }
}

fn list(sites: &[String]) -> String {
    match sites.is_empty() {
        true => "none".into(),
        false => sites.join(", "),
    }
}

/// Parses an RFC 3339 time (`2026-01-01T00:05:00Z`, `2026-01-01T02:05:00+02:00`) to ns since the
/// Unix epoch: the `--time` value parser.
pub fn parse_time(text: &str) -> Result<i64, String> {
    let t: jiff::Timestamp = text
        .parse()
        .map_err(|e| format!("{text:?} is not an RFC 3339 time like 2026-01-01T00:05:00Z ({e})"))?;
    i64::try_from(t.as_nanosecond()).map_err(|_| format!("{text:?} is out of range"))
}

/// `ns` since the Unix epoch as RFC 3339 in UTC (`2026-01-01T00:00:59.9Z`).
pub fn time_text(ns: i64) -> String {
    match jiff::Timestamp::from_nanosecond(i128::from(ns)) {
        Ok(t) => t.to_string(),
        Err(_) => format!("{ns} ns"),
    }
}

/// Checks that `root` is a directory, naming it otherwise.
pub fn check_root(root: &Path) -> anyhow::Result<()> {
    let meta = std::fs::metadata(root)
        .with_context(|| format!("archive {} (pass --data <archive root>)", root.display()))?;
    if !meta.is_dir() {
        bail!("archive {} is not a directory", root.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_parse_with_offsets_and_print_in_utc() {
        let ns = 1_767_225_900_000_000_000; // 2026-01-01T00:05:00Z
        assert_eq!(parse_time("2026-01-01T00:05:00Z"), Ok(ns));
        assert_eq!(parse_time("2026-01-01T02:05:00+02:00"), Ok(ns));
        assert_eq!(time_text(ns + 900_000_000), "2026-01-01T00:05:00.9Z");
        assert!(parse_time("yesterday").is_err_and(|e| e.contains("RFC 3339")));
    }
}
