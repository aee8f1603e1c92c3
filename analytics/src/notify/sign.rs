//! Standard Webhooks signatures (standardwebhooks.com, "Signature scheme"): the receiver recomputes
//! `base64(HMAC-SHA256(key, "{webhook-id}.{webhook-timestamp}.{body}"))` with the key shared as
//! `whsec_<base64 key>`, compares it with each `v1,<signature>` of `webhook-signature`, and rejects a
//! timestamp too far from its clock (the libraries allow 5 minutes), which defeats replays.

use base64::engine::general_purpose::STANDARD;
use base64::Engine;
use hmac::{Hmac, Mac};
use sha2::Sha256;

/// The prefix of a Standard Webhooks secret.
pub const SECRET_PREFIX: &str = "whsec_";

/// The three headers of one signed request.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SignedHeaders {
    /// `webhook-id`: the message id, the same on every retry (receivers dedupe on it).
    pub id: String,
    /// `webhook-timestamp`: the attempt's time, Unix seconds.
    pub timestamp: String,
    /// `webhook-signature`: `v1,<base64 HMAC-SHA256>`.
    pub signature: String,
}

/// The HMAC key of a `whsec_<base64>` secret; an error says what is wrong with it.
pub fn decode_secret(secret: &str) -> Result<Vec<u8>, String> {
    let Some(b64) = secret.strip_prefix(SECRET_PREFIX) else {
        return Err(format!(
            "a Standard Webhooks secret starts with {SECRET_PREFIX}"
        ));
    };
    let key = STANDARD
        .decode(b64)
        .map_err(|e| format!("the part after {SECRET_PREFIX} is not base64: {e}"))?;
    if key.is_empty() {
        return Err("the key is empty".into());
    }
    Ok(key)
}

/// `v1,<base64(HMAC-SHA256(key, "{id}.{timestamp_s}.{body}"))>`.
pub fn signature(key: &[u8], id: &str, timestamp_s: i64, body: &[u8]) -> String {
    // HMAC takes keys of any length, so this cannot fail.
    let Ok(mut mac) = Hmac::<Sha256>::new_from_slice(key) else {
        unreachable!("HMAC accepts every key length")
    };
    mac.update(format!("{id}.{timestamp_s}.").as_bytes());
    mac.update(body);
    format!("v1,{}", STANDARD.encode(mac.finalize().into_bytes()))
}

/// The headers of one attempt to send `body` as message `id` at `timestamp_s`.
pub fn signed_headers(key: &[u8], id: &str, timestamp_s: i64, body: &[u8]) -> SignedHeaders {
    SignedHeaders {
        id: id.to_string(),
        timestamp: timestamp_s.to_string(),
        signature: signature(key, id, timestamp_s, body),
    }
}

/// A new message id: `msg_` and a random UUID's 32 hex digits.
pub fn message_id() -> String {
    format!("msg_{}", uuid::Uuid::new_v4().simple())
}

#[cfg(test)]
mod tests {
    use super::*;

    // The specification's example (and every official library's test vector).
    const SECRET: &str = "whsec_MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw";
    const ID: &str = "msg_p5jXN8AQM9LWM0D4loKWxJek";
    const TIMESTAMP_S: i64 = 1_614_265_330;
    const BODY: &[u8] = br#"{"test": 2432232314}"#;
    const SIGNATURE: &str = "v1,g0hM9SsE+OTPJTGt/tmIKtSyZlE3uFJELVlNIOLJ1OE=";

    #[test]
    fn the_specification_test_vector_is_reproduced() -> Result<(), String> {
        let key = decode_secret(SECRET)?;
        assert_eq!(signature(&key, ID, TIMESTAMP_S, BODY), SIGNATURE);
        let headers = signed_headers(&key, ID, TIMESTAMP_S, BODY);
        assert_eq!(headers.timestamp, "1614265330");
        assert_eq!(headers.signature, SIGNATURE);
        Ok(())
    }

    #[test]
    fn a_changed_body_id_or_timestamp_changes_the_signature() -> Result<(), String> {
        let key = decode_secret(SECRET)?;
        assert_ne!(
            signature(&key, ID, TIMESTAMP_S, br#"{"test": 2432232315}"#),
            SIGNATURE
        );
        assert_ne!(signature(&key, "msg_other", TIMESTAMP_S, BODY), SIGNATURE);
        assert_ne!(signature(&key, ID, TIMESTAMP_S + 1, BODY), SIGNATURE);
        Ok(())
    }

    #[test]
    fn secrets_without_the_prefix_or_base64_are_rejected() {
        let no_prefix = decode_secret("MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw");
        assert!(no_prefix.is_err_and(|e| e.contains("whsec_")));
        assert!(decode_secret("whsec_not base64!").is_err_and(|e| e.contains("base64")));
        assert!(decode_secret("whsec_").is_err());
    }

    #[test]
    fn message_ids_are_unique_and_prefixed() {
        let (a, b) = (message_id(), message_id());
        assert!(a.starts_with("msg_") && a.len() == 36);
        assert_ne!(a, b);
    }
}
