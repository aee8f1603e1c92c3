//! Site calibration — what Trimble and Leica call localisation: from control points known both as GNSS
//! measures them (WGS 84, here already in a horizontal plane: ENU at an origin, or a projection) and in
//! the site's grid (a surveyor's easting, northing and orthometric height), the horizontal similarity and
//! the vertical shift that map one onto the other, with each point's residual.
//!
//! Horizontal: the least-squares similarity `g = a·m + b` in complex numbers (`a = s·e^{iθ}`: scale and
//! rotation), the closed form of Horn (1987) / Umeyama (1991) in 2D: `a = Σ (g−ḡ)·conj(m−m̄) / Σ |m−m̄|²`,
//! `b = ḡ − a·m̄`. Vertical: the mean of `H − h`, the site's geoid separation plus any datum offset. Three
//! points are the least that check themselves (two fix a similarity exactly).

use nalgebra::Vector2;

/// One control point: as measured (`measured_m`: horizontal x, y and ellipsoidal height) and in the grid
/// (`grid_m`: easting, northing, height).
#[derive(Debug, Clone, PartialEq)]
pub struct ControlPoint {
    /// The point's name.
    pub id: String,
    /// As measured: x, y in the measurement plane, m, and the ellipsoidal height, m.
    pub measured_m: [f64; 3],
    /// In the site grid: easting, northing, height, m.
    pub grid_m: [f64; 3],
}

/// The calibration: `grid = scale · R(rotation) · measured + translation`, `height = h + vertical_offset`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteCalibration {
    /// Horizontal scale (1 + the grid's scale factor error, a few hundred ppm at most on a real site).
    pub scale: f64,
    /// Rotation from the measurement plane to the grid, rad (counter-clockwise).
    pub rotation_rad: f64,
    /// Horizontal translation, m.
    pub translation_m: [f64; 2],
    /// Grid height minus measured height, m.
    pub vertical_offset_m: f64,
}

impl SiteCalibration {
    /// A measured position in the grid.
    pub fn apply(&self, measured_m: [f64; 3]) -> [f64; 3] {
        let (s, c) = self.rotation_rad.sin_cos();
        let [x, y, h] = measured_m;
        [
            self.scale * (c * x - s * y) + self.translation_m[0],
            self.scale * (s * x + c * y) + self.translation_m[1],
            h + self.vertical_offset_m,
        ]
    }
}

impl SiteCalibration {
    /// The measured position of a grid position (the inverse of [`SiteCalibration::apply`]).
    pub fn invert(&self, grid_m: [f64; 3]) -> [f64; 3] {
        let (s, c) = self.rotation_rad.sin_cos();
        let (x, y) = (
            (grid_m[0] - self.translation_m[0]) / self.scale,
            (grid_m[1] - self.translation_m[1]) / self.scale,
        );
        [
            c * x + s * y,
            -s * x + c * y,
            grid_m[2] - self.vertical_offset_m,
        ]
    }
}

/// `[site_calibration]` of a site file, as `sitetwin calibrate-site` writes it: the calibration and the
/// plane its measured positions are in — the grid of `epsg`, or east-north at `origin` (exactly one).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteCalibrationTable {
    /// The measurement plane: the grid of this EPSG code …
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epsg: Option<u32>,
    /// Horizontal scale.
    pub scale: f64,
    /// Rotation from the measurement plane to the grid, rad (counter-clockwise).
    pub rotation_rad: f64,
    /// Horizontal translation, m.
    pub translation_m: [f64; 2],
    /// Grid height minus measured (ellipsoidal) height, m.
    pub vertical_offset_m: f64,
    /// … or east-north at this origin (WGS 84).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<crate::geodesy::Geodetic>,
}

impl SiteCalibrationTable {
    /// The table of `calibration` in the plane of `epsg` or `origin`.
    pub fn new(
        calibration: SiteCalibration,
        epsg: Option<u32>,
        origin: Option<crate::geodesy::Geodetic>,
    ) -> Self {
        Self {
            epsg,
            scale: calibration.scale,
            rotation_rad: calibration.rotation_rad,
            translation_m: calibration.translation_m,
            vertical_offset_m: calibration.vertical_offset_m,
            origin,
        }
    }

    /// The similarity and vertical offset.
    pub fn calibration(&self) -> SiteCalibration {
        SiteCalibration {
            scale: self.scale,
            rotation_rad: self.rotation_rad,
            translation_m: self.translation_m,
            vertical_offset_m: self.vertical_offset_m,
        }
    }
}

