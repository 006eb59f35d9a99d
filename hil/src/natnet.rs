//! NatNet (OptiTrack Motive streaming) packets: a bounded, allocation-free parser and a writer.
//!
//! Every NatNet packet starts with a 4-byte header: `u16 message id`, `u16 payload bytes`
//! (little-endian), then the payload. This module handles the messages a rigid-body client needs:
//!
//! - `NAT_CONNECT` (0), client to the server's command port (1510): a "Ping" sender block; NatNet 4
//!   clients put their requested stream version at payload bytes 265..269.
//! - `NAT_SERVERINFO` (1), the server's answer: application name (256 bytes, NUL padded), app
//!   version (4 bytes), NatNet version (4 bytes), high-resolution clock frequency (u64), data port
//!   (u16), multicast flag (u8), multicast group (4 bytes).
//! - `NAT_FRAMEOFDATA` (7), on the data port (1511) or multicast 239.255.42.99: see
//!   [`FrameOfData`] for the layout of versions 3.x and 4.x.
//! - `NAT_REQUEST_MODELDEF` (4), client to server, and its answer `NAT_MODELDEF` (5): the data
//!   descriptions, rigid bodies by name and id ([`parse_model_def`], [`write_model_def`]).
//! - `NAT_KEEPALIVE` (10) and `NAT_DISCONNECT` (9): payload ignored.
//!
//! The parser validates a whole frame in one pass over the bytes without allocating: every count
//! is checked against the bytes left before it is used, so a hostile packet cannot make it loop
//! longer than the packet is long or read out of bounds. Section contents are then read through
//! iterators over the validated bytes.
//!
//! ## Axes
//! Motive streams Y-up by default (x, y up, z), the project's world is Z-up (DESIGN section 2).
//! [`UpAxis::Y`] maps a streamed position `(x_m, y_m, z_m)` to world `(x_m, -z_m, y_m)`, which is
//! the rotation `R = Rx(+90 deg)`; orientations map as `q_world = q_R * q_motive` with
//! `q_R = (cos 45, sin 45, 0, 0)`. The rigid body's local frame in Motive must be set up as the
//! robot body frame (x forward, y left, z head). [`UpAxis::Z`] passes values through (Motive set
//! to Z-up streaming). NatNet quaternions are `(x, y, z, w)`; the project's are `(w, x, y, z)`.

use std::fmt;
use thiserror::Error;

/// Client to server: connect ("Ping").
pub const NAT_CONNECT: u16 = 0;
/// Server to client: server description, the answer to `NAT_CONNECT`.
pub const NAT_SERVERINFO: u16 = 1;
/// Client to server: a text request.
pub const NAT_REQUEST: u16 = 2;
/// Server to client: the answer to a text request.
pub const NAT_RESPONSE: u16 = 3;
/// Client to server: ask for the data descriptions.
pub const NAT_REQUEST_MODELDEF: u16 = 4;
/// Server to client: data descriptions.
pub const NAT_MODELDEF: u16 = 5;
/// Client to server: ask for one frame.
pub const NAT_REQUEST_FRAMEOFDATA: u16 = 6;
/// Server to client: one frame of motion capture data.
pub const NAT_FRAMEOFDATA: u16 = 7;
/// Server to client: a text message.
pub const NAT_MESSAGESTRING: u16 = 8;
/// Client to server: disconnect.
pub const NAT_DISCONNECT: u16 = 9;
/// Client to server: keep the unicast stream alive (and tell the server where to send it).
pub const NAT_KEEPALIVE: u16 = 10;
/// Server to client: the request was not understood.
pub const NAT_UNRECOGNIZED_REQUEST: u16 = 100;

/// Motive's default command port.
pub const DEFAULT_COMMAND_PORT: u16 = 1510;
/// Motive's default data port.
pub const DEFAULT_DATA_PORT: u16 = 1511;
/// Motive's default multicast group.
pub const DEFAULT_MULTICAST_GROUP: [u8; 4] = [239, 255, 42, 99];
/// Largest NatNet packet this crate reads or writes (header included).
pub const MAX_PACKET_SIZE: usize = 65_507;
/// Bytes of the packet header (message id and payload size).
pub const HEADER_SIZE: usize = 4;
/// Payload bytes of `NAT_SERVERINFO` as written by [`write_server_info`].
pub const SERVER_INFO_PAYLOAD: usize = 256 + 4 + 4 + 8 + 2 + 1 + 4;
/// Payload bytes of `NAT_CONNECT` as written by [`write_connect`] (as NatNet 4 clients send it).
pub const CONNECT_PAYLOAD: usize = 271;

/// Bytes of one rigid body record (versions 3.0 and later): id, position, quaternion, mean
/// error, params.
const RIGID_BODY_SIZE: usize = 4 + 12 + 16 + 4 + 2;
/// Bytes of one labeled marker record (versions 3.0 and later): id, position, size, params,
/// residual.
const LABELED_MARKER_SIZE: usize = 4 + 12 + 4 + 2 + 4;
/// Bytes of one 3-D point.
const POINT_SIZE: usize = 12;

/// A NatNet protocol version `major.minor.build.revision`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct NatNetVersion {
    /// Major version (3 or 4 are supported for frames).
    pub major: u8,
    /// Minor version.
    pub minor: u8,
    /// Build number.
    pub build: u8,
    /// Revision number.
    pub revision: u8,
}

impl NatNetVersion {
    /// NatNet 3.1 (Motive 2.x).
    pub const V3_1: Self = Self::new(3, 1, 0, 0);
    /// NatNet 4.0 (Motive 3.0).
    pub const V4_0: Self = Self::new(4, 0, 0, 0);
    /// NatNet 4.1 (Motive 3.1 and later: section byte counts, assets, precision timestamps).
    pub const V4_1: Self = Self::new(4, 1, 0, 0);

    /// A version from its four numbers.
    pub const fn new(major: u8, minor: u8, build: u8, revision: u8) -> Self {
        Self {
            major,
            minor,
            build,
            revision,
        }
    }

    /// The version as the 4 bytes NatNet sends.
    pub const fn to_bytes(self) -> [u8; 4] {
        [self.major, self.minor, self.build, self.revision]
    }

    /// The version from the 4 bytes NatNet sends.
    pub const fn from_bytes(b: [u8; 4]) -> Self {
        Self::new(b[0], b[1], b[2], b[3])
    }

