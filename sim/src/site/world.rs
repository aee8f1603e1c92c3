//! The true state of a site over time: terrain edited by the excavators' buckets, trucks that come, fill
//! and go, columns rising on their true schedule, workers walking. Physics steps at a fixed 200 Hz grid, so
//! the state at time `t` is the same whichever times it was asked at (every edge agent can run its own copy).

use super::config::{LoadPattern, SiteConfig, TaskConfig, TruckFleetConfig};
use super::excavator::{DumpTarget, Excavator, Release};
use super::render;
use super::workers::{KeepOut, WorkerPath};
use crate::columns::{column_field, Column, ColumnShape};
use crate::scene::{Object, Scene};
use crate::terrain::Terrain;
use crate::truck::Vessel;
use nalgebra::{Point3, Translation3, UnitQuaternion};
use sitetwin_core::grading::DesignPlane;
use sitetwin_core::Iso3;

/// Physics rate, Hz (also the joint sensors' default rate).
pub const PHYSICS_HZ: f64 = 200.0;
/// Physics steps between batter trims around graded pads (0.25 s).
const BATTER_EVERY_STEPS: u64 = 50;
/// Rise over run of the batter around a graded pad (1:2, usual for clay; a cab sensor looking down at
/// about 50° sees the pad's floor right up to the foot of a slope this gentle).
const BATTER_SLOPE: f64 = 0.5;
/// How far out from a pad the batter reaches, m (a cut up to 1 m deep at 1:2).
const BATTER_WIDTH_M: f64 = 2.0;

/// A truck of the fleet.
#[derive(Debug, Clone)]
pub struct Truck {
    /// Truck id (`truck1`, …).
    pub id: String,
    /// Its vessel and the material in it.
    pub vessel: Vessel,
    /// Arrival at the stand, s (known once the previous truck has left).
    pub arrive_s: Option<f64>,
    /// Departure, s.
    pub leave_s: Option<f64>,
    /// When it became full (its load reached the fleet's `leave_at_completion`), s.
    pub full_s: Option<f64>,
    /// Where it stops, relative to the stand's nominal pose (the driver's offset and turn).
    pub stand_from_truck: Iso3,
    /// How the operator fills it.
    pub pattern: LoadPattern,
    /// Buckets dumped into its vessel (some of each kept): the passes a loading analysis should count.
    pub dumps: usize,
}

/// A grading design with its rule's cell and tolerance.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// The surface.
    pub plane: DesignPlane,
    /// Grid cell, m.
    pub cell_m: f64,
    /// Tolerance, m.
    pub tolerance_m: f64,
}

/// Where the soil went (all m³): the budget that conservation tests close.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SoilLedger {
    /// Cut by bucket edges.
    pub cut_m3: f64,
    /// Fell on the ground (spills on lifting, spills over vessel walls, dumps on heaps).
    pub to_ground_m3: f64,
    /// Kept in vessels.
    pub to_vessels_m3: f64,
}

/// One joint-sensor reading time with the true angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSample {
    /// Time, s since the scenario start.
    pub t_s: f64,
    /// True angles, rad.
    pub joints_rad: [f64; 4],
}

/// The site's true state.
#[derive(Debug, Clone)]
pub struct World {
    config: SiteConfig,
    scene: Scene,
    static_objects: Vec<Object>,
    objects_at_s: f64,
    /// Excavators.
    pub excavators: Vec<Excavator>,
    /// Trucks (empty without a fleet).
    pub trucks: Vec<Truck>,
    /// Columns (empty without a field).
    pub columns: Vec<Column>,
    /// Grading designs.
    pub designs: Vec<Design>,
    workers: Vec<WorkerPath>,
    steps: u64,
    /// Soil budget so far.
    pub ledger: SoilLedger,
    joint_log: Vec<Vec<JointSample>>,
}

