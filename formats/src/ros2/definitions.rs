//! The `ros2msg` schema texts that rosbag2 stores in MCAP, one per top-level message type.
//!
//! rosbag2 (`rosbag2_storage_mcap`'s `MessageDefinitionCache`) writes the type's own `.msg`
//! file, then depth first each dependency not yet written, in sorted order of the dependency
//! names: a newline, a line of 80 `=`, a line `MSG: pkg/Type`, and that type's `.msg` text. A
//! field type without a package (`PointField`) belongs to the package of the file naming it.
//! The texts here are the `.msg` files of ROS 2 Humble with comments dropped; constants and
//! default values are kept. The test at the bottom rebuilds every definition by that algorithm.

macro_rules! sep {
    ($name:literal) => {
        concat!(
            "\n================================================================================\nMSG: ",
            $name,
            "\n"
        )
    };
}

macro_rules! time_msg {
    () => {
        "int32 sec\nuint32 nanosec\n"
    };
}
macro_rules! header_msg {
    () => {
        "builtin_interfaces/Time stamp\nstring frame_id\n"
    };
}
macro_rules! header_deps {
    () => {
        concat!(
            sep!("std_msgs/Header"),
            header_msg!(),
            sep!("builtin_interfaces/Time"),
            time_msg!()
        )
    };
}
macro_rules! point_field_msg {
    () => {
        "uint8 INT8    = 1\nuint8 UINT8   = 2\nuint8 INT16   = 3\nuint8 UINT16  = 4\n\
         uint8 INT32   = 5\nuint8 UINT32  = 6\nuint8 FLOAT32 = 7\nuint8 FLOAT64 = 8\n\n\
         string name\nuint32 offset\nuint8  datatype\nuint32 count\n"
    };
}
macro_rules! point_cloud2_msg {
    () => {
        "std_msgs/Header header\n\nuint32 height\nuint32 width\n\nPointField[] fields\n\n\
         bool    is_bigendian\nuint32  point_step\nuint32  row_step\nuint8[] data\n\nbool is_dense\n"
    };
}
macro_rules! quaternion_msg {
    () => {
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
    };
}
macro_rules! xyz_msg {
    () => {
        "float64 x\nfloat64 y\nfloat64 z\n"
    };
}
macro_rules! imu_msg {
    () => {
        "std_msgs/Header header\n\ngeometry_msgs/Quaternion orientation\n\
         float64[9] orientation_covariance\n\ngeometry_msgs/Vector3 angular_velocity\n\
         float64[9] angular_velocity_covariance\n\ngeometry_msgs/Vector3 linear_acceleration\n\
         float64[9] linear_acceleration_covariance\n"
    };
}
macro_rules! nav_sat_status_msg {
    () => {
        "int8 STATUS_NO_FIX =  -1\nint8 STATUS_FIX =      0\nint8 STATUS_SBAS_FIX = 1\n\
         int8 STATUS_GBAS_FIX = 2\n\nint8 status\n\nuint16 SERVICE_GPS =     1\n\
         uint16 SERVICE_GLONASS = 2\nuint16 SERVICE_COMPASS = 4\nuint16 SERVICE_GALILEO = 8\n\n\
         uint16 service\n"
    };
}
macro_rules! nav_sat_fix_msg {
    () => {
        "std_msgs/Header header\n\nNavSatStatus status\n\nfloat64 latitude\nfloat64 longitude\n\
         float64 altitude\n\nfloat64[9] position_covariance\n\n\
         uint8 COVARIANCE_TYPE_UNKNOWN = 0\nuint8 COVARIANCE_TYPE_APPROXIMATED = 1\n\
         uint8 COVARIANCE_TYPE_DIAGONAL_KNOWN = 2\nuint8 COVARIANCE_TYPE_KNOWN = 3\n\n\
         uint8 position_covariance_type\n"
    };
}
macro_rules! pose_msg {
    () => {
        "Point position\nQuaternion orientation\n"
    };
}
macro_rules! pose_stamped_msg {
    () => {
        "std_msgs/Header header\nPose pose\n"
    };
}
macro_rules! joint_state_msg {
    () => {
        "std_msgs/Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\n\
         float64[] effort\n"
    };
}
macro_rules! tf_message_msg {
    () => {
        "geometry_msgs/TransformStamped[] transforms\n"
    };
}
macro_rules! transform_stamped_msg {
    () => {
        "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"
    };
}
macro_rules! transform_msg {
    () => {
        "Vector3 translation\nQuaternion rotation\n"
    };
}

macro_rules! odometry_msg {
    () => {
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n\
         geometry_msgs/TwistWithCovariance twist\n"
    };
}
macro_rules! pose_with_covariance_msg {
    () => {
        "Pose pose\nfloat64[36] covariance\n"
    };
}
macro_rules! twist_with_covariance_msg {
    () => {
        "Twist twist\nfloat64[36] covariance\n"
    };
}
macro_rules! twist_msg {
    () => {
        "Vector3  linear\nVector3  angular\n"
    };
}

/// `std_msgs/msg/Header`.
pub const HEADER: &str = concat!(header_msg!(), sep!("builtin_interfaces/Time"), time_msg!());

/// `sensor_msgs/msg/PointCloud2`.
pub const POINT_CLOUD2: &str = concat!(
    point_cloud2_msg!(),
    sep!("sensor_msgs/PointField"),
    point_field_msg!(),
    header_deps!()
);

/// `sensor_msgs/msg/Imu`.
pub const IMU: &str = concat!(
    imu_msg!(),
    sep!("geometry_msgs/Quaternion"),
    quaternion_msg!(),
    sep!("geometry_msgs/Vector3"),
    xyz_msg!(),
    header_deps!()
);

