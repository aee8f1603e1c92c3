//! The snapshot file format, version 3 (byte by byte in `docs/snapshots.md`); all integers little endian.
//! Version 1 files (no stream table) and version 2 files (no `change_agree` layer) are still read.
//!
//! ```text
//! header, 32 bytes
//!   0  magic        4  "STMS"
//!   4  version      u16  1
//!   6  compression  u16  1 = zstd
//!   8  raw_len      u64  bytes of the body once decompressed
//!  16  payload_len  u64  bytes of the compressed body after the header (file = 32 + payload_len bytes)
//!  24  payload_crc  u32  CRC-32 (IEEE) of the compressed body
//!  28  header_crc   u32  CRC-32 of bytes 0..28
//! body (zstd-compressed)
//!   saved_unix_ns i64, data_stamp_ns i64, cell_size_m f64, tile_cells u32,
//!   source_count u32, then per source: name_len u16, name (UTF-8),
//!   tile_count u32, then per tile ascending by key: ix i32, iy i32 and the 15 cell fields as layers of
//!   tile_cells² values each, cells row-major — last_update_ns, change_first_ns, change_newest_ns (i64);
//!   height_m, variance_m2, min_m, max_m, intensity, change_height_m, change_variance_m2 (f32 bits);
//!   count (u32); last_source, change_count, change_agree, change_other (u16).
//!   Versions 1 and 2 instead: a change_intensity f32 layer after change_variance_m2 (read and dropped)
//!   and no change_agree or change_other layers (restored as 0);
//!   version 2 and 3: stream_count u32, then per source ascending by name: name_len u16, name (UTF-8),
//!   stream_id u64, fused_before_seq u64 (every frame of that stream below this seq is in the map).
//! ```

use sitetwin_core::elevation::{Cell, MapSnapshot};
use std::collections::BTreeMap;

/// The file's first four bytes.
pub const MAGIC: [u8; 4] = *b"STMS";
/// The version this build writes; it also reads [`VERSION_1`] and [`VERSION_2`].
pub const VERSION: u16 = 3;
/// The second version: a `change_intensity` layer, no `change_agree` and `change_other` layers (restored
/// as 0: a pending candidate has no votes against it).
pub const VERSION_2: u16 = 2;
/// The first version: no stream table, so a hub restored from it knows no source's seq.
pub const VERSION_1: u16 = 1;
/// Header size, bytes.
pub const HEADER_BYTES: usize = 32;
const ZSTD: u16 = 1;
const ZSTD_LEVEL: i32 = 3;
/// Largest decompressed body accepted, bytes (a 16 GiB map is 256 Mi cells, far beyond a site).
const MAX_RAW_BYTES: u64 = 16 << 30;
/// Largest tile edge accepted (the hub's grid validation allows the same).
pub(super) const MAX_TILE_CELLS: u32 = 1024;

/// When a snapshot was taken (wall time, newest capture time) and which frames of each source it holds.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SnapshotMeta {
    /// Wall time of the save, ns since the Unix epoch.
    pub saved_unix_ns: i64,
    /// Newest capture time fused into the map, ns since the Unix epoch.
    pub data_stamp_ns: i64,
    /// Per source, what the map holds of its frames (the stream table; empty from version 1).
    pub streams: BTreeMap<String, StreamPos>,
}

/// How far the map holds one source's frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StreamPos {
    /// The edge queue's stream (`CloudFrame.stream_id`) the seq belongs to.
    pub stream_id: u64,
    /// Every frame of that stream below this seq is in the map.
    pub fused_before_seq: u64,
}