    /// Whether frames of this version can be read and written here (3.x and 4.x).
    pub const fn is_supported(self) -> bool {
        self.major == 3 || self.major == 4
    }

    /// 4.1 and later: each data section carries its size in bytes after its count.
    pub const fn has_section_sizes(self) -> bool {
        self.major > 4 || (self.major == 4 && self.minor >= 1)
    }

    fn check_supported(self) -> Result<(), NatNetError> {
        if self.is_supported() {
            Ok(())
        } else {
            Err(NatNetError::UnsupportedVersion {
                major: self.major,
                minor: self.minor,
            })
        }
    }
}

impl fmt::Display for NatNetVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}.{}.{}.{}",
            self.major, self.minor, self.build, self.revision
        )
    }
}

/// What was wrong with a NatNet packet (received or to be written).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum NatNetError {
    /// The packet ends before a field.
    #[error("NatNet packet too short: {what} needs {need} bytes at offset {at}, {have} left; the datagram was truncated or is not NatNet")]
    Short {
        /// The field being read.
        what: &'static str,
        /// Bytes needed.
        need: usize,
        /// Bytes left.
        have: usize,
        /// Offset of the field in the payload.
        at: usize,
    },
    /// The header's payload size disagrees with the datagram length.
    #[error("NatNet header says {header} payload bytes but the datagram carries {datagram}; drop it (truncated or not NatNet)")]
    LengthMismatch {
        /// Payload size in the header.
        header: usize,
        /// Payload bytes actually received.
        datagram: usize,
    },
    /// A message of another kind than expected.
    #[error("expected NatNet message {expected}, got {got}")]
    UnexpectedMessage {
        /// The expected message id.
        expected: u16,
        /// The message id received.
        got: u16,
    },
    /// A frame version this parser does not read.
    #[error("NatNet version {major}.{minor} frames are not supported: stream 3.x or 4.x (Motive streaming settings)")]
    UnsupportedVersion {
        /// Major version.
        major: u8,
        /// Minor version.
        minor: u8,
    },
    /// A negative item count.
    #[error("NatNet {what} count is negative ({count}): corrupt packet")]
    NegativeCount {
        /// The section.
        what: &'static str,
        /// The count read.
        count: i32,
    },
    /// A count that cannot fit in the bytes left.
    #[error("NatNet {what} count {count} needs at least {need} bytes but only {have} are left: corrupt packet or wrong version")]
    CountTooLarge {
        /// The section.
        what: &'static str,
        /// The count read.
        count: usize,
        /// Minimum bytes these items need.
        need: usize,
        /// Bytes left.
        have: usize,
    },
    /// A 4.1+ section byte count that disagrees with the section's contents.
    #[error("NatNet {what} section declares {declared} bytes but holds {actual}: corrupt packet or wrong version")]
    SectionSize {
        /// The section.
        what: &'static str,
        /// Byte count in the packet.
        declared: i64,
        /// Bytes actually parsed.
        actual: usize,
    },
    /// A string without its NUL terminator or not UTF-8.
    #[error("NatNet {what} is not a NUL-terminated UTF-8 string")]
    BadString {
        /// The field.
        what: &'static str,
    },
    /// Bytes left over after the frame suffix.
    #[error("NatNet frame has {count} unexpected bytes after its suffix: wrong version or corrupt packet")]
    TrailingBytes {
        /// Bytes left over.
        count: usize,
    },
    /// A data-description type this parser cannot skip (3.x and 4.0 carry no dataset sizes).
    #[error("NatNet data description of unknown type {kind} in a stream without dataset sizes: stream NatNet 4.1 or later, or report the Motive version")]
    UnknownDataset {
        /// The dataset type read.
        kind: i32,
    },
    /// The output buffer is too small (writer).
    #[error("NatNet packet needs more than the {have} bytes of the output buffer; use a buffer of MAX_PACKET_SIZE")]
    BufferTooSmall {
        /// Buffer size.
        have: usize,
    },
    /// A value that does not fit its field (writer).
    #[error("NatNet {what} does not fit its field: {detail}")]
    TooLarge {
        /// The field.
        what: &'static str,
        /// Why.
        detail: &'static str,
    },
}

mod descriptions;
pub use descriptions::{
    parse_model_def, write_model_def, RigidBodyDescription, DATASET_CAMERA, DATASET_DEVICE,
    DATASET_FORCE_PLATE, DATASET_MARKER_SET, DATASET_RIGID_BODY, DATASET_SKELETON,
};

