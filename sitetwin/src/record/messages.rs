//! The ROS 2 messages a machine running ROS 2 would publish, built from simulator frames: topic and
//! frame names, and one conversion per message type. Transforms become ROS `Pose`/`Transform`
//! (translation in m, rotation as a unit quaternion), REP 103 axes as the simulator already uses.

use sitetwin_core::Iso3;
use sitetwin_formats::ros2::{
    Header, Imu, JointState, NavSatFix, NavSatStatus, Point, PointCloud2, PointCloudError, Pose,
    PoseStamped, Quaternion, TFMessage, Transform, TransformStamped, Vector3,
};
use sitetwin_sim::site::{ExcavatorConfig, JointReading, SensorFrame, SensorInfo};
use sitetwin_sim::{GnssFix, ImuModel, ImuSample, Scenario, JOINT_NAMES};

/// The site frame: ENU metres at the documented site origin.
pub const SITE_FRAME: &str = "site";

/// `name` as one ROS name token: characters other than `[A-Za-z0-9_]` become `_` (ROS 2 topic
/// names allow no `-`, so source `excavator1-arm` publishes on `/excavator1_arm/points`).
pub fn topic_token(name: &str) -> String {
    name.chars()
        .map(|c| match c.is_ascii_alphanumeric() || c == '_' {
            true => c,
            false => '_',
        })
        .collect()
}

/// The point-cloud topic of a LiDAR source.
pub fn points_topic(source: &str) -> String {
    format!("/{}/points", topic_token(source))
}

/// Topics and frames of one excavator's non-LiDAR streams.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MachineTopics {
    /// `sensor_msgs/JointState`, measured angles.
    pub joint_states: String,
    /// `sensor_msgs/Imu`.
    pub imu: String,
    /// `sensor_msgs/NavSatFix`.
    pub gnss: String,
    /// `geometry_msgs/PoseStamped` in [`SITE_FRAME`]: the machine's localisation output.
    pub pose: String,
    /// The machine body frame.
    pub base_frame: String,
    /// The IMU's frame (the body frame: identity in `/tf_static`).
    pub imu_frame: String,
    /// The GNSS antenna's frame.
    pub gnss_frame: String,
}

impl MachineTopics {
    /// The topics of excavator `id`.
    pub fn new(id: &str) -> Self {
        let ns = topic_token(id);
        MachineTopics {
            joint_states: format!("/{ns}/joint_states"),
            imu: format!("/{ns}/imu"),
            gnss: format!("/{ns}/gnss/fix"),
            pose: format!("/{ns}/pose"),
            base_frame: format!("{id}/base_link"),
            imu_frame: format!("{id}/imu"),
            gnss_frame: format!("{id}/gnss"),
        }
    }
}

