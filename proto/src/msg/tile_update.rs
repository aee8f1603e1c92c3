//! Compact map updates (schema 1.10; encodings 9–11 of 1.11): the cells of a tile that changed since a revision the subscriber
//! holds, quantised to what the map knows (heights to 1 mm, variances on a log scale), one layer group per
//! key. The byte layouts are in `hub.proto` (`TileEncoding` 4–11, `MapTile.cells`) and proto/README.md.

use super::hub::{LayerData, MapTile, TileLayer};
use crate::codec::varint::{get_u64, put_u64, unzigzag, zigzag};
use crate::pb;
use sitetwin_core::grid::{GridSpec, Tile, TileKey};

const ZSTD_LEVEL: i32 = 19;
/// Steps per octave of the log-scale variance encoding (`TILE_ENCODING_LOG2_VARINT_ZSTD`).
pub const LOG2_STEPS: f64 = 16.0;
/// Largest magnitude of a quantised value (2⁵³: exact in an f64).
const MAX_Q: i64 = 1 << 53;

/// What makes a [`MapTile`] an update rather than a full tile: the revision it applies on and the cells
/// it lists (its layers hold one value per listed cell, in this order).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TileDelta {
    /// The revision the update applies on; 0: the empty tile (every observed cell is listed).
    pub base_revision: u64,
    /// Row-major indexes of the listed cells, ascending.
    pub cells: Vec<u32>,
}

/// The layer groups of the hub's map updates: one key chunk each (`hub/map/<group>/<ix>_<iy>`), so a
/// subscriber receives only what it reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MapGroup {
    /// `height_m`: what a viewer draws.
    Elevation,
    /// `height_m`, `variance_m2`, `count`, `last_update_ns`: what an analysis reads.
    Surface,
    /// `min_m`, `max_m`, `intensity`, `last_source` (with `source_names`).
    Detail,
    /// `height_m` of the map resampled to coarse cells (`[map_updates] overview_cell_m`, 0.5 m), in
    /// tiles of that grid, each update listing the whole tile: for dashboards and WAN links.
    Overview,
}

impl MapGroup {
    /// Every group.
    pub const ALL: [MapGroup; 4] = [Self::Elevation, Self::Surface, Self::Detail, Self::Overview];
    /// The groups at the map's own resolution.
    pub const FINE: [MapGroup; 3] = [Self::Elevation, Self::Surface, Self::Detail];

    /// The key chunk and `MapTile.layer` of the group.
    pub fn name(self) -> &'static str {
        match self {
            Self::Elevation => "elevation",
            Self::Surface => "surface",
            Self::Detail => "detail",
            Self::Overview => "overview",
        }
    }

    /// The group named `name`.
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|g| g.name() == name)
    }

    /// The tile layers the group carries.
    pub fn layers(self) -> &'static [&'static str] {
        match self {
            Self::Elevation | Self::Overview => &["height_m"],
            Self::Surface => &["height_m", "variance_m2", "count", "last_update_ns"],
            Self::Detail => &["min_m", "max_m", "intensity", "last_source"],
        }
    }
}

impl MapTile {
    /// The update of `group` for `tile`: the values of `cells` (row-major indexes, ascending), applying on
    /// `base_revision`. Values are quantised as the wire carries them, so the message equals its decoding.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        site: &str,
        group: MapGroup,
        key: TileKey,
        spec: GridSpec,
        tile: &Tile,
        cells: &[u32],
        base_revision: u64,
        revision: u64,
    ) -> Self {
        let pick_f32 = |v: &[f32], q: fn(f32) -> f32| {
            LayerData::F32(cells.iter().map(|&c| q(v[c as usize])).collect())
        };
        let stamp_ns = cells
            .iter()
            .map(|&c| tile.last_update_ns[c as usize])
            .max()
            .unwrap_or(0);
        let layer = |name: &str| -> TileLayer {
            let data = match name {
                "height_m" => pick_f32(&tile.height_m, quantise_milli),
                "variance_m2" => pick_f32(&tile.variance_m2, quantise_log2),
                "min_m" => pick_f32(&tile.min_m, quantise_milli),
                "max_m" => pick_f32(&tile.max_m, quantise_milli),
                "intensity" => pick_f32(&tile.intensity, quantise_milli),
                "count" => LayerData::U32(cells.iter().map(|&c| tile.count[c as usize]).collect()),
                "last_source" => LayerData::U32(
                    cells
                        .iter()
                        .map(|&c| u32::from(tile.last_source[c as usize]))
                        .collect(),
                ),
                _ => LayerData::I64(
                    cells
                        .iter()
                        .map(|&c| tile.last_update_ns[c as usize])
                        .collect(),
                ),
            };
            TileLayer {
                name: name.to_string(),
                data,
            }
        };
        Self {
            site: site.to_string(),
            layer: group.name().to_string(),
            key,
            spec,
            stamp_ns,
            revision,
            layers: group.layers().iter().map(|n| layer(n)).collect(),
            source_names: match group {
                MapGroup::Detail => tile.source_names.clone(),
                _ => Vec::new(),
            },
            delta: Some(TileDelta {
                base_revision,
                cells: cells.to_vec(),
            }),
        }
    }
}

