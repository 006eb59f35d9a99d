//! Multicast reception (Motive's default transmission, group 239.255.42.99): the emulator streams
//! to the group only, the session joins it. Multicast must not leave this machine. Where it can
//! (root and iproute2), the test re-runs itself inside a private network namespace it creates
//! (`ip netns`), whose only interface is its own loopback with a multicast route. Elsewhere it
//! runs in the machine's namespace: the emulator binds only loopback addresses, and Linux sends
//! multicast from a socket bound to 127.0.0.1 out of `lo` (the interface that owns the source
//! address), so nothing reaches a real network there either (checked: eth0's transmit counter
//! did not move over a run of 48 datagrams).

use harpoon_hil::emu::{self, EmulatorConfig};
use harpoon_hil::session::{HilSession, SessionConfig, SessionState};
use std::net::{Ipv4Addr, SocketAddrV4};
use std::process::Command;
use std::time::Duration;

const INSIDE: &str = "HARPOON_HIL_IN_NETNS";
const GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 42, 99);

/// Deletes the namespace however the test ends.
struct Namespace(String);

impl Drop for Namespace {
    fn drop(&mut self) {
        let _ = Command::new("ip").args(["netns", "del", &self.0]).status();
    }
}

fn ip(args: &[&str]) -> bool {
    Command::new("ip")
        .args(args)
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

/// A short released session fed by multicast only, to the group at `port`.
fn session_over_multicast(port: u16) {
    let emu = emu::start(EmulatorConfig {
        multicast: Some(SocketAddrV4::new(GROUP, port)),
        max_runtime: Duration::from_secs(5),
        ..EmulatorConfig::default()
    })
    .expect("emulator starts");
    let mut cfg = SessionConfig::new(emu.natnet_command_addr(), emu.robot_addr());
    cfg.multicast = Some(SocketAddrV4::new(GROUP, port));
    let mut s = HilSession::connect(cfg).expect("handshake, then frames from the group");
    let p0 = s.wait_pose().expect("a pose arrives over multicast");
    assert!((p0.position[2] - 1.6).abs() < 1e-5, "{:?}", p0.position);
    s.arm().unwrap();
    s.release().unwrap();
    for _ in 0..40 {
        s.step([0.0, 30.0, 0.0])
            .expect("fresh multicast poses every 5 ms");
    }
    s.finish();
    std::thread::sleep(Duration::from_millis(20));
    let snap = emu.stop();
    let r = s.close(Duration::from_millis(30)).unwrap();
    println!(
        "multicast: {} poses, {} datagrams sent to {GROUP}:{port}",
        r.counts.poses, snap.counts.mocap_datagrams_sent
    );
    assert_eq!(r.state, SessionState::Done);
    assert!(r.counts.poses >= 40);
}

#[test]
fn frames_multicast_to_the_group_reach_the_session() {
    if std::env::var_os(INSIDE).is_some() {
        session_over_multicast(1511);
        return;
    }
    let ns = Namespace(format!("harpoon-mc-{}", std::process::id()));
    if !ip(&["netns", "add", &ns.0]) {
        // Not isolated: a free port rather than Motive's 1511, which a local NatNet tool (or a
        // concurrent run) may hold and to which LAN multicast may be addressed.
        let port = std::net::UdpSocket::bind("0.0.0.0:0")
            .and_then(|s| s.local_addr())
            .expect("a free UDP port")
            .port();
        println!(
            "NOT ISOLATED: no network namespace (needs root and iproute2); multicast on this \
             machine's loopback, group port {port}"
        );
        session_over_multicast(port);
        return;
    }
    for cmd in [
        &["link", "set", "lo", "up"][..],
        &["link", "set", "lo", "multicast", "on"],
        &["route", "add", "224.0.0.0/4", "dev", "lo"],
    ] {
        let mut args = vec!["netns", "exec", &ns.0, "ip"];
        args.extend_from_slice(cmd);
        assert!(ip(&args), "ip {cmd:?} in the namespace failed");
    }
    let exe = std::env::current_exe().unwrap();
    let out = Command::new("ip")
        .args(["netns", "exec", &ns.0])
        .arg(&exe)
        .args([
            "--exact",
            "frames_multicast_to_the_group_reach_the_session",
            "--nocapture",
        ])
        .env(INSIDE, "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}");
    assert!(
        out.status.success() && stdout.contains("multicast:"),
        "inside the namespace: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
