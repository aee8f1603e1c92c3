//! Shared pieces of the prost ⇄ domain conversions.

use crate::pb;
use crate::{ProtoError, SCHEMA_MAJOR};
use nalgebra::{Quaternion, Translation3, UnitQuaternion};
use sitetwin_core::Iso3;

/// Rejects a message whose major version this build does not read (0 means the field is absent).
pub(crate) fn check_version(message: &'static str, found: u32) -> Result<(), ProtoError> {
    if found == SCHEMA_MAJOR {
        Ok(())
    } else {
        Err(ProtoError::UnsupportedVersion {
            message,
            found,
            supported: SCHEMA_MAJOR,
        })
    }
}

pub(crate) fn pose_to_pb(iso: &Iso3) -> pb::Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.into_inner();
    pb::Pose {
        translation_m: Some(pb::Vec3 {
            x: t.x,
            y: t.y,
            z: t.z,
        }),
        rotation: Some(pb::Quaternion {
            w: q.w,
            x: q.i,
            y: q.j,
            z: q.k,
        }),
    }
}

/// Converts a wire pose; the quaternion must be finite and near unit norm (it is renormalised).
pub(crate) fn pose_from_pb(
    message: &'static str,
    field: &'static str,
    pose: Option<pb::Pose>,
) -> Result<Iso3, ProtoError> {
    let pose = pose.ok_or(ProtoError::MissingField { message, field })?;
    let t = pose
        .translation_m
        .ok_or(ProtoError::MissingField { message, field })?;
    let r = pose
        .rotation
        .ok_or(ProtoError::MissingField { message, field })?;
    let invalid = |reason: String| ProtoError::InvalidField {
        message,
        field,
        reason,
    };
    let values = [t.x, t.y, t.z, r.w, r.x, r.y, r.z];
    if values.iter().any(|v| !v.is_finite()) {
        return Err(invalid("non-finite value".into()));
    }
    let q = Quaternion::new(r.w, r.x, r.y, r.z);
    let norm = q.norm();
    if (norm - 1.0).abs() > 1e-3 {
        return Err(invalid(format!(
            "rotation quaternion has norm {norm}, expected 1"
        )));
    }
    // Keep an already-unit quaternion bit for bit, so a pose survives a round trip unchanged.
    let rotation = if (norm - 1.0).abs() < 1e-12 {
        UnitQuaternion::new_unchecked(q)
    } else {
        UnitQuaternion::from_quaternion(q)
    };
    Ok(Iso3::from_parts(Translation3::new(t.x, t.y, t.z), rotation))
}

pub(crate) fn vec3_to_pb(v: [f64; 3]) -> pb::Vec3 {
    pb::Vec3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

pub(crate) fn vec3_from_pb(v: Option<pb::Vec3>) -> Option<[f64; 3]> {
    v.map(|v| [v.x, v.y, v.z])
}

/// Checks an optional 6×6 covariance: empty or exactly 36 values.
pub(crate) fn covariance(
    message: &'static str,
    values: Vec<f64>,
) -> Result<Option<[f64; 36]>, ProtoError> {
    if values.is_empty() {
        return Ok(None);
    }
    <[f64; 36]>::try_from(values.as_slice())
        .map(Some)
        .map_err(|_| ProtoError::InvalidField {
            message,
            field: "covariance",
            reason: format!("{} values, expected 0 or 36", values.len()),
        })
}

/// Implements [`crate::WireMessage`] for a domain type with `From<&Domain> for Pb` and
/// `TryFrom<Pb> for Domain`.
macro_rules! wire_message {
    ($domain:ty, $pb:ty, $name:literal) => {
        impl $crate::WireMessage for $domain {
            const NAME: &'static str = $name;

            fn encode(&self) -> Vec<u8> {
                prost::Message::encode_to_vec(&<$pb>::from(self))
            }

            fn decode(bytes: &[u8]) -> Result<Self, $crate::ProtoError> {
                let m = <$pb as prost::Message>::decode(bytes).map_err(|e| {
                    $crate::ProtoError::Decode {
                        message: $name,
                        reason: e.to_string(),
                    }
                })?;
                $crate::convert::check_version($name, m.schema_major)?;
                Self::try_from(m)
            }
        }
    };
}
pub(crate) use wire_message;

/// Decodes a prost enum field strictly.
macro_rules! wire_enum {
    ($pb:ty, $value:expr, $message:literal, $field:literal) => {
        <$pb>::try_from($value).map_err(|_| $crate::ProtoError::InvalidField {
            message: $message,
            field: $field,
            reason: format!("unknown enum value {}", $value),
        })
    };
}
pub(crate) use wire_enum;
