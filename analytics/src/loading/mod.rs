//! Soil loading (\[OPERA\] §2.3.2–3) on the hub's registered clouds: the excavation point in the pit, the
//! truck found at the stand by template registration, its vessel surveyed by every source that sees it,
//! the loaded volume, the loading point, bucket passes, cycle times and completion.
//!
//! [`Loading`] is fed the hub's site-frame clouds, the edges' joint states (a cloud captured while a bucket
//! is over the vessel is not used for the volume) and poses (the digging machine's swing centre), and
//! queues what it measured: live messages in [`Loading::out`], rows of `loading_events`, `truck_loads` and
//! `pit_cells` for the archive.

mod buckets;
pub mod config;
mod fleet;
mod order;
mod pit;
mod record;
mod settle;
mod stand;
mod tags;
mod truck;

use crate::tables::{LoadingEventRow, PitCellRow, TruckLoadRow, TruckVolumeRow};
use config::{LoadingConfig, Pit, Trucks};
use fleet::{fleet, within_outline, Fleet};
use pit::PitView;
use sitetwin_proto::msg::{
    ExcavationPoint, JointState, LoadVolume, LoadingEvent, LoadingEventKind, LoadingPoint,
    MachinePose, TruckPhase, TruckState, TruckTag,
};
use stand::{Detector, Search, StandView};
use std::path::Path;
pub use truck::{Estimate, PassEvent, TruckLoad};

/// Points this far beyond `crop_radius_m` of the stand are kept for the analysis too, m (the truck's
/// vessel is surveyed wherever it registered, which the crop bounds only through the search).
const STAND_MARGIN_M: f64 = 2.0;

/// How far beyond the stand radius a standing truck's body is looked for before the stand is searched, m.
const OCCUPIED_MARGIN_M: f64 = 2.0;

/// Why loading could not start.
#[derive(Debug, thiserror::Error)]
pub enum LoadingError {
    /// The template file could not be read.
    #[error("truck template {path}: {source}")]
    Template {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: sitetwin_formats::FormatError,
    },
    /// The template or the vessel is unusable.
    #[error("[trucks]: {0}")]
    Trucks(String),
    /// A setting is out of range.
    #[error("{0}")]
    Config(String),
}

/// A live message of the loading analysis.
#[derive(Debug, Clone, PartialEq)]
pub enum LoadingOutput {
    /// On `analytics/loading/excavation_point/<machine>`.
    Excavation(ExcavationPoint),
    /// On `analytics/loading/loading_point/<truck>`.
    LoadingPoint(LoadingPoint),
    /// On `analytics/loading/truck/<truck>`.
    Truck(TruckState),
    /// On `analytics/loading/volume/<truck>`.
    Volume(LoadVolume),
    /// On `analytics/loading/events/<truck>` (and completions on `.../complete/<truck>`).
    Event(LoadingEvent),
}

/// One finished (or, at shutdown, current) load, for reports and accuracy checks.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LoadOutcome {
    /// Truck id.
    pub truck_id: String,
    /// Arrival, ns.
    pub arrived_ns: i64,
    /// Completion, ns.
    pub complete_ns: Option<i64>,
    /// Departure, ns (`None` while it stands).
    pub departed_ns: Option<i64>,
    /// The load, m³.
    pub volume_m3: f64,
    /// Confidence of the last estimate.
    pub confidence: f64,
    /// Passes counted.
    pub passes: usize,
    /// `site_from_template` at the stand.
    pub site_from_truck: [f64; 4],
}

/// Everything the loading analysis keeps.
pub struct Loading {
    site: String,
    config: LoadingConfig,
    fleet: Option<Fleet>,
    pit: Option<PitView>,
    /// Sources of the pit's machine (its poses centre the reach).
    pit_sources: Vec<String>,
    /// Sources carried by a machine: the vessel is measured by fixed LiDARs only (a cab LiDAR's pose is
    /// the machine's estimate, centimetres and tenths of a degree off, and it sees the vessel edge-on).
    moving_sources: Vec<String>,
    stand: StandView,
    detector: Detector,
    next_detect_ns: Option<i64>,
    truck: Option<TruckLoad>,
    arrivals: usize,
    tags: tags::Tags,
    /// When the last truck left, ns.
    last_departure_ns: Option<i64>,
    buckets: buckets::Buckets,
    order: order::CaptureOrder,
    excavation: Option<[f64; 3]>,
    pit_before: bool,
    /// Live messages waiting to be published.
    pub out: Vec<LoadingOutput>,
    /// `loading_events` rows waiting for the next flush.
    pub events: Vec<LoadingEventRow>,
    /// `truck_loads` rows waiting for the next flush.
    pub loads: Vec<TruckLoadRow>,
    /// `truck_volumes` rows waiting for the next flush.
    pub volumes: Vec<TruckVolumeRow>,
    /// `pit_cells` rows waiting for the next flush.
    pub pit_cells: Vec<PitCellRow>,
    outcomes: Vec<LoadOutcome>,
}

