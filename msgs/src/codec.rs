//! The one wire codec: every byte that crosses a machine boundary goes through here.
//!
//! Today it is bincode 2 (standard configuration, serde). bincode is no longer maintained; this
//! module is the only place that names it, so swapping it touches this file alone.

use serde::Serialize;
use serde::de::DeserializeOwned;

/// A payload could not be decoded (truncated, foreign or corrupt bytes).
#[derive(Debug, thiserror::Error)]
#[error("cannot decode a {what} payload of {len} bytes: {reason}")]
pub struct DecodeError {
    /// What was expected.
    pub what: &'static str,
    /// The payload's length.
    pub len: usize,
    /// What went wrong.
    pub reason: String,
}

/// A value could not be encoded.
#[derive(Debug, thiserror::Error)]
#[error("cannot encode: {0}")]
pub struct EncodeError(String);

/// The most bytes one payload may hold, encoded or decoded: the largest message at full
/// capacity (a 400 × 400 grid, 160 kB) fits six times over. A decoder never allocates more for a
/// payload, whatever it claims; zenoh sessions refuse larger messages
/// (`transport::remote::zenoh_config`).
pub const MAX_MESSAGE_BYTES: usize = 1 << 20;

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_MESSAGE_BYTES>()
}

/// Encodes `value` to bytes.
pub fn encode<T: Serialize + ?Sized>(value: &T) -> Result<Vec<u8>, EncodeError> {
    bincode::serde::encode_to_vec(value, config()).map_err(|e| EncodeError(e.to_string()))
}

/// Decodes a `T` from `bytes`; every byte must be used.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    let err = |reason: String| DecodeError {
        what: std::any::type_name::<T>(),
        len: bytes.len(),
        reason,
    };
    let (value, used) =
        bincode::serde::decode_from_slice(bytes, config()).map_err(|e| err(e.to_string()))?;
    if used != bytes.len() {
        return Err(err(format!("{} trailing bytes", bytes.len() - used)));
    }
    Ok(value)
}

/// How many cases each of the decoders' fuzz properties runs (the tests of this workspace that
/// feed random and mutated bytes to a decoder or a loader): `FORKFLOW_FUZZ_CASES` when set to a
/// number, else `default` (what a test run affords). A long campaign is the same tests with a
/// large count.
pub fn fuzz_cases(default: u32) -> u32 {
    std::env::var("FORKFLOW_FUZZ_CASES")
        .ok()
        .and_then(|c| c.trim().parse().ok())
        .unwrap_or(default)
}
