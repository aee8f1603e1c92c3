//! The JSON mirror's encoding: any sitetwin message as proto3's canonical JSON mapping
//! (<https://protobuf.dev/programming-guides/json/>), from the schemas compiled into this crate — for
//! consumers without protobuf (a dashboard in a browser, a shell with `z_sub`).
//!
//! Field names are the `.proto` names (`graded_area_m2`, as in the docs and the archive), 64-bit
//! integers are JSON strings (the mapping's rule: a double cannot hold every `stamp_ns`), enums are their
//! names, `bytes` base64, and fields at their default value are left out.

use crate::error::ProtoError;
use prost_reflect::{DescriptorPool, DynamicMessage, SerializeOptions};
use std::sync::OnceLock;

/// The `sitetwin.v1` schemas (written by build.rs).
const DESCRIPTORS: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/sitetwin_v1.fds"));

fn pool() -> Option<&'static DescriptorPool> {
    static POOL: OnceLock<Option<DescriptorPool>> = OnceLock::new();
    POOL.get_or_init(|| DescriptorPool::decode(DESCRIPTORS).ok())
        .as_ref()
}

/// The message `name` (as in [`crate::WireMessage::NAME`], e.g. `GradingSample`) encoded in `bytes`,
/// as canonical JSON.
pub fn to_json(name: &str, bytes: &[u8]) -> Result<Vec<u8>, ProtoError> {
    let decode = |reason: String| ProtoError::Decode {
        message: "a JSON mirror message",
        reason: format!("{name}: {reason}"),
    };
    let pool = pool().ok_or_else(|| decode("the compiled schemas do not load".into()))?;
    let descriptor = pool
        .get_message_by_name(&format!("sitetwin.v1.{name}"))
        .ok_or_else(|| decode("no such message in sitetwin.v1".into()))?;
    let message = DynamicMessage::decode(descriptor, bytes).map_err(|e| decode(e.to_string()))?;
    let mut out = serde_json::Serializer::new(Vec::new());
    message
        .serialize_with_options(
            &mut out,
            &SerializeOptions::new().use_proto_field_name(true),
        )
        .map_err(|e| decode(e.to_string()))?;
    Ok(out.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::GradingSample;
    use crate::WireMessage;

    #[test]
    fn a_message_becomes_canonical_json_with_the_proto_field_names() {
        let sample = GradingSample {
            site: "demo".into(),
            design_id: "pad1".into(),
            machine: "excavator1".into(),
            stamp_ns: 1_767_225_600_123_456_789,
            graded_area_m2: 12.5,
            design_area_m2: 40.0,
            tolerance_m: 0.03,
            productivity_m2_s: 0.1,
            interval_s: 5.0,
            area_gained_m2: 0.5,
            area_lost_m2: 0.0,
            percent_complete: 31.25,
            cut_remaining_m3: 1.5,
            fill_remaining_m3: 0.25,
        };
        let json = to_json(GradingSample::NAME, &sample.encode()).expect("a valid message");
        let json: serde_json::Value = serde_json::from_slice(&json).expect("valid JSON");
        assert_eq!(json["design_id"], "pad1");
        assert_eq!(json["graded_area_m2"], 12.5);
        // 64-bit integers as strings: exact where a JSON number (a double) is not.
        assert_eq!(json["stamp_ns"], "1767225600123456789");
        assert_eq!(json["schema_major"], 1);
        assert!(to_json("NoSuchMessage", &[]).is_err());
        assert!(to_json(GradingSample::NAME, &[0xff, 0xff]).is_err());
    }
}
