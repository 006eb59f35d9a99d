//! `harpoon-bench preflight`: passes on `systems/hil-emulated.toml` (both robot sides) and
//! fails, each with its own message and exit code, for no motion capture, a wrong rigid-body id
//! or name, an up-axis mismatch, a silent robot and a round trip above its limit; `run` does
//! the check before it arms (and refuses to arm on a failure), `--skip-preflight` opts out.
//! Each check listens for one second of real time against an emulator on loopback.

mod common;

use harpoon_hil::emu::{self, EmulatorConfig, EmulatorHandle};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// One check at a time (each is real time on loopback; see `tests/hil.rs`).
fn realtime() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

use common::{external, hil_emulated, hil_variant as variant, with_hil};

fn emulator() -> EmulatorHandle {
    emu::start(EmulatorConfig {
        max_runtime: Duration::from_secs(10),
        ..EmulatorConfig::default()
    })
    .expect("emulator starts on loopback")
}

struct Checked {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    json: Option<serde_json::Value>,
}

impl Checked {
    /// The printed verdict of a check (`PASS` / `FAIL`) and its detail.
    fn line(&self, check: &str) -> (&str, &str) {
        self.stdout
            .lines()
            .find_map(|l| {
                let l = l.trim_start();
                let (verdict, rest) = l.split_at_checked(4)?;
                let detail = rest.trim_start().strip_prefix(check)?;
                (verdict == "PASS" || verdict == "FAIL").then_some((verdict, detail.trim_start()))
            })
            .unwrap_or_else(|| panic!("no line for {check}:\n{}", self.stdout))
    }

    fn failed(&self) -> Vec<&str> {
        CHECKS
            .iter()
            .copied()
            .filter(|c| self.line(c).0 == "FAIL")
            .collect()
    }
}

const CHECKS: [&str; 6] = [
    "motion capture",
    "rigid body",
    "release attitude",
    "robot link",
    "robot status",
    "robot clock",
];

