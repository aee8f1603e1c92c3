//! The hub's output: acknowledgements (received and durable), calibrations, changed tiles and `Health`.

use super::{Decoded, FusionHub, HubError, Received};
use crate::order::{InOrder, SourceStream};
use crate::refine::SourceKind;
use crate::snapshot::{StreamPos, StreamSeqs};
use sitetwin_bus::{unix_now_ns, Qos, TypedPublisher};
use sitetwin_proto::keys::{self, EdgeTopic};
use sitetwin_proto::msg::{CalibrationParent, FrameAck, Health, SensorCalibration, ServiceState};
use std::collections::{BTreeMap, HashMap};

impl FusionHub {
    /// Publishes each ended registration as the source's `SensorCalibration` (parent: site), so its edge
    /// and anyone else can use it, and each accepted refinement against the map (method `gicp`).
    pub(super) async fn publish_calibrations(&mut self) -> Result<(), HubError> {
        for done in std::mem::take(&mut self.to_publish) {
            let Ok(reg) = &done.outcome else {
                continue;
            };
            let calibration = SensorCalibration {
                site: self.config.site.clone(),
                source: done.source.clone(),
                sensor_frame_id: format!("{}/lidar", done.source),
                stamp_ns: unix_now_ns(),
                parent: CalibrationParent::Site,
                parent_from_sensor: reg.site_from_lidar,
                covariance: None,
                method: "spheres".into(),
                residual_m: reg.rms_m,
            };
            let key = keys::edge(&self.config.site, &done.source, EdgeTopic::Calibration)?;
            self.bus.put(&key, &calibration, Qos::STATE).await?;
        }
        for refined in std::mem::take(&mut self.refined_to_publish) {
            let calibration = SensorCalibration {
                site: self.config.site.clone(),
                source: refined.source.clone(),
                sensor_frame_id: format!("{}/lidar", refined.source),
                stamp_ns: refined.stamp_ns,
                parent: match refined.kind {
                    SourceKind::Fixed => CalibrationParent::Site,
                    SourceKind::Moving => CalibrationParent::SiteCorrection,
                },
                parent_from_sensor: refined.parent_from_sensor,
                covariance: None,
                method: "gicp".into(),
                residual_m: refined.residual_m,
            };
            let key = keys::edge(&self.config.site, &refined.source, EdgeTopic::Calibration)?;
            self.bus.put(&key, &calibration, Qos::STATE).await?;
        }
        Ok(())
    }

    /// Tells `source`'s edge what has been received (not to be sent again) and what is durable (to be
    /// deleted from its queue), and publishes the registrations that ended and the site-frame clouds fused
    /// since the last call.
    pub(super) async fn publish_ack(&mut self, source: &str) -> Result<(), HubError> {
        self.publish_calibrations().await?;
        self.site_clouds
            .publish(&self.bus, &self.config.site)
            .await?;
        let Some(stream) = self.order.get(source) else {
            return Ok(());
        };
        let (next_expected_seq, held) = stream.order().ack();
        // Durable: in a written snapshot; with snapshots off, fused (a crash loses the map anyway).
        let durable = self
            .snapshots
            .durable_before(source, stream.id())
            .unwrap_or_else(|| fused_before(source, stream.order(), &self.held))
            .min(next_expected_seq);
        let ack = FrameAck {
            site: self.config.site.clone(),
            source: source.to_string(),
            stamp_ns: unix_now_ns(),
            next_expected_seq,
            held,
            durable_before_seq: Some(durable),
            stream_id: stream.id(),
        };
        self.bus
            .put(&keys::hub_ack(&self.config.site, source)?, &ack, Qos::STATE)
            .await?;
        Ok(())
    }

    /// Acknowledges every source seen (after a snapshot made more frames durable, and at shutdown).
    pub(super) async fn publish_all_acks(&mut self) -> Result<(), HubError> {
        let sources: Vec<String> = self.order.keys().cloned().collect();
        for source in sources {
            self.publish_ack(&source).await?;
        }
        Ok(())
    }

    /// Publishes the layer groups that are due (all of them with `flush`, at shutdown).
    pub(super) async fn publish_dirty_tiles(&mut self, flush: bool) -> Result<(), HubError> {
        let newest = self.newest_stamp_ns;
        self.tiles
            .publish(&self.bus, &self.config.site, &mut self.map, newest, flush)
            .await
    }

