//! What a multi-machine site simulates: machines with their tasks and sensors, masts, trucks, columns,
//! designs and workers. Every field has a documented default; the named scenarios are in [`super::presets`].

use crate::columns::ColumnFieldConfig;
use crate::gnss::{GnssModel, DEFAULT_SITE_ORIGIN};
use crate::imu::ImuModel;
use crate::lidar::LidarModel;
use crate::scene::SphereConfig;
use crate::terrain::TerrainConfig;
use crate::truck::VesselConfig;
use crate::SimError;
use sitetwin_core::machine::ExcavatorModel;

/// A whole simulated site.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SiteConfig {
    /// Scenario name (`grading`, `loading`, `columns`, `site`, or your own).
    pub name: String,
    /// Seed of every random draw.
    pub seed: u64,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Initial terrain.
    pub terrain: TerrainConfig,
    /// A soil mound raised on the initial terrain (the loading scenario's pit), if any.
    pub mound: Option<MoundConfig>,
    /// Where the site frame's ENU origin is on WGS84.
    pub site_origin: sitetwin_core::geodesy::Geodetic,
    /// The site frame as a projected grid shifted by an origin (`[site_crs]`); None: ENU at
    /// `site_origin`, or the calibration's grid.
    pub site_crs: Option<sitetwin_core::crs::SiteCrs>,
    /// The true relation of GNSS positions to the site grid (`[site_calibration]`'s form): the simulated
    /// fixes come from the site frame through it, and the control points show it to a calibration.
    pub site_calibration: Option<sitetwin_core::localisation::SiteCalibrationTable>,
    /// Length of one project day in simulated seconds (86 400 = real time; less compresses the column
    /// schedule into a shorter run).
    pub seconds_per_day: f64,
    /// Calibration spheres on poles.
    pub spheres: Vec<SphereConfig>,
    /// Total-station survey noise of the spheres' centres (1σ per axis), m.
    pub survey_noise_m: f64,
    /// Grading designs (level rectangles whose level lies below the initial ground).
    pub designs: Vec<GradingDesignConfig>,
    /// Excavators.
    pub excavators: Vec<ExcavatorConfig>,
    /// Fixed LiDAR masts.
    pub masts: Vec<MastConfig>,
    /// Dump trucks arriving at a stand in sequence, if any.
    pub trucks: Option<TruckFleetConfig>,
    /// A field of concrete columns, if any.
    pub columns: Option<ColumnFieldConfig>,
    /// People walking about.
    pub workers: WorkersConfig,
}

impl Default for SiteConfig {
    fn default() -> Self {
        Self {
            name: "custom".into(),
            seed: 42,
            duration_s: 60.0,
            terrain: TerrainConfig::default(),
            mound: None,
            site_origin: DEFAULT_SITE_ORIGIN,
            site_crs: None,
            site_calibration: None,
            seconds_per_day: 86_400.0,
            spheres: Vec::new(),
            survey_noise_m: 0.002,
            designs: Vec::new(),
            excavators: Vec::new(),
            masts: Vec::new(),
            trucks: None,
            columns: None,
            workers: WorkersConfig::default(),
        }
    }
}

/// A cone of loose soil on the initial terrain.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MoundConfig {
    /// Centre, site frame, m.
    pub center_m: [f64; 2],
    /// Base radius, m.
    pub radius_m: f64,
    /// Height above the terrain, m.
    pub height_m: f64,
}

/// A level design rectangle `depth_m` below the initial ground at its centre (\[Molaei\]'s target).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GradingDesignConfig {
    /// Design id.
    pub id: String,
    /// Centre, site frame, m.
    pub center_m: [f64; 2],
    /// Edges along site x and y, m.
    pub size_m: [f64; 2],
    /// Design level below the initial ground at the centre, m.
    pub depth_m: f64,
    /// Grid cell of the graded-area rule, m.
    pub cell_m: f64,
    /// Vertical tolerance, m.
    pub tolerance_m: f64,
}

impl Default for GradingDesignConfig {
    fn default() -> Self {
        Self {
            id: "pad1".into(),
            center_m: [5.0, 0.0],
            size_m: [2.0, 4.0],
            depth_m: 0.5,
            cell_m: 0.1,
            tolerance_m: 0.1,
        }
    }
}

/// What an excavator's operator does.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TaskConfig {
    /// Stands still.
    Idle,
    /// Grades design `design_id` down to its level in lanes, dumping the spoil at `spoil_m`.
    Grading {
        /// Design to grade.
        design_id: String,
        /// Where spoil is dumped, site frame, m.
        spoil_m: [f64; 2],
    },
    /// Digs at `dig_m` and loads the trucks at the stand (or dumps at `heap_m` when there are none).
    Loading {
        /// Centre of the dig face, site frame, m.
        dig_m: [f64; 2],
        /// Where material goes when no truck is configured, site frame, m.
        heap_m: [f64; 2],
    },
}

