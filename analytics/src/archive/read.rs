//! Reading the archive back: walk a table's Hive partitions (`<root>/<table>/site=<id>/date=<day>/`),
//! read its part files (optionally only some columns), and decode rows with [`FromBatch`].
//!
//! Temporary files (`.<name>.tmp`) are never read. Part files are returned in partition and name order:
//! by site, then date, then the first row's time (the part name starts with it), so rows come back in time
//! order within a site. A file that is not Parquet, or a column of the wrong type, is a [`ReadError`]
//! naming the file and column.
//!
//! ```no_run
//! use sitetwin_analytics::archive::read::{read_rows, read_table};
//! use sitetwin_analytics::tables::SurfaceCellRow;
//! # fn demo() -> Result<(), sitetwin_analytics::archive::read::ReadError> {
//! let root = std::path::Path::new("sitetwin-data");
//! let batches = read_table(root, "surface_cells", Some("demo"))?;
//! let rows: Vec<SurfaceCellRow> = read_rows(root, Some("demo"))?;
//! println!("{} batches, {} rows", batches.len(), rows.len());
//! # Ok(()) }
//! ```

use super::layout::is_temporary;
use super::TableRows;
use arrow_array::{
    Array, ArrayRef, Float64Array, RecordBatch, StringArray, TimestampNanosecondArray, UInt64Array,
};
use arrow_schema::{DataType, TimeUnit};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ProjectionMask;
use std::fs::File;
use std::path::{Path, PathBuf};

/// Why a table could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The archive has no directory for the table.
    #[error("no table {table} under {root} (is it a sitetwin archive, `out_dir` of [analytics]?)")]
    NoTable {
        /// Archive root.
        root: PathBuf,
        /// Table name.
        table: String,
    },
    /// The table has no partition of the site asked for.
    #[error("table {table} has no site {site:?} (sites: {available:?})")]
    NoSite {
        /// Table name.
        table: String,
        /// The site asked for.
        site: String,
        /// The sites it has.
        available: Vec<String>,
    },
    /// A file system operation failed.
    #[error("{op} {path}: {source}")]
    Io {
        /// What was being done.
        op: &'static str,
        /// On which path.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A part file is not readable Parquet.
    #[error("parquet {path}: {reason}")]
    Parquet {
        /// The part file.
        path: PathBuf,
        /// What parquet said.
        reason: String,
    },
    /// A column is missing, has another type than documented, or holds a value the table forbids.
    #[error("{path}: column {column}: {reason}")]
    Column {
        /// The part file.
        path: PathBuf,
        /// Column name.
        column: String,
        /// What is wrong.
        reason: String,
    },
}

fn io(op: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> ReadError {
    let path = path.to_path_buf();
    move |source| ReadError::Io { op, path, source }
}

/// One part file of a table, with its partition values.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct PartFile {
    /// The `site=` partition.
    pub site: String,
    /// The `date=` partition, `YYYY-MM-DD`.
    pub date: String,
    /// The file.
    pub path: PathBuf,
}

/// The directories under `dir` named `<key>=<value>`, as `(value, path)` sorted by value.
fn partitions(dir: &Path, key: &str) -> Result<Vec<(String, PathBuf)>, ReadError> {
    let prefix = format!("{key}=");
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io("list", dir))? {
        let entry = entry.map_err(io("list", dir))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let is_dir = entry
            .file_type()
            .map_err(io("stat", &entry.path()))?
            .is_dir();
        if let (true, Some(value)) = (is_dir, name.strip_prefix(&prefix)) {
            out.push((value.to_string(), entry.path()));
        }
    }
    out.sort();
    Ok(out)
}

/// The table's directory, or [`ReadError::NoTable`].
fn table_dir(root: &Path, table: &str) -> Result<PathBuf, ReadError> {
    let dir = root.join(table);
    match dir.is_dir() {
        true => Ok(dir),
        false => Err(ReadError::NoTable {
            root: root.to_path_buf(),
            table: table.to_string(),
        }),
    }
}

