//! A cloud plus the machine's streams → one [`SourceFrame`], shared by the bag and live sources:
//! the pose at the cloud's stamp, the sensor mount (through the arm's kinematics when
//! configured), the joints, and the IMU samples and GNSS fixes since the previous frame.

use super::ros2::MachineStreams;
use super::{SourceError, SourceFrame};
use crate::input::InputConfig;
use sitetwin_core::machine::MachineDescription;
use sitetwin_core::{Iso3, PointCloud};
use sitetwin_formats::ros2::{PointCloud2, PointOptions};

/// How an input's frames are put together (the `[input]` frame names and the arm model).
#[derive(Debug, Clone)]
pub struct FrameAssembler {
    config: InputConfig,
    arm: Option<MachineDescription>,
    options: PointOptions,
}

impl FrameAssembler {
    /// The assembler of `config`.
    ///
    /// # Errors
    /// [`SourceError::Config`] for an unknown excavator model or a URDF that does not read.
    pub fn new(config: &InputConfig) -> Result<Self, SourceError> {
        let arm = if !config.arm_urdf.as_os_str().is_empty() {
            let names = config.joint_map.names();
            Some(
                sitetwin_formats::urdf::read_urdf(&config.arm_urdf, &names).map_err(|e| {
                    SourceError::Config(format!(
                        "input.arm_urdf {}: {e}",
                        config.arm_urdf.display()
                    ))
                })?,
            )
        } else {
            match config.arm_model.as_str() {
                "" => None,
                name => Some(
                    sitetwin_core::machine::ExcavatorModel::preset(name)
                        .ok_or_else(|| {
                            SourceError::Config(format!("unknown excavator model {name:?}"))
                        })?
                        .description(),
                ),
            }
        };
        Ok(Self {
            config: config.clone(),
            arm,
            options: config.point_options(),
        })
    }

    /// Empty streams for this input's machine (its joints read through its `joint_map`).
    pub fn streams(&self) -> MachineStreams {
        MachineStreams {
            joints: super::JointTrack::new(self.config.joint_map.clone()),
            ..MachineStreams::default()
        }
    }

    /// The machine (or mast) body frame, without a leading slash.
    pub fn base_frame(&self) -> String {
        self.config.base_frame_id.trim_start_matches('/').to_owned()
    }

    /// The mount: base ← cloud frame, through the arm's kinematics when configured.
    fn machine_from_sensor(
        &self,
        streams: &MachineStreams,
        frame_id: &str,
        joints: &[(String, f64)],
    ) -> Option<Iso3> {
        let base = self.base_frame();
        match &self.arm {
            Some(machine) => {
                let arm_from_sensor = streams.tf.lookup(&self.config.arm_frame_id, frame_id)?;
                let q: Vec<f64> = joints.iter().map(|(_, a)| *a).collect();
                // The arm's link frame: the third movable joint's (a DH chain's boom tip).
                let machine_from_arm = *machine.machine_from_links(&q).ok()?.get(2)?;
                Some(machine_from_arm * arm_from_sensor)
            }
            None if base.is_empty() || base == frame_id => Some(Iso3::identity()),
            None => streams.tf.lookup(&base, frame_id),
        }
    }

    /// True when the mount of `msg`'s frame can be computed from what has arrived.
    pub fn mount_known(&self, streams: &MachineStreams, msg: &PointCloud2) -> bool {
        let frame_id = msg.header.frame_id.trim_start_matches('/');
        let joints = streams.joints.at(msg.header.stamp_ns);
        self.machine_from_sensor(streams, frame_id, &joints)
            .is_some()
    }

    /// The newest stamp of the series the pose comes from, if any.
    pub fn pose_horizon_ns(&self, streams: &MachineStreams) -> Option<i64> {
        match self.config.pose_topic.is_empty() {
            false => streams.poses.last_stamp_ns(),
            true => streams.tf_poses.last_stamp_ns(),
        }
    }

    /// The machine's pose at `stamp_ns`: the pose topic, else the site's `/tf`, else a static
    /// site ← base chain (a mast).
    fn site_from_machine(&self, streams: &MachineStreams, stamp_ns: i64) -> Option<Iso3> {
        if !self.config.pose_topic.is_empty() {
            return streams.poses.at(stamp_ns);
        }
        if !streams.tf_poses.is_empty() {
            return streams.tf_poses.at(stamp_ns);
        }
        let base = self.base_frame();
        match base.is_empty() {
            true => None,
            false => streams.tf.lookup(&self.config.site_frame_id, &base),
        }
    }

    /// The frame of `msg`, with IMU samples and GNSS fixes stamped in `(since_ns, stamp]`.
    ///
    /// # Errors
    /// A message when the points cannot be read or the mount is unknown.
    pub fn frame(
        &self,
        streams: &MachineStreams,
        msg: &PointCloud2,
        since_ns: i64,
    ) -> Result<SourceFrame, String> {
        let points = msg.to_points(&self.options).map_err(|e| e.to_string())?;
        let stamp_ns = msg.header.stamp_ns;
        let frame_id = msg.header.frame_id.trim_start_matches('/').to_owned();
        let joints = streams.joints.at(stamp_ns);
        let machine_from_sensor = self
            .machine_from_sensor(streams, &frame_id, &joints)
            .ok_or_else(|| {
                format!(
                    "no transform from {frame_id:?} to the machine frame {:?} in /tf_static",
                    self.config.base_frame_id
                )
            })?;
        let within = |t: i64| t > since_ns && t <= stamp_ns;
        Ok(SourceFrame {
            stamp_ns,
            site_from_machine: self.site_from_machine(streams, stamp_ns),
            machine_from_sensor,
            joints,
            cloud: PointCloud {
                xyz: points.xyz,
                intensity: points.intensity,
            },
            time_offset_s: points.time_offset_s,
            imu: streams
                .imu
                .iter()
                .filter(|s| within(s.stamp_ns))
                .copied()
                .collect(),
            gnss: streams
                .gnss
                .iter()
                .filter(|s| within(s.stamp_ns))
                .copied()
                .collect(),
            frame_id,
            pose_covariance: None,
        })
    }
}
