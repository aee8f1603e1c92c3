//! A small dense 2.5D grid of per-cell heights over a rectangle, for the pit and the vessel ([OPERA] §2.3.2–3):
//! each cell keeps the lowest, the highest and the mean height of the points that fell in it, so one pass over
//! the points serves every rule; [`pad`] fills unobserved cells from their neighbours (the seed's padding),
//! [`pad_by_planes`] by extrapolating the surface around them (for volumes), [`without_view_edges`] drops the
//! cells at the edge of one view (seen only in part), and [`smoothed`] is the box convolution the seed smooths
//! with.

/// Which height of a cell's points a height map uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellRule {
    /// The lowest point: the ground under an arm or falling soil (the pit, [OPERA] §2.3.2).
    Lowest,
    /// The highest point: the top of the load (the vessel's loading point, [OPERA] §2.3.3).
    Highest,
    /// The mean of the points: unbiased by the range noise, for volumes.
    Mean,
}

/// Per-cell statistics of the points binned into a grid of `nx × ny` cells of `cell_m`, whose cell `(0, 0)`
/// has its lower corner at `origin_m` (in whatever 2D frame the caller bins in).
#[derive(Debug, Clone, PartialEq)]
pub struct HeightGrid {
    /// Lower corner of cell (0, 0), m.
    pub origin_m: [f64; 2],
    /// Cell edge, m.
    pub cell_m: f64,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    count: Vec<u32>,
    sum_z: Vec<f64>,
    min_z: Vec<f64>,
    max_z: Vec<f64>,
}

impl HeightGrid {
    /// An empty grid (`cell_m` at least 1 mm).
    pub fn new(origin_m: [f64; 2], cell_m: f64, nx: usize, ny: usize) -> Self {
        let n = nx * ny;
        Self {
            origin_m,
            cell_m: cell_m.max(1e-3),
            nx,
            ny,
            count: vec![0; n],
            sum_z: vec![0.0; n],
            min_z: vec![f64::INFINITY; n],
            max_z: vec![f64::NEG_INFINITY; n],
        }
    }

    /// The grid covering `[x0, x1] × [y0, y1]` with cells of `cell_m` (the last row and column may reach past
    /// the far edges).
    pub fn covering(x0: f64, x1: f64, y0: f64, y1: f64, cell_m: f64) -> Self {
        let cell = cell_m.max(1e-3);
        let n = |a: f64, b: f64| (((b - a) / cell - 1e-9).ceil().max(1.0)) as usize;
        Self::new([x0, y0], cell, n(x0, x1), n(y0, y1))
    }

    /// The cell holding `(x, y)`, if inside.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<usize> {
        let (fx, fy) = (
            (x - self.origin_m[0]) / self.cell_m,
            (y - self.origin_m[1]) / self.cell_m,
        );
        if !(fx >= 0.0 && fy >= 0.0) {
            return None; // also NaN
        }
        let (ix, iy) = (fx as usize, fy as usize);
        (ix < self.nx && iy < self.ny).then_some(iy * self.nx + ix)
    }

    /// Centre of cell `i`, m.
    pub fn centre(&self, i: usize) -> [f64; 2] {
        let (ix, iy) = (i % self.nx.max(1), i / self.nx.max(1));
        [
            self.origin_m[0] + (ix as f64 + 0.5) * self.cell_m,
            self.origin_m[1] + (iy as f64 + 0.5) * self.cell_m,
        ]
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.count.len()
    }

    /// True without cells.
    pub fn is_empty(&self) -> bool {
        self.count.is_empty()
    }

    /// Bins one point; a point outside the grid or with a non-finite height is ignored. Returns whether it
    /// was binned.
    pub fn insert(&mut self, x: f64, y: f64, z: f64) -> bool {
        let Some(i) = self.cell_of(x, y).filter(|_| z.is_finite()) else {
            return false;
        };
        self.count[i] += 1;
        self.sum_z[i] += z;
        self.min_z[i] = self.min_z[i].min(z);
        self.max_z[i] = self.max_z[i].max(z);
        true
    }

    /// Points binned into cell `i`.
    pub fn count(&self, i: usize) -> u32 {
        self.count.get(i).copied().unwrap_or(0)
    }

    /// Cell `i`'s height by `rule`, `None` when no point fell in it.
    pub fn height(&self, i: usize, rule: CellRule) -> Option<f64> {
        let n = *self.count.get(i)?;
        (n > 0).then(|| match rule {
            CellRule::Lowest => self.min_z[i],
            CellRule::Highest => self.max_z[i],
            CellRule::Mean => self.sum_z[i] / f64::from(n),
        })
    }

    /// Every cell's height by `rule` (`None`: unobserved), row-major.
    pub fn heights(&self, rule: CellRule) -> Vec<Option<f64>> {
        (0..self.len()).map(|i| self.height(i, rule)).collect()
    }

    /// Adds `other`'s points (same layout) to this grid's.
    pub fn merge(&mut self, other: &HeightGrid) {
        if other.len() != self.len() {
            return;
        }
        for i in 0..self.len() {
            self.count[i] += other.count[i];
            self.sum_z[i] += other.sum_z[i];
            self.min_z[i] = self.min_z[i].min(other.min_z[i]);
            self.max_z[i] = self.max_z[i].max(other.max_z[i]);
        }
    }
}

