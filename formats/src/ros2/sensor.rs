//! `sensor_msgs` types other than point clouds: IMU, GNSS fix and joint states.
//!
//! Field names follow the ROS definitions; units are those of ROS REP 103 and REP 145, stated
//! on each field.

use super::cdr::{read_seq, write_seq, CdrError, CdrReader, CdrSerde, CdrWriter};
use super::geometry::{Header, Quaternion, Vector3};
use super::{definitions, Ros2Message};

/// `sensor_msgs/msg/Imu`. Covariances are row-major 3×3; `orientation_covariance[0] == -1`
/// means "no orientation estimate" (REP 145).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Imu {
    /// Stamp and the IMU's frame.
    pub header: Header,
    /// `imu_frame`'s orientation in a fixed frame.
    pub orientation: Quaternion,
    /// Orientation covariance, rad².
    pub orientation_covariance: [f64; 9],
    /// Angular velocity, rad/s, in the IMU frame.
    pub angular_velocity: Vector3,
    /// Angular velocity covariance, (rad/s)².
    pub angular_velocity_covariance: [f64; 9],
    /// Linear acceleration including gravity, m/s², in the IMU frame.
    pub linear_acceleration: Vector3,
    /// Linear acceleration covariance, (m/s²)².
    pub linear_acceleration_covariance: [f64; 9],
}

impl CdrSerde for Imu {
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write_cdr(w);
        self.orientation.write_cdr(w);
        self.orientation_covariance.write_cdr(w);
        self.angular_velocity.write_cdr(w);
        self.angular_velocity_covariance.write_cdr(w);
        self.linear_acceleration.write_cdr(w);
        self.linear_acceleration_covariance.write_cdr(w);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Imu {
            header: Header::read_cdr(r)?,
            orientation: Quaternion::read_cdr(r)?,
            orientation_covariance: CdrSerde::read_cdr(r)?,
            angular_velocity: Vector3::read_cdr(r)?,
            angular_velocity_covariance: CdrSerde::read_cdr(r)?,
            linear_acceleration: Vector3::read_cdr(r)?,
            linear_acceleration_covariance: CdrSerde::read_cdr(r)?,
        })
    }
}

/// `sensor_msgs/msg/NavSatStatus`: fix quality and the constellations used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NavSatStatus {
    /// `STATUS_NO_FIX` (-1), `STATUS_FIX` (0), `STATUS_SBAS_FIX` (1) or `STATUS_GBAS_FIX` (2).
    pub status: i8,
    /// Bit set of `SERVICE_GPS` (1), `SERVICE_GLONASS` (2), `SERVICE_COMPASS` (4),
    /// `SERVICE_GALILEO` (8).
    pub service: u16,
}

impl NavSatStatus {
    /// No fix.
    pub const STATUS_NO_FIX: i8 = -1;
    /// Unaugmented fix.
    pub const STATUS_FIX: i8 = 0;
    /// Fix with ground-based augmentation (RTK counts here).
    pub const STATUS_GBAS_FIX: i8 = 2;
    /// GPS used.
    pub const SERVICE_GPS: u16 = 1;
    /// Galileo used.
    pub const SERVICE_GALILEO: u16 = 8;
}

/// `sensor_msgs/msg/NavSatFix`: a WGS 84 position fix.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NavSatFix {
    /// Stamp and the antenna's frame.
    pub header: Header,
    /// Fix quality.
    pub status: NavSatStatus,
    /// Latitude, degrees, positive north.
    pub latitude: f64,
    /// Longitude, degrees, positive east.
    pub longitude: f64,
    /// Altitude above the WGS 84 ellipsoid, metres.
    pub altitude: f64,
    /// Position covariance in east-north-up, m², row-major.
    pub position_covariance: [f64; 9],
    /// `COVARIANCE_TYPE_UNKNOWN` (0), `_APPROXIMATED` (1), `_DIAGONAL_KNOWN` (2), `_KNOWN` (3).
    pub position_covariance_type: u8,
}

impl NavSatFix {
    /// Only the covariance diagonal is known.
    pub const COVARIANCE_TYPE_DIAGONAL_KNOWN: u8 = 2;
}

impl CdrSerde for NavSatFix {
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write_cdr(w);
        w.i8(self.status.status);
        w.u16(self.status.service);
        w.f64(self.latitude);
        w.f64(self.longitude);
        w.f64(self.altitude);
        self.position_covariance.write_cdr(w);
        w.u8(self.position_covariance_type);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(NavSatFix {
            header: Header::read_cdr(r)?,
            status: NavSatStatus {
                status: r.i8()?,
                service: r.u16()?,
            },
            latitude: r.f64()?,
            longitude: r.f64()?,
            altitude: r.f64()?,
            position_covariance: CdrSerde::read_cdr(r)?,
            position_covariance_type: r.u8()?,
        })
    }
}