/// `sensor_msgs/msg/NavSatFix`.
pub const NAV_SAT_FIX: &str = concat!(
    nav_sat_fix_msg!(),
    sep!("sensor_msgs/NavSatStatus"),
    nav_sat_status_msg!(),
    header_deps!()
);

/// `geometry_msgs/msg/PoseStamped`.
pub const POSE_STAMPED: &str = concat!(
    pose_stamped_msg!(),
    sep!("geometry_msgs/Pose"),
    pose_msg!(),
    sep!("geometry_msgs/Point"),
    xyz_msg!(),
    sep!("geometry_msgs/Quaternion"),
    quaternion_msg!(),
    header_deps!()
);

/// `sensor_msgs/msg/JointState`.
pub const JOINT_STATE: &str = concat!(joint_state_msg!(), header_deps!());

/// `tf2_msgs/msg/TFMessage`.
pub const TF_MESSAGE: &str = concat!(
    tf_message_msg!(),
    sep!("geometry_msgs/TransformStamped"),
    transform_stamped_msg!(),
    sep!("geometry_msgs/Transform"),
    transform_msg!(),
    sep!("geometry_msgs/Quaternion"),
    quaternion_msg!(),
    sep!("geometry_msgs/Vector3"),
    xyz_msg!(),
    header_deps!()
);

/// `nav_msgs/msg/Odometry`.
pub const ODOMETRY: &str = concat!(
    odometry_msg!(),
    sep!("geometry_msgs/PoseWithCovariance"),
    pose_with_covariance_msg!(),
    sep!("geometry_msgs/Pose"),
    pose_msg!(),
    sep!("geometry_msgs/Point"),
    xyz_msg!(),
    sep!("geometry_msgs/Quaternion"),
    quaternion_msg!(),
    sep!("geometry_msgs/TwistWithCovariance"),
    twist_with_covariance_msg!(),
    sep!("geometry_msgs/Twist"),
    twist_msg!(),
    sep!("geometry_msgs/Vector3"),
    xyz_msg!(),
    header_deps!()
);

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::{BTreeSet, HashSet};

    const PRIMITIVES: [&str; 14] = [
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
        "uint32", "int64", "uint64", "string",
    ];

    fn msg_text(name: &str) -> &'static str {
        match name {
            "builtin_interfaces/Time" => time_msg!(),
            "std_msgs/Header" => header_msg!(),
            "sensor_msgs/PointField" => point_field_msg!(),
            "sensor_msgs/PointCloud2" => point_cloud2_msg!(),
            "geometry_msgs/Quaternion" => quaternion_msg!(),
            "geometry_msgs/Vector3" | "geometry_msgs/Point" => xyz_msg!(),
            "sensor_msgs/Imu" => imu_msg!(),
            "sensor_msgs/NavSatStatus" => nav_sat_status_msg!(),
            "sensor_msgs/NavSatFix" => nav_sat_fix_msg!(),
            "geometry_msgs/Pose" => pose_msg!(),
            "geometry_msgs/PoseStamped" => pose_stamped_msg!(),
            "sensor_msgs/JointState" => joint_state_msg!(),
            "tf2_msgs/TFMessage" => tf_message_msg!(),
            "geometry_msgs/TransformStamped" => transform_stamped_msg!(),
            "geometry_msgs/Transform" => transform_msg!(),
            "nav_msgs/Odometry" => odometry_msg!(),
            "geometry_msgs/PoseWithCovariance" => pose_with_covariance_msg!(),
            "geometry_msgs/TwistWithCovariance" => twist_with_covariance_msg!(),
            "geometry_msgs/Twist" => twist_msg!(),
            other => panic!("no .msg text for {other}"),
        }
    }

    /// rosbag2's `get_full_text`: own text, then unseen dependencies in sorted order, depth first.
    fn full_text(name: &str, seen: &mut HashSet<String>) -> String {
        let text = msg_text(name);
        let package = name.split('/').next().expect("package");
        let deps: BTreeSet<String> = text
            .lines()
            .filter_map(|l| l.split_whitespace().next())
            .map(|t| t.split('[').next().unwrap_or(t))
            .filter(|t| !PRIMITIVES.contains(t))
            .map(|t| match t.contains('/') {
                true => t.to_string(),
                false => format!("{package}/{t}"),
            })
            .collect();
        let mut out = text.to_string();
        for dep in deps {
            if seen.insert(dep.clone()) {
                out += &format!("\n{}\nMSG: {dep}\n", "=".repeat(80));
                out += &full_text(&dep, seen);
            }
        }
        out
    }

    #[test]
    fn definitions_match_rosbag2_concatenation() {
        for (name, definition) in [
            ("std_msgs/Header", HEADER),
            ("sensor_msgs/PointCloud2", POINT_CLOUD2),
            ("sensor_msgs/Imu", IMU),
            ("sensor_msgs/NavSatFix", NAV_SAT_FIX),
            ("geometry_msgs/PoseStamped", POSE_STAMPED),
            ("sensor_msgs/JointState", JOINT_STATE),
            ("tf2_msgs/TFMessage", TF_MESSAGE),
            ("nav_msgs/Odometry", ODOMETRY),
        ] {
            assert_eq!(definition, full_text(name, &mut HashSet::new()), "{name}");
        }
        assert!(HEADER.starts_with("builtin_interfaces/Time stamp\nstring frame_id\n\n===="));
        assert!(POINT_CLOUD2.contains("\nMSG: sensor_msgs/PointField\nuint8 INT8    = 1\n"));
    }
}
