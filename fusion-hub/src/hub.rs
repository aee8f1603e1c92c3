//! The hub's receive–fuse–publish loop.

use crate::calibration::{Calibrator, SourceCalibration, Step};
use crate::chunks::Reassembly;
use crate::config::HubConfig;
use crate::order::{Admit, SourceStream};
use crate::query::{MapQueryStats, MapView};
use crate::refine::{Publication, Refiner, SourceRefinement};
use crate::site_cloud::SiteClouds;
use crate::snapshot::Snapshotter;
use crate::stats::HubMetrics;
use sitetwin_bus::{unix_now_ns, Bus, BusError, Qos};
use sitetwin_core::elevation::{ElevationMap, FuseStats, ScanFrame};
use sitetwin_core::{transform_cloud, Iso3, PointCloud};
use sitetwin_proto::keys::{self, EdgeTopic, KeyError, ParsedKey};
use sitetwin_proto::msg::{CloudChunk, CloudFrame, Health, ServiceState};
use sitetwin_proto::WireMessage;
use std::collections::HashMap;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::watch;
use zenoh::sample::Sample;

mod overview;
mod publish;
mod tiles;

pub use tiles::GroupTraffic;

use publish::fused_streams;

/// Name of the elevation layer group on the wire.
pub const ELEVATION_LAYER: &str = "elevation";

/// Why the hub stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum HubError {
    /// Zenoh failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The site name cannot be used in a key.
    #[error(transparent)]
    Key(#[from] KeyError),
    /// A setting is out of range.
    #[error("invalid hub config: {0}")]
    Config(String),
}

/// What a finished run did, with the final map.
#[derive(Debug, Clone)]
pub struct HubReport {
    /// Frames fused, all sources.
    pub frames: u64,
    /// Points given to the map's rules, all sources (finite, registered); `fusion` says what became of them.
    pub points: u64,
    /// What the fusion rules did with those points.
    pub fusion: FuseStats,
    /// Messages that failed to decode.
    pub decode_errors: u64,
    /// Cells observed at least once.
    pub observed_cells: usize,
    /// Tiles allocated.
    pub tiles: usize,
    /// Tile revisions published.
    pub tiles_published: u64,
    /// Map-update traffic per layer group, in `MapGroup::ALL` order (elevation, surface, detail,
    /// overview).
    pub map_updates: [GroupTraffic; 4],
    /// Bytes of the site-frame clouds put (`hub/cloud/*`, only while subscribed).
    pub site_cloud_bytes: u64,
    /// Bytes the hub put on the wire.
    pub bytes_on_wire: u64,
    /// How each sphere-registered source came out, by source name.
    pub calibrations: Vec<SourceCalibration>,
    /// How each source refined against the map came out, by source name.
    pub refinements: Vec<SourceRefinement>,
    /// The map as fused at the end of the run.
    pub map: ElevationMap,
}

/// The fusion hub bound to a Zenoh session.
pub struct FusionHub {
    config: HubConfig,
    bus: Bus,
    metrics: Arc<HubMetrics>,
    map: ElevationMap,
    fusion: FuseStats,
    /// Map updates: revisions, publishers, traffic.
    tiles: tiles::TileStream,
    newest_stamp_ns: i64,
    /// Per source: its edge queue's stream, frames waiting for an earlier seq, and what has been received.
    order: HashMap<String, SourceStream<Received>>,
    /// Frames arriving as chunks.
    chunks: Reassembly,
    /// Sphere registration of fixed sources.
    calibrator: Calibrator,
    /// Frames held while their source is registered, per source.
    held: HashMap<String, Vec<Decoded>>,
    /// Registrations not yet published.
    to_publish: Vec<SourceCalibration>,
    /// Refinement of sources against the map.
    refiner: Refiner,
    /// Refined corrections not yet published.
    refined_to_publish: Vec<Publication>,
    /// Region queries answered and refused.
    queries: MapQueryStats,
    /// Site-frame clouds of fused frames, waiting to be published.
    site_clouds: SiteClouds,
    /// Map snapshots: restored at start, saved each interval and at shutdown.
    snapshots: Snapshotter,
}

/// A frame received and decoded, waiting for its turn to be fused.
#[derive(Debug)]
struct Received {
    frame: CloudFrame,
    wire_bytes: usize,
}

