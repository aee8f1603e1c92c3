//! `nav_msgs/msg/Odometry`: a machine's own localisation output (pose and twist with covariance).

use super::cdr::{CdrError, CdrReader, CdrSerde, CdrWriter};
use super::geometry::{Header, Pose, Vector3};
use super::{definitions, Ros2Message};

/// A row-major 6×6 covariance over (x, y, z, rotation about x, y, z).
pub type Covariance6 = [f64; 36];

fn write_covariance(w: &mut CdrWriter, c: &Covariance6) {
    c.iter().for_each(|v| w.f64(*v));
}

fn read_covariance(r: &mut CdrReader<'_>) -> Result<Covariance6, CdrError> {
    let mut c = [0.0; 36];
    for v in &mut c {
        *v = r.f64()?;
    }
    Ok(c)
}

/// `geometry_msgs/msg/PoseWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Its covariance.
    pub covariance: Covariance6,
}

/// `geometry_msgs/msg/Twist`: linear (m/s) and angular (rad/s) velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Linear velocity, m/s.
    pub linear: Vector3,
    /// Angular velocity, rad/s.
    pub angular: Vector3,
}

/// `geometry_msgs/msg/TwistWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwistWithCovariance {
    /// The twist.
    pub twist: Twist,
    /// Its covariance.
    pub covariance: Covariance6,
}

/// `nav_msgs/msg/Odometry`: the pose of `child_frame_id` in `header.frame_id`, and its twist in
/// `child_frame_id`.
#[derive(Debug, Clone, PartialEq)]
pub struct Odometry {
    /// Stamp and the frame the pose is expressed in (e.g. `odom`, `map`, `site`).
    pub header: Header,
    /// The body frame the pose is of.
    pub child_frame_id: String,
    /// `parent_from_child` with covariance.
    pub pose: PoseWithCovariance,
    /// Velocity in the child frame.
    pub twist: TwistWithCovariance,
}

impl Default for Odometry {
    fn default() -> Self {
        Odometry {
            header: Header::default(),
            child_frame_id: String::new(),
            pose: PoseWithCovariance {
                pose: Pose::default(),
                covariance: [0.0; 36],
            },
            twist: TwistWithCovariance {
                twist: Twist::default(),
                covariance: [0.0; 36],
            },
        }
    }
}

impl CdrSerde for Odometry {
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write_cdr(w);
        w.string(&self.child_frame_id);
        self.pose.pose.write_cdr(w);
        write_covariance(w, &self.pose.covariance);
        self.twist.twist.linear.write_cdr(w);
        self.twist.twist.angular.write_cdr(w);
        write_covariance(w, &self.twist.covariance);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let header = Header::read_cdr(r)?;
        let child_frame_id = r.string()?;
        let pose = PoseWithCovariance {
            pose: Pose::read_cdr(r)?,
            covariance: read_covariance(r)?,
        };
        let twist = TwistWithCovariance {
            twist: Twist {
                linear: Vector3::read_cdr(r)?,
                angular: Vector3::read_cdr(r)?,
            },
            covariance: read_covariance(r)?,
        };
        Ok(Odometry {
            header,
            child_frame_id,
            pose,
            twist,
        })
    }
}

impl Ros2Message for Odometry {
    const TYPE_NAME: &'static str = "nav_msgs/msg/Odometry";
    const DEFINITION: &'static str = definitions::ODOMETRY;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros2::{Point, Quaternion};

    #[test]
    fn odometry_round_trips_through_cdr() {
        let mut odom = Odometry {
            header: Header::new(1_700_000_000_123_456_789, "site"),
            child_frame_id: "excavator1/base_link".into(),
            ..Odometry::default()
        };
        odom.pose.pose.position = Point {
            x: 1.5,
            y: -2.0,
            z: 0.25,
        };
        odom.pose.pose.orientation = Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.6,
            w: 0.8,
        };
        odom.pose.covariance[0] = 0.01;
        odom.twist.twist.linear.x = 0.7;
        odom.twist.covariance[35] = 0.02;
        let bytes = odom.encode_cdr();
        assert_eq!(Odometry::decode_cdr(&bytes), Ok(odom));
        assert!(Odometry::decode_cdr(&bytes[..bytes.len() - 1]).is_err());
    }
}
