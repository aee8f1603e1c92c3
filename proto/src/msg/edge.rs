//! Messages published by edge agents.

use crate::codec::{self, CodecError, CodecId, CodecSpec};
use crate::convert::{
    covariance, pose_from_pb, pose_to_pb, vec3_from_pb, vec3_to_pb, wire_enum, wire_message,
};
use crate::{pb, ProtoError, SCHEMA_MAJOR, SCHEMA_MINOR};
use sitetwin_core::{Iso3, PointCloud};

/// One LiDAR frame in its sensor frame, with a compressed payload.
#[derive(Debug, Clone, PartialEq)]
pub struct CloudFrame {
    /// Site name.
    pub site: String,
    /// Source (edge) name.
    pub source: String,
    /// Sensor frame the points are in.
    pub frame_id: String,
    /// Per-source sequence number.
    pub seq: u64,
    /// Capture time, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Payload codec.
    pub codec: CodecSpec,
    /// Points in the payload.
    pub point_count: u32,
    /// Whether the payload carries intensity.
    pub has_intensity: bool,
    /// Encoded points.
    pub payload: Vec<u8>,
    /// The edge's estimate of site_from_sensor at `stamp_ns`.
    pub site_from_sensor: Option<Iso3>,
    /// Wall clock at publish, ns since the Unix epoch.
    pub sent_unix_ns: i64,
    /// Lowest seq the edge still holds for (re)sending: a receiver missing a lower seq will never get it.
    /// 0 from edges without store-and-forward (schema 1.0).
    pub oldest_queued_seq: u64,
    /// Stamp of the [`SensorCalibration`] the edge applied to `site_from_sensor`, 0 for none (schema 1.4).
    pub calibration_stamp_ns: i64,
    /// The edge queue's stream: seqs are unique within one. A new one when an in-memory queue starts
    /// again at seq 0; 0 from edges before schema 1.4.
    pub stream_id: u64,
}

impl CloudFrame {
    /// Encodes `cloud` into a frame; the remaining fields are set by the caller.
    #[allow(clippy::too_many_arguments)]
    pub fn with_cloud(
        site: &str,
        source: &str,
        frame_id: &str,
        seq: u64,
        stamp_ns: i64,
        cloud: &PointCloud,
        codec: CodecSpec,
        site_from_sensor: Option<Iso3>,
    ) -> Result<Self, CodecError> {
        let payload = codec::encode(cloud, &codec)?;
        Ok(Self {
            site: site.to_string(),
            source: source.to_string(),
            frame_id: frame_id.to_string(),
            seq,
            stamp_ns,
            codec,
            point_count: u32::try_from(cloud.len())
                .map_err(|_| CodecError::TooManyPoints(cloud.len()))?,
            has_intensity: cloud.intensity.is_some() && codec.intensity_bits > 0,
            payload,
            site_from_sensor,
            sent_unix_ns: 0,
            oldest_queued_seq: 0,
            calibration_stamp_ns: 0,
            stream_id: 0,
        })
    }

    /// Decodes the payload into points in the sensor frame.
    pub fn points(&self) -> Result<PointCloud, CodecError> {
        codec::decode(&self.payload, &self.codec, self.point_count as usize)
    }
}

impl From<&CloudFrame> for pb::CloudFrame {
    fn from(f: &CloudFrame) -> Self {
        let mut fields = vec![pb::PointField::Xyz as i32];
        if f.has_intensity {
            fields.push(pb::PointField::Intensity as i32);
        }
        pb::CloudFrame {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: f.site.clone(),
            source: f.source.clone(),
            frame_id: f.frame_id.clone(),
            seq: f.seq,
            stamp_ns: f.stamp_ns,
            codec: match f.codec.id {
                CodecId::QuantDeltaZstd => pb::CodecId::QuantDeltaZstd as i32,
                CodecId::QuantPredictHuffman => pb::CodecId::QuantPredictHuffman as i32,
            },
            codec_params: Some(pb::CodecParams {
                resolution_m: f.codec.resolution_m,
                intensity_bits: u32::from(f.codec.intensity_bits),
            }),
            point_count: f.point_count,
            fields,
            payload: f.payload.clone(),
            site_from_sensor: f.site_from_sensor.as_ref().map(pose_to_pb),
            sent_unix_ns: f.sent_unix_ns,
            oldest_queued_seq: f.oldest_queued_seq,
            calibration_stamp_ns: f.calibration_stamp_ns,
            stream_id: f.stream_id,
        }
    }
}