/// Why bytes are not a readable snapshot.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FormatError {
    /// Shorter than the header or than the header says.
    #[error("truncated: {found_bytes} bytes, {expected_bytes} expected")]
    Truncated {
        /// Bytes needed.
        expected_bytes: u64,
        /// Bytes present.
        found_bytes: u64,
    },
    /// Not a snapshot file.
    #[error("bad magic {0:?}")]
    BadMagic([u8; 4]),
    /// Written by another version of the format.
    #[error("format version {found}, this build reads {VERSION_1} to {VERSION}")]
    UnsupportedVersion {
        /// Version in the file.
        found: u16,
    },
    /// An unknown compression id.
    #[error("unknown compression {0}")]
    UnknownCompression(u16),
    /// A CRC does not match.
    #[error("{part} CRC mismatch: stored {stored:#010x}, computed {computed:#010x}")]
    Crc {
        /// "header" or "payload".
        part: &'static str,
        /// CRC in the file.
        stored: u32,
        /// CRC of the bytes.
        computed: u32,
    },
    /// Bytes after the payload.
    #[error("{0} bytes after the payload")]
    TrailingBytes(u64),
    /// The payload does not decompress to `raw_len` bytes.
    #[error("zstd: {0}")]
    Compression(String),
    /// The decompressed body is malformed.
    #[error("body at byte {offset}: {reason}")]
    Body {
        /// Offset in the decompressed body.
        offset: usize,
        /// What is wrong.
        reason: &'static str,
    },
}

/// Encodes a snapshot as a complete file.
pub fn encode(snapshot: &MapSnapshot, meta: &SnapshotMeta) -> Result<Vec<u8>, FormatError> {
    wrap(&encode_body(snapshot, meta), VERSION)
}