/// `v` as `TILE_ENCODING_MILLI_VARINT_ZSTD` carries it.
pub fn quantise_milli(v: f32) -> f32 {
    milli_q(v).map_or(f32::NAN, |q| (q as f64 / 1000.0) as f32)
}

/// `v` as `TILE_ENCODING_LOG2_VARINT_ZSTD` carries it.
pub fn quantise_log2(v: f32) -> f32 {
    log2_q(v).map_or(f32::NAN, |q| (q as f64 / LOG2_STEPS).exp2() as f32)
}

fn milli_q(v: f32) -> Option<i64> {
    let q = (f64::from(v) * 1000.0).round();
    (q.is_finite() && q.abs() <= MAX_Q as f64).then_some(q as i64)
}

fn log2_q(v: f32) -> Option<i64> {
    let q = (f64::from(v).log2() * LOG2_STEPS).round();
    (v > 0.0 && q.is_finite()).then_some(q as i64)
}

/// The wire form of an update's layers, each its encoding and its zstd-framed varints. A `variance_m2`
/// beside a `count` is written relative to what the count predicts (encoding 9).
pub(super) fn encode_update_layers(layers: &[TileLayer]) -> Vec<pb::TileLayer> {
    let count = layers.iter().find_map(|l| match &l.data {
        LayerData::U32(v) if l.name == "count" => Some(v.as_slice()),
        _ => None,
    });
    layers
        .iter()
        .map(|l| encode_update_layer(l, count))
        .collect()
}

fn encode_update_layer(l: &TileLayer, count: Option<&[u32]>) -> pb::TileLayer {
    let mut raw = Vec::new();
    let encoding = match &l.data {
        LayerData::F32(v) if l.name == "variance_m2" => match count {
            Some(count) if count.len() == v.len() => {
                put_per_count(&mut raw, v, count);
                pb::TileEncoding::Log2PerCountVarintZstd
            }
            _ => {
                put_tagged(&mut raw, v.iter().map(|&x| log2_q(x)));
                pb::TileEncoding::Log2VarintZstd
            }
        },
        LayerData::F32(v) => {
            put_tagged(&mut raw, v.iter().map(|&x| milli_q(x)));
            pb::TileEncoding::MilliVarintZstd
        }
        LayerData::U32(v) => {
            v.iter().for_each(|&x| put_u64(&mut raw, u64::from(x)));
            pb::TileEncoding::U32PlainVarintZstd
        }
        LayerData::I64(v) => {
            put_dictionary(&mut raw, v);
            pb::TileEncoding::I64DictIndexVarintZstd
        }
    };
    pb::TileLayer {
        name: l.name.clone(),
        encoding: encoding as i32,
        data: compress(&raw),
    }
}

/// Encodings 4 and 5: 0 for NaN, else `zigzag(q − q_prev) + 1`.
fn put_tagged(raw: &mut Vec<u8>, values: impl Iterator<Item = Option<i64>>) {
    let mut prev = 0i64;
    for q in values {
        match q {
            None => put_u64(raw, 0),
            Some(q) => {
                put_u64(raw, zigzag(q.wrapping_sub(prev)) + 1);
                prev = q;
            }
        }
    }
}

/// What the count of a cell predicts for its log-scale variance, negated: a fused variance falls as
/// `1/n`, so `q + count_steps(n)` stays near the variance of one point.
fn count_steps(n: u32) -> i64 {
    (f64::from(n.max(1)).log2() * LOG2_STEPS).round() as i64
}

/// `TILE_ENCODING_LOG2_PER_COUNT_VARINT_ZSTD`: `zigzag(m)`, then per cell 0 for NaN or
/// `zigzag(r − m) + 1` with `r = q + count_steps(n)` and `m` the median `r`.
fn put_per_count(raw: &mut Vec<u8>, variance_m2: &[f32], count: &[u32]) {
    let r: Vec<Option<i64>> = variance_m2
        .iter()
        .zip(count)
        .map(|(&v, &n)| log2_q(v).map(|q| q.saturating_add(count_steps(n))))
        .collect();
    let mut known: Vec<i64> = r.iter().flatten().copied().collect();
    let median = if known.is_empty() {
        0
    } else {
        let mid = known.len() / 2;
        *known.select_nth_unstable(mid).1
    };
    put_u64(raw, zigzag(median));
    for r in r {
        put_u64(raw, r.map_or(0, |r| zigzag(r.wrapping_sub(median)) + 1));
    }
}

