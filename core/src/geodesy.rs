//! WGS84 geodesy: geodetic ⇄ ECEF ⇄ a site's local East-North-Up frame.
//!
//! A site frame is ENU at a documented origin (latitude, longitude, ellipsoidal height): x east, y north,
//! z up, metres. GNSS fixes (`sensor_msgs/NavSatFix`) convert into it with [`site_from_geodetic`].

use nalgebra::{Matrix3, Vector3};

/// WGS84 semi-major axis, m.
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// A geodetic position on WGS84.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Geodetic {
    /// Latitude, degrees north.
    pub lat_deg: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
    /// Height above the ellipsoid, m.
    pub height_m: f64,
}

fn e2() -> f64 {
    WGS84_F * (2.0 - WGS84_F)
}

/// Geodetic → Earth-centred Earth-fixed, m.
pub fn ecef_from_geodetic(g: &Geodetic) -> Vector3<f64> {
    let (lat, lon) = (g.lat_deg.to_radians(), g.lon_deg.to_radians());
    let n = WGS84_A_M / (1.0 - e2() * lat.sin().powi(2)).sqrt();
    Vector3::new(
        (n + g.height_m) * lat.cos() * lon.cos(),
        (n + g.height_m) * lat.cos() * lon.sin(),
        (n * (1.0 - e2()) + g.height_m) * lat.sin(),
    )
}

/// ECEF → geodetic by fixed-point iteration on latitude (converges to < 1e-12 rad in a few steps away
/// from the Earth's centre).
pub fn geodetic_from_ecef(p: &Vector3<f64>) -> Geodetic {
    let lon = p.y.atan2(p.x);
    let r = p.x.hypot(p.y);
    let mut lat = p.z.atan2(r * (1.0 - e2()));
    let mut height = 0.0;
    for _ in 0..10 {
        let n = WGS84_A_M / (1.0 - e2() * lat.sin().powi(2)).sqrt();
        height = if lat.cos().abs() > 1e-9 {
            r / lat.cos() - n
        } else {
            p.z.abs() - n * (1.0 - e2())
        };
        lat = p.z.atan2(r * (1.0 - e2() * n / (n + height)));
    }
    Geodetic {
        lat_deg: lat.to_degrees(),
        lon_deg: lon.to_degrees(),
        height_m: height,
    }
}

/// Rotation taking ECEF vectors into ENU at `origin`.
fn enu_from_ecef(origin: &Geodetic) -> Matrix3<f64> {
    let (lat, lon) = (origin.lat_deg.to_radians(), origin.lon_deg.to_radians());
    let (sl, cl, so, co) = (lat.sin(), lat.cos(), lon.sin(), lon.cos());
    Matrix3::new(-so, co, 0.0, -sl * co, -sl * so, cl, cl * co, cl * so, sl)
}

/// A geodetic position in the site's ENU frame at `origin`, m.
pub fn site_from_geodetic(origin: &Geodetic, g: &Geodetic) -> Vector3<f64> {
    enu_from_ecef(origin) * (ecef_from_geodetic(g) - ecef_from_geodetic(origin))
}

/// A site ENU position back to geodetic.
pub fn geodetic_from_site(origin: &Geodetic, site_m: &Vector3<f64>) -> Geodetic {
    geodetic_from_ecef(&(ecef_from_geodetic(origin) + enu_from_ecef(origin).transpose() * site_m))
}

#[cfg(test)]
mod tests {
    use super::*;

    const ORIGIN: Geodetic = Geodetic {
        lat_deg: 35.681_2,
        lon_deg: 139.767_1,
        height_m: 40.0,
    };

    #[test]
    fn equator_and_pole_land_on_the_ellipsoid_axes() {
        let p = ecef_from_geodetic(&Geodetic {
            lat_deg: 0.0,
            lon_deg: 0.0,
            height_m: 0.0,
        });
        assert!((p - Vector3::new(WGS84_A_M, 0.0, 0.0)).norm() < 1e-6);
        let b = WGS84_A_M * (1.0 - WGS84_F);
        let pole = ecef_from_geodetic(&Geodetic {
            lat_deg: 90.0,
            lon_deg: 0.0,
            height_m: 0.0,
        });
        assert!((pole.z - b).abs() < 1e-6 && pole.x.abs() < 1e-6);
    }

    #[test]
    fn site_round_trip_is_sub_millimetre_over_a_site() {
        for (e, n, u) in [
            (0.0, 0.0, 0.0),
            (500.0, -300.0, 12.0),
            (-2_000.0, 1_500.0, -5.0),
        ] {
            let site = Vector3::new(e, n, u);
            let back = site_from_geodetic(&ORIGIN, &geodetic_from_site(&ORIGIN, &site));
            assert!((back - site).norm() < 1e-6, "{site:?} → {back:?}");
        }
    }

    #[test]
    fn enu_axes_point_east_north_and_up() {
        // 1e-5° of longitude east is ≈ 0.904 m at 35.68° N; of latitude north ≈ 1.109 m.
        let east = site_from_geodetic(
            &ORIGIN,
            &Geodetic {
                lon_deg: ORIGIN.lon_deg + 1e-5,
                ..ORIGIN
            },
        );
        let north = site_from_geodetic(
            &ORIGIN,
            &Geodetic {
                lat_deg: ORIGIN.lat_deg + 1e-5,
                ..ORIGIN
            },
        );
        let up = site_from_geodetic(
            &ORIGIN,
            &Geodetic {
                height_m: ORIGIN.height_m + 2.0,
                ..ORIGIN
            },
        );
        assert!(
            (east.x - 0.9046).abs() < 2e-3 && east.y.abs() < 1e-4,
            "{east:?}"
        );
        assert!(
            (north.y - 1.1092).abs() < 2e-3 && north.x.abs() < 1e-6,
            "{north:?}"
        );
        assert!((up - Vector3::new(0.0, 0.0, 2.0)).norm() < 1e-6);
    }
}
