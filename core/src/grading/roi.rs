//! The actual height of a design point: the mean height of the fused map over the point's region of
//! interest (\[Molaei\] eq 8, Z_actual = Σ z_j / n over the ROI).
//!
//! The map is a grid of cells, each holding one fused height; it need not be aligned with the design's
//! grid, nor of the same size. Each observed cell is weighted by the area it shares with the ROI, which
//! makes the result the exact mean of the map's piecewise-constant surface over the observed part of
//! the ROI: a plain mean over the cells touched would give a cell grazing the ROI's edge as much weight
//! as one covering its centre, and shift the result whenever the two grids slide against each other.

/// One map cell as the grading rule reads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapCell {
    /// Fused height, m.
    pub z_m: f64,
    /// Capture time of the newest point fused into it, ns.
    pub last_observed_ns: i64,
}

/// The mean map height over one ROI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoiHeight {
    /// Z_actual, m.
    pub z_m: f64,
    /// Share of the ROI's area covered by the observed cells that were used, 0..=1.
    pub observed_fraction: f64,
    /// Newest `last_observed_ns` of the cells used.
    pub newest_observed_ns: i64,
}

/// Z_actual over the square ROI of side `side_m` centred at `center_m`, from a map of square cells of
/// `map_cell_m` whose cell `(i, j)` spans `[i·cell, (i+1)·cell) × [j·cell, (j+1)·cell)`. Cells `cell`
/// returns `None` for, or observed before `observed_since_ns`, are left out. `None` when no observed cell
/// remains.
pub fn roi_mean_height(
    center_m: [f64; 2],
    side_m: f64,
    map_cell_m: f64,
    observed_since_ns: i64,
    cell: impl Fn(i64, i64) -> Option<MapCell>,
) -> Option<RoiHeight> {
    if !(side_m > 0.0 && map_cell_m > 0.0 && center_m.iter().all(|v| v.is_finite())) {
        return None;
    }
    let half = 0.5 * side_m;
    let (lo, hi) = (
        [center_m[0] - half, center_m[1] - half],
        [center_m[0] + half, center_m[1] + half],
    );
    let first = lo.map(|v| (v / map_cell_m).floor() as i64);
    // A ROI edge exactly on a cell edge must not pull in the next cell with zero overlap.
    let last = hi.map(|v| ((v / map_cell_m).ceil() as i64 - 1).max(0));
    let last = [last[0].max(first[0]), last[1].max(first[1])];
    let (mut weight_sum, mut z_sum, mut newest) = (0.0, 0.0, i64::MIN);
    for j in first[1]..=last[1] {
        let (y0, y1) = (j as f64 * map_cell_m, (j + 1) as f64 * map_cell_m);
        let wy = (y1.min(hi[1]) - y0.max(lo[1])).max(0.0);
        for i in first[0]..=last[0] {
            let (x0, x1) = (i as f64 * map_cell_m, (i + 1) as f64 * map_cell_m);
            let wx = (x1.min(hi[0]) - x0.max(lo[0])).max(0.0);
            let w = wx * wy;
            if w <= 0.0 {
                continue;
            }
            let Some(c) = cell(i, j) else { continue };
            if !c.z_m.is_finite() || c.last_observed_ns < observed_since_ns {
                continue;
            }
            weight_sum += w;
            z_sum += w * c.z_m;
            newest = newest.max(c.last_observed_ns);
        }
    }
    (weight_sum > 0.0).then(|| RoiHeight {
        z_m: z_sum / weight_sum,
        observed_fraction: (weight_sum / (side_m * side_m)).min(1.0),
        newest_observed_ns: newest,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell_of(z: impl Fn(i64, i64) -> f64) -> impl Fn(i64, i64) -> Option<MapCell> {
        move |i, j| {
            Some(MapCell {
                z_m: z(i, j),
                last_observed_ns: 10,
            })
        }
    }

    #[test]
    fn aligned_grids_give_the_mean_of_the_cells_inside() {
        // 10 cm ROI on a 5 cm map, aligned: the four cells inside, equally weighted.
        let r = roi_mean_height(
            [0.1, 0.1],
            0.1,
            0.05,
            0,
            cell_of(|i, j| (i + 10 * j) as f64),
        )
        .expect("observed");
        // Cells i ∈ {1, 2}, j ∈ {1, 2}: values 11, 12, 21, 22.
        assert!((r.z_m - 16.5).abs() < 1e-9, "{}", r.z_m);
        assert!((r.observed_fraction - 1.0).abs() < 1e-9);
    }

    #[test]
    fn shifted_grids_weight_each_cell_by_its_overlap() {
        // Map cells of 10 cm, ROI of 10 cm shifted by 2.5 cm in x: 75 % of cell 0, 25 % of cell 1.
        let r = roi_mean_height([0.075, 0.05], 0.1, 0.1, 0, cell_of(|i, _| i as f64))
            .expect("observed");
        assert!((r.z_m - 0.25).abs() < 1e-9, "{}", r.z_m);
        // A plane is reproduced exactly wherever the ROI sits (its mean is its centre value).
        for cx in [0.013, 0.05, 0.31, -0.77] {
            let plane = roi_mean_height([cx, 0.2], 0.1, 0.01, 0, |i, _| {
                Some(MapCell {
                    z_m: 2.0 * (i as f64 + 0.5) * 0.01,
                    last_observed_ns: 0,
                })
            })
            .expect("observed");
            assert!((plane.z_m - 2.0 * cx).abs() < 1e-9, "{cx}: {}", plane.z_m);
        }
    }

    #[test]
    fn unobserved_and_old_cells_are_left_out() {
        let half_seen = |i: i64, _j: i64| {
            (i >= 2).then_some(MapCell {
                z_m: 1.0,
                last_observed_ns: 5 + i,
            })
        };
        let r = roi_mean_height([0.1, 0.1], 0.1, 0.05, 0, half_seen).expect("half observed");
        assert!((r.z_m - 1.0).abs() < 1e-12);
        assert!((r.observed_fraction - 0.5).abs() < 1e-9);
        assert_eq!(r.newest_observed_ns, 7);
        assert!(roi_mean_height([0.1, 0.1], 0.1, 0.05, 100, half_seen).is_none());
        assert!(roi_mean_height([0.1, 0.1], 0.1, 0.05, 0, |_, _| None).is_none());
        assert!(roi_mean_height([f64::NAN, 0.1], 0.1, 0.05, 0, half_seen).is_none());
    }
}
