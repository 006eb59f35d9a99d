//! The pre-flight check: before the releaser lets go, one window of listening and pinging
//! ([`HilSession::probe`]) judged against limits, each check with pass or fail and a message
//! that says what to do. `harpoon-bench preflight SYSTEM` runs it alone; `harpoon-bench run`
//! of a HIL system runs it on the session it then flies, between the handshake and the arm.
//!
//! The checks, in order (a check whose inputs are missing is not run and fails):
//! 1. **motion capture**: the NatNet server answers and streams frames, at the nominal rate
//!    (from Motive's frame numbers and timestamps), with few frames lost;
//! 2. **rigid body**: the configured body (id, or name through the data descriptions) is in
//!    the frames, and tracked;
//! 3. **release attitude**: the last pose is within the tolerance of the expected release
//!    attitude (an up-axis mismatch shows as a 90 deg roll);
//! 4. **robot link**: the robot answers the pings; round trip p50 / p99 within the limit;
//! 5. **robot status**: status frames come; the robot is held (not released, gear not fired)
//!    and rejects few of the host's frames;
//! 6. **robot clock**: the robot's clock offset to the host's (from the pongs), and its rate:
//!    a clock that does not count microseconds is refused.

use crate::link::{status_flags, RobotState, RobotStatus};
use crate::session::{HilSession, ProbeReport, ReleaseCheck, SessionConfig, SessionError};
use std::fmt;
use std::time::Duration;

/// The limits the checks judge against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreflightLimits {
    /// How long to listen and ping (the one second).
    pub window: Duration,
    /// Time between pings.
    pub ping_period: Duration,
    /// Largest round trip p99.
    pub max_round_trip: Duration,
    /// Smallest fraction of pings answered.
    pub min_answered: f64,
    /// Largest relative difference of the measured stream rate from the nominal.
    pub rate_tolerance: f64,
    /// Largest fraction of frames lost in the window.
    pub max_frame_loss: f64,
    /// Smallest fraction of the body's frames with tracking valid.
    pub min_tracked: f64,
    /// Largest fraction of the host's frames the robot may reject.
    pub max_rejected: f64,
    /// Largest rate error of the robot's clock against the host's (relative).
    pub max_clock_rate_error: f64,
}

impl Default for PreflightLimits {
    fn default() -> Self {
        Self {
            window: Duration::from_secs(1),
            ping_period: Duration::from_millis(10),
            max_round_trip: Duration::from_millis(10),
            min_answered: 0.5,
            rate_tolerance: 0.05,
            max_frame_loss: 0.25,
            min_tracked: 0.95,
            max_rejected: 0.05,
            max_clock_rate_error: 0.01,
        }
    }
}

/// Which check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckKind {
    /// The NatNet stream and its rate.
    MotionCapture,
    /// The robot's rigid body seen and tracked.
    RigidBody,
    /// The pose against the release attitude.
    ReleaseAttitude,
    /// Pongs and the round trip.
    RobotLink,
    /// The robot's status frames.
    RobotStatus,
    /// The robot's clock offset and rate.
    RobotClock,
}

impl CheckKind {
    /// Every check, in the order they are reported.
    pub const ALL: [CheckKind; 6] = [
        CheckKind::MotionCapture,
        CheckKind::RigidBody,
        CheckKind::ReleaseAttitude,
        CheckKind::RobotLink,
        CheckKind::RobotStatus,
        CheckKind::RobotClock,
    ];

    /// The name printed.
    pub fn name(self) -> &'static str {
        match self {
            CheckKind::MotionCapture => "motion capture",
            CheckKind::RigidBody => "rigid body",
            CheckKind::ReleaseAttitude => "release attitude",
            CheckKind::RobotLink => "robot link",
            CheckKind::RobotStatus => "robot status",
            CheckKind::RobotClock => "robot clock",
        }
    }
}

/// One check's verdict.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Check {
    /// Which check.
    pub kind: CheckKind,
    /// Whether it passed.
    pub passed: bool,
    /// What was measured, and on a failure what to do.
    pub detail: String,
}

