//! The robot link's shared test vectors, `hil/firmware/vectors.txt` (format in its header and in
//! `hil/firmware/README.md`), on the Rust side: every frame vector decoded by
//! [`LinkFrame::decode`] (fields or error kind) and re-encoded by [`LinkFrame::encode`] to the
//! same bytes; every filter sequence fed through a fresh [`ReceiveFilter`] (verdict per datagram,
//! counts at the end). The same file is checked by the C side (`tests/firmware.rs`).
//!
//! The file is generated from this implementation by [`generate`]: `HARPOON_BLESS=1 cargo test
//! -p harpoon-hil --test link_vectors` rewrites it; without it, a file that differs from what
//! the generator makes fails the test (the vectors must change on purpose, not by drift).

use harpoon_hil::link::{
    status_flags, LinkError, LinkFrame, Message, ReceiveFilter, Rejection, RobotState, RobotStatus,
    StopReason, MAX_FRAME,
};
use std::fmt::Write as _;
use std::path::PathBuf;

fn vectors_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("firmware/vectors.txt")
}

fn hex(b: &[u8]) -> String {
    if b.is_empty() {
        return "-".into();
    }
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex(s: &str) -> Vec<u8> {
    if s == "-" {
        return Vec::new();
    }
    assert!(s.len().is_multiple_of(2), "odd hex {s}");
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
        .collect()
}

fn encode(seq: u32, timestamp_us: u64, message: Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME];
    let n = LinkFrame {
        seq,
        timestamp_us,
        message,
    }
    .encode(&mut buf)
    .expect("encodes");
    buf[..n].to_vec()
}

/// Recomputes the CRC of a (possibly edited) frame so that only the edit is wrong.
fn recrc(mut b: Vec<u8>) -> Vec<u8> {
    let body = b.len() - 4;
    let crc = crc32fast::hash(&b[..body]);
    b[body..].copy_from_slice(&crc.to_le_bytes());
    b
}

fn error_name(e: &LinkError) -> &'static str {
    match e {
        LinkError::Short { .. } => "short",
        LinkError::BadMagic => "bad_magic",
        LinkError::UnsupportedVersion(_) => "version",
        LinkError::LengthMismatch { .. } => "length",
        LinkError::BadCrc { .. } => "bad_crc",
        LinkError::UnknownType(_) => "unknown_type",
        LinkError::BadPayload(_) => "bad_payload",
        LinkError::BufferTooSmall { .. } => "buffer",
    }
}

fn f(x: f32) -> String {
    format!("{:08x}", x.to_bits())
}

/// The meaning of a decoded frame as the vectors file writes it, and a comment in decimal.
fn meaning(fr: &LinkFrame) -> (String, String) {
    let head = format!("{} {} {}", fr.message.name(), fr.seq, fr.timestamp_us);
    match fr.message {
        Message::Command {
            omega_cmd: [x, y, z],
        } => (
            format!("{head} {} {} {}", f(x), f(y), f(z)),
            format!(" # omega_cmd {x:e} {y:e} {z:e}"),
        ),
        Message::Stop { reason } => (format!("{head} {}", reason as u8), String::new()),
        Message::Pong {
            ping_seq,
            ping_timestamp_us,
        } => (
            format!("{head} {ping_seq} {ping_timestamp_us}"),
            String::new(),
        ),
        Message::Status(s) => (
            format!(
                "{head} {} {} {} {} {} {} {} {}",
                s.state as u8,
                s.flags,
                s.last_accepted_seq,
                f(s.theta),
                f(s.theta_dot),
                f(s.tau),
                s.rx_accepted,
                s.rx_rejected
            ),
            format!(
                " # theta {:e} theta_dot {:e} tau {:e}",
                s.theta, s.theta_dot, s.tau
            ),
        ),
        _ => (head, String::new()),
    }
}