/// The sites `table` has partitions for, sorted.
pub fn sites(root: &Path, table: &str) -> Result<Vec<String>, ReadError> {
    let dir = table_dir(root, table)?;
    Ok(partitions(&dir, "site")?
        .into_iter()
        .map(|(s, _)| s)
        .collect())
}

/// Every part file of `table` (of `site`, or of every site), in site, date and name order.
pub fn list_parts(
    root: &Path,
    table: &str,
    site: Option<&str>,
) -> Result<Vec<PartFile>, ReadError> {
    let dir = table_dir(root, table)?;
    let mut site_dirs = partitions(&dir, "site")?;
    if let Some(wanted) = site {
        let available: Vec<String> = site_dirs.iter().map(|(s, _)| s.clone()).collect();
        site_dirs.retain(|(s, _)| s == wanted);
        if site_dirs.is_empty() {
            return Err(ReadError::NoSite {
                table: table.to_string(),
                site: wanted.to_string(),
                available,
            });
        }
    }
    let mut parts = Vec::new();
    for (site, site_dir) in site_dirs {
        for (date, date_dir) in partitions(&site_dir, "date")? {
            let mut files = Vec::new();
            for entry in std::fs::read_dir(&date_dir).map_err(io("list", &date_dir))? {
                let entry = entry.map_err(io("list", &date_dir))?;
                let name = entry.file_name().to_string_lossy().into_owned();
                if !is_temporary(&name) && name.ends_with(".parquet") {
                    files.push(entry.path());
                }
            }
            files.sort();
            parts.extend(files.into_iter().map(|path| PartFile {
                site: site.clone(),
                date: date.clone(),
                path,
            }));
        }
    }
    Ok(parts)
}

/// The batches of one part file; `columns` picks columns by name (all when `None`).
pub fn read_part(path: &Path, columns: Option<&[&str]>) -> Result<Vec<RecordBatch>, ReadError> {
    let parquet_err = |e: &dyn std::fmt::Display| ReadError::Parquet {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let file = File::open(path).map_err(io("open", path))?;
    let mut builder =
        ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| parquet_err(&e))?;
    if let Some(names) = columns {
        let mask = ProjectionMask::columns(builder.parquet_schema(), names.iter().copied());
        builder = builder.with_projection(mask);
    }
    let reader = builder.build().map_err(|e| parquet_err(&e))?;
    reader
        .map(|b| b.map_err(|e| parquet_err(&e)))
        .collect::<Result<Vec<_>, _>>()
}

/// Every batch of `table` (of `site`, or of every site), in [`list_parts`] order.
pub fn read_table(
    root: &Path,
    table: &str,
    site: Option<&str>,
) -> Result<Vec<RecordBatch>, ReadError> {
    let mut batches = Vec::new();
    for part in list_parts(root, table, site)? {
        batches.extend(read_part(&part.path, None)?);
    }
    Ok(batches)
}

/// Rows that can be decoded from their table's batches (the inverse of [`TableRows::batch`]).
pub trait FromBatch: TableRows {
    /// The rows of `batch`, read from `path` (named in errors).
    fn from_batch(batch: &RecordBatch, path: &Path) -> Result<Vec<Self>, ReadError>;
}

/// Every row of `R`'s table (of `site`, or of every site), in [`list_parts`] order.
pub fn read_rows<R: FromBatch>(root: &Path, site: Option<&str>) -> Result<Vec<R>, ReadError> {
    let mut rows = Vec::new();
    for part in list_parts(root, R::TABLE.name, site)? {
        for batch in read_part(&part.path, None)? {
            rows.extend(R::from_batch(&batch, &part.path)?);
        }
    }
    Ok(rows)
}

