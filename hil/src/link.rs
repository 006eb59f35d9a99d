//! The robot link: the versioned binary UDP frame between the host and the robot (DESIGN
//! section 9). The byte layout is documented in `hil/PROTOCOL.md`.
//!
//! ```text
//! offset size field
//! 0      4    magic "HRPN"
//! 4      1    version (1)
//! 5      1    type
//! 6      2    payload length n (u16 LE)
//! 8      4    sequence number (u32 LE), per sender, +1 per frame
//! 12     8    timestamp (u64 LE), sender's monotonic clock, microseconds
//! 20     n    payload
//! 20+n   4    CRC-32 (IEEE, u32 LE) of bytes 0 .. 20+n
//! ```

use thiserror::Error;

/// The 4 magic bytes that open every frame.
pub const MAGIC: [u8; 4] = *b"HRPN";
/// The link protocol version this crate speaks.
pub const VERSION: u8 = 1;
/// Header bytes (magic to timestamp).
pub const HEADER_SIZE: usize = 20;
/// CRC bytes.
pub const CRC_SIZE: usize = 4;
/// Largest payload of any message.
pub const MAX_PAYLOAD: usize = 40;
/// Largest frame.
pub const MAX_FRAME: usize = HEADER_SIZE + MAX_PAYLOAD + CRC_SIZE;

/// Why the motor was stopped (payload of a `Stop` frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum StopReason {
    /// The session ended normally.
    Done = 0,
    /// The operator asked (Ctrl-C, stop button).
    Operator = 1,
    /// Motion capture stale or missing.
    MocapStale = 2,
    /// The robot link failed (status frames missing).
    LinkLost = 3,
    /// Any other abort.
    Abort = 4,
}

impl StopReason {
    fn from_u8(b: u8) -> Option<Self> {
        Some(match b {
            0 => Self::Done,
            1 => Self::Operator,
            2 => Self::MocapStale,
            3 => Self::LinkLost,
            4 => Self::Abort,
            _ => return None,
        })
    }
}

/// Robot state as reported in status frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum RobotState {
    /// Powered, motor off, held by the releaser.
    #[default]
    Idle = 0,
    /// Armed: motor enabled, still held.
    Armed = 1,
    /// Released and flying; motor follows commands.
    Flying = 2,
    /// Motor stopped (by a stop frame or the watchdog); needs a new arm.
    Stopped = 3,
}

impl RobotState {
    fn from_u8(b: u8) -> Option<Self> {
        Some(match b {
            0 => Self::Idle,
            1 => Self::Armed,
            2 => Self::Flying,
            3 => Self::Stopped,
            _ => return None,
        })
    }
}

/// Status flags bits.
pub mod status_flags {
    /// The releaser has let go.
    pub const RELEASED: u8 = 1 << 0;
    /// The landing gear was fired.
    pub const GEAR_FIRED: u8 = 1 << 1;
    /// The robot-side watchdog stopped the motor.
    pub const WATCHDOG_TRIPPED: u8 = 1 << 2;
    /// The motor is stopped (command forced to zero).
    pub const MOTOR_STOPPED: u8 = 1 << 3;
}

/// A status frame from the robot.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotStatus {
    /// State machine state.
    pub state: RobotState,
    /// [`status_flags`] bits.
    pub flags: u8,
    /// Sequence number of the last host frame the robot accepted.
    pub last_accepted_seq: u32,
    /// Joint angle (rad).
    pub theta: f32,
    /// Joint rate (rad/s).
    pub theta_dot: f32,
    /// Motor torque about the joint axis (N m).
    pub tau: f32,
    /// Host frames accepted.
    pub rx_accepted: u32,
    /// Host frames rejected (bad CRC, malformed, duplicate, out of order).
    pub rx_rejected: u32,
}

