//! The messages of the contract as plain Rust types.
//!
//! Each type implements [`crate::WireMessage`]. Geometry uses core types ([`sitetwin_core::Iso3`],
//! [`sitetwin_core::PointCloud`]); times are ns since the Unix epoch in fields named `*_ns`.

mod ack;
mod analytics;
mod chunk;
mod edge;
mod hub;
mod loading;
mod query;
mod replica;
mod tile_update;

pub use ack::{FrameAck, SeqRange};
pub use analytics::{
    ColumnProgress, ColumnStatus, GradingSample, GradingStatusGrid, Health, Notification,
    ServiceState, Severity, SourceStats,
};
pub use chunk::{split_frame, CloudChunk};
pub use edge::{CalibrationParent, CloudFrame, JointState, MachinePose, SensorCalibration};
pub use hub::{LayerData, MapTile, TileLayer};
pub use loading::{
    ExcavationPoint, LoadVolume, LoadingEvent, LoadingEventKind, LoadingPoint, TruckPhase,
    TruckState, TruckTag,
};
pub use query::{MapLayer, MapQuery, MapQueryReply};
pub use replica::{Applied, MapReplica, TileReplica};
pub use tile_update::{quantise_log2, quantise_milli, MapGroup, TileDelta, LOG2_STEPS};

#[cfg(test)]
mod tests;