/// Bounded little-endian reader over a byte slice.
struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }

    fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], NatNetError> {
        if self.remaining() < n {
            return Err(NatNetError::Short {
                what,
                need: n,
                have: self.remaining(),
                at: self.pos,
            });
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], NatNetError> {
        let s = self.take(N, what)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }

    fn u8(&mut self, what: &'static str) -> Result<u8, NatNetError> {
        Ok(self.array::<1>(what)?[0])
    }
    fn u16(&mut self, what: &'static str) -> Result<u16, NatNetError> {
        Ok(u16::from_le_bytes(self.array(what)?))
    }
    fn i16(&mut self, what: &'static str) -> Result<i16, NatNetError> {
        Ok(i16::from_le_bytes(self.array(what)?))
    }
    fn i32(&mut self, what: &'static str) -> Result<i32, NatNetError> {
        Ok(i32::from_le_bytes(self.array(what)?))
    }
    fn u32(&mut self, what: &'static str) -> Result<u32, NatNetError> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }
    fn u64(&mut self, what: &'static str) -> Result<u64, NatNetError> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }
    fn f32(&mut self, what: &'static str) -> Result<f32, NatNetError> {
        Ok(f32::from_le_bytes(self.array(what)?))
    }
    fn f64(&mut self, what: &'static str) -> Result<f64, NatNetError> {
        Ok(f64::from_le_bytes(self.array(what)?))
    }
    fn vec3(&mut self, what: &'static str) -> Result<[f32; 3], NatNetError> {
        Ok([self.f32(what)?, self.f32(what)?, self.f32(what)?])
    }

    /// A NUL-terminated UTF-8 string (terminator consumed, not returned).
    fn cstr(&mut self, what: &'static str) -> Result<&'a str, NatNetError> {
        let rest = &self.buf[self.pos..];
        let n = rest
            .iter()
            .position(|&b| b == 0)
            .ok_or(NatNetError::BadString { what })?;
        let s = std::str::from_utf8(&rest[..n]).map_err(|_| NatNetError::BadString { what })?;
        self.pos += n + 1;
        Ok(s)
    }

    /// An item count, checked non-negative and against the bytes left (`min_item` bytes each).
    fn count(&mut self, what: &'static str, min_item: usize) -> Result<usize, NatNetError> {
        let c = self.i32(what)?;
        if c < 0 {
            return Err(NatNetError::NegativeCount { what, count: c });
        }
        let c = c as usize;
        let need = c.saturating_mul(min_item);
        if need > self.remaining() {
            return Err(NatNetError::CountTooLarge {
                what,
                count: c,
                need,
                have: self.remaining(),
            });
        }
        Ok(c)
    }
}

/// Splits a datagram into message id and payload, checking the header's size.
pub fn parse_header(datagram: &[u8]) -> Result<(u16, &[u8]), NatNetError> {
    let mut r = Reader::new(datagram);
    let id = r.u16("message id")?;
    let size = r.u16("payload size")? as usize;
    let payload = &datagram[HEADER_SIZE..];
    if payload.len() != size {
        return Err(NatNetError::LengthMismatch {
            header: size,
            datagram: payload.len(),
        });
    }
    Ok((id, payload))
}

/// One rigid body of a frame, as streamed (Motive's axes and units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    /// Streaming id set in Motive.
    pub id: i32,
    /// Position (m, Motive's axes).
    pub position: [f32; 3],
    /// Orientation quaternion in NatNet order `(x, y, z, w)`.
    pub orientation_xyzw: [f32; 4],
    /// Mean marker error (m).
    pub mean_error: f32,
    /// Flags; bit 0 is "tracking valid".
    pub params: i16,
}

impl RigidBody {
    /// Whether Motive tracked the body in this frame (params bit 0).
    pub fn tracking_valid(&self) -> bool {
        self.params & 0x01 != 0
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, NatNetError> {
        Ok(Self {
            id: r.i32("rigid body id")?,
            position: r.vec3("rigid body position")?,
            orientation_xyzw: [
                r.f32("rigid body orientation")?,
                r.f32("rigid body orientation")?,
                r.f32("rigid body orientation")?,
                r.f32("rigid body orientation")?,
            ],
            mean_error: r.f32("rigid body mean error")?,
            params: r.i16("rigid body params")?,
        })
    }

    fn write(&self, w: &mut Writer<'_>) -> Result<(), NatNetError> {
        w.i32(self.id)?;
        w.vec3(self.position)?;
        for c in self.orientation_xyzw {
            w.f32(c)?;
        }
        w.f32(self.mean_error)?;
        w.i16(self.params)
    }
}

/// One labeled marker of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabeledMarker {
    /// Marker id (model id in the high 16 bits, marker id in the low 16 bits).
    pub id: i32,
    /// Position (m).
    pub position: [f32; 3],
    /// Marker size (m).
    pub size: f32,
    /// Flags (bit 0 occluded, bit 1 point-cloud solved, bit 2 model solved).
    pub params: i16,
    /// Residual (m).
    pub residual: f32,
}

impl LabeledMarker {
    fn read(r: &mut Reader<'_>) -> Result<Self, NatNetError> {
        Ok(Self {
            id: r.i32("labeled marker id")?,
            position: r.vec3("labeled marker position")?,
            size: r.f32("labeled marker size")?,
            params: r.i16("labeled marker params")?,
            residual: r.f32("labeled marker residual")?,
        })
    }
}

/// The frame suffix: timecode and timestamps.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameSuffix {
    /// SMPTE timecode.
    pub timecode: u32,
    /// Timecode subframe.
    pub timecode_sub: u32,
    /// Motive's frame timestamp (s).
    pub timestamp: f64,
    /// Camera mid-exposure time (high-resolution clock ticks; 3.0+).
    pub stamp_camera_mid_exposure: u64,
    /// Time the camera data was received (ticks; 3.0+).
    pub stamp_data_received: u64,
    /// Time the frame was transmitted (ticks; 3.0+).
    pub stamp_transmit: u64,
    /// Precision timestamp, whole seconds (4.1+; 0 otherwise).
    pub precision_timestamp_secs: u32,
    /// Precision timestamp, fraction (4.1+; 0 otherwise).
    pub precision_timestamp_frac: u32,
    /// Flags: bit 0 recording, bit 1 tracked models changed.
    pub params: i16,
}

/// A validated section of a frame: item count and its bytes.
#[derive(Debug, Clone, Copy)]
struct Section<'a> {
    count: usize,
    bytes: &'a [u8],
}

/// A parsed `NAT_FRAMEOFDATA` (versions 3.x and 4.x), borrowing the datagram.
///
/// Payload layout (little-endian; `[size]` is an `i32` byte count of the section that follows,
/// present from 4.1 on):
///
/// ```text
/// i32 frame number
/// i32 nMarkerSets [size]  { cstr name; i32 n; n * f32[3] }
/// i32 nOtherMarkers [size] n * f32[3]
/// i32 nRigidBodies [size]  { i32 id; f32[3] pos; f32[4] quat xyzw; f32 mean error; i16 params }
/// i32 nSkeletons [size]    { i32 id; i32 n; n * rigid body }
/// (4.1+) i32 nAssets [size] (skipped by its size)
/// i32 nLabeledMarkers [size] { i32 id; f32[3] pos; f32 size; i16 params; f32 residual }
/// i32 nForcePlates [size]  { i32 id; i32 nCh; nCh * { i32 n; n * f32 } }
/// i32 nDevices [size]      (as force plates)
/// u32 timecode; u32 timecode sub; f64 timestamp; u64 mid-exposure; u64 received; u64 transmit
/// (4.1+) u32 precision secs; u32 precision fraction
/// i16 params; optional i32 end-of-data tag
/// ```
#[derive(Debug, Clone, Copy)]
pub struct FrameOfData<'a> {
    /// The stream version the frame was parsed as.
    pub version: NatNetVersion,
    /// Motive's frame number.
    pub frame_number: i32,
    marker_sets: Section<'a>,
    other_markers: Section<'a>,
    rigid_bodies: Section<'a>,
    skeletons: Section<'a>,
    /// Number of assets (4.1+; contents not decoded).
    pub asset_count: usize,
    labeled_markers: Section<'a>,
    /// Number of force plates (contents validated, not decoded).
    pub force_plate_count: usize,
    /// Number of devices (contents validated, not decoded).
    pub device_count: usize,
    /// Timecode and timestamps.
    pub suffix: FrameSuffix,
}