impl World {
    /// The site at time 0. The config must be valid ([`SiteConfig::validate`]).
    pub fn new(config: SiteConfig) -> Self {
        let mut terrain = Terrain::new(&config.terrain, config.seed);
        if let Some(m) = config.mound {
            let volume = std::f64::consts::PI * m.radius_m * m.radius_m * m.height_m / 3.0;
            terrain.deposit(m.center_m[0], m.center_m[1], m.radius_m, volume);
        }
        let designs: Vec<Design> = config
            .designs
            .iter()
            .map(|d| Design {
                plane: DesignPlane::level(
                    &d.id,
                    d.center_m,
                    d.size_m,
                    terrain.height_at(d.center_m[0], d.center_m[1]) - d.depth_m,
                ),
                cell_m: d.cell_m,
                tolerance_m: d.tolerance_m,
            })
            .collect();
        let mut excavators: Vec<Excavator> = config
            .excavators
            .iter()
            .map(|e| Excavator::new(e.clone(), &terrain, config.seed))
            .collect();
        for e in &mut excavators {
            if let TaskConfig::Grading { design_id, .. } = &e.config.task {
                if let Some(d) = designs.iter().find(|d| &d.plane.id == design_id) {
                    let p = &d.plane;
                    e.plan_grading(
                        [p.x_min_m, p.x_max_m, p.y_min_m, p.y_max_m],
                        p.z0_m,
                        &terrain,
                    );
                }
            }
        }
        let trucks = config
            .trucks
            .as_ref()
            .map_or_else(Vec::new, |fleet| fleet_trucks(fleet, config.seed));
        let columns = config
            .columns
            .as_ref()
            .map_or_else(Vec::new, |c| column_field(c, config.seed));
        let keep_out: Vec<KeepOut> = columns.iter().map(keep_out).collect();
        let workers = WorkerPath::crew(&config.workers, config.seed, &keep_out);
        let scene = Scene::new(terrain, &config.spheres);
        let mut static_objects = scene.sphere_objects();
        for m in &config.masts {
            let ground = scene.terrain.height_at(m.position_m[0], m.position_m[1]);
            static_objects.push(render::mast_pole(
                m.position_m[0],
                m.position_m[1],
                ground,
                m.height_m,
            ));
        }
        let joint_log = vec![Vec::new(); excavators.len()];
        let mut world = Self {
            config,
            scene,
            static_objects,
            objects_at_s: f64::NAN,
            excavators,
            trucks,
            columns,
            designs,
            workers,
            steps: 0,
            ledger: SoilLedger::default(),
            joint_log,
        };
        world.log_joints(0.0);
        world
    }

    /// The configuration.
    pub fn config(&self) -> &SiteConfig {
        &self.config
    }

    /// The spheres' centres as the site's total-station survey reports them: truth plus the config's
    /// `survey_noise_m`, drawn from the seed (the same survey every time, for the recorder, the demo's hub
    /// and tests alike). Pairs of (sphere, surveyed centre).
    pub fn survey(&self) -> Vec<(crate::scene::CalibrationSphere, Point3<f64>)> {
        use rand::SeedableRng;
        let mut rng =
            rand_chacha::ChaCha8Rng::seed_from_u64(self.config.seed ^ 0x5u64.rotate_left(40));
        let surveyed = self.scene.survey(self.config.survey_noise_m, &mut rng);
        self.scene
            .spheres
            .iter()
            .cloned()
            .zip(surveyed.into_iter().map(|(_, p)| p))
            .collect()
    }

    /// Current time, s.
    pub fn t_s(&self) -> f64 {
        self.steps as f64 / PHYSICS_HZ
    }

    /// The project day at `t_s` (columns follow it).
    pub fn day_at(&self, t_s: f64) -> f64 {
        t_s / self.config.seconds_per_day
    }

    /// The true terrain now.
    pub fn terrain(&self) -> &Terrain {
        &self.scene.terrain
    }

