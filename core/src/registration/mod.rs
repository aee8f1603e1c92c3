//! Registration: bringing a source's points into the site frame.
//!
//! - [`sphere`]: calibration-sphere fits (seed 002 eq 1): RANSAC on 4-point samples, then least squares.
//! - [`rigid`]: the rigid transform between matched point sets (Kabsch/Umeyama, f64, reflection guard),
//!   with a report of the configuration's degeneracies and the per-pair residuals.
//! - [`jacobi`]: the symmetric 3 × 3 eigen-solver `rigid` rests on.
//! - [`rng`]: a small deterministic generator, so RANSAC results repeat for the same seed.
//! - [`features`]: normals by PCA and FPFH descriptors (Rusu et al. 2009), matched in feature space.
//! - [`template`]: finding a known object (the empty truck) in a live cloud (seed 002 §2.3.3): RANSAC on
//!   three feature correspondences, then ICP, with the pose and its fitness.

pub mod features;
pub mod jacobi;
pub mod rigid;
pub mod rng;
pub mod sphere;
pub mod template;
