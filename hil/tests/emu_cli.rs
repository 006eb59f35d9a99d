//! The `harpoon-emu` binary: its fault options are checked like the bench's
//! `[unit.hil.emulator]` (one validation, `FaultSettings`), and SIGINT / SIGTERM stop it with
//! its counters printed (JSON) and exit 130 / 143; `--robot-side c` answers the link through
//! the firmware's C code.

use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn emu() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_harpoon-emu"));
    c.args([
        "--command-port",
        "0",
        "--data-port",
        "0",
        "--robot-port",
        "0",
    ]);
    c
}

#[test]
fn out_of_range_fault_options_are_refused_with_the_option_and_value() {
    for (args, want) in [
        (
            &["--loss", "1.5"][..],
            "--loss 1.5: must be a probability in [0, 1]",
        ),
        (
            &["--jitter-ms=-3"][..],
            "--jitter-ms -3: must be a delay in [0, 60000] ms",
        ),
        (
            &["--dropout", "0.25:0.2"][..],
            "--dropout [0.25, 0.2]: a window [start, end] needs 0 <= start < end",
        ),
        (
            &["--link-dropout", "x"][..],
            "--link-dropout must be START:END",
        ),
        (
            &["--robot-side", "verilog"][..],
            "invalid value 'verilog' for '--robot-side <ROBOT_SIDE>': use \"rust\"",
        ),
    ] {
        let out = emu()
            .args(args)
            .args(["--duration-s", "0"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

#[test]
fn sigint_and_sigterm_print_the_counters_and_exit_130_and_143() {
    for (signal, code) in [("INT", 130), ("TERM", 143)] {
        let mut child = emu()
            .args(["--duration-s", "20"])
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut first = String::new();
        out.read_line(&mut first).unwrap();
        assert!(first.starts_with("harpoon-emu: NatNet command"), "{first}");
        // Let the mocap clock run (200 Hz) so there are counts to print.
        std::thread::sleep(Duration::from_millis(300));
        let sent = Command::new("kill")
            .args([&format!("-{signal}"), &child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let t = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            assert!(
                t.elapsed() < Duration::from_secs(5),
                "no exit after SIG{signal}"
            );
            std::thread::sleep(Duration::from_millis(5));
        };
        let mut rest = String::new();
        out.read_to_string(&mut rest).unwrap();
        println!(
            "SIG{signal}: exit {:?} after {:?}\n{rest}",
            status.code(),
            t.elapsed()
        );
        assert_eq!(status.code(), Some(code), "SIG{signal}");
        assert!(rest.contains(&format!("stopped by SIG{signal}")), "{rest}");
        let counts = rest
            .lines()
            .find_map(|l| l.strip_prefix("counts: "))
            .expect("a counts line");
        let v: serde_json::Value = serde_json::from_str(counts).expect("counts are JSON");
        assert!(v["mocap_frames_generated"].as_u64().unwrap() > 0, "{v}");
    }
}

#[test]
fn robot_side_c_answers_an_arm_with_a_status_from_the_c_code() {
    use harpoon_hil::link::{LinkFrame, Message, RobotState, MAX_FRAME};
    let mut child = emu()
        .args(["--duration-s", "3", "--robot-side", "c"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    out.read_line(&mut first).unwrap();
    assert!(first.trim_end().ends_with("(robot side: c)"), "{first}");
    let robot: std::net::SocketAddr = first
        .split_whitespace()
        .skip_while(|w| *w != "robot")
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or_else(|| panic!("no robot address in {first}"));
    let host = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    host.set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let mut buf = [0u8; MAX_FRAME];
    let n = LinkFrame {
        seq: 41,
        timestamp_us: 1,
        message: Message::Arm,
    }
    .encode(&mut buf)
    .unwrap();
    host.send_to(&buf[..n], robot).unwrap();
    let mut rx = [0u8; 256];
    let (m, _) = host.recv_from(&mut rx).expect("a status frame");
    let status = match LinkFrame::decode(&rx[..m]).expect("a valid frame").message {
        Message::Status(s) => s,
        other => panic!("{other:?}"),
    };
    println!("status from the C robot side: {status:?}");
    assert_eq!(status.state, RobotState::Armed);
    assert_eq!(status.last_accepted_seq, 41);
    assert_eq!(status.rx_accepted, 1);
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(143));
}