    /// Steps the physics up to `t_s` (never backwards).
    pub fn advance_to(&mut self, t_s: f64) {
        let target = (t_s * PHYSICS_HZ + 1e-9).floor() as u64;
        if self.excavators.is_empty() && self.trucks.is_empty() {
            self.steps = self.steps.max(target); // nothing is stepped: columns and workers are closed-form
            return;
        }
        while self.steps < target {
            self.steps += 1;
            self.step(self.steps as f64 / PHYSICS_HZ);
        }
    }

    fn step(&mut self, t: f64) {
        let fleet = self.config.trucks.clone();
        for i in 0..self.excavators.len() {
            let ground = fleet.as_ref().map_or(0.0, |f| self.stand_ground(f));
            let target = dump_target(fleet.as_ref(), &self.trucks, t, ground);
            let release = self.excavators[i].step(t, &mut self.scene.terrain, || target);
            if let Some(r) = release {
                self.release(r, fleet.as_ref(), t);
            }
        }
        if self.steps.is_multiple_of(BATTER_EVERY_STEPS) {
            self.trim_batters();
        }
        self.ledger.cut_m3 = self.excavators.iter().map(|e| e.cut_m3).sum();
        if let Some(fleet) = &fleet {
            self.update_fleet(fleet, t);
        }
        self.log_joints(t);
    }

    /// Slopes the walls around each pad a grading excavator works (1:2, as operators leave them), crediting
    /// the trimmed volume to that excavator's cut.
    fn trim_batters(&mut self) {
        for e in &mut self.excavators {
            let TaskConfig::Grading { design_id, .. } = &e.config.task else {
                continue;
            };
            if let Some(d) = self.designs.iter().find(|d| &d.plane.id == design_id) {
                let p = &d.plane;
                let rect = [p.x_min_m, p.x_max_m, p.y_min_m, p.y_max_m];
                e.cut_m3 += self
                    .scene
                    .terrain
                    .batter(rect, BATTER_SLOPE, BATTER_WIDTH_M);
            }
        }
    }

    fn log_joints(&mut self, t: f64) {
        for (e, log) in self.excavators.iter().zip(&mut self.joint_log) {
            let rate = e.config.joint_rate_hz;
            let k = (t * rate + 1e-9).floor();
            let prev = ((t - 1.0 / PHYSICS_HZ) * rate + 1e-9).floor();
            if t == 0.0 || k > prev {
                log.push(JointSample {
                    t_s: t,
                    joints_rad: e.joints_rad(),
                });
            }
        }
    }

    /// The joint readings logged for excavator `i` since the last call.
    pub fn take_joint_log(&mut self, i: usize) -> Vec<JointSample> {
        self.joint_log
            .get_mut(i)
            .map(std::mem::take)
            .unwrap_or_default()
    }

    fn release(&mut self, r: Release, fleet: Option<&TruckFleetConfig>, t: f64) {
        if r.volume_m3 <= 0.0 {
            return;
        }
        if r.is_dump {
            if let Some(fleet) = fleet {
                if let Some(k) = standing(&self.trucks, t) {
                    let vessel_pose = parked_pose(fleet, &self.trucks[k], self.stand_ground(fleet))
                        * render::truck_from_vessel(&fleet.vessel);
                    let local = vessel_pose.inverse_transform_point(&r.at_m);
                    let out = self.trucks[k]
                        .vessel
                        .dump(local.x, local.y, 1.0, r.volume_m3);
                    self.ledger.to_vessels_m3 += out.kept_m3;
                    if out.kept_m3 > 0.0 {
                        self.trucks[k].dumps += 1;
                    }
                    if out.spilled_m3 > 0.0 {
                        self.land_on_ground(r.at_m, 1.2, out.spilled_m3);
                    }
                    return;
                }
            }
        }
        self.land_on_ground(r.at_m, if r.is_dump { 0.9 } else { 0.45 }, r.volume_m3);
    }

    fn land_on_ground(&mut self, at: Point3<f64>, radius_m: f64, volume_m3: f64) {
        let landed = self.scene.terrain.deposit(at.x, at.y, radius_m, volume_m3);
        self.ledger.to_ground_m3 += landed;
    }