    pub(super) async fn publish_health(
        &self,
        publisher: &TypedPublisher<Health>,
        state: ServiceState,
    ) -> Result<(), HubError> {
        let snapshot = self.metrics.snapshot();
        let health = Health {
            site: self.config.site.clone(),
            service: "hub".into(),
            instance: "hub".into(),
            stamp_ns: unix_now_ns(),
            state,
            sources: snapshot.iter().map(|(s, c)| c.to_stats(s)).collect(),
            data_stamp_ns: self.newest_stamp_ns,
            gauges: BTreeMap::from([
                (
                    "observed_cells".to_string(),
                    self.map.observed_cells() as f64,
                ),
                ("tiles".to_string(), self.map.tile_count() as f64),
                (
                    "tiles_published".to_string(),
                    self.tiles.revisions_published as f64,
                ),
                (
                    "registration_held_frames".to_string(),
                    snapshot.values().map(|c| c.held).sum::<u64>() as f64,
                ),
                (
                    "unregistered_frames".to_string(),
                    snapshot.values().map(|c| c.unregistered).sum::<u64>() as f64,
                ),
                ("reassembly_bytes".to_string(), self.chunks.bytes() as f64),
                (
                    "reassembly_evicted_frames".to_string(),
                    self.chunks.evicted as f64,
                ),
                ("fused_points".to_string(), self.fusion.fused as f64),
                (
                    "late_fused_points".to_string(),
                    self.fusion.stale_fused as f64,
                ),
                (
                    "variance_rejected_points".to_string(),
                    self.fusion.rejected_variance as f64,
                ),
                ("gated_points".to_string(), self.fusion.gated as f64),
                (
                    "late_gated_points".to_string(),
                    self.fusion.stale_gated as f64,
                ),
                (
                    "terrain_changed_cells".to_string(),
                    self.fusion.changed as f64,
                ),
                (
                    "stream_restarts".to_string(),
                    snapshot.values().map(|c| c.stream_restarts).sum::<u64>() as f64,
                ),
                (
                    "retired_stream_frames".to_string(),
                    snapshot
                        .values()
                        .map(|c| c.retired_stream_frames)
                        .sum::<u64>() as f64,
                ),
                (
                    "duplicate_frames".to_string(),
                    snapshot.values().map(|c| c.duplicates).sum::<u64>() as f64,
                ),
                ("map_queries".to_string(), self.queries.answered as f64),
                ("map_query_errors".to_string(), self.queries.errors as f64),
                (
                    "site_clouds_published".to_string(),
                    self.site_clouds.published as f64,
                ),
                (
                    "site_cloud_bytes".to_string(),
                    self.site_clouds.bytes as f64,
                ),
                (
                    "site_cloud_errors".to_string(),
                    self.site_clouds.encode_errors as f64,
                ),
            ])
            .into_iter()
            .chain(self.tiles.gauges())
            .chain(self.snapshots.gauges())
            .chain(self.refiner.gauges())
            .chain(self.bus.link().gauges())
            .collect(),
        };
        publisher.put(&health).await?;
        Ok(())
    }
}

/// The seq below which every frame of `source` is in the map: delivered in order, and not held back for
/// its sphere registration.
pub(super) fn fused_before(
    source: &str,
    order: &InOrder<Received>,
    held: &HashMap<String, Vec<Decoded>>,
) -> u64 {
    let next = order.ack().0;
    let oldest_held = held
        .get(source)
        .and_then(|frames| frames.iter().map(|d| d.frame.seq).min());
    oldest_held.map_or(next, |h| h.min(next))
}

/// [`fused_before`] of every source: the stream table of a snapshot taken now.
pub(super) fn fused_streams(
    order: &HashMap<String, SourceStream<Received>>,
    held: &HashMap<String, Vec<Decoded>>,
) -> StreamSeqs {
    order
        .iter()
        .map(|(source, s)| {
            let pos = StreamPos {
                stream_id: s.id(),
                fused_before_seq: fused_before(source, s.order(), held),
            };
            (source.clone(), pos)
        })
        .collect()
}
