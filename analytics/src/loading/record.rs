//! What the loading analysis queues for the service: live messages ([`Loading::out`]) and the rows of
//! `truck_volumes`, `loading_events` and `truck_loads`, with the outcome of each load.

use super::{Estimate, LoadOutcome, Loading, LoadingOutput, PassEvent, TruckLoad};
use crate::tables::{LoadingEventRow, TruckLoadRow, TruckVolumeRow};
use sitetwin_proto::msg::{
    LoadVolume, LoadingEvent, LoadingEventKind, LoadingPoint, TruckPhase, TruckState,
};

impl Loading {
    pub(super) fn publish_estimates(&mut self, confirmed: &[Estimate], passes: &[PassEvent]) {
        let Some(fleet) = &self.fleet else {
            return;
        };
        let capacity = fleet.trucks.rated_volume_m3;
        let complete_m3 = fleet.trucks.complete_at * capacity;
        let mut complete_now = None;
        if let Some(truck) = &mut self.truck {
            // The pass whose settled level reaches the threshold completes the load, at its first estimate.
            if truck.complete_ns.is_none() {
                if let Some(p) = passes.iter().find(|p| p.volume_m3 >= complete_m3) {
                    truck.complete_ns = Some(p.stamp_ns);
                    complete_now = Some(p.stamp_ns);
                }
            }
            for e in confirmed {
                if truck.complete_ns.is_none() && e.settled_m3 >= complete_m3 {
                    truck.complete_ns = Some(e.stamp_ns);
                    complete_now = Some(e.stamp_ns);
                }
                self.volumes.push(TruckVolumeRow {
                    time_ns: e.stamp_ns,
                    truck_id: truck.id.clone(),
                    volume_m3: e.volume.volume_m3,
                    settled_m3: e.settled_m3,
                    observed_share: e.volume.observed_share,
                    unfilled_share: e.volume.unfilled_share,
                    confidence: e.volume.confidence,
                });
                self.out.push(LoadingOutput::Volume(LoadVolume {
                    site: self.site.clone(),
                    truck_id: truck.id.clone(),
                    stamp_ns: e.stamp_ns,
                    loaded_volume_m3: e.settled_m3,
                    capacity_m3: capacity,
                    completion: e.settled_m3 / capacity.max(1e-9),
                    complete: truck.complete_ns.is_some(),
                    observed_share: e.volume.observed_share,
                    unfilled_share: e.volume.unfilled_share,
                    confidence: e.volume.confidence,
                }));
                if let Some(p) = e.loading_point_m {
                    self.out.push(LoadingOutput::LoadingPoint(LoadingPoint {
                        site: self.site.clone(),
                        truck_id: truck.id.clone(),
                        stamp_ns: e.stamp_ns,
                        point_m: p,
                    }));
                }
            }
        }
        for p in passes {
            self.event(LoadingEventKind::BucketDumped, p.stamp_ns, p.cycle_s);
        }
        if let Some(t) = complete_now {
            self.event(LoadingEventKind::TruckCompleted, t, 0.0);
            self.push_state(t, TruckPhase::Complete);
        }
    }

    pub(super) fn finish_load(&mut self, truck: &TruckLoad, departed_ns: Option<i64>) {
        let Some(fleet) = &self.fleet else {
            return;
        };
        let volume_m3 = truck.volume_m3().unwrap_or(0.0);
        let cycles: Vec<f64> = truck.passes.iter().map(|p| p.cycle_s).collect();
        self.loads.push(TruckLoadRow {
            time_ns: departed_ns
                .or(truck.latest().map(|e| e.stamp_ns))
                .unwrap_or(truck.arrived_ns),
            site_id: self.site.clone(),
            truck_id: truck.id.clone(),
            arrived_ns: truck.arrived_ns,
            completed_ns: truck.complete_ns,
            departed_ns,
            passes: truck.passes.len() as u64,
            final_volume_m3: volume_m3,
            capacity_m3: fleet.trucks.rated_volume_m3,
            completion: volume_m3 / fleet.trucks.rated_volume_m3.max(1e-9),
            confidence: truck.latest().map_or(0.0, |e| e.volume.confidence),
            cycle_times_s: cycles,
        });
        let t = truck.site_from_truck;
        self.outcomes.push(LoadOutcome {
            truck_id: truck.id.clone(),
            arrived_ns: truck.arrived_ns,
            complete_ns: truck.complete_ns,
            departed_ns,
            volume_m3,
            confidence: truck.latest().map_or(0.0, |e| e.volume.confidence),
            passes: truck.passes.len(),
            site_from_truck: [
                t.translation.x,
                t.translation.y,
                t.translation.z,
                t.rotation.euler_angles().2,
            ],
        });
    }

    pub(super) fn event(&mut self, kind: LoadingEventKind, stamp_ns: i64, cycle_s: f64) {
        let (Some(fleet), Some(truck)) = (&self.fleet, &self.truck) else {
            return;
        };
        let capacity = fleet.trucks.rated_volume_m3;
        let volume_m3 = match kind {
            LoadingEventKind::BucketDumped => truck.passes.last().map_or(0.0, |p| p.volume_m3),
            _ => truck.volume_m3().unwrap_or(0.0),
        };
        let latest = truck.latest();
        let event = LoadingEvent {
            site: self.site.clone(),
            truck_id: truck.id.clone(),
            machine: self
                .pit
                .as_ref()
                .map(|p| p.machine().to_string())
                .unwrap_or_default(),
            kind,
            stamp_ns,
            excavation_point_m: self.excavation,
            loading_point_m: latest.and_then(|e| e.loading_point_m),
            loaded_volume_m3: volume_m3,
            completion: volume_m3 / capacity.max(1e-9),
            site_from_truck: Some(truck.site_from_truck),
            confidence: latest.map_or(0.0, |e| e.volume.confidence),
            passes: u32::try_from(truck.passes.len()).unwrap_or(u32::MAX),
            cycle_s,
        };
        self.events.push(LoadingEventRow::from(&event));
        self.out.push(LoadingOutput::Event(event));
    }

    pub(super) fn push_state(&mut self, stamp_ns: i64, phase: TruckPhase) {
        let (Some(fleet), Some(truck)) = (&self.fleet, &self.truck) else {
            return;
        };
        self.out.push(LoadingOutput::Truck(TruckState {
            site: self.site.clone(),
            truck_id: truck.id.clone(),
            stamp_ns,
            phase,
            site_from_truck: truck.site_from_truck,
            fitness: truck.fitness,
            vessel_corners_m: fleet.vessel.site_corners(&truck.site_from_truck),
            arrived_ns: truck.arrived_ns,
            passes: u32::try_from(truck.passes.len()).unwrap_or(u32::MAX),
        }));
    }
}