impl TryFrom<pb::CloudFrame> for CloudFrame {
    type Error = ProtoError;

    fn try_from(m: pb::CloudFrame) -> Result<Self, ProtoError> {
        const NAME: &str = "CloudFrame";
        let id = match wire_enum!(pb::CodecId, m.codec, "CloudFrame", "codec")? {
            pb::CodecId::QuantDeltaZstd => CodecId::QuantDeltaZstd,
            pb::CodecId::QuantPredictHuffman => CodecId::QuantPredictHuffman,
            pb::CodecId::Unspecified => {
                return Err(ProtoError::MissingField {
                    message: NAME,
                    field: "codec",
                })
            }
        };
        let params = m.codec_params.ok_or(ProtoError::MissingField {
            message: NAME,
            field: "codec_params",
        })?;
        let intensity_bits = u8::try_from(params.intensity_bits)
            .map_err(|_| CodecError::BadIntensityBits(params.intensity_bits))?;
        let site_from_sensor = match m.site_from_sensor {
            Some(p) => Some(pose_from_pb(NAME, "site_from_sensor", Some(p))?),
            None => None,
        };
        Ok(Self {
            has_intensity: m.fields.contains(&(pb::PointField::Intensity as i32)),
            site: m.site,
            source: m.source,
            frame_id: m.frame_id,
            seq: m.seq,
            stamp_ns: m.stamp_ns,
            codec: CodecSpec {
                id,
                resolution_m: params.resolution_m,
                intensity_bits,
            },
            point_count: m.point_count,
            payload: m.payload,
            site_from_sensor,
            sent_unix_ns: m.sent_unix_ns,
            oldest_queued_seq: m.oldest_queued_seq,
            calibration_stamp_ns: m.calibration_stamp_ns,
            stream_id: m.stream_id,
        })
    }
}
wire_message!(CloudFrame, pb::CloudFrame, "CloudFrame");

/// Where a machine is at `stamp_ns`.
#[derive(Debug, Clone, PartialEq)]
pub struct MachinePose {
    /// Site name.
    pub site: String,
    /// Source (machine) name.
    pub source: String,
    /// Time of the estimate, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// The machine's pose in the site frame.
    pub site_from_machine: Iso3,
    /// 6×6 row-major covariance over (x, y, z, roll, pitch, yaw), if known.
    pub covariance: Option<[f64; 36]>,
}

impl From<&MachinePose> for pb::MachinePose {
    fn from(p: &MachinePose) -> Self {
        pb::MachinePose {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: p.site.clone(),
            source: p.source.clone(),
            stamp_ns: p.stamp_ns,
            site_from_machine: Some(pose_to_pb(&p.site_from_machine)),
            covariance: p.covariance.map(|c| c.to_vec()).unwrap_or_default(),
        }
    }
}

impl TryFrom<pb::MachinePose> for MachinePose {
    type Error = ProtoError;

    fn try_from(m: pb::MachinePose) -> Result<Self, ProtoError> {
        Ok(Self {
            site_from_machine: pose_from_pb(
                "MachinePose",
                "site_from_machine",
                m.site_from_machine,
            )?,
            covariance: covariance("MachinePose", m.covariance)?,
            site: m.site,
            source: m.source,
            stamp_ns: m.stamp_ns,
        })
    }
}
wire_message!(MachinePose, pb::MachinePose, "MachinePose");

/// Joint angles of a machine.
#[derive(Debug, Clone, PartialEq)]
pub struct JointState {
    /// Site name.
    pub site: String,
    /// Source (machine) name.
    pub source: String,
    /// Time of the reading, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Joint names.
    pub names: Vec<String>,
    /// Joint angles, rad, one per name.
    pub positions_rad: Vec<f64>,
    /// Joint velocities, rad/s: empty or one per name.
    pub velocities_rad_s: Vec<f64>,
    /// The bucket's cutting edge, site frame, m (schema 1.5; `None` when the edge knows no model).
    pub bucket_tip_site_m: Option<[f64; 3]>,
}

impl From<&JointState> for pb::JointState {
    fn from(j: &JointState) -> Self {
        pb::JointState {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: j.site.clone(),
            source: j.source.clone(),
            stamp_ns: j.stamp_ns,
            names: j.names.clone(),
            positions_rad: j.positions_rad.clone(),
            velocities_rad_s: j.velocities_rad_s.clone(),
            bucket_tip_site_m: j.bucket_tip_site_m.map(vec3_to_pb),
        }
    }
}

impl TryFrom<pb::JointState> for JointState {
    type Error = ProtoError;

