//! Ground truth sampled while a scenario is recorded: the world stepped to fixed times and read
//! into the rows of [`super::truth`].
//!
//! Rates: grading area and truck loads at 1 Hz, graded cells every 10 s, machine and truck poses at
//! 10 Hz, column heights once per project hour (`seconds_per_day / 24` s of simulated time, so
//! every hourly scan of the `columns` masts has a height sample at its time). Spheres and sensor
//! extrinsics are static: one row each at the start; a mast's true sensor pose once, at its first
//! frame. Sample times are `k · period` from the start, strictly before the duration.

use super::truth::{
    mount_kind, CellRow, ExtrinsicRow, GradingRow, PoseRow, SphereRow, TruthRows, ValueRow,
};
use sitetwin_sim::site::{stamp_ns, Mount, SensorFrame, SensorInfo, World};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stream {
    Grading,
    Cells,
    Loading,
    Columns,
    Poses,
}

#[derive(Debug, Clone, Copy)]
struct Due {
    stream: Stream,
    period_s: f64,
    k: u64,
}

impl Due {
    fn time_s(&self) -> f64 {
        self.k as f64 * self.period_s
    }
}

/// Samples the truth streams a site has, in time order.
#[derive(Debug, Clone)]
pub struct TruthSampler {
    due: Vec<Due>,
    /// The rows so far.
    pub rows: TruthRows,
}

impl TruthSampler {
    /// Starts the streams the world has, with the static rows (spheres as
    /// [`World::survey`] reports them; sensor extrinsics).
    pub fn new(world: &mut World, sensors: &[SensorInfo]) -> Self {
        let t0 = stamp_ns(0.0);
        let hour_s = world.config().seconds_per_day / 24.0;
        let mut streams = Vec::new();
        if !world.designs.is_empty() {
            streams.extend([(Stream::Grading, 1.0), (Stream::Cells, 10.0)]);
        }
        if !world.trucks.is_empty() {
            streams.push((Stream::Loading, 1.0));
        }
        if !world.columns.is_empty() {
            streams.push((Stream::Columns, hour_s));
        }
        if !world.excavators.is_empty() || !world.trucks.is_empty() {
            streams.push((Stream::Poses, 0.1));
        }
        let due = streams
            .into_iter()
            .map(|(stream, period_s)| Due {
                stream,
                period_s,
                k: 0,
            })
            .collect();
        let spheres = world.survey().into_iter().map(|(s, p)| SphereRow {
            time_ns: t0,
            id: s.id.clone(),
            true_m: s.center_m.coords.into(),
            surveyed_m: p.coords.into(),
            radius_m: s.radius_m,
        });
        let extrinsics = sensors.iter().map(|s| ExtrinsicRow {
            time_ns: t0,
            source: s.source.clone(),
            kind: mount_kind(s.mount),
            parent_frame_id: s.parent_frame_id.clone(),
            frame_id: s.frame_id.clone(),
            true_mount: s.mount_from_sensor,
            nominal_mount: s.mount_from_sensor_nominal,
        });
        let rows = TruthRows {
            spheres: spheres.collect(),
            extrinsics: extrinsics.collect(),
            ..TruthRows::default()
        };
        TruthSampler { due, rows }
    }

    /// Samples every stream due before `t_s` (and at `t_s` when `inclusive`), stepping the world
    /// to each sample time.
    pub fn sample_through(&mut self, world: &mut World, t_s: f64, inclusive: bool) {
        loop {
            let Some(d) = self
                .due
                .iter_mut()
                .min_by(|a, b| a.time_s().total_cmp(&b.time_s()))
            else {
                return;
            };
            let time_s = d.time_s();
            if time_s > t_s || (!inclusive && time_s >= t_s) {
                return;
            }
            d.k += 1;
            let stream = d.stream;
            world.advance_to(time_s);
            record(&mut self.rows, stream, world, time_s);
        }
    }

    /// Keeps a mast's true sensor pose from its first frame.
    pub fn observe_frame(&mut self, frame: &SensorFrame, info: &SensorInfo) {
        if let (Mount::Mast { .. }, 0) = (info.mount, frame.index) {
            self.rows.poses.push(PoseRow {
                time_ns: frame.stamp_ns,
                id: info.source.clone(),
                kind: "mast",
                child_frame_id: info.frame_id.clone(),
                site_from_child: frame.site_from_machine * frame.machine_from_sensor,
                joints_rad: None,
            });
        }
    }
}

fn record(rows: &mut TruthRows, stream: Stream, world: &World, time_s: f64) {
    let time_ns = stamp_ns(time_s);
    match stream {
        Stream::Grading | Stream::Cells => {
            for (k, design) in world.designs.iter().enumerate() {
                let Some((cells, graded_area_m2, design_area_m2)) = world.graded_truth(k) else {
                    continue;
                };
                let design_id = design.plane.id.clone();
                if stream == Stream::Cells {
                    rows.grading_cells.extend(cells.iter().map(|c| CellRow {
                        time_ns,
                        design_id: design_id.clone(),
                        xy_m: [c.x_m, c.y_m],
                        valid: c.valid,
                    }));
                } else {
                    rows.grading.push(GradingRow {
                        time_ns,
                        design_id,
                        graded_area_m2,
                        design_area_m2,
                    });
                }
            }
        }
        Stream::Loading => rows
            .loading
            .extend(world.truck_truth().into_iter().map(|t| {
                let (id, value) = (t.id, t.volume_m3);
                ValueRow { time_ns, id, value }
            })),
        Stream::Columns => rows
            .columns
            .extend(world.column_truth().into_iter().map(|c| {
                let (id, value) = (c.id, c.height_m);
                ValueRow { time_ns, id, value }
            })),
        Stream::Poses => {
            for e in &world.excavators {
                rows.poses.push(PoseRow {
                    time_ns,
                    id: e.config.id.clone(),
                    kind: "excavator",
                    child_frame_id: format!("{}/base_link", e.config.id),
                    site_from_child: e.site_from_machine(time_s),
                    joints_rad: Some(e.joints_rad()),
                });
            }
            for (k, truck) in world.trucks.iter().enumerate() {
                if let Some(site_from_truck) = world.site_from_truck(k, time_s) {
                    rows.poses.push(PoseRow {
                        time_ns,
                        id: truck.id.clone(),
                        kind: "truck",
                        child_frame_id: format!("{}/base_link", truck.id),
                        site_from_child: site_from_truck,
                        joints_rad: None,
                    });
                }
            }
        }
    }
}
