//! The serialized form of an FMU state (`fmi2SerializeFMUstate`): a versioned, checksummed
//! binary envelope around the layer's and the model's state.
//!
//! Layout (integers little-endian):
//!
//! | offset      | size | field                                                          |
//! |-------------|------|----------------------------------------------------------------|
//! | 0           | 8    | magic `HRPNSTAT`                                               |
//! | 8           | 2    | format version, `u16` ([`VERSION`])                            |
//! | 10          | 2    | GUID length `g`, `u16`                                         |
//! | 12          | g    | the FMU's GUID (UTF-8)                                         |
//! | 12+g        | 2    | kind length `k`, `u16`                                         |
//! | 14+g        | k    | the state's kind (UTF-8, [`crate::Model::snapshot_kind`])      |
//! | 14+g+k      | 4    | payload length `n`, `u32`                                      |
//! | 18+g+k      | n    | payload: JSON of the layer's state and the model's snapshot    |
//! | 18+g+k+n    | 4    | CRC-32 (IEEE 802.3) of every byte before it                    |
//!
//! [`decode`] checks, in this order: the total length against the fixed fields, the magic, the
//! version, the checksum, then the field lengths against the total. Any changed byte is
//! therefore refused (a CRC-32 detects every error burst of up to 32 bits), with a message
//! naming what did not match; the GUID and the kind are compared by the caller.

use std::fmt;

/// The first eight bytes of every serialized state.
pub const MAGIC: [u8; 8] = *b"HRPNSTAT";

/// The format version this library writes and reads. Version 1 was the unchecked JSON form
/// (`"format": "harpoon-fmi2-state/1"`), no longer read.
pub const VERSION: u16 = 2;

/// Bytes of the fixed fields: magic, version, the three lengths and the checksum.
pub const OVERHEAD: usize = 8 + 2 + 2 + 2 + 4 + 4;

/// A decoded envelope: borrowed views of its fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Envelope<'a> {
    /// The GUID of the FMU that wrote the state.
    pub guid: &'a str,
    /// The state's kind (structural parameters; empty for models without).
    pub kind: &'a str,
    /// The payload (JSON).
    pub payload: &'a [u8],
}

/// Why bytes are not a valid envelope.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EnvelopeError {
    /// Shorter than the fixed fields.
    TooShort(usize),
    /// The first eight bytes are not [`MAGIC`].
    Magic,
    /// A format version other than [`VERSION`].
    Version(u16),
    /// The stored checksum differs from the computed one.
    Checksum {
        /// CRC-32 stored in the state.
        stored: u32,
        /// CRC-32 of the bytes.
        computed: u32,
    },
    /// A field's length does not fit the state's size (only for bytes written with a valid
    /// checksum, i.e. by hand).
    Length(&'static str),
    /// The GUID or the kind is not UTF-8 (likewise).
    Utf8(&'static str),
    /// The payload exceeds `u32::MAX` bytes, or the GUID or kind `u16::MAX` (when encoding).
    TooLong(&'static str),
}

impl fmt::Display for EnvelopeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EnvelopeError::TooShort(n) => write!(
                f,
                "the serialized state has {n} bytes, fewer than the {OVERHEAD} of its fixed fields"
            ),
            EnvelopeError::Magic => write!(
                f,
                "not a serialized state of this library (bad magic; format 1, plain JSON, is no \
                 longer read)"
            ),
            EnvelopeError::Version(v) => write!(
                f,
                "the serialized state has format version {v}, this FMU reads version {VERSION}"
            ),
            EnvelopeError::Checksum { stored, computed } => write!(
                f,
                "checksum mismatch: state corrupted (stored CRC-32 {stored:08x}, computed \
                 {computed:08x})"
            ),
            EnvelopeError::Length(what) => {
                write!(
                    f,
                    "the serialized state's {what} length does not fit its size"
                )
            }
            EnvelopeError::Utf8(what) => {
                write!(f, "the serialized state's {what} is not valid UTF-8")
            }
            EnvelopeError::TooLong(what) => {
                write!(f, "the state's {what} is too long to serialize")
            }
        }
    }
}

impl std::error::Error for EnvelopeError {}