    fn try_from(m: pb::JointState) -> Result<Self, ProtoError> {
        let invalid = |field, reason: String| ProtoError::InvalidField {
            message: "JointState",
            field,
            reason,
        };
        if m.positions_rad.len() != m.names.len() {
            return Err(invalid(
                "positions_rad",
                format!(
                    "{} values for {} names",
                    m.positions_rad.len(),
                    m.names.len()
                ),
            ));
        }
        if !m.velocities_rad_s.is_empty() && m.velocities_rad_s.len() != m.names.len() {
            return Err(invalid(
                "velocities_rad_s",
                format!(
                    "{} values for {} names",
                    m.velocities_rad_s.len(),
                    m.names.len()
                ),
            ));
        }
        Ok(Self {
            site: m.site,
            source: m.source,
            stamp_ns: m.stamp_ns,
            names: m.names,
            positions_rad: m.positions_rad,
            velocities_rad_s: m.velocities_rad_s,
            bucket_tip_site_m: vec3_from_pb(m.bucket_tip_site_m),
        })
    }
}
wire_message!(JointState, pb::JointState, "JointState");

/// The frame a calibration is relative to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibrationParent {
    /// `parent_from_sensor` is `machine_from_sensor`.
    Machine,
    /// `parent_from_sensor` is `site_from_sensor`.
    Site,
    /// `parent_from_sensor` is `corrected_site_from_reported_site`, a site-frame correction to
    /// left-multiply onto the frame's `site_from_sensor` (a moving machine's slow pose drift; schema 1.4).
    SiteCorrection,
}

/// A sensor's extrinsic calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorCalibration {
    /// Site name.
    pub site: String,
    /// Source the sensor belongs to.
    pub source: String,
    /// Sensor frame id.
    pub sensor_frame_id: String,
    /// Time of the estimate, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// What `parent_from_sensor` is relative to.
    pub parent: CalibrationParent,
    /// The extrinsic.
    pub parent_from_sensor: Iso3,
    /// 6×6 covariance, if known.
    pub covariance: Option<[f64; 36]>,
    /// How it was obtained ("config", "spheres", "icp", "gicp").
    pub method: String,
    /// RMS residual of the estimate, metres.
    pub residual_m: f64,
}

impl From<&SensorCalibration> for pb::SensorCalibration {
    fn from(c: &SensorCalibration) -> Self {
        pb::SensorCalibration {
            schema_major: SCHEMA_MAJOR,
            schema_minor: SCHEMA_MINOR,
            site: c.site.clone(),
            source: c.source.clone(),
            sensor_frame_id: c.sensor_frame_id.clone(),
            stamp_ns: c.stamp_ns,
            parent: match c.parent {
                CalibrationParent::Machine => pb::CalibrationParent::Machine as i32,
                CalibrationParent::Site => pb::CalibrationParent::Site as i32,
                CalibrationParent::SiteCorrection => pb::CalibrationParent::SiteCorrection as i32,
            },
            parent_from_sensor: Some(pose_to_pb(&c.parent_from_sensor)),
            covariance: c.covariance.map(|v| v.to_vec()).unwrap_or_default(),
            method: c.method.clone(),
            residual_m: c.residual_m,
        }
    }
}

impl TryFrom<pb::SensorCalibration> for SensorCalibration {
    type Error = ProtoError;

    fn try_from(m: pb::SensorCalibration) -> Result<Self, ProtoError> {
        const NAME: &str = "SensorCalibration";
        let parent = match wire_enum!(
            pb::CalibrationParent,
            m.parent,
            "SensorCalibration",
            "parent"
        )? {
            pb::CalibrationParent::Machine => CalibrationParent::Machine,
            pb::CalibrationParent::Site => CalibrationParent::Site,
            pb::CalibrationParent::SiteCorrection => CalibrationParent::SiteCorrection,
            pb::CalibrationParent::Unspecified => {
                return Err(ProtoError::MissingField {
                    message: NAME,
                    field: "parent",
                })
            }
        };
        Ok(Self {
            parent,
            parent_from_sensor: pose_from_pb(NAME, "parent_from_sensor", m.parent_from_sensor)?,
            covariance: covariance(NAME, m.covariance)?,
            site: m.site,
            source: m.source,
            sensor_frame_id: m.sensor_frame_id,
            stamp_ns: m.stamp_ns,
            method: m.method,
            residual_m: m.residual_m,
        })
    }
}
wire_message!(
    SensorCalibration,
    pb::SensorCalibration,
    "SensorCalibration"
);
