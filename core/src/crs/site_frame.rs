//! The site frame: how a WGS 84 position (a GNSS fix) becomes a site-frame position, and back.
//!
//! Three ways, by what the site file gives:
//! - nothing: east-north-up at the site origin (a tangent plane);
//! - `[site_crs]`: the projected grid of an EPSG code shifted by an origin, orthometric heights through a
//!   site-wide geoid separation;
//! - `[site_calibration]` (a localisation from control points, `core::localisation`): the measured
//!   position in its plane (a grid or ENU at an origin) carried by the calibration's similarity onto the
//!   site's grid — the surveyors' grid as the site's control network realises it — then shifted by
//!   `[site_crs]`'s origin when there is one. Its vertical offset takes the geoid separation's place.

use super::{CrsError, ProjectedCrs};
use crate::geodesy::{self, Geodetic};
use crate::localisation::{SiteCalibration, SiteCalibrationTable};
use nalgebra::Vector3;
use std::sync::Arc;

/// `[site_crs]`: the site frame as a projected grid shifted by an origin — x the grid's easting minus
/// `origin_easting_m`, y its northing minus `origin_northing_m`, z the orthometric height (ellipsoidal
/// minus `geoid_separation_m`) minus `origin_height_m` — so designs, surveys and exports use the
/// coordinates surveyors use (shifted by a round origin).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteCrs {
    /// The grid's EPSG code (e.g. 6677, JGD2011 zone IX; 32654, UTM 54N).
    pub epsg: u32,
    /// The site origin's easting in the grid, m.
    pub origin_easting_m: f64,
    /// The site origin's northing in the grid, m.
    pub origin_northing_m: f64,
    /// The site origin's orthometric height, m.
    #[serde(default)]
    pub origin_height_m: f64,
    /// Ellipsoidal minus orthometric height over the site (the geoid's height above the ellipsoid), m.
    #[serde(default)]
    pub geoid_separation_m: f64,
}

impl SiteCrs {
    /// The origin as (easting, northing, height), m.
    pub fn origin_m(&self) -> [f64; 3] {
        [
            self.origin_easting_m,
            self.origin_northing_m,
            self.origin_height_m,
        ]
    }
}

/// The site file's two tables that fix the site frame (`[site_crs]`, `[site_calibration]`), as every
/// service's config and the simulator's `--site-frame` file hold them.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SiteFrameTables {
    /// `[site_crs]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub site_crs: Option<SiteCrs>,
    /// `[site_calibration]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub site_calibration: Option<SiteCalibrationTable>,
}

impl SiteFrameTables {
    /// The frame these tables give, ENU at `enu_origin` without either.
    pub fn frame(&self, enu_origin: Geodetic) -> Result<SiteFrame, CrsError> {
        SiteFrame::new(
            self.site_crs.as_ref(),
            self.site_calibration.as_ref(),
            enu_origin,
        )
    }
}

/// The horizontal plane a calibration's measured positions are in.
#[derive(Debug, Clone)]
pub enum MeasurementPlane {
    /// East-north at this WGS 84 origin.
    Enu(Geodetic),
    /// A projected grid.
    Grid(Arc<ProjectedCrs>),
}

impl MeasurementPlane {
    /// The plane `[site_calibration]` names: the grid of its `epsg`, or ENU at its `origin` (exactly one).
    pub fn of(table: &SiteCalibrationTable) -> Result<Self, CrsError> {
        match (table.epsg, table.origin) {
            (Some(code), None) => Ok(Self::Grid(Arc::new(ProjectedCrs::from_epsg(code)?))),
            (None, Some(origin)) => Ok(Self::Enu(origin)),
            (e, o) => Err(CrsError::Definition {
                what: "[site_calibration]".into(),
                reason: format!(
                    "needs exactly one of epsg (the plane the control points were projected into) and \
                     origin (ENU); it has {}",
                    if e.is_some() && o.is_some() {
                        "both"
                    } else {
                        "neither"
                    }
                ),
            }),
        }
    }

    /// A WGS 84 position as measured in the plane: horizontal x, y and the ellipsoidal height, m.
    pub fn measured_from_geodetic(&self, g: &Geodetic) -> Result<[f64; 3], CrsError> {
        match self {
            Self::Enu(origin) => {
                let enu = geodesy::site_from_geodetic(origin, g);
                Ok([enu.x, enu.y, g.height_m])
            }
            Self::Grid(crs) => {
                let [e, n] = crs.grid_from_geodetic(g.lat_deg, g.lon_deg)?;
                Ok([e, n, g.height_m])
            }
        }
    }

    /// The WGS 84 position of a measured one.
    pub fn geodetic_from_measured(&self, m: [f64; 3]) -> Result<Geodetic, CrsError> {
        match self {
            // The point whose ENU x, y are m's and whose ellipsoidal height is m[2]: the ENU up
            // that gives that height, by fixed point (the earth's curvature moves it mm per 100 m).
            Self::Enu(origin) => {
                let mut up_m = m[2] - origin.height_m;
                let mut g = *origin;
                for _ in 0..4 {
                    g = geodesy::geodetic_from_site(origin, &Vector3::new(m[0], m[1], up_m));
                    up_m += m[2] - g.height_m;
                }
                Ok(g)
            }
            Self::Grid(crs) => {
                let [lat_deg, lon_deg] = crs.geodetic_from_grid(m[0], m[1])?;
                Ok(Geodetic {
                    lat_deg,
                    lon_deg,
                    height_m: m[2],
                })
            }
        }
    }
}

