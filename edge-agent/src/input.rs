//! `[input]`: which data an edge agent reads — the simulator, a ROS 2 bag, live ROS 2 topics over
//! rmw_zenoh or point-cloud files — and, for ROS 2, which topic plays which role.

use crate::source::JointMap;
use sitetwin_bus::ZenohConfig;
use std::path::PathBuf;

/// The kinds of input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InputKind {
    /// The embedded simulator: the foundation loop, or `scenario`'s sensor named `source`.
    #[default]
    Sim,
    /// A ROS 2 bag (MCAP with CDR messages), replayed.
    Bag,
    /// LAS/LAZ, PLY or PCD files: one file, or a directory of them in name order, one frame each.
    Files,
    /// Live ROS 2 topics of a robot running `rmw_zenoh`, subscribed over Zenoh.
    Ros2,
}

/// Where an agent's frames come from. Defaults: the simulator.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InputConfig {
    /// `sim`, `bag`, `ros2` or `files`.
    pub kind: InputKind,
    /// The bag file (`bag`), or a point-cloud file or directory (`files`).
    pub path: PathBuf,
    /// `sensor_msgs/msg/PointCloud2` topic of this source's clouds (`bag`, `ros2`).
    pub points_topic: String,
    /// The machine's localisation, `geometry_msgs/msg/PoseStamped` or `nav_msgs/msg/Odometry` in
    /// the site frame; passed through when set (`bag`, `ros2`).
    pub pose_topic: String,
    /// `sensor_msgs/msg/Imu` topic (`bag`, `ros2`; empty: none).
    pub imu_topic: String,
    /// `sensor_msgs/msg/NavSatFix` topic (`bag`, `ros2`; empty: none).
    pub gnss_topic: String,
    /// `sensor_msgs/msg/JointState` topic (`bag`, `ros2`; empty: none).
    pub joints_topic: String,
    /// The `JointState` names of the swing, boom, arm and bucket joints (`bag`, `ros2`); default the
    /// names themselves. A message without one of them is an error, counted.
    pub joint_map: JointMap,
    /// The site frame's id in poses and `/tf` (`bag`, `ros2`).
    pub site_frame_id: String,
    /// The machine (or mast) body frame. The sensor mount is `/tf_static`'s base ← cloud frame;
    /// without a pose topic, the site's `/tf` or `/tf_static` chain site ← base gives the pose.
    /// Empty: the cloud's own frame is the body frame.
    pub base_frame_id: String,
    /// For a sensor on an excavator's arm: the arm's frame (`/tf_static` holds arm ← sensor) …
    pub arm_frame_id: String,
    /// … and the excavator model preset whose forward kinematics of the joint readings gives
    /// machine ← arm (`pc138us`, `zx200`) …
    pub arm_model: String,
    /// … or the machine's URDF (its movable joints the `joint_map`'s names; the arm's frame is the
    /// third movable joint's link). Takes precedence over `arm_model`.
    pub arm_urdf: std::path::PathBuf,
    /// Per-point time field name; empty looks for `t`, `time`, `timestamp`, `offset_time`,
    /// `time_offset`, `ts` in that order.
    pub time_field: String,
    /// Its unit: `auto` (integers are ns; floats are epoch seconds when large, else seconds),
    /// `s`, `ms`, `us`, `ns` or `epoch_s`.
    pub time_unit: String,
    /// Intensity field name; empty looks for `intensity`, `reflectivity`, `i`.
    pub intensity_field: String,
    /// Frame rate given to point-cloud files (`files`), Hz.
    pub files_frame_hz: f64,
    /// Capture time of the first file (`files`), ns since the Unix epoch; 0 is now. With one file (as
    /// `sitetwin import-cloud` sends) this stamps its only frame.
    pub files_start_unix_ns: i64,
    /// Where the files' coordinate frame sits on the site (`files`): every frame then carries this pose as
    /// its `site_from_machine` (a georeferenced photogrammetry export is the identity). None (default): the
    /// frames carry no pose, as a sensor's own recordings, and the hub does not fuse them.
    pub files_site_pose: Option<FilesSitePose>,
    /// The ROS domain (`ROS_DOMAIN_ID`) of the robot's topics (`ros2`). Default 0.
    pub ros_domain_id: u32,
    /// How the source joins the robot's Zenoh network (`ros2`), on its own session: by default
    /// a client of the `rmw_zenohd` router on `tcp/127.0.0.1:7447`.
    pub ros_zenoh: ZenohConfig,
    /// The longest a cloud waits for the pose stream to pass its stamp before it goes out with
    /// the track's newest pose held (`ros2`), ms. Default 200.
    pub live_latency_ms: u64,
    /// The source ends after this long without any sample (`ros2`), s; 0 waits forever.
    /// Default 0.
    pub live_idle_timeout_s: f64,
}

impl Default for InputConfig {
    fn default() -> Self {
        Self {
            kind: InputKind::Sim,
            path: PathBuf::new(),
            points_topic: String::new(),
            pose_topic: String::new(),
            imu_topic: String::new(),
            gnss_topic: String::new(),
            joints_topic: String::new(),
            joint_map: JointMap::default(),
            site_frame_id: "site".into(),
            base_frame_id: String::new(),
            arm_frame_id: String::new(),
            arm_model: String::new(),
            arm_urdf: std::path::PathBuf::new(),
            time_field: String::new(),
            time_unit: "auto".into(),
            intensity_field: String::new(),
            files_frame_hz: 10.0,
            files_start_unix_ns: 0,
            files_site_pose: None,
            ros_domain_id: 0,
            ros_zenoh: ZenohConfig::default(),
            live_latency_ms: 200,
            live_idle_timeout_s: 0.0,
        }
    }
}