/// `TILE_ENCODING_I64_DICT_INDEX_VARINT_ZSTD`: the distinct values ascending (their count, then zigzag
/// deltas), then each value's index in them. Times: the cells of an update were last reached by a few
/// frames, so an index costs a few bits where a time costs bytes.
fn put_dictionary(raw: &mut Vec<u8>, values: &[i64]) {
    let mut distinct = values.to_vec();
    distinct.sort_unstable();
    distinct.dedup();
    put_u64(raw, distinct.len() as u64);
    put_deltas(raw, distinct.iter().copied());
    for v in values {
        put_u64(raw, distinct.binary_search(v).unwrap_or(0) as u64);
    }
}

fn put_deltas(raw: &mut Vec<u8>, values: impl Iterator<Item = i64>) {
    let mut prev = 0i64;
    for v in values {
        put_u64(raw, zigzag(v.wrapping_sub(prev)));
        prev = v;
    }
}

fn compress(raw: &[u8]) -> Vec<u8> {
    // zstd on an in-memory buffer only fails on allocation failure.
    zstd::bulk::compress(raw, ZSTD_LEVEL).unwrap_or_default()
}

fn decompress(data: &[u8], max_values: usize, what: &str) -> Result<Vec<u8>, String> {
    // A varint is at most 10 bytes.
    zstd::bulk::decompress(data, max_values.saturating_mul(10).max(16))
        .map_err(|e| format!("{what}: zstd: {e}"))
}

/// `MapTile.cells` of an update.
pub(super) fn encode_cells(cells: &[u32]) -> Vec<u8> {
    let mut raw = Vec::with_capacity(cells.len());
    let mut next = 0u64;
    for &c in cells {
        put_u64(&mut raw, u64::from(c) - next);
        next = u64::from(c) + 1;
    }
    compress(&raw)
}

/// Decodes `MapTile.cells`: ascending indexes below `cells_in_tile`.
pub(super) fn decode_cells(data: &[u8], cells_in_tile: usize) -> Result<Vec<u32>, String> {
    let raw = decompress(data, cells_in_tile, "cells")?;
    let mut cells = Vec::new();
    let (mut pos, mut next) = (0usize, 0u64);
    while pos < raw.len() {
        let gap = get_u64(&raw, &mut pos).ok_or("cells: a truncated or overlong varint")?;
        let c = next.saturating_add(gap);
        if c >= cells_in_tile as u64 {
            return Err(format!(
                "cells: index {c} outside a tile of {cells_in_tile}"
            ));
        }
        cells.push(c as u32);
        next = c + 1;
    }
    Ok(cells)
}

/// Decodes an update's layers of `n` values each (one per listed cell). A variance written relative to
/// its cells' counts (encoding 9) is decoded after the `count` layer it needs.
pub(super) fn decode_update_layers(
    layers: &[(&pb::TileLayer, pb::TileEncoding)],
    n: usize,
) -> Result<Vec<LayerData>, String> {
    let per_count = |e: &pb::TileEncoding| *e == pb::TileEncoding::Log2PerCountVarintZstd;
    let mut out: Vec<Option<LayerData>> = layers
        .iter()
        .map(|(l, e)| (!per_count(e)).then(|| decode_update_layer(l, *e, n, None)))
        .map(Option::transpose)
        .collect::<Result<_, _>>()?;
    let count = layers.iter().zip(&out).find_map(|((l, _), d)| match d {
        Some(LayerData::U32(v)) if l.name == "count" => Some(v.clone()),
        _ => None,
    });
    for (slot, (l, e)) in out.iter_mut().zip(layers) {
        if slot.is_none() {
            let count = count.as_deref().ok_or(format!(
                "layer {}: encoding {e:?} needs a count layer in the same tile",
                l.name
            ))?;
            *slot = Some(decode_update_layer(l, *e, n, Some(count))?);
        }
    }
    Ok(out.into_iter().flatten().collect())
}