/// A complete file of format `version` around the uncompressed body `raw`.
pub(super) fn wrap(raw: &[u8], version: u16) -> Result<Vec<u8>, FormatError> {
    let payload = zstd::bulk::compress(raw, ZSTD_LEVEL)
        .map_err(|e| FormatError::Compression(e.to_string()))?;
    let mut out = Vec::with_capacity(HEADER_BYTES + payload.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&ZSTD.to_le_bytes());
    out.extend_from_slice(&(raw.len() as u64).to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    let header_crc = crc32fast::hash(&out);
    out.extend_from_slice(&header_crc.to_le_bytes());
    out.extend_from_slice(&payload);
    Ok(out)
}

/// The uncompressed body (exposed so tests can compare maps byte for byte).
pub fn encode_body(snapshot: &MapSnapshot, meta: &SnapshotMeta) -> Vec<u8> {
    encode_body_as(snapshot, meta, VERSION)
}

/// The body in the tile layout of `version` (tests write version 1 and 2 files with it; a version 1 body
/// is this minus the stream table).
pub(super) fn encode_body_as(snapshot: &MapSnapshot, meta: &SnapshotMeta, version: u16) -> Vec<u8> {
    let n = (snapshot.spec.tile_cells as usize).pow(2);
    let mut b = Vec::with_capacity(64 + snapshot.tiles.len() * (8 + n * 64));
    b.extend_from_slice(&meta.saved_unix_ns.to_le_bytes());
    b.extend_from_slice(&meta.data_stamp_ns.to_le_bytes());
    b.extend_from_slice(&snapshot.spec.cell_size_m.to_le_bytes());
    b.extend_from_slice(&snapshot.spec.tile_cells.to_le_bytes());
    b.extend_from_slice(&(snapshot.source_names.len() as u32).to_le_bytes());
    for name in &snapshot.source_names {
        put_name(&mut b, name);
    }
    b.extend_from_slice(&(snapshot.tiles.len() as u32).to_le_bytes());
    for tile in &snapshot.tiles {
        b.extend_from_slice(&tile.key.ix.to_le_bytes());
        b.extend_from_slice(&tile.key.iy.to_le_bytes());
        let c = &tile.cells;
        c.iter()
            .for_each(|c| b.extend_from_slice(&c.last_update_ns.to_le_bytes()));
        c.iter()
            .for_each(|c| b.extend_from_slice(&c.change_first_ns.to_le_bytes()));
        c.iter()
            .for_each(|c| b.extend_from_slice(&c.change_newest_ns.to_le_bytes()));
        for f in F32_LAYERS {
            c.iter()
                .for_each(|c| b.extend_from_slice(&f(c).to_bits().to_le_bytes()));
        }
        if version < VERSION {
            c.iter()
                .for_each(|_| b.extend_from_slice(&f32::NAN.to_bits().to_le_bytes()));
        }
        c.iter()
            .for_each(|c| b.extend_from_slice(&c.count.to_le_bytes()));
        c.iter()
            .for_each(|c| b.extend_from_slice(&c.last_source.to_le_bytes()));
        c.iter()
            .for_each(|c| b.extend_from_slice(&c.change_count.to_le_bytes()));
        if version >= VERSION {
            c.iter()
                .for_each(|c| b.extend_from_slice(&c.change_agree.to_le_bytes()));
            c.iter()
                .for_each(|c| b.extend_from_slice(&c.change_other.to_le_bytes()));
        }
    }
    b.extend_from_slice(&(meta.streams.len() as u32).to_le_bytes());
    for (name, pos) in &meta.streams {
        put_name(&mut b, name);
        b.extend_from_slice(&pos.stream_id.to_le_bytes());
        b.extend_from_slice(&pos.fused_before_seq.to_le_bytes());
    }
    b
}

/// A length-prefixed name. Source names are key segments (checked by proto's keys), far below 64 KiB.
fn put_name(b: &mut Vec<u8>, name: &str) {
    let name = &name.as_bytes()[..name.len().min(usize::from(u16::MAX))];
    b.extend_from_slice(&(name.len() as u16).to_le_bytes());
    b.extend_from_slice(name);
}

/// The `f32` layers in file order (versions 1 and 2 add `change_intensity` after these).
pub(super) const F32_LAYERS: [fn(&Cell) -> f32; 7] = [
    |c| c.height_m,
    |c| c.variance_m2,
    |c| c.min_m,
    |c| c.max_m,
    |c| c.intensity,
    |c| c.change_height_m,
    |c| c.change_variance_m2,
];

/// Decodes a complete file, checking length, magic, version and both CRCs before decompressing.
pub fn decode(bytes: &[u8]) -> Result<(MapSnapshot, SnapshotMeta), FormatError> {
    let found_bytes = bytes.len() as u64;
    let Some(header) = bytes.get(..HEADER_BYTES) else {
        return Err(FormatError::Truncated {
            expected_bytes: HEADER_BYTES as u64,
            found_bytes,
        });
    };
    let u16_at = |o: usize| u16::from_le_bytes([header[o], header[o + 1]]);
    let u32_at =
        |o: usize| u32::from_le_bytes([header[o], header[o + 1], header[o + 2], header[o + 3]]);
    let u64_at = |o: usize| u64::from(u32_at(o)) | (u64::from(u32_at(o + 4)) << 32);
    let magic = [header[0], header[1], header[2], header[3]];
    if magic != MAGIC {
        return Err(FormatError::BadMagic(magic));
    }
    let (stored, computed) = (u32_at(28), crc32fast::hash(&header[..28]));
    if stored != computed {
        return Err(FormatError::Crc {
            part: "header",
            stored,
            computed,
        });
    }
    let version = u16_at(4);
    if ![VERSION_1, VERSION_2, VERSION].contains(&version) {
        return Err(FormatError::UnsupportedVersion { found: version });
    }
    if u16_at(6) != ZSTD {
        return Err(FormatError::UnknownCompression(u16_at(6)));
    }
    let (raw_len, payload_len) = (u64_at(8), u64_at(16));
    let expected_bytes = (HEADER_BYTES as u64).saturating_add(payload_len);
    if found_bytes < expected_bytes {
        return Err(FormatError::Truncated {
            expected_bytes,
            found_bytes,
        });
    }
    if found_bytes > expected_bytes {
        return Err(FormatError::TrailingBytes(found_bytes - expected_bytes));
    }
    let payload = &bytes[HEADER_BYTES..];
    let (stored, computed) = (u32_at(24), crc32fast::hash(payload));
    if stored != computed {
        return Err(FormatError::Crc {
            part: "payload",
            stored,
            computed,
        });
    }
    if raw_len > MAX_RAW_BYTES {
        return Err(FormatError::Compression(format!(
            "raw length {raw_len} too large"
        )));
    }
    let raw = zstd::bulk::decompress(payload, raw_len as usize)
        .map_err(|e| FormatError::Compression(e.to_string()))?;
    if raw.len() as u64 != raw_len {
        return Err(FormatError::Compression(format!(
            "{} bytes, header says {raw_len}",
            raw.len()
        )));
    }
    super::body::decode_body(&raw, version)
}
