//! Compact map updates: the wire round trip, the quantisation, hostile input, and a replica rebuilt from
//! a series of updates equal to the hub's tile within the quantisation.
#![allow(clippy::unwrap_used)]

use super::*;
use crate::msg::{Applied, LayerData, MapReplica, MapTile};
use crate::{pb, WireMessage};
use prost::Message;
use sitetwin_core::grid::{GridSpec, Tile, TileKey};

const SPEC: GridSpec = GridSpec {
    cell_size_m: 0.05,
    tile_cells: 8,
};
const KEY: TileKey = TileKey { ix: -3, iy: 7 };

/// A tile with cells `observed` set from a simple rule of the cell index and `round`.
fn tile_with(observed: &[usize], round: u32) -> Tile {
    let mut tile = Tile::empty(64);
    for &c in observed {
        let x = c as f32 + round as f32 * 0.37;
        tile.height_m[c] = 100.0 + 0.0123 * x;
        tile.variance_m2[c] = 4e-4 / (1.0 + x);
        tile.min_m[c] = 99.5 + 0.001 * x;
        tile.max_m[c] = 100.5 + 0.002 * x;
        tile.count[c] = 1 + c as u32 + round;
        tile.last_update_ns[c] = 1_700_000_000_000_000_000 + i64::from(round) * 100_000_000;
        tile.intensity[c] = 12.5 + x;
        tile.last_source[c] = (c % 2) as u16;
    }
    tile.source_names = vec!["cab".into(), "mast".into()];
    tile
}

fn f32s<'a>(t: &'a MapTile, name: &str) -> &'a [f32] {
    match t.layer(name) {
        Some(LayerData::F32(v)) => v,
        other => panic!("{name}: {other:?}"),
    }
}

#[test]
fn an_update_survives_the_wire_exactly_and_quantises_to_a_millimetre_and_a_log_step() {
    let tile = tile_with(&[0, 5, 6, 7, 40, 63], 2);
    let cells = [5u32, 6, 40, 63];
    let msg = MapTile::update("s", MapGroup::Surface, KEY, SPEC, &tile, &cells, 4, 5);
    let back = MapTile::decode(&msg.encode()).unwrap();
    // The message holds quantised values, so its decoding is the same message.
    assert_eq!(back.encode(), msg.encode());
    assert_eq!(back.delta.as_ref().unwrap().cells, cells);
    assert_eq!(back.delta.as_ref().unwrap().base_revision, 4);
    for (i, &c) in cells.iter().enumerate() {
        let h = f32s(&back, "height_m")[i];
        assert!(
            (h - tile.height_m[c as usize]).abs() <= 0.0005 + 1e-5,
            "{h}"
        );
        let v = f32s(&back, "variance_m2")[i];
        let ratio = f64::from(v) / f64::from(tile.variance_m2[c as usize]);
        let step = (0.5 / LOG2_STEPS).exp2();
        assert!(
            ratio <= step * 1.000_001 && ratio >= 1.0 / step / 1.000_001,
            "{ratio}"
        );
    }
    assert_eq!(
        back.layer("count"),
        Some(&LayerData::U32(vec![8, 9, 43, 66]))
    );
    assert_eq!(back.layers.len(), MapGroup::Surface.layers().len());
}

#[test]
fn unobserved_cells_stay_nan_and_a_full_tile_is_not_an_update() {
    let tile = tile_with(&[1], 0);
    let msg = MapTile::update("s", MapGroup::Detail, KEY, SPEC, &tile, &[0, 1], 0, 1);
    let back = MapTile::decode(&msg.encode()).unwrap();
    assert!(f32s(&back, "min_m")[0].is_nan());
    assert!(f32s(&back, "min_m")[1].is_finite());
    assert_eq!(back.source_names, tile.source_names);
    let full = MapTile::from_tile("s", "elevation", KEY, SPEC, &tile, 1);
    assert!(MapTile::decode(&full.encode()).unwrap().delta.is_none());
}