/// One excavator with its sensors.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExcavatorConfig {
    /// Machine id (the source name of its sensors).
    pub id: String,
    /// Kinematic chain.
    pub model: ExcavatorModel,
    /// Work position, site frame, m.
    pub position_m: [f64; 2],
    /// Heading at the work position, rad.
    pub yaw_rad: f64,
    /// How far it drives in (straight, along its heading) before working, m.
    pub drive_in_m: f64,
    /// Drive-in duration, s.
    pub drive_in_s: f64,
    /// Task.
    pub task: TaskConfig,
    /// Cab LiDAR, if fitted.
    pub cab_lidar: Option<LidarModel>,
    /// Downward tilt of the cab LiDAR on its roof mount, degrees (15° looks far ahead; a grading machine
    /// tilts it further to see the ground in front of its bucket).
    pub cab_pitch_down_deg: f64,
    /// Arm-mounted 2D profilometer (\[Niskanen\]), if fitted.
    pub profilometer: Option<LidarModel>,
    /// GNSS receiver.
    pub gnss: GnssModel,
    /// IMU (machine frame).
    pub imu: ImuModel,
    /// Joint-angle sensor rate, Hz.
    pub joint_rate_hz: f64,
    /// Joint-angle sensor noise (1σ), rad.
    pub joint_noise_rad: f64,
    /// Translation error of the cab LiDAR's nominal extrinsic, m.
    pub extrinsic_error_m: f64,
    /// Rotation error of the cab LiDAR's nominal extrinsic, degrees.
    pub extrinsic_error_deg: f64,
    /// Bucket capacity, m³.
    pub bucket_m3: f64,
    /// Bucket width (the cut's width), m.
    pub bucket_width_m: f64,
}

impl Default for ExcavatorConfig {
    fn default() -> Self {
        Self {
            id: "excavator1".into(),
            model: ExcavatorModel::pc138us(),
            position_m: [0.0, 0.0],
            yaw_rad: 0.0,
            drive_in_m: 6.0,
            drive_in_s: 15.0,
            task: TaskConfig::Idle,
            cab_lidar: Some(LidarModel::horizon()),
            cab_pitch_down_deg: 15.0,
            profilometer: None,
            gnss: GnssModel::default(),
            imu: ImuModel::default(),
            joint_rate_hz: 200.0,
            joint_noise_rad: 0.001,
            extrinsic_error_m: 0.02,
            extrinsic_error_deg: 0.5,
            bucket_m3: 0.5,
            bucket_width_m: 0.8,
        }
    }
}

/// A LiDAR on a fixed mast.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MastConfig {
    /// Mast id (the source name).
    pub id: String,
    /// Foot of the mast, site frame, m.
    pub position_m: [f64; 2],
    /// Sensor height above the ground, m.
    pub height_m: f64,
    /// Heading of the sensor's x axis, degrees (counter-clockwise from site x).
    pub yaw_deg: f64,
    /// Downward tilt, degrees.
    pub pitch_down_deg: f64,
    /// Sensor.
    pub lidar: LidarModel,
    /// Seconds between scans; 0 scans continuously at the sensor's frame rate.
    pub scan_every_s: f64,
    /// Frames per scan when scanning periodically.
    pub frames_per_scan: u32,
    /// Translation error of the nominal mount (what a tape measure says), m.
    pub extrinsic_error_m: f64,
    /// Rotation error of the nominal mount, degrees.
    pub extrinsic_error_deg: f64,
}

/// Dump trucks that come one after another to a stand.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TruckFleetConfig {
    /// Trucks in the sequence.
    pub count: u32,
    /// When the first one reaches the stand, s.
    pub first_arrival_s: f64,
    /// Stand position (centre of the truck), site frame, m.
    pub stand_m: [f64; 2],
    /// Heading at the stand, rad.
    pub heading_rad: f64,
    /// Driving speed, m/s.
    pub speed_m_s: f64,
    /// Time between one truck leaving and the next arriving, s.
    pub gap_s: f64,
    /// A truck leaves when its vessel holds this share of its rated volume…
    pub leave_at_completion: f64,
    /// …or after standing this long, s.
    pub max_stand_s: f64,
    /// Once full, a truck waits this long before it drives off (the operator swings clear; the driver
    /// reacts to the horn), s.
    pub leave_delay_s: f64,
    /// Drivers stop off the stand's nominal pose by up to this much along and across the truck, m
    /// (uniform, drawn per truck from the seed).
    pub park_offset_m: f64,
    /// …and turned by up to this much, degrees.
    pub park_yaw_deg: f64,
    /// How the operator fills each truck, in turn (truck k gets `load_patterns[k % len]`; empty: spread).
    pub load_patterns: Vec<LoadPattern>,
    /// Vessel geometry.
    pub vessel: VesselConfig,
}

