//! Plain CDR (XCDR1) encoding as ROS 2 uses it on the wire and in bags: a 4-byte encapsulation
//! header (`00 01 00 00` = CDR little-endian) followed by the body. The body is produced by the
//! same encoder the DDS layer (rustdds) uses, so these bytes are what a publisher sends.

use rustdds::serialization::{deserialize_from_cdr_with_rep_id, to_writer_with_rep_id};
use rustdds::RepresentationIdentifier;
use serde::{de::DeserializeOwned, Serialize};

/// Encapsulation header of little-endian plain CDR.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Encapsulation header of big-endian plain CDR.
pub const CDR_BE_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

#[derive(Debug, Clone, PartialEq)]
pub enum CdrError {
    /// The message could not be encoded (should not happen for the types of this crate).
    Encode(String),
    /// The bytes are not a valid encoding of the expected type.
    Decode(String),
    /// Fewer than 4 bytes, or an encapsulation other than plain CDR.
    Header(String),
}

impl std::error::Error for CdrError {}

impl std::fmt::Display for CdrError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CdrError::Encode(e) => write!(f, "CDR encode failed: {e}"),
            CdrError::Decode(e) => write!(f, "CDR decode failed: {e}"),
            CdrError::Header(e) => write!(f, "CDR encapsulation: {e}"),
        }
    }
}

/// Serializes the body only (no encapsulation header), little-endian.
pub fn to_body<T: Serialize>(value: &T) -> Result<Vec<u8>, CdrError> {
    let mut out = Vec::new();
    to_writer_with_rep_id(&mut out, value, RepresentationIdentifier::CDR_LE)
        .map_err(|e| CdrError::Encode(e.to_string()))?;
    Ok(out)
}

/// Serializes with the encapsulation header, exactly as `rclpy.serialization.serialize_message`.
pub fn to_bytes<T: Serialize>(value: &T) -> Result<Vec<u8>, CdrError> {
    let mut out = CDR_LE_HEADER.to_vec();
    to_writer_with_rep_id(&mut out, value, RepresentationIdentifier::CDR_LE)
        .map_err(|e| CdrError::Encode(e.to_string()))?;
    Ok(out)
}

/// Decodes a body (no encapsulation header) in the given byte order; returns the value and the
/// number of bytes consumed.
pub fn from_body<T: DeserializeOwned>(
    body: &[u8],
    little_endian: bool,
) -> Result<(T, usize), CdrError> {
    let rep = if little_endian {
        RepresentationIdentifier::CDR_LE
    } else {
        RepresentationIdentifier::CDR_BE
    };
    deserialize_from_cdr_with_rep_id::<T>(body, rep).map_err(|e| CdrError::Decode(e.to_string()))
}

/// Decodes bytes that start with the encapsulation header (either byte order).
pub fn from_bytes<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    let (header, body) = bytes.split_at_checked(4).ok_or_else(|| {
        CdrError::Header(format!(
            "{} bytes, need at least the 4-byte header",
            bytes.len()
        ))
    })?;
    let little_endian = match [header[0], header[1]] {
        [0x00, 0x01] => true,
        [0x00, 0x00] => false,
        other => {
            return Err(CdrError::Header(format!(
                "representation {other:02x?} is not plain CDR"
            )))
        }
    };
    from_body::<T>(body, little_endian).map(|(v, _)| v)
}