/// One message of the link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// Host to robot: joint rate command (rad/s, body frame; a revolute joint uses the axis
    /// component).
    Command {
        /// Commanded relative rate.
        omega_cmd: [f32; 3],
    },
    /// Host to robot: enable the motor.
    Arm,
    /// Host to robot: open the releaser.
    Release,
    /// Host to robot: fire the landing gear.
    Fire,
    /// Host to robot: stop the motor.
    Stop {
        /// Why.
        reason: StopReason,
    },
    /// Host to robot: keep the watchdog fed without a new command.
    Heartbeat,
    /// Host to robot: asks for a [`Message::Pong`] at once (link round trip and clock offset,
    /// `harpoon-bench preflight`); feeds the watchdog like any accepted frame.
    Ping,
    /// Robot to host: status.
    Status(RobotStatus),
    /// Robot to host: the answer to a ping, stamped with the robot's clock.
    Pong {
        /// The ping's sequence number.
        ping_seq: u32,
        /// The ping's timestamp (the host's clock, µs), echoed.
        ping_timestamp_us: u64,
    },
}

impl Message {
    /// The frame type byte.
    pub fn type_byte(&self) -> u8 {
        match self {
            Self::Command { .. } => 0x01,
            Self::Arm => 0x02,
            Self::Release => 0x03,
            Self::Fire => 0x04,
            Self::Stop { .. } => 0x05,
            Self::Heartbeat => 0x06,
            Self::Ping => 0x07,
            Self::Status(_) => 0x81,
            Self::Pong { .. } => 0x82,
        }
    }

    /// A short name for logs.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Command { .. } => "command",
            Self::Arm => "arm",
            Self::Release => "release",
            Self::Fire => "fire",
            Self::Stop { .. } => "stop",
            Self::Heartbeat => "heartbeat",
            Self::Ping => "ping",
            Self::Status(_) => "status",
            Self::Pong { .. } => "pong",
        }
    }
}

/// One frame: sequence number, timestamp and message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkFrame {
    /// Sender's sequence number.
    pub seq: u32,
    /// Sender's monotonic clock (µs).
    pub timestamp_us: u64,
    /// The message.
    pub message: Message,
}

/// What was wrong with a received link frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum LinkError {
    /// Fewer bytes than a header and CRC.
    #[error("link frame too short ({len} bytes, at least {min}); drop it")]
    Short {
        /// Bytes received.
        len: usize,
        /// Minimum frame size.
        min: usize,
    },
    /// Not starting with "HRPN".
    #[error("link frame has a bad magic; not a Harpoon frame")]
    BadMagic,
    /// Another protocol version.
    #[error(
        "link frame version {0} is not supported (this side speaks {VERSION}); update both ends"
    )]
    UnsupportedVersion(u8),
    /// The header's payload length disagrees with the datagram.
    #[error("link frame says {declared} payload bytes but carries {actual}")]
    LengthMismatch {
        /// Declared payload length.
        declared: usize,
        /// Actual payload bytes.
        actual: usize,
    },
    /// CRC mismatch: corrupted in transit.
    #[error("link frame CRC mismatch (computed {computed:#010x}, frame says {received:#010x}): corrupted, dropped")]
    BadCrc {
        /// CRC of the bytes received.
        computed: u32,
        /// CRC in the frame.
        received: u32,
    },
    /// Unknown type byte.
    #[error("link frame type {0:#04x} is unknown")]
    UnknownType(u8),
    /// The payload does not fit its type (size or values).
    #[error("link frame payload is invalid for its type: {0}")]
    BadPayload(&'static str),
    /// Output buffer too small (encoder).
    #[error("link frame needs {need} bytes, buffer has {have}")]
    BufferTooSmall {
        /// Bytes needed.
        need: usize,
        /// Buffer size.
        have: usize,
    },
}

fn f32_at(p: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([p[at], p[at + 1], p[at + 2], p[at + 3]])
}
fn u32_at(p: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([p[at], p[at + 1], p[at + 2], p[at + 3]])
}
fn u64_at(p: &[u8], at: usize) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&p[at..at + 8]);
    u64::from_le_bytes(b)
}