/// The files' frame on the site (`[input.files_site_pose]`): a translation and a turn about site `z`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilesSitePose {
    /// Site x of the files' origin, m.
    pub x_m: f64,
    /// Site y of the files' origin, m.
    pub y_m: f64,
    /// Site z of the files' origin, m.
    pub z_m: f64,
    /// Heading of the files' x axis from site x towards site y, degrees.
    pub yaw_deg: f64,
}

impl FilesSitePose {
    /// `site_from_file`.
    pub fn site_from_file(&self) -> sitetwin_core::Iso3 {
        sitetwin_core::Iso3::new(
            nalgebra::Vector3::new(self.x_m, self.y_m, self.z_m),
            nalgebra::Vector3::z() * self.yaw_deg.to_radians(),
        )
    }

    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        [self.x_m, self.y_m, self.z_m, self.yaw_deg]
            .iter()
            .all(|v| v.is_finite())
    }
}

impl InputConfig {
    /// Checks what can be checked without opening the input.
    pub fn validate(&self) -> Result<(), String> {
        if sitetwin_formats::ros2::TimeUnit::from_name(&self.time_unit).is_none() {
            return Err(format!(
                "input.time_unit {:?} is not one of auto, s, ms, us, ns, epoch_s",
                self.time_unit
            ));
        }
        self.joint_map
            .validate()
            .map_err(|e| format!("input.{e}"))?;
        match self.kind {
            InputKind::Sim => Ok(()),
            InputKind::Bag | InputKind::Ros2 if self.points_topic.is_empty() => {
                Err("input.points_topic must name the clouds' topic for a bag or ros2".into())
            }
            InputKind::Ros2
                if !(self.live_idle_timeout_s.is_finite() && self.live_idle_timeout_s >= 0.0) =>
            {
                Err(format!(
                    "input.live_idle_timeout_s must be 0 or positive, got {}",
                    self.live_idle_timeout_s
                ))
            }
            InputKind::Bag | InputKind::Files if self.path.as_os_str().is_empty() => {
                Err("input.path must name the bag or point-cloud files".into())
            }
            InputKind::Files if self.files_site_pose.is_some_and(|p| !p.is_finite()) => {
                Err("input.files_site_pose must be finite".into())
            }
            InputKind::Files if !(self.files_frame_hz.is_finite() && self.files_frame_hz > 0.0) => {
                Err(format!(
                    "input.files_frame_hz must be positive, got {}",
                    self.files_frame_hz
                ))
            }
            _ if !self.arm_model.is_empty()
                && self.arm_urdf.as_os_str().is_empty()
                && sitetwin_core::machine::ExcavatorModel::preset(&self.arm_model).is_none() =>
            {
                Err(format!(
                    "input.arm_model {:?} is not a known excavator model",
                    self.arm_model
                ))
            }
            _ => Ok(()),
        }
    }

    /// The PointCloud2 field options this config names.
    pub fn point_options(&self) -> sitetwin_formats::ros2::PointOptions {
        let mut options = sitetwin_formats::ros2::PointOptions::default();
        if !self.time_field.is_empty() {
            options.time_fields = vec![self.time_field.clone()];
        }
        if !self.intensity_field.is_empty() {
            options.intensity_fields = vec![self.intensity_field.clone()];
        }
        options.time_unit =
            sitetwin_formats::ros2::TimeUnit::from_name(&self.time_unit).unwrap_or_default();
        options
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ros2_input_parses_with_its_own_zenoh_link_and_defaults() {
        let text = r#"
            kind = "ros2"
            points_topic = "/excavator/lidar/points"
            ros_domain_id = 3
            [ros_zenoh]
            connect = ["tcp/10.0.0.7:7447"]
        "#;
        let input: InputConfig = toml::from_str(text).expect("parses");
        assert_eq!(input.kind, InputKind::Ros2);
        assert_eq!(input.ros_domain_id, 3);
        assert_eq!(
            input.ros_zenoh.connect,
            vec!["tcp/10.0.0.7:7447".to_string()]
        );
        assert_eq!(input.live_latency_ms, 200);
        assert_eq!(input.live_idle_timeout_s, 0.0);
        assert_eq!(input.validate(), Ok(()));
        let no_topic = InputConfig {
            kind: InputKind::Ros2,
            ..InputConfig::default()
        };
        assert!(no_topic.validate().is_err());
    }

    #[test]
    fn the_example_in_docs_ros2_live_parses() {
        let doc = include_str!("../../docs/ros2-live.md");
        let example = doc
            .split("```toml\n")
            .nth(1)
            .and_then(|rest| rest.split("```").next())
            .expect("a toml block");
        let config: crate::EdgeConfig = toml::from_str(example).expect("parses");
        assert_eq!(config.input.kind, InputKind::Ros2);
        assert_eq!(config.input.live_latency_ms, 200);
        assert_eq!(config.input.validate(), Ok(()));
    }
}
