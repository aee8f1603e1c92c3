//! What the map reports as changed for its publication: the tiles and, per tile, the cells points reached.

use super::*;
use crate::grid::TileKey;

/// Capture time of the frames, ns.
const S: i64 = 1_000_000_000;

#[test]
fn take_changed_lists_exactly_the_cells_points_reached_once() {
    let mut map = ElevationMap::default();
    let src = map.source_id("mast").expect("source");
    let cell = map.spec().cell_size_m as f32;
    // Cells (col, row) = (0, 0), (3, 0), (3, 2) of tile (0, 0); two points in (3, 2); one in tile (1, 0).
    let at = |col: f32, row: f32| [(col + 0.5) * cell, (row + 0.5) * cell, 1.0];
    let pts = [
        at(0.0, 0.0),
        at(3.0, 0.0),
        at(3.0, 2.0),
        at(3.0, 2.0),
        at(64.0, 0.0),
    ];
    map.insert_frame(&ScanFrame::new(&pts, [0.0, 0.0, 10.0], S, src))
        .expect("frame");
    let n = map.spec().tile_cells;
    let changed = map.take_changed();
    let listed = |changed: Vec<TileChanges>| -> Vec<(TileKey, Vec<u32>)> {
        changed.into_iter().map(|t| (t.key, t.cells)).collect()
    };
    assert_eq!(
        listed(changed),
        vec![
            (TileKey { ix: 0, iy: 0 }, vec![0, 3, 2 * n + 3]),
            (TileKey { ix: 1, iy: 0 }, vec![0]),
        ]
    );
    assert!(map.take_changed().is_empty(), "reported once");
    map.insert_frame(&ScanFrame::new(&pts[2..3], [0.0, 0.0, 10.0], S, src))
        .expect("frame");
    assert_eq!(
        listed(map.take_changed()),
        vec![(TileKey { ix: 0, iy: 0 }, vec![2 * n + 3])]
    );
}

#[test]
fn a_terrain_change_is_reported_with_its_tile_once_and_a_gated_point_not_at_all() {
    let mut map = ElevationMap::default();
    let src = map.source_id("mast").expect("source");
    let cell = map.spec().cell_size_m as f32;
    let at = |z: f32| [0.5 * cell, 0.5 * cell, z];
    let origin = [0.0, 0.0, 10.0];
    map.insert_frame(&ScanFrame::new(&[at(1.0); 4], origin, S, src))
        .expect("frame");
    let first = map.take_changed();
    assert_eq!(first.len(), 1);
    assert!(!first[0].terrain_changed, "a first observation only");
    map.insert_frame(&ScanFrame::new(&[at(1.001)], origin, 2 * S, src))
        .expect("frame");
    assert!(!map.take_changed()[0].terrain_changed, "refinement");
    // One disagreeing point is gated: the estimate is as it was, so nothing is reported.
    map.insert_frame(&ScanFrame::new(&[at(0.5)], origin, 2 * S + S / 2, src))
        .expect("frame");
    assert_eq!(map.take_changed(), Vec::new(), "a gated point only");
    map.mark_all_dirty();
    let all = map.take_changed();
    assert_eq!((all.len(), all[0].cells.len()), (1, 0), "marked: all cells");
    // The ground drops 0.5 m (digging): disagreeing points over more than change_persist_s reset it.
    for k in 0..4 {
        let t = 3 * S + k * S / 4;
        map.insert_frame(&ScanFrame::new(&[at(0.5); 2], origin, t, src))
            .expect("frame");
    }
    let dug = map.take_changed();
    assert!(dug[0].terrain_changed, "{dug:?}");
    assert!((map.height_at(0.0, 0.0).expect("observed") - 0.5).abs() < 0.01);
    map.insert_frame(&ScanFrame::new(&[at(0.5)], origin, 5 * S, src))
        .expect("frame");
    assert!(!map.take_changed()[0].terrain_changed, "reported once");
}