fn preflight(system: &Path) -> Checked {
    let out = system.parent().unwrap().join("out");
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(common::bench_bin())
        .args(["preflight", &system.display().to_string(), "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let json = std::fs::read_to_string(out.join("preflight.json"))
        .ok()
        .map(|t| serde_json::from_str(&t).expect("preflight.json is JSON"));
    Checked {
        code: o.status.code(),
        stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        json,
    }
}

#[test]
fn preflight_passes_on_the_emulated_system_through_either_robot_side() {
    let _rt = realtime();
    for side in ["rust", "c"] {
        let system = variant(&format!("pass-{side}"), |b| {
            with_hil(
                b,
                &format!("[unit.hil.emulator]\nrobot_side = \"{side}\"\n"),
            )
        });
        let c = preflight(&system);
        println!("{side}:\n{}", c.stdout);
        assert_eq!(c.code, Some(0), "{side}: {}{}", c.stdout, c.stderr);
        assert!(c.failed().is_empty(), "{}", c.stdout);
        assert!(c
            .stdout
            .contains("pre-flight check passed: ready for the release"));
        let json = c.json.expect("preflight.json written");
        assert_eq!(json["passed"], true);
        let r = &json["units"][0]["report"];
        let rate = r["mocap_rate_hz"].as_f64().unwrap();
        assert!((rate - 200.0).abs() < 2.0, "rate {rate}");
        let link = &r["link"];
        let (pings, pongs) = (
            link["pings"].as_u64().unwrap(),
            link["pongs"].as_u64().unwrap(),
        );
        assert!((95..=101).contains(&pings) && pongs == pings, "{link}");
        let p50 = link["round_trip_p50_ms"].as_f64().unwrap();
        let p99 = link["round_trip_p99_ms"].as_f64().unwrap();
        assert!(p50 > 0.0 && p50 <= p99 && p99 < 10.0, "{link}");
        // The emulator's clock is the host's: no rate error beyond the measurement's.
        let ppm = link["clock_rate_error_ppm"].as_f64().unwrap();
        assert!(ppm.abs() < 2000.0, "{link}");
        // Nothing was armed: the check's log has pings and pongs, no arm, release or command.
        let log =
            std::fs::read_to_string(system.parent().unwrap().join("out/preflight-session.csv"))
                .expect("the check's session log");
        let count = |kind: &str, dir: &str| {
            log.lines()
                .filter(|l| l.contains(&format!(",{dir},link,{kind},")))
                .count()
        };
        assert_eq!(count("ping", "out") as u64, pings);
        assert_eq!(count("pong", "in") as u64, pongs);
        for kind in ["arm", "release", "command", "fire"] {
            assert_eq!(count(kind, "out"), 0, "{kind} sent by the check");
        }
    }
}

#[test]
fn each_failure_has_its_own_message_and_exit_code() {
    let _rt = realtime();
    let silent = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let quiet = silent.local_addr().unwrap();
    let e = emulator();
    let natnet = e.natnet_command_addr();
    let base = hil_emulated();
    type Case<'a> = (&'a str, String, i32, &'a [&'a str], &'a str, &'a str);
    let cases: Vec<Case> = vec![
        (
            "no-mocap",
            external(&base, quiet, quiet),
            8,
            &CHECKS,
            "motion capture",
            "no motion capture from",
        ),
        (
            "wrong-id",
            with_hil(
                &base.replace("rigid_body_id = 1\n", "rigid_body_id = 7\n"),
                "[unit.hil.emulator]\nrigid_body_id = 1\n",
            ),
            8,
            &["rigid body", "release attitude"],
            "rigid body",
            "rigid body 7 is not in the stream; ids seen: 1",
        ),
        (
            "wrong-name",
            with_hil(&base, "rigid_body = \"Harpon\"\n"),
            8,
            &CHECKS[1..],
            "rigid body",
            "Motive describes no rigid body named \"Harpon\"; rigid bodies described: \
             \"Harpoon\" (id 1)",
        ),
        (
            "up-axis",
            with_hil(&base, "[unit.hil.emulator]\nup_axis = \"z\"\n"),
            11,
            &["release attitude"],
            "release attitude",
            "roll 90.0 / pitch 0.0 / yaw 0.0 deg but the release attitude is roll 0.0",
        ),
        (
            "silent-robot",
            external(&base, natnet, quiet),
            8,
            &["robot link", "robot status", "robot clock"],
            "robot link",
            "no answer from the robot at",
        ),
        (
            "slow-link",
            with_hil(&base, "[unit.hil.emulator]\ndelay_ms = 20\n"),
            10,
            &["robot link"],
            "robot link",
            "(limit 10 ms): the round trip is too long",
        ),
    ];
    for (name, text, code, failing, first, want) in cases {
        let system = variant(name, |_| text);
        let c = preflight(&system);
        println!("{name}: exit {:?}\n{}", c.code, c.stdout);
        assert_eq!(c.code, Some(code), "{name}: {}{}", c.stdout, c.stderr);
        assert_eq!(c.failed(), failing.to_vec(), "{name}: {}", c.stdout);
        let (_, detail) = c.line(first);
        assert!(detail.contains(want), "{name}: {detail}");
        assert!(
            c.stdout.contains("pre-flight check FAILED") && c.stdout.contains("do not release"),
            "{name}"
        );
        // The error names the first failed check and its message.
        let err = c
            .stderr
            .lines()
            .find(|l| l.starts_with("harpoon-bench: error:"));
        assert!(
            err.is_some_and(|l| l.contains(&format!(
                "pre-flight check failed, the robot was neither armed nor released: {first}: "
            )) && l.contains(want)),
            "{name}: {}",
            c.stderr
        );
        assert_eq!(c.json.expect("preflight.json written")["passed"], false);
    }
    let slow = std::fs::read_to_string(common::scratch().join("slow-link/out/preflight.json"))
        .expect("the slow link's preflight.json");
    let j: serde_json::Value = serde_json::from_str(&slow).unwrap();
    let p50 = j["units"][0]["report"]["link"]["round_trip_p50_ms"]
        .as_f64()
        .unwrap();
    assert!(
        (20.0..25.0).contains(&p50),
        "emulated 20 ms delay, p50 {p50} ms"
    );
    // The same robot checked twice without a restart: the second session's frames are newer
    // than the first's to the robot's sequence filter (PROTOCOL.md, sequence numbers).
    let twice = variant("twice", |b| external(b, natnet, e.robot_addr()));
    for round in 1..=2 {
        let c = preflight(&twice);
        assert_eq!(c.code, Some(0), "round {round}: {}{}", c.stdout, c.stderr);
    }
    let snap = e.stop();
    assert!(snap.events.released_at.is_none());
    assert_eq!(snap.counts.commands_applied, 0);
    assert_eq!(snap.counts.link_out_of_order, 0, "{:?}", snap.counts);
}

