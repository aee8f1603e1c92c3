//! Multi-machine sites: the named scenarios (`grading`, `loading`, `columns`, `site`) and their sensor
//! streams with ground truth.
//!
//! A [`SiteSim`] owns a [`World`] and yields every sensor's frames in capture-time order. The world steps
//! on a fixed grid, so a `SiteSim` restricted to some sensors ([`SiteSim::only`]) sees exactly the same
//! world as the full one: each edge agent can simulate its own machine and still agree with the others.

mod config;
mod control;
mod excavator;
mod operator;
mod presets;
mod render;
mod sensors;
mod truth;
mod workers;
mod world;

pub use config::{
    ExcavatorConfig, GradingDesignConfig, LoadPattern, MastConfig, MoundConfig, SiteConfig,
    TaskConfig, TruckFleetConfig, WorkersConfig,
};
pub use control::{ControlPointObservation, CONTROL_GNSS_SIGMA_M};
pub use excavator::pose_on_ground;
pub use presets::{preset, SCENARIO_NAMES};
pub use render::{truck_from_vessel, vessel_rim_in_truck};
pub use sensors::{sensors as sensors_of, Mount, SensorInfo};
pub use truth::{truck_template_points, ColumnTruth, TruckTruth};
pub use world::{Design, JointSample, SoilLedger, Truck, World, PHYSICS_HZ};

use crate::gnss::GnssFix;
use crate::imu::{ImuBias, ImuSample};
use crate::scenario::SIM_EPOCH_NS;
use crate::SimError;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use sitetwin_core::{Iso3, PointCloud};

/// One joint-sensor reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointReading {
    /// Time, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// True angles, rad.
    pub true_rad: [f64; 4],
    /// As read (truth plus noise), rad.
    pub measured_rad: [f64; 4],
}

/// One sensor frame with the state of what carries the sensor at its capture time.
#[derive(Debug, Clone)]
pub struct SensorFrame {
    /// Index of the sensor in [`SiteSim::sensors`].
    pub sensor: usize,
    /// Source name.
    pub source: String,
    /// Frame index of this sensor, from 0.
    pub index: u64,
    /// Capture time of the first ray, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// True pose of the machine or mast base.
    pub site_from_machine: Iso3,
    /// True extrinsic (base to sensor; for an arm sensor through the true joints).
    pub machine_from_sensor: Iso3,
    /// Extrinsic as the machine knows it (nominal mount; for an arm sensor through the measured joints).
    pub machine_from_sensor_nominal: Iso3,
    /// Returns in the sensor frame.
    pub cloud: PointCloud,
    /// Capture time of each point after `stamp_ns`, s.
    pub time_offset_s: Vec<f32>,
    /// What each point lies on: the ground, a machine's body or one of its links (truth labels).
    pub parts: Vec<crate::scene::Part>,
    /// Joint readings since the machine's previous primary frame (empty for masts and secondary sensors).
    pub joints: Vec<JointReading>,
    /// GNSS fixes since the previous primary frame.
    pub gnss: Vec<GnssFix>,
    /// IMU samples since the previous primary frame.
    pub imu: Vec<ImuSample>,
}

#[derive(Debug, Clone)]
struct MachineStreams {
    joint_rng: ChaCha8Rng,
    gnss_rng: ChaCha8Rng,
    imu_rng: ChaCha8Rng,
    imu_bias: ImuBias,
    last_t_s: Option<f64>,
}

/// A running site simulation.
#[derive(Debug, Clone)]
pub struct SiteSim {
    world: World,
    sensors: Vec<SensorInfo>,
    enabled: Vec<bool>,
    next_index: Vec<u64>,
    rngs: Vec<ChaCha8Rng>,
    machines: Vec<MachineStreams>,
    /// The frame the GNSS fixes are made in.
    site_frame: sitetwin_core::crs::SiteFrame,
}

/// Time `t_s` after the scenario start as ns since the Unix epoch.
pub fn stamp_ns(t_s: f64) -> i64 {
    SIM_EPOCH_NS + (t_s * 1e9).round() as i64
}