/// Reads a section's count and its optional 4.1+ byte count.
fn section_start(
    r: &mut Reader<'_>,
    version: NatNetVersion,
    what: &'static str,
    min_item: usize,
) -> Result<(usize, Option<i32>, usize), NatNetError> {
    // The size field sits between the count and the items: check the count against what is left
    // after it.
    let c = r.i32(what)?;
    if c < 0 {
        return Err(NatNetError::NegativeCount { what, count: c });
    }
    let size = if version.has_section_sizes() {
        Some(r.i32(what)?)
    } else {
        None
    };
    let c = c as usize;
    let need = c.saturating_mul(min_item);
    if need > r.remaining() {
        return Err(NatNetError::CountTooLarge {
            what,
            count: c,
            need,
            have: r.remaining(),
        });
    }
    Ok((c, size, r.pos))
}

fn section_end<'a>(
    r: &Reader<'a>,
    what: &'static str,
    count: usize,
    size: Option<i32>,
    start: usize,
) -> Result<Section<'a>, NatNetError> {
    let actual = r.pos - start;
    if let Some(s) = size {
        if s as i64 != actual as i64 {
            return Err(NatNetError::SectionSize {
                what,
                declared: s as i64,
                actual,
            });
        }
    }
    Ok(Section {
        count,
        bytes: &r.buf[start..r.pos],
    })
}

fn skip_channels(r: &mut Reader<'_>, what: &'static str) -> Result<(), NatNetError> {
    let _id = r.i32(what)?;
    let channels = r.count(what, 4)?;
    for _ in 0..channels {
        let frames = r.count(what, 4)?;
        r.take(frames * 4, what)?;
    }
    Ok(())
}

impl<'a> FrameOfData<'a> {
    /// Parses a whole datagram (header included) as a frame of the given stream version.
    pub fn parse_datagram(datagram: &'a [u8], version: NatNetVersion) -> Result<Self, NatNetError> {
        let (id, payload) = parse_header(datagram)?;
        if id != NAT_FRAMEOFDATA {
            return Err(NatNetError::UnexpectedMessage {
                expected: NAT_FRAMEOFDATA,
                got: id,
            });
        }
        Self::parse_payload(payload, version)
    }

    /// Parses a `NAT_FRAMEOFDATA` payload (header removed).
    pub fn parse_payload(payload: &'a [u8], version: NatNetVersion) -> Result<Self, NatNetError> {
        version.check_supported()?;
        let mut r = Reader::new(payload);
        let frame_number = r.i32("frame number")?;

        // Marker sets.
        let (n, size, start) = section_start(&mut r, version, "marker set", 5)?;
        for _ in 0..n {
            r.cstr("marker set name")?;
            let m = r.count("marker set marker", POINT_SIZE)?;
            r.take(m * POINT_SIZE, "marker set markers")?;
        }
        let marker_sets = section_end(&r, "marker set", n, size, start)?;

        // Other (unlabeled, legacy) markers.
        let (n, size, start) = section_start(&mut r, version, "other marker", POINT_SIZE)?;
        r.take(n * POINT_SIZE, "other markers")?;
        let other_markers = section_end(&r, "other marker", n, size, start)?;

        // Rigid bodies.
        let (n, size, start) = section_start(&mut r, version, "rigid body", RIGID_BODY_SIZE)?;
        r.take(n * RIGID_BODY_SIZE, "rigid bodies")?;
        let rigid_bodies = section_end(&r, "rigid body", n, size, start)?;

        // Skeletons.
        let (n, size, start) = section_start(&mut r, version, "skeleton", 8)?;
        for _ in 0..n {
            r.i32("skeleton id")?;
            let m = r.count("skeleton rigid body", RIGID_BODY_SIZE)?;
            r.take(m * RIGID_BODY_SIZE, "skeleton rigid bodies")?;
        }
        let skeletons = section_end(&r, "skeleton", n, size, start)?;

        // Assets (4.1+): skipped by their byte count.
        let mut asset_count = 0;
        if version.has_section_sizes() {
            let c = r.i32("asset")?;
            if c < 0 {
                return Err(NatNetError::NegativeCount {
                    what: "asset",
                    count: c,
                });
            }
            let s = r.i32("asset")?;
            if s < 0 || (s as usize) > r.remaining() {
                return Err(NatNetError::SectionSize {
                    what: "asset",
                    declared: s as i64,
                    actual: r.remaining(),
                });
            }
            if (c as usize).saturating_mul(8) > s as usize {
                return Err(NatNetError::CountTooLarge {
                    what: "asset",
                    count: c as usize,
                    need: (c as usize).saturating_mul(8),
                    have: s as usize,
                });
            }
            r.take(s as usize, "assets")?;
            asset_count = c as usize;
        }

        // Labeled markers.
        let (n, size, start) =
            section_start(&mut r, version, "labeled marker", LABELED_MARKER_SIZE)?;
        r.take(n * LABELED_MARKER_SIZE, "labeled markers")?;
        let labeled_markers = section_end(&r, "labeled marker", n, size, start)?;

        // Force plates and devices.
        let (n, size, start) = section_start(&mut r, version, "force plate", 8)?;
        for _ in 0..n {
            skip_channels(&mut r, "force plate")?;
        }
        let force_plate_count = section_end(&r, "force plate", n, size, start)?.count;
        let (n, size, start) = section_start(&mut r, version, "device", 8)?;
        for _ in 0..n {
            skip_channels(&mut r, "device")?;
        }
        let device_count = section_end(&r, "device", n, size, start)?.count;

        // Suffix.
        let mut suffix = FrameSuffix {
            timecode: r.u32("timecode")?,
            timecode_sub: r.u32("timecode sub")?,
            timestamp: r.f64("timestamp")?,
            stamp_camera_mid_exposure: r.u64("mid-exposure stamp")?,
            stamp_data_received: r.u64("data received stamp")?,
            stamp_transmit: r.u64("transmit stamp")?,
            ..FrameSuffix::default()
        };
        if version.has_section_sizes() {
            suffix.precision_timestamp_secs = r.u32("precision timestamp")?;
            suffix.precision_timestamp_frac = r.u32("precision timestamp fraction")?;
        }
        suffix.params = r.i16("frame params")?;
        match r.remaining() {
            0 | 4 => {}
            count => return Err(NatNetError::TrailingBytes { count }),
        }

        Ok(Self {
            version,
            frame_number,
            marker_sets,
            other_markers,
            rigid_bodies,
            skeletons,
            asset_count,
            labeled_markers,
            force_plate_count,
            device_count,
            suffix,
        })
    }

