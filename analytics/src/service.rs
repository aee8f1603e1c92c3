//! The analytics service loop: subscribe, summarise, archive.

use crate::archive::{Archive, ArchiveError};
use crate::columns::Columns;
use crate::config::AnalyticsConfig;
use crate::coverage::{Coverage, CoverageTracker};
use crate::grading::Grading;
use crate::loading::{LoadOutcome, Loading};
use crate::map_feed::{self, MapFeed};
use crate::publish::{
    next, publish_columns, publish_loading, write_columns, write_taken, GradingOut,
};
use crate::tables::{CoverageRow, PipelineRow};
use sitetwin_bus::{unix_now_ns, Bus, BusError, Qos, TypedPublisher};
use sitetwin_proto::keys::{self, KeyError};
use sitetwin_proto::msg::{
    CloudFrame, GradingSample, Health, JointState, MachinePose, MapTile, ServiceState, SourceStats,
    TruckTag,
};
use sitetwin_proto::WireMessage;
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;
use zenoh::sample::Sample;

/// Why analytics stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum AnalyticsError {
    /// Zenoh failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The site name cannot be used in a key.
    #[error(transparent)]
    Key(#[from] KeyError),
    /// A design could not be loaded.
    #[error(transparent)]
    Design(#[from] crate::grading::design::DesignError),
    /// The column analysis could not start.
    #[error(transparent)]
    Columns(#[from] crate::columns::load::ColumnsError),
    /// The loading analysis could not start.
    #[error(transparent)]
    Loading(#[from] crate::loading::LoadingError),
    /// Writing the archive failed.
    #[error(transparent)]
    Archive(#[from] ArchiveError),
    /// A setting is out of range.
    #[error("invalid analytics config: {0}")]
    Config(String),
}

/// Live counters, readable while analytics runs.
#[derive(Debug, Default)]
pub struct AnalyticsMetrics {
    /// Tile messages received.
    pub tiles_received: AtomicU64,
    /// Site-frame clouds received (only with trucks or a pit configured).
    pub clouds_received: AtomicU64,
    /// Messages that failed to decode.
    pub decode_errors: AtomicU64,
    /// Rows written to Parquet.
    pub rows_written: AtomicU64,
    /// The hub's final (`Stopped`) health has arrived: everything it published is in.
    pub hub_stopped: AtomicBool,
}

/// What a finished run did.
#[derive(Debug, Clone, PartialEq)]
pub struct AnalyticsReport {
    /// Rows written to Parquet, all tables.
    pub rows_written: u64,
    /// Parquet files written.
    pub files: Vec<PathBuf>,
    /// Tile messages received.
    pub tiles_received: u64,
    /// Messages that failed to decode.
    pub decode_errors: u64,
    /// Final map coverage.
    pub coverage: Coverage,
    /// Final state of every design.
    pub grading: Vec<crate::grading::DesignOutcome>,
    /// Live grading samples published.
    pub grading_samples: u64,
    /// Live status grids published.
    pub grading_grids: u64,
    /// Every truck load (the standing one last).
    pub loading: Vec<LoadOutcome>,
    /// Live loading messages published.
    pub loading_published: u64,
    /// Site-frame clouds received.
    pub clouds_received: u64,
    /// Every column measurement (`column_progress` rows), in time order.
    pub columns: Vec<crate::tables::ColumnProgressRow>,
    /// Every notification delivery.
    pub notifications: Vec<crate::tables::NotificationRow>,
    /// Live column messages published.
    pub columns_published: u64,
}

type PipelineKey = (String, String, String, String);

/// The analytics service bound to a Zenoh session.
pub struct Analytics {
    config: AnalyticsConfig,
    bus: Bus,
    metrics: Arc<AnalyticsMetrics>,
    tracker: CoverageTracker,
    next_row_ns: Option<i64>,
    coverage_rows: Vec<CoverageRow>,
    pipeline: BTreeMap<PipelineKey, PipelineRow>,
    pipeline_dirty: BTreeSet<PipelineKey>,
    newest_cloud_ns: i64,
    trace: crate::trace::Trace,
}

impl Analytics {
    /// Analytics for `config` on `bus`.
    pub fn new(config: AnalyticsConfig, bus: Bus) -> Self {
        Self {
            trace: crate::trace::Trace::new(&config.site, config.trace.clone()),
            config,
            bus,
            metrics: Arc::default(),
            tracker: CoverageTracker::default(),
            next_row_ns: None,
            coverage_rows: Vec::new(),
            pipeline: BTreeMap::new(),
            pipeline_dirty: BTreeSet::new(),
            newest_cloud_ns: i64::MIN,
        }
    }

    /// Shared live counters.
    pub fn metrics(&self) -> Arc<AnalyticsMetrics> {
        Arc::clone(&self.metrics)
    }

    /// Runs until `stop` turns true; then drains, writes the last rows and returns.
    pub async fn run(
        mut self,
        mut stop: watch::Receiver<bool>,
    ) -> Result<AnalyticsReport, AnalyticsError> {
        self.config.validate()?;
        let site = self.config.site.clone();
        // A client that joins late asks `analytics/**` (or its JSON mirror) for the newest value of each key.
        let prefix = keys::analytics_prefix(&site)?;
        let mirrored: Vec<String> = self
            .config
            .json_mirror
            .prefixes
            .iter()
            .map(|p| format!("{prefix}{p}"))
            .collect();
        let mut bus = self.bus.clone().serving_latest(&prefix).await?;
        if !mirrored.is_empty() {
            let json_prefix = keys::json_mirror(&prefix).unwrap_or_default();
            bus = bus
                .serving_latest(&json_prefix)
                .await?
                .mirroring_json(mirrored);
        }
        self.bus = bus;
        let mut archive = Archive::open(&self.config.out_dir, &site)?;
        let mut grading = Grading::new(
            &site,
            self.config.grading.clone(),
            &self.config.designs,
            self.config.machines.clone(),
            &self.config.base_dir,
            &sitetwin_core::crs::SiteFrameTables {
                site_crs: self.config.site_crs,
                site_calibration: self.config.site_calibration,
            },
        )?;
        let mut loading = Loading::new(
            &site,
            self.config.loading.clone(),
            self.config.trucks.as_ref(),
            self.config.pit.as_ref(),
            self.pit_sources(),
            self.config
                .machines
                .iter()
                .flat_map(|m| m.sources.iter().cloned())
                .collect(),
            &self.config.base_dir,
        )?;
        let mut columns = crate::columns::load::build(
            &site,
            &self.config.columns,
            &self.config.notify,
            &self.config.base_dir,
        )?;
        let mut columns_out = 0u64;
        let clouds =
            if loading.is_active() || columns.is_active() || self.trace.config().keeps_clouds() {
                Some(
                    self.bus
                        .subscribe(&keys::hub_site_cloud_all(&site)?)
                        .await?,
                )
            } else {
                None
            };
        let poses = match loading.is_active() || self.config.trace.pose_interval_s >= 0.0 {
            true => Some(
                self.bus
                    .subscribe(&keys::edge_all(&site, keys::EdgeTopic::Pose)?)
                    .await?,
            ),
            false => None,
        };
        let tags = if loading.is_active() {
            Some(
                self.bus
                    .subscribe(&keys::edge_all(&site, keys::EdgeTopic::TruckTag)?)
                    .await?,
            )
        } else {
            None
        };
        let mut loading_out = 0u64;
        let joints = self
            .bus
            .subscribe(&keys::edge_all(&site, keys::EdgeTopic::Joints)?)
            .await?;
        let mut samples_out = GradingOut::default();
        let tiles = self
            .bus
            .subscribe(&keys::hub_map_group(&site, map_feed::GROUP.name())?)
            .await?;
        let (mut feed, mut bases) = MapFeed::new();
        let health = self.bus.subscribe(&keys::health_all(&site)?).await?;
        let own_health = self
            .bus
            .publisher::<Health>(keys::service_health(&site, "analytics")?, Qos::HEALTH)
            .await?;
        let mut flush = tokio::time::interval(Duration::from_secs_f64(
            self.config.flush_interval_s.max(0.05),
        ));
        flush.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        flush.tick().await;
        loop {
            tokio::select! {
                s = tiles.recv_async() => match s {
                    Ok(s) => {
                        let samples = self.handle_tile(&s, &mut feed, &mut grading);
                        samples_out.publish(&self.bus, samples, &grading).await?;
                    }
                    Err(_) => break,
                },
                Some(base) = bases.recv() => {
                    let mut samples = Vec::new();
                    for tile in feed.on_base(base) {
                        samples.extend(self.take_tile(&tile, &mut grading));
                    }
                    samples_out.publish(&self.bus, samples, &grading).await?;
                }
                s = joints.recv_async() => match s {
                    Ok(s) => if let Some(j) = self.decode::<JointState>(&s) {
                        grading.on_joints(&j);
                        loading.on_joints(&j);
                    },
                    Err(_) => break,
                },
                s = next(&clouds) => match s {
                    Some(s) => {
                        self.handle_cloud(&s, &mut loading, &mut columns);
                        loading_out += publish_loading(&self.bus, &mut loading).await?;
                        columns_out += publish_columns(&self.bus, &mut columns).await?;
                    }
                    None => break,
                },
                s = next(&poses) => match s {
                    Some(s) => if let Some(p) = self.decode::<MachinePose>(&s) {
                        loading.on_pose(&p);
                        self.trace.on_pose(&p);
                    },
                    None => break,
                },
                s = next(&tags) => match s {
                    Some(s) => if let Some(t) = self.decode::<TruckTag>(&s) { loading.on_tag(&t) },
                    None => break,
                },
                s = health.recv_async() => match s { Ok(s) => self.handle_health(&s), Err(_) => break },
                _ = flush.tick() => {
                    write_columns(&mut archive, &mut columns)?;
                    self.flush(&mut archive, &mut grading, &mut loading)?;
                    self.publish_health(&own_health, ServiceState::Running).await?;
                }
                _ = stop.changed() => break,
            }
        }
        while let Ok(Some(s)) = joints.try_recv() {
            if let Some(j) = self.decode::<JointState>(&s) {
                grading.on_joints(&j);
                loading.on_joints(&j);
            }
        }
        if let Some(clouds) = &clouds {
            while let Ok(Some(s)) = clouds.try_recv() {
                self.handle_cloud(&s, &mut loading, &mut columns);
            }
        }
        loading.finish(self.newest_cloud_ns);
        loading_out += publish_loading(&self.bus, &mut loading).await?;
        columns.finish();
        columns_out += publish_columns(&self.bus, &mut columns).await?;
        columns.finish_notifications().await;
        write_columns(&mut archive, &mut columns)?;
        while let Ok(Some(s)) = tiles.try_recv() {
            let samples = self.handle_tile(&s, &mut feed, &mut grading);
            samples_out.publish(&self.bus, samples, &grading).await?;
        }
        let last = grading.finish();
        samples_out.publish(&self.bus, last, &grading).await?;
        while let Ok(Some(s)) = health.try_recv() {
            self.handle_health(&s);
        }
        self.push_coverage_row();
        self.record_own_stats(ServiceState::Stopped);
        self.flush(&mut archive, &mut grading, &mut loading)?;
        self.publish_health(&own_health, ServiceState::Stopped)
            .await?;
        let m = &self.metrics;
        Ok(AnalyticsReport {
            rows_written: m.rows_written.load(Ordering::Relaxed),
            files: archive.files().to_vec(),
            tiles_received: m.tiles_received.load(Ordering::Relaxed),
            decode_errors: m.decode_errors.load(Ordering::Relaxed),
            coverage: self.tracker.coverage(),
            grading: grading.outcomes(),
            grading_samples: samples_out.published,
            grading_grids: samples_out.grids_published,
            loading: loading.outcomes().to_vec(),
            loading_published: loading_out,
            clouds_received: m.clouds_received.load(Ordering::Relaxed),
            columns: columns.history().to_vec(),
            notifications: columns.deliveries().to_vec(),
            columns_published: columns_out,
        })
    }

    /// Decodes a sample; bad input is counted in `decode_errors` and logged, never fatal.
    fn decode<M: WireMessage>(&self, sample: &Sample) -> Option<M> {
        match M::decode(&sample.payload().to_bytes()) {
            Ok(m) => Some(m),
            Err(e) => {
                self.metrics.decode_errors.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(key = %sample.key_expr(), "cannot decode {}: {e}", M::NAME);
                None
            }
        }
    }

    /// The edge sources of the pit's machine (`[[machines]]`), or the machine's name itself.
    fn pit_sources(&self) -> Vec<String> {
        let Some(pit) = &self.config.pit else {
            return Vec::new();
        };
        self.config
            .machines
            .iter()
            .find(|m| m.id == pit.machine)
            .map_or_else(|| vec![pit.machine.clone()], |m| m.sources.clone())
    }

    fn handle_cloud(&mut self, sample: &Sample, loading: &mut Loading, columns: &mut Columns) {
        let Some(frame) = self.decode::<CloudFrame>(sample) else {
            return;
        };
        self.metrics.clouds_received.fetch_add(1, Ordering::Relaxed);
        let traced = self.trace.cloud_due(&frame.source, frame.stamp_ns);
        if !(traced || loading.is_active() || columns.is_active()) {
            return; // only the trace wants clouds, and not this one
        }
        let cloud = match frame.points() {
            Ok(c) => c,
            Err(e) => {
                self.metrics.decode_errors.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(source = %frame.source, seq = frame.seq, "cannot decode a site cloud: {e}");
                return;
            }
        };
        // The hub's clouds are in the site frame; a cloud with another pose is moved there.
        let xyz = match frame.site_from_sensor {
            Some(t) if t != sitetwin_core::Iso3::identity() => cloud
                .xyz
                .iter()
                .map(|p| {
                    let q = t * nalgebra::Point3::from(p.map(f64::from));
                    [q.x as f32, q.y as f32, q.z as f32]
                })
                .collect(),
            _ => cloud.xyz,
        };
        self.newest_cloud_ns = self.newest_cloud_ns.max(frame.stamp_ns);
        if traced {
            let intensity = cloud.intensity.as_deref();
            self.trace
                .on_cloud(&frame.source, frame.stamp_ns, &xyz, intensity);
        }
        columns.on_cloud(&frame.source, frame.stamp_ns, unix_now_ns(), &xyz);
        loading.on_cloud(&frame.source, frame.stamp_ns, xyz);
    }

    fn handle_tile(
        &mut self,
        sample: &Sample,
        feed: &mut MapFeed,
        grading: &mut Grading,
    ) -> Vec<GradingSample> {
        let Some(update) = self.decode::<MapTile>(sample) else {
            return Vec::new();
        };
        self.metrics.tiles_received.fetch_add(1, Ordering::Relaxed);
        match feed.on_update(&self.bus, &self.config.site, &update) {
            Some(tile) => self.take_tile(&tile, grading),
            None => Vec::new(),
        }
    }

    /// A whole tile of the map, newer than the one before: to grading and coverage.
    fn take_tile(&mut self, tile: &MapTile, grading: &mut Grading) -> Vec<GradingSample> {
        let samples = grading.on_tile(tile);
        self.tracker.apply(tile);
        let interval_ns = (self.config.coverage_interval_s.max(1e-3) * 1e9) as i64;
        let newest = self.tracker.newest_stamp_ns();
        let next = *self.next_row_ns.get_or_insert(newest + interval_ns);
        if newest >= next {
            self.push_coverage_row();
            self.next_row_ns = Some(newest - newest.rem_euclid(interval_ns) + interval_ns);
        }
        samples
    }

    fn push_coverage_row(&mut self) {
        let coverage = self.tracker.coverage();
        if coverage.tile_updates == 0
            || self
                .coverage_rows
                .last()
                .is_some_and(|r| r.coverage == coverage)
        {
            return;
        }
        self.coverage_rows.push(CoverageRow {
            site: self.config.site.clone(),
            layer: "elevation".into(),
            coverage,
        });
    }

    fn handle_health(&mut self, sample: &Sample) {
        let Some(h) = self.decode::<Health>(sample) else {
            return;
        };
        if h.service == "analytics" {
            return; // our own, already recorded locally
        }
        if h.service == "hub" && h.state == ServiceState::Stopped {
            self.metrics.hub_stopped.store(true, Ordering::Release);
        }
        self.upsert_pipeline(PipelineRow::from_health(&h));
    }

    fn upsert_pipeline(&mut self, rows: Vec<PipelineRow>) {
        for row in rows {
            let key = (
                row.service.clone(),
                row.instance.clone(),
                row.stats.stage.clone(),
                row.stats.source.clone(),
            );
            self.pipeline.insert(key.clone(), row);
            self.pipeline_dirty.insert(key);
        }
    }

    fn own_health(&self, state: ServiceState) -> Health {
        let m = &self.metrics;
        Health {
            site: self.config.site.clone(),
            service: "analytics".into(),
            instance: "analytics".into(),
            stamp_ns: unix_now_ns(),
            state,
            sources: vec![SourceStats {
                source: "hub".into(),
                stage: "analytics".into(),
                frames: m.tiles_received.load(Ordering::Relaxed),
                decode_errors: m.decode_errors.load(Ordering::Relaxed),
                ..Default::default()
            }],
            data_stamp_ns: self.tracker.newest_stamp_ns(),
            gauges: BTreeMap::from([(
                "rows_written".to_string(),
                m.rows_written.load(Ordering::Relaxed) as f64,
            )])
            .into_iter()
            .chain(self.bus.link().gauges())
            .collect(),
        }
    }

    fn record_own_stats(&mut self, state: ServiceState) {
        let rows = PipelineRow::from_health(&self.own_health(state));
        self.upsert_pipeline(rows);
    }

    async fn publish_health(
        &self,
        publisher: &TypedPublisher<Health>,
        state: ServiceState,
    ) -> Result<(), AnalyticsError> {
        publisher.put(&self.own_health(state)).await?;
        Ok(())
    }

    /// Writes buffered coverage rows and the pipeline counters that changed as new part files.
    fn flush(
        &mut self,
        archive: &mut Archive,
        grading: &mut Grading,
        loading: &mut Loading,
    ) -> Result<(), AnalyticsError> {
        write_taken(archive, &mut loading.events)?;
        write_taken(archive, &mut loading.loads)?;
        write_taken(archive, &mut loading.volumes)?;
        write_taken(archive, &mut loading.pit_cells)?;
        write_taken(archive, &mut self.trace.poses)?;
        write_taken(archive, &mut self.trace.points)?;
        if !grading.rows.is_empty() {
            archive.write(&grading.rows)?;
            grading.rows.clear();
        }
        if !grading.cells.is_empty() {
            archive.write(&grading.cells)?;
            grading.cells.clear();
        }
        if !grading.surface.is_empty() {
            archive.write(&grading.surface)?;
            grading.surface.clear();
        }
        if !self.coverage_rows.is_empty() {
            archive.write(&self.coverage_rows)?;
            self.coverage_rows.clear();
        }
        if !self.pipeline_dirty.is_empty() {
            self.record_own_stats(ServiceState::Running);
            let mut rows: Vec<PipelineRow> = std::mem::take(&mut self.pipeline_dirty)
                .iter()
                .filter_map(|k| self.pipeline.get(k).cloned())
                .collect();
            rows.sort_by_key(|r| r.time_ns);
            archive.write(&rows)?;
        }
        self.metrics
            .rows_written
            .store(archive.rows_written(), Ordering::Relaxed);
        Ok(())
    }
}
