//! An excavator in the world: its base pose over time (driving in, then standing at its work position), the
//! operator's moves turned into joint angles, and the bucket edge cutting the true terrain.

use super::config::{ExcavatorConfig, TaskConfig};
use super::operator::{cycle, ease, grading_passes, DumpAt, Move, MoveEvent, OperatorSkill, Pass};
use crate::terrain::Terrain;
use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sitetwin_core::kinematics::excavator_ik;
use sitetwin_core::Iso3;
use std::collections::VecDeque;

/// Where a dump or spill lands, for the world to resolve (truck vessel or ground).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Release {
    /// Bucket edge, site frame, m.
    pub at_m: Point3<f64>,
    /// Volume released, m³.
    pub volume_m3: f64,
    /// True for a dump (may land in a vessel), false for a spill (falls on the ground).
    pub is_dump: bool,
}

/// Where a loading cycle may dump now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DumpTarget {
    /// The site has no trucks: dump on the heap.
    NoTrucks,
    /// Trucks are expected but none stands at the stand: wait.
    Wait,
    /// Over this site point (a standing truck's vessel).
    Truck(Point3<f64>),
}

/// The state of one excavator.
#[derive(Debug, Clone)]
pub struct Excavator {
    /// Configuration.
    pub config: ExcavatorConfig,
    work_pose: Iso3,
    start_pose: Iso3,
    queue: VecDeque<Move>,
    current: Option<(Move, [f64; 3], f64, f64)>,
    tip_m: [f64; 3],
    pitch_rad: f64,
    joints_rad: [f64; 4],
    passes: VecDeque<Pass>,
    /// The grading passes are done and the bucket has been swung aside.
    done_parked: bool,
    cycles: u64,
    rng: ChaCha8Rng,
    /// Material in the bucket, m³.
    pub carried_m3: f64,
    /// Total volume the edge has cut, m³.
    pub cut_m3: f64,
}