#[test]
fn hostile_updates_are_errors_not_panics() {
    let tile = tile_with(&[1, 2, 3], 0);
    let msg = MapTile::update("s", MapGroup::Surface, KEY, SPEC, &tile, &[1, 2, 3], 1, 2);
    let good = pb::MapTile::from(&msg);
    let cases: Vec<(&str, pb::MapTile)> = vec![
        (
            "index past the tile",
            pb::MapTile {
                cells: zstd::bulk::compress(&[70], 1).unwrap(),
                ..good.clone()
            },
        ),
        (
            "cells not zstd",
            pb::MapTile {
                cells: vec![1, 2, 3],
                ..good.clone()
            },
        ),
        ("a layer of fewer values", {
            let mut m = good.clone();
            m.cells = zstd::bulk::compress(&[1, 0, 0, 0], 1).unwrap();
            m
        }),
        ("a full encoding in an update", {
            let mut m = good.clone();
            m.layers[0].encoding = pb::TileEncoding::F32LeZstd as i32;
            m
        }),
        ("a dictionary index past its values", {
            let mut m = good.clone();
            let last = m
                .layers
                .iter_mut()
                .find(|l| l.name == "last_update_ns")
                .unwrap();
            // One distinct value (5), then indexes 5, 5, 5 for the three cells.
            last.data = zstd::bulk::compress(&[1, 10, 10, 0, 0], 1).unwrap();
            m
        }),
        ("a dictionary larger than the cells", {
            let mut m = good.clone();
            let last = m
                .layers
                .iter_mut()
                .find(|l| l.name == "last_update_ns")
                .unwrap();
            last.data = zstd::bulk::compress(&[9, 0, 0, 0], 1).unwrap();
            m
        }),
        ("a per-count variance without its count layer", {
            let mut m = good.clone();
            m.layers.retain(|l| l.name != "count");
            m
        }),
        ("an update encoding in a full tile", {
            let mut m = good.clone();
            m.base_revision = None;
            m
        }),
    ];
    for (what, m) in cases {
        assert!(MapTile::decode(&m.encode_to_vec()).is_err(), "{what}");
    }
}

#[test]
fn a_replica_rebuilt_from_updates_equals_the_tile_within_the_quantisation() {
    // Round 1 observes some cells; rounds 2–4 change others; one subscriber follows every update, one
    // joins at revision 3 with a full tile (a query reply) and follows from there.
    let rounds: [&[usize]; 4] = [&[0, 1, 2, 10], &[2, 3], &[10, 11, 12, 63], &[0, 63]];
    let mut observed: Vec<usize> = Vec::new();
    let mut follower = MapReplica::default();
    let mut late = MapReplica::default();
    let mut prev_tile = Tile::empty(64);
    for (r, changed) in rounds.iter().enumerate() {
        observed.extend(changed.iter().copied());
        observed.sort_unstable();
        observed.dedup();
        // Cells not changed this round keep last round's values.
        let mut tile = tile_with(changed, r as u32);
        for c in observed.iter().filter(|c| !changed.contains(c)) {
            tile.height_m[*c] = prev_tile.height_m[*c];
            tile.variance_m2[*c] = prev_tile.variance_m2[*c];
            tile.count[*c] = prev_tile.count[*c];
            tile.last_update_ns[*c] = prev_tile.last_update_ns[*c];
        }
        let revision = r as u64 + 1;
        let (base, cells): (u64, Vec<u32>) = match r {
            0 => (0, observed.iter().map(|&c| c as u32).collect()),
            _ => (revision - 1, changed.iter().map(|&c| c as u32).collect()),
        };
        let update = MapTile::update(
            "s",
            MapGroup::Surface,
            KEY,
            SPEC,
            &tile,
            &cells,
            base,
            revision,
        );
        let wire = MapTile::decode(&update.encode()).unwrap();
        assert_eq!(follower.apply(&wire), Applied::Taken, "round {r}");
        if revision == 2 {
            assert_eq!(late.apply(&wire), Applied::NeedsBase { held: 0, base: 1 });
            // A query reply answered now: a full tile at revision 2.
            let mut full = MapTile::from_tile("s", "surface", KEY, SPEC, &tile, revision);
            full.layers
                .retain(|l| MapGroup::Surface.layers().contains(&l.name.as_str()));
            assert_eq!(late.apply(&full), Applied::Taken);
            assert_eq!(late.apply(&wire), Applied::Stale);
        } else if revision > 2 {
            assert_eq!(late.apply(&wire), Applied::Taken);
        }
        prev_tile = tile;
    }
    for replica in [&follower, &late] {
        let held = replica.get(KEY).unwrap();
        assert_eq!(held.revision, 4);
        for c in 0..64 {
            let (h, want) = (f32s(held, "height_m")[c], prev_tile.height_m[c]);
            assert!(
                (h.is_nan() && want.is_nan()) || (h - want).abs() <= 0.0005 + 1e-5,
                "cell {c}: {h} vs {want}"
            );
        }
        let Some(LayerData::U32(count)) = held.layer("count") else {
            panic!("count");
        };
        assert_eq!(*count, prev_tile.count);
    }
}