/// A frame whose points are decoded, waiting for its source's registration.
#[derive(Debug)]
struct Decoded {
    frame: CloudFrame,
    points: PointCloud,
    wire_bytes: usize,
}

impl FusionHub {
    /// A hub for `config` on `bus`.
    pub fn new(config: HubConfig, bus: Bus) -> Self {
        Self {
            map: ElevationMap::new(config.grid, &config.fusion),
            fusion: FuseStats::default(),
            calibrator: Calibrator::new(config.calibration.clone()),
            refiner: Refiner::new(config.refine.clone()),
            refined_to_publish: Vec::new(),
            site_clouds: SiteClouds::new(config.site_cloud),
            snapshots: Snapshotter::new(&config.snapshot),
            tiles: tiles::TileStream::new(&config.map_updates),
            config,
            bus,
            metrics: Arc::default(),
            newest_stamp_ns: 0,
            order: HashMap::new(),
            chunks: Reassembly::default(),
            held: HashMap::new(),
            to_publish: Vec::new(),
            queries: MapQueryStats::default(),
        }
    }

    /// Shared live counters.
    pub fn metrics(&self) -> Arc<HubMetrics> {
        Arc::clone(&self.metrics)
    }

    /// Runs until `stop` turns true, then drains what arrived, publishes the remaining changed tiles and a
    /// final `Health` with state `Stopped`, and returns the map with the report.
    pub async fn run(mut self, mut stop: watch::Receiver<bool>) -> Result<HubReport, HubError> {
        self.config.validate()?;
        for (source, pos) in self.snapshots.restore(&mut self.map).await {
            let stream = SourceStream::resuming(pos.stream_id, pos.fused_before_seq);
            self.order.insert(source, stream);
        }
        let site = self.config.site.clone();
        let health = self
            .bus
            .publisher::<Health>(keys::service_health(&site, "hub")?, Qos::HEALTH)
            .await?;
        let wait = Duration::from_secs_f64(self.config.wait_for_subscribers_s.max(0.0));
        if !health.wait_for_subscribers(wait).await {
            tracing::info!("no subscriber of hub output after {wait:?}; starting anyway");
        }
        self.tiles.declare_probes(&self.bus, &site).await?;
        let query_key = keys::hub_map_query(&site)?;
        let queries = self.bus.queryable(&query_key).await?;
        let clouds = self
            .bus
            .subscribe(&keys::edge_all(&site, EdgeTopic::Cloud)?)
            .await?;
        let chunks = self
            .bus
            .subscribe(&keys::edge_all(&site, EdgeTopic::CloudChunk)?)
            .await?;
        self.publish_health(&health, ServiceState::Running).await?;

        let period = Duration::from_millis(self.config.publish_interval_ms.max(10));
        let period_ns = period.as_nanos() as i64;
        let mut tick = tokio::time::interval(period);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        // Publication follows capture time (so a replay faster than real time gives the same tile series as
        // a live run), with a wall-clock tick so a slow or idle feed still reaches subscribers.
        let mut next_publish_ns: Option<i64> = None;
        let mut link_reopened = self.bus.link().reopened();
        loop {
            let due = tokio::select! {
                changed = link_reopened.changed() => {
                    if changed.is_err() {
                        continue;
                    }
                    // What was queued on the old transport is lost: the edges learn where they stand at
                    // once, and subscribers of the tiles get the whole map again.
                    tracing::info!("link back: acknowledging every source, publishing every tile");
                    self.tiles.resend_all(&mut self.map);
                    self.publish_all_acks().await?;
                    true
                }
                sample = clouds.recv_async() => match sample {
                    Ok(sample) => {
                        if let Some(source) = self.handle_cloud(&sample) {
                            self.publish_ack(&source).await?;
                        }
                        let next = *next_publish_ns.get_or_insert(self.newest_stamp_ns + period_ns);
                        self.newest_stamp_ns >= next
                    }
                    Err(_) => break,
                },
                sample = chunks.recv_async() => match sample {
                    Ok(sample) => {
                        if let Some(source) = self.handle_chunk(&sample) {
                            self.publish_ack(&source).await?;
                        }
                        let next = *next_publish_ns.get_or_insert(self.newest_stamp_ns + period_ns);
                        self.newest_stamp_ns >= next
                    }
                    Err(_) => break,
                },
                query = queries.recv_async() => match query {
                    Ok(query) => {
                        let stamp_ns = self.newest_stamp_ns;
                        let revisions = self.tiles.revisions();
                        let view = MapView { map: &self.map, revisions, data_stamp_ns: stamp_ns };
                        self.queries.answer(&self.bus, &query_key, &site, view, &query).await;
                        false
                    }
                    Err(_) => break,
                },
                _ = tick.tick() => true,
                _ = stop.changed() => break,
            };
            if due {
                self.publish_dirty_tiles(false).await?;
                self.publish_health(&health, ServiceState::Running).await?;
                next_publish_ns = Some(self.newest_stamp_ns + period_ns);
                tick.reset();
                self.snapshots.tick(&self.map, self.newest_stamp_ns, || {
                    fused_streams(&self.order, &self.held)
                });
                if self.snapshots.poll_written() {
                    self.publish_all_acks().await?;
                }
            }
        }
        while let Ok(Some(sample)) = clouds.try_recv() {
            if let Some(source) = self.handle_cloud(&sample) {
                self.publish_ack(&source).await?;
            }
        }
        while let Ok(Some(sample)) = chunks.try_recv() {
            if let Some(source) = self.handle_chunk(&sample) {
                self.publish_ack(&source).await?;
            }
        }
        self.drain_held();
        self.release_held();
        self.publish_calibrations().await?;
        self.site_clouds.publish(&self.bus, &site).await?;
        self.publish_dirty_tiles(true).await?;
        let fused = fused_streams(&self.order, &self.held);
        self.snapshots
            .finish(&self.map, self.newest_stamp_ns, fused)
            .await;
        self.publish_all_acks().await?;
        self.publish_health(&health, ServiceState::Stopped).await?;

        let snapshot = self.metrics.snapshot();
        Ok(HubReport {
            frames: snapshot.values().map(|c| c.frames).sum(),
            points: snapshot.values().map(|c| c.points).sum(),
            decode_errors: snapshot.values().map(|c| c.decode_errors).sum(),
            fusion: self.fusion,
            observed_cells: self.map.observed_cells(),
            tiles: self.map.tile_count(),
            tiles_published: self.tiles.revisions_published,
            map_updates: self.tiles.traffic(),
            site_cloud_bytes: self.site_clouds.bytes,
            bytes_on_wire: self.bus.bytes_out(),
            calibrations: self.calibrator.results(),
            refinements: self.refiner.results(),
            map: self.map,
        })
    }

