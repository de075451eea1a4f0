//! CDR encoding of ROS 2 messages: what goes on the wire (DDS `SerializedPayload`) and into
//! rosbag2/MCAP files.
//!
//! [`to_vec`] writes the 4-byte encapsulation header `00 01 00 00` (`CDR_LE`: plain CDR, little
//! endian, options 0) and then the message in OMG CDR (XCDR version 1) via the `cdr-encoding`
//! crate, the same serde implementation rustdds uses. [`from_slice`] reads `CDR_LE` and `CDR_BE`.
//!
//! Layout facts worth knowing (all checked byte for byte against PyPI `rosbags` in the tests):
//! - alignment is relative to the first byte **after** the encapsulation header: an `f64` right
//!   after the header sits at payload offset 0, not 4;
//! - primitives are aligned to their own size (`float64`/`int64` to 8), structs add no padding of
//!   their own, and nothing is padded at the end of the message;
//! - `string` is a `u32` length that **counts the terminating NUL**, the UTF-8 bytes, then `0x00`
//!   (the empty string is `01 00 00 00 00`);
//! - `T[]` is a `u32` element count then the elements; `T[N]` has no count; `uint8[]`
//!   ([`crate::Bytes`]) is the count and then the raw bytes, copied in one go;
//! - `bool` is one byte, 0 or 1.

use byteorder::{BigEndian, LittleEndian};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Encapsulation header of little-endian plain CDR (`CDR_LE`), as every ROS 2 RMW writes it.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Encapsulation header of big-endian plain CDR (`CDR_BE`).
pub const CDR_BE_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// Why encoding or decoding failed.
#[derive(Debug)]
#[non_exhaustive]
pub enum Error {
    /// The CDR serializer or deserializer failed (truncated input, bad UTF-8, bad bool ...).
    Cdr(cdr_encoding::Error),
    /// Fewer than 4 bytes: no encapsulation header.
    MissingHeader,
    /// An encapsulation other than `CDR_LE`/`CDR_BE` (e.g. XCDR2 `00 07`, or `PL_CDR`).
    UnsupportedEncapsulation([u8; 2]),
    /// Bytes left over after the message (beyond up to 3 bytes of alignment padding).
    TrailingBytes(usize),
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Error::Cdr(e) => write!(f, "CDR: {e}"),
            Error::MissingHeader => f.write_str("CDR: input shorter than the 4-byte encapsulation header"),
            Error::UnsupportedEncapsulation(id) => {
                write!(
                    f,
                    "CDR: unsupported encapsulation {:02x} {:02x} (want CDR_LE 00 01 or CDR_BE 00 00)",
                    id[0], id[1]
                )
            }
            Error::TrailingBytes(n) => write!(f, "CDR: {n} bytes left after the message"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Cdr(e) => Some(e),
            _ => None,
        }
    }
}

impl From<cdr_encoding::Error> for Error {
    fn from(e: cdr_encoding::Error) -> Self {
        Error::Cdr(e)
    }
}

/// Encodes `value` as little-endian CDR with the `CDR_LE` encapsulation header.
pub fn to_vec<T: Serialize>(value: &T) -> Result<Vec<u8>, Error> {
    let mut out = Vec::with_capacity(64);
    to_writer(&mut out, value)?;
    Ok(out)
}

/// Writes the `CDR_LE` header and `value` to `writer` (the writer sees one `write` per primitive
/// and one per byte string).
pub fn to_writer<W: std::io::Write, T: Serialize>(mut writer: W, value: &T) -> Result<(), Error> {
    writer.write_all(&CDR_LE_HEADER).map_err(cdr_encoding::Error::Io)?;
    cdr_encoding::to_writer::<T, LittleEndian, W>(writer, value)?;
    Ok(())
}

/// Decodes a message from CDR bytes that start with the encapsulation header (`CDR_LE` or
/// `CDR_BE`; the options bytes are ignored). Up to 3 trailing padding bytes are accepted (some
/// RMWs pad the payload to a multiple of 4); more is an error.
pub fn from_slice<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, Error> {
    if bytes.len() < 4 {
        return Err(Error::MissingHeader);
    }
    let (header, body) = bytes.split_at(4);
    let (value, used) = match [header[0], header[1]] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<T, LittleEndian>(body)?,
        [0x00, 0x00] => cdr_encoding::from_bytes::<T, BigEndian>(body)?,
        other => return Err(Error::UnsupportedEncapsulation(other)),
    };
    let left = body.len() - used;
    if left > 3 {
        return Err(Error::TrailingBytes(left));
    }
    Ok(value)
}