/// How WGS 84 positions become site-frame positions (see the module's three ways).
#[derive(Debug, Clone)]
pub enum SiteFrame {
    /// ENU at this WGS 84 origin.
    Enu(Geodetic),
    /// The grid of `crs` as `spec` shifts it.
    Grid {
        /// The projection.
        crs: Arc<ProjectedCrs>,
        /// Its origin and heights.
        spec: SiteCrs,
    },
    /// A site calibration onto the site grid, shifted by `origin_m`.
    Calibrated {
        /// Where the measured positions are taken.
        plane: MeasurementPlane,
        /// Measured → site grid.
        calibration: SiteCalibration,
        /// The site frame's origin in the site grid (`[site_crs]`'s, else zero), m.
        origin_m: [f64; 3],
    },
}

impl SiteFrame {
    /// The site frame of `site_crs` and `calibration`, or ENU at `enu_origin` without either.
    pub fn new(
        site_crs: Option<&SiteCrs>,
        calibration: Option<&SiteCalibrationTable>,
        enu_origin: Geodetic,
    ) -> Result<Self, CrsError> {
        Ok(match (site_crs, calibration) {
            (None, None) => Self::Enu(enu_origin),
            (Some(spec), None) => Self::Grid {
                crs: Arc::new(ProjectedCrs::from_epsg(spec.epsg)?),
                spec: *spec,
            },
            (spec, Some(table)) => {
                if let Some(spec) = spec {
                    ProjectedCrs::from_epsg(spec.epsg)?;
                }
                Self::Calibrated {
                    plane: MeasurementPlane::of(table)?,
                    calibration: table.calibration(),
                    origin_m: spec.map_or([0.0; 3], SiteCrs::origin_m),
                }
            }
        })
    }

    /// A WGS 84 position in the site frame, m.
    pub fn site_from_geodetic(&self, g: &Geodetic) -> Result<Vector3<f64>, CrsError> {
        match self {
            Self::Enu(origin) => Ok(geodesy::site_from_geodetic(origin, g)),
            Self::Grid { crs, spec } => {
                let [e, n] = crs.grid_from_geodetic(g.lat_deg, g.lon_deg)?;
                Ok(Vector3::new(
                    e - spec.origin_easting_m,
                    n - spec.origin_northing_m,
                    g.height_m - spec.geoid_separation_m - spec.origin_height_m,
                ))
            }
            Self::Calibrated {
                plane,
                calibration,
                origin_m,
            } => {
                let grid = calibration.apply(plane.measured_from_geodetic(g)?);
                Ok(Vector3::from(grid) - Vector3::from(*origin_m))
            }
        }
    }

    /// A site-frame position on WGS 84.
    pub fn geodetic_from_site(&self, site_m: &Vector3<f64>) -> Result<Geodetic, CrsError> {
        match self {
            Self::Enu(origin) => Ok(geodesy::geodetic_from_site(origin, site_m)),
            Self::Grid { crs, spec } => {
                let [lat_deg, lon_deg] = crs.geodetic_from_grid(
                    site_m.x + spec.origin_easting_m,
                    site_m.y + spec.origin_northing_m,
                )?;
                Ok(Geodetic {
                    lat_deg,
                    lon_deg,
                    height_m: site_m.z + spec.origin_height_m + spec.geoid_separation_m,
                })
            }
            Self::Calibrated {
                plane,
                calibration,
                origin_m,
            } => {
                let grid = site_m + Vector3::from(*origin_m);
                plane.geodetic_from_measured(calibration.invert([grid.x, grid.y, grid.z]))
            }
        }
    }