    /// Decodes one cloud sample, drops it if it is a duplicate, and fuses every frame of its source that
    /// is now in order. Returns the source to acknowledge. Bad input is counted and logged; it never stops
    /// the hub.
    fn handle_cloud(&mut self, sample: &Sample) -> Option<String> {
        let key = sample.key_expr().as_str();
        let source = edge_source(key)?;
        let bytes = sample.payload().to_bytes();
        self.receive(source, &bytes)
    }

    /// Adds one chunk; when it completes its frame, receives the frame as [`Self::handle_cloud`] does.
    fn handle_chunk(&mut self, sample: &Sample) -> Option<String> {
        let key = sample.key_expr().as_str();
        let source = edge_source(key)?;
        let added = CloudChunk::decode(&sample.payload().to_bytes())
            .map_err(|e| e.to_string())
            .and_then(|chunk| self.chunks.add(chunk));
        match added {
            Ok(Some(frame)) => self.receive(source, &frame),
            Ok(None) => None,
            Err(reason) => {
                self.metrics.update(&source, |c| c.decode_errors += 1);
                tracing::warn!(%source, key, "bad cloud chunk: {reason}");
                None
            }
        }
    }

    /// Decodes an encoded frame, drops it if it is a duplicate, and fuses every frame of its source that is
    /// now in order. Returns the source to acknowledge.
    fn receive(&mut self, source: String, bytes: &[u8]) -> Option<String> {
        let admission = self.config.admission;
        if bytes.len() as u64 > admission.max_frame_bytes {
            self.metrics.update(&source, |c| c.oversized += 1);
            tracing::warn!(%source, bytes = bytes.len(), max = admission.max_frame_bytes, "frame over [admission] max_frame_bytes refused");
            return None;
        }
        let frame = match CloudFrame::decode(bytes) {
            Ok(frame) => frame,
            Err(reason) => {
                let version = matches!(
                    reason,
                    sitetwin_proto::ProtoError::UnsupportedVersion { .. }
                );
                self.metrics.update(&source, |c| {
                    c.decode_errors += 1;
                    c.version_mismatches += u64::from(version);
                });
                tracing::warn!(%source, "cannot decode cloud frame: {reason}");
                return None;
            }
        };
        let ahead_s = (frame.stamp_ns - sitetwin_bus::unix_now_ns()) as f64 / 1e9;
        if ahead_s > admission.max_future_s {
            self.metrics.update(&source, |c| c.future_stamps += 1);
            tracing::warn!(%source, seq = frame.seq, ahead_s, "frame stamped past [admission] max_future_s refused");
            return None;
        }
        let (seq, floor, stream_id) = (frame.seq, frame.oldest_queued_seq, frame.stream_id);
        let stream = self
            .order
            .entry(source.clone())
            .or_insert_with(|| SourceStream::new(stream_id));
        match stream.admit(stream_id) {
            Admit::Current => {}
            Admit::Restarted {
                previous,
                leftover,
                gaps,
            } => {
                tracing::info!(%source, previous, stream = stream_id, seq,
                    "the edge restarted with a fresh queue; its seqs start afresh");
                self.metrics.update(&source, |c| {
                    c.stream_restarts += 1;
                    c.gaps += gaps;
                });
                for (_, received) in leftover {
                    self.fuse(&source, received);
                }
                self.metrics.update(&source, |c| c.last_seq = None);
            }
            Admit::Retired => {
                self.metrics
                    .update(&source, |c| c.retired_stream_frames += 1);
                tracing::warn!(%source, stream = stream_id, seq,
                    "frame of an ended stream of this source (a late resend, or two agents with one name); not fused");
                return None;
            }
        }
        let received = Received {
            frame,
            wire_bytes: bytes.len(),
        };
        let offered = self
            .order
            .get_mut(&source)?
            .order_mut()
            .offer(seq, floor, received);
        if offered.duplicate {
            self.metrics.update(&source, |c| c.duplicates += 1);
            tracing::debug!(%source, seq, "duplicate frame (a resend); acknowledged, not fused");
        }
        if offered.gaps > 0 {
            self.metrics.update(&source, |c| c.gaps += offered.gaps);
            tracing::warn!(%source, seq, gaps = offered.gaps, "frames missing for good");
        }
        for (_, received) in offered.ready {
            self.fuse(&source, received);
        }
        if let Some(stream) = self.order.get(&source) {
            self.chunks.forget_below(&source, stream.order().ack().0);
        }
        Some(source)
    }

