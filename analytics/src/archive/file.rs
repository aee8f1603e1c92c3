//! Atomic Parquet files: zstd, statistics on every column chunk and page, row groups of at most
//! [`ROW_GROUP_ROWS`] rows (rows arrive sorted by time, so each group's min/max `time` lets a time filter
//! skip it), the schema's metadata copied into the file's key–value metadata.

use arrow_array::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::{EnabledStatistics, WriterProperties};
use std::fs::{self, File};
use std::path::{Path, PathBuf};

/// Why a table could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ArchiveError {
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
    /// A table's rows do not form its documented batch.
    #[error("building table {table}: {reason}")]
    Table {
        /// Table name.
        table: &'static str,
        /// What Arrow said.
        reason: String,
    },
    /// Arrow or Parquet refused the data.
    #[error("parquet {path}: {reason}")]
    Parquet {
        /// Target file.
        path: PathBuf,
        /// What parquet said.
        reason: String,
    },
}

fn io(op: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> ArchiveError {
    let path = path.to_path_buf();
    move |source| ArchiveError::Io { op, path, source }
}

/// Rows per row group at most.
pub const ROW_GROUP_ROWS: usize = 65_536;

/// Writes `batch` to `path` atomically: a hidden temporary file in the same directory is written,
/// synced and renamed over `path`, and the directory is synced.
pub fn write_parquet_atomic(path: &Path, batch: &RecordBatch) -> Result<u64, ArchiveError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(dir).map_err(io("create directory", dir))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp"));
    let file = File::create(&tmp).map_err(io("create", &tmp))?;
    let key_values: Vec<KeyValue> = batch
        .schema()
        .metadata()
        .iter()
        .map(|(k, v)| KeyValue::new(k.clone(), v.clone()))
        .collect();
    let props = WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::default()))
        .set_statistics_enabled(EnabledStatistics::Page)
        .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
        .set_key_value_metadata((!key_values.is_empty()).then_some(key_values))
        .build();
    let parquet_err = |e: parquet::errors::ParquetError| ArchiveError::Parquet {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let mut writer =
        ArrowWriter::try_new(file, batch.schema(), Some(props)).map_err(parquet_err)?;
    writer.write(batch).map_err(parquet_err)?;
    let file = writer.into_inner().map_err(parquet_err)?;
    file.sync_all().map_err(io("sync", &tmp))?;
    let bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
    fs::rename(&tmp, path).map_err(io("rename", path))?;
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow_array::{ArrayRef, Int64Array};
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    use std::sync::Arc;

    #[test]
    fn written_file_reads_back_and_leaves_no_temporary() -> Result<(), Box<dyn std::error::Error>> {
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("t/part.parquet");
        let col: ArrayRef = Arc::new(Int64Array::from(vec![1, 2, 3]));
        let batch = RecordBatch::try_from_iter([("v", col)])?;
        write_parquet_atomic(&path, &batch)?;
        let reader = ParquetRecordBatchReaderBuilder::try_new(File::open(&path)?)?.build()?;
        let rows: usize = reader.map(|b| b.map(|b| b.num_rows()).unwrap_or(0)).sum();
        assert_eq!(rows, 3);
        let names: Vec<_> = fs::read_dir(dir.path().join("t"))?
            .flatten()
            .map(|e| e.file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("part.parquet")]);
        Ok(())
    }
}
