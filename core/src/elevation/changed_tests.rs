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
    assert_eq!(
        changed,
        vec![
            (TileKey { ix: 0, iy: 0 }, vec![0, 3, 2 * n + 3]),
            (TileKey { ix: 1, iy: 0 }, vec![0]),
        ]
    );
    assert!(map.take_changed().is_empty(), "reported once");
    map.insert_frame(&ScanFrame::new(&pts[2..3], [0.0, 0.0, 10.0], S, src))
        .expect("frame");
    assert_eq!(
        map.take_changed(),
        vec![(TileKey { ix: 0, iy: 0 }, vec![2 * n + 3])]
    );
}