/// Where a loading operator drops the buckets into a vessel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoadPattern {
    /// Over the emptiest of three spots along the vessel: several heaps that merge.
    Spread,
    /// Every bucket over the vessel's centre: one heap that spreads as it reaches the heap limit.
    OneHeap,
    /// Spread, then levelled flat with the bucket before the truck leaves.
    Flattened,
}

impl Default for TruckFleetConfig {
    fn default() -> Self {
        Self {
            count: 3,
            first_arrival_s: 20.0,
            stand_m: [0.0, 7.0],
            heading_rad: 0.0,
            speed_m_s: 2.5,
            gap_s: 15.0,
            leave_at_completion: 0.9,
            max_stand_s: 600.0,
            leave_delay_s: 0.0,
            park_offset_m: 0.0,
            park_yaw_deg: 0.0,
            load_patterns: Vec::new(),
            vessel: VesselConfig::default(),
        }
    }
}

/// People walking between random waypoints of an area.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorkersConfig {
    /// Number of workers.
    pub count: u32,
    /// Centre of the area they walk in, site frame, m.
    pub area_center_m: [f64; 2],
    /// Radius of that area, m.
    pub area_radius_m: f64,
    /// Walking speed, m/s.
    pub speed_m_s: f64,
}

impl Default for WorkersConfig {
    fn default() -> Self {
        Self {
            count: 0,
            area_center_m: [0.0, 0.0],
            area_radius_m: 10.0,
            speed_m_s: 1.2,
        }
    }
}

impl SiteConfig {
    /// The site frame the GNSS fixes are made in: `site_calibration` (then shifted by `site_crs`'s
    /// origin), else `site_crs`'s grid, else ENU at `site_origin`.
    pub fn site_frame(&self) -> Result<sitetwin_core::crs::SiteFrame, SimError> {
        sitetwin_core::crs::SiteFrame::new(
            self.site_crs.as_ref(),
            self.site_calibration.as_ref(),
            self.site_origin,
        )
        .map_err(|e| SimError::Invalid(format!("site_crs / site_calibration: {e}")))
    }

    /// Checks ranges and references: positive duration and rates, sphere radii 0.15–0.5 m, unique source
    /// names, tasks naming existing designs.
    pub fn validate(&self) -> Result<(), SimError> {
        self.site_frame()?;
        let out = |field: String, value: f64, range: &'static str| SimError::OutOfRange {
            field,
            value,
            range,
        };
        if self.duration_s.is_nan() || self.duration_s < 0.0 {
            return Err(out("duration_s".into(), self.duration_s, "[0, ∞)"));
        }
        if self.seconds_per_day.is_nan() || self.seconds_per_day <= 0.0 {
            return Err(out(
                "seconds_per_day".into(),
                self.seconds_per_day,
                "(0, ∞)",
            ));
        }
        if self.terrain.resolution_m.is_nan() || self.terrain.resolution_m < 0.01 {
            return Err(out(
                "terrain.resolution_m".into(),
                self.terrain.resolution_m,
                "[0.01, ∞)",
            ));
        }
        for s in &self.spheres {
            if !(0.15..=0.5).contains(&s.radius_m) {
                return Err(out(
                    format!("spheres[{}].radius_m", s.id),
                    s.radius_m,
                    "[0.15, 0.5]",
                ));
            }
        }
        let mut ids = std::collections::BTreeSet::new();
        let lidars = self
            .excavators
            .iter()
            .flat_map(|e| {
                [e.cab_lidar.as_ref(), e.profilometer.as_ref()]
                    .into_iter()
                    .flatten()
            })
            .chain(self.masts.iter().map(|m| &m.lidar));
        for lidar in lidars {
            if lidar.frame_hz.is_nan() || lidar.frame_hz <= 0.0 {
                return Err(out("lidar.frame_hz".into(), lidar.frame_hz, "(0, ∞)"));
            }
        }
        for id in self
            .excavators
            .iter()
            .map(|e| &e.id)
            .chain(self.masts.iter().map(|m| &m.id))
        {
            if !ids.insert(id.clone()) {
                return Err(SimError::Invalid(format!("source id {id:?} is used twice")));
            }
        }
        for e in &self.excavators {
            if let TaskConfig::Grading { design_id, .. } = &e.task {
                if !self.designs.iter().any(|d| &d.id == design_id) {
                    return Err(SimError::Invalid(format!(
                        "excavator {:?} grades design {design_id:?}, which is not in designs",
                        e.id
                    )));
                }
            }
            if e.joint_rate_hz.is_nan() || e.joint_rate_hz <= 0.0 {
                return Err(out(
                    format!("excavators[{}].joint_rate_hz", e.id),
                    e.joint_rate_hz,
                    "(0, ∞)",
                ));
            }
        }
        Ok(())
    }
}
