//! ROS 2 messages in CDR and rosbag2-style MCAP bags, with no ROS installation.
//!
//! Concepts:
//! - [`cdr`] is little-endian plain CDR, the bytes a ROS 2 middleware puts on the wire and
//!   rosbag2 stores. [`CdrSerde`] is a type that writes and reads itself in it.
//! - A [`Ros2Message`] is a top-level message: its `pkg/msg/Type` name, its `ros2msg` schema text
//!   as rosbag2 writes it (see [`definitions`]) and its CDR encoding.
//! - Message structs mirror the ROS definitions field by field (ROS names, ROS units), except
//!   [`Header::stamp_ns`], which holds `builtin_interfaces/Time` as nanoseconds.
//! - [`BagWriter`] writes an MCAP file as `ros2 bag record -s mcap` does: profile `ros2`, schema
//!   encoding `ros2msg`, message encoding `cdr`, zstd chunks, `offered_qos_profiles` on each
//!   channel. [`BagReader`] reads one back.
//!
//! ```
//! use sitetwin_formats::ros2::{Header, JointState, Ros2Message};
//!
//! let joints = JointState {
//!     header: Header::new(1_700_000_000_000_000_000, ""),
//!     name: vec!["swing".into(), "boom".into()],
//!     position: vec![0.1, -0.4],
//!     ..JointState::default()
//! };
//! let bytes = joints.encode_cdr();
//! assert_eq!(bytes[..4], [0, 1, 0, 0]);
//! assert_eq!(JointState::decode_cdr(&bytes)?, joints);
//! assert!(JointState::DEFINITION.contains("\nMSG: std_msgs/Header\n"));
//! # Ok::<(), sitetwin_formats::ros2::CdrError>(())
//! ```

pub mod cdr;
pub mod definitions;
mod geometry;
mod mcap;
mod mcap_damage;
mod mcap_read;
mod mcap_scan;
mod nav;
mod point_time;
mod pointcloud;
mod sensor;

pub use self::mcap::{BagError, BagWriter, Durability, Qos, Reliability};
pub use cdr::{CdrError, CdrSerde};
pub use geometry::{
    Header, Point, Pose, PoseStamped, Quaternion, TFMessage, Transform, TransformStamped, Vector3,
};
pub use mcap_damage::{BagDamage, BagRead, DamageKind};
pub use mcap_read::{mcap_files_in, BagChannel, BagInspection, BagMessage, BagReader, TopicStats};
pub use nav::{Covariance6, Odometry, PoseWithCovariance, Twist, TwistWithCovariance};
pub use point_time::{PointOptions, TimeUnit, INTENSITY_FIELDS, TIME_FIELDS};
pub use pointcloud::{PointCloud2, PointCloudError, PointField, XyziPoints};
pub use sensor::{Imu, JointState, NavSatFix, NavSatStatus};

/// A top-level ROS 2 message type that can be stored in a bag.
pub trait Ros2Message: CdrSerde {
    /// The full type name, e.g. `"sensor_msgs/msg/PointCloud2"`.
    const TYPE_NAME: &'static str;
    /// The `ros2msg` schema text: the type's `.msg` and all its dependencies, as rosbag2
    /// writes it into MCAP.
    const DEFINITION: &'static str;

    /// The message as CDR bytes, encapsulation header first.
    fn encode_cdr(&self) -> Vec<u8> {
        let mut w = cdr::CdrWriter::new();
        self.write_cdr(&mut w);
        w.finish()
    }

    /// Decodes CDR bytes. Trailing bytes (middleware padding) are ignored.
    ///
    /// # Errors
    /// [`CdrError`] when the bytes are not CDR or end early.
    fn decode_cdr(bytes: &[u8]) -> Result<Self, CdrError> {
        Self::read_cdr(&mut cdr::CdrReader::new(bytes)?)
    }
}