    /// The angle from local east-north-up to the site frame at `site_m`, rad (counter-clockwise): a yaw
    /// from east (a dual-antenna GNSS heading) plus this is the yaw in the site frame. Zero at an ENU
    /// frame's origin; a grid's meridian convergence plus a calibration's rotation elsewhere.
    pub fn site_yaw_from_enu_yaw_rad(&self, site_m: &Vector3<f64>) -> Result<f64, CrsError> {
        let here = self.geodetic_from_site(site_m)?;
        let north = geodesy::geodetic_from_site(&here, &Vector3::new(0.0, 10.0, 0.0));
        let v = self.site_from_geodetic(&north)? - self.site_from_geodetic(&here)?;
        let delta = v.y.atan2(v.x) - std::f64::consts::FRAC_PI_2;
        Ok(delta.sin().atan2(delta.cos()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NOWHERE: Geodetic = Geodetic {
        lat_deg: 0.0,
        lon_deg: 0.0,
        height_m: 0.0,
    };

    const TOKYO: Geodetic = Geodetic {
        lat_deg: 35.6812,
        lon_deg: 139.7671,
        height_m: 45.0,
    };

    fn zone9_spec() -> SiteCrs {
        SiteCrs {
            epsg: 6677,
            origin_easting_m: -8_000.0,
            origin_northing_m: -35_000.0,
            origin_height_m: 3.5,
            geoid_separation_m: 36.7,
        }
    }

    #[test]
    fn a_site_frame_in_a_grid_is_the_grid_shifted_by_its_origin() {
        let spec = zone9_spec();
        let frame = SiteFrame::new(Some(&spec), None, NOWHERE).expect("zone IX");
        let g = TOKYO;
        let p = frame.site_from_geodetic(&g).expect("projects");
        let zone9 = ProjectedCrs::from_epsg(6677).expect("zone IX");
        let [e, n] = zone9
            .grid_from_geodetic(g.lat_deg, g.lon_deg)
            .expect("projects");
        assert!((p.x - (e + 8_000.0)).abs() < 1e-9 && (p.y - (n + 35_000.0)).abs() < 1e-9);
        assert!((p.z - (45.0 - 36.7 - 3.5)).abs() < 1e-12);
        let back = frame.geodetic_from_site(&p).expect("inverts");
        assert!((back.lat_deg - g.lat_deg).abs() < 1e-10 && (back.height_m - 45.0).abs() < 1e-9);
        let bad = SiteCrs { epsg: 4326, ..spec };
        assert!(SiteFrame::new(Some(&bad), None, g).is_err());
    }

    fn calibration(epsg: Option<u32>, origin: Option<Geodetic>) -> SiteCalibrationTable {
        SiteCalibrationTable {
            epsg,
            origin,
            scale: 1.000_3,
            rotation_rad: 0.4_f64.to_radians(),
            translation_m: [120.0, -45.0],
            vertical_offset_m: -36.2,
        }
    }

    #[test]
    fn a_calibrated_frame_applies_the_similarity_then_the_origin_and_inverts() {
        let spec = zone9_spec();
        for table in [
            calibration(Some(6677), None),
            calibration(None, Some(TOKYO)),
        ] {
            let frame = SiteFrame::new(Some(&spec), Some(&table), NOWHERE).expect("frame");
            let plane = MeasurementPlane::of(&table).expect("plane");
            let g = Geodetic {
                lat_deg: TOKYO.lat_deg + 0.001,
                lon_deg: TOKYO.lon_deg - 0.0015,
                height_m: 51.0,
            };
            let p = frame.site_from_geodetic(&g).expect("maps");
            let grid = table
                .calibration()
                .apply(plane.measured_from_geodetic(&g).expect("plane"));
            for k in 0..3 {
                assert!((p[k] - (grid[k] - spec.origin_m()[k])).abs() < 1e-9, "{k}");
            }
            let back = frame.geodetic_from_site(&p).expect("inverts");
            let d = geodesy::site_from_geodetic(&g, &back);
            assert!(d.norm() < 1e-6, "round trip off by {d:?}");
            // A heading from east turns by the calibration's rotation plus the plane's convergence.
            let delta = frame.site_yaw_from_enu_yaw_rad(&p).expect("yaw");
            let plain = match table.epsg {
                Some(_) => SiteFrame::new(Some(&spec), None, NOWHERE).expect("grid"),
                None => SiteFrame::Enu(TOKYO),
            };
            let convergence = plain
                .site_yaw_from_enu_yaw_rad(&plain.site_from_geodetic(&g).expect("maps"))
                .expect("yaw");
            assert!(
                (delta - convergence - table.rotation_rad).abs() < 1e-6,
                "{delta} vs {convergence} + {}",
                table.rotation_rad
            );
        }
        let neither = calibration(None, None);
        assert!(SiteFrame::new(None, Some(&neither), NOWHERE).is_err());
        let both = calibration(Some(6677), Some(TOKYO));
        assert!(SiteFrame::new(None, Some(&both), NOWHERE).is_err());
    }

    #[test]
    fn a_grid_turns_headings_by_its_meridian_convergence() {
        // Transverse Mercator's convergence γ ≈ Δλ·sin φ (Snyder eq 8-17's first term): zone IX's
        // central meridian is 139°50′ E, Tokyo station 0.0829° west of it at 35.68° N: γ ≈ −0.0484°.
        let frame = SiteFrame::new(Some(&zone9_spec()), None, NOWHERE).expect("zone IX");
        let p = frame.site_from_geodetic(&TOKYO).expect("maps");
        let delta = frame.site_yaw_from_enu_yaw_rad(&p).expect("yaw");
        let expected = ((TOKYO.lon_deg - (139.0 + 50.0 / 60.0)).to_radians()
            * TOKYO.lat_deg.to_radians().sin())
        .atan();
        assert!(
            (delta - expected).abs() < 2e-6,
            "{delta} rad vs {expected} rad"
        );
        let enu = SiteFrame::Enu(TOKYO);
        assert!(
            enu.site_yaw_from_enu_yaw_rad(&Vector3::zeros())
                .expect("yaw")
                .abs()
                < 1e-9
        );
    }
}
