//! Harpoon hardware in the loop (DESIGN section 9).
//!
//! - [`natnet`]: NatNet (OptiTrack Motive) packets, a bounded allocation-free frame parser and a
//!   writer, the connect handshake and the Y-up/Z-up axis mapping.
//! - [`link`]: the robot's versioned UDP frame (CRC-32, sequence numbers) and the receive filter.
//! - [`faults`]: loss, delay, jitter, corruption, duplication and reordering of datagrams.
//! - [`emu`]: the Harpoon emulator, the plant model in real time behind both protocols.
//! - [`firmware`]: the robot's side of the link in C (`hil/firmware`), called from Rust (the
//!   emulator's C robot side); the crate's one FFI module.
//! - [`preflight`]: the pre-flight check (motion capture, rigid body, release attitude, robot
//!   link round trip, status, clock) before a release.
//! - [`plant_unit`]: the session behind the plant FMU's variable names, for the bench's unit.
//! - [`session`]: the host-side HIL session (NatNet client and robot link sender, safety
//!   watchdog, timing statistics, CSV session log).
//!
//! Everything binds 127.0.0.1 in tests; addresses are the caller's choice otherwise.

pub mod emu;
pub mod faults;
pub mod firmware;
pub mod link;
pub mod natnet;
pub mod plant_unit;
pub mod preflight;
pub mod session;
pub mod stats;
