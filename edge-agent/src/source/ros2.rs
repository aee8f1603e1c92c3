//! ROS 2 messages → the edge agent's plain types, shared by the bag and live sources.

use super::{JointTrack, PoseTrack, TfTree};
use nalgebra::{Quaternion, Translation3, UnitQuaternion};
use sitetwin_core::geodesy::Geodetic;
use sitetwin_core::Iso3;
use sitetwin_formats::ros2::{
    self, Imu, JointState, NavSatFix, NavSatStatus, Odometry, PoseStamped, Ros2Message, TFMessage,
};
use sitetwin_sim::{GnssFix, ImuSample};

/// A ROS pose as an isometry; `None` for a non-finite or zero quaternion.
pub fn iso(position: [f64; 3], q: &ros2::Quaternion) -> Option<Iso3> {
    let raw = Quaternion::new(q.w, q.x, q.y, q.z);
    let norm = raw.norm();
    if !(norm.is_finite() && norm > 1e-9 && position.iter().all(|v| v.is_finite())) {
        return None;
    }
    let [x, y, z] = position;
    Some(Iso3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_quaternion(raw),
    ))
}

/// What one non-cloud message contributes to a machine's state.
#[derive(Debug, Default)]
pub struct MachineStreams {
    /// Localisation poses (site ← base), from a pose or odometry topic or `/tf`.
    pub poses: PoseTrack,
    /// Joint readings.
    pub joints: JointTrack,
    /// IMU samples, in time order.
    pub imu: Vec<ImuSample>,
    /// GNSS fixes, in time order.
    pub gnss: Vec<GnssFix>,
    /// Static mounts (and the latest dynamic transforms).
    pub tf: TfTree,
    /// Dynamic `/tf` transforms site ← base, as a track.
    pub tf_poses: PoseTrack,
}

/// Why a message was not used.
#[derive(Debug, thiserror::Error)]
pub enum MessageError {
    /// CDR decoding failed.
    #[error("{type_name}: {source}")]
    Cdr {
        /// The message type.
        type_name: String,
        /// The decoder's error.
        source: ros2::CdrError,
    },
    /// The message decoded but holds unusable values.
    #[error("{0}")]
    Invalid(String),
}

fn decode<M: Ros2Message>(bytes: &[u8]) -> Result<M, MessageError> {
    M::decode_cdr(bytes).map_err(|source| MessageError::Cdr {
        type_name: M::TYPE_NAME.into(),
        source,
    })
}

impl MachineStreams {
    /// Adds a pose (`PoseStamped` or `Odometry`, told apart by `type_name`).
    pub fn add_pose(&mut self, type_name: &str, bytes: &[u8]) -> Result<(), MessageError> {
        let (stamp_ns, pose) = match type_name {
            Odometry::TYPE_NAME => {
                let m: Odometry = decode(bytes)?;
                (m.header.stamp_ns, m.pose.pose)
            }
            _ => {
                let m: PoseStamped = decode(bytes)?;
                (m.header.stamp_ns, m.pose)
            }
        };
        let p = pose.position;
        let pose = iso([p.x, p.y, p.z], &pose.orientation)
            .ok_or_else(|| MessageError::Invalid("pose with a non-finite value".into()))?;
        self.poses.push(stamp_ns, pose);
        Ok(())
    }

    /// Adds a `JointState`.
    pub fn add_joints(&mut self, bytes: &[u8]) -> Result<(), MessageError> {
        let m: JointState = decode(bytes)?;
        self.joints
            .push(m.header.stamp_ns, &m.name, &m.position)
            .map_err(|e| MessageError::Invalid(e.to_string()))
    }

    /// Adds an `Imu` sample.
    pub fn add_imu(&mut self, bytes: &[u8]) -> Result<(), MessageError> {
        let m: Imu = decode(bytes)?;
        let (w, a) = (m.angular_velocity, m.linear_acceleration);
        let sample = ImuSample {
            stamp_ns: m.header.stamp_ns,
            gyro_rad_s: [w.x, w.y, w.z],
            accel_m_s2: [a.x, a.y, a.z],
        };
        if !sample
            .gyro_rad_s
            .iter()
            .chain(&sample.accel_m_s2)
            .all(|v| v.is_finite())
        {
            return Err(MessageError::Invalid("Imu with a non-finite value".into()));
        }
        self.imu.push(sample);
        Ok(())
    }

    /// Adds a `NavSatFix`; fixes without a position (`STATUS_NO_FIX`) are refused.
    pub fn add_gnss(&mut self, bytes: &[u8]) -> Result<(), MessageError> {
        let m: NavSatFix = decode(bytes)?;
        if m.status.status == NavSatStatus::STATUS_NO_FIX {
            return Err(MessageError::Invalid("NavSatFix without a fix".into()));
        }
        let c = m.position_covariance;
        let sigma = |v: f64| match v.is_finite() && v > 0.0 {
            true => v.sqrt(),
            false => 0.0,
        };
        let fix = GnssFix {
            stamp_ns: m.header.stamp_ns,
            position: Geodetic {
                lat_deg: m.latitude,
                lon_deg: m.longitude,
                height_m: m.altitude,
            },
            sigma_m: [sigma(c[0].max(c[4])), sigma(c[8])],
            is_outlier: false,
            heading_rad: None,
            heading_sigma_rad: 0.0,
        };
        if ![m.latitude, m.longitude, m.altitude]
            .iter()
            .all(|v| v.is_finite())
        {
            return Err(MessageError::Invalid(
                "NavSatFix with a non-finite position".into(),
            ));
        }
        self.gnss.push(fix);
        Ok(())
    }

    /// Adds a `TFMessage`: every transform into the tree; on `/tf` (`dynamic`), those site ←
    /// `base_frame` also into [`MachineStreams::tf_poses`].
    pub fn add_tf(
        &mut self,
        bytes: &[u8],
        dynamic: bool,
        site_frame: &str,
        base_frame: &str,
    ) -> Result<(), MessageError> {
        let m: TFMessage = decode(bytes)?;
        for t in m.transforms {
            let tr = t.transform.translation;
            let Some(parent_from_child) = iso([tr.x, tr.y, tr.z], &t.transform.rotation) else {
                continue;
            };
            let (parent, child) = (
                t.header.frame_id.trim_start_matches('/'),
                t.child_frame_id.trim_start_matches('/'),
            );
            if dynamic && parent == site_frame && child == base_frame {
                self.tf_poses.push(t.header.stamp_ns, parent_from_child);
            }
            self.tf.insert(parent, child, parent_from_child);
        }
        Ok(())
    }

    /// Sorts every series (call once after the last message).
    pub fn finish(&mut self) {
        self.poses.finish();
        self.tf_poses.finish();
        self.joints.finish();
        self.imu.sort_by_key(|s| s.stamp_ns);
        self.gnss.sort_by_key(|s| s.stamp_ns);
    }
}