impl Loading {
    /// Loading for `trucks` and `pit` (either may be absent); the template is read relative to
    /// `base_dir`; `pit_sources` are the edge sources of the pit's machine, `moving_sources` those of every
    /// machine (they do not measure trucks).
    pub fn new(
        site: &str,
        config: LoadingConfig,
        trucks: Option<&Trucks>,
        pit: Option<&Pit>,
        pit_sources: Vec<String>,
        moving_sources: Vec<String>,
        base_dir: &Path,
    ) -> Result<Self, LoadingError> {
        config.validate().map_err(LoadingError::Config)?;
        let fleet = trucks.map(|t| fleet(t, base_dir)).transpose()?;
        if let Some(p) = pit {
            if p.polygon_m.len() < 3 {
                return Err(LoadingError::Config(format!(
                    "[pit] polygon_m has {} vertices, at least 3 needed",
                    p.polygon_m.len()
                )));
            }
        }
        Ok(Self {
            site: site.to_string(),
            config,
            fleet,
            pit: pit.cloned().map(PitView::new),
            pit_sources,
            moving_sources,
            stand: StandView::default(),
            detector: Detector::default(),
            next_detect_ns: None,
            truck: None,
            arrivals: 0,
            tags: tags::Tags::default(),
            last_departure_ns: None,
            buckets: buckets::Buckets::default(),
            order: order::CaptureOrder::default(),
            excavation: None,
            pit_before: false,
            out: Vec::new(),
            events: Vec::new(),
            loads: Vec::new(),
            volumes: Vec::new(),
            pit_cells: Vec::new(),
            outcomes: Vec::new(),
        })
    }

    /// The site.
    pub fn site(&self) -> &str {
        &self.site
    }

    /// Whether trucks or a pit are configured.
    pub fn is_active(&self) -> bool {
        self.fleet.is_some() || self.pit.is_some()
    }

    /// A joint state: remembers where the bucket was.
    pub fn on_joints(&mut self, joints: &JointState) {
        let Some(tip) = joints.bucket_tip_site_m else {
            return;
        };
        self.buckets.push(joints.stamp_ns, tip);
    }

    /// A truck tag: names the next truck found at the stand ([`tags`]).
    pub fn on_tag(&mut self, tag: &TruckTag) {
        tracing::debug!(truck = %tag.truck_id, reader = %tag.reader, stamp_ns = tag.stamp_ns, "truck tag");
        self.tags.push(tag.stamp_ns, &tag.truck_id);
    }

    /// A machine pose: the pit machine's swing centre.
    pub fn on_pose(&mut self, pose: &MachinePose) {
        if let Some(pit) = &mut self.pit {
            if self.pit_sources.iter().any(|s| s == &pose.source) || pit.machine() == pose.source {
                pit.set_machine_pose(pose.site_from_machine);
            }
        }
    }

    /// A registered cloud of `source` (site frame) captured at `stamp_ns`, in arrival order: analysed
    /// once every live source has delivered its clouds up to it ([`order`]).
    pub fn on_cloud(&mut self, source: &str, stamp_ns: i64, site_xyz: Vec<[f32; 3]>) {
        if !self.is_active() {
            return;
        }
        let site_xyz = self.what_is_read(site_xyz);
        for (source, stamp_ns, xyz) in self.order.push(source, stamp_ns, site_xyz) {
            self.on_ordered_cloud(&source, stamp_ns, &xyz);
        }
    }