/// Fills the unobserved cells of a `nx`-wide map among `mask`'s cells from their observed neighbours, ring by
/// ring (each pass gives a cell with observed 8-neighbours their mean: the seed's padding), at most `passes`
/// times. Returns the filled map; cells no pass reached stay `None`.
pub fn pad(heights: &[Option<f64>], nx: usize, mask: &[bool], passes: usize) -> Vec<Option<f64>> {
    let mut out = heights.to_vec();
    let ny = heights.len() / nx.max(1);
    for _ in 0..passes {
        let before = out.clone();
        let mut changed = false;
        for (i, cell) in out.iter_mut().enumerate() {
            if cell.is_some() || !mask.get(i).copied().unwrap_or(false) {
                continue;
            }
            let (sum, n) = neighbours(i, nx, ny, 1)
                .filter_map(|j| before[j])
                .fold((0.0, 0usize), |(s, n), h| (s + h, n + 1));
            if n > 0 {
                *cell = Some(sum / n as f64);
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    out
}

/// Fills the unobserved cells of a `nx`-wide map among `mask`'s cells by extrapolating the observed surface
/// around each: the least-squares plane through the observed cells of the smallest window of radius
/// `radius` cells or more that holds at least six of them not on one line, evaluated at the cell and kept
/// between `floor_m` (or the window's lowest cell, if lower) and the window's highest cell. Cells no window
/// reaches stay `None`.
///
/// The seed's padding ([`pad`]) carries the edge of the observed region flat into the hidden one, which
/// runs high wherever the hidden cells are the low ones: a load sloping down into a corner the walls
/// shadow, a heap's far foot. A plane follows the slope there and is exact on any planar surface; the
/// clamp keeps it from climbing past a crest it cannot see over.
pub fn pad_by_planes(
    heights: &[Option<f64>],
    nx: usize,
    mask: &[bool],
    radius: usize,
    floor_m: f64,
) -> Vec<Option<f64>> {
    let ny = heights.len() / nx.max(1);
    let max_radius = nx.max(ny);
    (0..heights.len())
        .map(|i| {
            if heights[i].is_some() || !mask.get(i).copied().unwrap_or(false) {
                return heights[i];
            }
            (radius.max(1)..=max_radius).find_map(|r| plane_at(heights, nx, ny, i, r, floor_m))
        })
        .collect()
}

/// The clamped plane of [`pad_by_planes`] at cell `i` from the observed cells within `r` of it.
fn plane_at(
    heights: &[Option<f64>],
    nx: usize,
    ny: usize,
    i: usize,
    r: usize,
    floor_m: f64,
) -> Option<f64> {
    let (ix, iy) = ((i % nx) as i64, (i / nx) as i64);
    // Normal equations of z = a + b·dx + c·dy in offsets from the cell (a is the value at the cell).
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut rhs = nalgebra::Vector3::<f64>::zeros();
    let (mut n, mut lo, mut hi) = (0usize, f64::INFINITY, f64::NEG_INFINITY);
    for j in neighbours(i, nx, ny, r) {
        let Some(z) = heights[j] else { continue };
        let v = nalgebra::Vector3::new(
            1.0,
            (j % nx) as f64 - ix as f64,
            (j / nx) as f64 - iy as f64,
        );
        m += v * v.transpose();
        rhs += v * z;
        n += 1;
        lo = lo.min(z);
        hi = hi.max(z);
    }
    // With integer offsets the determinant is at least 1 unless the cells are on one line.
    if n < 6 || m.determinant() < 0.5 {
        return None;
    }
    let a = (m.try_inverse()? * rhs)[0];
    Some(a.clamp(lo.min(floor_m), hi))
}

/// The box convolution of radius `r` cells over the observed cells of a `nx`-wide map: each observed cell
/// becomes the mean of the observed cells of its `(2r+1)²` window ([OPERA] §2.3.3 "smoothed via
/// convolution"; unobserved cells stay unobserved).
pub fn smoothed(heights: &[Option<f64>], nx: usize, r: usize) -> Vec<Option<f64>> {
    let ny = heights.len() / nx.max(1);
    (0..heights.len())
        .map(|i| {
            heights[i]?;
            let (sum, n) = neighbours(i, nx, ny, r)
                .chain(std::iter::once(i))
                .filter_map(|j| heights[j])
                .fold((0.0, 0usize), |(s, n), h| (s + h, n + 1));
            Some(sum / n as f64)
        })
        .collect()
}

/// One view's map of a `nx`-wide grid less the edge of what it saw: each observed cell with an unobserved
/// 4-neighbour becomes unobserved. There the view's rays graze a crest or pass a wall's rim, so the cell is
/// seen only in part, and on a load falling away from the sensor the part seen is the higher one: such
/// cells read 2–10 cm high (a ray grazing a convex crest lies above the surface on both sides of the point
/// it touches, so range noise only lifts its returns). Cells on the grid's border count only their
/// neighbours inside it. A vessel's cells along its walls, inside the wall margin where no point is binned,
/// count as unobserved too: the ring next to them is where a load falls away into the far wall, seen
/// grazing (on the third-party loading bag, keeping that ring read truckB 0.3 % higher). Fusing views, the
/// trimmed cells are left to the views that see them squarely, or filled like hidden ones.
pub fn without_view_edges(heights: &[Option<f64>], nx: usize) -> Vec<Option<f64>> {
    let nx = nx.max(1);
    let ny = heights.len() / nx;
    let hidden = |x: usize, y: usize| heights[y * nx + x].is_none();
    (0..heights.len())
        .map(|i| {
            let (x, y) = (i % nx, i / nx);
            let edge = (x > 0 && hidden(x - 1, y))
                || (x + 1 < nx && hidden(x + 1, y))
                || (y > 0 && hidden(x, y - 1))
                || (y + 1 < ny && hidden(x, y + 1));
            heights[i].filter(|_| !edge)
        })
        .collect()
}

/// The cells of the `(2r+1)²` window around `i` (without `i`) inside an `nx × ny` grid.
pub(super) fn neighbours(i: usize, nx: usize, ny: usize, r: usize) -> impl Iterator<Item = usize> {
    let (ix, iy) = ((i % nx.max(1)) as i64, (i / nx.max(1)) as i64);
    let r = r as i64;
    (-r..=r)
        .flat_map(move |dy| (-r..=r).map(move |dx| (dx, dy)))
        .filter(|&(dx, dy)| dx != 0 || dy != 0)
        .map(move |(dx, dy)| (ix + dx, iy + dy))
        .filter(move |&(x, y)| x >= 0 && y >= 0 && (x as usize) < nx && (y as usize) < ny)
        .map(move |(x, y)| y as usize * nx + x as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cell_keeps_its_lowest_highest_and_mean() {
        let mut g = HeightGrid::covering(0.0, 1.0, 0.0, 1.0, 0.5);
        assert_eq!((g.nx, g.ny), (2, 2));
        for z in [1.0, 2.0, 6.0] {
            assert!(g.insert(0.7, 0.2, z));
        }
        assert!(!g.insert(1.2, 0.2, 1.0), "outside");
        assert!(!g.insert(0.2, 0.2, f64::NAN), "no height");
        let i = g.cell_of(0.7, 0.2).expect("inside");
        assert_eq!(i, 1);
        assert_eq!(g.height(i, CellRule::Lowest), Some(1.0));
        assert_eq!(g.height(i, CellRule::Highest), Some(6.0));
        assert_eq!(g.height(i, CellRule::Mean), Some(3.0));
        assert_eq!(g.height(0, CellRule::Mean), None);
        assert_eq!(g.centre(1), [0.75, 0.25]);
    }

    #[test]
    fn padding_grows_from_observed_cells_and_smoothing_averages_the_window() {
        // 3 × 3 with only the centre observed: one pass fills the ring with it.
        let mut h = vec![None; 9];
        h[4] = Some(2.0);
        let padded = pad(&h, 3, &[true; 9], 5);
        assert!(padded.iter().all(|v| *v == Some(2.0)));
        // A mask keeps cells out.
        let mut mask = [true; 9];
        mask[0] = false;
        assert_eq!(pad(&h, 3, &mask, 5)[0], None);
        // A single spike is spread over its window.
        let mut flat = vec![Some(0.0); 9];
        flat[4] = Some(9.0);
        let s = smoothed(&flat, 3, 1);
        assert_eq!(s[4], Some(1.0));
        assert_eq!(s[0], Some(9.0 / 4.0), "a corner's window has four cells");
    }

    #[test]
    fn planes_extrapolate_a_slope_and_stop_at_the_crest_and_the_floor() {
        // 8 × 4 cells of z = 0.1·x + 0.05·y, the first three columns unobserved: filled exactly.
        let (nx, ny) = (8, 4);
        let plane = |i: usize| 0.1 * (i % nx) as f64 + 0.05 * (i / nx) as f64;
        let h: Vec<Option<f64>> = (0..nx * ny)
            .map(|i| (i % nx >= 3).then(|| plane(i)))
            .collect();
        let mask = vec![true; nx * ny];
        let filled = pad_by_planes(&h, nx, &mask, 2, 0.0);
        for (i, v) in filled.iter().enumerate() {
            assert!(v.is_some_and(|v| (v - plane(i)).abs() < 1e-9), "{i}: {v:?}");
        }
        // Falling toward the hidden side below the floor: held at the floor.
        let down: Vec<Option<f64>> = h.iter().map(|v| v.map(|z| z - 0.28)).collect();
        let filled = pad_by_planes(&down, nx, &mask, 2, 0.0);
        assert_eq!(filled[0], Some(0.0));
        assert!(
            filled[3 * nx + 2].is_some_and(|v| (v - 0.07).abs() < 1e-9),
            "above the floor: the plane"
        );
        // Rising toward a crest it cannot see over: held at the window's highest cell.
        let up: Vec<Option<f64>> = (0..nx * ny)
            .map(|i| (i % nx < 5).then(|| plane(i)))
            .collect();
        let filled = pad_by_planes(&up, nx, &mask, 2, 0.0);
        let highest = (0..nx * ny)
            .filter(|&i| i % nx < 5)
            .map(plane)
            .fold(0.0, f64::max);
        assert!(filled
            .iter()
            .all(|v| v.is_some_and(|v| v <= highest + 1e-12)));
        // Masked cells and maps without six observed cells stay unfilled.
        assert_eq!(
            pad_by_planes(&h, nx, &vec![false; nx * ny], 2, 0.0)[0],
            None
        );
        let few: Vec<Option<f64>> = (0..nx * ny).map(|i| (i < 5).then_some(1.0)).collect();
        assert_eq!(pad_by_planes(&few, nx, &mask, 2, 0.0)[20], None);
    }

    #[test]
    fn a_views_edge_cells_are_dropped_and_its_inside_and_the_grids_border_kept() {
        // 5 × 4, observed but for the cell (3, 1) and the last row: the four cells around the hole and the
        // row above the unobserved one are the view's edge; the grid's own border is not an edge.
        let (nx, ny) = (5, 4);
        let h: Vec<Option<f64>> = (0..nx * ny)
            .map(|i| (i != nx + 3 && i / nx < 3).then_some(1.0))
            .collect();
        let t = without_view_edges(&h, nx);
        let kept: Vec<usize> = (0..nx * ny).filter(|&i| t[i].is_some()).collect();
        assert_eq!(kept, vec![0, 1, 2, 4, 5, 6], "{t:?}");
        assert_eq!(without_view_edges(&[Some(2.0); 6], 3), vec![Some(2.0); 6]);
    }
}