/// One `frame` line from the Rust decoder's verdict on `bytes`.
fn frame_line(out: &mut String, name: &str, bytes: &[u8], decode_only: bool) {
    match LinkFrame::decode(bytes) {
        Ok(fr) => {
            let (m, comment) = meaning(&fr);
            let kind = if decode_only { "ok_decode_only" } else { "ok" };
            writeln!(out, "frame {name} {} {kind} {m}{comment}", hex(bytes)).unwrap();
        }
        Err(e) => writeln!(out, "frame {name} {} err {}", hex(bytes), error_name(&e)).unwrap(),
    }
}

fn verdict_name(r: &Result<LinkFrame, Rejection>) -> &'static str {
    match r {
        Ok(_) => "accepted",
        Err(Rejection::Malformed(LinkError::BadCrc { .. })) => "bad_crc",
        Err(Rejection::Malformed(_)) => "malformed",
        Err(Rejection::Duplicate { .. }) => "duplicate",
        Err(Rejection::OutOfOrder { .. }) => "out_of_order",
    }
}

/// One `filter` sequence: the Rust filter's verdict on each datagram and its counts.
fn filter_lines(out: &mut String, name: &str, datagrams: &[Vec<u8>]) {
    writeln!(out, "filter {name}").unwrap();
    let mut filter = ReceiveFilter::new();
    for d in datagrams {
        let r = filter.accept(d);
        let seq = LinkFrame::decode(d)
            .map(|f| f.seq.to_string())
            .unwrap_or_else(|_| "-".into());
        writeln!(out, "feed {} {} {seq}", hex(d), verdict_name(&r)).unwrap();
    }
    let c = filter.counts();
    writeln!(
        out,
        "counts {} {} {} {} {} {}",
        c.received, c.accepted, c.bad_crc, c.malformed, c.duplicate, c.out_of_order
    )
    .unwrap();
}

const HEADER: &str = "\
# Harpoon robot link (hil/PROTOCOL.md section 1, version 1): test vectors shared by the Rust side
# (hil/tests/link_vectors.rs) and the C side (hil/firmware/test/check_vectors.c).
# Generated from harpoon_hil::link by `HARPOON_BLESS=1 cargo test -p harpoon-hil --test
# link_vectors`; do not edit by hand.
#
# One record per line, fields separated by one space, `#` starts a comment, hex is lowercase
# without separators (`-` is zero bytes), numbers are decimal, f32 values are their IEEE 754 bit
# patterns in 8 hex digits.
#   frame NAME HEX ok TYPE SEQ TIMESTAMP_US FIELDS...   decodes to this; encoding it gives HEX
#   frame NAME HEX ok_decode_only TYPE SEQ TIMESTAMP_US FIELDS...   decodes to this only
#   frame NAME HEX err ERROR                             decoding fails with ERROR
#   filter NAME                                          a fresh receive filter, then:
#   feed HEX VERDICT SEQ                                 its verdict (SEQ `-`: undecodable)
#   counts RECEIVED ACCEPTED BAD_CRC MALFORMED DUPLICATE OUT_OF_ORDER   at the end
# TYPE FIELDS: command X Y Z | arm | release | fire | heartbeat | ping | stop REASON |
#   status STATE FLAGS LAST_SEQ THETA THETA_DOT TAU RX_ACCEPTED RX_REJECTED |
#   pong PING_SEQ PING_TIMESTAMP_US
# ERROR: short bad_magic version length bad_crc unknown_type bad_payload
# VERDICT: accepted bad_crc malformed duplicate out_of_order
";

