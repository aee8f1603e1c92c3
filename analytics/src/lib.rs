//! sitetwin analytics: turns the hub's map and the services' health into the site's numbers, published
//! live and archived as Parquet time series.
//!
//! Every table is written to the [`archive`]: `<out>/<table>/site=<id>/date=YYYY-MM-DD/part-*.parquet`
//! (see `docs/tables.md` for every column):
//! - `grading_productivity`, `grading_cells`, `surface_cells`: grading against the design surfaces
//!   (\[Molaei\] §2.3) and the as-built surface.
//! - `loading_events`, `truck_loads`, `truck_volumes`, `pit_cells`: soil loading (\[OPERA\] §2.3.2–3):
//!   trucks found at the stand, their loads, passes and cycle times, and the pit.
//! - `column_progress`: concrete columns against the BIM model and the schedule (\[Photogrammetry\] §4.3–5,
//!   [`columns`]).
//! - `map_coverage`: observed cells and area of the elevation map over capture time.
//! - `pipeline_stats`: per service and source, frames, points, bytes, decode errors, gaps and latency.
//! - `notifications`: deliveries of column status notices by e-mail, webhook or log ([`notify`]).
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
pub mod columns;
mod config;
mod coverage;
pub mod grading;
pub mod loading;
mod map_feed;
pub mod notify;
mod publish;
mod service;
pub mod tables;
pub mod trace;

pub use config::AnalyticsConfig;
pub use coverage::CoverageTracker;
pub use service::{Analytics, AnalyticsError, AnalyticsMetrics, AnalyticsReport};