    /// Number of marker sets.
    pub fn marker_set_count(&self) -> usize {
        self.marker_sets.count
    }
    /// Number of other (unlabeled) markers.
    pub fn other_marker_count(&self) -> usize {
        self.other_markers.count
    }
    /// Number of rigid bodies (top level, not those of skeletons).
    pub fn rigid_body_count(&self) -> usize {
        self.rigid_bodies.count
    }
    /// Number of skeletons.
    pub fn skeleton_count(&self) -> usize {
        self.skeletons.count
    }
    /// Number of labeled markers.
    pub fn labeled_marker_count(&self) -> usize {
        self.labeled_markers.count
    }

    /// The marker sets.
    pub fn marker_sets(&self) -> MarkerSets<'a> {
        MarkerSets {
            r: Reader::new(self.marker_sets.bytes),
            left: self.marker_sets.count,
        }
    }
    /// The other (unlabeled) markers.
    pub fn other_markers(&self) -> Points<'a> {
        Points {
            bytes: self.other_markers.bytes,
        }
    }
    /// The rigid bodies (top level).
    pub fn rigid_bodies(&self) -> RigidBodies<'a> {
        RigidBodies {
            bytes: self.rigid_bodies.bytes,
        }
    }
    /// The rigid body with this streaming id, if the frame has it.
    pub fn rigid_body(&self, id: i32) -> Option<RigidBody> {
        self.rigid_bodies().find(|b| b.id == id)
    }
    /// The skeletons.
    pub fn skeletons(&self) -> Skeletons<'a> {
        Skeletons {
            r: Reader::new(self.skeletons.bytes),
            left: self.skeletons.count,
        }
    }
    /// The labeled markers.
    pub fn labeled_markers(&self) -> LabeledMarkers<'a> {
        LabeledMarkers {
            bytes: self.labeled_markers.bytes,
        }
    }
}

/// Iterator over 3-D points (validated bytes).
#[derive(Debug, Clone)]
pub struct Points<'a> {
    bytes: &'a [u8],
}

impl Iterator for Points<'_> {
    type Item = [f32; 3];
    fn next(&mut self) -> Option<[f32; 3]> {
        if self.bytes.len() < POINT_SIZE {
            return None;
        }
        let mut r = Reader::new(&self.bytes[..POINT_SIZE]);
        self.bytes = &self.bytes[POINT_SIZE..];
        r.vec3("point").ok()
    }
}

/// One marker set of a frame.
#[derive(Debug, Clone)]
pub struct MarkerSet<'a> {
    /// Model name.
    pub name: &'a str,
    /// Marker positions.
    pub markers: Points<'a>,
}

/// Iterator over the marker sets of a frame.
pub struct MarkerSets<'a> {
    r: Reader<'a>,
    left: usize,
}

impl<'a> Iterator for MarkerSets<'a> {
    type Item = MarkerSet<'a>;
    fn next(&mut self) -> Option<MarkerSet<'a>> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        let name = self.r.cstr("marker set name").ok()?;
        let n = self.r.count("marker set marker", POINT_SIZE).ok()?;
        let bytes = self.r.take(n * POINT_SIZE, "marker set markers").ok()?;
        Some(MarkerSet {
            name,
            markers: Points { bytes },
        })
    }
}

/// Iterator over rigid bodies (validated bytes).
#[derive(Debug, Clone)]
pub struct RigidBodies<'a> {
    bytes: &'a [u8],
}

impl Iterator for RigidBodies<'_> {
    type Item = RigidBody;
    fn next(&mut self) -> Option<RigidBody> {
        if self.bytes.len() < RIGID_BODY_SIZE {
            return None;
        }
        let mut r = Reader::new(&self.bytes[..RIGID_BODY_SIZE]);
        self.bytes = &self.bytes[RIGID_BODY_SIZE..];
        RigidBody::read(&mut r).ok()
    }
}

/// One skeleton of a frame.
#[derive(Debug, Clone)]
pub struct Skeleton<'a> {
    /// Skeleton id.
    pub id: i32,
    /// Its bones.
    pub rigid_bodies: RigidBodies<'a>,
}

/// Iterator over the skeletons of a frame.
pub struct Skeletons<'a> {
    r: Reader<'a>,
    left: usize,
}

impl<'a> Iterator for Skeletons<'a> {
    type Item = Skeleton<'a>;
    fn next(&mut self) -> Option<Skeleton<'a>> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        let id = self.r.i32("skeleton id").ok()?;
        let n = self.r.count("skeleton rigid body", RIGID_BODY_SIZE).ok()?;
        let bytes = self.r.take(n * RIGID_BODY_SIZE, "skeleton bones").ok()?;
        Some(Skeleton {
            id,
            rigid_bodies: RigidBodies { bytes },
        })
    }
}

/// Iterator over labeled markers (validated bytes).
#[derive(Debug, Clone)]
pub struct LabeledMarkers<'a> {
    bytes: &'a [u8],
}

impl Iterator for LabeledMarkers<'_> {
    type Item = LabeledMarker;
    fn next(&mut self) -> Option<LabeledMarker> {
        if self.bytes.len() < LABELED_MARKER_SIZE {
            return None;
        }
        let mut r = Reader::new(&self.bytes[..LABELED_MARKER_SIZE]);
        self.bytes = &self.bytes[LABELED_MARKER_SIZE..];
        LabeledMarker::read(&mut r).ok()
    }
}