/// `sensor_msgs/msg/JointState`: per-joint arrays, matched by index with `name`.
///
/// Any of `position`, `velocity`, `effort` may be empty when not measured.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointState {
    /// Stamp (frame usually empty).
    pub header: Header,
    /// Joint names, e.g. `swing`, `boom`, `arm`, `bucket`.
    pub name: Vec<String>,
    /// Positions, rad for revolute and m for prismatic joints.
    pub position: Vec<f64>,
    /// Velocities, rad/s or m/s.
    pub velocity: Vec<f64>,
    /// Efforts, N·m or N.
    pub effort: Vec<f64>,
}

impl CdrSerde for JointState {
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write_cdr(w);
        write_seq(w, &self.name);
        write_seq(w, &self.position);
        write_seq(w, &self.velocity);
        write_seq(w, &self.effort);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(JointState {
            header: Header::read_cdr(r)?,
            name: read_seq(r, 5)?,
            position: read_seq(r, 8)?,
            velocity: read_seq(r, 8)?,
            effort: read_seq(r, 8)?,
        })
    }
}

impl Ros2Message for Imu {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/Imu";
    const DEFINITION: &'static str = definitions::IMU;
}

impl Ros2Message for NavSatFix {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/NavSatFix";
    const DEFINITION: &'static str = definitions::NAV_SAT_FIX;
}

impl Ros2Message for JointState {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/JointState";
    const DEFINITION: &'static str = definitions::JOINT_STATE;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_state_bytes_match_hand_computed_layout() {
        let js = JointState {
            header: Header::new(0, "a"),
            name: vec!["j1".into()],
            position: vec![1.0],
            velocity: vec![-2.0],
            effort: vec![],
        };
        let mut expected = vec![0x00, 0x01, 0x00, 0x00];
        expected.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0, 0]); // sec, nanosec (offsets 0..8)
        expected.extend_from_slice(&[2, 0, 0, 0, b'a', 0, 0, 0]); // frame_id "a", pad to 16
        expected.extend_from_slice(&[1, 0, 0, 0, 3, 0, 0, 0, b'j', b'1', 0, 0]); // name, pad 28
        expected.extend_from_slice(&[1, 0, 0, 0]); // position count at 28, f64 at 32
        expected.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0xf0, 0x3f]);
        expected.extend_from_slice(&[1, 0, 0, 0, 0, 0, 0, 0]); // velocity count at 40, pad 48
        expected.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0, 0xc0]);
        expected.extend_from_slice(&[0, 0, 0, 0]); // effort count at 56
        assert_eq!(js.encode_cdr(), expected);
        assert_eq!(JointState::decode_cdr(&expected), Ok(js));
    }

    #[test]
    fn imu_and_fix_round_trip() {
        let mut cov = [0.0; 9];
        cov[0] = -1.0;
        let imu = Imu {
            header: Header::new(42, "imu"),
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            },
            orientation_covariance: cov,
            angular_velocity: Vector3 {
                x: 0.01,
                y: -0.02,
                z: 0.3,
            },
            angular_velocity_covariance: [1e-6; 9],
            linear_acceleration: Vector3 {
                x: 0.1,
                y: 0.2,
                z: 9.81,
            },
            linear_acceleration_covariance: [1e-3; 9],
        };
        let bytes = imu.encode_cdr();
        // header 16 bytes, then 4 + 9 + 3 + 9 + 3 + 9 doubles from offset 16.
        assert_eq!(bytes.len(), 4 + 16 + 37 * 8);
        assert_eq!(Imu::decode_cdr(&bytes), Ok(imu));
        let fix = NavSatFix {
            header: Header::new(7, "gnss"),
            status: NavSatStatus {
                status: NavSatStatus::STATUS_GBAS_FIX,
                service: NavSatStatus::SERVICE_GPS | NavSatStatus::SERVICE_GALILEO,
            },
            latitude: 47.397_742,
            longitude: 8.545_594,
            altitude: 488.2,
            position_covariance: [0.0004, 0.0, 0.0, 0.0, 0.0004, 0.0, 0.0, 0.0, 0.0009],
            position_covariance_type: NavSatFix::COVARIANCE_TYPE_DIAGONAL_KNOWN,
        };
        let bytes = fix.encode_cdr();
        assert_eq!(NavSatFix::decode_cdr(&bytes), Ok(fix));
        assert!(matches!(
            NavSatFix::decode_cdr(&bytes[..bytes.len() - 1]),
            Err(CdrError::Truncated { .. })
        ));
    }
}
