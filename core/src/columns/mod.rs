//! Concrete column progress from a point cloud (\[Photogrammetry\] §4.3): each column of the BIM model, its
//! offset shells, the cloud's alignment to the model, the points confined to each column, and the as-built
//! height.
//!
//! - [`ColumnModel`]: one vertical column as designed — the centre of its base, the yaw of its section, the
//!   section and the design height — and the column frame it defines (origin at the base centre, `x` along
//!   the section's width, `z` up).
//! - [`shells`]: Algorithm 1, the internal and external surfaces offset from the faces.
//! - [`align`]: Algorithm 2, the cloud-to-BIM alignment of a column area, with its residual.
//! - [`confine`]: Algorithm 3, P0 (between the surfaces), P1 (inside the internal one), Pn (outside).
//! - [`height`]: Algorithm 4, the 10 mm density scan with the seed's stopping rule, and a variant robust to
//!   sparse, noisy shells and to formwork hiding the newest lift.
//! - [`progress`]: the planned height at a time, the delay, and the status against thresholds.

pub mod align;
pub mod confine;
pub mod height;
pub mod progress;
pub mod shells;
#[cfg(test)]
mod test_support;
#[cfg(test)]
mod tests;
pub mod track;

pub use align::{align_column_area, Alignment, AlignmentConfig};
pub use confine::{confine, Confinement, Zone};
pub use height::{height_robust, height_seed, seen, HeightConfig, HeightEstimate, HeightMethod};
pub use progress::{
    delay_days, planned_height_m, status, ColumnStatus, PlannedLift, StatusThresholds,
};
pub use shells::{offset_shells, Shells, Solid};
pub use track::{fuse_height, HeightTrack};

use nalgebra::{Point3, Vector3};

/// A column's cross-section, centred on its axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Section {
    /// A rectangle: `width_m` along the column frame's `x`, `depth_m` along its `y`.
    Rect {
        /// Extent along the column's `x`, m.
        width_m: f64,
        /// Extent along the column's `y`, m.
        depth_m: f64,
    },
    /// A circle.
    Round {
        /// Diameter, m.
        diameter_m: f64,
    },
}

impl Section {
    /// Cross-sectional area A, m² (W·L, or πr²).
    pub fn area_m2(&self) -> f64 {
        match *self {
            Section::Rect { width_m, depth_m } => width_m * depth_m,
            Section::Round { diameter_m } => std::f64::consts::PI * 0.25 * diameter_m * diameter_m,
        }
    }

    /// Half extents along the column's `x` and `y` (the radius twice for a circle), m.
    pub fn half_extents_m(&self) -> [f64; 2] {
        match *self {
            Section::Rect { width_m, depth_m } => [0.5 * width_m, 0.5 * depth_m],
            Section::Round { diameter_m } => [0.5 * diameter_m; 2],
        }
    }
}

/// One vertical column as the BIM model designs it.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnModel {
    /// Id on the drawings (IFC Name or Tag).
    pub id: String,
    /// IFC GlobalId (empty when the column list has none).
    pub global_id: String,
    /// Centre of the base, site frame, m.
    pub base_site_m: [f64; 3],
    /// Rotation of the section about site `z`: the direction of its width axis, rad from site `x`.
    pub yaw_rad: f64,
    /// Cross-section.
    pub section: Section,
    /// Height when finished, m.
    pub design_height_m: f64,
}

impl ColumnModel {
    /// A point of the site frame in the column frame (origin at the base centre, `x` along the width).
    pub fn column_from_site(&self, p: &Point3<f64>) -> Point3<f64> {
        let [bx, by, bz] = self.base_site_m;
        let (s, c) = self.yaw_rad.sin_cos();
        let (dx, dy) = (p.x - bx, p.y - by);
        Point3::new(c * dx + s * dy, -s * dx + c * dy, p.z - bz)
    }

    /// A point of the column frame in the site frame.
    pub fn site_from_column(&self, p: &Point3<f64>) -> Point3<f64> {
        let [bx, by, bz] = self.base_site_m;
        let (s, c) = self.yaw_rad.sin_cos();
        Point3::new(bx + c * p.x - s * p.y, by + s * p.x + c * p.y, bz + p.z)
    }

    /// A direction of the column frame in the site frame.
    pub fn site_direction(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let (s, c) = self.yaw_rad.sin_cos();
        Vector3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
    }

    /// Volume of concrete at `height_m` (V = H·A), m³.
    pub fn volume_m3(&self, height_m: f64) -> f64 {
        height_m.max(0.0) * self.section.area_m2()
    }

    /// Horizontal radius that contains the section, m.
    pub fn bounding_radius_m(&self) -> f64 {
        let [hx, hy] = self.section.half_extents_m();
        hx.hypot(hy)
    }
}
