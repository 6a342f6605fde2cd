//! CDR as ROS 2 puts it on the wire and in bags: a 4-byte encapsulation header (`00 01 00 00` for
//! little-endian plain CDR) followed by the XCDR1 body.
use serde::{de::DeserializeOwned, Serialize};

pub const ENCAPSULATION_CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
pub const ENCAPSULATION_CDR_BE: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    #[error("CDR payload of {0} bytes is shorter than its 4-byte encapsulation header")]
    TooShort(usize),
    #[error("unsupported CDR encapsulation {0:#04x} {1:#04x} (expected plain CDR, little or big endian)")]
    Encapsulation(u8, u8),
    #[error("CDR body does not decode: {0}")]
    Decode(String),
    #[error("CDR body has {0} bytes after the message (more than alignment padding)")]
    TrailingBytes(usize),
    #[error("CDR encoding failed: {0}")]
    Encode(String),
}

/// Serializes with the little-endian encapsulation header.
pub fn to_cdr<T: Serialize>(value: &T) -> Result<Vec<u8>, CdrError> {
    let body = cdr_encoding::to_vec::<T, byteorder::LittleEndian>(value)
        .map_err(|e| CdrError::Encode(e.to_string()))?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&ENCAPSULATION_CDR_LE);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Decodes a payload with its encapsulation header. More than 3 bytes left over (beyond what
/// alignment padding explains) means the bytes are not this type.
pub fn from_cdr<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    if bytes.len() < 4 {
        return Err(CdrError::TooShort(bytes.len()));
    }
    let body = &bytes[4..];
    let (value, used) = match (bytes[0], bytes[1]) {
        (0x00, 0x01) => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body),
        (0x00, 0x00) => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(body),
        (a, b) => return Err(CdrError::Encapsulation(a, b)),
    }
    .map_err(|e| CdrError::Decode(e.to_string()))?;
    let left = body.len().saturating_sub(used);
    if left > 3 {
        return Err(CdrError::TrailingBytes(left));
    }
    Ok(value)
}
