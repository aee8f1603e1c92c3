//! Where a table's files go: `<root>/<table>/site=<id>/date=YYYY-MM-DD/part-<time>-<uuid>.parquet`, Hive
//! partitions that DuckDB, Polars and Spark read back as `site` and `date` columns.

use std::path::{Path, PathBuf};

/// `YYYY-MM-DD` (UTC) of `ns` since the Unix epoch.
pub fn date_string(ns: i64) -> String {
    sitetwin_formats::utc::date_time(ns.div_euclid(1_000_000_000)).0
}

/// The partition directory of `table` for `site` on the date of `ns`.
pub fn partition_dir(root: &Path, table: &str, site: &str, ns: i64) -> PathBuf {
    root.join(table)
        .join(format!("site={site}"))
        .join(format!("date={}", date_string(ns)))
}

/// A new part file's name: the first row's time (so names sort by time) and a random v4 UUID (so two
/// writers never collide).
pub fn part_name(first_ns: i64) -> String {
    format!(
        "part-{first_ns:020}-{}.parquet",
        uuid::Uuid::new_v4().simple()
    )
}

/// Whether `name` is one of the archive's temporary files (`.<final name>.tmp`).
pub fn is_temporary(name: &str) -> bool {
    name.starts_with('.') && name.ends_with(".tmp")
}

/// Removes the temporary files an interrupted writer left anywhere under `root`; returns them.
pub fn remove_temporaries(root: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut removed = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let entries = match std::fs::read_dir(&dir) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(e),
        };
        for entry in entries {
            let entry = entry?;
            let path = entry.path();
            if entry.file_type()?.is_dir() {
                stack.push(path);
            } else if is_temporary(&entry.file_name().to_string_lossy()) {
                std::fs::remove_file(&path)?;
                removed.push(path);
            }
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_follow_the_calendar() {
        assert_eq!(date_string(0), "1970-01-01");
        assert_eq!(date_string(-1), "1969-12-31");
        // 2024-02-29 12:00 UTC = 1709208000 s; 2026-12-18 = 1797552000 s.
        assert_eq!(date_string(1_709_208_000 * 1_000_000_000), "2024-02-29");
        assert_eq!(date_string(1_797_552_000 * 1_000_000_000), "2026-12-18");
        assert_eq!(date_string(1_797_552_000 * 1_000_000_000 - 1), "2026-12-17");
    }

    #[test]
    fn partitions_and_temporaries() -> std::io::Result<()> {
        let dir = tempfile::tempdir()?;
        let p = partition_dir(dir.path(), "grading_cells", "s1", 0);
        assert!(p.ends_with("grading_cells/site=s1/date=1970-01-01"));
        let a = part_name(5);
        assert!(a.starts_with("part-00000000000000000005-") && a.ends_with(".parquet"));
        assert_ne!(a, part_name(5));
        std::fs::create_dir_all(&p)?;
        std::fs::write(p.join(".part-1.parquet.tmp"), b"half")?;
        std::fs::write(p.join("part-1.parquet"), b"whole")?;
        let removed = remove_temporaries(dir.path())?;
        assert_eq!(removed.len(), 1);
        assert!(p.join("part-1.parquet").exists());
        assert!(remove_temporaries(&dir.path().join("missing"))?.is_empty());
        Ok(())
    }
}
