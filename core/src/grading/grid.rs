//! The design points' statuses as a raster, for viewers that colour a map cell per design point.

use super::{DesignPoints, PointState, PointStatus};

/// Status code of a raster cell with no design point.
pub const NO_POINT: u8 = 0;

/// The code of a status in [`StatusGrid::status`]: 1 unobserved, 2 invalid, 3 valid, 4 stale
/// (0 is [`NO_POINT`]).
pub fn status_code(status: PointStatus) -> u8 {
    match status {
        PointStatus::Unobserved => 1,
        PointStatus::Invalid => 2,
        PointStatus::Valid => 3,
        PointStatus::Stale => 4,
    }
}

/// Design points on a regular raster: cell (col, row) is centred at
/// (`origin_x_m + col · cell_m`, `origin_y_m + row · cell_m`), rows running north.
#[derive(Debug, Clone, PartialEq)]
pub struct StatusGrid {
    /// Centre of cell (0, 0), site frame, m.
    pub origin_x_m: f64,
    /// Centre of cell (0, 0), site frame, m.
    pub origin_y_m: f64,
    /// Raster spacing (the design grid), m.
    pub cell_m: f64,
    /// Columns (along x).
    pub cols: u32,
    /// Rows (along y).
    pub rows: u32,
    /// Row-major [`status_code`] per cell.
    pub status: Vec<u8>,
    /// Row-major actual − design per cell, mm (0 where never observed or no point).
    pub error_mm: Vec<i32>,
}

/// Rasters `points` with their `states` (same order). Points are snapped to the nearest raster node from the
/// lowest x and y; two points on one node keep the later one. `None` without points or with a non-positive
/// spacing.
pub fn status_grid(points: &DesignPoints, states: &[PointState]) -> Option<StatusGrid> {
    let cell = points.cell_m();
    let pts = points.points();
    if pts.is_empty() || cell.is_nan() || cell <= 0.0 {
        return None;
    }
    let min = |f: fn(&super::DesignPoint) -> f64| pts.iter().map(f).fold(f64::INFINITY, f64::min);
    let max =
        |f: fn(&super::DesignPoint) -> f64| pts.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
    let (x0, y0) = (min(|p| p.x_m), min(|p| p.y_m));
    let index = |v: f64, v0: f64| ((v - v0) / cell).round().max(0.0) as u32;
    let cols = index(max(|p| p.x_m), x0) + 1;
    let rows = index(max(|p| p.y_m), y0) + 1;
    let n = cols as usize * rows as usize;
    let mut grid = StatusGrid {
        origin_x_m: x0,
        origin_y_m: y0,
        cell_m: cell,
        cols,
        rows,
        status: vec![NO_POINT; n],
        error_mm: vec![0; n],
    };
    for (p, s) in pts.iter().zip(states) {
        let k = index(p.y_m, y0) as usize * cols as usize + index(p.x_m, x0) as usize;
        grid.status[k] = status_code(s.status);
        let e = s.z_actual_m - p.z_m;
        grid.error_mm[k] = if e.is_finite() {
            (e * 1000.0).round() as i32
        } else {
            0
        };
    }
    Some(grid)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grading::DesignPoint;

    #[test]
    fn points_land_on_their_raster_cells_with_status_and_error() {
        let mut pts = Vec::new();
        for j in 0..3 {
            for i in 0..4 {
                if (i, j) != (3, 2) {
                    pts.push(DesignPoint {
                        x_m: 10.05 + 0.1 * f64::from(i),
                        y_m: -2.0 + 0.1 * f64::from(j),
                        z_m: 1.0,
                    });
                }
            }
        }
        let points = DesignPoints::from_points(pts, 0.1);
        let mut states = vec![PointState::default(); points.len()];
        states[5] = PointState {
            status: PointStatus::Valid,
            z_actual_m: 1.0123,
            ..PointState::default()
        };
        let grid = status_grid(&points, &states).expect("points");
        assert_eq!((grid.cols, grid.rows), (4, 3));
        assert!((grid.origin_x_m - 10.05).abs() < 1e-12 && (grid.origin_y_m + 2.0).abs() < 1e-12);
        // Point 5 is (col 1, row 1); the missing (3, 2) has no point.
        assert_eq!(grid.status[4 + 1], 3);
        assert_eq!(grid.error_mm[4 + 1], 12);
        assert_eq!(grid.status[2 * 4 + 3], NO_POINT);
        assert_eq!(grid.status.iter().filter(|s| **s == 1).count(), 10);
    }
}
