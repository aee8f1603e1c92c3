//! The vessel of a found truck ([OPERA] §2.3.3, Figs 9–10): its outline O_c = T·O_d, the points inside it on
//! a grid in the vessel's own frame, the loading point and the loaded volume.
//!
//! The vessel frame has its origin at the first rim corner, x along the first edge, y toward the last
//! corner, z up the template's z; heights are above the template's vessel floor, so a truck standing on a
//! slope (T tilted) is measured along its own floor. Points are taken into the template frame by T⁻¹, so
//! tilt and heading are handled once.
//!
//! Loading point: the seed's map — the **highest** point per cell, padded (unobserved cells from their
//! neighbours) and smoothed by convolution — and its lowest cell, among cells at least
//! [`VesselConfig::loading_margin_m`] from the walls (a bucket cannot empty into the corner against a wall).
//!
//! Volume: Σ over the vessel's cells of (surface − floor) × cell area. The surface of a cell is the **mean**
//! of its points, not the highest: the highest of n returns with σ range noise sits about σ·E[max of n]
//! above the surface (2–3 cm at σ 2 cm, 3–5 % of a 6 m³ load over a 7.6 m² vessel), while the mean is
//! unbiased. Points far above their cell's lowest point in the same scan (a bucket waiting over the load)
//! are left out. Cells no point reached are filled by extrapolating the observed surface around them (a
//! local plane, [`super::height_grid::pad_by_planes`]; the seed pads them from their neighbours, which runs
//! high where the walls shadow a load sloping into a corner) and their share reported; the confidence is
//! the observed share of the vessel's area.

use super::height_grid::{pad, pad_by_planes, smoothed, HeightGrid};
use crate::Iso3;
use nalgebra::{Point3, Vector3};

/// Why a vessel model cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VesselError {
    /// The corners do not form a rectangle.
    #[error("vessel corners must form a rectangle (in order around the rim): {0}")]
    NotARectangle(String),
    /// A setting is out of range.
    #[error("vessel setting {0} is out of range")]
    Setting(&'static str),
}

/// How the vessel is measured.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VesselConfig {
    /// Grid cell, m (default 0.1).
    pub cell_m: f64,
    /// Points closer than this to the outline are left out (the walls' inner faces and rims), m (default 0.05).
    pub wall_margin_m: f64,
    /// Points higher than this above the rim are not load (a bucket, falling soil), m (default 1.2).
    pub max_above_rim_m: f64,
    /// Points lower than this below the floor are not in the vessel (the chassis under an overhanging wall,
    /// seen just past the outline), m (default 0.12: six times a 2 cm range noise seen at 40°).
    pub max_below_floor_m: f64,
    /// Points more than this above the lowest point of their cell in the same scan are not load but
    /// something over it (the bucket waiting above a full truck, the arm, falling soil), m (default 0.3: a
    /// 10 cm cell on a 40° slope spans 12 cm, plus 6σ of a 2 cm range noise).
    pub max_above_lowest_m: f64,
    /// The loading point keeps this far from the walls, m (default 0.5).
    pub loading_margin_m: f64,
    /// Half-width of the smoothing window of the loading-point map, cells (default 1).
    pub smooth_cells: usize,
}

impl Default for VesselConfig {
    fn default() -> Self {
        Self {
            cell_m: 0.1,
            wall_margin_m: 0.05,
            max_above_rim_m: 1.2,
            max_below_floor_m: 0.12,
            max_above_lowest_m: 0.3,
            loading_margin_m: 0.5,
            smooth_cells: 1,
        }
    }
}

/// A truck model's vessel in its template frame: the four rim corners O_d (in order around the rim), the
/// floor height and the rated volume.
#[derive(Debug, Clone, PartialEq)]
pub struct VesselModel {
    /// `template_from_vessel`: origin at a corner of the first edge on the floor, x along that edge, y across
    /// the vessel, z up.
    template_from_vessel: Iso3,
    /// Inner length (corner 0 → 1), m.
    pub length_m: f64,
    /// Inner width, m.
    pub width_m: f64,
    /// Rim height above the floor, m.
    pub depth_m: f64,
    /// Rated volume, m³.
    pub rated_volume_m3: f64,
    /// Rim corners, template frame, m.
    pub corners_m: [[f64; 3]; 4],
}

