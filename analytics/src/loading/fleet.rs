//! The trucks' model as analytics uses it: the template (for the search), its exterior without the vessel's
//! inside (for presence checks), the vessel (O_d, floor, capacity) and how its points are binned.

use super::config::Trucks;
use super::LoadingError;
use sitetwin_core::loading::{VesselConfig, VesselModel};
use sitetwin_core::registration::template::{TemplateConfig, TemplateModel};
use sitetwin_core::PointCloud;
use std::path::Path;

/// Template points this far inside the vessel's walls, floor and rim are its inside (hidden by a load), m.
const VESSEL_INSIDE_M: f64 = 0.05;

/// The trucks' template and vessel, described once.
pub(super) struct Fleet {
    pub(super) trucks: Trucks,
    pub(super) template: TemplateModel,
    /// The template's points as read, for refining a found truck's pose ([`super::settle`]).
    pub(super) template_cloud: PointCloud,
    /// The template without the vessel's inside, which a load hides: for presence checks.
    pub(super) exterior: TemplateModel,
    pub(super) vessel: VesselModel,
    pub(super) vessel_config: VesselConfig,
}

pub(super) fn fleet(trucks: &Trucks, base_dir: &Path) -> Result<Fleet, LoadingError> {
    let path = base_dir.join(&trucks.template);
    let cloud = sitetwin_formats::read_cloud(&path).map_err(|source| LoadingError::Template {
        path: path.clone(),
        source,
    })?;
    let template = TemplateModel::new(&cloud.cloud.xyz, &TemplateConfig::default())
        .map_err(|e| LoadingError::Trucks(format!("template {}: {e}", path.display())))?;
    let vessel = VesselModel::new(
        trucks.vessel_corners_m,
        trucks.floor_z_m,
        trucks.rated_volume_m3,
    )
    .map_err(|e| LoadingError::Trucks(e.to_string()))?;
    let rim_z = trucks
        .vessel_corners_m
        .iter()
        .map(|c| c[2])
        .fold(f64::MIN, f64::max);
    let outside: Vec<[f32; 3]> = cloud
        .cloud
        .xyz
        .iter()
        .filter(|p| {
            let (x, y, z) = (f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            let inside = within_outline(&trucks.vessel_corners_m, x, y, -VESSEL_INSIDE_M)
                && z > trucks.floor_z_m - VESSEL_INSIDE_M
                && z < rim_z + VESSEL_INSIDE_M;
            !inside
        })
        .copied()
        .collect();
    let exterior = TemplateModel::new(&outside, &TemplateConfig::default()).map_err(|e| {
        LoadingError::Trucks(format!(
            "template {} without the vessel's inside: {e}",
            path.display()
        ))
    })?;
    if !(trucks.complete_at.is_finite() && trucks.complete_at > 0.0) {
        return Err(LoadingError::Trucks(format!(
            "complete_at must be positive, got {}",
            trucks.complete_at
        )));
    }
    tracing::info!(template = %path.display(), points = template.points().len(), "truck template loaded");
    Ok(Fleet {
        trucks: trucks.clone(),
        template,
        template_cloud: PointCloud::from_xyz(cloud.cloud.xyz.clone()),
        exterior,
        vessel,
        // Points within 10 cm of the walls are left out (a registration a few centimetres off puts the inner
        // walls' faces inside the outline), and nothing more than 0.6 m above the rim is load (heaped loads
        // stand at most ~0.5 m above it; a bucket held over the vessel, higher, is not).
        vessel_config: VesselConfig {
            wall_margin_m: 0.1,
            max_above_rim_m: 0.6,
            ..VesselConfig::default()
        },
    })
}

/// True when `(x, y)` is inside the convex quadrilateral `corners` grown by `margin_m`.
pub(super) fn within_outline(corners: &[[f64; 3]; 4], x: f64, y: f64, margin_m: f64) -> bool {
    let c: [f64; 2] = [
        corners.iter().map(|p| p[0]).sum::<f64>() / 4.0,
        corners.iter().map(|p| p[1]).sum::<f64>() / 4.0,
    ];
    (0..4).all(|k| {
        let (a, b) = (corners[k], corners[(k + 1) % 4]);
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let len = ex.hypot(ey).max(1e-9);
        // Signed distance of the point from the edge, positive on the centre's side.
        let side = |px: f64, py: f64| (ex * (py - a[1]) - ey * (px - a[0])) / len;
        let s = side(c[0], c[1]).signum();
        s * side(x, y) >= -margin_m
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_outline_test_grows_by_the_margin_whatever_the_corner_order() {
        let ccw = [
            [0.0, 0.0, 2.0],
            [3.0, 0.0, 2.0],
            [3.0, 2.0, 2.0],
            [0.0, 2.0, 2.0],
        ];
        let mut cw = ccw;
        cw.reverse();
        for corners in [ccw, cw] {
            assert!(within_outline(&corners, 1.5, 1.0, 0.0));
            assert!(!within_outline(&corners, 3.5, 1.0, 0.0));
            assert!(within_outline(&corners, 3.5, 1.0, 0.6));
            assert!(!within_outline(&corners, 1.5, -0.7, 0.6));
        }
    }
}
