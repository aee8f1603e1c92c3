//! The edge agent's `Health`: every counter of the agent, its queue and its link as gauges.

use super::{EdgeAgent, EdgeError};
use sitetwin_bus::{unix_now_ns, TypedPublisher};
use sitetwin_proto::msg::{Health, ServiceState, SourceStats};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};

impl EdgeAgent {
    pub(super) async fn publish_health(
        &self,
        publisher: &TypedPublisher<Health>,
        state: ServiceState,
        data_stamp_ns: i64,
    ) -> Result<(), EdgeError> {
        let m = &self.metrics;
        let count = |c: &AtomicU64| c.load(Ordering::Relaxed) as f64;
        let encode_p50 = m
            .encode_ms
            .lock()
            .ok()
            .and_then(|h| h.quantile(0.5))
            .unwrap_or(0.0);
        let loss = self.source_stats.loss();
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
                last_seq: m.next_seq.load(Ordering::Relaxed).saturating_sub(1),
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
                ("points_in".to_string(), count(&m.points_in)),
                (
                    "self_filter_unposed_frames".to_string(),
                    count(&m.self_filter_unposed_frames),
                ),
                (
                    "voxel_removed_points".to_string(),
                    count(&m.voxel_removed_points),
                ),
                (
                    "range_removed_points".to_string(),
                    count(&m.range_removed_points),
                ),
                (
                    "input_decode_errors".to_string(),
                    self.source_stats.decode_errors.load(Ordering::Relaxed) as f64,
                ),
                // Messages a live ROS 2 publisher numbered but that never arrived.
                (
                    "input_seq_gaps".to_string(),
                    count(&self.source_stats.seq_gaps),
                ),
                // What a damaged input file (a bag cut short) lost.
                ("input_damaged_regions".to_string(), loss.regions as f64),
                ("input_lost_messages".to_string(), loss.messages as f64),
                ("input_lost_bytes".to_string(), loss.bytes as f64),
                ("input_lost_span_s".to_string(), loss.span_s),
                // Frames whose source gave no pose (the EKF may still give one).
                (
                    "input_frames_without_pose".to_string(),
                    count(&self.source_stats.frames_without_pose),
                ),
                (
                    "frames_without_pose".to_string(),
                    m.frames_without_pose.load(Ordering::Relaxed) as f64,
                ),
                (
                    "deskew_errors".to_string(),
                    m.deskew_errors.load(Ordering::Relaxed) as f64,
                ),
                ("queue_frames".to_string(), count(&m.queue_frames)),
                ("queue_bytes".to_string(), count(&m.queue_bytes)),
                ("queue_file_bytes".to_string(), count(&m.queue_file_bytes)),
                ("acked_frames".to_string(), count(&m.acked_frames)),
                ("resent_frames".to_string(), count(&m.resent_frames)),
                (
                    "resend_backoff_s".to_string(),
                    count(&m.resend_backoff_ms) / 1000.0,
                ),
                ("dropped_frames".to_string(), count(&m.dropped_frames)),
                ("corrupt_records".to_string(), count(&m.corrupt_records)),
                // Every seq below this is acknowledged (or dropped).
                ("acked_below_seq".to_string(), count(&m.acked_below_seq)),
                (
                    "calibrations_applied".to_string(),
                    count(&m.calibrations_applied),
                ),
                (
                    "calibrations_refused".to_string(),
                    count(&m.calibrations_refused),
                ),
            ])
            .into_iter()
            .chain(self.bus.link().gauges())
            .collect(),
        };
        publisher.put(&health).await?;
        let level_info = state == ServiceState::Stopped;
        let (frames, acked, queued) = (
            m.frames.load(Ordering::Relaxed),
            m.acked_frames.load(Ordering::Relaxed),
            m.queue_frames.load(Ordering::Relaxed),
        );
        let (resent, dropped) = (
            m.resent_frames.load(Ordering::Relaxed),
            m.dropped_frames.load(Ordering::Relaxed),
        );
        if level_info {
            tracing::info!(
                frames,
                acked,
                queued,
                resent,
                dropped,
                encode_ms_p50 = encode_p50,
                "edge stopped"
            );
        } else {
            tracing::debug!(
                frames,
                acked,
                queued,
                resent,
                dropped,
                encode_ms_p50 = encode_p50,
                "edge health"
            );
        }
        Ok(())
    }
}
