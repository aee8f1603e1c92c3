//! A [`SurfaceGrid`] as text: a LandXML 1.2 TIN (the cell centres as points, two triangles per grid
//! square whose four corners all exist) or XYZ lines, both read back by `sitetwin_formats`.

use super::grid::SurfaceGrid;
use sitetwin_formats::landxml::TinSurface;
use std::fmt::Write as _;

/// The TIN of `grid`: its cells in snapshot order as points, and for every square of four present
/// neighbouring cells the two counter-clockwise (seen from above) triangles SW–SE–NE and SW–NE–NW.
pub fn tin(grid: &SurfaceGrid, name: &str) -> TinSurface {
    let mut index = vec![u32::MAX; grid.cols * grid.rows];
    let mut points_m = Vec::with_capacity(grid.cells.len());
    for &(col, row, x, y, z) in &grid.cells {
        index[row * grid.cols + col] = points_m.len() as u32;
        points_m.push([x, y, z]);
    }
    let at = |col: usize, row: usize| Some(index[row * grid.cols + col]).filter(|&i| i != u32::MAX);
    let mut triangles = Vec::new();
    // Rows run north to south: the square with north-west corner (col, row) has its south row at row + 1.
    for row in 0..grid.rows.saturating_sub(1) {
        for col in 0..grid.cols.saturating_sub(1) {
            let corners = (
                at(col, row + 1),
                at(col + 1, row + 1),
                at(col + 1, row),
                at(col, row),
            );
            if let (Some(sw), Some(se), Some(ne), Some(nw)) = corners {
                triangles.push([sw, se, ne]);
                triangles.push([sw, ne, nw]);
            }
        }
    }
    TinSurface {
        name: name.to_string(),
        points_m,
        triangles,
    }
}

/// `x y z` lines of every cell in snapshot order (shortest digits that read back to the same `f64`),
/// after one `#` comment line with `header`.
pub fn xyz_text(grid: &SurfaceGrid, header: &str) -> String {
    let mut out = String::with_capacity(grid.cells.len() * 40);
    let _ = writeln!(out, "# {header}");
    for &(_, _, x, y, z) in &grid.cells {
        let _ = writeln!(out, "{x} {y} {z}");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use sitetwin_formats::landxml::{read_landxml, write_landxml};

    #[test]
    fn only_complete_squares_get_counter_clockwise_triangles() -> anyhow::Result<()> {
        // An L of three cells plus a detached one: no square is complete...
        let l = [
            [0.5, 0.5, 1.0],
            [1.5, 0.5, 2.0],
            [0.5, 1.5, 3.0],
            [3.5, 3.5, 4.0],
        ];
        assert!(tin(&SurfaceGrid::from_cells(&l)?, "l").triangles.is_empty());
        // ...a 2 × 2 block is one square, two triangles.
        let block = [
            [0.5, 0.5, 1.0],
            [1.5, 0.5, 2.0],
            [0.5, 1.5, 3.0],
            [1.5, 1.5, 4.0],
        ];
        let surface = tin(&SurfaceGrid::from_cells(&block)?, "b");
        assert_eq!(surface.triangles.len(), 2);
        for t in &surface.triangles {
            let [a, b, c] = t.map(|i| surface.points_m[i as usize]);
            let cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            assert!(cross > 0.0, "{t:?} is clockwise");
        }
        let back = read_landxml(&write_landxml(std::slice::from_ref(&surface), 0)?)?;
        for p in &block {
            let z = back[0].height_at(p[0], p[1]);
            assert_eq!(z.map(|z| (z - p[2]).abs() < 1e-12), Some(true));
        }
        Ok(())
    }

    #[test]
    fn xyz_reads_back_exactly() -> anyhow::Result<()> {
        let cells = [
            [0.1 + 0.2, -1.0 / 3.0, 1e-7],
            [0.3 + 0.1, -1.0 / 3.0, 123.456],
        ];
        let grid = SurfaceGrid::from_cells(&cells)?;
        let back = sitetwin_formats::xyz::read_xyz(&xyz_text(&grid, "t"), None)?;
        assert_eq!(back, cells.to_vec());
        Ok(())
    }
}