/// The vectors file as this implementation makes it.
fn generate() -> String {
    let mut out = String::from(HEADER);
    let status = RobotStatus {
        state: RobotState::Flying,
        flags: status_flags::RELEASED | status_flags::GEAR_FIRED,
        last_accepted_seq: 0x0102_0304,
        theta: 1.5,
        theta_dot: -3.25,
        tau: 1e-3,
        rx_accepted: 117,
        rx_rejected: 3,
    };
    let command = |seq, ts, w: [f32; 3]| encode(seq, ts, Message::Command { omega_cmd: w });
    out.push_str("\n# Every frame type, as sent.\n");
    let ok: Vec<(&str, Vec<u8>)> = vec![
        (
            "command_protocol_example",
            command(0x0102_0304, 123_456, [1.0, 2.0, 3.0]),
        ),
        (
            "command_signed_zero_subnormal",
            command(7, 1, [-0.0, -42.5, f32::from_bits(1)]),
        ),
        (
            "command_extremes",
            command(8, 2, [f32::MAX, f32::MIN, f32::MIN_POSITIVE]),
        ),
        ("arm", encode(1, 1_000, Message::Arm)),
        ("release", encode(2, 2_000, Message::Release)),
        ("fire", encode(3, 3_000, Message::Fire)),
        ("heartbeat", encode(4, 4_000, Message::Heartbeat)),
        ("arm_seq_zero_time_zero", encode(0, 0, Message::Arm)),
        (
            "heartbeat_seq_max_time_max",
            encode(u32::MAX, u64::MAX, Message::Heartbeat),
        ),
        ("ping", encode(5, 5_000, Message::Ping)),
        (
            "pong",
            encode(
                43,
                987_654_400,
                Message::Pong {
                    ping_seq: 5,
                    ping_timestamp_us: 5_000,
                },
            ),
        ),
        (
            "pong_extremes",
            encode(
                0,
                0,
                Message::Pong {
                    ping_seq: u32::MAX,
                    ping_timestamp_us: u64::MAX,
                },
            ),
        ),
        (
            "stop_done",
            encode(
                10,
                5,
                Message::Stop {
                    reason: StopReason::Done,
                },
            ),
        ),
        (
            "stop_operator",
            encode(
                11,
                5,
                Message::Stop {
                    reason: StopReason::Operator,
                },
            ),
        ),
        (
            "stop_mocap_stale",
            encode(
                12,
                5,
                Message::Stop {
                    reason: StopReason::MocapStale,
                },
            ),
        ),
        (
            "stop_link_lost",
            encode(
                13,
                5,
                Message::Stop {
                    reason: StopReason::LinkLost,
                },
            ),
        ),
        (
            "stop_abort",
            encode(
                14,
                5,
                Message::Stop {
                    reason: StopReason::Abort,
                },
            ),
        ),
        (
            "status_flying",
            encode(42, 987_654_321, Message::Status(status)),
        ),
        (
            "status_idle_zero",
            encode(1, 10_000, Message::Status(RobotStatus::default())),
        ),
        (
            "status_stopped_by_watchdog",
            encode(
                u32::MAX,
                u64::MAX - 1,
                Message::Status(RobotStatus {
                    state: RobotState::Stopped,
                    flags: status_flags::RELEASED
                        | status_flags::WATCHDOG_TRIPPED
                        | status_flags::MOTOR_STOPPED,
                    last_accepted_seq: u32::MAX,
                    rx_accepted: u32::MAX,
                    rx_rejected: u32::MAX,
                    ..status
                }),
            ),
        ),
        (
            // Status values are not range checked: a NaN or infinite measurement is reported.
            "status_non_finite_values",
            encode(
                5,
                6,
                Message::Status(RobotStatus {
                    state: RobotState::Armed,
                    flags: 0xff,
                    theta: f32::NAN,
                    theta_dot: f32::INFINITY,
                    tau: f32::NEG_INFINITY,
                    ..status
                }),
            ),
        ),
    ];
    for (name, b) in &ok {
        frame_line(&mut out, name, b, false);
    }
    let base = command(0x0102_0304, 123_456, [1.0, 2.0, 3.0]);
    let status_frame = encode(42, 987_654_321, Message::Status(status));
    let edit = |b: &[u8], at: usize, v: u8| {
        let mut c = b.to_vec();
        c[at] = v;
        c
    };
    out.push_str(
        "\n# Accepted, but not re-encoded to the same bytes: reserved bytes are ignored.\n",
    );
    let mut reserved = status_frame.clone();
    reserved[22] = 0xa5;
    reserved[23] = 0x5a;
    frame_line(&mut out, "status_reserved_nonzero", &recrc(reserved), true);

    out.push_str("\n# Corrupt, truncated, wrong version or type, bad payloads.\n");
    let mut bad: Vec<(&str, Vec<u8>)> = vec![
        ("empty", Vec::new()),
        ("one_byte", vec![0x48]),
        ("header_only_23", base[..23].to_vec()),
        ("truncated_by_one", base[..base.len() - 1].to_vec()),
        ("truncated_to_24", base[..24].to_vec()),
        ("status_truncated", status_frame[..40].to_vec()),
        ("extra_byte", {
            let mut c = base.clone();
            c.push(0);
            c
        }),
        (
            "length_field_ffff",
            recrc(edit(&edit(&base, 6, 0xff), 7, 0xff)),
        ),
        ("length_says_zero", recrc(edit(&base, 6, 0))),
        ("bad_magic", recrc(edit(&base, 0, b'X'))),
        ("bad_magic_last_byte", recrc(edit(&base, 3, b'M'))),
        ("version_0", recrc(edit(&base, 4, 0))),
        ("version_2", recrc(edit(&base, 4, 2))),
        ("version_2_bad_crc", edit(&base, 4, 2)),
        ("bad_crc_payload_bit", {
            let mut c = base.clone();
            c[24] ^= 0x01;
            c
        }),
        ("bad_crc_crc_bit", {
            let mut c = base.clone();
            let n = c.len();
            c[n - 1] ^= 0x80;
            c
        }),
        ("bad_crc_seq_bit", {
            let mut c = base.clone();
            c[8] ^= 0x10;
            c
        }),
        ("bad_crc_status", {
            let mut c = status_frame.clone();
            c[30] ^= 0x04;
            c
        }),
        ("crc_big_endian", {
            let mut c = base.clone();
            let n = c.len();
            c[n - 4..].reverse();
            c
        }),
        (
            "unknown_type_00",
            recrc(edit(&encode(1, 1, Message::Arm), 5, 0x00)),
        ),
        (
            "unknown_type_08",
            recrc(edit(&encode(1, 1, Message::Arm), 5, 0x08)),
        ),
        (
            "unknown_type_80",
            recrc(edit(&encode(1, 1, Message::Arm), 5, 0x80)),
        ),
        ("unknown_type_83", recrc(edit(&status_frame, 5, 0x83))),
        (
            "unknown_type_ff",
            recrc(edit(&encode(1, 1, Message::Arm), 5, 0xff)),
        ),
        ("arm_with_payload", {
            // An arm frame carrying one byte: a stop frame's size under the arm type.
            recrc(edit(
                &encode(
                    9,
                    9,
                    Message::Stop {
                        reason: StopReason::Done,
                    },
                ),
                5,
                0x02,
            ))
        }),
        ("command_short_payload", {
            let mut c = base[..28].to_vec();
            c[6] = 8;
            c.extend_from_slice(&[0; 4]);
            recrc(c)
        }),
        ("command_as_status_type", recrc(edit(&base, 5, 0x81))),
        ("command_as_pong_type", recrc(edit(&base, 5, 0x82))),
        ("status_as_pong_type", recrc(edit(&status_frame, 5, 0x82))),
        (
            "ping_with_payload",
            recrc(edit(
                &encode(
                    9,
                    9,
                    Message::Stop {
                        reason: StopReason::Done,
                    },
                ),
                5,
                0x07,
            )),
        ),
        (
            "status_as_command_type",
            recrc(edit(&status_frame, 5, 0x01)),
        ),
        (
            "stop_without_reason",
            recrc(edit(&encode(9, 9, Message::Heartbeat), 5, 0x05)),
        ),
    ];
    let nan = f32::NAN.to_bits().to_le_bytes();
    let mut c = base.clone();
    c[24..28].copy_from_slice(&nan);
    bad.push(("command_nan", recrc(c)));
    let mut c = base.clone();
    c[28..32].copy_from_slice(&f32::INFINITY.to_bits().to_le_bytes());
    bad.push(("command_infinite", recrc(c)));
    let mut c = base.clone();
    c[20..24].copy_from_slice(&0xffc0_0001u32.to_le_bytes());
    bad.push(("command_negative_nan", recrc(c)));
    bad.push((
        "stop_reason_5",
        recrc(edit(
            &encode(
                9,
                9,
                Message::Stop {
                    reason: StopReason::Done,
                },
            ),
            20,
            5,
        )),
    ));
    bad.push((
        "stop_reason_ff",
        recrc(edit(
            &encode(
                9,
                9,
                Message::Stop {
                    reason: StopReason::Done,
                },
            ),
            20,
            0xff,
        )),
    ));
    bad.push(("status_state_4", recrc(edit(&status_frame, 20, 4))));
    for (name, b) in &bad {
        frame_line(&mut out, name, b, false);
    }

    out.push_str("\n# Receive filter sequences: duplicates, reordering, wrap-around, drops.\n");
    let hb = |seq| encode(seq, u64::from(seq) * 5_000, Message::Heartbeat);
    let cmd = |seq| command(seq, u64::from(seq) * 5_000, [0.0, 10.0, 0.0]);
    let corrupt = |b: Vec<u8>| {
        let mut c = b;
        c[12] ^= 0x01;
        c
    };
    filter_lines(
        &mut out,
        "duplicates_and_reordering",
        &[
            encode(1, 100, Message::Arm),
            encode(1, 100, Message::Arm),
            encode(2, 200, Message::Release),
            cmd(4),
            cmd(3),
            cmd(4),
            cmd(5),
            cmd(5),
            cmd(2),
            cmd(7),
            cmd(6),
            cmd(8),
        ],
    );
    filter_lines(
        &mut out,
        "rejected_frames_do_not_move_the_window",
        &[
            cmd(5),
            corrupt(cmd(7)),
            recrc(edit(&cmd(9), 4, 2)),
            recrc(edit(&cmd(10), 5, 0x42)),
            cmd(20)[..30].to_vec(),
            cmd(6),
            cmd(6),
            Vec::new(),
            cmd(7),
        ],
    );
    filter_lines(
        &mut out,
        "wrap_around",
        &[
            hb(u32::MAX - 1),
            hb(u32::MAX),
            hb(0),
            hb(u32::MAX),
            hb(1),
            hb(0),
            hb(2),
        ],
    );
    filter_lines(
        &mut out,
        "half_window",
        &[
            hb(0),
            hb(0x8000_0000),
            hb(0x7fff_ffff),
            hb(0xffff_fffe),
            hb(0xffff_ffff),
            hb(0x7fff_fffe),
        ],
    );
    filter_lines(
        &mut out,
        "first_frame_any_sequence",
        &[cmd(1000), cmd(999), cmd(1), cmd(1000), cmd(1001)],
    );
    filter_lines(
        &mut out,
        "gaps_are_accepted",
        &[cmd(1), cmd(3), cmd(10), cmd(0x1000_0000), cmd(0x1000_0001)],
    );
    filter_lines(
        &mut out,
        "every_type_counts",
        &[
            encode(1, 1, Message::Arm),
            encode(2, 2, Message::Release),
            cmd(3),
            encode(4, 4, Message::Fire),
            encode(5, 5, Message::Heartbeat),
            encode(
                6,
                6,
                Message::Stop {
                    reason: StopReason::Done,
                },
            ),
            encode(7, 7, Message::Status(status)),
            encode(7, 7, Message::Status(status)),
            encode(8, 8, Message::Ping),
            encode(
                9,
                9,
                Message::Pong {
                    ping_seq: 8,
                    ping_timestamp_us: 8,
                },
            ),
            encode(
                10,
                10,
                Message::Stop {
                    reason: StopReason::Operator,
                },
            ),
        ],
    );
    out
}

