//! `std_msgs/Header` and the `geometry_msgs`/`tf2_msgs` types: poses and transforms.
//!
//! Field names follow the ROS definitions; lengths are metres and angles quaternions, as ROS
//! REP 103 states.

use super::cdr::{read_seq, write_seq, CdrError, CdrReader, CdrSerde, CdrWriter};
use super::{definitions, Ros2Message};

const NS_PER_S: i64 = 1_000_000_000;

/// `std_msgs/msg/Header`: a stamp and the frame the data is expressed in.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Header {
    /// Nanoseconds since the Unix epoch. On the wire it is `builtin_interfaces/Time`
    /// (`int32 sec`, `uint32 nanosec`); stamps outside its range (before 1901, after 2038)
    /// are clamped to it.
    pub stamp_ns: i64,
    /// The coordinate frame, e.g. `"lidar_front"`.
    pub frame_id: String,
}

impl Header {
    /// A header at `stamp_ns` in `frame_id`.
    pub fn new(stamp_ns: i64, frame_id: &str) -> Self {
        Header {
            stamp_ns,
            frame_id: frame_id.to_owned(),
        }
    }
}

impl CdrSerde for Header {
    fn write_cdr(&self, w: &mut CdrWriter) {
        let lo = i64::from(i32::MIN) * NS_PER_S;
        let hi = i64::from(i32::MAX) * NS_PER_S + (NS_PER_S - 1);
        let ns = self.stamp_ns.clamp(lo, hi);
        // In range after the clamp: |sec| <= 2^31 and 0 <= nanosec < 1e9.
        w.i32(ns.div_euclid(NS_PER_S) as i32);
        w.u32(ns.rem_euclid(NS_PER_S) as u32);
        w.string(&self.frame_id);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let sec = r.i32()?;
        let nanosec = r.u32()?;
        Ok(Header {
            stamp_ns: i64::from(sec) * NS_PER_S + i64::from(nanosec),
            frame_id: r.string()?,
        })
    }
}

macro_rules! float_struct {
    ($(#[$doc:meta] $name:ident { $($field:ident),* })*) => {$(
        #[$doc]
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct $name {
            $(#[doc = concat!("The `", stringify!($field), "` component.")] pub $field: f64,)*
        }
        impl CdrSerde for $name {
            fn write_cdr(&self, w: &mut CdrWriter) {
                $(w.f64(self.$field);)*
            }
            fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
                Ok($name { $($field: r.f64()?,)* })
            }
        }
    )*};
}

float_struct! {
    /// `geometry_msgs/msg/Vector3`: a free vector (translation in m, rates in rad/s or m/s²).
    Vector3 { x, y, z }
    /// `geometry_msgs/msg/Point`: a position in metres.
    Point { x, y, z }
    /// `geometry_msgs/msg/Quaternion`: a rotation, `w` the scalar part.
    Quaternion { x, y, z, w }
}

impl Quaternion {
    /// The identity rotation.
    pub const IDENTITY: Quaternion = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };
}

/// `geometry_msgs/msg/Pose`: position and orientation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Position in metres.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

impl CdrSerde for Pose {
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.position.write_cdr(w);
        self.orientation.write_cdr(w);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Pose {
            position: Point::read_cdr(r)?,
            orientation: Quaternion::read_cdr(r)?,
        })
    }
}

/// `geometry_msgs/msg/PoseStamped`: a pose of something in `header.frame_id`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseStamped {
    /// Stamp and the frame the pose is expressed in.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}

impl CdrSerde for PoseStamped {
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write_cdr(w);
        self.pose.write_cdr(w);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(PoseStamped {
            header: Header::read_cdr(r)?,
            pose: Pose::read_cdr(r)?,
        })
    }
}

/// `geometry_msgs/msg/Transform`: `parent_from_child` as translation then rotation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Transform {
    /// The child frame's origin in the parent frame, metres.
    pub translation: Vector3,
    /// The child frame's orientation in the parent frame.
    pub rotation: Quaternion,
}

