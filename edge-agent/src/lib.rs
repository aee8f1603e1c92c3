//! The sitetwin edge agent: turns a machine's or mast's sensor data into timestamped, compressed frames in
//! the site contract and publishes them over Zenoh.
//!
//! Data path per frame: a [`source::Source`] yields a cloud in the sensor frame with the machine pose and
//! joint angles at capture time → range/NaN filter → `CloudFrame` (codec from `sitetwin_proto::codec`) →
//! Zenoh, with `MachinePose` and `JointState` at higher priority and `Health` periodically. The hub's
//! calibrations of the source are applied to later frames' `site_from_sensor` ([`calibration`]).
//!
//! ```no_run
//! # async fn demo() -> Result<(), Box<dyn std::error::Error>> {
//! use sitetwin_edge_agent::{EdgeConfig, EdgeAgent};
//! let config = EdgeConfig::default();
//! let bus = sitetwin_bus::Bus::open(&config.zenoh).await?;
//! let (_stop, stop_rx) = tokio::sync::watch::channel(false);
//! let report = EdgeAgent::new(config, bus).run(stop_rx).await?;
//! println!("{} frames", report.frames);
//! # Ok(()) }
//! ```

mod agent;
pub mod calibration;
mod config;
mod forward;
mod input;
pub mod lockstep;
pub mod pose;
pub mod process;
pub mod queue;
pub mod selffilter;
mod sender;
pub mod source;

pub use agent::{EdgeAgent, EdgeError, EdgeMetrics, EdgeReport};
pub use config::{CodecConfig, EdgeConfig, FilterConfig};
pub use input::{FilesSitePose, InputConfig, InputKind};
pub use pose::{PoseConfig, PoseError, PoseEstimator, PoseMetrics, PoseMode};
pub use queue::{FullPolicy, QueueConfig};
pub use selffilter::{DhMachine, SelfFilterConfig};
pub use source::InputLoss;
