//! The excavation point ([OPERA] §2.3.2): the site-frame points inside the soil pit's polygon are binned
//! into a grid whose cell height is the **lowest** point (the arm, the bucket and soil falling from it are
//! above the ground they pass over, so the lowest return is the mound's surface), and the excavation point
//! is the highest cell.
//!
//! Robust to spikes: the seed takes the highest cell as it is; one stray low return under a spike is
//! enough for that cell to win. Here each cell is first replaced by the mean of the observed cells of its
//! 3 × 3 window ([`super::height_grid::smoothed`]) and a cell counts only with at least
//! [`PitConfig::min_neighbours`] observed neighbours, so a lone cell cannot win. Only cells the machine can
//! reach count: between `min_reach_m` and `max_reach_m` of its swing centre (the reach of its kinematic
//! chain).

use super::height_grid::{neighbours, smoothed, CellRule, HeightGrid};
use crate::grading::points::inside_polygon;

/// How the pit's height map is built and searched.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PitConfig {
    /// Grid cell, m (default 0.25: about a bucket's quarter).
    pub cell_m: f64,
    /// Half-width of the smoothing window, cells (default 1: 3 × 3).
    pub smooth_cells: usize,
    /// A cell needs this many observed 8-neighbours to be a candidate (default 5).
    pub min_neighbours: usize,
}

impl Default for PitConfig {
    fn default() -> Self {
        Self {
            cell_m: 0.25,
            smooth_cells: 1,
            min_neighbours: 5,
        }
    }
}

/// Where a machine can dig: an annulus around its swing centre, site frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reach {
    /// Swing centre, m.
    pub centre_m: [f64; 2],
    /// Nearest reachable distance, m.
    pub min_reach_m: f64,
    /// Farthest, m.
    pub max_reach_m: f64,
}

impl Reach {
    /// True when `(x, y)` is within reach.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let d = (x - self.centre_m[0]).hypot(y - self.centre_m[1]);
        (self.min_reach_m..=self.max_reach_m).contains(&d)
    }
}

/// An excavator's reach `[nearest, farthest]` (m, horizontal from its swing centre) from its DH link
/// lengths `a_m` (swing offset, boom, arm, bucket): farthest with the chain stretched out, Σ aᵢ;
/// nearest an approximation — about 30 % of the boom in front of the swing offset, where a folded arm
/// still brings the bucket down without striking the tracks.
pub fn reach_from_links(a_m: &[f64]) -> [f64; 2] {
    let far: f64 = a_m.iter().map(|a| a.abs()).sum();
    let offset = a_m.first().map_or(0.0, |a| a.abs());
    let boom = a_m.get(1).map_or(0.0, |a| a.abs());
    [(offset + 0.3 * boom).min(far), far]
}

/// The excavation point and the map it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct ExcavationPoint {
    /// The point, site frame (x, y the cell centre, z its smoothed lowest-point height), m.
    pub site_m: [f64; 3],
    /// Observed cells of the pit.
    pub observed_cells: usize,
    /// Cells inside the polygon.
    pub pit_cells: usize,
}

/// The pit's lowest-point height map: `site_xyz` (site frame) inside `polygon` binned at `config.cell_m`
/// over the polygon's bounding box, with the mask of cells whose centre is inside. `None` for a polygon of
/// fewer than three vertices.
pub fn pit_height_map(
    site_xyz: &[[f32; 3]],
    polygon: &[[f64; 2]],
    config: &PitConfig,
) -> Option<(HeightGrid, Vec<bool>)> {
    if polygon.len() < 3 {
        return None;
    }
    let (x0, x1) = bounds(polygon.iter().map(|p| p[0]));
    let (y0, y1) = bounds(polygon.iter().map(|p| p[1]));
    let mut grid = HeightGrid::covering(x0, x1, y0, y1, config.cell_m);
    for p in site_xyz {
        let (x, y) = (f64::from(p[0]), f64::from(p[1]));
        if inside_polygon(polygon, x, y) {
            grid.insert(x, y, f64::from(p[2]));
        }
    }
    let mask = (0..grid.len())
        .map(|i| {
            let [x, y] = grid.centre(i);
            inside_polygon(polygon, x, y)
        })
        .collect();
    Some((grid, mask))
}