impl LinkFrame {
    /// Encodes into `buf`; returns the frame length.
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, LinkError> {
        let mut payload = [0u8; MAX_PAYLOAD];
        let n = match &self.message {
            Message::Command { omega_cmd } => {
                for (i, c) in omega_cmd.iter().enumerate() {
                    payload[4 * i..4 * i + 4].copy_from_slice(&c.to_le_bytes());
                }
                12
            }
            Message::Arm
            | Message::Release
            | Message::Fire
            | Message::Heartbeat
            | Message::Ping => 0,
            Message::Stop { reason } => {
                payload[0] = *reason as u8;
                1
            }
            Message::Status(s) => {
                payload[0] = s.state as u8;
                payload[1] = s.flags;
                payload[4..8].copy_from_slice(&s.last_accepted_seq.to_le_bytes());
                payload[8..12].copy_from_slice(&s.theta.to_le_bytes());
                payload[12..16].copy_from_slice(&s.theta_dot.to_le_bytes());
                payload[16..20].copy_from_slice(&s.tau.to_le_bytes());
                payload[20..24].copy_from_slice(&s.rx_accepted.to_le_bytes());
                payload[24..28].copy_from_slice(&s.rx_rejected.to_le_bytes());
                28
            }
            Message::Pong {
                ping_seq,
                ping_timestamp_us,
            } => {
                payload[0..4].copy_from_slice(&ping_seq.to_le_bytes());
                payload[4..12].copy_from_slice(&ping_timestamp_us.to_le_bytes());
                12
            }
        };
        let len = HEADER_SIZE + n + CRC_SIZE;
        if buf.len() < len {
            return Err(LinkError::BufferTooSmall {
                need: len,
                have: buf.len(),
            });
        }
        buf[0..4].copy_from_slice(&MAGIC);
        buf[4] = VERSION;
        buf[5] = self.message.type_byte();
        buf[6..8].copy_from_slice(&(n as u16).to_le_bytes());
        buf[8..12].copy_from_slice(&self.seq.to_le_bytes());
        buf[12..20].copy_from_slice(&self.timestamp_us.to_le_bytes());
        buf[HEADER_SIZE..HEADER_SIZE + n].copy_from_slice(&payload[..n]);
        let crc = crc32fast::hash(&buf[..HEADER_SIZE + n]);
        buf[HEADER_SIZE + n..len].copy_from_slice(&crc.to_le_bytes());
        Ok(len)
    }

    /// Decodes one datagram. Checks, in order: size, magic, version, length, CRC, type and
    /// payload (sizes; command rates must be finite).
    pub fn decode(buf: &[u8]) -> Result<Self, LinkError> {
        let min = HEADER_SIZE + CRC_SIZE;
        if buf.len() < min {
            return Err(LinkError::Short {
                len: buf.len(),
                min,
            });
        }
        if buf[0..4] != MAGIC {
            return Err(LinkError::BadMagic);
        }
        if buf[4] != VERSION {
            return Err(LinkError::UnsupportedVersion(buf[4]));
        }
        let declared = u16::from_le_bytes([buf[6], buf[7]]) as usize;
        let actual = buf.len() - min;
        if declared != actual {
            return Err(LinkError::LengthMismatch { declared, actual });
        }
        let body = HEADER_SIZE + declared;
        let computed = crc32fast::hash(&buf[..body]);
        let received = u32_at(buf, body);
        if computed != received {
            return Err(LinkError::BadCrc { computed, received });
        }
        let seq = u32_at(buf, 8);
        let timestamp_us = u64_at(buf, 12);
        let p = &buf[HEADER_SIZE..body];
        let need = |n: usize| {
            if p.len() == n {
                Ok(())
            } else {
                Err(LinkError::BadPayload("wrong payload length for the type"))
            }
        };
        let message = match buf[5] {
            0x01 => {
                need(12)?;
                let omega_cmd = [f32_at(p, 0), f32_at(p, 4), f32_at(p, 8)];
                if !omega_cmd.iter().all(|v| v.is_finite()) {
                    return Err(LinkError::BadPayload("command rate is not finite"));
                }
                Message::Command { omega_cmd }
            }
            0x02 => need(0).map(|_| Message::Arm)?,
            0x03 => need(0).map(|_| Message::Release)?,
            0x04 => need(0).map(|_| Message::Fire)?,
            0x05 => {
                need(1)?;
                let reason = StopReason::from_u8(p[0])
                    .ok_or(LinkError::BadPayload("unknown stop reason"))?;
                Message::Stop { reason }
            }
            0x06 => need(0).map(|_| Message::Heartbeat)?,
            0x07 => need(0).map(|_| Message::Ping)?,
            0x82 => {
                need(12)?;
                Message::Pong {
                    ping_seq: u32_at(p, 0),
                    ping_timestamp_us: u64_at(p, 4),
                }
            }
            0x81 => {
                need(28)?;
                let state = RobotState::from_u8(p[0])
                    .ok_or(LinkError::BadPayload("unknown robot state"))?;
                Message::Status(RobotStatus {
                    state,
                    flags: p[1],
                    last_accepted_seq: u32_at(p, 4),
                    theta: f32_at(p, 8),
                    theta_dot: f32_at(p, 12),
                    tau: f32_at(p, 16),
                    rx_accepted: u32_at(p, 20),
                    rx_rejected: u32_at(p, 24),
                })
            }
            t => return Err(LinkError::UnknownType(t)),
        };
        Ok(Self {
            seq,
            timestamp_us,
            message,
        })
    }
}

