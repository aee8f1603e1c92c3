//! A `surface_cells` snapshot as a regular raster: the cell size and origin inferred from the cell
//! centres (the table does not store them: analytics resamples the map to `surface_resolution_m` with
//! centres at `(i + ½)·cell`), rows from north to south as a GeoTIFF holds them.

use anyhow::{bail, Context};

/// Centres closer than this (in cells) to the grid count as on it; the table's centres are
/// `(i + ½)·cell` in `f64`, a few ulps off.
const ON_GRID_CELLS: f64 = 1e-6;

/// A raster this large is refused (4 bytes a pixel in the GeoTIFF: 1 GiB).
const MAX_PIXELS: usize = 1 << 28;

/// One snapshot of the as-built surface on its grid.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceGrid {
    /// Cell side, m.
    pub cell_m: f64,
    /// East coordinate of the west-most column's centres, m.
    pub west_centre_m: f64,
    /// North coordinate of the north-most row's centres, m.
    pub north_centre_m: f64,
    /// Columns, west to east.
    pub cols: usize,
    /// Rows, north to south.
    pub rows: usize,
    /// Heights row by row from the north, each row west to east; NaN where the snapshot has no cell.
    pub z_m: Vec<f64>,
    /// Every cell as `(col, row, x_m, y_m, z_m)`, in the snapshot's order.
    pub cells: Vec<(usize, usize, f64, f64, f64)>,
}

impl SurfaceGrid {
    /// The grid of `cells` (`[x_m, y_m, z_m]` cell centres); an error when they are not on one
    /// regular square grid, repeat a cell, are empty, or are a single cell (no spacing to infer).
    pub fn from_cells(cells: &[[f64; 3]]) -> anyhow::Result<Self> {
        if cells.is_empty() {
            bail!("the snapshot has no cells");
        }
        let xs: Vec<f64> = cells.iter().map(|c| c[0]).collect();
        let ys: Vec<f64> = cells.iter().map(|c| c[1]).collect();
        let cell_m = match (spacing(&xs), spacing(&ys)) {
            (Some(a), Some(b)) => a.min(b),
            (Some(a), None) | (None, Some(a)) => a,
            (None, None) => bail!(
                "the snapshot has a single cell at ({}, {}): no grid spacing to infer",
                xs[0],
                ys[0]
            ),
        };
        let west = xs.iter().copied().fold(f64::INFINITY, f64::min);
        let north = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let index = |offset_m: f64, what: &str, c: &[f64; 3]| -> anyhow::Result<usize> {
            let k = offset_m / cell_m;
            if (k - k.round()).abs() > ON_GRID_CELLS {
                bail!(
                    "cell ({}, {}) is off the {cell_m} m grid in {what} ({k} cells from the edge)",
                    c[0],
                    c[1]
                );
            }
            Ok(k.round() as usize)
        };
        let mut indexed = Vec::with_capacity(cells.len());
        let (mut cols, mut rows) = (0, 0);
        for c in cells {
            let (col, row) = (index(c[0] - west, "x", c)?, index(north - c[1], "y", c)?);
            cols = cols.max(col + 1);
            rows = rows.max(row + 1);
            indexed.push((col, row, c[0], c[1], c[2]));
        }
        let pixels = cols.checked_mul(rows).filter(|&p| p <= MAX_PIXELS);
        let pixels = pixels.with_context(|| {
            format!("a {cols} × {rows} raster of {cell_m} m cells is too large")
        })?;
        let mut z_m = vec![f64::NAN; pixels];
        let mut seen = vec![false; pixels];
        for &(col, row, x, y, z) in &indexed {
            let k = row * cols + col;
            if std::mem::replace(&mut seen[k], true) {
                bail!("cell ({x}, {y}) appears twice in the snapshot");
            }
            z_m[k] = z;
        }
        Ok(Self {
            cell_m,
            west_centre_m: west,
            north_centre_m: north,
            cols,
            rows,
            z_m,
            cells: indexed,
        })
    }