/// A control point's misfit after the calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Residual {
    /// The point.
    pub id: String,
    /// Horizontal distance from its grid position, m.
    pub horizontal_m: f64,
    /// Height difference (calibrated − grid), m.
    pub vertical_m: f64,
}

/// Why no calibration was made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// Fewer than three points.
    #[error(
        "{0} control points: a calibration needs at least 3 (two fix it exactly, with no check)"
    )]
    TooFew(usize),
    /// The points do not span the plane (all at one place).
    #[error("the control points' measured positions coincide: no rotation or scale can be found")]
    Degenerate,
    /// A value is not finite.
    #[error("control point {0} has a coordinate that is not a finite number")]
    NotFinite(String),
    /// A residual beyond its bound.
    #[error(
        "control point {id} is {residual_m:.3} m off {what} after the calibration (the bound is {bound_m} m): \
         a mis-measured or mistyped point? (residuals: {all})"
    )]
    Residual {
        /// The worst point.
        id: String,
        /// Its residual, m.
        residual_m: f64,
        /// `horizontally` or `vertically`.
        what: &'static str,
        /// The bound, m.
        bound_m: f64,
        /// Every point's residuals, for the message.
        all: String,
    },
}

/// Solves the calibration of `points` and every point's residual, refusing one whose worst
/// horizontal residual exceeds `max_horizontal_m` or vertical residual `max_vertical_m`.
pub fn calibrate(
    points: &[ControlPoint],
    max_horizontal_m: f64,
    max_vertical_m: f64,
) -> Result<(SiteCalibration, Vec<Residual>), CalibrationError> {
    if points.len() < 3 {
        return Err(CalibrationError::TooFew(points.len()));
    }
    if let Some(p) = points
        .iter()
        .find(|p| !p.measured_m.iter().chain(&p.grid_m).all(|v| v.is_finite()))
    {
        return Err(CalibrationError::NotFinite(p.id.clone()));
    }
    let n = points.len() as f64;
    let m = |p: &ControlPoint| Vector2::new(p.measured_m[0], p.measured_m[1]);
    let g = |p: &ControlPoint| Vector2::new(p.grid_m[0], p.grid_m[1]);
    let m_mean = points.iter().map(m).sum::<Vector2<f64>>() / n;
    let g_mean = points.iter().map(g).sum::<Vector2<f64>>() / n;
    // a = Σ (g − ḡ)·conj(m − m̄) / Σ |m − m̄|², with complex numbers as (re, im).
    let (mut re, mut im, mut norm) = (0.0, 0.0, 0.0);
    for p in points {
        let (dm, dg) = (m(p) - m_mean, g(p) - g_mean);
        re += dg.x * dm.x + dg.y * dm.y;
        im += dg.y * dm.x - dg.x * dm.y;
        norm += dm.norm_squared();
    }
    if norm < 1e-12 {
        return Err(CalibrationError::Degenerate);
    }
    let (a_re, a_im) = (re / norm, im / norm);
    let scale = a_re.hypot(a_im);
    let rotation_rad = a_im.atan2(a_re);
    let translation = g_mean
        - Vector2::new(
            a_re * m_mean.x - a_im * m_mean.y,
            a_im * m_mean.x + a_re * m_mean.y,
        );
    let vertical_offset_m = points
        .iter()
        .map(|p| p.grid_m[2] - p.measured_m[2])
        .sum::<f64>()
        / n;
    let calibration = SiteCalibration {
        scale,
        rotation_rad,
        translation_m: [translation.x, translation.y],
        vertical_offset_m,
    };
    let residuals: Vec<Residual> = points
        .iter()
        .map(|p| {
            let c = calibration.apply(p.measured_m);
            Residual {
                id: p.id.clone(),
                horizontal_m: (c[0] - p.grid_m[0]).hypot(c[1] - p.grid_m[1]),
                vertical_m: c[2] - p.grid_m[2],
            }
        })
        .collect();
    let all = || {
        residuals
            .iter()
            .map(|r| format!("{} {:.3}/{:+.3} m", r.id, r.horizontal_m, r.vertical_m))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let worst = |key: fn(&Residual) -> f64| {
        residuals
            .iter()
            .max_by(|a, b| key(a).total_cmp(&key(b)))
            .map(|r| (r.id.clone(), key(r)))
    };
    for (what, bound_m, key) in [
        (
            "horizontally",
            max_horizontal_m,
            (|r: &Residual| r.horizontal_m) as fn(&Residual) -> f64,
        ),
        ("vertically", max_vertical_m, |r: &Residual| {
            r.vertical_m.abs()
        }),
    ] {
        if let Some((id, residual_m)) = worst(key).filter(|(_, v)| *v > bound_m) {
            return Err(CalibrationError::Residual {
                id,
                residual_m,
                what,
                bound_m,
                all: all(),
            });
        }
    }
    Ok((calibration, residuals))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Control points of a 400 m site in a plane rotated, scaled and shifted from the grid by `truth`,
    /// with ±`noise_m` (deterministic) on each measured coordinate.
    fn points(truth: &SiteCalibration, noise_m: f64) -> Vec<ControlPoint> {
        let grid = [
            [502_310.0, 3_951_220.0, 36.2],
            [502_705.5, 3_951_260.0, 38.9],
            [502_690.0, 3_951_610.0, 41.0],
            [502_290.0, 3_951_590.0, 37.7],
            [502_500.0, 3_951_400.0, 39.3],
            [502_410.0, 3_951_300.0, 36.8],
        ];
        let (s, c) = truth.rotation_rad.sin_cos();
        grid.iter()
            .enumerate()
            .map(|(k, g)| {
                // Invert the truth: measured = R⁻¹ (g − t) / s.
                let (x, y) = (g[0] - truth.translation_m[0], g[1] - truth.translation_m[1]);
                let wobble = |j: usize| noise_m * ((k * 3 + j) as f64 * 1.7).sin();
                ControlPoint {
                    id: format!("CP{}", k + 1),
                    measured_m: [
                        (c * x + s * y) / truth.scale + wobble(0),
                        (-s * x + c * y) / truth.scale + wobble(1),
                        g[2] - truth.vertical_offset_m + wobble(2),
                    ],
                    grid_m: *g,
                }
            })
            .collect()
    }

    const TRUTH: SiteCalibration = SiteCalibration {
        scale: 0.999_6, // a UTM grid's scale factor at its central meridian
        rotation_rad: 0.012,
        translation_m: [502_480.0, 3_951_410.0],
        vertical_offset_m: -36.7, // a geoid separation
    };

    #[test]
    fn a_known_transform_is_recovered_from_noisy_control_points() {
        let (cal, residuals) = calibrate(&points(&TRUTH, 0.005), 0.03, 0.03).expect("calibrates");
        assert!((cal.scale - TRUTH.scale).abs() < 3e-5, "{cal:?}");
        assert!(
            (cal.rotation_rad - TRUTH.rotation_rad).abs() < 3e-5,
            "{cal:?}"
        );
        assert!(
            (cal.vertical_offset_m - TRUTH.vertical_offset_m).abs() < 0.005,
            "{cal:?}"
        );
        // The calibrated grid position of the site's centre is within a centimetre of the truth's.
        let centre = [0.0, 0.0, 0.0];
        let (got, want) = (cal.apply(centre), TRUTH.apply(centre));
        assert!(
            (got[0] - want[0]).hypot(got[1] - want[1]) < 0.01,
            "{got:?} vs {want:?}"
        );
        assert_eq!(residuals.len(), 6);
        assert!(
            residuals
                .iter()
                .all(|r| r.horizontal_m < 0.012 && r.vertical_m.abs() < 0.01),
            "{residuals:?}"
        );
        // Exact points fit exactly.
        let (exact, res) = calibrate(&points(&TRUTH, 0.0), 1e-6, 1e-6).expect("exact");
        assert!((exact.translation_m[0] - TRUTH.translation_m[0]).abs() < 1e-6);
        assert!(res.iter().all(|r| r.horizontal_m < 1e-6));
    }

    #[test]
    fn a_mistyped_point_is_refused_by_name() {
        let mut pts = points(&TRUTH, 0.005);
        pts[3].grid_m[1] += 0.5; // a northing mistyped by half a metre
        let e = calibrate(&pts, 0.03, 0.05).expect_err("refused");
        let text = e.to_string();
        assert!(
            text.contains("horizontally") && text.contains("CP"),
            "{text}"
        );
        let mut pts = points(&TRUTH, 0.0);
        pts[1].grid_m[2] += 0.2;
        assert!(calibrate(&pts, 0.03, 0.05).is_err_and(|e| e.to_string().contains("vertically")));
        assert_eq!(
            calibrate(&pts[..2], 0.03, 0.05).map(drop),
            Err(CalibrationError::TooFew(2))
        );
        let same: Vec<ControlPoint> = (0..3).map(|_| pts[0].clone()).collect();
        assert_eq!(
            calibrate(&same, 0.03, 0.05).map(drop),
            Err(CalibrationError::Degenerate)
        );
    }
}