/// The excavation point of `grid` (from [`pit_height_map`]) within `reach`; `None` when no cell qualifies.
pub fn excavation_point(
    grid: &HeightGrid,
    mask: &[bool],
    reach: &Reach,
    config: &PitConfig,
) -> Option<ExcavationPoint> {
    let lowest: Vec<Option<f64>> = grid
        .heights(CellRule::Lowest)
        .into_iter()
        .zip(mask)
        .map(|(h, &m)| h.filter(|_| m))
        .collect();
    let smooth = smoothed(&lowest, grid.nx, config.smooth_cells);
    let best = (0..grid.len())
        .filter(|&i| {
            let [x, y] = grid.centre(i);
            reach.contains(x, y)
                && observed_neighbours(&lowest, grid.nx, i) >= config.min_neighbours
        })
        .filter_map(|i| smooth[i].map(|z| (i, z)))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    let [x, y] = grid.centre(best.0);
    Some(ExcavationPoint {
        site_m: [x, y, best.1],
        observed_cells: lowest.iter().filter(|h| h.is_some()).count(),
        pit_cells: mask.iter().filter(|&&m| m).count(),
    })
}

fn observed_neighbours(heights: &[Option<f64>], nx: usize, i: usize) -> usize {
    let ny = heights.len() / nx.max(1);
    neighbours(i, nx, ny, 1)
        .filter(|&j| heights[j].is_some())
        .count()
}

fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cone mound of `height` at `(cx, cy)` sampled every 5 cm, with an arm's points above it.
    fn mound(cx: f64, cy: f64, height: f64) -> Vec<[f32; 3]> {
        let mut points = Vec::new();
        for i in -100..=100 {
            for j in -100..=100 {
                let (x, y) = (cx + f64::from(i) * 0.05, cy + f64::from(j) * 0.05);
                let r = (x - cx).hypot(y - cy);
                let z = (height * (1.0 - r / 4.0)).max(0.0);
                points.push([x as f32, y as f32, z as f32]);
            }
        }
        // The arm over the mound's flank: high points the lowest rule must ignore.
        for k in 0..200 {
            let x = cx - 2.0 + f64::from(k) * 0.01;
            points.push([x as f32, cy as f32, 4.0]);
        }
        points
    }

    const PIT: [[f64; 2]; 4] = [[5.0, -5.0], [15.0, -5.0], [15.0, 5.0], [5.0, 5.0]];

    #[test]
    fn reach_from_the_links_of_a_20_t_excavator() {
        // ZX200-like: swing offset 0.05, boom 5.68, arm 2.91, bucket 1.3 m.
        let [near, far] = reach_from_links(&[0.05, 5.68, 2.91, 1.3]);
        assert!((far - 9.94).abs() < 1e-9, "{far}");
        assert!((near - 1.754).abs() < 1e-9, "{near}");
        assert_eq!(reach_from_links(&[]), [0.0, 0.0]);
    }

    #[test]
    fn the_excavation_point_is_the_mounds_top_not_the_arm_over_it() {
        let points = mound(10.0, 0.0, 2.0);
        let config = PitConfig::default();
        let (grid, mask) = pit_height_map(&points, &PIT, &config).expect("a polygon");
        let reach = Reach {
            centre_m: [0.0, 0.0],
            min_reach_m: 2.0,
            max_reach_m: 11.0,
        };
        let p = excavation_point(&grid, &mask, &reach, &config).expect("a point");
        assert!(
            (p.site_m[0] - 10.0).abs() <= 0.25 && p.site_m[1].abs() <= 0.25,
            "{p:?}"
        );
        // The 3 × 3 mean of the lowest points of 25 cm cells around a 1:2 cone's tip: 1.78 m for a 2 m top.
        assert!(p.site_m[2] > 1.7 && p.site_m[2] < 2.0, "{p:?}");
    }

    #[test]
    fn a_spike_does_not_win_and_reach_limits_the_search() {
        let mut points = mound(10.0, 0.0, 1.0);
        // One stray return 3 m up at the pit's far corner, alone in its cell (nothing else seen there).
        points.retain(|p| !(p[0] > 14.5 && p[1] > 4.5));
        points.push([14.6, 4.6, 3.0]);
        let config = PitConfig::default();
        let (grid, mask) = pit_height_map(&points, &PIT, &config).expect("a polygon");
        let far = Reach {
            centre_m: [0.0, 0.0],
            min_reach_m: 2.0,
            max_reach_m: 20.0,
        };
        let p = excavation_point(&grid, &mask, &far, &config).expect("a point");
        assert!((p.site_m[0] - 10.0).abs() <= 0.25, "{p:?}");
        // A machine reaching only 8 m digs the mound's near flank, at most 8 m away.
        let near = Reach {
            max_reach_m: 8.0,
            ..far
        };
        let q = excavation_point(&grid, &mask, &near, &config).expect("a point");
        assert!(q.site_m[0].hypot(q.site_m[1]) <= 8.0, "{q:?}");
        assert!(q.site_m[2] < p.site_m[2], "{q:?} vs {p:?}");
    }
}