/// Bounded little-endian writer into a caller's buffer.
struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl<'a> Writer<'a> {
    fn new(buf: &'a mut [u8]) -> Self {
        Self { buf, pos: 0 }
    }
    fn bytes(&mut self, b: &[u8]) -> Result<(), NatNetError> {
        if self.buf.len() - self.pos < b.len() {
            return Err(NatNetError::BufferTooSmall {
                have: self.buf.len(),
            });
        }
        self.buf[self.pos..self.pos + b.len()].copy_from_slice(b);
        self.pos += b.len();
        Ok(())
    }
    fn u8(&mut self, v: u8) -> Result<(), NatNetError> {
        self.bytes(&[v])
    }
    fn u16(&mut self, v: u16) -> Result<(), NatNetError> {
        self.bytes(&v.to_le_bytes())
    }
    fn i16(&mut self, v: i16) -> Result<(), NatNetError> {
        self.bytes(&v.to_le_bytes())
    }
    fn i32(&mut self, v: i32) -> Result<(), NatNetError> {
        self.bytes(&v.to_le_bytes())
    }
    fn u32(&mut self, v: u32) -> Result<(), NatNetError> {
        self.bytes(&v.to_le_bytes())
    }
    fn u64(&mut self, v: u64) -> Result<(), NatNetError> {
        self.bytes(&v.to_le_bytes())
    }
    fn f32(&mut self, v: f32) -> Result<(), NatNetError> {
        self.bytes(&v.to_le_bytes())
    }
    fn f64(&mut self, v: f64) -> Result<(), NatNetError> {
        self.bytes(&v.to_le_bytes())
    }
    fn vec3(&mut self, v: [f32; 3]) -> Result<(), NatNetError> {
        for c in v {
            self.f32(c)?;
        }
        Ok(())
    }
    fn count(&mut self, n: usize, what: &'static str) -> Result<(), NatNetError> {
        let n = i32::try_from(n).map_err(|_| NatNetError::TooLarge {
            what,
            detail: "more than i32::MAX items",
        })?;
        self.i32(n)
    }
    /// Writes the count and, for 4.1+, a placeholder size; returns the placeholder's position.
    fn section(
        &mut self,
        version: NatNetVersion,
        n: usize,
        what: &'static str,
    ) -> Result<Option<usize>, NatNetError> {
        self.count(n, what)?;
        if version.has_section_sizes() {
            let at = self.pos;
            self.i32(0)?;
            Ok(Some(at))
        } else {
            Ok(None)
        }
    }
    fn end_section(&mut self, at: Option<usize>) {
        if let Some(at) = at {
            let size = (self.pos - at - 4) as i32;
            self.buf[at..at + 4].copy_from_slice(&size.to_le_bytes());
        }
    }
    /// Writes the header in front of a payload written from offset 4; returns the packet length.
    fn finish(self, id: u16) -> Result<usize, NatNetError> {
        let payload = self.pos - HEADER_SIZE;
        let size = u16::try_from(payload).map_err(|_| NatNetError::TooLarge {
            what: "packet",
            detail: "payload over 65535 bytes",
        })?;
        self.buf[0..2].copy_from_slice(&id.to_le_bytes());
        self.buf[2..4].copy_from_slice(&size.to_le_bytes());
        Ok(self.pos)
    }
}

/// A marker set to write.
#[derive(Debug, Clone, Copy)]
pub struct MarkerSetData<'a> {
    /// Model name (no NUL inside).
    pub name: &'a str,
    /// Marker positions.
    pub markers: &'a [[f32; 3]],
}

/// The content of a frame to write with [`write_frame_of_data`].
#[derive(Debug, Clone, Copy, Default)]
pub struct FrameContent<'a> {
    /// Frame number.
    pub frame_number: i32,
    /// Marker sets.
    pub marker_sets: &'a [MarkerSetData<'a>],
    /// Other (unlabeled) markers.
    pub other_markers: &'a [[f32; 3]],
    /// Rigid bodies.
    pub rigid_bodies: &'a [RigidBody],
    /// Labeled markers.
    pub labeled_markers: &'a [LabeledMarker],
    /// Timecode and timestamps.
    pub suffix: FrameSuffix,
}

/// Writes a whole `NAT_FRAMEOFDATA` datagram (header included) of the given version into `buf`;
/// returns its length. No skeletons, assets, force plates or devices are written.
pub fn write_frame_of_data(
    buf: &mut [u8],
    version: NatNetVersion,
    frame: &FrameContent<'_>,
) -> Result<usize, NatNetError> {
    version.check_supported()?;
    let mut w = Writer::new(buf);
    w.bytes(&[0; HEADER_SIZE])?;
    w.i32(frame.frame_number)?;

    let at = w.section(version, frame.marker_sets.len(), "marker sets")?;
    for set in frame.marker_sets {
        if set.name.as_bytes().contains(&0) {
            return Err(NatNetError::TooLarge {
                what: "marker set name",
                detail: "contains a NUL byte",
            });
        }
        w.bytes(set.name.as_bytes())?;
        w.u8(0)?;
        w.count(set.markers.len(), "markers")?;
        for m in set.markers {
            w.vec3(*m)?;
        }
    }
    w.end_section(at);

    let at = w.section(version, frame.other_markers.len(), "other markers")?;
    for m in frame.other_markers {
        w.vec3(*m)?;
    }
    w.end_section(at);

    let at = w.section(version, frame.rigid_bodies.len(), "rigid bodies")?;
    for b in frame.rigid_bodies {
        b.write(&mut w)?;
    }
    w.end_section(at);

    let at = w.section(version, 0, "skeletons")?;
    w.end_section(at);
    if version.has_section_sizes() {
        let at = w.section(version, 0, "assets")?;
        w.end_section(at);
    }

    let at = w.section(version, frame.labeled_markers.len(), "labeled markers")?;
    for m in frame.labeled_markers {
        w.i32(m.id)?;
        w.vec3(m.position)?;
        w.f32(m.size)?;
        w.i16(m.params)?;
        w.f32(m.residual)?;
    }
    w.end_section(at);

    let at = w.section(version, 0, "force plates")?;
    w.end_section(at);
    let at = w.section(version, 0, "devices")?;
    w.end_section(at);

    let s = &frame.suffix;
    w.u32(s.timecode)?;
    w.u32(s.timecode_sub)?;
    w.f64(s.timestamp)?;
    w.u64(s.stamp_camera_mid_exposure)?;
    w.u64(s.stamp_data_received)?;
    w.u64(s.stamp_transmit)?;
    if version.has_section_sizes() {
        w.u32(s.precision_timestamp_secs)?;
        w.u32(s.precision_timestamp_frac)?;
    }
    w.i16(s.params)?;
    w.i32(0)?; // end-of-data tag, as Motive sends it
    w.finish(NAT_FRAMEOFDATA)
}

/// A client's `NAT_CONNECT` request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConnectRequest {
    /// The stream version the client asks for, if it said (NatNet 4 clients do).
    pub requested_version: Option<NatNetVersion>,
}

