//! `site.toml`: what a replay of a recording needs to know about the site — the bag, the site
//! origin, which topic carries which source and how it is mounted, the machines' kinematics and
//! topics, the surveyed spheres and the design files. Paths are relative to the file's directory.

use super::designs::DesignFiles;
use super::messages::{points_topic, MachineTopics};
use super::truth::{mount_kind, SphereRow};
use serde::{Deserialize, Serialize};
use sitetwin_sim::site::{Mount, SiteSim};
use sitetwin_sim::{LidarModel, Scenario, JOINT_NAMES};

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteToml {
    /// Scenario name.
    pub scenario: String,
    /// Seed it was simulated with.
    pub seed: u64,
    /// Recorded duration, s.
    pub duration_s: f64,
    /// Simulated seconds per project day (the column schedule's clock).
    pub seconds_per_day: f64,
    /// The ROS 2 bag (MCAP).
    pub bag: String,
    /// The truth tables' directory.
    pub truth_dir: String,
    /// Whether the clouds' per-point times describe a moving sensor's sweep. False here: the
    /// simulator casts each frame's rays from one pose, so a replay must not de-skew them.
    #[serde(default = "motion_skewed_default")]
    pub motion_skewed: bool,
    /// The WGS 84 point of the site frame's ENU origin.
    pub site_origin: SiteOrigin,
    /// The site's projected grid and origin in it (`sim record --site-frame`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub site_crs: Option<sitetwin_core::crs::SiteCrs>,
    /// The calibration solved from `control_points.csv` (`sim record --site-frame` with a true one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub site_calibration: Option<sitetwin_core::localisation::SiteCalibrationTable>,
    /// LiDAR sources.
    pub sources: Vec<Source>,
    /// Excavators.
    pub machines: Vec<Machine>,
    /// Calibration spheres, as surveyed.
    pub spheres: Vec<Sphere>,
    /// Grading designs.
    pub designs: Vec<DesignFile>,
    /// The columns' model and schedule, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub columns: Option<Columns>,
    /// The truck template and stand, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trucks: Option<Trucks>,
    /// The soil pit trucks are loaded from, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pit: Option<Pit>,
}

fn motion_skewed_default() -> bool {
    true
}

/// The site frame's origin: east-north-up axes at this point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteOrigin {
    /// Latitude, degrees north.
    pub lat_deg: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
    /// Height above the WGS 84 ellipsoid, m.
    pub height_m: f64,
}

/// One LiDAR: the topic of its clouds and where it sits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Source {
    /// Source name (the edge agent's id for it).
    pub source: String,
    /// `sensor_msgs/PointCloud2` topic.
    pub topic: String,
    /// The clouds' frame.
    pub frame_id: String,
    /// The frame it is mounted on (`/tf_static` holds the nominal mount).
    pub parent_frame_id: String,
    /// `cab`, `arm` or `mast`.
    pub kind: String,
    /// The excavator carrying it (cab, arm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub machine: Option<String>,
    /// The mast carrying it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mast: Option<String>,
    /// Sensor preset (`horizon`, `hap`, `mid360`, `profilometer`, or `custom`).
    pub lidar: String,
    /// Frame rate, Hz.
    pub frame_hz: f64,
    /// Rays per frame.
    pub points_per_frame: u64,
    /// Seconds between periodic scans (0 = continuous).
    pub scan_every_s: f64,
}

/// One excavator: its kinematic chain and the topics of its other sensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Machine {
    /// Machine id.
    pub id: String,
    /// Model preset name.
    pub model: String,
    /// Height of the chain origin above the machine frame, m.
    pub base_height_m: f64,
    /// Joint names, in chain order.
    pub joint_names: Vec<String>,
    /// DH link lengths `a_i`, m.
    pub dh_a_m: Vec<f64>,
    /// DH twists `α_i`, rad.
    pub dh_alpha_rad: Vec<f64>,
    /// DH offsets `d_i`, m.
    pub dh_d_m: Vec<f64>,
    /// DH joint-angle offsets, rad.
    pub dh_theta_offset_rad: Vec<f64>,
    /// The cylinder round each link, m (the self-filter's solids for a machine that is no preset).
    pub link_radius_m: Vec<f64>,
    /// `[lower, upper]` per joint, rad.
    pub limits_rad: Vec<[f64; 2]>,
    /// `sensor_msgs/JointState` topic.
    pub joint_states_topic: String,
    /// `sensor_msgs/Imu` topic.
    pub imu_topic: String,
    /// `sensor_msgs/NavSatFix` topic.
    pub gnss_topic: String,
    /// `geometry_msgs/PoseStamped` topic (the machine's localisation, site frame).
    pub pose_topic: String,
    /// The body frame.
    pub base_frame_id: String,
    /// GNSS antenna in the body frame, m.
    pub antenna_m: [f64; 3],
}