    /// The points of a cloud the analysis can read: near the stand (where trucks are searched, registered
    /// and surveyed) or over the pit. The rest is dropped before the clouds are held for ordering.
    fn what_is_read(&self, mut site_xyz: Vec<[f32; 3]>) -> Vec<[f32; 3]> {
        let stand = self.fleet.as_ref().map(|f| {
            let r = self.config.crop_radius_m + STAND_MARGIN_M;
            (f.trucks.stand_m, r * r)
        });
        site_xyz.retain(|p| {
            let (x, y) = (f64::from(p[0]), f64::from(p[1]));
            let near_stand =
                stand.is_some_and(|([sx, sy], r2)| (x - sx).powi(2) + (y - sy).powi(2) <= r2);
            near_stand || self.pit.as_ref().is_some_and(|pit| pit.covers(x, y))
        });
        site_xyz
    }

    /// A registered cloud, in capture order across sources.
    fn on_ordered_cloud(&mut self, source: &str, stamp_ns: i64, site_xyz: &[[f32; 3]]) {
        self.buckets.forget_before_cloud(stamp_ns);
        self.pit_cloud(stamp_ns, site_xyz);
        let Some(fleet) = &self.fleet else {
            return;
        };
        if self.moving_sources.iter().any(|s| s == source) {
            return;
        }
        let c = &self.config;
        self.stand.push(
            source,
            stamp_ns,
            site_xyz,
            fleet.trucks.stand_m,
            c.crop_radius_m,
            c.window_s,
        );
        let Some(truck) = &self.truck else {
            self.search(stamp_ns);
            return;
        };
        let settle_ns = truck.arrived_ns + (c.window_s * 1e9) as i64;
        if !truck.settled && stamp_ns >= settle_ns {
            self.settle();
        }
        let Some(truck) = &self.truck else {
            return;
        };
        let gated = self.bucket_near(stamp_ns, truck);
        if let (Some(fleet), Some(truck)) = (&self.fleet, &mut self.truck) {
            if gated {
                tracing::trace!(source, stamp_ns, "scan gated: a bucket over the vessel");
            } else if !truck.settled {
                tracing::trace!(source, stamp_ns, "scan before the truck's pose is refined");
            } else {
                let presence = truck.references.get(source).and_then(|&reference| {
                    let points = self.stand.newest_above(source, self.config.above_ground_m);
                    let fitness = fleet.exterior.fitness_at(&points, &truck.site_from_truck);
                    (reference > 0.0).then(|| fitness / reference)
                });
                truck.scan(
                    &fleet.vessel,
                    &fleet.vessel_config,
                    source,
                    stamp_ns,
                    site_xyz,
                    presence,
                );
            }
            if stamp_ns >= truck.next_check_ns {
                self.check_presence(stamp_ns);
            }
        }
    }

    /// Refines the standing truck's pose on the clouds captured since its arrival ([`settle`]); the
    /// scans start then, in the refined vessel frame.
    fn settle(&mut self) {
        let (Some(fleet), Some(truck)) = (&self.fleet, &mut self.truck) else {
            return;
        };
        truck.settled = true;
        let view: Vec<[f32; 3]> = self
            .stand
            .new_by_source(truck.arrived_ns, self.config.above_ground_m)
            .into_iter()
            .flat_map(|(_, points)| points)
            .collect();
        let started = std::time::Instant::now();
        match settle::settled_pose(&fleet.template_cloud, view, &truck.site_from_truck) {
            Ok(settle::Settled {
                pose,
                shift_m,
                turn_rad,
            }) => {
                tracing::info!(
                    truck = %truck.id,
                    shift_mm = shift_m * 1e3,
                    dz_mm = (pose.translation.z - truck.site_from_truck.translation.z) * 1e3,
                    turn_deg = turn_rad.to_degrees(),
                    ms = started.elapsed().as_secs_f64() * 1e3,
                    "truck pose refined on the standing truck"
                );
                truck.reregister(pose, &fleet.vessel);
            }
            Err(e) => {
                tracing::warn!(truck = %truck.id, "truck pose not refined, the search's kept: {e}")
            }
        }
    }

    fn bucket_near(&self, stamp_ns: i64, truck: &TruckLoad) -> bool {
        let Some(fleet) = &self.fleet else {
            return false;
        };
        if self.config.bucket_gate_s <= 0.0 {
            return false;
        }
        let gate = (self.config.bucket_gate_s * 1e9) as i64;
        let corners = fleet.vessel.site_corners(&truck.site_from_truck);
        let m = self.config.bucket_margin_m;
        self.buckets
            .near(stamp_ns, gate)
            .any(|tip| within_outline(&corners, tip[0], tip[1], m))
    }

