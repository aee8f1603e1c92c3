//! Soil loading ([OPERA] §2.3.2–3): where to dig, where to drop the next bucket, how much a truck holds.
//!
//! - [`height_grid`]: small dense height maps over a rectangle (lowest, highest, mean per cell), the seed's
//!   padding and convolution.
//! - [`pit`]: the pit's lowest-point map and the excavation point within the machine's reach (§2.3.2).
//! - [`vessel`]: a found truck's vessel (O_c = T·O_d), its loading point and loaded volume (§2.3.3).
//! - [`survey`]: the vessel's surface as the median over the recent scans of every mast, restarted when the
//!   load changes.
//! - [`passes`]: bucket passes from steps in the volume, and cycle times.
//!
//! Finding the truck itself is template registration ([`crate::registration::template`]).

pub mod height_grid;
pub mod passes;
pub mod pit;
pub mod survey;
pub mod vessel;
#[cfg(test)]
mod vessel_tests;

pub use height_grid::{CellRule, HeightGrid};
pub use passes::{Pass, PassDetector};
pub use pit::{
    excavation_point, pit_height_map, reach_from_links, ExcavationPoint, PitConfig, Reach,
};
pub use survey::{ScanOutcome, SurveyConfig, VesselSurvey};
pub use vessel::{
    loaded_volume, loading_point, VesselConfig, VesselError, VesselModel, VolumeEstimate,
};
