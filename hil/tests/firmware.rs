//! The robot's side of the link in C (`hil/firmware`): compiled with gcc as CI does
//! (`-std=c99 -Wall -Wextra -Werror -pedantic`, and stricter warnings on the library), linked
//! against nothing but `memcpy`/`memset`; the shared vectors and the robot behaviour checked by
//! the C harness (`firmware/test/check_vectors.c`), plain and under
//! `-fsanitize=address,undefined`; the random-bytes fuzz harness (`firmware/test/fuzz.c`) under
//! the sanitizers for a bounded time (`HARPOON_C_FUZZ_SECONDS`, default 2; clang's libFuzzer is
//! not on the development machine); and the C decoder against the Rust one on random and
//! mutated datagrams (proptest, through the FFI the emulator uses).

use harpoon_hil::firmware::{c_decode, c_encode};
use harpoon_hil::link::{LinkError, LinkFrame, Message, RobotState, RobotStatus, MAX_FRAME};
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::process::Command;

fn firmware() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware")
}

const STRICT: [&str; 5] = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"];
const SANITIZE: [&str; 4] = [
    "-g",
    "-O1",
    "-fsanitize=address,undefined",
    "-fno-sanitize-recover=all",
];

/// Runs gcc with `args`; panics with its output on failure.
fn gcc(args: &[&str]) {
    let out = Command::new("gcc")
        .args(args)
        .current_dir(firmware())
        .output()
        .expect("gcc runs (the C side needs gcc)");
    assert!(
        out.status.success(),
        "gcc {}:\n{}{}",
        args.join(" "),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Builds a harness (`test/NAME.c` with the library) with `extra` flags into `dir/EXE`.
fn build(dir: &Path, name: &str, exe: &str, extra: &[&str]) -> PathBuf {
    let exe = dir.join(exe);
    let src = format!("test/{name}.c");
    let exe_s = exe.display().to_string();
    let mut args: Vec<&str> = STRICT.to_vec();
    args.extend_from_slice(extra);
    args.extend_from_slice(&["harpoon_link.c", &src, "-o", &exe_s]);
    gcc(&args);
    exe
}

fn run(exe: &Path, args: &[&str]) -> String {
    let out = Command::new(exe)
        .args(args)
        .env("ASAN_OPTIONS", "detect_leaks=1:abort_on_error=0")
        .env("UBSAN_OPTIONS", "print_stacktrace=1:halt_on_error=1")
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success(),
        "{} {args:?} failed:\n{text}",
        exe.display()
    );
    text
}

#[test]
fn the_library_compiles_strictly_and_uses_only_memcpy_and_memset() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("harpoon_link.o");
    let obj_s = obj.display().to_string();
    let mut undefined = std::collections::BTreeSet::new();
    for opt in ["-O0", "-O2", "-Os"] {
        let mut args: Vec<&str> = STRICT.to_vec();
        args.extend_from_slice(&[
            opt,
            "-Wshadow",
            "-Wconversion",
            "-Wsign-conversion",
            "-Wcast-align",
            "-Wcast-qual",
            "-Wstrict-prototypes",
            "-Wmissing-prototypes",
            "-Wundef",
            "-Wvla",
            "-c",
            "harpoon_link.c",
            "-o",
            &obj_s,
        ]);
        gcc(&args);
        let out = Command::new("nm")
            .args(["-u", &obj_s])
            .output()
            .expect("nm (binutils) runs");
        undefined.extend(
            String::from_utf8_lossy(&out.stdout)
                .lines()
                .filter_map(|l| l.split_whitespace().last().map(str::to_string)),
        );
    }
    println!("undefined symbols (-O0, -O2, -Os): {undefined:?}");
    // At -O0 the copies stay calls: the check sees the library's imports.
    assert!(undefined.contains("memcpy"), "{undefined:?}");
    assert!(
        undefined.iter().all(|s| s == "memcpy" || s == "memset"),
        "the library needs more than memcpy/memset: {undefined:?}"
    );
    // No heap, no stdio: the source names none of them.
    let src = std::fs::read_to_string(firmware().join("harpoon_link.c")).unwrap();
    for word in ["malloc", "free(", "printf", "stdio.h", "stdlib.h", "math.h"] {
        assert!(!src.contains(word), "harpoon_link.c uses {word}");
    }
}