/// A parsed `frame` record's expectation.
#[derive(Debug)]
enum Expect {
    Ok { reencode: bool, fields: Vec<String> },
    Err(String),
}

/// Checks one frame record against the Rust decoder and encoder.
fn check_frame(name: &str, bytes: &[u8], expect: &Expect) {
    let got = LinkFrame::decode(bytes);
    match (expect, got) {
        (Expect::Err(e), Err(g)) => assert_eq!(e, error_name(&g), "{name}"),
        (Expect::Err(e), Ok(g)) => panic!("{name}: expected {e}, decoded {g:?}"),
        (Expect::Ok { .. }, Err(g)) => panic!("{name}: expected a frame, got {g}"),
        (Expect::Ok { reencode, fields }, Ok(fr)) => {
            let u = |i: usize| -> u64 { fields[i].parse().unwrap() };
            let bits = |i: usize| u32::from_str_radix(&fields[i], 16).unwrap();
            assert_eq!(fields[0], fr.message.name(), "{name}: type");
            assert_eq!(u(1), u64::from(fr.seq), "{name}: seq");
            assert_eq!(u(2), fr.timestamp_us, "{name}: timestamp");
            let expected = match fields[0].as_str() {
                "command" => Message::Command {
                    omega_cmd: [3, 4, 5].map(|i| f32::from_bits(bits(i))),
                },
                "arm" => Message::Arm,
                "release" => Message::Release,
                "fire" => Message::Fire,
                "heartbeat" => Message::Heartbeat,
                "ping" => Message::Ping,
                "pong" => Message::Pong {
                    ping_seq: u(3) as u32,
                    ping_timestamp_us: u(4),
                },
                "stop" => Message::Stop {
                    reason: match u(3) {
                        0 => StopReason::Done,
                        1 => StopReason::Operator,
                        2 => StopReason::MocapStale,
                        3 => StopReason::LinkLost,
                        4 => StopReason::Abort,
                        r => panic!("{name}: stop reason {r}"),
                    },
                },
                "status" => Message::Status(RobotStatus {
                    state: match u(3) {
                        0 => RobotState::Idle,
                        1 => RobotState::Armed,
                        2 => RobotState::Flying,
                        3 => RobotState::Stopped,
                        s => panic!("{name}: state {s}"),
                    },
                    flags: u(4) as u8,
                    last_accepted_seq: u(5) as u32,
                    theta: f32::from_bits(bits(6)),
                    theta_dot: f32::from_bits(bits(7)),
                    tau: f32::from_bits(bits(8)),
                    rx_accepted: u(9) as u32,
                    rx_rejected: u(10) as u32,
                }),
                t => panic!("{name}: unknown type {t}"),
            };
            // Compare bit patterns (NaN != NaN as floats).
            let key = |m: &Message| match m {
                Message::Command { omega_cmd } => format!("{:?}", omega_cmd.map(f32::to_bits)),
                Message::Status(s) => format!(
                    "{:?} {} {} {:?} {} {}",
                    s.state,
                    s.flags,
                    s.last_accepted_seq,
                    [s.theta, s.theta_dot, s.tau].map(f32::to_bits),
                    s.rx_accepted,
                    s.rx_rejected
                ),
                other => format!("{other:?}"),
            };
            assert_eq!(key(&expected), key(&fr.message), "{name}: payload");
            if *reencode {
                let again = encode(fr.seq, fr.timestamp_us, expected);
                assert_eq!(hex(&again), hex(bytes), "{name}: re-encoded");
            }
        }
    }
}

