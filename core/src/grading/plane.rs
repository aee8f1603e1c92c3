//! A planar design and the per-cell rule (\[Molaei\] §2.3): the design's footprint is tiled with square cells;
//! a cell counts as graded when the surface lies within the tolerance of the design there.
//!
//! [`graded_cells`] judges the height a surface function gives at each cell's centre; the simulator's truth
//! passes it the ROI mean of the true terrain ([`roi_mean_of`], eq 8), the quantity the analysis estimates
//! from the map, so both can be compared cell by cell.

/// A planar design surface over an axis-aligned rectangle of the site frame:
/// `z(x, y) = z0_m + slope_x·(x − x_min_m) + slope_y·(y − y_min_m)`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignPlane {
    /// Design id.
    pub id: String,
    /// Footprint, site frame, m.
    pub x_min_m: f64,
    /// Footprint, site frame, m.
    pub x_max_m: f64,
    /// Footprint, site frame, m.
    pub y_min_m: f64,
    /// Footprint, site frame, m.
    pub y_max_m: f64,
    /// Design height at `(x_min_m, y_min_m)`, m.
    pub z0_m: f64,
    /// Slope along x (rise over run).
    pub slope_x: f64,
    /// Slope along y.
    pub slope_y: f64,
}

impl DesignPlane {
    /// A level design at `z_m` over the rectangle centred at `center_m` with edges `size_m` (x, y).
    pub fn level(id: &str, center_m: [f64; 2], size_m: [f64; 2], z_m: f64) -> Self {
        Self {
            id: id.to_string(),
            x_min_m: center_m[0] - 0.5 * size_m[0],
            x_max_m: center_m[0] + 0.5 * size_m[0],
            y_min_m: center_m[1] - 0.5 * size_m[1],
            y_max_m: center_m[1] + 0.5 * size_m[1],
            z0_m: z_m,
            slope_x: 0.0,
            slope_y: 0.0,
        }
    }

    /// Design height at a site position, m.
    pub fn height_at(&self, x_m: f64, y_m: f64) -> f64 {
        self.z0_m + self.slope_x * (x_m - self.x_min_m) + self.slope_y * (y_m - self.y_min_m)
    }

    /// Footprint area, m².
    pub fn area_m2(&self) -> f64 {
        (self.x_max_m - self.x_min_m).max(0.0) * (self.y_max_m - self.y_min_m).max(0.0)
    }
}

/// One cell of the design footprint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GradedCell {
    /// Cell centre, site frame, m.
    pub x_m: f64,
    /// Cell centre, site frame, m.
    pub y_m: f64,
    /// Surface minus design at the centre, m (NaN where the surface is unknown).
    pub deviation_m: f64,
    /// Within tolerance.
    pub valid: bool,
}

/// The mean of a continuous `surface` over the square of side `side_m` centred on `(x_m, y_m)`, by
/// `n × n` midpoint samples: \[Molaei\] eq 8's Z_actual, applied to a known surface (the simulator's truth)
/// rather than to the map. With a bilinear terrain of spacing `s`, midpoints `side_m / n ≤ s / 2` apart keep
/// the error below a millimetre for slopes under 1:1.
pub fn roi_mean_of(
    surface: impl Fn(f64, f64) -> f64,
    x_m: f64,
    y_m: f64,
    side_m: f64,
    n: u32,
) -> f64 {
    let n = n.max(1);
    let step = side_m / f64::from(n);
    let start = -0.5 * side_m + 0.5 * step;
    let mut sum = 0.0;
    for j in 0..n {
        for i in 0..n {
            sum += surface(
                x_m + start + step * f64::from(i),
                y_m + start + step * f64::from(j),
            );
        }
    }
    sum / f64::from(n * n)
}