#[test]
fn updates_of_a_1_10_hub_still_decode() {
    // Schema 1.10 wrote variances as encoding 5, counts as 6 (deltas) and times as 8 (index deltas):
    // cells 1, 2, 3 with variances 2^(-160/16), 2^(-144/16), NaN, counts 7, 5, 9 and times 300, 100, 300.
    let frame = |varints: &[u8]| zstd::bulk::compress(varints, 1).unwrap();
    let layer = |name: &str, encoding: pb::TileEncoding, data: Vec<u8>| pb::TileLayer {
        name: name.into(),
        encoding: encoding as i32,
        data,
    };
    let old = pb::MapTile {
        schema_major: 1,
        schema_minor: 10,
        site: "s".into(),
        layer: "surface".into(),
        ix: KEY.ix,
        iy: KEY.iy,
        cell_size_m: SPEC.cell_size_m,
        tile_cells: SPEC.tile_cells,
        stamp_ns: 300,
        revision: 2,
        layers: vec![
            // zigzag(-160) + 1 = 320: varint c0 02; zigzag(16) + 1 = 33.
            layer(
                "variance_m2",
                pb::TileEncoding::Log2VarintZstd,
                frame(&[0xc0, 0x02, 33, 0]),
            ),
            // 7, then zigzag(-2) = 3, then zigzag(4) = 8.
            layer("count", pb::TileEncoding::U32VarintZstd, frame(&[14, 3, 8])),
            // Two values 100, 300 (zigzag deltas 200, 400: c8 01, 90 03), indexes 1, 0, 1 as deltas.
            layer(
                "last_update_ns",
                pb::TileEncoding::I64DictVarintZstd,
                frame(&[2, 0xc8, 0x01, 0x90, 0x03, 2, 1, 2]),
            ),
        ],
        source_names: Vec::new(),
        base_revision: Some(1),
        cells: frame(&[1, 0, 0]),
    };
    let back = MapTile::decode(&old.encode_to_vec()).unwrap();
    let v = f32s(&back, "variance_m2");
    assert_eq!((v[0], v[1]), (2f32.powi(-10), 2f32.powi(-9)));
    assert!(v[2].is_nan());
    assert_eq!(back.layer("count"), Some(&LayerData::U32(vec![7, 5, 9])));
    assert_eq!(
        back.layer("last_update_ns"),
        Some(&LayerData::I64(vec![300, 100, 300]))
    );
}

#[test]
fn a_variance_is_written_relative_to_its_count_and_read_back_exactly() {
    // Variances that fall as 1/n, and one that does not: each decodes to its own log step.
    let mut tile = tile_with(&[0, 1, 2, 3], 0);
    for (c, n) in [(0usize, 1u32), (1, 40), (2, 1_000_000), (3, 0)] {
        tile.count[c] = n;
        tile.variance_m2[c] = 4e-4 / n.max(1) as f32;
    }
    tile.variance_m2[3] = 1e-12;
    let cells = [0u32, 1, 2, 3];
    let msg = MapTile::update("s", MapGroup::Surface, KEY, SPEC, &tile, &cells, 0, 1);
    let wire = pb::MapTile::from(&msg);
    let variance = wire
        .layers
        .iter()
        .find(|l| l.name == "variance_m2")
        .unwrap();
    assert_eq!(
        variance.encoding,
        pb::TileEncoding::Log2PerCountVarintZstd as i32
    );
    let back = MapTile::decode(&msg.encode()).unwrap();
    for (i, &c) in cells.iter().enumerate() {
        let want = quantise_log2(tile.variance_m2[c as usize]);
        assert_eq!(f32s(&back, "variance_m2")[i], want, "cell {c}");
    }
}
