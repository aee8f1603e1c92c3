//! The site's control points: survey marks known in the site grid (total station, `survey_noise_m`)
//! and occupied by a GNSS rover (a few minutes' RTK average, [`CONTROL_GNSS_SIGMA_M`]), what a surveyor
//! takes to a site calibration (`sitetwin calibrate-site`).

use super::World;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use sitetwin_core::geodesy::Geodetic;

/// 1σ of a control point's GNSS occupation, horizontal and vertical, m (an averaged RTK fix).
pub const CONTROL_GNSS_SIGMA_M: [f64; 2] = [0.008, 0.015];

/// One survey mark as both instruments measured it.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlPointObservation {
    /// The mark's name (`CP1`, …).
    pub id: String,
    /// The GNSS occupation, WGS 84 with ellipsoidal height.
    pub gnss: Geodetic,
    /// Its surveyed easting, northing and orthometric height in the site grid (the site frame plus
    /// `[site_crs]`'s origin), m.
    pub grid_m: [f64; 3],
    /// Where the mark truly is, site frame, m.
    pub true_site_m: [f64; 3],
}

impl World {
    /// Five marks on the ground — four near the terrain's corners, one off-centre — as the site's
    /// surveyor measured them, drawn from the seed (the same every time). None when the site's frame
    /// does not build.
    pub fn control_points(&self) -> Option<Vec<ControlPointObservation>> {
        let config = self.config();
        let frame = config.site_frame().ok()?;
        let origin = config.site_crs.map_or([0.0; 3], |c| c.origin_m());
        let mut rng =
            rand_chacha::ChaCha8Rng::seed_from_u64(config.seed ^ 0xc0_u64.rotate_left(48));
        let draw = |sigma: f64, rng: &mut rand_chacha::ChaCha8Rng| {
            Normal::new(0.0, sigma.max(0.0)).map_or(0.0, |n| n.sample(rng))
        };
        let r = 0.4 * config.terrain.extent_m / 2.0;
        let marks = [(-r, -r), (r, -r), (r, r), (-r, r), (0.3 * r, 0.1 * r)];
        marks
            .iter()
            .enumerate()
            .map(|(k, &(x, y))| {
                let truth = Vector3::new(x, y, self.terrain().height_at(x, y));
                let [sh, sv] = CONTROL_GNSS_SIGMA_M;
                let occupied = truth
                    + Vector3::new(draw(sh, &mut rng), draw(sh, &mut rng), draw(sv, &mut rng));
                let gnss = frame.geodetic_from_site(&occupied).ok()?;
                let survey = config.survey_noise_m;
                let grid_m = [0, 1, 2].map(|i| truth[i] + origin[i] + draw(survey, &mut rng));
                Some(ControlPointObservation {
                    id: format!("CP{}", k + 1),
                    gnss,
                    grid_m,
                    true_site_m: [truth.x, truth.y, truth.z],
                })
            })
            .collect()
    }
}