impl CdrSerde for Transform {
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.translation.write_cdr(w);
        self.rotation.write_cdr(w);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Transform {
            translation: Vector3::read_cdr(r)?,
            rotation: Quaternion::read_cdr(r)?,
        })
    }
}

/// `geometry_msgs/msg/TransformStamped`: `header.frame_id` (parent) from `child_frame_id`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TransformStamped {
    /// Stamp and the parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// `parent_from_child`.
    pub transform: Transform,
}

impl CdrSerde for TransformStamped {
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write_cdr(w);
        w.string(&self.child_frame_id);
        self.transform.write_cdr(w);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(TransformStamped {
            header: Header::read_cdr(r)?,
            child_frame_id: r.string()?,
            transform: Transform::read_cdr(r)?,
        })
    }
}

/// `tf2_msgs/msg/TFMessage`: the payload of `/tf` and `/tf_static`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TFMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

impl CdrSerde for TFMessage {
    fn write_cdr(&self, w: &mut CdrWriter) {
        write_seq(w, &self.transforms);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        // Smallest element: stamp 8, two empty strings 5 each (+ padding), 7 doubles.
        let transforms = read_seq(r, 8 + 5 + 5 + 56)?;
        Ok(TFMessage { transforms })
    }
}

impl Ros2Message for Header {
    const TYPE_NAME: &'static str = "std_msgs/msg/Header";
    const DEFINITION: &'static str = definitions::HEADER;
}

impl Ros2Message for PoseStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/PoseStamped";
    const DEFINITION: &'static str = definitions::POSE_STAMPED;
}

impl Ros2Message for TFMessage {
    const TYPE_NAME: &'static str = "tf2_msgs/msg/TFMessage";
    const DEFINITION: &'static str = definitions::TF_MESSAGE;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_bytes_match_hand_computed_layout() {
        let header = Header::new(1_500_000_000, "map");
        // 00 01 00 00 | sec 1 | nanosec 500_000_000 = 0x1dcd6500 | len 4 | "map\0"
        let expected = [
            0x00, 0x01, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x65, 0xcd, 0x1d, 0x04, 0x00,
            0x00, 0x00, b'm', b'a', b'p', 0x00,
        ];
        assert_eq!(header.encode_cdr(), expected);
        assert_eq!(Header::decode_cdr(&expected), Ok(header));
    }

    #[test]
    fn negative_stamps_split_with_positive_nanoseconds_and_far_stamps_clamp() {
        let before_epoch = Header::new(-1, "");
        let bytes = before_epoch.encode_cdr();
        assert_eq!(
            &bytes[4..12],
            &[0xff, 0xff, 0xff, 0xff, 0xff, 0xc9, 0x9a, 0x3b]
        );
        assert_eq!(Header::decode_cdr(&bytes), Ok(before_epoch));
        let far = Header::decode_cdr(&Header::new(i64::MAX, "").encode_cdr()).expect("decodes");
        assert_eq!(far.stamp_ns, i64::from(i32::MAX) * NS_PER_S + NS_PER_S - 1);
    }

    #[test]
    fn pose_and_tf_round_trip() {
        let pose = PoseStamped {
            header: Header::new(1_700_000_000_123_456_789, "site"),
            pose: Pose {
                position: Point {
                    x: 1.5,
                    y: -2.25,
                    z: 3.0,
                },
                orientation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.6,
                    w: 0.8,
                },
            },
        };
        assert_eq!(PoseStamped::decode_cdr(&pose.encode_cdr()), Ok(pose));
        let tf = TFMessage {
            transforms: vec![
                TransformStamped {
                    header: Header::new(5, "base_link"),
                    child_frame_id: "lidar_front".into(),
                    transform: Transform {
                        translation: Vector3 {
                            x: 0.1,
                            y: 0.0,
                            z: 2.1,
                        },
                        rotation: Quaternion::IDENTITY,
                    },
                },
                TransformStamped::default(),
            ],
        };
        let bytes = tf.encode_cdr();
        assert_eq!(TFMessage::decode_cdr(&bytes), Ok(tf));
        assert!(TFMessage::decode_cdr(&bytes[..bytes.len() - 1]).is_err());
    }
}