impl ConnectRequest {
    /// Parses a `NAT_CONNECT` payload. Older clients send a bare "Ping"; NatNet 4 clients put
    /// the requested version at bytes 265..269. A zero version means "server's choice".
    pub fn parse_payload(payload: &[u8]) -> Self {
        let requested_version = payload.get(265..269).and_then(|b| {
            let v = NatNetVersion::from_bytes([b[0], b[1], b[2], b[3]]);
            (v.major != 0).then_some(v)
        });
        Self { requested_version }
    }
}

/// Writes a `NAT_CONNECT` datagram asking for `version` (as the NatNet 4 SDK client does).
pub fn write_connect(buf: &mut [u8], version: NatNetVersion) -> Result<usize, NatNetError> {
    let mut w = Writer::new(buf);
    w.bytes(&[0; HEADER_SIZE])?;
    let mut payload = [0u8; CONNECT_PAYLOAD];
    payload[..4].copy_from_slice(b"Ping");
    payload[265..269].copy_from_slice(&version.to_bytes());
    w.bytes(&payload)?;
    w.finish(NAT_CONNECT)
}

/// Writes a datagram with an empty payload (`NAT_KEEPALIVE`, `NAT_DISCONNECT`, ...).
pub fn write_empty(buf: &mut [u8], id: u16) -> Result<usize, NatNetError> {
    let mut w = Writer::new(buf);
    w.bytes(&[0; HEADER_SIZE])?;
    w.finish(id)
}

/// The server description of `NAT_SERVERINFO`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServerInfo<'a> {
    /// Server application name.
    pub app_name: &'a str,
    /// Server application version.
    pub app_version: [u8; 4],
    /// Stream version the server will send.
    pub natnet_version: NatNetVersion,
    /// Frequency of the high-resolution clock of the frame stamps (Hz).
    pub high_res_clock_frequency: u64,
    /// Data port of the server.
    pub data_port: u16,
    /// Whether the server streams multicast.
    pub multicast: bool,
    /// The multicast group.
    pub multicast_group: [u8; 4],
}

impl<'a> ServerInfo<'a> {
    /// Parses a `NAT_SERVERINFO` payload. The fields after the NatNet version (clock frequency,
    /// connection info) are optional, as older servers omit them.
    pub fn parse_payload(payload: &'a [u8]) -> Result<Self, NatNetError> {
        let mut r = Reader::new(payload);
        let name = r.take(256, "server name")?;
        let n = name.iter().position(|&b| b == 0).unwrap_or(256);
        let app_name = std::str::from_utf8(&name[..n]).map_err(|_| NatNetError::BadString {
            what: "server name",
        })?;
        let app_version = r.array::<4>("server version")?;
        let natnet_version = NatNetVersion::from_bytes(r.array::<4>("NatNet version")?);
        let mut info = Self {
            app_name,
            app_version,
            natnet_version,
            high_res_clock_frequency: 0,
            data_port: 0,
            multicast: false,
            multicast_group: [0; 4],
        };
        if r.remaining() >= 15 {
            info.high_res_clock_frequency = r.u64("clock frequency")?;
            info.data_port = r.u16("data port")?;
            info.multicast = r.u8("multicast flag")? != 0;
            info.multicast_group = r.array::<4>("multicast group")?;
        }
        Ok(info)
    }
}

/// Writes a `NAT_SERVERINFO` datagram.
pub fn write_server_info(buf: &mut [u8], info: &ServerInfo<'_>) -> Result<usize, NatNetError> {
    let mut w = Writer::new(buf);
    w.bytes(&[0; HEADER_SIZE])?;
    let mut name = [0u8; 256];
    let b = info.app_name.as_bytes();
    if b.len() > 255 {
        return Err(NatNetError::TooLarge {
            what: "server name",
            detail: "over 255 bytes",
        });
    }
    name[..b.len()].copy_from_slice(b);
    w.bytes(&name)?;
    w.bytes(&info.app_version)?;
    w.bytes(&info.natnet_version.to_bytes())?;
    w.u64(info.high_res_clock_frequency)?;
    w.u16(info.data_port)?;
    w.u8(info.multicast as u8)?;
    w.bytes(&info.multicast_group)?;
    w.finish(NAT_SERVERINFO)
}

/// Which axis is up in the streamed NatNet data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UpAxis {
    /// Motive's default: Y up. Mapped to the project's Z-up world by `Rx(+90 deg)`.
    #[default]
    Y,
    /// Z up: the stream is already in the project's world axes.
    Z,
}

impl std::str::FromStr for UpAxis {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "y" | "Y" => Ok(Self::Y),
            "z" | "Z" => Ok(Self::Z),
            _ => Err(format!("up axis must be y or z, got {s:?}")),
        }
    }
}

const SQRT_HALF: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// Hamilton product of `(w, x, y, z)` quaternions.
fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

