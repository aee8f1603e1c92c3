//! A GNSS receiver: fixes of the antenna's true position with horizontal/vertical noise and occasional
//! outliers (multipath), reported as WGS84 geodetic coordinates like `sensor_msgs/NavSatFix`.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use sitetwin_core::geodesy::Geodetic;

/// The site frame's documented origin: ENU at this point (near Tokyo Station by default).
pub const DEFAULT_SITE_ORIGIN: Geodetic = Geodetic {
    lat_deg: 35.681_236,
    lon_deg: 139.767_125,
    height_m: 40.0,
};

/// Receiver model. Defaults: 10 Hz, σ 2 cm horizontal / 3 cm vertical, 0.5 % outliers of up to 1.5 m.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GnssModel {
    /// Fix rate, Hz.
    pub rate_hz: f64,
    /// Horizontal noise per axis (1σ), m.
    pub sigma_horizontal_m: f64,
    /// Vertical noise (1σ), m.
    pub sigma_vertical_m: f64,
    /// Probability that a fix is an outlier.
    pub outlier_probability: f64,
    /// Largest outlier offset per axis, m.
    pub outlier_m: f64,
    /// Heading noise of a dual-antenna receiver (1σ), degrees; 0 for a single antenna (no heading).
    /// Machine-control kits on excavators carry two antennas 1–2 m apart: 0.1–0.2°.
    pub heading_sigma_deg: f64,
}

impl Default for GnssModel {
    fn default() -> Self {
        Self {
            rate_hz: 10.0,
            sigma_horizontal_m: 0.02,
            sigma_vertical_m: 0.03,
            outlier_probability: 0.005,
            outlier_m: 1.5,
            heading_sigma_deg: 0.1,
        }
    }
}

/// One fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GnssFix {
    /// Time of the fix, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Reported position.
    pub position: Geodetic,
    /// The receiver's stated 1σ horizontal and vertical accuracy, m (outliers do not know they are).
    pub sigma_m: [f64; 2],
    /// Ground truth: whether this fix is an outlier.
    pub is_outlier: bool,
    /// Dual-antenna heading: yaw of the machine's x axis, rad from east counter-clockwise.
    pub heading_rad: Option<f64>,
    /// Its 1σ, rad.
    pub heading_sigma_rad: f64,
}

impl GnssModel {
    /// A fix of the true antenna position `site_m` (site ENU frame at `origin`).
    pub fn measure<R: Rng>(
        &self,
        frame: &sitetwin_core::crs::SiteFrame,
        site_m: &Vector3<f64>,
        stamp_ns: i64,
        rng: &mut R,
    ) -> GnssFix {
        let draw = |sigma: f64, rng: &mut R| {
            Normal::new(0.0, sigma.max(0.0)).map_or(0.0, |n| n.sample(rng))
        };
        let mut error = Vector3::new(
            draw(self.sigma_horizontal_m, rng),
            draw(self.sigma_horizontal_m, rng),
            draw(self.sigma_vertical_m, rng),
        );
        let is_outlier = rng.random::<f64>() < self.outlier_probability;
        if is_outlier {
            let mut offset = || rng.random_range(-1.0..=1.0) * self.outlier_m;
            error += Vector3::new(offset(), offset(), offset());
        }
        GnssFix {
            stamp_ns,
            // Outside the projection's domain there is no fix: NaN, which a receiver's consumer drops.
            position: frame
                .geodetic_from_site(&(site_m + error))
                .unwrap_or(Geodetic {
                    lat_deg: f64::NAN,
                    lon_deg: f64::NAN,
                    height_m: f64::NAN,
                }),
            sigma_m: [self.sigma_horizontal_m, self.sigma_vertical_m],
            is_outlier,
            heading_rad: None,
            heading_sigma_rad: 0.0,
        }
    }

    /// Adds the dual-antenna heading of a machine whose true yaw is `yaw_rad` to `fix` (nothing
    /// for a single antenna).
    pub fn measure_heading<R: Rng>(&self, fix: &mut GnssFix, yaw_rad: f64, rng: &mut R) {
        if self.heading_sigma_deg <= 0.0 {
            return;
        }
        let sigma_rad = self.heading_sigma_deg.to_radians();
        let noise = Normal::new(0.0, sigma_rad).map_or(0.0, |n| n.sample(rng));
        let yaw = yaw_rad + noise;
        fix.heading_rad = Some(yaw.sin().atan2(yaw.cos()));
        fix.heading_sigma_rad = sigma_rad;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use sitetwin_core::geodesy::site_from_geodetic;

    #[test]
    fn errors_have_the_configured_spread_and_outlier_rate() {
        let model = GnssModel {
            outlier_probability: 0.02,
            ..GnssModel::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let truth = Vector3::new(120.0, -40.0, 3.0);
        let (mut sx, mut sz, mut clean, mut outliers) = (0.0, 0.0, 0usize, 0usize);
        let n = 20_000;
        for i in 0..n {
            let frame = sitetwin_core::crs::SiteFrame::Enu(DEFAULT_SITE_ORIGIN);
            let fix = model.measure(&frame, &truth, i, &mut rng);
            let e = site_from_geodetic(&DEFAULT_SITE_ORIGIN, &fix.position) - truth;
            if fix.is_outlier {
                outliers += 1;
                continue;
            }
            clean += 1;
            sx += e.x * e.x;
            sz += e.z * e.z;
        }
        let (rms_x, rms_z) = ((sx / clean as f64).sqrt(), (sz / clean as f64).sqrt());
        assert!((rms_x - 0.02).abs() < 0.002, "horizontal σ {rms_x}");
        assert!((rms_z - 0.03).abs() < 0.003, "vertical σ {rms_z}");
        let rate = outliers as f64 / n as f64;
        assert!((rate - 0.02).abs() < 0.005, "outlier rate {rate}");
    }
}