#[test]
fn run_checks_before_it_arms_and_skip_preflight_opts_out() {
    let _rt = realtime();
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let run = |system: &Path, out: &Path, extra: &[&str]| {
        let _ = std::fs::remove_dir_all(out);
        Command::new(common::bench_bin())
            .args(["run", &system.display().to_string(), "--no-plots", "--out"])
            .arg(out)
            .args(extra)
            .env("HARPOON_FMU_DIR", &fmu_dir)
            .output()
            .unwrap()
    };
    // A good system: the check runs on the session that flies, its report is in the summary.
    let good = root().join("systems/hil-emulated.toml");
    let out = common::scratch().join("run-good");
    let o = run(&good, &out, &[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains("pre-flight check of unit 'plant':")
            && stderr.contains("pre-flight check passed"),
        "{stderr}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let checks = s["plant"]["preflight"]["checks"]
        .as_array()
        .expect("preflight in summary");
    assert_eq!(checks.len(), 6);
    assert!(checks.iter().all(|c| c["passed"] == true), "{checks:?}");
    assert!(
        s["t_fire"].as_f64().is_some_and(|t| t > 0.1 && t < 0.4),
        "{s}"
    );
    let log = std::fs::read_to_string(out.join("session.csv")).unwrap();
    let first_ping = log.lines().position(|l| l.contains(",out,link,ping,"));
    let first_arm = log.lines().position(|l| l.contains(",out,link,arm,"));
    assert!(
        first_ping.is_some() && first_arm.is_some() && first_ping < first_arm,
        "pings come before the arm in the flown session"
    );

    // A failed check: not armed, exit 10, the reason first.
    let slow = variant("run-slow", |b| {
        with_hil(b, "[unit.hil.emulator]\ndelay_ms = 20\n")
    });
    let out = slow.parent().unwrap().join("run");
    let o = run(&slow, &out, &[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(10), "{stderr}");
    assert!(
        stderr.contains(
            "harpoon-bench: error: plant: HIL aborted, robot link: pre-flight check failed, the \
             robot was neither armed nor released: robot link: "
        ),
        "{stderr}"
    );
    let log = std::fs::read_to_string(out.join("session.csv")).unwrap();
    assert!(!log.lines().any(|l| l.contains(",out,link,arm,")));

    // Opted out: the same robot flies (the delay is the controller's business then).
    let o = run(&slow, &out, &["--skip-preflight"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{stderr}");
    assert!(!stderr.contains("pre-flight check"), "{stderr}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["plant"]["preflight"].is_null(), "{}", s["plant"]);
    let log = std::fs::read_to_string(out.join("session.csv")).unwrap();
    assert!(!log.lines().any(|l| l.contains(",out,link,ping,")));
}

#[test]
fn bad_settings_and_systems_without_a_hil_unit_are_refused() {
    let (code, _, stderr, _) = common::run_cli(&[
        "preflight",
        &root().join("systems/flip180.toml").display().to_string(),
    ]);
    assert_eq!(code, 4, "{stderr}");
    assert!(
        stderr.contains("has no HIL unit (kind = \"hil\")"),
        "{stderr}"
    );
    for (name, lines, want) in [
        (
            "bad-window",
            "[unit.hil.preflight]\nwindow_s = 0\n",
            "[unit.hil.preflight] window_s = 0 must be between 0.05 and 60 s",
        ),
        (
            "bad-rtt",
            "[unit.hil.preflight]\nmax_round_trip_ms = -1\n",
            "[unit.hil.preflight] max_round_trip_ms = -1 must be a positive time",
        ),
        (
            "bad-key",
            "[unit.hil.preflight]\nmax_rtt = 5\n",
            "unknown field `max_rtt`",
        ),
        (
            "not-this-host",
            "local = \"192.0.2.1\"\n",
            "cannot bind 192.0.2.1 (",
        ),
        (
            "bad-emulator-axis",
            "[unit.hil.emulator]\nup_axis = \"x\"\n",
            "[unit.hil.emulator] up_axis = \"x\": use \"y\" or \"z\"",
        ),
    ] {
        let system = variant(name, |b| with_hil(b, lines));
        let (code, stdout, stderr, _) =
            common::run_cli(&["preflight", &system.display().to_string()]);
        assert_ne!(code, 0, "{name}");
        assert!(stderr.contains(want), "{name}: {stderr}");
        assert!(!stdout.contains("PASS"), "{name}: {stdout}");
        if name == "not-this-host" {
            assert_eq!(code, 8, "{stderr}");
            assert!(stderr.contains("`local` in [unit.hil] must be an address of this host"));
        }
    }
}
