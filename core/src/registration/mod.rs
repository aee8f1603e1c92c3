//! Registration: bringing a source's points into the site frame.
//!
//! - [`sphere`]: calibration-sphere fits (\[OPERA\] eq 1): RANSAC on 4-point samples, then least squares.
//! - [`rigid`]: the rigid transform between matched point sets (Kabsch/Umeyama, f64, reflection guard),
//!   with a report of the configuration's degeneracies and the per-pair residuals.
//! - [`targets`]: a LiDAR's `site_from_lidar` from surveyed spheres (\[OPERA\] §2.3.1).
//! - [`jacobi`]: the symmetric 3 × 3 eigen-solver `rigid` rests on.
//! - [`rng`]: a small deterministic generator, so RANSAC results repeat for the same seed.
//! - Fine registration (issue #5): [`icp`] (point-to-plane) and [`gicp`] (Segal et al. 2009), both
//!   `align(source, target, initial, &IcpConfig) -> Result<RegistrationResult, RegistrationError>`;
//!   [`covariance`] (k-NN normals and plane-like covariances), [`kdtree`] (kiddo), [`optimize`]
//!   (Gauss–Newton on SE(3), kernels, convergence, degenerate directions), [`result`], [`parallel`].
//! - [`refine`]: a source's pose refined by GICP against a reference (the map), gated, as a site-frame
//!   correction; [`smooth`]: the corrections smoothed on SE(3) so one noisy estimate does not jump it.
//! - [`features`]: normals by PCA and FPFH descriptors (Rusu et al. 2009), matched in feature space.
//! - [`template`]: finding a known object (the empty truck) in a live cloud (\[OPERA\] §2.3.3): RANSAC on
//!   three feature correspondences, then ICP, with the pose and its fitness.

pub mod covariance;
pub mod features;
pub mod gicp;
pub mod icp;
pub mod jacobi;
pub mod kdtree;
pub mod optimize;
pub mod parallel;
pub mod refine;
pub mod result;
pub mod rigid;
pub mod rng;
pub mod smooth;
pub mod sphere;
pub mod targets;
pub mod template;
#[cfg(test)]
mod test_support;

pub use icp::IcpConfig;
pub use optimize::{Convergence, RobustKernel};
pub use result::{RegistrationError, RegistrationResult};
