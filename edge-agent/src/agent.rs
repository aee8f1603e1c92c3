//! The edge agent's publishing loop.

mod health;
mod metrics;

pub use metrics::{EdgeMetrics, EdgeReport};

use crate::calibration::AppliedCalibration;
use crate::config::EdgeConfig;
use crate::forward::{Encoded, Forward};
use crate::input::InputKind;
use crate::queue::QueueError;
use crate::sender::{CloudOut, SendError, Sender};
use crate::source::{
    BagSource, FileSource, InputStats, Ros2LiveSource, SimSource, SiteSource, Source, SourceError,
    SourceFrame,
};
use sitetwin_bus::{Bus, BusError, Qos, TypedPublisher};
use sitetwin_proto::codec::CodecError;
use sitetwin_proto::keys::{self, EdgeTopic, KeyError};
use sitetwin_proto::msg::{CloudFrame, Health, JointState, MachinePose, ServiceState};
use sitetwin_proto::WireMessage;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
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
    /// The input ended, but the hub's acknowledgements stopped advancing before it had every frame.
    #[error(
        "source {source_name}: the hub has not received {frames} frame(s) (from seq {oldest_seq}) and no \
         acknowledgement advanced for {waited_s} s; an on-disk queue keeps them for the next run \
         (queue.drain_timeout_s)"
    )]
    Undelivered {
        /// Source name.
        source_name: String,
        /// Frames the hub has not received.
        frames: u64,
        /// The oldest of them.
        oldest_seq: u64,
        /// How long the agent waited.
        waited_s: f64,
    },
    /// The source could not be started.
    #[error("source {source_name}: {reason}")]
    Source {
        /// Source name.
        source_name: String,
        /// What failed.
        reason: String,
    },
}

struct Publishers {
    pose: TypedPublisher<MachinePose>,
    joints: TypedPublisher<JointState>,
    health: TypedPublisher<Health>,
}

/// An edge agent bound to a Zenoh session.
pub struct EdgeAgent {
    config: EdgeConfig,
    bus: Bus,
    metrics: Arc<EdgeMetrics>,
    source_stats: Arc<InputStats>,
    filter: crate::process::FrameFilter,
    lockstep: Option<crate::lockstep::Member>,
    end_input: Option<watch::Receiver<bool>>,
}

impl EdgeAgent {
    /// An agent for `config` on `bus`.
    pub fn new(config: EdgeConfig, bus: Bus) -> Self {
        let filter = crate::process::FrameFilter::new(&config);
        Self {
            config,
            bus,
            metrics: Arc::default(),
            source_stats: Arc::default(),
            filter,
            lockstep: None,
            end_input: None,
        }
    }

    /// Ends the input early once `end` turns true: the agent reads no further frame, then forwards
    /// what it has queued until the hub acknowledges it, as at the input's own end (a Ctrl-C that
    /// loses nothing). `stop` in [`Self::run`], by contrast, stops forwarding too.
    pub fn ending_input_on(mut self, end: watch::Receiver<bool>) -> Self {
        self.end_input = Some(end);
        self
    }

    /// Runs this agent on `member`'s shared capture clock: a frame goes out only once every other
    /// member has reached its capture time less the clock's slack (see [`crate::lockstep`]).
    pub fn in_lockstep(mut self, member: crate::lockstep::Member) -> Self {
        self.lockstep = Some(member);
        self
    }

    /// Shared live counters.
    pub fn metrics(&self) -> Arc<EdgeMetrics> {
        Arc::clone(&self.metrics)
    }

