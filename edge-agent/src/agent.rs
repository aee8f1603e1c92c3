//! The edge agent's publishing loop.

use crate::config::EdgeConfig;
use crate::queue::{Push, QueueError};
use crate::selffilter::filter_frame;
use crate::sender::{SendError, Sender};
use crate::source::{range_filter, SimSource, SiteSource, Source, SourceFrame};
use sitetwin_bus::{unix_now_ns, Bus, BusError, Qos, TypedPublisher};
use sitetwin_core::stats::LogHistogram;
use sitetwin_proto::codec::CodecError;
use sitetwin_proto::keys::{self, EdgeTopic, KeyError};
use sitetwin_proto::msg::{
    CloudFrame, FrameAck, Health, JointState, MachinePose, ServiceState, SourceStats,
};
use sitetwin_proto::WireMessage;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, watch};

/// Why the edge agent stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum EdgeError {
    /// Zenoh failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The site or source name cannot be used in a key.
    #[error(transparent)]
    Key(#[from] KeyError),
    /// The codec settings are invalid.
    #[error("codec: {0}")]
    Codec(#[from] CodecError),
    /// A setting is out of range.
    #[error("invalid edge config: {0}")]
    Config(String),
    /// The store-and-forward queue's files failed.
    #[error(transparent)]
    Queue(#[from] QueueError),
    /// The source could not be started.
    #[error("source {source_name}: {reason}")]
    Source {
        /// Source name.
        source_name: String,
        /// What failed.
        reason: String,
    },
}

/// Live counters, readable while the agent runs.
#[derive(Debug, Default)]
pub struct EdgeMetrics {
    /// Frames encoded and queued for the hub (each seq once, however often it is sent).
    pub frames: AtomicU64,
    /// Points of the queued frames.
    pub points: AtomicU64,
    /// Encoded bytes of the queued frames.
    pub cloud_bytes: AtomicU64,
    /// Frames the hub has acknowledged.
    pub acked_frames: AtomicU64,
    /// Frames put again because no acknowledgement came in time.
    pub resent_frames: AtomicU64,
    /// Frames dropped by the queue's policy when full (logged at WARN).
    pub dropped_frames: AtomicU64,
    /// Frames waiting in the queue for an acknowledgement.
    pub queue_frames: AtomicU64,
    /// Bytes in the queue.
    pub queue_bytes: AtomicU64,
    /// Frames the source produced that failed to encode (counted, skipped).
    pub encode_errors: AtomicU64,
    /// Points removed by the self-filter.
    pub self_filtered_points: AtomicU64,
    encode_ms: Mutex<LogHistogram>,
}

/// What a finished run did.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeReport {
    /// Frames queued for the hub (after a normal end: all acknowledged).
    pub frames: u64,
    /// Points of those frames.
    pub points: u64,
    /// All bytes this agent put on the wire (clouds, poses, joints, health).
    pub bytes_on_wire: u64,
    /// Encoded cloud bytes.
    pub cloud_bytes: u64,
    /// Frames that failed to encode.
    pub encode_errors: u64,
    /// Points the self-filter removed.
    pub self_filtered_points: u64,
    /// Wall time of the run.
    pub wall_s: f64,
}

struct Publishers {
    cloud: TypedPublisher<CloudFrame>,
    pose: TypedPublisher<MachinePose>,
    joints: TypedPublisher<JointState>,
    health: TypedPublisher<Health>,
}

/// An edge agent bound to a Zenoh session.
pub struct EdgeAgent {
    config: EdgeConfig,
    bus: Bus,
    metrics: Arc<EdgeMetrics>,
    self_filter_model: Option<sitetwin_sim::ExcavatorModel>,
}

impl EdgeAgent {
    /// An agent for `config` on `bus`.
    pub fn new(config: EdgeConfig, bus: Bus) -> Self {
        let self_filter_model = config.self_filter.model().ok();
        Self {
            config,
            bus,
            metrics: Arc::default(),
            self_filter_model,
        }
    }

    /// Shared live counters.
    pub fn metrics(&self) -> Arc<EdgeMetrics> {
        Arc::clone(&self.metrics)
    }

    /// Runs the configured simulator source (the loop, or the named scenario's sensor `source`) to its end
    /// (or until `stop` turns true).
    pub async fn run(self, stop: watch::Receiver<bool>) -> Result<EdgeReport, EdgeError> {
        if self.config.scenario.is_empty() {
            let source = SimSource::new(self.config.sim.clone());
            self.run_source(source, stop).await
        } else {
            let source =
                SiteSource::new(&self.config.scenario, &self.config.source, &self.config.sim)?;
            self.run_source(source, stop).await
        }
    }

    /// Runs any source to its end (or until `stop` turns true).
    pub async fn run_source<S: Source>(
        self,
        source: S,
        mut stop: watch::Receiver<bool>,
    ) -> Result<EdgeReport, EdgeError> {
        let started = Instant::now();
        let cfg = &self.config;
        cfg.validate()?;
        let publishers = Publishers {
            cloud: self
                .bus
                .publisher(
                    keys::edge(&cfg.site, &cfg.source, EdgeTopic::Cloud)?,
                    Qos::BULK,
                )
                .await?,
            pose: self
                .bus
                .publisher(
                    keys::edge(&cfg.site, &cfg.source, EdgeTopic::Pose)?,
                    Qos::STATE,
                )
                .await?,
            joints: self
                .bus
                .publisher(
                    keys::edge(&cfg.site, &cfg.source, EdgeTopic::Joints)?,
                    Qos::STATE,
                )
                .await?,
            health: self
                .bus
                .publisher(
                    keys::edge(&cfg.site, &cfg.source, EdgeTopic::Health)?,
                    Qos::HEALTH,
                )
                .await?,
        };
        let wait = Duration::from_secs_f64(cfg.wait_for_subscribers_s.max(0.0));
        if !publishers.cloud.wait_for_subscribers(wait).await {
            tracing::warn!(source = %cfg.source, "no subscriber for clouds after {wait:?}; publishing anyway");
        }

        // The source runs on its own thread; a small queue bounds memory when the link is slower.
        let (tx, mut rx) = mpsc::channel::<SourceFrame>(4);
        let producer = std::thread::Builder::new()
            .name(format!("source-{}", cfg.source))
            .spawn(move || {
                let mut source = source;
                while let Some(frame) = source.next_frame() {
                    if tx.blocking_send(frame).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| EdgeError::Source {
                source_name: cfg.source.clone(),
                reason: format!("cannot start its thread: {e}"),
            })?;

        let mut sender = Sender::open(&cfg.queue)?;
        let acks = self
            .bus
            .subscribe(&keys::hub_ack(&cfg.site, &cfg.source)?)
            .await?;
        let health_period = Duration::from_secs_f64(cfg.health_interval_s.max(0.1));
        let mut first_stamp: Option<(i64, Instant)> = None;
        let mut next_health_ns = i64::MIN;
        let mut last_health = Instant::now();
        let mut last_stamp_ns = 0;
        // An encoded frame that did not fit in the queue yet: the source waits until acks make room.
        let mut waiting: Option<Encoded> = None;
        let mut source_done = false;
        loop {
            self.offer(&mut sender, &mut waiting)?;
            let round = sender
                .send_due(&publishers.cloud)
                .await
                .map_err(EdgeError::from)?;
            self.metrics
                .resent_frames
                .fetch_add(round.resent, Ordering::Relaxed);
            self.note_queue(&sender);
            if source_done && waiting.is_none() && sender.is_drained() {
                break;
            }
            let wake = sender
                .next_resend()
                .unwrap_or_else(|| Instant::now() + health_period)
                .min(last_health + health_period);
            tokio::select! {
                frame = rx.recv(), if waiting.is_none() && !source_done => match frame {
                    Some(frame) => {
                        self.pace(&mut first_stamp, frame.stamp_ns).await;
                        waiting = self.prepare_frame(&publishers, &frame, sender.next_seq()).await?;
                        last_stamp_ns = frame.stamp_ns;
                        if frame.stamp_ns >= next_health_ns {
                            self.offer(&mut sender, &mut waiting)?;
                            self.publish_health(&publishers.health, ServiceState::Running, frame.stamp_ns, &sender).await?;
                            last_health = Instant::now();
                            next_health_ns = frame.stamp_ns + (cfg.health_interval_s * 1e9) as i64;
                        }
                    }
                    None => source_done = true,
                },
                sample = acks.recv_async() => {
                    if let Ok(sample) = sample {
                        self.apply_ack(&mut sender, &sample.payload().to_bytes())?;
                    }
                }
                _ = tokio::time::sleep_until(wake.into()) => {
                    // Frames arrive slowly or not at all (draining, a blocked source): health by wall clock.
                    if last_health.elapsed() >= health_period {
                        self.publish_health(&publishers.health, ServiceState::Running, last_stamp_ns, &sender).await?;
                        last_health = Instant::now();
                    }
                }
                _ = stop.changed() => break,
            }
        }
        drop(rx);
        let _ = producer.join();
        if let Some(lost) = waiting {
            self.metrics.dropped_frames.fetch_add(1, Ordering::Relaxed);
            tracing::warn!(
                seq = lost.seq,
                "stopped with a frame the full queue could not take; dropped"
            );
        }
        self.note_queue(&sender);
        let left = sender.stats();
        if left.frames > 0 {
            tracing::warn!(
                frames = left.frames,
                bytes = left.bytes,
                persistent = !cfg.queue.dir.as_os_str().is_empty(),
                "stopping with frames the hub has not acknowledged"
            );
        }
        self.publish_health(
            &publishers.health,
            ServiceState::Stopped,
            last_stamp_ns,
            &sender,
        )
        .await?;
        sender.close()?;

        let m = &self.metrics;
        Ok(EdgeReport {
            frames: m.frames.load(Ordering::Relaxed),
            points: m.points.load(Ordering::Relaxed),
            bytes_on_wire: self.bus.bytes_out(),
            cloud_bytes: m.cloud_bytes.load(Ordering::Relaxed),
            encode_errors: m.encode_errors.load(Ordering::Relaxed),
            self_filtered_points: m.self_filtered_points.load(Ordering::Relaxed),
            wall_s: started.elapsed().as_secs_f64(),
        })
    }

    /// Moves the waiting frame into the queue if it fits now.
    fn offer(&self, sender: &mut Sender, waiting: &mut Option<Encoded>) -> Result<(), EdgeError> {
        let Some(frame) = waiting.take() else {
            return Ok(());
        };
        let dropped_before = sender.stats().dropped_frames;
        match sender.push(&frame.bytes)? {
            Push::Queued { seq } => {
                let m = &self.metrics;
                m.frames.fetch_add(1, Ordering::Relaxed);
                m.points.fetch_add(frame.points, Ordering::Relaxed);
                m.cloud_bytes
                    .fetch_add(frame.bytes.len() as u64, Ordering::Relaxed);
                let dropped = sender.stats().dropped_frames - dropped_before;
                m.dropped_frames.fetch_add(dropped, Ordering::Relaxed);
                tracing::trace!(
                    seq,
                    points = frame.points,
                    bytes = frame.bytes.len(),
                    "frame queued"
                );
            }
            Push::Full => {
                if !frame.blocked_logged {
                    tracing::warn!(seq = frame.seq, "queue full of frames that may not be dropped; source blocked until the hub acknowledges");
                }
                *waiting = Some(Encoded {
                    blocked_logged: true,
                    ..frame
                });
            }
        }
        Ok(())
    }

    fn apply_ack(&self, sender: &mut Sender, bytes: &[u8]) -> Result<(), EdgeError> {
        match FrameAck::decode(bytes) {
            Ok(ack) if ack.source == self.config.source => {
                let acked = sender.on_ack(&ack)?;
                self.metrics
                    .acked_frames
                    .fetch_add(acked, Ordering::Relaxed);
            }
            Ok(ack) => {
                tracing::warn!(source = %ack.source, "acknowledgement for another source; ignored")
            }
            Err(e) => tracing::warn!("cannot decode a frame acknowledgement: {e}"),
        }
        Ok(())
    }

    fn note_queue(&self, sender: &Sender) {
        let s = sender.stats();
        self.metrics.queue_frames.store(s.frames, Ordering::Relaxed);
        self.metrics.queue_bytes.store(s.bytes, Ordering::Relaxed);
    }

    /// Sleeps so capture time advances at `speed_factor` × real time (no-op at 0).
    async fn pace(&self, first: &mut Option<(i64, Instant)>, stamp_ns: i64) {
        if self.config.speed_factor <= 0.0 {
            return;
        }
        let (t0, wall0) = *first.get_or_insert((stamp_ns, Instant::now()));
        let due =
            Duration::from_secs_f64((stamp_ns - t0).max(0) as f64 / 1e9 / self.config.speed_factor);
        tokio::time::sleep_until((wall0 + due).into()).await;
    }

    /// Publishes the frame's pose and joints (live, higher priority) and encodes its cloud under `seq`;
    /// `None` when the cloud does not encode (counted).
    async fn prepare_frame(
        &self,
        p: &Publishers,
        frame: &SourceFrame,
        seq: u64,
    ) -> Result<Option<Encoded>, EdgeError> {
        let cfg = &self.config;
        if let Some(site_from_machine) = frame.site_from_machine {
            p.pose
                .put(&MachinePose {
                    site: cfg.site.clone(),
                    source: cfg.source.clone(),
                    stamp_ns: frame.stamp_ns,
                    site_from_machine,
                    covariance: None,
                })
                .await?;
        }
        if !frame.joints.is_empty() {
            p.joints
                .put(&JointState {
                    site: cfg.site.clone(),
                    source: cfg.source.clone(),
                    stamp_ns: frame.stamp_ns,
                    names: frame.joints.iter().map(|(n, _)| n.clone()).collect(),
                    positions_rad: frame.joints.iter().map(|(_, a)| *a).collect(),
                    velocities_rad_s: Vec::new(),
                })
                .await?;
        }

        let cloud = range_filter(&frame.cloud, cfg.filter.min_range_m, cfg.filter.max_range_m);
        let cloud = match (&self.self_filter_model, cfg.self_filter.enabled) {
            (Some(model), true) => {
                let ranged = SourceFrame {
                    cloud,
                    ..frame.clone()
                };
                let (kept, removed) = filter_frame(&ranged, model, cfg.self_filter.padding_m);
                self.metrics
                    .self_filtered_points
                    .fetch_add(removed, Ordering::Relaxed);
                kept
            }
            _ => cloud,
        };
        let encode_started = Instant::now();
        let site_from_sensor = frame
            .site_from_machine
            .map(|m| m * frame.machine_from_sensor);
        let encoded = CloudFrame::with_cloud(
            &cfg.site,
            &cfg.source,
            &frame.frame_id,
            seq,
            frame.stamp_ns,
            &cloud,
            cfg.codec.spec(),
            site_from_sensor,
        );
        let cloud_frame = match encoded {
            Ok(f) => f,
            Err(e) => {
                self.metrics.encode_errors.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(source = %cfg.source, seq, "frame not encoded: {e}");
                return Ok(None);
            }
        };
        if let Ok(mut h) = self.metrics.encode_ms.lock() {
            h.record(encode_started.elapsed().as_secs_f64() * 1e3);
        }
        Ok(Some(Encoded {
            seq,
            points: cloud.len() as u64,
            bytes: cloud_frame.encode(),
            blocked_logged: false,
        }))
    }

    async fn publish_health(
        &self,
        publisher: &TypedPublisher<Health>,
        state: ServiceState,
        data_stamp_ns: i64,
        sender: &Sender,
    ) -> Result<(), EdgeError> {
        let m = &self.metrics;
        let next_seq = sender.next_seq();
        let queue = sender.stats();
        let count = |c: &AtomicU64| c.load(Ordering::Relaxed) as f64;
        let encode_p50 = m
            .encode_ms
            .lock()
            .ok()
            .and_then(|h| h.quantile(0.5))
            .unwrap_or(0.0);
        let health = Health {
            site: self.config.site.clone(),
            service: "edge".into(),
            instance: self.config.source.clone(),
            stamp_ns: unix_now_ns(),
            state,
            sources: vec![SourceStats {
                source: self.config.source.clone(),
                stage: "edge".into(),
                frames: m.frames.load(Ordering::Relaxed),
                points: m.points.load(Ordering::Relaxed),
                bytes: m.cloud_bytes.load(Ordering::Relaxed),
                decode_errors: m.encode_errors.load(Ordering::Relaxed),
                gaps: 0,
                last_seq: next_seq.saturating_sub(1),
                ..Default::default()
            }],
            data_stamp_ns,
            gauges: BTreeMap::from([
                ("encode_ms_p50".to_string(), encode_p50),
                ("bytes_on_wire".to_string(), self.bus.bytes_out() as f64),
                (
                    "self_filtered_points".to_string(),
                    m.self_filtered_points.load(Ordering::Relaxed) as f64,
                ),
                ("queue_frames".to_string(), queue.frames as f64),
                ("queue_bytes".to_string(), queue.bytes as f64),
                ("acked_frames".to_string(), count(&m.acked_frames)),
                ("resent_frames".to_string(), count(&m.resent_frames)),
                ("dropped_frames".to_string(), count(&m.dropped_frames)),
                ("corrupt_records".to_string(), queue.corrupt_records as f64),
                // Every seq below this is acknowledged (or dropped).
                (
                    "acked_below_seq".to_string(),
                    sender.oldest_held_seq() as f64,
                ),
            ]),
        };
        publisher.put(&health).await?;
        if state == ServiceState::Stopped || queue.frames > 0 {
            tracing::info!(
                frames = m.frames.load(Ordering::Relaxed),
                acked = m.acked_frames.load(Ordering::Relaxed),
                queued = queue.frames,
                queue_bytes = queue.bytes,
                resent = m.resent_frames.load(Ordering::Relaxed),
                dropped = m.dropped_frames.load(Ordering::Relaxed),
                encode_ms_p50 = encode_p50,
                "edge health"
            );
        }
        Ok(())
    }
}

/// An encoded frame on its way into the queue.
struct Encoded {
    seq: u64,
    points: u64,
    bytes: Vec<u8>,
    /// Whether the WARN for a blocked source was logged for this frame.
    blocked_logged: bool,
}

impl From<SendError> for EdgeError {
    fn from(e: SendError) -> Self {
        match e {
            SendError::Queue(e) => EdgeError::Queue(e),
            SendError::Bus(e) => EdgeError::Bus(e),
        }
    }
}