    fn pit_cloud(&mut self, stamp_ns: i64, site_xyz: &[[f32; 3]]) {
        let Some(pit) = &mut self.pit else {
            return;
        };
        pit.push(stamp_ns, site_xyz, self.config.pit_window_s);
        let due = *pit.next_ns.get_or_insert(stamp_ns);
        if stamp_ns < due {
            return;
        }
        pit.next_ns = Some(stamp_ns + (self.config.excavation_interval_s * 1e9) as i64);
        let found = pit.excavation();
        let machine = pit.machine().to_string();
        if !self.pit_before {
            self.pit_before = true;
            self.snapshot_pit(stamp_ns);
        }
        let Some(p) = found else {
            return;
        };
        self.excavation = Some(p.site_m);
        self.out.push(LoadingOutput::Excavation(ExcavationPoint {
            site: self.site.clone(),
            machine,
            stamp_ns,
            point_m: p.site_m,
            observed_cells: u32::try_from(p.observed_cells).unwrap_or(u32::MAX),
            pit_cells: u32::try_from(p.pit_cells).unwrap_or(u32::MAX),
        }));
    }

    fn snapshot_pit(&mut self, stamp_ns: i64) {
        let Some(pit) = &self.pit else {
            return;
        };
        for (x_m, y_m, z_m) in pit.cells() {
            self.pit_cells.push(PitCellRow {
                time_ns: stamp_ns,
                x_m,
                y_m,
                z_lowest_m: z_m,
            });
        }
    }

    fn search(&mut self, stamp_ns: i64) {
        let Some(fleet) = &self.fleet else {
            return;
        };
        let due = *self.next_detect_ns.get_or_insert(stamp_ns);
        if stamp_ns < due || self.stand.len() == 0 {
            return;
        }
        self.next_detect_ns = Some(stamp_ns + (self.config.detect_interval_s * 1e9) as i64);
        // A truck's body is within the stand radius of the stand; two metres more take its near end.
        let near_m = fleet.trucks.stand_radius_m + OCCUPIED_MARGIN_M;
        if !self
            .stand
            .occupied(fleet.trucks.stand_m, near_m, self.config.above_ground_m)
        {
            self.detector.reset();
            return;
        }
        let started = std::time::Instant::now();
        let search = self.detector.search(
            &fleet.template,
            &self.stand,
            fleet.trucks.stand_m,
            &self.config,
        );
        tracing::debug!(
            ms = started.elapsed().as_secs_f64() * 1e3,
            points = self.stand.len(),
            "stand searched"
        );
        let found = match search {
            Search::Arrived(m) => m,
            Search::Candidate(m) => {
                tracing::debug!(fitness = m.fitness, "truck candidate at the stand");
                return;
            }
            Search::Nothing => return,
        };
        let pose = found.target_from_template;
        let stand = fleet.trucks.stand_m;
        let off_m = (pose.translation.x - stand[0]).hypot(pose.translation.y - stand[1]);
        if off_m > fleet.trucks.stand_radius_m {
            tracing::debug!(off_m, "a truck-like match outside the stand radius");
            return;
        }
        self.arrivals += 1;
        let max_age_ns = (self.config.tag_max_age_s * 1e9) as i64;
        let tagged = self
            .tags
            .take_for(stamp_ns, self.last_departure_ns, max_age_ns);
        let id = tagged.unwrap_or_else(|| {
            fleet
                .trucks
                .ids
                .get(self.arrivals - 1)
                .cloned()
                .unwrap_or_else(|| format!("truck{}", self.arrivals))
        });
        tracing::info!(truck = %id, fitness = found.fitness, off_m, "truck arrived at the stand");
        let mut truck = TruckLoad::new(
            id,
            stamp_ns,
            pose,
            found.fitness,
            &fleet.vessel,
            self.config.min_pass_m3,
            self.config.pass_confirm,
        );
        truck.next_check_ns = stamp_ns + (self.config.track_interval_s * 1e9) as i64;
        self.truck = Some(truck);
        self.event(LoadingEventKind::TruckArrived, stamp_ns, 0.0);
        self.push_state(stamp_ns, TruckPhase::Loading);
    }