    /// Runs the configured input to its end (or until `stop` turns true): the simulator (the loop,
    /// or the named scenario's sensor `source`), a ROS 2 bag, or point-cloud files.
    pub async fn run(self, stop: watch::Receiver<bool>) -> Result<EdgeReport, EdgeError> {
        let input = &self.config.input;
        let source_error = |e: SourceError| EdgeError::Source {
            source_name: self.config.source.clone(),
            reason: e.to_string(),
        };
        match input.kind {
            InputKind::Bag => {
                let source = BagSource::open(input).map_err(source_error)?;
                self.run_source(source, stop).await
            }
            InputKind::Files => {
                let source = FileSource::open(input).map_err(source_error)?;
                self.run_source(source, stop).await
            }
            InputKind::Ros2 => {
                let source = Ros2LiveSource::new(input).map_err(source_error)?;
                self.run_source(source, stop).await
            }
            InputKind::Sim if self.config.scenario.is_empty() => {
                let source = SimSource::new(self.config.sim.clone());
                self.run_source(source, stop).await
            }
            InputKind::Sim => {
                let source =
                    SiteSource::new(&self.config.scenario, &self.config.source, &self.config.sim)?;
                self.run_source(source, stop).await
            }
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
        let cloud = self
            .publisher::<CloudFrame>(EdgeTopic::Cloud, Qos::BULK)
            .await?;
        let publishers = Publishers {
            pose: self.publisher(EdgeTopic::Pose, Qos::STATE).await?,
            joints: self.publisher(EdgeTopic::Joints, Qos::STATE).await?,
            health: self.publisher(EdgeTopic::Health, Qos::HEALTH).await?,
        };
        let wait = Duration::from_secs_f64(cfg.wait_for_subscribers_s.max(0.0));
        if !cloud.wait_for_subscribers(wait).await {
            tracing::warn!(source = %cfg.source, "no subscriber for clouds after {wait:?}; publishing anyway");
        }

        // The source runs on its own thread; a small queue bounds memory when the link is slower.
        let (tx, mut rx) = mpsc::channel::<SourceFrame>(4);
        let stats = Arc::clone(&self.source_stats);
        let source_name = cfg.source.clone();
        let stop_source = Arc::new(AtomicBool::new(false));
        let mut source = source;
        source.set_stop_flag(Arc::clone(&stop_source));
        let producer = std::thread::Builder::new()
            .name(format!("source-{}", cfg.source))
            .spawn(move || {
                let mut sink = |frame| tx.blocking_send(frame).is_ok();
                if let Err(e) = source.produce(stats.as_ref(), &mut sink) {
                    tracing::error!(source = %source_name, "source stopped: {e}");
                    stats.decode_errors.fetch_add(1, Ordering::Relaxed);
                }
            })
            .map_err(|e| EdgeError::Source {
                source_name: cfg.source.clone(),
                reason: format!("cannot start its thread: {e}"),
            })?;

        let mut pose = crate::PoseEstimator::new(cfg.pose.clone())
            .map_err(|e| EdgeError::Config(e.to_string()))?;
        let sender = Sender::open(&cfg.queue)?;
        let mut next_seq = sender.next_seq();
        self.metrics.next_seq.store(next_seq, Ordering::Relaxed);
        let forward = Forward {
            sender,
            cloud: CloudOut {
                whole: cloud,
                chunks: self.publisher(EdgeTopic::CloudChunk, Qos::BULK).await?,
                chunk_bytes: cfg.queue.chunk_bytes as usize,
            },
            acks: self
                .bus
                .subscribe(&keys::hub_ack(&cfg.site, &cfg.source)?)
                .await?,
            metrics: Arc::clone(&self.metrics),
            source: cfg.source.clone(),
            link_reopened: self.bus.link().reopened(),
            drain_timeout: Duration::from_secs_f64(cfg.queue.drain_timeout_s),
        };
        // The hub's calibrations of this source, applied to every later frame (`apply_calibration`).
        let calibrations = match cfg.apply_calibration {
            true => Some(
                self.bus
                    .subscribe(&keys::edge(&cfg.site, &cfg.source, EdgeTopic::Calibration)?)
                    .await?,
            ),
            false => None,
        };
        let mut calibration = AppliedCalibration::default();
        let (frames_tx, frames_rx) = mpsc::channel::<Encoded>(2);
        let mut forward = tokio::spawn(forward.run(frames_rx, stop.clone()));

        let health_period = Duration::from_secs_f64(cfg.health_interval_s.max(0.1));
        let mut first_stamp: Option<(i64, Instant)> = None;
        let mut next_health_ns = i64::MIN;
        let mut last_stamp_ns = 0;
        let mut read_any = false;
        let mut end_input = self.end_input.clone();
        loop {
            let frame = tokio::select! {
                frame = rx.recv() => match frame { Some(f) => f, None => break },
                _ = stop.changed() => break,
                _ = ended(&mut end_input) => {
                    tracing::info!(source = %cfg.source, "input ended early; forwarding what is queued");
                    break;
                }
            };
            let mut frame = frame;
            if let Some(calibrations) = &calibrations {
                while let Ok(Some(sample)) = calibrations.try_recv() {
                    calibration.take(&cfg.site, &cfg.source, &sample.payload().to_bytes());
                }
                self.count_calibrations(&calibration);
            }
            frame.machine_from_sensor = calibration.machine_from_sensor(&frame.machine_from_sensor);
            self.estimate_pose(&mut pose, &mut frame);
            self.pace(&mut first_stamp, frame.stamp_ns).await;
            let prepared = self
                .prepare_frame(&publishers, &frame, &calibration, next_seq)
                .await?;
            if let Some(encoded) = prepared {
                next_seq += 1;
                // Waits only while the queue is full of frames it may not drop.
                if frames_tx.send(encoded).await.is_err() {
                    break; // the forwarding task ended (stop, or an error it returns below)
                }
            }
            last_stamp_ns = frame.stamp_ns;
            read_any = true;
            if frame.stamp_ns >= next_health_ns {
                self.publish_health(&publishers.health, ServiceState::Running, frame.stamp_ns)
                    .await?;
                next_health_ns = frame.stamp_ns + (cfg.health_interval_s * 1e9) as i64;
            }
        }
        drop(rx);
        if let Some(member) = &self.lockstep {
            member.leave();
        }
        stop_source.store(true, Ordering::Relaxed);
        let _ = producer.join();
        drop(frames_tx);
        // The source is done: wait for the hub to acknowledge the queue, with health by wall clock.
        let mut tick = tokio::time::interval(health_period);
        let forwarded = loop {
            tokio::select! {
                done = &mut forward => break done,
                _ = tick.tick() => {
                    self.publish_health(&publishers.health, ServiceState::Running, last_stamp_ns)
                        .await?;
                }
            }
        };
        forwarded.map_err(|e| EdgeError::Config(format!("forwarding task failed: {e}")))??;
        self.publish_health(&publishers.health, ServiceState::Stopped, last_stamp_ns)
            .await?;

        let m = &self.metrics;
        Ok(EdgeReport {
            frames: m.frames.load(Ordering::Relaxed),
            points: m.points.load(Ordering::Relaxed),
            bytes_on_wire: self.bus.bytes_out(),
            cloud_bytes: m.cloud_bytes.load(Ordering::Relaxed),
            encode_errors: m.encode_errors.load(Ordering::Relaxed),
            self_filtered_points: m.self_filtered_points.load(Ordering::Relaxed),
            self_filter_unposed_frames: m.self_filter_unposed_frames.load(Ordering::Relaxed),
            input_errors: self.source_stats.decode_errors.load(Ordering::Relaxed),
            frames_without_pose: m.frames_without_pose.load(Ordering::Relaxed),
            input_loss: self.source_stats.loss(),
            resent_frames: m.resent_frames.load(Ordering::Relaxed),
            transport_closures: self.bus.link().closures(),
            transport_reopens: self.bus.link().reopens(),
            wall_s: started.elapsed().as_secs_f64(),
            last_stamp_ns: read_any.then_some(last_stamp_ns),
        })
    }

    /// A publisher on this source's `topic`.
    async fn publisher<M: sitetwin_proto::WireMessage>(
        &self,
        topic: EdgeTopic,
        qos: Qos,
    ) -> Result<TypedPublisher<M>, EdgeError> {
        let key = keys::edge(&self.config.site, &self.config.source, topic)?;
        Ok(self.bus.publisher(key, qos).await?)
    }

    /// Replaces the frame's pose with the estimator's at its capture time (the EKF on its GNSS and
    /// IMU, or the source's poses, per `[pose] mode`) and de-skews its points with the trajectory.
    /// Without a pose yet the frame goes out without one (the hub holds it back), counted.
    fn estimate_pose(&self, pose: &mut crate::PoseEstimator, frame: &mut SourceFrame) {
        for fix in &frame.gnss {
            pose.ingest_gnss(fix.stamp_ns, &fix.position, fix.sigma_m);
            // A dual-antenna heading refines a running filter; the start stays the course over
            // ground (levelling at the first fix would use an accelerating machine's tilted
            // specific force). See edge-agent/tests/pose.rs.
            if let (Some(yaw_rad), true) = (fix.heading_rad, pose.state().is_some()) {
                pose.ingest_heading(fix.stamp_ns, yaw_rad, fix.heading_sigma_rad);
            }
        }
        for s in &frame.imu {
            pose.ingest_imu(s.stamp_ns, s.gyro_rad_s, s.accel_m_s2);
        }
        if let Some(p) = frame.site_from_machine {
            pose.ingest_source_pose(frame.stamp_ns, p);
        }
        match pose.site_from_machine_at(frame.stamp_ns) {
            Ok(p) => {
                frame.site_from_machine = Some(p);
                frame.pose_covariance = match self.config.pose.mode {
                    crate::PoseMode::Ekf => pose.pose_covariance(),
                    _ => None,
                };
            }
            Err(e) => {
                if self
                    .metrics
                    .frames_without_pose
                    .fetch_add(1, Ordering::Relaxed)
                    == 0
                {
                    tracing::warn!(source = %self.config.source, "no machine pose yet: {e}");
                }
                frame.site_from_machine = None;
            }
        }
        let Some(times) = frame.time_offset_s.as_deref() else {
            return;
        };
        match pose.deskew_frame(
            &frame.cloud,
            times,
            frame.stamp_ns,
            &frame.machine_from_sensor,
        ) {
            Ok(cloud) => frame.cloud = cloud,
            Err(e) => {
                self.metrics.deskew_errors.fetch_add(1, Ordering::Relaxed);
                tracing::debug!(source = %self.config.source, "frame not de-skewed: {e}");
            }
        }
    }

    /// Waits for the other agents on the shared clock, if any, then sleeps so capture time advances at
    /// `speed_factor` × real time (no sleep at 0).
    async fn pace(&self, first: &mut Option<(i64, Instant)>, stamp_ns: i64) {
        if let Some(member) = &self.lockstep {
            member.wait_turn(stamp_ns).await;
        }
        if self.config.speed_factor <= 0.0 {
            return;
        }
        let (t0, wall0) = *first.get_or_insert((stamp_ns, Instant::now()));
        let due =
            Duration::from_secs_f64((stamp_ns - t0).max(0) as f64 / 1e9 / self.config.speed_factor);
        tokio::time::sleep_until((wall0 + due).into()).await;
    }

    /// Copies the calibration counters into the metrics.
    fn count_calibrations(&self, calibration: &AppliedCalibration) {
        let m = &self.metrics;
        m.calibrations_applied
            .store(calibration.applied, Ordering::Relaxed);
        m.calibrations_refused
            .store(calibration.refused, Ordering::Relaxed);
        m.calibration_stamp_ns
            .store(calibration.stamp_ns, Ordering::Relaxed);
    }

    /// Publishes the frame's pose and joints (live, higher priority) and encodes its cloud under `seq`,
    /// its `site_from_sensor` with `calibration` applied and stamped; `None` when the cloud does not
    /// encode (counted).
    async fn prepare_frame(
        &self,
        p: &Publishers,
        frame: &SourceFrame,
        calibration: &AppliedCalibration,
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
                    covariance: frame.pose_covariance,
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
                    bucket_tip_site_m: frame
                        .site_from_machine
                        .zip(self.filter.bucket_tip_machine_m(frame))
                        .map(|(site_from_machine, tip)| {
                            let p = site_from_machine * nalgebra::Point3::from(tip);
                            [p.x, p.y, p.z]
                        }),
                })
                .await?;
        }

        let filtered = self.filter.apply(frame);
        let m = &self.metrics;
        m.points_in
            .fetch_add(frame.cloud.len() as u64, Ordering::Relaxed);
        m.self_filtered_points
            .fetch_add(filtered.self_filtered, Ordering::Relaxed);
        if filtered.self_filter_unposed {
            let n = m.self_filter_unposed_frames.fetch_add(1, Ordering::Relaxed);
            if n.is_power_of_two() || n == 0 {
                tracing::warn!(
                    source = %cfg.source, frames = n + 1,
                    "self-filter on, but no swing, boom, arm and bucket reading at the frame's time: \
                     the machine's own points go out (is [input] joint_map right for its JointState names?)"
                );
            }
        }
        m.voxel_removed_points
            .fetch_add(filtered.voxel_removed, Ordering::Relaxed);
        m.range_removed_points
            .fetch_add(filtered.range_removed, Ordering::Relaxed);
        let cloud = filtered.cloud;
        let encode_started = Instant::now();
        let site_from_sensor = frame
            .site_from_machine
            .map(|m| calibration.site_from_sensor(&m, &frame.machine_from_sensor));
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
        let mut cloud_frame = match encoded {
            Ok(f) => f,
            Err(e) => {
                self.metrics.encode_errors.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(source = %cfg.source, seq, "frame not encoded: {e}");
                return Ok(None);
            }
        };
        cloud_frame.calibration_stamp_ns = calibration.stamp_ns;
        if let Ok(mut h) = self.metrics.encode_ms.lock() {
            h.record(encode_started.elapsed().as_secs_f64() * 1e3);
        }
        Ok(Some(Encoded {
            seq,
            points: cloud.len() as u64,
            bytes: cloud_frame.encode(),
        }))
    }
}

impl From<SendError> for EdgeError {
    fn from(e: SendError) -> Self {
        match e {
            SendError::Queue(e) => EdgeError::Queue(e),
            SendError::Bus(e) => EdgeError::Bus(e),
        }
    }
}

/// Resolves once `end` holds true (never without a receiver, or once its sender is gone).
async fn ended(end: &mut Option<watch::Receiver<bool>>) {
    let Some(rx) = end else {
        return std::future::pending().await;
    };
    if rx.wait_for(|v| *v).await.is_err() {
        std::future::pending::<()>().await;
    }
}