/// The distinct `time` values of `parts` (ns since the Unix epoch, ascending) with, for each, the parts
/// holding rows of that time. Reads only the `time` column.
pub fn times_in(parts: &[PartFile]) -> Result<Vec<(i64, Vec<PathBuf>)>, ReadError> {
    let mut times: std::collections::BTreeMap<i64, Vec<PathBuf>> = Default::default();
    for part in parts {
        for batch in read_part(&part.path, Some(&["time"]))? {
            let columns = Columns::new(&batch, &part.path);
            let time = columns.time("time")?;
            columns.no_nulls("time", time)?;
            for t in time.values().iter().copied() {
                let files = times.entry(t).or_default();
                if files.last() != Some(&part.path) {
                    files.push(part.path.clone());
                }
            }
        }
    }
    Ok(times.into_iter().collect())
}

/// The rows of `R` whose `time` is `time_ns`, from `files` (as [`times_in`] lists them).
pub fn rows_at<R: FromBatch>(files: &[PathBuf], time_ns: i64) -> Result<Vec<R>, ReadError> {
    let mut rows = Vec::new();
    for path in files {
        for batch in read_part(path, None)? {
            rows.extend(
                R::from_batch(&batch, path)?
                    .into_iter()
                    .filter(|r| r.time_ns() == time_ns),
            );
        }
    }
    Ok(rows)
}

/// Typed access to a batch's columns by name, errors naming the file and column.
pub struct Columns<'a> {
    batch: &'a RecordBatch,
    path: &'a Path,
}

impl<'a> Columns<'a> {
    /// The columns of `batch`, read from `path`.
    pub fn new(batch: &'a RecordBatch, path: &'a Path) -> Self {
        Self { batch, path }
    }

    fn error(&self, column: &str, reason: String) -> ReadError {
        ReadError::Column {
            path: self.path.to_path_buf(),
            column: column.to_string(),
            reason,
        }
    }

    fn column(&self, name: &str) -> Result<&'a ArrayRef, ReadError> {
        self.batch
            .column_by_name(name)
            .ok_or_else(|| self.error(name, "missing".into()))
    }

    fn typed<T: Array + 'static>(&self, name: &str, expected: &str) -> Result<&'a T, ReadError> {
        let column = self.column(name)?;
        column.as_any().downcast_ref::<T>().ok_or_else(|| {
            self.error(
                name,
                format!("type {} where {expected} was expected", column.data_type()),
            )
        })
    }

    /// A `Float64` column (nulls allowed; check with [`Array::is_null`]).
    pub fn f64(&self, name: &str) -> Result<&'a Float64Array, ReadError> {
        self.typed(name, "Float64")
    }

    /// A `UInt64` column.
    pub fn u64(&self, name: &str) -> Result<&'a UInt64Array, ReadError> {
        self.typed(name, "UInt64")
    }

    /// A `Utf8` column.
    pub fn utf8(&self, name: &str) -> Result<&'a StringArray, ReadError> {
        self.typed(name, "Utf8")
    }

    /// A `Timestamp(ns, "UTC")` column.
    pub fn time(&self, name: &str) -> Result<&'a TimestampNanosecondArray, ReadError> {
        let column = self.column(name)?;
        match column.data_type() {
            DataType::Timestamp(TimeUnit::Nanosecond, Some(tz)) if tz.as_ref() == "UTC" => {}
            other => {
                return Err(self.error(
                    name,
                    format!("type {other} where Timestamp(ns, \"UTC\") was expected"),
                ))
            }
        }
        self.typed(name, "Timestamp(ns, \"UTC\")")
    }

    /// Errors when `array` (the column `name`) has a null: for the columns the table never leaves empty.
    pub fn no_nulls(&self, name: &str, array: &dyn Array) -> Result<(), ReadError> {
        match array.null_count() {
            0 => Ok(()),
            n => Err(self.error(name, format!("{n} nulls in a column that has none"))),
        }
    }
}
