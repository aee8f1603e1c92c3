//! The service loop's outputs: live publishers of grading, loading and column messages, and archive writes.

use crate::archive::Archive;
use crate::columns::Columns;
use crate::grading::Grading;
use crate::loading::{Loading, LoadingOutput};
use crate::AnalyticsError;
use sitetwin_bus::{Bus, Qos, TypedPublisher};
use sitetwin_proto::keys;
use sitetwin_proto::msg::{GradingSample, GradingStatusGrid};
use std::collections::BTreeMap;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

/// The live `GradingSample` publishers, one per design and machine, and the `GradingStatusGrid` publishers,
/// one per design, declared on first use.
#[derive(Default)]
pub(crate) struct GradingOut {
    publishers: BTreeMap<(String, String), TypedPublisher<GradingSample>>,
    grids: BTreeMap<String, TypedPublisher<GradingStatusGrid>>,
    pub(crate) published: u64,
    pub(crate) grids_published: u64,
}

impl GradingOut {
    /// Publishes `samples` and, after an evaluation, each design's status grid as of the newest sample.
    pub(crate) async fn publish(
        &mut self,
        bus: &Bus,
        samples: Vec<GradingSample>,
        grading: &Grading,
    ) -> Result<(), AnalyticsError> {
        if let Some(stamp_ns) = samples.iter().map(|s| s.stamp_ns).max() {
            for g in grading.status_grids(stamp_ns) {
                if !self.grids.contains_key(&g.design_id) {
                    let k = keys::grading_status(&g.site, &g.design_id)?;
                    let publisher = bus.publisher::<GradingStatusGrid>(k, Qos::STATE).await?;
                    self.grids.insert(g.design_id.clone(), publisher);
                }
                if let Some(p) = self.grids.get(&g.design_id) {
                    p.put(&g).await?;
                    self.grids_published += 1;
                }
            }
        }
        for s in samples {
            let key = (s.design_id.clone(), s.machine.clone());
            if !self.publishers.contains_key(&key) {
                let k = keys::grading(&s.site, &s.design_id, &s.machine)?;
                let publisher = bus.publisher::<GradingSample>(k, Qos::STATE).await?;
                self.publishers.insert(key.clone(), publisher);
            }
            if let Some(p) = self.publishers.get(&key) {
                p.put(&s).await?;
                self.published += 1;
            }
        }
        Ok(())
    }
}

/// Writes `rows` (sorted by time) as part files and empties them.
pub(crate) fn write_taken<R: crate::archive::TableRows>(
    archive: &mut Archive,
    rows: &mut Vec<R>,
) -> Result<(), AnalyticsError> {
    if !rows.is_empty() {
        rows.sort_by_key(|r| r.time_ns());
        archive.write(rows)?;
        rows.clear();
    }
    Ok(())
}

/// The next sample of an optional subscriber (never, without one); `None` when it closed.
pub(crate) async fn next(sub: &Option<Subscriber<FifoChannelHandler<Sample>>>) -> Option<Sample> {
    match sub {
        Some(s) => s.recv_async().await.ok(),
        None => std::future::pending().await,
    }
}

/// Publishes the loading analysis' queued messages; returns how many.
pub(crate) async fn publish_loading(
    bus: &Bus,
    loading: &mut Loading,
) -> Result<u64, AnalyticsError> {
    use keys::LoadingTopic as T;
    let site = loading.site().to_string();
    let mut n = 0;
    for out in std::mem::take(&mut loading.out) {
        let sent = match &out {
            LoadingOutput::Excavation(m) => {
                let k = keys::loading(&site, T::ExcavationPoint, &m.machine)?;
                bus.put(&k, m, Qos::STATE).await?
            }
            LoadingOutput::LoadingPoint(m) => {
                let k = keys::loading(&site, T::LoadingPoint, &m.truck_id)?;
                bus.put(&k, m, Qos::STATE).await?
            }
            LoadingOutput::Truck(m) => {
                let k = keys::loading(&site, T::Truck, &m.truck_id)?;
                bus.put(&k, m, Qos::STATE).await?
            }
            LoadingOutput::Volume(m) => {
                let k = keys::loading(&site, T::Volume, &m.truck_id)?;
                bus.put(&k, m, Qos::STATE).await?
            }
            LoadingOutput::Event(m) => {
                if m.kind == sitetwin_proto::msg::LoadingEventKind::TruckCompleted {
                    let k = keys::loading(&site, T::Complete, &m.truck_id)?;
                    bus.put(&k, m, Qos::STATE).await?;
                }
                let k = keys::loading(&site, T::Events, &m.truck_id)?;
                bus.put(&k, m, Qos::STATE).await?
            }
        };
        let _ = sent;
        n += 1;
    }
    Ok(n)
}

/// Publishes the column analysis' queued `ColumnProgress` messages; returns how many.
pub(crate) async fn publish_columns(
    bus: &Bus,
    columns: &mut Columns,
) -> Result<u64, AnalyticsError> {
    let mut n = 0;
    for m in std::mem::take(&mut columns.out) {
        let k = keys::column(&m.site, &keys::chunk_for(&m.column_id))?;
        bus.put(&k, &m, Qos::STATE).await?;
        n += 1;
    }
    Ok(n)
}

/// Writes the column rows and the finished notification deliveries.
pub(crate) fn write_columns(
    archive: &mut Archive,
    columns: &mut Columns,
) -> Result<(), AnalyticsError> {
    columns.drain_notifications();
    write_taken(archive, &mut columns.rows)?;
    write_taken(archive, &mut columns.notifications)
}