/// A machine pose standing on `terrain` at `(x, y)` with heading `yaw`: pitched and rolled with the ground
/// under its tracks (±1.5 m along, ±1.2 m across).
pub fn pose_on_ground(terrain: &Terrain, x: f64, y: f64, yaw: f64) -> Iso3 {
    let (fx, fy) = (yaw.cos(), yaw.sin());
    let h = |a: f64, b: f64| terrain.height_at(x + a, y + b);
    let pitch = -((h(1.5 * fx, 1.5 * fy) - h(-1.5 * fx, -1.5 * fy)) / 3.0).atan();
    let roll = ((h(-1.2 * fy, 1.2 * fx) - h(1.2 * fy, -1.2 * fx)) / 2.4).atan();
    Iso3::from_parts(
        Translation3::new(x, y, h(0.0, 0.0)),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

/// The park posture's edge position and pitch (machine frame): bucket resting in front.
const PARK_TIP_M: [f64; 3] = [4.0, 0.0, 0.8];
const PARK_PITCH_RAD: f64 = -1.9;
/// How high over the dig face a loading operator holds the bucket while no truck stands, m.
const READY_HEIGHT_M: f64 = 1.5;
/// How long the swing back over the dig face takes, s.
const READY_SWING_S: f64 = 4.0;
/// Where a grading operator leaves the bucket when the pad is done: swung to the side, off the ground and out
/// of the cab LiDAR's view of the pad (machine frame).
const DONE_TIP_M: [f64; 3] = [1.0, 3.5, 1.0];

impl Excavator {
    /// Places the machine on the initial terrain: it starts `drive_in_m` behind its work position.
    pub fn new(config: ExcavatorConfig, terrain: &Terrain, seed: u64) -> Self {
        let [x, y] = config.position_m;
        let back = config.drive_in_m;
        let (c, s) = (config.yaw_rad.cos(), config.yaw_rad.sin());
        let work_pose = pose_on_ground(terrain, x, y, config.yaw_rad);
        let start_pose = pose_on_ground(terrain, x - back * c, y - back * s, config.yaw_rad);
        let joints_rad = excavator_ik(
            &config.model.links,
            lift(PARK_TIP_M, &config),
            PARK_PITCH_RAD,
        )
        .map_or([0.0, 0.3, -1.5, -1.0], |q| config.model.clamp(q));
        let id_seed = config
            .id
            .bytes()
            .fold(seed ^ 0xe8ca, |h, b| h.rotate_left(7) ^ u64::from(b));
        Self {
            config,
            work_pose,
            start_pose,
            queue: VecDeque::new(),
            current: None,
            tip_m: PARK_TIP_M,
            pitch_rad: PARK_PITCH_RAD,
            joints_rad,
            passes: VecDeque::new(),
            done_parked: false,
            cycles: 0,
            rng: ChaCha8Rng::seed_from_u64(id_seed),
            carried_m3: 0.0,
            cut_m3: 0.0,
        }
    }

    /// True machine pose at `t_s`: easing in from the start pose to the work pose over `drive_in_s`, then
    /// standing (a pure function of time, so the IMU model can differentiate it).
    pub fn site_from_machine(&self, t_s: f64) -> Iso3 {
        let s = ease(t_s / self.config.drive_in_s.max(1e-9));
        self.start_pose.lerp_slerp(&self.work_pose, s)
    }

    /// True joint angles now, rad.
    pub fn joints_rad(&self) -> [f64; 4] {
        self.joints_rad
    }

    /// Link-end poses now (swing, boom tip, arm tip, bucket edge), machine frame.
    pub fn machine_from_links(&self) -> [Iso3; 4] {
        self.config.model.machine_from_links(self.joints_rad)
    }

    /// Plans the grading passes of the rectangle `[x0, x1, y0, y1]` (site frame) down to `design_z_m`.
    pub fn plan_grading(&mut self, rect_site_m: [f64; 4], design_z_m: f64, terrain: &Terrain) {
        let machine_from_site = self.work_pose.inverse();
        let corner = |x: f64, y: f64| machine_from_site * Point3::new(x, y, design_z_m);
        let (a, b) = (
            corner(rect_site_m[0], rect_site_m[2]),
            corner(rect_site_m[1], rect_site_m[3]),
        );
        let rect = [a.x.min(b.x), a.x.max(b.x), a.y.min(b.y), a.y.max(b.y)];
        let cx = 0.5 * (rect_site_m[0] + rect_site_m[1]);
        let cy = 0.5 * (rect_site_m[2] + rect_site_m[3]);
        let ground = (machine_from_site * Point3::new(cx, cy, terrain.height_at(cx, cy))).z;
        let design = a.z;
        let skill = OperatorSkill::default();
        let passes = grading_passes(
            rect,
            ground,
            design,
            self.config.bucket_width_m,
            0.13,
            &skill,
            &mut self.rng,
        );
        self.passes = passes.into();
    }

    /// Advances the operator and the arm by `dt_s` to `t_s`, cutting `terrain` where the edge is below it.
    /// `dump_target` says where a loading cycle may dump. Returns what fell off or was dumped this step.
    pub fn step(
        &mut self,
        t_s: f64,
        terrain: &mut Terrain,
        dump_target: impl Fn() -> DumpTarget,
    ) -> Option<Release> {
        if t_s < self.config.drive_in_s {
            return None; // driving in with the bucket parked
        }
        if self.current.is_none() {
            self.plan_next(t_s, terrain, &dump_target);
        }
        let (mv, from_tip, from_pitch, t0) = self.current?;
        let s = ease((t_s - t0) / mv.duration_s.max(1e-9));
        let tip = [0, 1, 2].map(|k| from_tip[k] + (mv.tip_m[k] - from_tip[k]) * s);
        let pitch = from_pitch + (mv.pitch_rad - from_pitch) * s;
        if let Some(q) = excavator_ik(&self.config.model.links, lift(tip, &self.config), pitch) {
            self.joints_rad = self.config.model.clamp(q);
            (self.tip_m, self.pitch_rad) = (tip, pitch);
        }
        let edge = self.site_from_machine(t_s) * self.machine_from_links()[3];
        let edge = Point3::from(edge.translation.vector);
        let ground = terrain.height_at(edge.x, edge.y);
        if edge.z < ground && self.carried_m3 < self.config.bucket_m3 {
            let room = self.config.bucket_m3 - self.carried_m3;
            let half_width = 0.5 * self.config.bucket_width_m;
            let removed = terrain.cut_at_most(edge.x, edge.y, half_width, edge.z, room);
            self.carried_m3 += removed;
            self.cut_m3 += removed;
        }
        if t_s - t0 < mv.duration_s {
            return None;
        }
        self.current = self
            .queue
            .pop_front()
            .map(|next| (next, self.tip_m, self.pitch_rad, t_s));
        match mv.event {
            MoveEvent::None => None,
            MoveEvent::Spill(share) => {
                let volume_m3 = self.carried_m3 * share;
                self.carried_m3 -= volume_m3;
                Some(Release {
                    at_m: edge,
                    volume_m3,
                    is_dump: false,
                })
            }
            MoveEvent::Dump => {
                let volume_m3 = std::mem::take(&mut self.carried_m3);
                Some(Release {
                    at_m: edge,
                    volume_m3,
                    is_dump: true,
                })
            }
        }
    }

    /// Queues the next cycle, or a one-second hold when there is nothing to do yet.
    fn plan_next(&mut self, t_s: f64, terrain: &Terrain, dump_target: &impl Fn() -> DumpTarget) {
        let machine_from_site = self.site_from_machine(t_s).inverse();
        let spill = {
            let (lo, hi) = OperatorSkill::default().spill_share;
            self.rng.random_range(lo..=hi)
        };
        let hold = Move {
            tip_m: self.tip_m,
            pitch_rad: self.pitch_rad,
            duration_s: 1.0,
            event: MoveEvent::None,
        };
        let moves = match self.config.task.clone() {
            TaskConfig::Idle => vec![hold],
            TaskConfig::Grading { spoil_m, .. } => match self.passes.pop_front() {
                Some(pass) => {
                    let spoil = Point3::new(
                        spoil_m[0],
                        spoil_m[1],
                        terrain.height_at(spoil_m[0], spoil_m[1]) + 1.6,
                    );
                    let dump = machine_from_site * spoil;
                    cycle(&pass, DumpAt::Point(dump.coords.into()), spill)
                }
                None if !self.done_parked => {
                    self.done_parked = true;
                    vec![Move {
                        tip_m: DONE_TIP_M,
                        pitch_rad: PARK_PITCH_RAD,
                        duration_s: 4.0,
                        event: MoveEvent::None,
                    }]
                }
                None => vec![hold],
            },
            TaskConfig::Loading { dig_m, heap_m } => {
                let target = match dump_target() {
                    DumpTarget::Truck(p) => Some(p),
                    DumpTarget::Wait => None,
                    DumpTarget::NoTrucks => Some(Point3::new(
                        heap_m[0],
                        heap_m[1],
                        terrain.height_at(heap_m[0], heap_m[1]) + 2.0,
                    )),
                };
                match target {
                    Some(site_point) => {
                        let dump = machine_from_site * site_point;
                        let pass = self.dig_pass(dig_m, terrain, &machine_from_site);
                        cycle(&pass, DumpAt::Point(dump.coords.into()), spill)
                    }
                    // No truck to load: the bucket swings back over the dig face and holds there, as an
                    // operator does, not over a full truck driving off or the stand the next drives onto.
                    None => {
                        let ground = terrain.height_at(dig_m[0], dig_m[1]);
                        let over_dig = machine_from_site
                            * Point3::new(dig_m[0], dig_m[1], ground + READY_HEIGHT_M);
                        let ready: [f64; 3] = over_dig.coords.into();
                        let away = (0..3)
                            .map(|k| (ready[k] - self.tip_m[k]).powi(2))
                            .sum::<f64>()
                            > 0.01;
                        match away {
                            true => vec![Move {
                                tip_m: ready,
                                duration_s: READY_SWING_S,
                                ..hold
                            }],
                            false => vec![hold],
                        }
                    }
                }
            }
        };
        self.cycles += 1;
        self.queue = moves.into();
        self.current = self
            .queue
            .pop_front()
            .map(|m| (m, self.tip_m, self.pitch_rad, t_s));
    }

    /// A drag across the dig face: centred at `dig_m` shifted sideways by cycle, 0.35 m under the ground.
    fn dig_pass(&self, dig_m: [f64; 2], terrain: &Terrain, machine_from_site: &Iso3) -> Pass {
        let lateral = [-0.8, 0.0, 0.8][(self.cycles % 3) as usize];
        let centre = machine_from_site * Point3::new(dig_m[0], dig_m[1], 0.0);
        let radial = Vector3::new(centre.x, centre.y, 0.0).normalize();
        let side = Vector3::new(-radial.y, radial.x, 0.0);
        let c = centre.coords + side * lateral;
        let far = c + radial * 0.9;
        let near = c - radial * 0.9;
        let site_from_machine = machine_from_site.inverse();
        let ground_at = |p: Vector3<f64>| {
            let s = site_from_machine * Point3::from(p);
            (machine_from_site * Point3::new(s.x, s.y, terrain.height_at(s.x, s.y))).z
        };
        let ground = ground_at(far).max(ground_at(near));
        Pass {
            far_m: [far.x, far.y],
            near_m: [near.x, near.y],
            floor_z_m: ground_at(c) - 0.35,
            ground_z_m: ground,
            overdig: None,
        }
    }
}

/// The operator's targets are in the machine frame; the chain's base sits `base_height_m` above it.
fn lift(tip_m: [f64; 3], config: &ExcavatorConfig) -> [f64; 3] {
    [tip_m[0], tip_m[1], tip_m[2] - config.model.base_height_m]
}