/// Why the receive filter dropped a datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum Rejection {
    /// The frame did not decode (CRC, magic, size, ...).
    #[error("undecodable frame: {0}")]
    Malformed(#[from] LinkError),
    /// Same sequence number as the last accepted frame.
    #[error("duplicate frame (sequence {seq})")]
    Duplicate {
        /// Its sequence number.
        seq: u32,
    },
    /// Older than the last accepted frame.
    #[error("out-of-order frame (sequence {seq}, last accepted {last})")]
    OutOfOrder {
        /// Its sequence number.
        seq: u32,
        /// Last accepted sequence number.
        last: u32,
    },
}

/// Counters of a [`ReceiveFilter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct FilterCounts {
    /// Datagrams seen.
    pub received: u64,
    /// Frames accepted.
    pub accepted: u64,
    /// Dropped for a CRC mismatch.
    pub bad_crc: u64,
    /// Dropped as otherwise undecodable.
    pub malformed: u64,
    /// Dropped as duplicates.
    pub duplicate: u64,
    /// Dropped as out of order.
    pub out_of_order: u64,
}

impl FilterCounts {
    /// All rejected datagrams.
    pub fn rejected(&self) -> u64 {
        self.bad_crc + self.malformed + self.duplicate + self.out_of_order
    }
}

/// Receiver-side filter: decodes, and accepts only frames whose sequence number is newer than
/// the last accepted one (serial-number arithmetic, so wrap-around at 2^32 is fine). Every
/// rejection is counted by kind.
#[derive(Debug, Clone, Default)]
pub struct ReceiveFilter {
    last: Option<u32>,
    counts: FilterCounts,
}

impl ReceiveFilter {
    /// A filter that accepts any first frame.
    pub fn new() -> Self {
        Self::default()
    }

    /// The counters so far.
    pub fn counts(&self) -> FilterCounts {
        self.counts
    }

    /// The last accepted sequence number.
    pub fn last_accepted(&self) -> Option<u32> {
        self.last
    }

    /// Forgets the last sequence number (a new peer session); counters are kept.
    pub fn reset_sequence(&mut self) {
        self.last = None;
    }

