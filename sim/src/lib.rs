//! Deterministic construction-site simulator with ground truth.
//!
//! This first version models what the foundation's data path needs: a smooth random [`Terrain`], one
//! excavator driving a slow loop with moving joints, and a Livox Horizon-class LiDAR on its cab, raycast
//! against the terrain with range noise. Everything is a pure function of the seed: the same seed gives the
//! same frames, bit for bit.
//!
//! ```
//! use sitetwin_sim::{Scenario, ScenarioConfig};
//! let mut sim = Scenario::new(ScenarioConfig { duration_s: 0.2, points_per_frame: 500, ..Default::default() });
//! let frame = sim.next_frame().expect("a frame");
//! assert!(frame.cloud.len() <= 500, "at most one return per ray");
//! assert!(frame.cloud.len() > 300, "most rays hit the ground");
//! ```

mod columns;
mod earthwork;
mod gnss;
mod imu;
mod lidar;
mod scenario;
mod scene;
pub mod site;
mod terrain;
mod trig;
mod truck;

pub use columns::{column_field, Column, ColumnFieldConfig, ColumnShape, Pour};
pub use gnss::{GnssFix, GnssModel, DEFAULT_SITE_ORIGIN};
pub use imu::{ImuBias, ImuModel, ImuSample, GRAVITY_M_S2};
pub use lidar::{direction_of, LidarModel, ScanPattern, TimedScan, LIDAR_FRAME_ID};
pub use scenario::{Scenario, ScenarioConfig, SimError, SimFrame, SIM_EPOCH_NS};
pub use scene::{
    box_in, upright, CalibrationSphere, Hit, Material, Object, Part, Scene, SceneView, Shape,
    SphereConfig, POLE_RADIUS_M,
};
pub use sitetwin_core::machine::ExcavatorModel;
pub use sitetwin_core::machine::JOINT_NAMES;
pub use terrain::{Terrain, TerrainConfig};
pub use truck::{DumpOutcome, TruckSchedule, Vessel, VesselConfig};