/// Cells of `cell_m` covering the design's footprint (whole cells only), each judged by
/// `|surface(centre) − design(centre)| ≤ tolerance_m`. Unknown surface (NaN) is not graded.
pub fn graded_cells(
    design: &DesignPlane,
    cell_m: f64,
    tolerance_m: f64,
    surface_height_m: impl Fn(f64, f64) -> f64,
) -> Vec<GradedCell> {
    if cell_m.is_nan() || cell_m <= 0.0 {
        return Vec::new();
    }
    // Whole cells only; the small epsilon keeps 4.0 / 0.1 from rounding down to 39.
    let nx = ((design.x_max_m - design.x_min_m) / cell_m + 1e-9)
        .floor()
        .max(0.0) as usize;
    let ny = ((design.y_max_m - design.y_min_m) / cell_m + 1e-9)
        .floor()
        .max(0.0) as usize;
    let mut cells = Vec::with_capacity(nx * ny);
    for iy in 0..ny {
        for ix in 0..nx {
            let x = design.x_min_m + (ix as f64 + 0.5) * cell_m;
            let y = design.y_min_m + (iy as f64 + 0.5) * cell_m;
            let deviation_m = surface_height_m(x, y) - design.height_at(x, y);
            cells.push(GradedCell {
                x_m: x,
                y_m: y,
                deviation_m,
                valid: deviation_m.abs() <= tolerance_m,
            });
        }
    }
    cells
}

/// Graded area of `cells` of edge `cell_m`, m².
pub fn graded_area_m2(cells: &[GradedCell], cell_m: f64) -> f64 {
    cells.iter().filter(|c| c.valid).count() as f64 * cell_m * cell_m
}

#[cfg(test)]
mod tests {
    use super::*;

    /// \[Molaei\]'s target: 2 m × 4 m, design 0.5 m below a flat terrain at 0, slope 0.
    fn target() -> DesignPlane {
        DesignPlane::level("pad", [11.0, 0.0], [2.0, 4.0], -0.5)
    }

    #[test]
    fn untouched_ground_is_not_graded_and_a_finished_pad_is() {
        let d = target();
        let untouched = graded_cells(&d, 0.1, 0.1, |_, _| 0.0);
        assert_eq!(untouched.len(), 800);
        assert_eq!(graded_area_m2(&untouched, 0.1), 0.0);
        let finished = graded_cells(&d, 0.1, 0.1, |_, _| -0.5);
        assert!((graded_area_m2(&finished, 0.1) - d.area_m2()).abs() < 1e-9);
    }

    #[test]
    fn half_graded_pad_with_a_spill_and_an_overdig() {
        let d = target();
        // Left half at design, right half 20 cm high; a spill (+0.15) and an over-dig (−0.12) in the left half.
        let surface = |x: f64, y: f64| {
            let base = if x < 11.0 { -0.5 } else { -0.3 };
            let spill = if (10.2..10.4).contains(&x) && (0.0..0.2).contains(&y) {
                0.15
            } else {
                0.0
            };
            let overdig = if (10.6..10.8).contains(&x) && (-1.0..-0.8).contains(&y) {
                -0.12
            } else {
                0.0
            };
            base + spill + overdig
        };
        let cells = graded_cells(&d, 0.1, 0.1, surface);
        // 4 m² in the left half, minus 4 spilled and 4 over-dug cells of 0.01 m².
        assert!((graded_area_m2(&cells, 0.1) - (4.0 - 0.08)).abs() < 1e-9);
    }

    #[test]
    fn tolerance_bounds_and_slopes_are_followed() {
        let sloped = DesignPlane {
            slope_x: 0.02,
            ..target()
        };
        let on_slope = graded_cells(&sloped, 0.1, 0.1, |x, y| sloped.height_at(x, y) + 0.0999);
        assert!(
            on_slope.iter().all(|c| c.valid),
            "just inside the tolerance counts"
        );
        let off = graded_cells(&sloped, 0.1, 0.1, |x, y| sloped.height_at(x, y) + 0.1001);
        assert!(off.iter().all(|c| !c.valid));
        let unknown = graded_cells(&sloped, 0.1, 0.1, |_, _| f64::NAN);
        assert_eq!(graded_area_m2(&unknown, 0.1), 0.0);
    }
}