#[test]
fn the_c_side_passes_every_shared_vector_plain_and_sanitized() {
    let dir = tempfile::tempdir().unwrap();
    let vectors = firmware().join("vectors.txt").display().to_string();
    let plain = build(dir.path(), "check_vectors", "plain", &["-O2"]);
    let out = run(&plain, &[&vectors]);
    println!("plain: {out}");
    let sanitized = build(dir.path(), "check_vectors", "sanitized", &SANITIZE);
    let out_san = run(&sanitized, &[&vectors]);
    println!("sanitized: {out_san}");
    for o in [&out, &out_san] {
        assert!(o.contains(" 0 failures"), "{o}");
        let frames: usize = o
            .split("vectors: ")
            .nth(1)
            .and_then(|s| s.split(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or(0);
        let in_file = std::fs::read_to_string(firmware().join("vectors.txt"))
            .unwrap()
            .lines()
            .filter(|l| l.starts_with("frame "))
            .count();
        assert_eq!(frames, in_file, "the C harness checked every frame vector");
    }
    // The harness fails on a wrong vector (it is a test that can fail).
    let text = std::fs::read_to_string(firmware().join("vectors.txt")).unwrap();
    let wrong = text.replacen(" ok command 16909060 ", " ok command 16909061 ", 1);
    assert_ne!(wrong, text);
    let bad = dir.path().join("wrong.txt");
    std::fs::write(&bad, wrong).unwrap();
    let status = Command::new(&plain).arg(&bad).output().unwrap();
    assert!(
        !status.status.success(),
        "a wrong vector passed the C harness"
    );
}

#[test]
fn fuzzing_the_c_parser_under_sanitizers_finds_nothing() {
    let seconds: f64 = std::env::var("HARPOON_C_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2.0);
    let seed = std::env::var("HARPOON_C_FUZZ_SEED").unwrap_or_else(|_| "1".into());
    let dir = tempfile::tempdir().unwrap();
    let exe = build(dir.path(), "fuzz", "fuzz", &SANITIZE);
    let out = run(&exe, &[&seed, "4000000000", &seconds.to_string()]);
    println!("{out}");
    assert!(out.contains(" 0 failures"), "{out}");
    let inputs: u64 = out
        .split("fuzz: ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(inputs > 10_000, "only {inputs} inputs fuzzed");
}

/// The C decoder's error code for a Rust decode error (harpoon_link_result).
fn code(e: &LinkError) -> u8 {
    match e {
        LinkError::Short { .. } => 1,
        LinkError::BadMagic => 2,
        LinkError::UnsupportedVersion(_) => 3,
        LinkError::LengthMismatch { .. } => 4,
        LinkError::BadCrc { .. } => 5,
        LinkError::UnknownType(_) => 6,
        LinkError::BadPayload(_) => 7,
        LinkError::BufferTooSmall { .. } => 8,
    }
}

/// Frames compared by bit patterns (NaN status values included).
fn same(a: &LinkFrame, b: &LinkFrame) -> bool {
    let bits = |m: &Message| match m {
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
        m => format!("{m:?}"),
    };
    a.seq == b.seq && a.timestamp_us == b.timestamp_us && bits(&a.message) == bits(&b.message)
}

fn message() -> impl Strategy<Value = Message> {
    let f = any::<u32>().prop_map(f32::from_bits);
    prop_oneof![
        [-1e4f32..1e4, -1e4f32..1e4, -1e4f32..1e4].prop_map(|w| Message::Command { omega_cmd: w }),
        Just(Message::Arm),
        Just(Message::Release),
        Just(Message::Fire),
        Just(Message::Heartbeat),
        Just(Message::Ping),
        (any::<u32>(), any::<u64>()).prop_map(|(ping_seq, ping_timestamp_us)| Message::Pong {
            ping_seq,
            ping_timestamp_us
        }),
        (0u8..5).prop_map(|r| Message::Stop {
            reason: [
                harpoon_hil::link::StopReason::Done,
                harpoon_hil::link::StopReason::Operator,
                harpoon_hil::link::StopReason::MocapStale,
                harpoon_hil::link::StopReason::LinkLost,
                harpoon_hil::link::StopReason::Abort,
            ][r as usize]
        }),
        (
            0u8..4,
            any::<u8>(),
            any::<u32>(),
            f.clone(),
            f.clone(),
            f,
            any::<u32>(),
            any::<u32>()
        )
            .prop_map(|(st, flags, last, theta, theta_dot, tau, acc, rej)| {
                Message::Status(RobotStatus {
                    state: [
                        RobotState::Idle,
                        RobotState::Armed,
                        RobotState::Flying,
                        RobotState::Stopped,
                    ][st as usize],
                    flags,
                    last_accepted_seq: last,
                    theta,
                    theta_dot,
                    tau,
                    rx_accepted: acc,
                    rx_rejected: rej,
                })
            }),
    ]
}

fn cases() -> u32 {
    std::env::var("HARPOON_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(512)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    /// Both encoders write the same bytes for every frame, and both decoders read them back.
    #[test]
    fn c_and_rust_encode_every_frame_to_the_same_bytes(
        seq in any::<u32>(), ts in any::<u64>(), message in message()
    ) {
        let frame = LinkFrame { seq, timestamp_us: ts, message };
        let mut buf = [0u8; MAX_FRAME];
        let n = frame.encode(&mut buf).unwrap();
        let c = c_encode(&frame).expect("the C encoder takes every valid frame");
        prop_assert_eq!(&c[..], &buf[..n]);
        let back = c_decode(&buf[..n]).expect("the C decoder reads it");
        prop_assert!(same(&back, &frame));
    }

    /// On any bytes, and on valid frames with a few bytes changed (CRC fixed or not), the C
    /// decoder gives the Rust decoder's verdict: the same frame, or the same kind of error.
    #[test]
    fn c_and_rust_decoders_agree_on_any_datagram(
        seq in any::<u32>(), message in message(),
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..4),
        cut in proptest::option::of(0usize..64),
        fix_crc in any::<bool>(),
        random in proptest::collection::vec(any::<u8>(), 0..72),
        use_random in any::<bool>(),
    ) {
        let mut d = if use_random {
            random
        } else {
            let mut buf = [0u8; MAX_FRAME];
            let n = LinkFrame { seq, timestamp_us: 7, message }.encode(&mut buf).unwrap();
            buf[..n].to_vec()
        };
        for (at, v) in edits {
            if !d.is_empty() {
                let i = at % d.len();
                d[i] = v;
            }
        }
        if let Some(c) = cut {
            d.truncate(c.min(d.len()));
        }
        if fix_crc && d.len() >= 24 {
            let body = d.len() - 4;
            let crc = crc32fast::hash(&d[..body]);
            d[body..].copy_from_slice(&crc.to_le_bytes());
        }
        match (LinkFrame::decode(&d), c_decode(&d)) {
            (Ok(r), Ok(c)) => prop_assert!(same(&r, &c), "{:?} vs {:?}", r, c),
            (Err(r), Err(c)) => prop_assert_eq!(code(&r), c, "{}", r),
            (r, c) => prop_assert!(false, "Rust {:?}, C {:?} on {:02x?}", r, c, d),
        }
    }
}