/// A calibration sphere as surveyed by total station, site frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sphere {
    /// Sphere id.
    pub id: String,
    /// Surveyed centre, m.
    pub x_m: f64,
    /// Surveyed centre, m.
    pub y_m: f64,
    /// Surveyed centre, m.
    pub z_m: f64,
    /// Radius, m.
    pub radius_m: f64,
}

/// A grading design file and its rule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignFile {
    /// Design id.
    pub id: String,
    /// LandXML TIN.
    pub file: String,
    /// Grid cell of the graded-area rule, m.
    pub cell_m: f64,
    /// Vertical tolerance, m.
    pub tolerance_m: f64,
}

pub use sitetwin_analytics::columns::ColumnsConfig as Columns;

/// The masts that look at the column field: the field's centre within half their horizontal view.
fn column_masts(config: &sitetwin_sim::site::SiteConfig) -> Vec<String> {
    let Some(field) = &config.columns else {
        return Vec::new();
    };
    let centre = [
        field.origin_m[0] + 0.5 * f64::from(field.columns_x.saturating_sub(1)) * field.spacing_m,
        field.origin_m[1] + 0.5 * f64::from(field.columns_y.saturating_sub(1)) * field.spacing_m,
    ];
    config
        .masts
        .iter()
        .filter(|m| {
            let bearing = (centre[1] - m.position_m[1]).atan2(centre[0] - m.position_m[0]);
            let off = (bearing - m.yaw_deg.to_radians())
                .sin()
                .atan2((bearing - m.yaw_deg.to_radians()).cos());
            off.abs().to_degrees() <= 0.5 * m.lidar.h_fov_deg
        })
        .map(|m| m.id.clone())
        .collect()
}
pub use sitetwin_analytics::loading::config::{Pit, Trucks};

/// The pit around the mound a loading excavator digs: a square 1 m outside the mound's base, with the
/// machine's reach from its kinematics.
pub fn pit_of(config: &sitetwin_sim::site::SiteConfig) -> Option<Pit> {
    let mound = config.mound.as_ref()?;
    let machine = config
        .excavators
        .iter()
        .find(|e| matches!(e.task, sitetwin_sim::site::TaskConfig::Loading { .. }))?;
    let ([cx, cy], r) = (mound.center_m, mound.radius_m + 1.0);
    let a_m: Vec<f64> = machine.model.links.iter().map(|l| l.a_m).collect();
    Some(Pit {
        polygon_m: vec![
            [cx - r, cy - r],
            [cx + r, cy - r],
            [cx + r, cy + r],
            [cx - r, cy + r],
        ],
        machine: machine.id.clone(),
        reach_m: Some(sitetwin_core::loading::reach_from_links(&a_m)),
    })
}

/// The trucks of `sim`'s fleet with the template at `template` (relative to the site file), if it has
/// trucks.
pub fn trucks_of(sim: &SiteSim, template: &str) -> Option<Trucks> {
    let fleet = sim.world().config().trucks.as_ref()?;
    let (corners, floor_z_m) = sitetwin_sim::site::vessel_rim_in_truck(&fleet.vessel);
    Some(Trucks {
        template: template.into(),
        vessel_corners_m: corners,
        floor_z_m,
        rated_volume_m3: fleet.vessel.rated_volume_m3,
        stand_m: fleet.stand_m,
        heading_rad: fleet.heading_rad,
        // The drivers' offset, its diagonal, and a margin.
        stand_radius_m: fleet.park_offset_m * std::f64::consts::SQRT_2 + 1.0,
        ids: sim.world().trucks.iter().map(|k| k.id.clone()).collect(),
        complete_at: fleet.leave_at_completion,
    })
}

fn lidar_name(lidar: &LidarModel) -> String {
    let presets = ["horizon", "hap", "mid360", "profilometer"];
    let name = presets
        .into_iter()
        .find(|n| LidarModel::preset(n).as_ref() == Some(lidar));
    name.unwrap_or("custom").to_owned()
}