impl VesselModel {
    /// The vessel of `corners_m` (template frame, the inner rim, in order around it) with its floor at
    /// `floor_z_m` (template z).
    pub fn new(
        corners_m: [[f64; 3]; 4],
        floor_z_m: f64,
        rated_volume_m3: f64,
    ) -> Result<Self, VesselError> {
        let c = corners_m.map(|p| Point3::new(p[0], p[1], p[2]));
        let x = c[1] - c[0];
        let y = c[3] - c[0];
        let (length_m, width_m) = (x.xy().norm(), y.xy().norm());
        if length_m < 0.1 || width_m < 0.1 {
            return Err(VesselError::NotARectangle(format!(
                "edges {length_m:.3} m and {width_m:.3} m"
            )));
        }
        let square = x.xy().normalize().dot(&y.xy().normalize()).abs();
        let closing = ((c[2] - c[1]) - y).xy().norm();
        if square > 0.05 || closing > 0.05 * width_m.max(length_m) {
            return Err(VesselError::NotARectangle(format!(
                "corner angle off by {:.1}°, far corner off by {closing:.3} m",
                square.asin().to_degrees()
            )));
        }
        let rim_z = corners_m.iter().map(|p| p[2]).sum::<f64>() / 4.0;
        let valid = rim_z > floor_z_m && rated_volume_m3 > 0.0; // false for NaN too
        if !valid {
            return Err(VesselError::Setting(
                "floor_z_m below the rim, rated_volume_m3 > 0",
            ));
        }
        // Counter-clockwise from above: origin at corner 0, x toward corner 1. Clockwise: origin at corner 1,
        // x toward corner 0, so corner 2 is at +y. Either way z is the template's up.
        let ccw = x.x * y.y - x.y * y.x > 0.0;
        let (origin, toward) = if ccw { (c[0], c[1]) } else { (c[1], c[0]) };
        let x_axis = Vector3::new(toward.x - origin.x, toward.y - origin.y, 0.0).normalize();
        let z_axis = Vector3::z();
        let y_axis = z_axis.cross(&x_axis);
        let rotation = nalgebra::UnitQuaternion::from_rotation_matrix(
            &nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[
                x_axis, y_axis, z_axis,
            ])),
        );
        let template_from_vessel = Iso3::from_parts(
            nalgebra::Translation3::new(origin.x, origin.y, floor_z_m),
            rotation,
        );
        Ok(Self {
            template_from_vessel,
            length_m,
            width_m,
            depth_m: rim_z - floor_z_m,
            rated_volume_m3,
            corners_m,
        })
    }

    /// `site_from_vessel` for a truck found at `site_from_template` (T).
    pub fn site_from_vessel(&self, site_from_template: &Iso3) -> Iso3 {
        site_from_template * self.template_from_vessel
    }

    /// The rim corners in the site frame, O_c = T·O_d.
    pub fn site_corners(&self, site_from_template: &Iso3) -> [[f64; 3]; 4] {
        self.corners_m.map(|p| {
            let q = site_from_template * Point3::new(p[0], p[1], p[2]);
            [q.x, q.y, q.z]
        })
    }

    /// An empty grid over the vessel floor.
    pub fn grid(&self, config: &VesselConfig) -> HeightGrid {
        HeightGrid::covering(0.0, self.length_m, 0.0, self.width_m, config.cell_m)
    }

    /// Bins the site-frame points of one scan that fall inside the vessel (away from its walls, below the
    /// load's ceiling, at most [`VesselConfig::max_above_lowest_m`] above their cell's lowest point) into
    /// `grid`, heights above the floor. Returns the points binned.
    ///
    /// The last rule keeps what hangs over the load out of the cells' means: a bucket waiting above a full
    /// truck is in every scan of every mast, so the survey's median over scans cannot vote it out, and in
    /// a cell where a mast sees both the load and the bucket the mean would mix them.
    pub fn bin(
        &self,
        grid: &mut HeightGrid,
        site_from_vessel: &Iso3,
        site_xyz: &[[f32; 3]],
        config: &VesselConfig,
    ) -> usize {
        let m = config.wall_margin_m;
        let ceiling = self.depth_m + config.max_above_rim_m;
        let floor = -config.max_below_floor_m;
        let vessel_from_site = site_from_vessel.inverse();
        let inside: Vec<(usize, Point3<f64>)> = site_xyz
            .iter()
            .map(|p| {
                vessel_from_site * Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
            })
            .filter(|q| {
                q.x > m
                    && q.x < self.length_m - m
                    && q.y > m
                    && q.y < self.width_m - m
                    && q.z > floor
                    && q.z < ceiling
            })
            .filter_map(|q| Some((grid.cell_of(q.x, q.y)?, q)))
            .collect();
        let mut lowest = vec![f64::INFINITY; grid.len()];
        for (i, q) in &inside {
            lowest[*i] = lowest[*i].min(q.z);
        }
        let mut n = 0;
        for (i, q) in &inside {
            if q.z <= lowest[*i] + config.max_above_lowest_m && grid.insert(q.x, q.y, q.z) {
                n += 1;
            }
        }
        n
    }

    /// The area of cell `i` of `grid` inside the vessel, m² (edge cells may be partial).
    pub fn cell_area_m2(&self, grid: &HeightGrid, i: usize) -> f64 {
        let (ix, iy) = ((i % grid.nx) as f64, (i / grid.nx) as f64);
        let c = grid.cell_m;
        let w = ((ix + 1.0) * c).min(self.length_m) - ix * c;
        let h = ((iy + 1.0) * c).min(self.width_m) - iy * c;
        w.max(0.0) * h.max(0.0)
    }
}