/// Parses the vectors file and checks every record; returns (frames, sequences, feeds).
fn check_file(text: &str) -> (usize, usize, usize) {
    let (mut frames, mut sequences, mut feeds) = (0, 0, 0);
    let mut filter: Option<ReceiveFilter> = None;
    let mut current = String::new();
    for (n, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap().trim_end();
        if line.is_empty() {
            continue;
        }
        let t: Vec<&str> = line.split(' ').collect();
        let at = format!("line {}", n + 1);
        match t[0] {
            "frame" => {
                let expect = match t[3] {
                    "ok" | "ok_decode_only" => Expect::Ok {
                        reencode: t[3] == "ok",
                        fields: t[4..].iter().map(|s| s.to_string()).collect(),
                    },
                    "err" => Expect::Err(t[4].to_string()),
                    k => panic!("{at}: unknown expectation {k}"),
                };
                check_frame(&format!("{at} {}", t[1]), &unhex(t[2]), &expect);
                frames += 1;
            }
            "filter" => {
                assert!(filter.is_none(), "{at}: sequence {current} not closed");
                filter = Some(ReceiveFilter::new());
                current = t[1].to_string();
                sequences += 1;
            }
            "feed" => {
                let f = filter.as_mut().expect("feed inside a filter sequence");
                let d = unhex(t[1]);
                let r = f.accept(&d);
                assert_eq!(verdict_name(&r), t[2], "{at} ({current})");
                let seq = LinkFrame::decode(&d)
                    .map(|f| f.seq.to_string())
                    .unwrap_or_else(|_| "-".into());
                assert_eq!(seq, t[3], "{at}: sequence number");
                feeds += 1;
            }
            "counts" => {
                let c = filter.take().expect("counts close a sequence").counts();
                let want: Vec<u64> = t[1..].iter().map(|s| s.parse().unwrap()).collect();
                assert_eq!(
                    want,
                    vec![
                        c.received,
                        c.accepted,
                        c.bad_crc,
                        c.malformed,
                        c.duplicate,
                        c.out_of_order
                    ],
                    "{at} ({current})"
                );
            }
            k => panic!("{at}: unknown record {k}"),
        }
    }
    assert!(filter.is_none(), "sequence {current} not closed");
    (frames, sequences, feeds)
}

