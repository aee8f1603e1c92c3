//! The part of a `site.toml` a replay needs: which topic carries which source, how each sensor
//! is mounted, and each machine's topics. Reads the files `sitetwin sim record` writes and
//! hand-written ones for bags from elsewhere; keys a replay does not need are ignored.

use crate::record::site_toml::{Pit, Sphere, Trucks};
use serde::Deserialize;
use sitetwin_core::registration::targets::SurveyedSphere;
use sitetwin_edge_agent::source::JointMap;
use sitetwin_edge_agent::{
    DhMachine, InputConfig, InputKind, PoseConfig, PoseMode, SelfFilterConfig,
};
use sitetwin_fusion_hub::calibration::CalibrationConfig;

/// What one source of the site file becomes in its edge agent.
pub struct ReplayInput {
    /// Source name.
    pub source: String,
    /// `[input]`.
    pub input: InputConfig,
    /// `[self_filter]`.
    pub self_filter: SelfFilterConfig,
    /// `[pose]`.
    pub pose: PoseConfig,
}
use sitetwin_analytics::grading::config::{DesignConfig, MachineSources};
use sitetwin_analytics::AnalyticsConfig;
use std::path::Path;

/// The site file, as far as replay reads it.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct ReplaySite {
    /// Scenario name (recordings) or any label.
    pub scenario: String,
    /// LiDAR sources.
    pub sources: Vec<ReplaySource>,
    /// Excavators (or any machine with its own topics).
    pub machines: Vec<ReplayMachine>,
    /// The site frame's WGS 84 origin, for GNSS fixes.
    pub site_origin: Option<sitetwin_core::geodesy::Geodetic>,
    /// The site frame as a projected grid shifted by an origin (`[site_crs]`: `epsg`,
    /// `origin_easting_m`, `origin_northing_m`, `origin_height_m`, `geoid_separation_m`); the GNSS fixes
    /// are projected into it instead of ENU at `site_origin`.
    pub site_crs: Option<sitetwin_core::crs::SiteCrs>,
    /// A site calibration from control points (`[site_calibration]`, as `sitetwin calibrate-site`
    /// writes it): GNSS fixes are carried onto the site grid through it (then shifted by `site_crs`'s
    /// origin).
    pub site_calibration: Option<sitetwin_core::localisation::SiteCalibrationTable>,
    /// False when the clouds' per-point times carry no motion smear (the simulator's): no de-skew.
    pub motion_skewed: Option<bool>,
    /// Calibration spheres as surveyed: the hub registers the masts from them.
    pub spheres: Vec<Sphere>,
    /// Grading designs (`[[designs]]`: id, file, surface, cell_m, tolerance_m, origin_offset_m, boundary).
    pub designs: Vec<DesignConfig>,
    /// The trucks' template and stand, for the loading analysis.
    pub trucks: Option<Trucks>,
    /// The soil pit, for the excavation point.
    pub pit: Option<Pit>,
    /// The BIM columns and their schedule, for column progress.
    pub columns: Option<sitetwin_analytics::columns::ColumnsConfig>,
    /// Where column notifications go.
    pub notify: Option<sitetwin_analytics::notify::NotifyConfig>,
    /// How grading and the as-built surface are measured (`[grading]`, e.g. `surface_interval_s`: a
    /// project of days scanned hourly wants one surface a day, not one a minute of capture time).
    pub grading: Option<sitetwin_analytics::grading::config::GradingConfig>,
    /// What the archive keeps of poses and registered clouds (`[trace]`: `pose_interval_s`,
    /// `cloud_interval_s`, `cloud_max_points`; the analytics defaults when absent).
    pub trace: Option<sitetwin_analytics::trace::TraceConfig>,
    /// The folder of the site file (its relative paths start here); set by [`ReplaySite::read`].
    #[serde(skip)]
    pub dir: std::path::PathBuf,
}

/// One LiDAR.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct ReplaySource {
    /// Source name (the edge agent's id for it).
    pub source: String,
    /// `sensor_msgs/msg/PointCloud2` topic.
    pub topic: String,
    /// The frame it is mounted on (`/tf_static` holds the mount).
    pub parent_frame_id: String,
    /// `cab`, `arm`, `mast` (or empty: fixed on `parent_frame_id`).
    pub kind: String,
    /// The machine carrying it, if any.
    pub machine: Option<String>,
    /// Per-point time field and unit, when the driver's are not found automatically.
    pub time_field: String,
    /// See [`InputConfig::time_unit`].
    pub time_unit: String,
}