/// A volume estimate of a vessel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VolumeEstimate {
    /// Loaded volume, m³.
    pub volume_m3: f64,
    /// Share of the vessel's area whose cells were observed, 0–1 (the rest padded from neighbours).
    pub observed_share: f64,
    /// Share that neither observation nor padding reached (counted as empty), 0–1.
    pub unfilled_share: f64,
    /// Confidence, 0–1: the observed share.
    pub confidence: f64,
}

/// Window radius of the planes that fill a volume's unobserved cells ([`pad_by_planes`]), cells.
pub const PAD_PLANE_RADIUS: usize = 2;

/// The loaded volume over `grid`'s cells of `surface` (per cell the surface above the floor, e.g.
/// [`super::survey::VesselSurvey::surface`] or one grid's means): height times area, unobserved cells filled
/// by the local plane of the observed ones around them ([`pad_by_planes`], not below the floor), any left
/// by the seed's padding; `floor_offset_m` is added to the floor (an empty-vessel scan's correction of the
/// template's floor).
pub fn loaded_volume(
    model: &VesselModel,
    grid: &HeightGrid,
    surface: &[Option<f64>],
    floor_offset_m: f64,
) -> VolumeEstimate {
    let mask = vec![true; grid.len()];
    let planes = pad_by_planes(surface, grid.nx, &mask, PAD_PLANE_RADIUS, floor_offset_m);
    let padded = pad(&planes, grid.nx, &mask, grid.nx.max(grid.ny));
    let total: f64 = (0..grid.len()).map(|i| model.cell_area_m2(grid, i)).sum();
    let (mut volume, mut observed, mut unfilled) = (0.0, 0.0, 0.0);
    for i in 0..grid.len() {
        let a = model.cell_area_m2(grid, i);
        if surface.get(i).is_some_and(Option::is_some) {
            observed += a;
        }
        match padded.get(i).copied().flatten() {
            Some(h) => volume += (h - floor_offset_m) * a,
            None => unfilled += a,
        }
    }
    let share = |a: f64| if total > 0.0 { a / total } else { 0.0 };
    VolumeEstimate {
        volume_m3: volume,
        observed_share: share(observed),
        unfilled_share: share(unfilled),
        confidence: share(observed),
    }
}

/// The loading point over `grid`'s cells of `highest` (per cell the highest point above the floor, e.g.
/// [`super::survey::VesselSurvey::highest`]): the map padded and smoothed, its lowest cell at least
/// `loading_margin_m` from the walls; site frame (cell centre, at the map's height). `None` without an
/// observed cell there.
pub fn loading_point(
    model: &VesselModel,
    grid: &HeightGrid,
    highest: &[Option<f64>],
    site_from_vessel: &Iso3,
    config: &VesselConfig,
) -> Option<[f64; 3]> {
    let mask = vec![true; grid.len()];
    let padded = pad(highest, grid.nx, &mask, grid.nx.max(grid.ny));
    let map = smoothed(&padded, grid.nx, config.smooth_cells);
    let m = config.loading_margin_m;
    let (i, z) = (0..grid.len())
        .filter(|&i| {
            let [x, y] = grid.centre(i);
            x >= m && x <= model.length_m - m && y >= m && y <= model.width_m - m
        })
        .filter_map(|i| map[i].map(|z| (i, z)))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    let [x, y] = grid.centre(i);
    let p = site_from_vessel * Point3::new(x, y, z);
    Some([p.x, p.y, p.z])
}
