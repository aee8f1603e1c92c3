//! The error type of every reader in this crate.

use std::path::PathBuf;

/// What went wrong while reading a point-cloud file, and where.
///
/// Line numbers are 1-based and count from the start of the file. Byte counts refer to the data
/// section (after the text header) unless stated otherwise.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// The file could not be opened or read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file that failed.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The path's extension is not one of `.pcd`, `.ply`, `.las`, `.laz` (any case).
    #[error("unknown point-cloud file extension of {} (expected .pcd, .ply, .las or .laz)", path.display())]
    UnknownExtension {
        /// The path whose extension was not recognised.
        path: PathBuf,
    },
    /// The text header is malformed.
    #[error("bad header at line {line}: {reason}")]
    BadHeader {
        /// 1-based line of the header where the problem was found.
        line: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A field the reader needs (`x`, `y` or `z`) is not declared in the header.
    #[error("required field `{field}` is missing from the header")]
    MissingField {
        /// The missing field's name.
        field: String,
    },
    /// A needed field is stored in a type this reader cannot decode (e.g. PCD `F2`, a PLY list).
    #[error("field `{field}` has unsupported type `{ty}`")]
    UnsupportedType {
        /// The field's name.
        field: String,
        /// The type as written in the header.
        ty: String,
    },
    /// The binary data section is shorter than the header promises.
    #[error(
        "data section truncated: header promises {expected_bytes} bytes, file holds {got_bytes}"
    )]
    Truncated {
        /// Bytes the header's point count and layout require.
        expected_bytes: u64,
        /// Bytes actually present.
        got_bytes: u64,
    },
    /// An ASCII data row holds a value that cannot be parsed, or too few values.
    #[error("bad value at line {line}, field `{field}`: {reason}")]
    BadValue {
        /// 1-based line of the file.
        line: usize,
        /// The field being read.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// An ASCII data section holds fewer rows than the header's point count.
    #[error("header declares {expected} points but the data holds {got}")]
    CountMismatch {
        /// Points declared by the header.
        expected: usize,
        /// Points found.
        got: usize,
    },
    /// Compressed data (PCD `binary_compressed` LZF, or LAZ) could not be decompressed.
    #[error("decompression failed: {reason}")]
    Decompress {
        /// What the decompressor found wrong, with the byte offset where known.
        reason: String,
    },
    /// The `las` crate rejected a LAS/LAZ file.
    #[error("LAS/LAZ: {0}")]
    Las(#[source] Box<::las::Error>),
    /// Uncompressed LAS point records end before the header's point count.
    #[error(
        "LAS point data truncated: the header declares {declared} points ({expected_bytes} bytes \
         from byte {data_offset}), the file holds {got_bytes} bytes there ({complete} whole points)"
    )]
    PointsTruncated {
        /// Points the header declares.
        declared: u64,
        /// Whole point records present.
        complete: u64,
        /// Bytes the declared points need.
        expected_bytes: u64,
        /// Bytes present from the start of the point data to the end of the file.
        got_bytes: u64,
        /// Byte offset of the point data in the file.
        data_offset: u64,
    },
    /// A LAZ chunk could not be decoded and the points could not be recovered around it (no
    /// usable chunk table, or every chunk failed).
    #[error("LAZ chunk {chunk} at byte {offset}: {reason}")]
    LazChunk {
        /// 0-based index of the chunk.
        chunk: usize,
        /// Byte offset of the chunk's start in the file.
        offset: u64,
        /// What was expected and what went wrong.
        reason: String,
    },
    /// LAZ data without known chunk boundaries (no usable chunk table, chunks of variable size
    /// or a single stream) failed to decode.
    #[error("LAZ data at byte {offset}, point {point}: {reason}")]
    LazPoint {
        /// 0-based index of the point being decoded.
        point: u64,
        /// Byte offset in the file where the decoder was.
        offset: u64,
        /// What went wrong.
        reason: String,
    },
    /// The LAZ chunk table is missing or unusable and the data cannot be decoded without it
    /// (point-wise chunks of variable size).
    #[error("LAZ chunk table at byte {offset}: {reason}")]
    LazChunkTable {
        /// Where the table is (or should be); the start of the point data when unknown.
        offset: u64,
        /// What is wrong with it.
        reason: String,
    },
    /// An error of [`crate::read_cloud`], with the file it came from. The inner error's text is
    /// part of this one's (it is not repeated as a [`std::error::Error::source`]).
    #[error("{}: {error}", path.display())]
    InFile {
        /// The file being read.
        path: PathBuf,
        /// What went wrong in it.
        error: Box<FormatError>,
    },
}

impl FormatError {
    /// The error without its [`FormatError::InFile`] wrapper, for matching on what went wrong.
    pub fn inner(&self) -> &FormatError {
        match self {
            FormatError::InFile { error, .. } => error.inner(),
            other => other,
        }
    }
}

impl From<::las::Error> for FormatError {
    fn from(e: ::las::Error) -> Self {
        FormatError::Las(Box::new(e))
    }
}
