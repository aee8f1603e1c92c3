//! The sitetwin wire contract, version 1.
//!
//! - [`keys`]: every Zenoh key expression of the system, built and parsed in one place.
//! - [`msg`]: the messages as plain Rust types, with [`WireMessage::encode`] / [`WireMessage::decode`].
//!   The prost-generated structs stay private to this crate.
//! - [`codec`]: point-cloud payload codecs behind a [`codec::CodecId`].
//!
//! ```
//! use sitetwin_proto::{keys, msg::JointState, WireMessage};
//! let joints = JointState {
//!     site: "demo".into(), source: "ex1".into(), stamp_ns: 1,
//!     names: vec!["boom".into()], positions_rad: vec![0.5], velocities_rad_s: vec![], bucket_tip_site_m: Some([1.0, 2.0, -0.5]),
//! };
//! let bytes = joints.encode();
//! assert_eq!(JointState::decode(&bytes).unwrap(), joints);
//! assert_eq!(keys::edge("demo", "ex1", keys::EdgeTopic::Joints).unwrap(), "sitetwin/v1/demo/edge/ex1/joints");
//! ```

pub mod codec;
mod convert;
mod error;
pub mod json;
pub mod keys;
pub mod msg;

pub use error::ProtoError;

/// Schema major version this build writes and reads.
pub const SCHEMA_MAJOR: u32 = 1;
/// Schema minor version this build writes (readers accept any minor of their major).
pub const SCHEMA_MINOR: u32 = 11;

#[allow(missing_docs, clippy::all)]
mod pb {
    include!(concat!(env!("OUT_DIR"), "/sitetwin.v1.rs"));
}

/// A message of the contract: encodes to and decodes from protobuf bytes.
pub trait WireMessage: Sized {
    /// Message name as in the `.proto` schema.
    const NAME: &'static str;
    /// Protobuf encoding, with the schema version set.
    fn encode(&self) -> Vec<u8>;
    /// Decodes protobuf bytes; rejects unknown major versions and missing required fields.
    fn decode(bytes: &[u8]) -> Result<Self, ProtoError>;
}
