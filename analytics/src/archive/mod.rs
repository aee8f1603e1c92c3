//! The archive every analysis writes to: one directory per table, Hive partitions by site and date,
//! atomic Parquet part files (see `docs/tables.md`).
//!
//! ```text
//! <root>/<table>/site=<id>/date=YYYY-MM-DD/part-<first time ns>-<uuid>.parquet
//! ```
//!
//! Rows are buffered by the caller and written at each flush as one part file per date they fall on.
//! Opening an archive removes the temporary files an interrupted writer left behind. [`read`] walks the
//! partitions back and decodes rows ([`read::FromBatch`]).

mod file;
pub mod layout;
pub mod read;
pub mod schema;

pub use file::{write_parquet_atomic, ArchiveError, ROW_GROUP_ROWS};
pub use schema::{Column, Table};

use arrow_array::RecordBatch;
use arrow_schema::ArrowError;
use std::path::{Path, PathBuf};

/// Rows of one archived table.
pub trait TableRows: Sized {
    /// The table they belong to.
    const TABLE: &'static Table;
    /// The row's `time`, ns since the Unix epoch: it picks the date partition.
    fn time_ns(&self) -> i64;
    /// The rows as one Arrow batch, columns in [`Table::columns`] order.
    fn batch(rows: &[Self]) -> Result<RecordBatch, ArrowError>;
}

/// An open archive for one site.
#[derive(Debug)]
pub struct Archive {
    root: PathBuf,
    site: String,
    files: Vec<PathBuf>,
    rows_written: u64,
}

impl Archive {
    /// Opens (creating) the archive at `root` for `site`, removing interrupted temporary files.
    pub fn open(root: &Path, site: &str) -> Result<Self, ArchiveError> {
        std::fs::create_dir_all(root).map_err(|source| ArchiveError::Io {
            op: "create directory",
            path: root.to_path_buf(),
            source,
        })?;
        let removed = layout::remove_temporaries(root).map_err(|source| ArchiveError::Io {
            op: "clean temporary files under",
            path: root.to_path_buf(),
            source,
        })?;
        for path in &removed {
            tracing::warn!(path = %path.display(), "removed a temporary file an interrupted writer left");
        }
        Ok(Self {
            root: root.to_path_buf(),
            site: site.to_string(),
            files: Vec::new(),
            rows_written: 0,
        })
    }

    /// The archive's root.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Every file written so far.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// Rows written so far, all tables.
    pub fn rows_written(&self) -> u64 {
        self.rows_written
    }

    /// Writes `rows` as new part files of their table, one per date; returns the files.
    pub fn write<R: TableRows>(&mut self, rows: &[R]) -> Result<Vec<PathBuf>, ArchiveError> {
        let table = R::TABLE;
        let table_err = |e: ArrowError| ArchiveError::Table {
            table: table.name,
            reason: e.to_string(),
        };
        let mut written = Vec::new();
        let mut start = 0;
        while start < rows.len() {
            let date = layout::date_string(rows[start].time_ns());
            let len = rows[start..]
                .iter()
                .take_while(|r| layout::date_string(r.time_ns()) == date)
                .count();
            let chunk = &rows[start..start + len];
            let batch = table
                .annotate(R::batch(chunk).map_err(table_err)?)
                .map_err(table_err)?;
            let dir = layout::partition_dir(&self.root, table.name, &self.site, chunk[0].time_ns());
            let path = dir.join(layout::part_name(chunk[0].time_ns()));
            write_parquet_atomic(&path, &batch)?;
            tracing::debug!(table = table.name, rows = len, path = %path.display(), "part written");
            self.rows_written += len as u64;
            self.files.push(path.clone());
            written.push(path);
            start += len;
        }
        Ok(written)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::CoverageRow;
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

    const DAY_NS: i64 = 86_400_000_000_000;

    fn row(stamp_ns: i64) -> CoverageRow {
        CoverageRow {
            site: "s1".into(),
            layer: "elevation".into(),
            coverage: crate::coverage::Coverage {
                stamp_ns,
                tiles: 1,
                observed_cells: 2,
                observed_area_m2: 0.005,
                mean_height_m: 0.1,
                tile_updates: 3,
            },
        }
    }

    #[test]
    fn rows_across_midnight_go_to_two_date_partitions_and_a_left_temporary_is_removed(
    ) -> Result<(), Box<dyn std::error::Error>> {
        let dir = tempfile::tempdir()?;
        let stale = dir.path().join("map_coverage/site=s1/date=1970-01-01");
        std::fs::create_dir_all(&stale)?;
        std::fs::write(stale.join(".part-1.parquet.tmp"), b"interrupted")?;
        let mut archive = Archive::open(dir.path(), "s1")?;
        assert!(!stale.join(".part-1.parquet.tmp").exists());
        let files = archive.write(&[row(DAY_NS - 2), row(DAY_NS - 1), row(DAY_NS)])?;
        assert_eq!(files.len(), 2);
        assert!(files[0].to_string_lossy().contains("date=1970-01-01"));
        assert!(files[1].to_string_lossy().contains("date=1970-01-02"));
        assert_eq!(archive.rows_written(), 3);
        let file = std::fs::File::open(&files[0])?;
        let builder = ParquetRecordBatchReaderBuilder::try_new(file)?;
        let kv = builder
            .metadata()
            .file_metadata()
            .key_value_metadata()
            .cloned()
            .unwrap_or_default();
        let version = kv.iter().find(|k| k.key == "sitetwin.schema_version");
        assert_eq!(version.and_then(|k| k.value.as_deref()), Some("2"));
        let rows: usize = builder
            .build()?
            .map(|b| b.map(|b| b.num_rows()).unwrap_or(0))
            .sum();
        assert_eq!(rows, 2);
        Ok(())
    }
}