/// What the robot link measured (absent values were not measurable).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct LinkMeasures {
    /// Pings sent.
    pub pings: u64,
    /// Pongs received.
    pub pongs: u64,
    /// Round trip median (ms).
    pub round_trip_p50_ms: Option<f64>,
    /// Round trip 99th percentile (ms).
    pub round_trip_p99_ms: Option<f64>,
    /// Largest round trip (ms).
    pub round_trip_max_ms: Option<f64>,
    /// The robot's clock minus the host's (ms), from the pong with the shortest round trip.
    pub clock_offset_ms: Option<f64>,
    /// Its uncertainty: half that round trip (ms).
    pub clock_offset_uncertainty_ms: Option<f64>,
    /// The robot clock's rate error against the host's (ppm), fitted over the window.
    pub clock_rate_error_ppm: Option<f64>,
}

/// The pre-flight check's result.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PreflightReport {
    /// Every check, in [`CheckKind::ALL`] order.
    pub checks: Vec<Check>,
    /// The stream's measured rate (Hz).
    pub mocap_rate_hz: Option<f64>,
    /// Fraction of frames lost in the window.
    pub mocap_frame_loss: Option<f64>,
    /// The link's measures.
    pub link: LinkMeasures,
    /// The robot's last status, as it reported it.
    #[serde(skip)]
    pub robot_status: Option<RobotStatus>,
}

impl PreflightReport {
    /// Whether every check passed.
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.passed)
    }

    /// The first check that failed.
    pub fn first_failure(&self) -> Option<&Check> {
        self.checks.iter().find(|c| !c.passed)
    }

    /// A report of a session that could not be connected: `failed` fails with `detail`, the
    /// checks after it are not run.
    pub fn not_connected(failed: CheckKind, detail: String) -> Self {
        let mut checks = Vec::new();
        let mut reached = false;
        for kind in CheckKind::ALL {
            if kind == failed {
                reached = true;
                checks.push(Check {
                    kind,
                    passed: false,
                    detail: detail.clone(),
                });
            } else if reached {
                checks.push(not_run(kind, "the session could not start"));
            } else {
                checks.push(Check {
                    kind,
                    passed: true,
                    detail: "the server answered (its stream was not measured: the session \
                             stopped at the next check)"
                        .into(),
                });
            }
        }
        Self {
            checks,
            mocap_rate_hz: None,
            mocap_frame_loss: None,
            link: LinkMeasures::default(),
            robot_status: None,
        }
    }
}

impl fmt::Display for PreflightReport {
    /// One line per check, `PASS`/`FAIL`, then the verdict.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for c in &self.checks {
            writeln!(
                f,
                "  {}  {:<17} {}",
                if c.passed { "PASS" } else { "FAIL" },
                c.kind.name(),
                c.detail
            )?;
        }
        let failed = self.checks.iter().filter(|c| !c.passed).count();
        if failed == 0 {
            write!(f, "pre-flight check passed: ready for the release")
        } else {
            write!(
                f,
                "pre-flight check FAILED ({failed} of {} checks): do not release",
                self.checks.len()
            )
        }
    }
}

fn not_run(kind: CheckKind, why: &str) -> Check {
    Check {
        kind,
        passed: false,
        detail: format!("not checked: {why}"),
    }
}

/// The `q`-quantile of sorted samples (nearest rank).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// Least-squares slope of `y` over `x`; `None` for fewer than two distinct `x`.
fn slope(points: &[(f64, f64)]) -> Option<f64> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / n, b + y / n));
    let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(a, b), (x, y)| {
        (a + (x - mx) * (y - my), b + (x - mx) * (x - mx))
    });
    (sxx > 0.0).then(|| sxy / sxx)
}

fn state_name(s: RobotState) -> &'static str {
    match s {
        RobotState::Idle => "idle",
        RobotState::Armed => "armed",
        RobotState::Flying => "flying",
        RobotState::Stopped => "stopped",
    }
}