    /// Decodes and filters one datagram.
    pub fn accept(&mut self, datagram: &[u8]) -> Result<LinkFrame, Rejection> {
        self.counts.received += 1;
        let frame = match LinkFrame::decode(datagram) {
            Ok(f) => f,
            Err(e) => {
                match e {
                    LinkError::BadCrc { .. } => self.counts.bad_crc += 1,
                    _ => self.counts.malformed += 1,
                }
                return Err(Rejection::Malformed(e));
            }
        };
        if let Some(last) = self.last {
            let ahead = frame.seq.wrapping_sub(last) as i32;
            if ahead == 0 {
                self.counts.duplicate += 1;
                return Err(Rejection::Duplicate { seq: frame.seq });
            }
            if ahead < 0 {
                self.counts.out_of_order += 1;
                return Err(Rejection::OutOfOrder {
                    seq: frame.seq,
                    last,
                });
            }
        }
        self.last = Some(frame.seq);
        self.counts.accepted += 1;
        Ok(frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(seq: u32, message: Message) -> LinkFrame {
        LinkFrame {
            seq,
            timestamp_us: 123_456,
            message,
        }
    }

    fn encode(f: &LinkFrame) -> Vec<u8> {
        let mut buf = [0u8; MAX_FRAME];
        let n = f.encode(&mut buf).unwrap();
        buf[..n].to_vec()
    }

    #[test]
    fn every_message_round_trips() {
        let msgs = [
            Message::Command {
                omega_cmd: [0.0, -42.5, 1.0],
            },
            Message::Arm,
            Message::Release,
            Message::Fire,
            Message::Stop {
                reason: StopReason::MocapStale,
            },
            Message::Heartbeat,
            Message::Status(RobotStatus {
                state: RobotState::Flying,
                flags: status_flags::RELEASED | status_flags::GEAR_FIRED,
                last_accepted_seq: 9,
                theta: 1.5,
                theta_dot: -3.0,
                tau: 1e-3,
                rx_accepted: 10,
                rx_rejected: 2,
            }),
        ];
        for (i, m) in msgs.into_iter().enumerate() {
            let f = frame(i as u32, m);
            assert_eq!(LinkFrame::decode(&encode(&f)), Ok(f));
        }
    }

    #[test]
    fn command_layout_is_as_documented() {
        let b = encode(&frame(
            0x0102_0304,
            Message::Command {
                omega_cmd: [1.0, 2.0, 3.0],
            },
        ));
        assert_eq!(b.len(), 36);
        assert_eq!(&b[0..4], b"HRPN");
        assert_eq!(b[4], 1);
        assert_eq!(b[5], 0x01);
        assert_eq!(&b[6..8], &[12, 0]);
        assert_eq!(&b[8..12], &[4, 3, 2, 1]);
        assert_eq!(&b[20..24], &1.0f32.to_le_bytes());
        assert_eq!(&b[32..36], &crc32fast::hash(&b[..32]).to_le_bytes());
    }

    #[test]
    fn every_single_bit_flip_is_rejected() {
        let b = encode(&frame(5, Message::Fire));
        for i in 0..b.len() * 8 {
            let mut c = b.clone();
            c[i / 8] ^= 1 << (i % 8);
            assert!(LinkFrame::decode(&c).is_err(), "bit {i}");
        }
    }

    #[test]
    fn filter_rejects_duplicates_and_old_frames_and_counts_them() {
        let mut f = ReceiveFilter::new();
        assert!(f.accept(&encode(&frame(1, Message::Arm))).is_ok());
        assert!(matches!(
            f.accept(&encode(&frame(1, Message::Arm))),
            Err(Rejection::Duplicate { seq: 1 })
        ));
        assert!(f.accept(&encode(&frame(3, Message::Heartbeat))).is_ok());
        assert!(matches!(
            f.accept(&encode(&frame(2, Message::Heartbeat))),
            Err(Rejection::OutOfOrder { seq: 2, last: 3 })
        ));
        let mut bad = encode(&frame(4, Message::Heartbeat));
        bad[10] ^= 0xff;
        assert!(f.accept(&bad).is_err());
        assert!(f.accept(&[1, 2, 3]).is_err());
        // Wrap-around is newer.
        let mut w = ReceiveFilter::new();
        assert!(w.accept(&encode(&frame(u32::MAX, Message::Arm))).is_ok());
        assert!(w.accept(&encode(&frame(0, Message::Arm))).is_ok());
        let c = f.counts();
        assert_eq!(
            (
                c.received,
                c.accepted,
                c.duplicate,
                c.out_of_order,
                c.bad_crc,
                c.malformed
            ),
            (6, 2, 1, 1, 1, 1)
        );
    }
}
