//! The one place bincode is used: variable-size, Rust-to-Rust bodies (map, reports,
//! checkpoints). Swapping the format (postcard, wincode) changes this file only.
use serde::{de::DeserializeOwned, Serialize};

/// A body could not be encoded or decoded.
#[derive(Debug, thiserror::Error)]
pub enum CodecError {
    /// Encoding failed.
    #[error("encoding {what} failed: {source}")]
    Encode {
        /// What was being encoded.
        what: &'static str,
        /// The bincode error.
        #[source]
        source: bincode::error::EncodeError,
    },
    /// Decoding failed (corrupt or from another protocol version).
    #[error("decoding {what} failed: {source}")]
    Decode {
        /// What was being decoded.
        what: &'static str,
        /// The bincode error.
        #[source]
        source: bincode::error::DecodeError,
    },
}

fn config() -> bincode::config::Configuration {
    bincode::config::standard()
}

/// Encodes `value` into bytes.
pub fn encode<T: Serialize>(what: &'static str, value: &T) -> Result<Vec<u8>, CodecError> {
    bincode::serde::encode_to_vec(value, config())
        .map_err(|source| CodecError::Encode { what, source })
}

/// Decodes a `T` from `bytes`.
pub fn decode<T: DeserializeOwned>(what: &'static str, bytes: &[u8]) -> Result<T, CodecError> {
    bincode::serde::decode_from_slice(bytes, config())
        .map(|(v, _)| v)
        .map_err(|source| CodecError::Decode { what, source })
}
