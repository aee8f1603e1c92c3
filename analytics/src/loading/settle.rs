//! The found truck's pose, refined once it stands.
//!
//! The search ([`super::stand::Detector`]) registers the template on the stand view of the last
//! `window_s`, which holds the truck still rolling in, and on 10 cm voxels (FPFH and point-to-point ICP):
//! its pose can sit several centimetres high or low. The volume is measured from the vessel floor of that
//! pose, and 1 cm of height is 1 % of a 6 m³ load on a 7.6 m² floor; on the loading demo the searched
//! poses read the empty vessels at −0.15, +0.22 and −0.74 m³ (−2, +3 and −10 cm). So once the truck has
//! stood for `window_s`, the template's own points are aligned once more by GICP (Segal, Haehnel & Thrun
//! 2009, eq. 2: plane-to-plane, on 5 cm voxels, pairs within 10 cm and then 5 cm) to the clouds captured
//! since the arrival, from the searched pose; the vessel floor, the rims and the cab roof hold its height,
//! roll and pitch. On the third-party loading bag this brings the height from 5–12 mm off to within 1 mm.

use sitetwin_core::registration::gicp;
use sitetwin_core::registration::refine::pose_change;
use sitetwin_core::registration::IcpConfig;
use sitetwin_core::{Iso3, PointCloud};

/// Voxel of both clouds, m.
const VOXEL_M: f64 = 0.05;
/// Template points farther than this from the view take no part, m: the searched pose is within a few
/// centimetres, and a load already in the vessel (carry-back) stays out of the floor's pairs.
const MAX_CORRESPONDENCE_M: f64 = 0.1;
/// A refinement that moves the truck farther than this is refused (it slid along something else), m.
const MAX_SHIFT_M: f64 = 0.3;
/// …or turns it more than this, rad.
const MAX_TURN_RAD: f64 = 0.05;
/// Fewest view points for a refinement.
const MIN_VIEW_POINTS: usize = 500;