/// Judges a probe. `cfg` is the session's configuration (addresses, rigid body, nominal rate,
/// release attitude; no release check means upright within 30 deg), with the rigid body's id
/// as the session resolved it.
pub fn judge(
    probe: &ProbeReport,
    cfg: &SessionConfig,
    limits: &PreflightLimits,
) -> PreflightReport {
    let rigid_body_id = cfg.rigid_body_id;
    let mut checks = Vec::new();
    let window_s = probe.window.as_secs_f64();
    let body = match &cfg.rigid_body_name {
        Some(name) => format!("rigid body {rigid_body_id} ({name:?})"),
        None => format!("rigid body {rigid_body_id}"),
    };

    // 1. Motion capture.
    let server = probe
        .server
        .as_ref()
        .map(|(app, v)| format!("{app} (NatNet {v})"))
        .unwrap_or_else(|| "the NatNet server".into());
    let (rate, loss) = match probe.frame_span {
        Some(((n0, t0), (n1, t1))) if n1 > n0 && t1 > t0 => {
            let span = f64::from(n1) - f64::from(n0);
            let expected = span + 1.0;
            (
                Some(span / (t1 - t0)),
                Some((1.0 - probe.frames as f64 / expected).max(0.0)),
            )
        }
        _ => (None, None),
    };
    let nominal = cfg.mocap_rate_hz;
    checks.push(match (rate, loss) {
        _ if probe.frames == 0 => Check {
            kind: CheckKind::MotionCapture,
            passed: false,
            detail: format!(
                "{server} at {} answered but sent no frame of data in {window_s:.1} s{}: enable \
                 streaming in Motive (Streaming pane: Broadcast Frame Data) and check unicast / \
                 multicast (`multicast` in [unit.hil]) and the firewall",
                cfg.natnet_server,
                if probe.frames_rejected > 0 {
                    format!(" ({} frames could not be parsed)", probe.frames_rejected)
                } else {
                    String::new()
                }
            ),
        },
        (Some(rate), Some(loss)) => {
            let rate_ok = (rate / nominal - 1.0).abs() <= limits.rate_tolerance;
            let loss_ok = loss <= limits.max_frame_loss;
            let measured = format!(
                "{server}: {rate:.1} Hz (nominal {nominal} Hz), {} frames in {window_s:.2} s, \
                 {:.1} % lost",
                probe.frames,
                loss * 100.0
            );
            Check {
                kind: CheckKind::MotionCapture,
                passed: rate_ok && loss_ok,
                detail: if !rate_ok {
                    format!(
                        "{measured}: the stream's rate differs from mocap_rate_hz by more than \
                         {:.0} %; set the camera rate in Motive, or mocap_rate_hz (and the \
                         step_size = 1 / rate) in the system file",
                        limits.rate_tolerance * 100.0
                    )
                } else if !loss_ok {
                    format!(
                        "{measured}: more than {:.0} % of the frames are lost on the way; check \
                         the network (a wired link to the Motive PC)",
                        limits.max_frame_loss * 100.0
                    )
                } else {
                    measured
                },
            }
        }
        _ => Check {
            kind: CheckKind::MotionCapture,
            passed: false,
            detail: format!(
                "{server}: {} frames in {window_s:.1} s without increasing frame numbers and \
                 timestamps; the stream's rate cannot be measured (is Motive paused on one \
                 frame?)",
                probe.frames
            ),
        },
    });

    // 2. Rigid body.
    checks.push(if probe.frames == 0 {
        not_run(CheckKind::RigidBody, "no frames")
    } else if probe.frames_with_body == 0 {
        let ids = if probe.ids_seen.is_empty() {
            "none (enable rigid-body streaming in Motive)".to_string()
        } else {
            probe
                .ids_seen
                .iter()
                .map(i32::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        };
        Check {
            kind: CheckKind::RigidBody,
            passed: false,
            detail: format!(
                "{body} is not in the stream; ids seen: {ids} (in {} frames); set rigid_body_id \
                 (or rigid_body) in [unit.hil] to the robot's rigid body in Motive",
                probe.frames
            ),
        }
    } else {
        let tracked = probe.frames_tracked as f64 / probe.frames_with_body as f64;
        let measured = format!(
            "{body}: in {} of {} frames, tracked in {}",
            probe.frames_with_body, probe.frames, probe.frames_tracked
        );
        if tracked >= limits.min_tracked {
            Check {
                kind: CheckKind::RigidBody,
                passed: true,
                detail: measured,
            }
        } else {
            Check {
                kind: CheckKind::RigidBody,
                passed: false,
                detail: format!(
                    "{measured} ({:.0} %, less than {:.0} %): check its markers and the cameras' \
                     view of the robot in the releaser",
                    tracked * 100.0,
                    limits.min_tracked * 100.0
                ),
            }
        }
    });

    // 3. Release attitude.
    let release = cfg.release_check.unwrap_or(ReleaseCheck {
        attitude: [0.0; 3],
        tolerance: 30f64.to_radians(),
    });
    checks.push(match probe.last_pose {
        None => not_run(CheckKind::ReleaseAttitude, "no tracked pose"),
        Some(pose) => {
            let expected = release.attitude.map(f64::to_degrees);
            match release.verify(pose.q) {
                None => {
                    let (measured, angle) = release.measure(pose.q);
                    let m = measured.map(f64::to_degrees);
                    Check {
                        kind: CheckKind::ReleaseAttitude,
                        passed: true,
                        detail: format!(
                            "roll {:.1} / pitch {:.1} / yaw {:.1} deg: {:.1} deg from the release \
                             attitude [{:.1}, {:.1}, {:.1}] (tolerance {:.1} deg)",
                            m[0] + 0.0,
                            m[1] + 0.0,
                            m[2] + 0.0,
                            angle.to_degrees(),
                            expected[0],
                            expected[1],
                            expected[2],
                            release.tolerance.to_degrees()
                        ),
                    }
                }
                Some(refusal) => {
                    let mut detail = refusal.to_string();
                    if let crate::session::AbortReason::PoseRefused { angle, .. } = refusal {
                        let deg = angle.to_degrees();
                        if (80.0..=100.0).contains(&deg) {
                            detail.push_str(
                                "; a 90 deg error is the signature of an up-axis mismatch: \
                                 Motive streams Z-up while up_axis = \"y\", or the reverse",
                            );
                        }
                    }
                    Check {
                        kind: CheckKind::ReleaseAttitude,
                        passed: false,
                        detail: detail.replace(": not armed and not released", ""),
                    }
                }
            }
        }
    });

    // 4. Robot link.
    let mut rtt: Vec<f64> = probe.pongs.iter().map(|p| p.round_trip_us).collect();
    rtt.sort_by(f64::total_cmp);
    let mut link = LinkMeasures {
        pings: probe.pings,
        pongs: probe.pongs.len() as u64,
        ..LinkMeasures::default()
    };
    if !rtt.is_empty() {
        link.round_trip_p50_ms = Some(quantile(&rtt, 0.5) / 1e3);
        link.round_trip_p99_ms = Some(quantile(&rtt, 0.99) / 1e3);
        link.round_trip_max_ms = rtt.last().map(|x| x / 1e3);
    }
    let answered = if probe.pings > 0 {
        link.pongs as f64 / probe.pings as f64
    } else {
        0.0
    };
    let limit_ms = limits.max_round_trip.as_secs_f64() * 1e3;
    checks.push(match (link.round_trip_p50_ms, link.round_trip_p99_ms) {
        (Some(p50), Some(p99)) => {
            let measured = format!(
                "{} of {} pings answered; round trip p50 {p50:.2} ms, p99 {p99:.2} ms (limit \
                 {limit_ms} ms)",
                link.pongs, link.pings
            );
            if p99 > limit_ms {
                Check {
                    kind: CheckKind::RobotLink,
                    passed: false,
                    detail: format!(
                        "{measured}: the round trip is too long for the control loop; check the \
                         network to the robot (Wi-Fi power saving, congestion, distance), or \
                         raise max_round_trip_ms in [unit.hil.preflight] if the controller's \
                         loop delay covers it"
                    ),
                }
            } else if answered < limits.min_answered {
                Check {
                    kind: CheckKind::RobotLink,
                    passed: false,
                    detail: format!(
                        "{measured}: fewer than {:.0} % of the pings were answered; the link \
                         loses frames",
                        limits.min_answered * 100.0
                    ),
                }
            } else {
                Check {
                    kind: CheckKind::RobotLink,
                    passed: true,
                    detail: measured,
                }
            }
        }
        _ => Check {
            kind: CheckKind::RobotLink,
            passed: false,
            detail: if probe.statuses > 0 {
                format!(
                    "the robot at {} sends status frames but answered none of {} pings: its \
                     firmware predates ping (link frame 0x07); update it from hil/firmware",
                    cfg.robot, probe.pings
                )
            } else {
                format!(
                    "no answer from the robot at {}: none of {} pings in {window_s:.1} s was \
                     answered and no status came; is it powered, on this network at that \
                     address (robot in [unit.hil]), and running the link firmware?",
                    cfg.robot, probe.pings
                )
            },
        },
    });

    // 5. Robot status.
    checks.push(match (probe.first_status, probe.last_status) {
        (Some(first), Some(last)) => {
            let rejected = last.rx_rejected.wrapping_sub(first.rx_rejected);
            let sent = probe.pings.max(1);
            let measured = format!(
                "{} (flags {:#04x}), theta {:.3} rad, theta_dot {:.2} rad/s, tau {:.4} N m; \
                 {} statuses; the robot accepted {} frames, rejected {} in the window",
                state_name(last.state),
                last.flags,
                last.theta,
                last.theta_dot,
                last.tau,
                probe.statuses,
                last.rx_accepted,
                rejected
            );
            let problem = if last.flags & status_flags::RELEASED != 0
                || last.state == RobotState::Flying
            {
                Some("it reports itself released: put it back in the releaser and restart it")
            } else if last.flags & status_flags::GEAR_FIRED != 0 {
                Some("it reports the landing gear fired: reload the gear and restart the robot")
            } else if rejected as f64 > limits.max_rejected * sent as f64 {
                Some("it rejects the host's frames (bad CRC, duplicates or order): check the link")
            } else {
                None
            };
            match problem {
                None => Check {
                    kind: CheckKind::RobotStatus,
                    passed: true,
                    detail: format!("{measured}; held, ready to arm"),
                },
                Some(p) => Check {
                    kind: CheckKind::RobotStatus,
                    passed: false,
                    detail: format!("{measured}: {p}"),
                },
            }
        }
        _ => Check {
            kind: CheckKind::RobotStatus,
            passed: false,
            detail: format!(
                "no status frame from the robot at {} in {window_s:.1} s",
                cfg.robot
            ),
        },
    });

    // 6. Robot clock.
    let best = probe
        .pongs
        .iter()
        .min_by(|a, b| a.round_trip_us.total_cmp(&b.round_trip_us));
    checks.push(match best {
        None => not_run(CheckKind::RobotClock, "no pong"),
        Some(best) => {
            link.clock_offset_ms = Some(best.clock_offset_us / 1e3);
            link.clock_offset_uncertainty_ms = Some(best.round_trip_us / 2e3);
            // The offset's slope over the host's time is the robot clock's rate error; the
            // pongs with the shorter half of the round trips carry the least jitter.
            let median = quantile(&rtt, 0.5);
            let points: Vec<(f64, f64)> = probe
                .pongs
                .iter()
                .filter(|p| p.round_trip_us <= median)
                .map(|p| (p.sent_s, p.clock_offset_us * 1e-6))
                .collect();
            let rate = slope(&points);
            link.clock_rate_error_ppm = rate.map(|r| r * 1e6);
            let measured = format!(
                "robot clock - host clock = {:.3} ms (+- {:.3} ms){}",
                best.clock_offset_us / 1e3,
                best.round_trip_us / 2e3,
                rate.map(|r| format!(", rate error {:.0} ppm", r * 1e6))
                    .unwrap_or_default()
            );
            match rate {
                Some(r) if r.abs() > limits.max_clock_rate_error => Check {
                    kind: CheckKind::RobotClock,
                    passed: false,
                    detail: format!(
                        "{measured}: the robot's timestamps do not advance at 1 us per us \
                         (PROTOCOL.md: u64 microseconds of a monotonic clock); fix the port's \
                         clock callback"
                    ),
                },
                _ => Check {
                    kind: CheckKind::RobotClock,
                    passed: true,
                    detail: measured,
                },
            }
        }
    });

    PreflightReport {
        checks,
        mocap_rate_hz: rate,
        mocap_frame_loss: loss,
        link,
        robot_status: probe.last_status,
    }
}

/// Probes an open session (state `Connected`) and judges it: the check `run` does before it
/// arms. `Err` only for a socket error or an operator stop.
pub fn check_session(
    session: &mut HilSession,
    limits: &PreflightLimits,
) -> Result<PreflightReport, SessionError> {
    let grace = limits.max_round_trip.max(Duration::from_millis(20));
    let probe = session.probe(limits.window, limits.ping_period, grace)?;
    Ok(judge(&probe, session.config(), limits))
}

/// The stand-alone check: connects, probes, judges and closes (motor never armed). A session
/// that cannot start fails the check it belongs to (no server answer: motion capture; an
/// unknown rigid-body name: rigid body), with the checks after it not run.
pub fn run(cfg: SessionConfig, limits: &PreflightLimits) -> Result<PreflightReport, SessionError> {
    let server = cfg.natnet_server;
    let mut session = match HilSession::connect(cfg) {
        Ok(s) => s,
        Err(e) => {
            let kind = match &e {
                SessionError::RigidBodyNameUnknown { .. }
                | SessionError::RigidBodyIdMismatch { .. } => CheckKind::RigidBody,
                SessionError::Timeout { .. }
                | SessionError::NatNet(_)
                | SessionError::UnsupportedVersion(_) => CheckKind::MotionCapture,
                _ => return Err(e),
            };
            let text = e.to_string();
            let text = text.strip_prefix("HIL session: ").unwrap_or(&text);
            let detail = match kind {
                CheckKind::MotionCapture => format!(
                    "no motion capture from {server}: {text}; is Motive running with streaming \
                     on, and natnet_server its command address (port 1510)?"
                ),
                _ => text.to_string(),
            };
            return Ok(PreflightReport::not_connected(kind, detail));
        }
    };
    let report = check_session(&mut session, limits)?;
    session.close(Duration::from_millis(20))?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_and_slopes() {
        let s = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&s, 0.5), 2.0);
        assert_eq!(quantile(&s, 0.99), 4.0);
        assert_eq!(quantile(&s, 0.0), 1.0);
        let line: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, 3.0 * i as f64 + 1.0)).collect();
        assert!((slope(&line).unwrap() - 3.0).abs() < 1e-12);
        assert_eq!(slope(&[(1.0, 2.0)]), None);
        assert_eq!(slope(&[(1.0, 2.0), (1.0, 3.0)]), None);
    }

    #[test]
    fn a_session_that_cannot_start_fails_its_check_and_skips_the_rest() {
        let r = PreflightReport::not_connected(CheckKind::RigidBody, "no such body".into());
        assert!(!r.passed());
        assert_eq!(r.first_failure().unwrap().kind, CheckKind::RigidBody);
        assert!(r.checks[0].passed);
        assert!(r.checks[2..].iter().all(|c| !c.passed));
        let text = r.to_string();
        assert!(text.contains("FAIL  rigid body"), "{text}");
        assert!(text.contains("FAILED (5 of 6 checks)"), "{text}");
    }
}
