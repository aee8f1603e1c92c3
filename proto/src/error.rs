//! Errors of the wire contract.

use crate::codec::CodecError;

/// Why a message could not be decoded or built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProtoError {
    /// The bytes are not a valid protobuf message of that type.
    #[error("cannot decode {message}: {reason}")]
    Decode {
        /// Message type.
        message: &'static str,
        /// What prost reported.
        reason: String,
    },
    /// The message was written with a schema major version this build does not read.
    #[error("{message} has schema major version {found}; this build reads version {supported}")]
    UnsupportedVersion {
        /// Message type.
        message: &'static str,
        /// Major version in the message (0 when absent).
        found: u32,
        /// Major version this build reads.
        supported: u32,
    },
    /// A field the contract requires is absent.
    #[error("{message} is missing required field `{field}`")]
    MissingField {
        /// Message type.
        message: &'static str,
        /// Field name.
        field: &'static str,
    },
    /// A field is present but its value breaks the contract.
    #[error("{message}.{field} is invalid: {reason}")]
    InvalidField {
        /// Message type.
        message: &'static str,
        /// Field name.
        field: &'static str,
        /// Why.
        reason: String,
    },
    /// The point-cloud payload failed to decode.
    #[error(transparent)]
    Codec(#[from] CodecError),
}