/// Why the searched pose was kept.
#[derive(Debug, thiserror::Error)]
pub(super) enum SettleError {
    /// Too little of the truck was seen since the arrival.
    #[error("{0} points since the arrival, {MIN_VIEW_POINTS} needed")]
    TooFewPoints(usize),
    /// GICP could not run.
    #[error("GICP: {0}")]
    Registration(#[from] sitetwin_core::registration::RegistrationError),
    /// GICP moved the truck too far to be a refinement.
    #[error("GICP moved the truck {shift_m:.3} m and {turn_rad:.4} rad")]
    TooFar {
        /// Translation, m.
        shift_m: f64,
        /// Rotation, rad.
        turn_rad: f64,
    },
}

/// A refined pose and how far it moved from the searched one.
#[derive(Debug, Clone, Copy)]
pub(super) struct Settled {
    /// `site_from_truck`.
    pub(super) pose: Iso3,
    /// Translation from the searched pose, m.
    pub(super) shift_m: f64,
    /// Rotation from the searched pose, rad.
    pub(super) turn_rad: f64,
}

/// `site_from_truck` refined from `found` by GICP of the `template` against `view` (site-frame points of
/// the standing truck above the ground).
pub(super) fn settled_pose(
    template: &PointCloud,
    view: Vec<[f32; 3]>,
    found: &Iso3,
) -> Result<Settled, SettleError> {
    if view.len() < MIN_VIEW_POINTS {
        return Err(SettleError::TooFewPoints(view.len()));
    }
    let config = IcpConfig {
        voxel_m: VOXEL_M,
        max_correspondence_m: MAX_CORRESPONDENCE_M,
        ..IcpConfig::gicp()
    };
    // At the correspondence distance, then at half of it: a thin wall's hidden face, 8 cm behind the seen
    // one, stops pulling (as the search's own ICP does).
    let view = PointCloud::from_xyz(view);
    let coarse = gicp::align(template, &view, *found, &config)?;
    let fine = IcpConfig {
        max_correspondence_m: 0.5 * MAX_CORRESPONDENCE_M,
        ..config
    };
    let result = gicp::align(template, &view, coarse.target_from_source, &fine)?;
    let pose = result.target_from_source;
    let (shift_m, turn_rad) = pose_change(found, &pose);
    if shift_m > MAX_SHIFT_M || turn_rad > MAX_TURN_RAD {
        return Err(SettleError::TooFar { shift_m, turn_rad });
    }
    Ok(Settled {
        pose,
        shift_m,
        turn_rad,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use sitetwin_core::registration::rng::SplitMix64;

    /// Points every 4 cm on the faces of box `lo`–`hi` whose outward normal has `keep(normal)`.
    fn faces(lo: [f64; 3], hi: [f64; 3], keep: impl Fn([f64; 3]) -> bool) -> Vec<[f64; 3]> {
        let mut out = Vec::new();
        for axis in 0..3 {
            for (side, value) in [(-1.0, lo[axis]), (1.0, hi[axis])] {
                let mut n = [0.0; 3];
                n[axis] = side;
                if !keep(n) {
                    continue;
                }
                let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
                let steps = |k: usize| ((hi[k] - lo[k]) / 0.04).ceil() as usize;
                for i in 0..=steps(a) {
                    for j in 0..=steps(b) {
                        let mut p = [0.0; 3];
                        p[axis] = value;
                        p[a] = (lo[a] + 0.04 * i as f64).min(hi[a]);
                        p[b] = (lo[b] + 0.04 * j as f64).min(hi[b]);
                        out.push(p);
                    }
                }
            }
        }
        out
    }

    /// A truck of boxes (chassis, cab, vessel floor and walls), faces kept by `keep`.
    fn truck(keep: impl Fn([f64; 3]) -> bool + Copy) -> Vec<[f64; 3]> {
        [
            ([-3.6, -1.2, 0.55], [2.6, 1.2, 1.25]),
            ([1.3, -1.2, 1.25], [2.6, 1.2, 3.1]),
            ([-3.6, -1.25, 1.25], [1.1, 1.25, 1.33]),
            ([-3.6, -1.25, 1.25], [-3.52, 1.25, 2.35]),
            ([1.02, -1.25, 1.25], [1.1, 1.25, 2.35]),
            ([-3.6, -1.25, 1.25], [1.1, -1.17, 2.35]),
            ([-3.6, 1.17, 1.25], [1.1, 1.25, 2.35]),
        ]
        .iter()
        .flat_map(|(lo, hi)| faces(*lo, *hi, keep))
        .collect()
    }

    #[test]
    fn a_searched_pose_centimetres_high_and_tilted_is_brought_to_the_standing_truck() {
        let template: Vec<[f32; 3]> = truck(|_| true)
            .iter()
            .map(|p| p.map(|v| v as f32))
            .collect();
        let site_from_truck = Iso3::from_parts(
            Translation3::new(12.0, -4.0, 0.2),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.35),
        );
        // The masts see the top faces, the right side and the back, with 1 cm of noise.
        let mut rng = SplitMix64::new(7);
        let mut noise = || (rng.below(2001) as f64 / 1000.0 - 1.0) * 0.017;
        let view: Vec<[f32; 3]> = truck(|n| n[2] > 0.5 || n[1] < -0.5 || n[0] < -0.5)
            .iter()
            .map(|p| {
                let q = site_from_truck * nalgebra::Point3::new(p[0], p[1], p[2]);
                [q.x + noise(), q.y + noise(), q.z + noise()].map(|v| v as f32)
            })
            .collect();
        let found = site_from_truck
            * Iso3::from_parts(
                Translation3::new(0.03, -0.02, 0.06),
                UnitQuaternion::from_euler_angles(0.008, -0.006, 0.01),
            );
        let refined = settled_pose(&PointCloud::from_xyz(template), view, &found)
            .expect("refined")
            .pose;
        let (shift_m, turn_rad) = pose_change(&site_from_truck, &refined);
        let dz_m = (refined.translation.z - site_from_truck.translation.z).abs();
        assert!(dz_m < 0.003, "height off by {dz_m:.4} m");
        assert!(
            shift_m < 0.01 && turn_rad < 0.002_f64,
            "{shift_m:.4} m, {turn_rad:.5} rad"
        );
        // Too few points to refine on: the searched pose stays.
        assert!(matches!(
            settled_pose(
                &PointCloud::from_xyz(vec![[0.0; 3]; 10]),
                vec![[0.0; 3]; 10],
                &found
            ),
            Err(SettleError::TooFewPoints(10))
        ));
    }
}
