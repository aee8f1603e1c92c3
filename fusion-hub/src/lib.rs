//! The sitetwin fusion hub: receives every edge's frames, brings them into the site frame, keeps the
//! site's elevation map and publishes its changed tiles.
//!
//! Data path: `sitetwin/v1/<site>/edge/*/cloud` → decode → in seq order per source, duplicates dropped
//! ([`order`]; each frame acknowledged on `sitetwin/v1/<site>/hub/ack/<source>`) → `site_from_sensor` → fuse into
//! [`sitetwin_core::elevation::ElevationMap`] (Bayesian fusion by capture time, `[fusion]` in [`HubConfig`];
//! masts registered from calibration spheres first, [`calibration`]; listed sources refined against the map,
//! [`refine`]) → every `publish_interval_ms`, changed
//! tiles to
//! `sitetwin/v1/<site>/hub/map/elevation/<ix>_<iy>` and `Health` to `sitetwin/v1/<site>/hub/health`. Each
//! fused frame's points, voxel-filtered in the site frame, go to `sitetwin/v1/<site>/hub/cloud/<source>`
//! ([`site_cloud`]); region queries on `sitetwin/v1/<site>/hub/map/query` are answered from the current map
//! ([`query`]).
//! With `[snapshot] dir` set the map is saved each `interval_s` and at shutdown and restored on start
//! ([`snapshot`], `docs/snapshots.md`).
//!
//! ```no_run
//! # async fn demo() -> Result<(), Box<dyn std::error::Error>> {
//! use sitetwin_fusion_hub::{FusionHub, HubConfig};
//! let config = HubConfig::default();
//! let bus = sitetwin_bus::Bus::open(&config.zenoh).await?;
//! let (_stop, stop_rx) = tokio::sync::watch::channel(false);
//! let report = FusionHub::new(config, bus).run(stop_rx).await?;
//! println!("{} cells observed", report.observed_cells);
//! # Ok(()) }
//! ```

pub mod calibration;
pub mod chunks;
mod config;
mod hub;
pub mod order;
pub mod query;
pub mod refine;
mod refine_config;
pub mod site_cloud;
pub mod snapshot;
mod stats;

pub use config::{AdmissionConfig, HubConfig, MapUpdatesConfig};
pub use hub::{FusionHub, GroupTraffic, HubError, HubReport};
pub use site_cloud::SiteCloudConfig;
pub use stats::{HubMetrics, SourceCounters};