/// Decodes one layer of `n` values; `count`: the cells' counts, for encoding 9.
fn decode_update_layer(
    l: &pb::TileLayer,
    encoding: pb::TileEncoding,
    n: usize,
    count: Option<&[u32]>,
) -> Result<LayerData, String> {
    let what = format!("layer {}", l.name);
    // A dictionary holds up to n distinct values besides the n indexes; encoding 9 a median first.
    let max_values = match encoding {
        pb::TileEncoding::I64DictVarintZstd | pb::TileEncoding::I64DictIndexVarintZstd => 2 * n + 1,
        pb::TileEncoding::Log2PerCountVarintZstd => n + 1,
        _ => n,
    };
    let raw = decompress(&l.data, max_values, &what)?;
    let mut pos = 0usize;
    let data = match encoding {
        pb::TileEncoding::MilliVarintZstd | pb::TileEncoding::Log2VarintZstd => {
            let milli = encoding == pb::TileEncoding::MilliVarintZstd;
            let (mut prev, mut out) = (0i64, Vec::with_capacity(n));
            for _ in 0..n {
                let u = get(&raw, &mut pos, &what)?;
                out.push(if u == 0 {
                    f32::NAN
                } else {
                    let q = prev.wrapping_add(unzigzag(u - 1));
                    prev = q;
                    if milli {
                        (q as f64 / 1000.0) as f32
                    } else {
                        (q as f64 / LOG2_STEPS).exp2() as f32
                    }
                });
            }
            LayerData::F32(out)
        }
        pb::TileEncoding::Log2PerCountVarintZstd => {
            let count = count.unwrap_or_default();
            if count.len() != n {
                return Err(format!("{what}: {} counts for {n} cells", count.len()));
            }
            let median = unzigzag(get(&raw, &mut pos, &what)?);
            let mut out = Vec::with_capacity(n);
            for &c in count {
                let u = get(&raw, &mut pos, &what)?;
                out.push(if u == 0 {
                    f32::NAN
                } else {
                    let r = median.wrapping_add(unzigzag(u - 1));
                    (r.wrapping_sub(count_steps(c)) as f64 / LOG2_STEPS).exp2() as f32
                });
            }
            LayerData::F32(out)
        }
        pb::TileEncoding::U32VarintZstd => LayerData::U32(
            get_deltas(&raw, &mut pos, n, &what)?
                .into_iter()
                .map(|v| u32::try_from(v).map_err(|_| format!("{what}: {v} is not a u32")))
                .collect::<Result<_, _>>()?,
        ),
        pb::TileEncoding::U32PlainVarintZstd => LayerData::U32(
            (0..n)
                .map(|_| {
                    let v = get(&raw, &mut pos, &what)?;
                    u32::try_from(v).map_err(|_| format!("{what}: {v} is not a u32"))
                })
                .collect::<Result<_, _>>()?,
        ),
        pb::TileEncoding::I64VarintZstd => LayerData::I64(get_deltas(&raw, &mut pos, n, &what)?),
        pb::TileEncoding::I64DictVarintZstd | pb::TileEncoding::I64DictIndexVarintZstd => {
            let k = get(&raw, &mut pos, &what)?;
            if k > n as u64 {
                return Err(format!("{what}: {k} distinct values for {n} cells"));
            }
            let distinct = get_deltas(&raw, &mut pos, k as usize, &what)?;
            let index = if encoding == pb::TileEncoding::I64DictVarintZstd {
                get_deltas(&raw, &mut pos, n, &what)?
            } else {
                (0..n)
                    .map(|_| get(&raw, &mut pos, &what).map(|i| i as i64))
                    .collect::<Result<_, _>>()?
            };
            let value = |i: i64| {
                usize::try_from(i)
                    .ok()
                    .and_then(|i| distinct.get(i))
                    .copied()
            };
            LayerData::I64(
                index
                    .into_iter()
                    .map(|i| value(i).ok_or(format!("{what}: index {i} of {k} values")))
                    .collect::<Result<_, _>>()?,
            )
        }
        other => return Err(format!("{what}: {other:?} is not an update encoding")),
    };
    if pos != raw.len() {
        return Err(format!(
            "{what}: {} bytes after {n} values",
            raw.len() - pos
        ));
    }
    Ok(data)
}

/// One varint of `raw` at `*pos`.
fn get(raw: &[u8], pos: &mut usize, what: &str) -> Result<u64, String> {
    get_u64(raw, pos).ok_or(format!("{what}: truncated varints"))
}

/// `count` values written by [`put_deltas`].
fn get_deltas(raw: &[u8], pos: &mut usize, count: usize, what: &str) -> Result<Vec<i64>, String> {
    let (mut prev, mut out) = (0i64, Vec::with_capacity(count));
    for _ in 0..count {
        prev = prev.wrapping_add(unzigzag(get(raw, pos, what)?));
        out.push(prev);
    }
    Ok(out)
}

#[cfg(test)]
#[path = "tile_update_tests.rs"]
mod tests;