    fn stand_ground(&self, fleet: &TruckFleetConfig) -> f64 {
        self.scene
            .terrain
            .height_at(fleet.stand_m[0], fleet.stand_m[1])
    }

    /// A truck whose load reaches `leave_at_completion` (or that has stood `max_stand_s`) is full: a
    /// `Flattened` load is levelled, and it leaves `leave_delay_s` later; the next arrives `gap_s` after.
    fn update_fleet(&mut self, fleet: &TruckFleetConfig, t: f64) {
        let Some(k) = standing(&self.trucks, t) else {
            return;
        };
        let truck = &mut self.trucks[k];
        if truck.full_s.is_some() {
            return;
        }
        let stood = t - truck.arrive_s.unwrap_or(t);
        if truck.vessel.completion() >= fleet.leave_at_completion || stood >= fleet.max_stand_s {
            truck.full_s = Some(t);
            if truck.pattern == LoadPattern::Flattened {
                truck.vessel.level();
            }
            let leave = t + fleet.leave_delay_s.max(0.0);
            truck.leave_s = Some(leave);
            if let Some(next) = self.trucks.get_mut(k + 1) {
                next.arrive_s = Some(leave + fleet.gap_s);
            }
        }
    }

    /// Truck `k`'s pose at `t_s`, while it is within 40 m of the stand.
    pub fn site_from_truck(&self, k: usize, t_s: f64) -> Option<Iso3> {
        let fleet = self.config.trucks.as_ref()?;
        let truck = self.trucks.get(k)?;
        let arrive = truck.arrive_s?;
        let offset = if t_s < arrive {
            -(arrive - t_s) * fleet.speed_m_s
        } else {
            truck
                .leave_s
                .map_or(0.0, |l| (t_s - l).max(0.0) * fleet.speed_m_s)
        };
        if offset.abs() > 40.0 {
            return None;
        }
        // It drives along its own heading into (and out of) where it stops.
        Some(
            parked_pose(fleet, truck, self.stand_ground(fleet))
                * Iso3::translation(offset, 0.0, 0.0),
        )
    }

    /// The scene as it is now (objects rebuilt when time has moved).
    pub fn scene(&mut self) -> &Scene {
        let t = self.t_s();
        if self.objects_at_s != t {
            self.scene.objects = self.objects_at(t);
            self.objects_at_s = t;
        }
        &self.scene
    }

    fn objects_at(&self, t: f64) -> Vec<Object> {
        let mut objects = self.static_objects.clone();
        for (k, e) in self.excavators.iter().enumerate() {
            let pose = e.site_from_machine(t);
            let links = e.machine_from_links();
            objects.extend(render::excavator(
                u8::try_from(k).unwrap_or(u8::MAX),
                &pose,
                &e.config.model,
                &links,
                e.joints_rad()[0],
            ));
        }
        for (k, truck) in self.trucks.iter().enumerate() {
            if let Some(pose) = self.site_from_truck(k, t) {
                objects.extend(render::truck(&pose, &truck.vessel));
            }
        }
        let day = self.day_at(t);
        for c in &self.columns {
            let ground = self.scene.terrain.height_at(c.x_m, c.y_m);
            objects.extend(render::column(c, ground, day, 0.75));
        }
        for w in &self.workers {
            let [x, y] = w.position_at(t);
            objects.push(render::worker(x, y, self.scene.terrain.height_at(x, y)));
        }
        objects
    }
}

/// The disc around a column a worker (0.25 m in radius) keeps out of: the section's half-diagonal plus the
/// body and a hand's breadth.
fn keep_out(column: &Column) -> KeepOut {
    let half_diagonal_m = match column.shape {
        ColumnShape::Rect { width_m, depth_m } => 0.5 * width_m.hypot(depth_m),
        ColumnShape::Round { diameter_m } => 0.5 * diameter_m,
    };
    KeepOut {
        center_m: [column.x_m, column.y_m],
        radius_m: half_diagonal_m + 0.25 + 0.15,
    }
}

