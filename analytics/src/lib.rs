//! sitetwin analytics: turns the hub's map and the services' health into the site's numbers, published
//! live and archived as Parquet time series.
//!
//! Tables written under `<out>/<site>/` (see `docs/tables.md` for every column):
//! - `map_coverage/part-*.parquet`: observed cells and area of the elevation map over capture time.
//! - `pipeline_stats/latest.parquet`: per service and source, frames, points, bytes, decode errors, gaps
//!   and latency, rewritten at each flush.
//!
//! Every file is written to a temporary name, synced and renamed, so readers never see a partial file.
//!
//! ```no_run
//! # async fn demo() -> Result<(), Box<dyn std::error::Error>> {
//! use sitetwin_analytics::{Analytics, AnalyticsConfig};
//! let config = AnalyticsConfig::default();
//! let bus = sitetwin_bus::Bus::open(&config.zenoh).await?;
//! let (_stop, stop_rx) = tokio::sync::watch::channel(false);
//! let report = Analytics::new(config, bus).run(stop_rx).await?;
//! println!("{} rows written", report.rows_written);
//! # Ok(()) }
//! ```

pub mod archive;
mod config;
mod coverage;
mod service;
mod tables;

pub use config::AnalyticsConfig;
pub use coverage::CoverageTracker;
pub use service::{Analytics, AnalyticsError, AnalyticsMetrics, AnalyticsReport};