    fn check_presence(&mut self, stamp_ns: i64) {
        let (Some(fleet), Some(truck)) = (&self.fleet, &mut self.truck) else {
            return;
        };
        truck.next_check_ns = stamp_ns + (self.config.track_interval_s * 1e9) as i64;
        // Each source that sent clouds since the last check, against its own first view of the truck: the
        // fitness of a partial view depends on which faces the source sees, not on the truck alone.
        let mut ratios: Vec<f64> = Vec::new();
        for (source, points) in self
            .stand
            .new_by_source(truck.last_check_ns, self.config.above_ground_m)
        {
            // A source that sees nothing above the ground sees no truck (the stand is bare).
            let fitness = match points.is_empty() {
                true => 0.0,
                false => fleet.exterior.fitness_at(&points, &truck.site_from_truck),
            };
            // A source's first view of the truck is its reference; one that never saw it says nothing.
            let reference = *truck
                .references
                .entry(source.to_string())
                .or_insert(fitness);
            tracing::trace!(
                source,
                points = points.len(),
                fitness,
                reference,
                stamp_ns,
                "presence of one source"
            );
            if reference > 0.0 {
                ratios.push(fitness / reference);
            }
        }
        truck.last_check_ns = stamp_ns;
        ratios.sort_by(f64::total_cmp);
        let ratio = ratios.get(ratios.len() / 2).copied();
        tracing::debug!(?ratio, sources = ratios.len(), "presence check");
        if ratio.is_none_or(|r| r >= self.config.presence_share) {
            truck.misses = (0, 0);
            let (confirmed, passes) =
                truck.confirm(self.config.min_survey_scans, self.config.min_observed_share);
            self.publish_estimates(&confirmed, &passes);
            return;
        }
        let held = truck.pending_len();
        let (confirmed, passes) = truck.confirm_present(
            self.config.min_survey_scans,
            self.config.min_observed_share,
            self.config.presence_share,
        );
        tracing::debug!(
            held,
            kept = confirmed.len(),
            "presence check failed: held estimates whose own cloud showed the truck kept"
        );
        self.publish_estimates(&confirmed, &passes);
        let Some(truck) = &mut self.truck else {
            return;
        };
        if truck.misses.0 == 0 {
            truck.misses.1 = stamp_ns;
        }
        truck.misses.0 += 1;
        tracing::debug!(
            ?ratio,
            misses = truck.misses.0,
            "truck not found at its pose"
        );
        if truck.misses.0 >= self.config.lost_after {
            let left_ns = truck.misses.1;
            self.depart(left_ns);
        }
    }

    fn depart(&mut self, left_ns: i64) {
        // A pass the departure cut short: its estimates agreed but were too few to confirm.
        let min = self.config.pass_confirm.div_ceil(2).max(2);
        if let Some(p) = self.truck.as_mut().and_then(|t| t.finish(min)) {
            self.publish_estimates(&[], &[p]);
        }
        self.event(LoadingEventKind::TruckLeft, left_ns, 0.0);
        self.push_state(left_ns, TruckPhase::Departed);
        if let Some(truck) = self.truck.take() {
            tracing::info!(truck = %truck.id, volume_m3 = truck.volume_m3(), passes = truck.passes.len(), "truck left the stand");
            self.finish_load(&truck, Some(left_ns));
        }
        self.detector.reset();
        self.last_departure_ns = Some(left_ns);
        self.stand.forget_before(left_ns);
        self.next_detect_ns = Some(left_ns + (self.config.window_s * 1e9) as i64);
    }

    /// At shutdown: confirms what the last presence check allows, records the standing truck's load (not
    /// departed) and the pit's final map.
    pub fn finish(&mut self, newest_ns: i64) {
        for (source, stamp_ns, xyz) in self.order.drain() {
            self.on_ordered_cloud(&source, stamp_ns, &xyz);
        }
        if let Some(truck) = self.truck.take() {
            self.truck = Some(truck);
            self.check_presence(newest_ns);
            if let Some(truck) = self.truck.take() {
                self.finish_load(&truck, None);
                self.truck = Some(truck);
            }
        }
        self.snapshot_pit(newest_ns);
    }

    /// Every load so far (the standing one last, after [`Self::finish`]).
    pub fn outcomes(&self) -> &[LoadOutcome] {
        &self.outcomes
    }
}
