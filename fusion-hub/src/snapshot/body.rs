//! Reading the decompressed body of a snapshot file (layout in [`super::format`]), bounds-checked.

use super::format::{FormatError, SnapshotMeta, StreamPos, MAX_TILE_CELLS, VERSION, VERSION_1};
use sitetwin_core::elevation::{Cell, MapSnapshot, TileSnapshot};
use sitetwin_core::grid::{GridSpec, TileKey};
use std::collections::BTreeMap;

/// A bounds-checked little-endian reader over the body.
struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], FormatError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(FormatError::Body {
                offset: self.pos,
                reason: what,
            });
        };
        let out = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(out)
    }

    fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], FormatError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N, what)?);
        Ok(a)
    }

    /// A `u16`-length-prefixed UTF-8 name.
    fn name(&mut self, what: &'static str) -> Result<String, FormatError> {
        let len = u16::from_le_bytes(self.array(what)?);
        let offset = self.pos;
        let name = std::str::from_utf8(self.take(usize::from(len), what)?).map_err(|_| {
            FormatError::Body {
                offset,
                reason: "a name is not UTF-8",
            }
        })?;
        Ok(name.to_string())
    }

    /// `n` values of `N` bytes each, converted by `f`.
    fn layer<const N: usize, T>(
        &mut self,
        n: usize,
        f: fn([u8; N]) -> T,
    ) -> Result<Vec<T>, FormatError> {
        let bytes = self.take(n * N, "tile layers cut short")?;
        Ok(bytes
            .chunks_exact(N)
            .map(|c| {
                let mut a = [0u8; N];
                a.copy_from_slice(c);
                f(a)
            })
            .collect())
    }
}

/// The snapshot and its meta from a decompressed body of format `version`; every length is checked
/// before it is used.
pub(super) fn decode_body(
    raw: &[u8],
    version: u16,
) -> Result<(MapSnapshot, SnapshotMeta), FormatError> {
    let mut r = Reader { bytes: raw, pos: 0 };
    let mut meta = SnapshotMeta {
        saved_unix_ns: i64::from_le_bytes(r.array("meta cut short")?),
        data_stamp_ns: i64::from_le_bytes(r.array("meta cut short")?),
        streams: BTreeMap::new(),
    };
    let spec = GridSpec {
        cell_size_m: f64::from_le_bytes(r.array("grid cut short")?),
        tile_cells: u32::from_le_bytes(r.array("grid cut short")?),
    };
    if !(1..=MAX_TILE_CELLS).contains(&spec.tile_cells) {
        return Err(FormatError::Body {
            offset: r.pos - 4,
            reason: "tile_cells out of 1..=1024",
        });
    }
    let n = (spec.tile_cells as usize).pow(2);
    let sources = u32::from_le_bytes(r.array("source count cut short")?);
    let mut source_names = Vec::new();
    for _ in 0..sources {
        source_names.push(r.name("source name cut short")?);
    }
    let tile_count = u32::from_le_bytes(r.array("tile count cut short")?);
    let mut tiles = Vec::new();
    for _ in 0..tile_count {
        let key = TileKey {
            ix: i32::from_le_bytes(r.array("tile key cut short")?),
            iy: i32::from_le_bytes(r.array("tile key cut short")?),
        };
        // Checked before allocating: a tile's layers are 64 bytes a cell (also before version 3).
        let cell_bytes = 64;
        if raw.len() - r.pos < n * cell_bytes {
            return Err(FormatError::Body {
                offset: r.pos,
                reason: "tile layers cut short",
            });
        }
        let mut cells = vec![Cell::EMPTY; n];
        let i64s: [fn(&mut Cell) -> &mut i64; 3] = [
            |c| &mut c.last_update_ns,
            |c| &mut c.change_first_ns,
            |c| &mut c.change_newest_ns,
        ];
        for field in i64s {
            for (c, v) in cells.iter_mut().zip(r.layer(n, i64::from_le_bytes)?) {
                *field(c) = v;
            }
        }
        let f32s: [fn(&mut Cell) -> &mut f32; 7] = [
            |c| &mut c.height_m,
            |c| &mut c.variance_m2,
            |c| &mut c.min_m,
            |c| &mut c.max_m,
            |c| &mut c.intensity,
            |c| &mut c.change_height_m,
            |c| &mut c.change_variance_m2,
        ];
        for field in f32s {
            for (c, v) in cells
                .iter_mut()
                .zip(r.layer(n, |b| f32::from_bits(u32::from_le_bytes(b)))?)
            {
                *field(c) = v;
            }
        }
        if version < VERSION {
            r.layer(n, u32::from_le_bytes)?; // change_intensity, no longer kept
        }
        for (c, v) in cells.iter_mut().zip(r.layer(n, u32::from_le_bytes)?) {
            c.count = v;
        }
        for (c, v) in cells.iter_mut().zip(r.layer(n, u16::from_le_bytes)?) {
            c.last_source = v;
        }
        for (c, v) in cells.iter_mut().zip(r.layer(n, u16::from_le_bytes)?) {
            c.change_count = v;
        }
        if version >= VERSION {
            for (c, v) in cells.iter_mut().zip(r.layer(n, u16::from_le_bytes)?) {
                c.change_agree = v;
            }
            for (c, v) in cells.iter_mut().zip(r.layer(n, u16::from_le_bytes)?) {
                c.change_other = v;
            }
        }
        tiles.push(TileSnapshot { key, cells });
    }
    if version != VERSION_1 {
        let streams = u32::from_le_bytes(r.array("stream count cut short")?);
        for _ in 0..streams {
            let offset = r.pos;
            let name = r.name("stream name cut short")?;
            let pos = StreamPos {
                stream_id: u64::from_le_bytes(r.array("stream id cut short")?),
                fused_before_seq: u64::from_le_bytes(r.array("stream seq cut short")?),
            };
            if meta.streams.insert(name, pos).is_some() {
                return Err(FormatError::Body {
                    offset,
                    reason: "a source repeated in the stream table",
                });
            }
        }
    }
    if r.pos != raw.len() {
        return Err(FormatError::Body {
            offset: r.pos,
            reason: "bytes after the stream table",
        });
    }
    Ok((
        MapSnapshot {
            spec,
            source_names,
            tiles,
        },
        meta,
    ))
}