/// One machine's topics and frames.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct ReplayMachine {
    /// Machine id.
    pub id: String,
    /// Excavator model preset (`pc138us`, `zx200`), for arm sensors and the self-filter.
    pub model: String,
    /// `sensor_msgs/msg/JointState` topic.
    pub joint_states_topic: String,
    /// `sensor_msgs/msg/Imu` topic.
    pub imu_topic: String,
    /// `sensor_msgs/msg/NavSatFix` topic.
    pub gnss_topic: String,
    /// `geometry_msgs/msg/PoseStamped` or `nav_msgs/msg/Odometry` topic, site frame.
    pub pose_topic: String,
    /// The body frame.
    pub base_frame_id: String,
    /// The `JointState` names of its swing, boom, arm and bucket joints (default: those names).
    pub joint_map: JointMap,
    /// A URDF of the machine (relative to the site file): its chain and `<collision>` solids, for the
    /// self-filter. Takes precedence over `model` and the DH keys.
    pub urdf: String,
    /// The DH chain (`sim record` writes it; used when `model` is no preset): the swing base's height…
    pub base_height_m: f64,
    /// … `a_i`, m …
    pub dh_a_m: Vec<f64>,
    /// … `α_i`, rad …
    pub dh_alpha_rad: Vec<f64>,
    /// … `d_i`, m …
    pub dh_d_m: Vec<f64>,
    /// … joint offsets, rad …
    pub dh_theta_offset_rad: Vec<f64>,
    /// … the cylinder radius round each link, m …
    pub link_radius_m: Vec<f64>,
    /// … and `[lower, upper]` per joint, rad.
    pub limits_rad: Vec<[f64; 2]>,
}

impl ReplayMachine {
    /// The self-filter of this machine's cab sensors: its URDF, else its preset, else its DH table with
    /// link radii; `None` (no self-filter, warned) when it has none of them.
    fn self_filter(&self, dir: &Path) -> Option<SelfFilterConfig> {
        let on = SelfFilterConfig {
            enabled: true,
            machine: self.id.clone(),
            ..SelfFilterConfig::default()
        };
        if !self.urdf.is_empty() {
            return Some(SelfFilterConfig {
                urdf: dir.join(&self.urdf),
                ..on
            });
        }
        if sitetwin_core::machine::ExcavatorModel::preset(&self.model).is_some() {
            return Some(SelfFilterConfig {
                machine: self.model.clone(),
                ..on
            });
        }
        if !self.dh_a_m.is_empty() && !self.link_radius_m.is_empty() {
            return Some(SelfFilterConfig {
                dh: Some(DhMachine {
                    base_height_m: self.base_height_m,
                    dh_a_m: self.dh_a_m.clone(),
                    dh_alpha_rad: self.dh_alpha_rad.clone(),
                    dh_d_m: self.dh_d_m.clone(),
                    dh_theta_offset_rad: self.dh_theta_offset_rad.clone(),
                    link_radius_m: self.link_radius_m.clone(),
                    limits_rad: self.limits_rad.clone(),
                }),
                ..on
            });
        }
        tracing::warn!(
            machine = %self.id,
            "no urdf, preset model or DH table with link_radius_m: its cab sensors get no self-filter"
        );
        None
    }
}

impl ReplaySite {
    /// The hub's sphere registration: every selected mast source, from the surveyed spheres (none
    /// when the file lists fewer than three).
    pub fn calibration(&self, selected: &[String]) -> CalibrationConfig {
        if self.spheres.len() < 3 {
            return CalibrationConfig::default();
        }
        CalibrationConfig {
            sphere_sources: self
                .sources
                .iter()
                .filter(|s| s.kind == "mast" && selected.contains(&s.source))
                .map(|s| s.source.clone())
                .collect(),
            spheres: self
                .spheres
                .iter()
                .map(|s| SurveyedSphere {
                    id: s.id.clone(),
                    site_m: [s.x_m, s.y_m, s.z_m],
                    radius_m: s.radius_m,
                })
                .collect(),
            ..CalibrationConfig::default()
        }
    }