impl SiteSim {
    /// Starts a site after checking its configuration.
    pub fn new(config: SiteConfig) -> Result<Self, SimError> {
        config.validate()?;
        let sensors = sensors::sensors(&config);
        let rngs = sensors
            .iter()
            .map(|s| ChaCha8Rng::seed_from_u64(sensors::name_seed(config.seed, &s.frame_id)))
            .collect();
        let machines = config
            .excavators
            .iter()
            .map(|e| {
                let seed = sensors::name_seed(config.seed, &e.id);
                MachineStreams {
                    joint_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x701),
                    gnss_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x6e55),
                    imu_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x1a0),
                    imu_bias: e
                        .imu
                        .draw_bias(&mut ChaCha8Rng::seed_from_u64(seed ^ 0xb1a5)),
                    last_t_s: None,
                }
            })
            .collect();
        Ok(Self {
            site_frame: config.site_frame()?,
            enabled: vec![true; sensors.len()],
            next_index: vec![0; sensors.len()],
            world: World::new(config),
            sensors,
            rngs,
            machines,
        })
    }

    /// A named scenario ([`SCENARIO_NAMES`]) with `seed` and, if given, another duration.
    pub fn named(name: &str, seed: u64, duration_s: Option<f64>) -> Result<Self, SimError> {
        Self::named_in(
            name,
            seed,
            duration_s,
            &sitetwin_core::crs::SiteFrameTables::default(),
        )
    }

    /// A named scenario whose site frame is `frame`'s (`[site_crs]`, the true `[site_calibration]`).
    pub fn named_in(
        name: &str,
        seed: u64,
        duration_s: Option<f64>,
        frame: &sitetwin_core::crs::SiteFrameTables,
    ) -> Result<Self, SimError> {
        let mut config = preset(name, seed).ok_or_else(|| {
            SimError::Invalid(format!(
                "unknown scenario {name:?}; known: {SCENARIO_NAMES:?}"
            ))
        })?;
        if let Some(d) = duration_s {
            config.duration_s = d;
        }
        config.site_crs = frame.site_crs;
        config.site_calibration = frame.site_calibration;
        Self::new(config)
    }

    /// Restricts the frames to the sensors whose source names are listed (the world is unchanged).
    pub fn only(mut self, sources: &[&str]) -> Result<Self, SimError> {
        for s in sources {
            if !self.sensors.iter().any(|x| x.source == *s) {
                return Err(SimError::Invalid(format!(
                    "no sensor with source name {s:?}"
                )));
            }
        }
        self.enabled = self
            .sensors
            .iter()
            .map(|x| sources.contains(&x.source.as_str()))
            .collect();
        Ok(self)
    }

    /// The sensors, in frame order.
    pub fn sensors(&self) -> &[SensorInfo] {
        &self.sensors
    }

    /// The world (ground truth now).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The world, to step it further or query its scene.
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// The IMU's true turn-on biases of excavator `machine`.
    pub fn imu_bias(&self, machine: usize) -> Option<ImuBias> {
        self.machines.get(machine).map(|m| m.imu_bias)
    }

    /// Frames the enabled sensors produce over the duration.
    pub fn frame_count(&self) -> u64 {
        let d = self.world.config().duration_s;
        self.sensors
            .iter()
            .zip(&self.enabled)
            .filter(|(_, e)| **e)
            .map(|(s, _)| s.frame_count(d))
            .sum()
    }

    /// Whether sensor `k` is its machine's primary one (carries the joints, GNSS and IMU streams).
    fn is_primary(&self, k: usize) -> Option<usize> {
        let machine = match self.sensors[k].mount {
            Mount::Cab { machine } => machine,
            Mount::Arm { machine } => {
                let has_cab = self
                    .sensors
                    .iter()
                    .any(|s| s.mount == Mount::Cab { machine });
                if has_cab {
                    return None;
                }
                machine
            }
            Mount::Mast { .. } => return None,
        };
        Some(machine)
    }

    /// The sensor and capture time (s) of the next frame, without producing it.
    pub fn peek(&self) -> Option<(usize, f64)> {
        let duration = self.world.config().duration_s;
        (0..self.sensors.len())
            .filter(|&k| self.enabled[k])
            .map(|k| (k, self.sensors[k].frame_time_s(self.next_index[k])))
            .filter(|(_, t)| *t < duration)
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// The next frame of any enabled sensor, or `None` when the scenario is over.
    pub fn next_frame(&mut self) -> Option<SensorFrame> {
        let (k, t) = self.peek()?;
        let index = self.next_index[k];
        self.next_index[k] += 1;
        self.world.advance_to(t);
        let info = self.sensors[k].clone();
        let (site_from_machine, machine_from_sensor) = self.poses(&info, t);
        let primary = self.is_primary(k);
        let (joints, gnss, imu) = match primary {
            Some(m) => self.machine_streams(m, t),
            None => (Vec::new(), Vec::new(), Vec::new()),
        };
        let mut rng = std::mem::replace(&mut self.rngs[k], ChaCha8Rng::seed_from_u64(0));
        let nominal = match info.mount {
            Mount::Arm { machine } => {
                // What the machine computes: forward kinematics of the joint sensors' reading now.
                let e = &self.world.excavators[machine];
                let noise = Normal::new(0.0, e.config.joint_noise_rad.max(0.0)).ok();
                let q = e
                    .joints_rad()
                    .map(|q| q + noise.map_or(0.0, |n| n.sample(&mut rng)));
                e.config.model.machine_from_arm(q) * info.mount_from_sensor_nominal
            }
            _ => info.mount_from_sensor_nominal,
        };
        let n = info.lidar.points_per_frame();
        let site_from_sensor = site_from_machine * machine_from_sensor;
        let scan = info.lidar.scan_timed(
            self.world.scene(),
            &site_from_sensor,
            index * n as u64,
            n,
            &mut rng,
        );
        self.rngs[k] = rng;
        Some(SensorFrame {
            sensor: k,
            source: info.source.clone(),
            index,
            stamp_ns: stamp_ns(t),
            site_from_machine,
            machine_from_sensor,
            machine_from_sensor_nominal: nominal,
            cloud: scan.cloud,
            time_offset_s: scan.time_offset_s,
            parts: scan.parts,
            joints,
            gnss,
            imu,
        })
    }

    /// True pose of sensor `k` now (at the world's time), site frame.
    pub fn site_from_sensor(&self, k: usize) -> Option<Iso3> {
        let info = self.sensors.get(k)?;
        let (site_from_machine, machine_from_sensor) = self.poses(info, self.world.t_s());
        Some(site_from_machine * machine_from_sensor)
    }

    /// True base pose and extrinsic of a sensor at `t`.
    fn poses(&self, info: &SensorInfo, t: f64) -> (Iso3, Iso3) {
        match info.mount {
            Mount::Cab { machine } => (
                self.world.excavators[machine].site_from_machine(t),
                info.mount_from_sensor,
            ),
            Mount::Arm { machine } => {
                let e = &self.world.excavators[machine];
                (
                    e.site_from_machine(t),
                    e.config.model.machine_from_arm(e.joints_rad()) * info.mount_from_sensor,
                )
            }
            Mount::Mast { mast } => (
                sensors::site_from_mast(&self.world.config().masts[mast], self.world.terrain()),
                info.mount_from_sensor,
            ),
        }
    }

    /// Joint readings, GNSS fixes and IMU samples of excavator `m` due in `(last, t]`.
    fn machine_streams(
        &mut self,
        m: usize,
        t: f64,
    ) -> (Vec<JointReading>, Vec<GnssFix>, Vec<ImuSample>) {
        let e = self.world.excavators[m].clone();
        let streams = &mut self.machines[m];
        let last = streams.last_t_s.replace(t);
        let due = |rate: f64| -> Vec<f64> {
            if rate <= 0.0 {
                return Vec::new();
            }
            let first = last.map_or(0, |l| (l * rate + 1e-9).floor() as i64 + 1);
            let end = (t * rate + 1e-9).floor() as i64;
            (first..=end).map(|k| k as f64 / rate).collect()
        };
        let noise = Normal::new(0.0, e.config.joint_noise_rad.max(0.0)).ok();
        let mut joints = Vec::new();
        for s in self.world.take_joint_log(m) {
            let mut measured_rad = s.joints_rad;
            for q in &mut measured_rad {
                *q += noise.map_or(0.0, |n| n.sample(&mut streams.joint_rng));
            }
            joints.push(JointReading {
                stamp_ns: stamp_ns(s.t_s),
                true_rad: s.joints_rad,
                measured_rad,
            });
        }
        let origin = &self.site_frame;
        let gnss = due(e.config.gnss.rate_hz)
            .into_iter()
            .map(|ts| {
                let antenna = e.site_from_machine(ts)
                    * nalgebra::Point3::from(crate::Scenario::MACHINE_FROM_ANTENNA_M);
                let mut fix = e.config.gnss.measure(
                    origin,
                    &antenna.coords,
                    stamp_ns(ts),
                    &mut streams.gnss_rng,
                );
                // A dual antenna measures its heading from local east: the site yaw less the
                // site frame's turn from ENU there (a grid's convergence, a calibration's rotation).
                let x_axis = e.site_from_machine(ts).rotation * nalgebra::Vector3::x();
                let yaw_rad = x_axis.y.atan2(x_axis.x)
                    - origin
                        .site_yaw_from_enu_yaw_rad(&antenna.coords)
                        .unwrap_or(0.0);
                e.config
                    .gnss
                    .measure_heading(&mut fix, yaw_rad, &mut streams.gnss_rng);
                fix
            })
            .collect();
        let bias = streams.imu_bias;
        let imu = due(e.config.imu.rate_hz)
            .into_iter()
            .map(|ts| {
                e.config.imu.measure(
                    |x| e.site_from_machine(x),
                    ts,
                    stamp_ns(ts),
                    &bias,
                    &mut streams.imu_rng,
                )
            })
            .collect();
        (joints, gnss, imu)
    }
}

impl Iterator for SiteSim {
    type Item = SensorFrame;

    fn next(&mut self) -> Option<SensorFrame> {
        self.next_frame()
    }
}

#[cfg(test)]
mod tests;
