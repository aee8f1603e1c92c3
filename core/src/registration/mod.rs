//! Registration: bringing a source's points into the site frame.
//!
//! - [`sphere`]: calibration-sphere fits (seed 002 eq 1): RANSAC on 4-point samples, then least squares.
//! - [`rigid`]: the rigid transform between matched point sets (Kabsch/Umeyama, f64, reflection guard),
//!   with a report of the configuration's degeneracies and the per-pair residuals.
//! - [`targets`]: a LiDAR's `site_from_lidar` from surveyed spheres (seed 002 §2.3.1).
//! - [`jacobi`]: the symmetric 3 × 3 eigen-solver `rigid` rests on.
//! - [`rng`]: a small deterministic generator, so RANSAC results repeat for the same seed.

pub mod jacobi;
pub mod rigid;
pub mod rng;
pub mod sphere;
pub mod targets;