/// `iso` as a ROS pose.
pub fn pose(iso: &Iso3) -> Pose {
    let t = iso.translation.vector;
    Pose {
        position: Point {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        orientation: quaternion(iso),
    }
}

/// The rotation of `iso` as a ROS quaternion.
pub fn quaternion(iso: &Iso3) -> Quaternion {
    let q = iso.rotation;
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

fn transform(parent_from_child: &Iso3) -> Transform {
    let t = parent_from_child.translation.vector;
    Transform {
        translation: Vector3 {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        rotation: quaternion(parent_from_child),
    }
}

fn stamped(stamp_ns: i64, parent: &str, child: &str, parent_from_child: &Iso3) -> TransformStamped {
    TransformStamped {
        header: Header::new(stamp_ns, parent),
        child_frame_id: child.into(),
        transform: transform(parent_from_child),
    }
}

/// What the machines' URDFs and the masts' survey state: each sensor's nominal mount, each
/// excavator's IMU (identity) and GNSS antenna, each mast's base in the site frame.
pub fn tf_static(
    stamp_ns: i64,
    sensors: &[SensorInfo],
    excavators: &[ExcavatorConfig],
    site_from_masts: &[(String, Iso3)],
) -> TFMessage {
    let mut transforms: Vec<TransformStamped> = sensors
        .iter()
        .map(|s| {
            let (parent, child) = (&s.parent_frame_id, &s.frame_id);
            stamped(stamp_ns, parent, child, &s.mount_from_sensor_nominal)
        })
        .collect();
    for e in excavators {
        let t = MachineTopics::new(&e.id);
        let [x, y, z] = Scenario::MACHINE_FROM_ANTENNA_M;
        let antenna = Iso3::translation(x, y, z);
        transforms.push(stamped(
            stamp_ns,
            &t.base_frame,
            &t.imu_frame,
            &Iso3::identity(),
        ));
        transforms.push(stamped(stamp_ns, &t.base_frame, &t.gnss_frame, &antenna));
    }
    for (mast, site_from_mast) in site_from_masts {
        let base = format!("{mast}/base_link");
        transforms.push(stamped(stamp_ns, SITE_FRAME, &base, site_from_mast));
    }
    TFMessage { transforms }
}

/// The frame's points as `x y z intensity t` float32, in the sensor's frame.
pub fn cloud(frame: &SensorFrame, frame_id: &str) -> Result<PointCloud2, PointCloudError> {
    PointCloud2::from_xyzi(
        Header::new(frame.stamp_ns, frame_id),
        &frame.cloud.xyz,
        frame.cloud.intensity.as_deref(),
        Some(&frame.time_offset_s),
    )
}

/// One joint reading: measured angles (what the machine's encoders report), names `swing boom arm
/// bucket`.
pub fn joint_state(reading: &JointReading) -> JointState {
    JointState {
        header: Header::new(reading.stamp_ns, ""),
        name: JOINT_NAMES.iter().map(|n| (*n).to_owned()).collect(),
        position: reading.measured_rad.to_vec(),
        ..JointState::default()
    }
}

fn diagonal(variance: [f64; 3]) -> [f64; 9] {
    let mut m = [0.0; 9];
    (0..3).for_each(|i| m[4 * i] = variance[i]);
    m
}

/// One IMU sample: no orientation estimate (`orientation_covariance[0] = -1`, REP 145), rates and
/// specific force with the model's white-noise variances on the diagonal.
pub fn imu(sample: &ImuSample, model: &ImuModel, frame_id: &str) -> Imu {
    let [gx, gy, gz] = sample.gyro_rad_s;
    let [ax, ay, az] = sample.accel_m_s2;
    let mut unknown = [0.0; 9];
    unknown[0] = -1.0;
    Imu {
        header: Header::new(sample.stamp_ns, frame_id),
        orientation: Quaternion::IDENTITY,
        orientation_covariance: unknown,
        angular_velocity: Vector3 {
            x: gx,
            y: gy,
            z: gz,
        },
        angular_velocity_covariance: diagonal([model.gyro_noise_rad_s.powi(2); 3]),
        linear_acceleration: Vector3 {
            x: ax,
            y: ay,
            z: az,
        },
        linear_acceleration_covariance: diagonal([model.accel_noise_m_s2.powi(2); 3]),
    }
}

/// One GNSS fix: an RTK fix (`STATUS_GBAS_FIX`, GPS) with the receiver's stated accuracy as a
/// diagonal east-north-up covariance.
pub fn nav_sat_fix(fix: &GnssFix, frame_id: &str) -> NavSatFix {
    let [h, v] = fix.sigma_m;
    NavSatFix {
        header: Header::new(fix.stamp_ns, frame_id),
        status: NavSatStatus {
            status: NavSatStatus::STATUS_GBAS_FIX,
            service: NavSatStatus::SERVICE_GPS,
        },
        latitude: fix.position.lat_deg,
        longitude: fix.position.lon_deg,
        altitude: fix.position.height_m,
        position_covariance: diagonal([h * h, h * h, v * v]),
        position_covariance_type: NavSatFix::COVARIANCE_TYPE_DIAGONAL_KNOWN,
    }
}

/// The machine's pose in the site frame at `stamp_ns`.
pub fn pose_stamped(stamp_ns: i64, site_from_machine: &Iso3) -> PoseStamped {
    PoseStamped {
        header: Header::new(stamp_ns, SITE_FRAME),
        pose: pose(site_from_machine),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_names_are_valid_ros_names() {
        assert_eq!(points_topic("excavator1-arm"), "/excavator1_arm/points");
        assert_eq!(points_topic("mast_pit1"), "/mast_pit1/points");
        let t = MachineTopics::new("excavator1");
        assert_eq!(t.gnss, "/excavator1/gnss/fix");
        assert_eq!(t.gnss_frame, "excavator1/gnss");
    }

    #[test]
    fn pose_keeps_translation_and_unit_rotation() {
        let iso = Iso3::new(
            nalgebra::Vector3::new(1.0, -2.0, 3.5),
            nalgebra::Vector3::new(0.0, 0.0, 0.7),
        );
        let p = pose(&iso);
        assert_eq!((p.position.x, p.position.y, p.position.z), (1.0, -2.0, 3.5));
        let q = p.orientation;
        assert!(((q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w) - 1.0).abs() < 1e-12);
        assert!((2.0 * q.z.atan2(q.w) - 0.7).abs() < 1e-12);
        assert_eq!(diagonal([1.0, 2.0, 3.0])[8], 3.0);
    }
}