    /// The height of cell `(col, row)`, NaN when absent or outside.
    #[cfg(test)]
    pub fn z_at(&self, col: usize, row: usize) -> f64 {
        match col < self.cols && row < self.rows {
            true => self.z_m[row * self.cols + col],
            false => f64::NAN,
        }
    }

    /// The centre of cell `(col, row)`, m.
    #[cfg(test)]
    pub fn centre_m(&self, col: usize, row: usize) -> (f64, f64) {
        (
            self.west_centre_m + col as f64 * self.cell_m,
            self.north_centre_m - row as f64 * self.cell_m,
        )
    }
}

/// The spacing of a regular grid's coordinates `values`: the smallest gap between distinct values,
/// refined over the whole span (`span / steps`) and snapped to whole nm when within rounding noise
/// (10⁻¹² relative) of them, so `0.1` comes back as `0.1`. `None` with fewer
/// than two distinct values.
pub fn spacing(values: &[f64]) -> Option<f64> {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let tiny = 1e-9 * sorted.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
    sorted.dedup_by(|a, b| (*a - *b).abs() <= tiny);
    let min_gap = sorted
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    if !min_gap.is_finite() {
        return None;
    }
    let span = sorted[sorted.len() - 1] - sorted[0];
    let refined = span / (span / min_gap).round();
    let snapped = (refined * 1e9).round() / 1e9;
    Some(match (refined - snapped).abs() <= 1e-12 * refined {
        true => snapped,
        false => refined,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centres_of_a_holey_grid_land_on_their_pixels() -> anyhow::Result<()> {
        // Centres as analytics computes them: (i + 0.5) * 0.1, with a hole at (1, 0).
        let c =
            |i: i32, j: i32, z: f64| [(f64::from(i) + 0.5) * 0.1, (f64::from(j) + 0.5) * 0.1, z];
        let cells = [c(-3, -1, 1.0), c(0, -1, 2.0), c(-3, 1, 3.0), c(-2, 1, 4.0)];
        let g = SurfaceGrid::from_cells(&cells)?;
        assert_eq!(g.cell_m, 0.1);
        assert_eq!((g.cols, g.rows), (4, 3));
        assert_eq!(g.z_at(0, 0), 3.0);
        assert_eq!(g.z_at(1, 0), 4.0);
        assert_eq!(g.z_at(0, 2), 1.0);
        assert_eq!(g.z_at(3, 2), 2.0);
        assert!(g.z_at(1, 1).is_nan() && g.z_at(9, 9).is_nan());
        for &(col, row, x, y, _) in &g.cells {
            let (cx, cy) = g.centre_m(col, row);
            assert!((cx - x).abs() < 1e-12 && (cy - y).abs() < 1e-12);
        }
        Ok(())
    }

    #[test]
    fn off_grid_duplicate_and_single_cells_are_refused() {
        let err = |cells: &[[f64; 3]]| match SurfaceGrid::from_cells(cells) {
            Ok(g) => panic!("accepted {g:?}"),
            Err(e) => e.to_string(),
        };
        assert!(err(&[]).contains("no cells"));
        assert!(err(&[[0.05, 0.05, 1.0]]).contains("single cell"));
        let off = [[0.05, 0.05, 1.0], [0.15, 0.05, 1.0], [0.18, 0.15, 1.0]];
        assert!(err(&off).contains("off the"));
        let twice = [[0.05, 0.05, 1.0], [0.15, 0.05, 1.0], [0.15, 0.05, 2.0]];
        assert!(err(&twice).contains("twice"));
    }

    #[test]
    fn spacing_is_refined_over_the_span() {
        let xs: Vec<f64> = (0..1000)
            .map(|i| (f64::from(i) + 0.5) * 0.25 - 40.0)
            .collect();
        assert_eq!(spacing(&xs), Some(0.25));
        assert_eq!(spacing(&[1.0, 1.0]), None);
        let third: Vec<f64> = (0..10).map(|i| f64::from(i) / 3.0).collect();
        assert!((spacing(&third).unwrap_or(0.0) - 1.0 / 3.0).abs() < 1e-15);
    }
}