/// The fleet's stand pose on flat ground at `ground_m`.
fn stand_pose(fleet: &TruckFleetConfig, ground_m: f64) -> Iso3 {
    Iso3::from_parts(
        Translation3::new(fleet.stand_m[0], fleet.stand_m[1], ground_m),
        UnitQuaternion::from_euler_angles(0.0, 0.0, fleet.heading_rad),
    )
}

/// Where `truck` stops: the stand's pose with the driver's offset.
fn parked_pose(fleet: &TruckFleetConfig, truck: &Truck, ground_m: f64) -> Iso3 {
    stand_pose(fleet, ground_m) * truck.stand_from_truck
}

/// The fleet's trucks, each with its stop off the stand (uniform within `park_offset_m` and
/// `park_yaw_deg`, from `seed`) and its load pattern.
fn fleet_trucks(fleet: &TruckFleetConfig, seed: u64) -> Vec<Truck> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x7u64.rotate_left(44));
    let mut uniform = |half: f64| {
        let u: f64 = rng.random_range(-1.0..=1.0);
        u * half.max(0.0)
    };
    (0..fleet.count as usize)
        .map(|k| {
            let (dx, dy) = (uniform(fleet.park_offset_m), uniform(fleet.park_offset_m));
            let yaw = uniform(fleet.park_yaw_deg).to_radians();
            Truck {
                id: format!("truck{}", k + 1),
                vessel: Vessel::new(fleet.vessel),
                arrive_s: (k == 0).then_some(fleet.first_arrival_s),
                leave_s: None,
                full_s: None,
                stand_from_truck: Iso3::from_parts(
                    Translation3::new(dx, dy, 0.0),
                    UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
                ),
                pattern: fleet
                    .load_patterns
                    .get(k % fleet.load_patterns.len().max(1))
                    .copied()
                    .unwrap_or(LoadPattern::Spread),
                dumps: 0,
            }
        })
        .collect()
}

/// The truck standing at `t`, if any.
fn standing(trucks: &[Truck], t: f64) -> Option<usize> {
    trucks
        .iter()
        .position(|k| k.arrive_s.is_some_and(|a| a <= t) && k.leave_s.is_none_or(|l| l > t))
}

/// Where a loading cycle may dump: 0.9 m above the rim of the standing truck's vessel, over its centre
/// (`OneHeap`) or the emptiest of three spots along it; nowhere while the truck is full.
fn dump_target(
    fleet: Option<&TruckFleetConfig>,
    trucks: &[Truck],
    t: f64,
    ground_m: f64,
) -> DumpTarget {
    let Some(fleet) = fleet else {
        return DumpTarget::NoTrucks;
    };
    let Some(k) = standing(trucks, t) else {
        return DumpTarget::Wait;
    };
    let truck = &trucks[k];
    if truck.full_s.is_some() {
        return DumpTarget::Wait; // full: the next truck is awaited
    }
    let v = &fleet.vessel;
    let vessel = &truck.vessel;
    let x = match truck.pattern {
        LoadPattern::OneHeap => 0.5 * v.inner_length_m,
        LoadPattern::Spread | LoadPattern::Flattened => [0.3, 0.5, 0.7]
            .map(|f| f * v.inner_length_m)
            .into_iter()
            .min_by(|a, b| {
                let fill = |x: f64| vessel.fill_at(x, 0.5 * v.inner_width_m);
                fill(*a).total_cmp(&fill(*b))
            })
            .unwrap_or(0.5 * v.inner_length_m),
    };
    let pose = parked_pose(fleet, truck, ground_m) * render::truck_from_vessel(v);
    let p = pose * Point3::new(x, 0.5 * v.inner_width_m, v.depth_m + 0.9);
    DumpTarget::Truck(p)
}