    /// Analytics for this site: its designs and truck template (files relative to the site file at `path`),
    /// trucks, pit, and which sources belong to which machine.
    pub fn analytics(&self, path: &Path) -> anyhow::Result<AnalyticsConfig> {
        let mut machines: Vec<MachineSources> = Vec::new();
        for s in &self.sources {
            let Some(id) = &s.machine else { continue };
            match machines.iter_mut().find(|m| &m.id == id) {
                Some(m) => m.sources.push(s.source.clone()),
                None => machines.push(MachineSources {
                    id: id.clone(),
                    sources: vec![s.source.clone()],
                }),
            }
        }
        let mut pit = self.pit.clone();
        // Without a stated reach, the digging machine's own: from its URDF, preset or DH table.
        if let Some(p) = pit.as_mut().filter(|p| p.reach_m.is_none()) {
            if let Some(m) = self.machines.iter().find(|m| m.id == p.machine) {
                p.reach_m = m
                    .self_filter(&self.dir)
                    .and_then(|f| f.description(&m.joint_map).ok())
                    .and_then(|d| d.reach_m());
                tracing::info!(machine = %m.id, reach_m = ?p.reach_m, "pit reach from the machine's description");
            }
        }
        Ok(AnalyticsConfig {
            designs: self.designs.clone(),
            trucks: self.trucks.clone(),
            pit,
            columns: self.columns.clone().unwrap_or_default(),
            notify: self.notify.clone().unwrap_or_default(),
            grading: self.grading.clone().unwrap_or_default(),
            machines,
            site_crs: self.site_crs,
            site_calibration: self.site_calibration,
            trace: self.trace.clone().unwrap_or_default(),
            base_dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
            ..AnalyticsConfig::default()
        })
    }

    /// Reads the file at `path`.
    pub fn read(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()))?;
        let mut site: ReplaySite =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        site.dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        anyhow::ensure!(
            !site.sources.is_empty(),
            "{} lists no [[sources]]",
            path.display()
        );
        Ok(site)
    }

    /// Each source's input, self-filter and pose settings, reading `bag`: a machine with a pose
    /// topic passes its poses through (it already fuses); otherwise the EKF runs on its GNSS and
    /// IMU at the file's site origin.
    pub fn inputs(&self, bag: &Path) -> anyhow::Result<Vec<ReplayInput>> {
        self.sources
            .iter()
            .map(|s| {
                let machine = match &s.machine {
                    Some(id) => {
                        Some(self.machines.iter().find(|m| &m.id == id).ok_or_else(|| {
                            anyhow::anyhow!(
                                "source {} names machine {id}, not in [[machines]]",
                                s.source
                            )
                        })?)
                    }
                    None => None,
                };
                let mut input = InputConfig {
                    kind: InputKind::Bag,
                    path: bag.to_path_buf(),
                    points_topic: s.topic.clone(),
                    base_frame_id: s.parent_frame_id.clone(),
                    time_field: s.time_field.clone(),
                    ..InputConfig::default()
                };
                if !s.time_unit.is_empty() {
                    input.time_unit.clone_from(&s.time_unit);
                }
                let mut self_filter = SelfFilterConfig::default();
                if let Some(m) = machine {
                    input.pose_topic.clone_from(&m.pose_topic);
                    input.imu_topic.clone_from(&m.imu_topic);
                    input.gnss_topic.clone_from(&m.gnss_topic);
                    input.joints_topic.clone_from(&m.joint_states_topic);
                    input.joint_map.clone_from(&m.joint_map);
                    input.base_frame_id.clone_from(&m.base_frame_id);
                    if s.kind == "arm" {
                        input.arm_frame_id.clone_from(&s.parent_frame_id);
                        input.arm_model.clone_from(&m.model);
                        if !m.urdf.is_empty() {
                            input.arm_urdf = self.dir.join(&m.urdf);
                        }
                    }
                    if s.kind == "cab" {
                        self_filter = m.self_filter(&self.dir).unwrap_or_default();
                    }
                }
                let mut pose = PoseConfig {
                    mode: match input.pose_topic.is_empty() {
                        true => PoseMode::Ekf,
                        false => PoseMode::Source,
                    },
                    ..PoseConfig::default()
                };
                if let Some(origin) = self.site_origin {
                    pose.site_origin = origin;
                }
                pose.site_crs = self.site_crs;
                pose.site_calibration = self.site_calibration;
                if self.motion_skewed == Some(false) {
                    pose.deskew_knot_ms = 0.0;
                }
                Ok(ReplayInput {
                    source: s.source.clone(),
                    input,
                    self_filter,
                    pose,
                })
            })
            .collect()
    }
}