    /// Fuses whatever is still held at shutdown, in order; the holes count as gaps.
    fn drain_held(&mut self) {
        let sources: Vec<String> = self.order.keys().cloned().collect();
        for source in sources {
            let Some((ready, gaps)) = self.order.get_mut(&source).map(|s| s.order_mut().drain())
            else {
                continue;
            };
            self.metrics.update(&source, |c| c.gaps += gaps);
            for (_, received) in ready {
                self.fuse(&source, received);
            }
        }
    }

    /// Decodes a frame's points and fuses them into the map.
    fn fuse(&mut self, source: &str, received: Received) {
        let Received { frame, wire_bytes } = received;
        let started = Instant::now();
        self.metrics.update(source, |c| {
            if c.last_seq.is_some_and(|last| frame.seq <= last) {
                c.out_of_order += 1;
            }
            c.last_seq = Some(frame.seq);
        });
        let points = match frame.points() {
            Ok(points) => points,
            Err(reason) => {
                self.metrics.update(source, |c| c.decode_errors += 1);
                tracing::warn!(%source, seq = frame.seq, "cannot decode cloud payload: {reason}");
                return;
            }
        };
        let non_finite = points
            .xyz
            .iter()
            .filter(|p| !p.iter().all(|v| v.is_finite()))
            .count() as u64;
        if non_finite > 0 {
            self.metrics
                .update(source, |c| c.non_finite_points += non_finite);
            tracing::debug!(%source, seq = frame.seq, non_finite, "points not finite: left out of the map");
        }
        let Some(nominal) = frame.site_from_sensor else {
            self.metrics.update(source, |c| c.unregistered += 1);
            tracing::debug!(%source, seq = frame.seq, "frame without site pose; not fused");
            return;
        };
        let decoded = Decoded {
            frame,
            points,
            wire_bytes,
        };
        match self
            .calibrator
            .observe(source, &nominal, &decoded.points.xyz)
        {
            Step::Fuse(site_from_sensor) => self.fuse_points(source, decoded, &site_from_sensor),
            Step::Hold => {
                self.metrics.update(source, |c| c.held += 1);
                self.held
                    .entry(source.to_string())
                    .or_default()
                    .push(decoded);
            }
            Step::Resolved(calibration) => {
                let site_from_sensor = calibration.site_from_lidar();
                self.to_publish.push(calibration);
                for held in self.held.remove(source).unwrap_or_default() {
                    self.metrics.update(source, |c| c.held -= 1);
                    self.fuse_points(source, held, &site_from_sensor);
                }
                self.fuse_points(source, decoded, &site_from_sensor);
            }
        }
        tracing::trace!(%source, us = started.elapsed().as_micros() as u64, "received");
    }

