//! Pure geometry and algorithms of sitetwin, on plain data.
//!
//! Concepts:
//! - [`PointCloud`]: points in one frame, struct-of-arrays, `f32` metres.
//! - Transforms are [`Iso3`] (`nalgebra::Isometry3<f64>`), named by their frames, target first:
//!   `site_from_sensor = site_from_machine * machine_from_sensor`.
//! - [`grid`]: the layout of the sparse tiled 2.5D grid in the site frame.
//! - [`elevation::ElevationMap`]: the Bayesian, forgetting elevation map on that grid (\[Molaei\] eqs 4–5).
//! - [`kinematics`]: Denavit–Hartenberg forward kinematics of machine arms (\[Molaei\] eqs 6–7).
//! - [`raycast`]: ray intersections with spheres, capped cylinders and oriented boxes.
//! - [`geodesy`]: WGS84 geodetic ⇄ site ENU, for GNSS fixes.
//! - [`grading`]: grading against a design surface (\[Molaei\] §2.3, Fig 8): design points, the ROI mean of
//!   eq 8, point status (valid, invalid, unobserved, stale), per-machine attribution, interval totals.
//! - [`selffilter`]: removes the points a machine sees on its own links (\[Molaei\] §2.1.2).
//! - [`ekf`]: the error-state Kalman filter (Solà 2017) giving `site_from_machine` from IMU and GNSS.
//! - [`columns`]: concrete column progress (\[Photogrammetry\] §4.3, algorithms 1–4): offset shells,
//!   alignment to the BIM model, confinement and the as-built height.
//! - [`deskew`]: timestamped poses ([`deskew::PoseTrack`], SLERP) and de-skew of frames with per-point times.
//!
//! Invariant: nothing in this crate does I/O, spawns tasks or knows the wire format.
//!
//! ```
//! use sitetwin_core::{Iso3, PointCloud, transform_cloud};
//! let cloud = PointCloud::from_xyz(vec![[1.0, 0.0, 0.0]]);
//! let site_from_sensor = Iso3::translation(10.0, 0.0, 2.0);
//! let in_site = transform_cloud(&site_from_sensor, &cloud);
//! assert_eq!(in_site.xyz[0], [11.0, 0.0, 2.0]);
//! ```

pub mod cloud;
pub mod columns;
pub mod crs;
pub mod deskew;
pub mod ekf;
pub mod elevation;
pub mod geodesy;
pub mod grading;
pub mod grid;
pub mod hull;
pub mod kinematics;
pub mod loading;
pub mod localisation;
pub mod machine;
pub mod raycast;
pub mod registration;
pub mod selffilter;
pub mod stats;
pub mod voxel;

pub use cloud::{transform_cloud, PointCloud};

/// A rigid transform in 3D, double precision.
pub type Iso3 = nalgebra::Isometry3<f64>;