impl SiteToml {
    /// The site file of a recording of `sim` into `bag`, with the files and spheres written.
    pub fn new(sim: &SiteSim, bag: &str, files: &DesignFiles, spheres: &[SphereRow]) -> Self {
        let config = sim.world().config();
        let name_of = |mount: Mount| match mount {
            Mount::Cab { machine } | Mount::Arm { machine } => {
                let id = config.excavators.get(machine).map(|e| e.id.clone());
                (id, None)
            }
            Mount::Mast { mast } => (None, config.masts.get(mast).map(|m| m.id.clone())),
        };
        let sources = sim.sensors().iter().map(|s| {
            let (machine, mast) = name_of(s.mount);
            Source {
                source: s.source.clone(),
                topic: points_topic(&s.source),
                frame_id: s.frame_id.clone(),
                parent_frame_id: s.parent_frame_id.clone(),
                kind: mount_kind(s.mount).into(),
                machine,
                mast,
                lidar: lidar_name(&s.lidar),
                frame_hz: s.lidar.frame_hz,
                points_per_frame: s.lidar.points_per_frame() as u64,
                scan_every_s: s.scan_every_s,
            }
        });
        let machines = config.excavators.iter().map(|e| {
            let t = MachineTopics::new(&e.id);
            let links = &e.model.links;
            Machine {
                id: e.id.clone(),
                model: e.model.name.clone(),
                base_height_m: e.model.base_height_m,
                joint_names: JOINT_NAMES.iter().map(|n| (*n).to_owned()).collect(),
                dh_a_m: links.iter().map(|l| l.a_m).collect(),
                dh_alpha_rad: links.iter().map(|l| l.alpha_rad).collect(),
                dh_d_m: links.iter().map(|l| l.d_m).collect(),
                dh_theta_offset_rad: links.iter().map(|l| l.theta_offset_rad).collect(),
                link_radius_m: e.model.link_radius_m.to_vec(),
                limits_rad: e.model.limits_rad.iter().map(|(a, b)| [*a, *b]).collect(),
                joint_states_topic: t.joint_states,
                imu_topic: t.imu,
                gnss_topic: t.gnss,
                pose_topic: t.pose,
                base_frame_id: t.base_frame,
                antenna_m: Scenario::MACHINE_FROM_ANTENNA_M,
            }
        });
        let spheres = spheres.iter().map(|s| Sphere {
            id: s.id.clone(),
            x_m: s.surveyed_m[0],
            y_m: s.surveyed_m[1],
            z_m: s.surveyed_m[2],
            radius_m: s.radius_m,
        });
        let designs = sim.world().designs.iter().filter_map(|d| {
            let (_, file) = files.designs.iter().find(|(id, _)| *id == d.plane.id)?;
            Some(DesignFile {
                id: d.plane.id.clone(),
                file: file.clone(),
                cell_m: d.cell_m,
                tolerance_m: d.tolerance_m,
            })
        });
        let o = config.site_origin;
        SiteToml {
            scenario: config.name.clone(),
            seed: config.seed,
            duration_s: config.duration_s,
            seconds_per_day: config.seconds_per_day,
            bag: bag.into(),
            truth_dir: "truth".into(),
            motion_skewed: false,
            site_origin: SiteOrigin {
                lat_deg: o.lat_deg,
                lon_deg: o.lon_deg,
                height_m: o.height_m,
            },
            site_crs: None,
            site_calibration: None,
            sources: sources.collect(),
            machines: machines.collect(),
            spheres: spheres.collect(),
            designs: designs.collect(),
            columns: files.columns.as_ref().map(|(ifc, schedule)| Columns {
                ifc: ifc.into(),
                schedule: schedule.into(),
                sources: column_masts(config),
                ..Columns::default()
            }),
            trucks: files
                .truck_template
                .as_deref()
                .and_then(|t| trucks_of(sim, t)),
            pit: pit_of(config),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_loading_site_file_parses_back_to_itself() -> anyhow::Result<()> {
        let sim = SiteSim::named("loading", 7, Some(0.1))?;
        let files = DesignFiles {
            truck_template: Some("designs/truck_template.ply".into()),
            ..DesignFiles::default()
        };
        let site = SiteToml::new(&sim, "loading.mcap", &files, &[]);
        let text = toml::to_string_pretty(&site)?;
        let back: SiteToml = toml::from_str(&text)?;
        assert_eq!(back, site);
        assert_eq!(site.sources.len(), sim.sensors().len());
        let arm = site.sources.iter().find(|s| s.kind == "arm");
        assert_eq!(
            arm.map(|s| s.topic.as_str()),
            Some("/excavator1_arm/points")
        );
        assert_eq!(arm.map(|s| s.lidar.as_str()), Some("profilometer"));
        assert_eq!(site.machines[0].dh_a_m, [0.05, 5.68, 2.91, 1.3]);
        assert!(site.columns.is_none());
        let trucks = site.trucks.as_ref().expect("loading has trucks");
        // The simulator's vessel: 3.6 × 2.1 m inside, floor 1.5 m up the truck frame, rim 0.7 m above it.
        let [a, b, c, d] = trucks.vessel_corners_m;
        assert_eq!((trucks.floor_z_m, a[2], c[2]), (1.5, 2.2, 2.2));
        assert!(((b[0] - a[0]) - 3.6).abs() < 1e-9 && ((d[1] - a[1]) - 2.1).abs() < 1e-9);
        assert_eq!(trucks.ids, ["truck1", "truck2", "truck3"]);
        let pit = site.pit.as_ref().expect("loading has a pit");
        assert_eq!(
            (pit.machine.as_str(), pit.polygon_m.len()),
            ("excavator1", 4)
        );
        Ok(())
    }
}