impl UpAxis {
    /// Streamed position and `(x, y, z, w)` quaternion to world position and `(w, x, y, z)`.
    pub fn to_world(self, position: [f32; 3], q_xyzw: [f32; 4]) -> ([f64; 3], [f64; 4]) {
        let p = position.map(f64::from);
        let q = [q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2]].map(f64::from);
        match self {
            Self::Z => (p, q),
            Self::Y => (
                [p[0], -p[2], p[1]],
                quat_mul([SQRT_HALF, SQRT_HALF, 0.0, 0.0], q),
            ),
        }
    }

    /// World position and `(w, x, y, z)` quaternion to streamed position and `(x, y, z, w)`.
    pub fn from_world(self, p: [f64; 3], q_wxyz: [f64; 4]) -> ([f32; 3], [f32; 4]) {
        let (p, q) = match self {
            Self::Z => (p, q_wxyz),
            Self::Y => (
                [p[0], p[2], -p[1]],
                quat_mul([SQRT_HALF, -SQRT_HALF, 0.0, 0.0], q_wxyz),
            ),
        };
        (
            p.map(|v| v as f32),
            [q[1] as f32, q[2] as f32, q[3] as f32, q[0] as f32],
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(id: i32) -> RigidBody {
        RigidBody {
            id,
            position: [0.1, 1.6, -0.2],
            orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            mean_error: 1e-4,
            params: 1,
        }
    }

    fn sample(buf: &mut [u8], version: NatNetVersion) -> usize {
        let bodies = [body(1), body(7)];
        let markers = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]];
        let sets = [MarkerSetData {
            name: "harpoon",
            markers: &markers,
        }];
        let frame = FrameContent {
            frame_number: 42,
            marker_sets: &sets,
            other_markers: &markers[..1],
            rigid_bodies: &bodies,
            labeled_markers: &[LabeledMarker {
                id: 3,
                position: [0.5, 0.5, 0.5],
                size: 0.01,
                params: 4,
                residual: 1e-4,
            }],
            suffix: FrameSuffix {
                timestamp: 1.25,
                stamp_transmit: 99,
                params: 2,
                ..FrameSuffix::default()
            },
        };
        write_frame_of_data(buf, version, &frame).unwrap()
    }

    #[test]
    fn frame_round_trips_in_each_version() {
        for v in [
            NatNetVersion::V3_1,
            NatNetVersion::V4_0,
            NatNetVersion::V4_1,
        ] {
            let mut buf = [0u8; 2048];
            let n = sample(&mut buf, v);
            let f = FrameOfData::parse_datagram(&buf[..n], v).unwrap();
            assert_eq!(f.frame_number, 42);
            assert_eq!(f.rigid_body_count(), 2);
            assert_eq!(f.rigid_body(7), Some(body(7)));
            assert!(f.rigid_body(7).unwrap().tracking_valid());
            assert_eq!(f.rigid_body(3), None);
            let set = f.marker_sets().next().unwrap();
            assert_eq!(set.name, "harpoon");
            assert_eq!(set.markers.count(), 2);
            assert_eq!(f.other_markers().count(), 1);
            assert_eq!(f.labeled_markers().next().unwrap().id, 3);
            assert_eq!(f.suffix.timestamp, 1.25);
            assert_eq!(f.suffix.stamp_transmit, 99);
            assert_eq!(f.suffix.params, 2);
        }
    }

    #[test]
    fn every_truncation_is_rejected() {
        let v = NatNetVersion::V4_1;
        let mut buf = [0u8; 2048];
        let n = sample(&mut buf, v);
        for cut in 0..n {
            let mut short = buf[..cut].to_vec();
            // Keep the header consistent so the body parser sees the truncation.
            if cut >= 4 {
                let size = (cut - 4) as u16;
                short[2..4].copy_from_slice(&size.to_le_bytes());
            }
            // The only valid truncation is dropping the 4-byte end-of-data tag.
            if cut == n - 4 {
                assert!(FrameOfData::parse_datagram(&short, v).is_ok());
            } else {
                assert!(FrameOfData::parse_datagram(&short, v).is_err(), "cut {cut}");
            }
        }
    }

    #[test]
    fn wrong_version_or_section_size_is_rejected() {
        let mut buf = [0u8; 2048];
        let n = sample(&mut buf, NatNetVersion::V4_1);
        assert!(FrameOfData::parse_datagram(&buf[..n], NatNetVersion::V3_1).is_err());
        // Corrupt the marker-set byte count (after frame number and count).
        buf[4 + 8] ^= 0x01;
        assert!(matches!(
            FrameOfData::parse_datagram(&buf[..n], NatNetVersion::V4_1),
            Err(NatNetError::SectionSize { .. })
        ));
        assert!(matches!(
            FrameOfData::parse_payload(&[0; 64], NatNetVersion::new(2, 9, 0, 0)),
            Err(NatNetError::UnsupportedVersion { .. })
        ));
    }

    #[test]
    fn huge_count_is_rejected_without_looping() {
        let mut payload = [0u8; 16];
        payload[4..8].copy_from_slice(&i32::MAX.to_le_bytes());
        assert!(matches!(
            FrameOfData::parse_payload(&payload, NatNetVersion::V3_1),
            Err(NatNetError::CountTooLarge { .. })
        ));
        payload[4..8].copy_from_slice(&(-1i32).to_le_bytes());
        assert!(matches!(
            FrameOfData::parse_payload(&payload, NatNetVersion::V3_1),
            Err(NatNetError::NegativeCount { .. })
        ));
    }

    #[test]
    fn handshake_round_trips() {
        let mut buf = [0u8; 512];
        let n = write_connect(&mut buf, NatNetVersion::V4_1).unwrap();
        let (id, payload) = parse_header(&buf[..n]).unwrap();
        assert_eq!(id, NAT_CONNECT);
        assert_eq!(
            ConnectRequest::parse_payload(payload).requested_version,
            Some(NatNetVersion::V4_1)
        );
        assert_eq!(
            ConnectRequest::parse_payload(b"Ping\0").requested_version,
            None
        );
        let info = ServerInfo {
            app_name: "harpoon-emu",
            app_version: [1, 0, 0, 0],
            natnet_version: NatNetVersion::V3_1,
            high_res_clock_frequency: 1_000_000,
            data_port: 1511,
            multicast: false,
            multicast_group: DEFAULT_MULTICAST_GROUP,
        };
        let n = write_server_info(&mut buf, &info).unwrap();
        let (id, payload) = parse_header(&buf[..n]).unwrap();
        assert_eq!(id, NAT_SERVERINFO);
        assert_eq!(payload.len(), SERVER_INFO_PAYLOAD);
        assert_eq!(ServerInfo::parse_payload(payload).unwrap(), info);
    }

    #[test]
    fn y_up_mapping_is_a_rotation_about_x() {
        // A point 1.6 m above the floor: Motive (0, 1.6, 0) is world (0, 0, 1.6).
        let (p, q) = UpAxis::Y.to_world([0.0, 1.6, 0.5], [0.0, 0.0, 0.0, 1.0]);
        assert!((p[2] - 1.6).abs() < 1e-6 && (p[1] + 0.5).abs() < 1e-6);
        // The identity body attitude in Motive's frame is the rotation Rx(90) in the world.
        assert!((q[0] - SQRT_HALF).abs() < 1e-6 && (q[1] - SQRT_HALF).abs() < 1e-6);
        let q_world = [0.9, 0.1, -0.3, 0.2];
        let norm = q_world.iter().map(|v: &f64| v * v).sum::<f64>().sqrt();
        let q_world = q_world.map(|v| v / norm);
        let (pm, qm) = UpAxis::Y.from_world([0.3, -0.2, 1.6], q_world);
        let (p, q) = UpAxis::Y.to_world(pm, qm);
        for i in 0..3 {
            assert!((p[i] - [0.3, -0.2, 1.6][i]).abs() < 1e-6);
        }
        for i in 0..4 {
            assert!((q[i] - q_world[i]).abs() < 1e-6);
        }
    }
}