/// Writes the envelope of `payload` for the FMU `guid` and a state of `kind`.
pub fn encode(guid: &str, kind: &str, payload: &[u8]) -> Result<Vec<u8>, EnvelopeError> {
    let len16 = |s: &str, what| u16::try_from(s.len()).map_err(|_| EnvelopeError::TooLong(what));
    let g = len16(guid, "GUID")?;
    let k = len16(kind, "kind")?;
    let n = u32::try_from(payload.len()).map_err(|_| EnvelopeError::TooLong("payload"))?;
    let mut out = Vec::with_capacity(OVERHEAD + guid.len() + kind.len() + payload.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&g.to_le_bytes());
    out.extend_from_slice(guid.as_bytes());
    out.extend_from_slice(&k.to_le_bytes());
    out.extend_from_slice(kind.as_bytes());
    out.extend_from_slice(&n.to_le_bytes());
    out.extend_from_slice(payload);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

/// Reads an envelope (see the module docs for the order of the checks).
pub fn decode(bytes: &[u8]) -> Result<Envelope<'_>, EnvelopeError> {
    if bytes.len() < OVERHEAD {
        return Err(EnvelopeError::TooShort(bytes.len()));
    }
    if bytes[..8] != MAGIC {
        return Err(EnvelopeError::Magic);
    }
    let version = u16::from_le_bytes([bytes[8], bytes[9]]);
    if version != VERSION {
        return Err(EnvelopeError::Version(version));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 4);
    let stored = u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]);
    let computed = crc32fast::hash(body);
    if stored != computed {
        return Err(EnvelopeError::Checksum { stored, computed });
    }
    let mut reader = Reader { rest: &body[10..] };
    let guid = reader.text("GUID")?;
    let kind = reader.text("kind")?;
    let n = reader.take(4, "payload")?;
    let n = u32::from_le_bytes([n[0], n[1], n[2], n[3]]) as usize;
    if reader.rest.len() != n {
        return Err(EnvelopeError::Length("payload"));
    }
    Ok(Envelope {
        guid,
        kind,
        payload: reader.rest,
    })
}

/// Consumes length-prefixed fields from the front of a slice.
struct Reader<'a> {
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], EnvelopeError> {
        if self.rest.len() < n {
            return Err(EnvelopeError::Length(what));
        }
        let (head, rest) = self.rest.split_at(n);
        self.rest = rest;
        Ok(head)
    }

    /// A `u16` length, then that many bytes of UTF-8.
    fn text(&mut self, what: &'static str) -> Result<&'a str, EnvelopeError> {
        let len = self.take(2, what)?;
        let len = u16::from_le_bytes([len[0], len[1]]) as usize;
        let bytes = self.take(len, what)?;
        std::str::from_utf8(bytes).map_err(|_| EnvelopeError::Utf8(what))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_layout() {
        let bytes = encode("{g}", "joint_type=1", b"{}").unwrap();
        assert_eq!(bytes.len(), OVERHEAD + 3 + 12 + 2);
        assert_eq!(&bytes[..8], b"HRPNSTAT");
        assert_eq!(&bytes[8..10], &[2, 0]);
        assert_eq!(&bytes[10..12], &[3, 0]);
        assert_eq!(&bytes[12..15], b"{g}");
        let e = decode(&bytes).unwrap();
        assert_eq!(
            e,
            Envelope {
                guid: "{g}",
                kind: "joint_type=1",
                payload: b"{}"
            }
        );
        let crc = crc32fast::hash(&bytes[..bytes.len() - 4]);
        assert_eq!(&bytes[bytes.len() - 4..], &crc.to_le_bytes());
    }

    #[test]
    fn every_single_byte_change_and_truncation_is_refused() {
        let bytes = encode("{guid}", "k=1", br#"{"x":[1,2,3]}"#).unwrap();
        for i in 0..bytes.len() {
            for change in [0xffu8, 0x01, 0x80] {
                let mut b = bytes.clone();
                b[i] ^= change;
                let err = decode(&b).unwrap_err();
                let expected = match i {
                    0..=7 => matches!(err, EnvelopeError::Magic),
                    8..=9 => matches!(err, EnvelopeError::Version(_)),
                    _ => matches!(err, EnvelopeError::Checksum { .. }),
                };
                assert!(expected, "byte {i} ^ {change:#x}: {err}");
            }
        }
        for n in 0..bytes.len() {
            assert!(decode(&bytes[..n]).is_err(), "{n}");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(decode(&longer).is_err());
    }

    #[test]
    fn hand_built_lengths_with_a_valid_checksum_are_refused() {
        // A payload length that claims more than there is, checksum recomputed.
        let mut b = encode("{g}", "", b"abc").unwrap();
        b.truncate(b.len() - 4);
        let at = 12 + 3 + 2;
        b[at] = 9;
        let crc = crc32fast::hash(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        assert_eq!(decode(&b), Err(EnvelopeError::Length("payload")));
        // A GUID length beyond the end.
        let mut b = encode("{g}", "", b"").unwrap();
        b.truncate(b.len() - 4);
        b[10] = 200;
        let crc = crc32fast::hash(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        assert_eq!(decode(&b), Err(EnvelopeError::Length("GUID")));
        // Invalid UTF-8 in the kind.
        let mut b = encode("{g}", "ab", b"").unwrap();
        b.truncate(b.len() - 4);
        b[12 + 3 + 2] = 0xff;
        let crc = crc32fast::hash(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        assert_eq!(decode(&b), Err(EnvelopeError::Utf8("kind")));
    }
}