    /// Fuses the frames still held for a registration the input's end cut short, with the extrinsic
    /// registered from what was gathered (the nominal one when that failed).
    fn release_held(&mut self) {
        let finished = self.calibrator.finish();
        let held: Vec<(String, Vec<Decoded>)> = self.held.drain().collect();
        for (source, frames) in held {
            let registered = finished
                .iter()
                .find(|c| c.source == source && c.outcome.is_ok())
                .map(SourceCalibration::site_from_lidar);
            for decoded in frames {
                self.metrics.update(&source, |c| c.held -= 1);
                let site_from_sensor = registered.unwrap_or_else(|| {
                    decoded
                        .frame
                        .site_from_sensor
                        .unwrap_or_else(Iso3::identity)
                });
                self.fuse_points(&source, decoded, &site_from_sensor);
            }
        }
        self.to_publish.extend(finished);
    }

    /// Fuses a decoded frame's points into the map with `site_from_sensor`, corrected by the source's
    /// refinement against the map (refined first when it is due).
    fn fuse_points(&mut self, source: &str, decoded: Decoded, site_from_sensor: &Iso3) {
        let Decoded {
            frame,
            points,
            wire_bytes,
        } = decoded;
        let carried = (
            &points,
            site_from_sensor,
            frame.calibration_stamp_ns,
            frame.stamp_ns,
        );
        if let Some(publication) =
            self.refiner
                .observe(&mut self.map, source, carried, unix_now_ns())
        {
            self.refined_to_publish.push(publication);
        }
        let site_from_sensor =
            &self
                .refiner
                .corrected(source, site_from_sensor, frame.calibration_stamp_ns);
        let site_points = transform_cloud(site_from_sensor, &points);
        // The edge removes self-filtered points before sending, so every received point may be fused.
        let t = site_from_sensor.translation.vector;
        let stats = self.map.source_id(source).and_then(|id| {
            let scan = ScanFrame {
                intensity: site_points.intensity.as_deref(),
                ..ScanFrame::new(&site_points.xyz, [t.x, t.y, t.z], frame.stamp_ns, id)
            };
            self.map.insert_frame(&scan)
        });
        let stats = match stats {
            Ok(stats) => stats,
            Err(reason) => {
                self.metrics.update(source, |c| c.decode_errors += 1);
                tracing::warn!(%source, seq = frame.seq, "cannot fuse frame: {reason}");
                return;
            }
        };
        self.fusion.add(&stats);
        self.site_clouds.add(source, &frame, &site_points);
        let fused = stats.points;
        self.newest_stamp_ns = self.newest_stamp_ns.max(frame.stamp_ns);
        let latency_ms = (unix_now_ns() - frame.sent_unix_ns) as f64 / 1e6;
        self.metrics.update(source, |c| {
            c.frames += 1;
            c.points += fused as u64;
            c.bytes += wire_bytes as u64;
            c.latency_ms.record(latency_ms);
        });
        tracing::trace!(%source, seq = frame.seq, fused, "fused");
    }
}

/// The source named by an edge key, or `None` (logged) for any other key.
fn edge_source(key: &str) -> Option<String> {
    match keys::parse(key) {
        Ok(ParsedKey::Edge { source, .. }) => Some(source),
        _ => {
            tracing::warn!(key, "cloud on an unexpected key; ignored");
            None
        }
    }
}