#[test]
fn the_vectors_file_is_what_the_rust_link_generates() {
    let generated = generate();
    let path = vectors_path();
    if std::env::var_os("HARPOON_BLESS").is_some() {
        std::fs::write(&path, &generated).unwrap();
        println!("wrote {}", path.display());
    }
    let on_disk = std::fs::read_to_string(&path).expect("hil/firmware/vectors.txt exists");
    assert!(
        on_disk == generated,
        "{} differs from the generator's output; if the change is intended, rerun with \
         HARPOON_BLESS=1",
        path.display()
    );
}

#[test]
fn every_vector_decodes_encodes_and_filters_as_written() {
    let text = std::fs::read_to_string(vectors_path()).unwrap();
    let (frames, sequences, feeds) = check_file(&text);
    println!("{frames} frame vectors, {sequences} filter sequences ({feeds} datagrams)");
    // Each kind is present: the file cannot silently shrink to nothing.
    for kind in [
        " ok command ",
        " ok arm ",
        " ok release ",
        " ok fire ",
        " ok heartbeat ",
        " ok ping ",
        " ok stop ",
        " ok status ",
        " ok pong ",
        " err short",
        " err bad_magic",
        " err version",
        " err length",
        " err bad_crc",
        " err unknown_type",
        " err bad_payload",
        " accepted ",
        " bad_crc ",
        " malformed ",
        " duplicate ",
        " out_of_order ",
    ] {
        assert!(text.contains(kind), "no vector of kind {kind:?}");
    }
    assert!(
        frames >= 50 && sequences >= 7 && feeds >= 45,
        "{frames} {sequences} {feeds}"
    );
}

#[test]
fn the_checker_catches_a_wrong_vector() {
    // The checker is the test: a vector edited in any field must fail it.
    let text = std::fs::read_to_string(vectors_path()).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with("frame command_protocol_example "))
        .unwrap();
    assert!(
        line.contains(" ok command 16909060 123456 3f800000 40000000 40400000"),
        "{line}"
    );
    for (from, to) in [
        (" 3f800000 ", " 3f800001 "),
        (" 16909060 ", " 16909061 "),
        (" ok command", " ok heartbeat"),
        ("4852504e01", "4852504e02"),
    ] {
        let bad = line.replacen(from, to, 1);
        assert_ne!(bad, line);
        let r = std::panic::catch_unwind(|| check_file(&bad));
        assert!(r.is_err(), "{from} -> {to} was not caught");
    }
    let seq = "filter s\nfeed ".to_string()
        + &hex(&encode(1, 1, Message::Arm))
        + " duplicate 1\ncounts 1 0 0 0 1 0\n";
    assert!(std::panic::catch_unwind(|| check_file(&seq)).is_err());
}
