//! The hardware-in-the-loop unit: the plant slot of a system filled by the real robot (or its
//! emulator) through `harpoon_hil`'s session: OptiTrack NatNet poses in, robot command frames
//! out. It exposes the plant FMU's variable names (DESIGN section 7) so a system swaps
//! `fmu = "harpoon_plant.fmu"` for `kind = "hil"` and nothing else changes.
//!
//! The loop is paced by the motion capture: `do_step` sends the command and waits for the next
//! pose (the step size should be the mocap period). A stale or missing pose (> 50 ms), a lost
//! link or an operator stop (Ctrl-C) aborts the session: the motor stop is commanded, the gear is
//! never fired on stale data, and the run ends early with the reason, its log complete.
//!
//! With `emulate = true` the unit starts `harpoon-emu`'s emulator in-process on loopback; the
//! gear and momentum outputs (`gear_hit`, `gear_hit_angle`, `t_hit`, `L_x/y/z`) are then the
//! emulator's ground truth. A real robot has no such sensors: they read false / NaN.

use crate::error::{Error, Result};
use crate::fmi2::model_description::{Causality, VariableType};
use crate::fmi2::StepStatus;
use crate::unit::{SimulationUnit, UnitVariable};
use harpoon_hil::emu::{self, EmulatorConfig, EmulatorHandle};
use harpoon_hil::faults::Faults;
use harpoon_hil::natnet::UpAxis;
use harpoon_hil::plant_unit::{HilPlant, INPUTS, OUTPUTS};
use harpoon_hil::session::{AbortReason, SessionConfig, SessionError, SessionReport, SessionState};
use serde::Deserialize;
use std::net::{Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Outputs only the emulator can provide (its plant's ground truth), after the session's own.
const GROUND_TRUTH: [&str; 6] = ["gear_hit", "gear_hit_angle", "t_hit", "L_x", "L_y", "L_z"];

/// Boolean variables among the inputs and outputs.
const BOOLEANS: [&str; 3] = ["fire", "gear_fired", "gear_hit"];

/// The `[unit.hil]` table of a system file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HilSpec {
    /// NatNet server command address, `host:port` (Motive: port 1510). Not used with `emulate`.
    #[serde(default)]
    pub natnet_server: Option<String>,
    /// The robot's link address, `host:port`. Not used with `emulate`.
    #[serde(default)]
    pub robot: Option<String>,
    /// Local IPv4 address to bind (default 127.0.0.1; the host's address on the robot's network
    /// for a real session).
    #[serde(default)]
    pub local: Option<String>,
    /// Receive the frames from this multicast group, `group:port` (Motive's default
    /// transmission: `"239.255.42.99:1511"`); absent: Motive set to unicast.
    #[serde(default)]
    pub multicast: Option<String>,
    /// Streaming id of the robot's rigid body in Motive.
    #[serde(default = "default_rigid_body")]
    pub rigid_body_id: i32,
    /// Up axis of the stream: `"y"` (Motive's default) or `"z"`.
    #[serde(default = "default_up")]
    pub up_axis: String,
    /// Nominal motion-capture rate (Hz).
    #[serde(default = "default_rate")]
    pub mocap_rate_hz: f64,
    /// Session log (CSV of every frame in and out), relative to the output directory
    /// (default `session.csv`).
    #[serde(default)]
    pub log: Option<String>,
    /// Start the robot emulator in-process on loopback instead of talking to a robot.
    #[serde(default)]
    pub emulate: bool,
    /// Fault injection of the emulator.
    #[serde(default)]
    pub emulator: EmulatorSpec,
}

/// Fault injection of the in-process emulator (`[unit.hil.emulator]`).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmulatorSpec {
    /// Probability of losing a datagram, on every channel.
    #[serde(default)]
    pub loss: f64,
    /// Probability of corrupting a datagram, on every channel.
    #[serde(default)]
    pub corrupt: f64,
    /// Uniform random delay in [0, jitter] (ms) on the mocap frames.
    #[serde(default)]
    pub jitter_ms: f64,
    /// Mocap dropout windows `[start, end]` in seconds after the release.
    #[serde(default)]
    pub dropouts: Vec<[f64; 2]>,
    /// Fault generator seed.
    #[serde(default)]
    pub seed: u64,
}

fn default_rigid_body() -> i32 {
    1
}
fn default_up() -> String {
    "y".into()
}
fn default_rate() -> f64 {
    200.0
}

/// The HIL plant unit.
pub struct HilUnit {
    name: String,
    spec: HilSpec,
    log_path: PathBuf,
    vars: Vec<UnitVariable>,
    inputs: [f64; 4],
    emulator: Option<EmulatorHandle>,
    plant: Option<HilPlant>,
    abort: Option<String>,
    report: Option<SessionReport>,
    time: f64,
}

fn bad(unit: &str, detail: impl Into<String>) -> Error {
    Error::UnitUnavailable {
        unit: unit.into(),
        detail: detail.into(),
    }
}

fn addr(unit: &str, what: &str, text: Option<&str>) -> Result<SocketAddr> {
    let text = text.ok_or_else(|| {
        bad(
            unit,
            format!("[unit.hil] needs {what} = \"HOST:PORT\" (or emulate = true)"),
        )
    })?;
    text.parse().map_err(|e| {
        bad(
            unit,
            format!("[unit.hil] {what} = \"{text}\" is not HOST:PORT ({e})"),
        )
    })
}

impl HilUnit {
    /// A HIL unit named `name`; `out_dir` is where its session log goes.
    pub fn new(name: &str, spec: HilSpec, out_dir: &Path) -> Result<HilUnit> {
        match spec.up_axis.as_str() {
            "y" | "Y" | "z" | "Z" => {}
            other => {
                return Err(bad(
                    name,
                    format!(
                        "[unit.hil] up_axis = \"{other}\": use \"y\" (Motive's default) or \"z\""
                    ),
                ))
            }
        }
        if !(spec.mocap_rate_hz.is_finite() && spec.mocap_rate_hz > 0.0) {
            return Err(bad(
                name,
                format!(
                    "[unit.hil] mocap_rate_hz = {} must be a positive rate",
                    spec.mocap_rate_hz
                ),
            ));
        }
        let mut vars = Vec::new();
        let mut push = |n: &str, causality: Causality| {
            let kind = if BOOLEANS.contains(&n) {
                VariableType::Boolean
            } else {
                VariableType::Real
            };
            vars.push(UnitVariable {
                name: n.into(),
                vr: vars.len() as u32,
                kind,
                causality,
                feedthrough: Vec::new(),
                unit: None,
            });
        };
        for n in INPUTS {
            push(n, Causality::Input);
        }
        for n in OUTPUTS.iter().chain(GROUND_TRUTH.iter()) {
            push(n, Causality::Output);
        }
        let log_path = out_dir.join(spec.log.as_deref().unwrap_or("session.csv"));
        Ok(HilUnit {
            name: name.into(),
            spec,
            log_path,
            vars,
            inputs: [0.0; 4],
            emulator: None,
            plant: None,
            abort: None,
            report: None,
            time: 0.0,
        })
    }

    fn up_axis(&self) -> UpAxis {
        if self.spec.up_axis.eq_ignore_ascii_case("z") {
            UpAxis::Z
        } else {
            UpAxis::Y
        }
    }

    fn session_config(&mut self) -> Result<SessionConfig> {
        let (server, robot) = if self.spec.emulate {
            let e = &self.spec.emulator;
            let faults = Faults {
                loss: e.loss,
                corrupt: e.corrupt,
                ..Faults::NONE
            };
            let config = EmulatorConfig {
                mocap_rate_hz: self.spec.mocap_rate_hz,
                up_axis: self.up_axis(),
                rigid_body_id: self.spec.rigid_body_id,
                mocap_faults: Faults {
                    jitter: Duration::from_secs_f64(e.jitter_ms.max(0.0) / 1e3),
                    ..faults
                },
                command_faults: faults,
                status_faults: faults,
                dropouts: e.dropouts.iter().map(|w| (w[0], w[1])).collect(),
                seed: e.seed,
                ..EmulatorConfig::default()
            };
            let handle = emu::start(config)
                .map_err(|e| bad(&self.name, format!("cannot start the emulator: {e}")))?;
            let pair = (handle.natnet_command_addr(), handle.robot_addr());
            self.emulator = Some(handle);
            pair
        } else {
            (
                addr(
                    &self.name,
                    "natnet_server",
                    self.spec.natnet_server.as_deref(),
                )?,
                addr(&self.name, "robot", self.spec.robot.as_deref())?,
            )
        };
        let mut cfg = SessionConfig::new(server, robot);
        if let Some(local) = &self.spec.local {
            cfg.local = local.parse::<Ipv4Addr>().map_err(|e| {
                bad(
                    &self.name,
                    format!("[unit.hil] local = \"{local}\" is not an IPv4 address ({e})"),
                )
            })?;
        }
        if let Some(m) = &self.spec.multicast {
            cfg.multicast = Some(m.parse::<std::net::SocketAddrV4>().map_err(|e| {
                bad(
                    &self.name,
                    format!("[unit.hil] multicast = \"{m}\" is not GROUP:PORT ({e}); Motive: 239.255.42.99:1511"),
                )
            })?);
        }
        cfg.rigid_body_id = self.spec.rigid_body_id;
        cfg.up_axis = self.up_axis();
        cfg.mocap_rate_hz = self.spec.mocap_rate_hz;
        if let Some(dir) = self.log_path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        cfg.log_path = Some(self.log_path.clone());
        Ok(cfg)
    }

    /// The [`GROUND_TRUTH`] outputs, in that order, from one emulator snapshot.
    fn ground_truth(&self) -> [f64; GROUND_TRUTH.len()] {
        let Some(e) = &self.emulator else {
            return [0.0, f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN];
        };
        let o = e.snapshot().outputs;
        [
            f64::from(u8::from(o.gear_hit)),
            o.gear_hit_angle,
            o.t_hit,
            o.l[0],
            o.l[1],
            o.l[2],
        ]
    }

    /// The value of `vr`; `truth` caches one emulator snapshot for the whole get call.
    fn value(&self, vr: u32, truth: &mut Option<[f64; GROUND_TRUTH.len()]>) -> Result<f64> {
        let var = self
            .vars
            .get(vr as usize)
            .ok_or_else(|| bad(&self.name, format!("no variable with value reference {vr}")))?;
        if let Some(i) = INPUTS.iter().position(|n| *n == var.name) {
            return Ok(self.inputs[i]);
        }
        if let Some(i) = GROUND_TRUTH.iter().position(|n| *n == var.name) {
            return Ok(truth.get_or_insert_with(|| self.ground_truth())[i]);
        }
        Ok(self
            .plant
            .as_ref()
            .and_then(|p| p.output(&var.name))
            .unwrap_or(f64::NAN))
    }

    fn set(&mut self, vr: u32, x: f64) -> Result<()> {
        let var = self
            .vars
            .get(vr as usize)
            .ok_or_else(|| bad(&self.name, format!("no variable with value reference {vr}")))?;
        let i = INPUTS
            .iter()
            .position(|n| *n == var.name)
            .ok_or_else(|| bad(&self.name, format!("{} is not an input", var.name)))?;
        if !x.is_finite() {
            return Err(Error::NonFinite {
                unit: self.name.clone(),
                variable: var.name.clone(),
                value: x,
                time: self.time,
            });
        }
        self.inputs[i] = x;
        Ok(())
    }

    /// The session's report as JSON (timing, counts, abort reason), once the run has ended.
    pub fn report_json(&self) -> Option<serde_json::Value> {
        let mut v = self.report.as_ref()?.to_json();
        if let (Some(obj), Some(e)) = (v.as_object_mut(), &self.emulator) {
            let counts = format!("{:?}", e.snapshot().counts);
            obj.insert("emulator_counts".into(), counts.into());
        }
        if let (Some(obj), Some(a)) = (v.as_object_mut(), &self.abort) {
            obj.insert("abort".into(), a.clone().into());
        }
        v.as_object_mut()
            .map(|o| o.insert("log".into(), self.log_path.display().to_string().into()));
        Some(v)
    }

    /// Ends the session: a SIGINT or SIGTERM ([`crate::stop`]) is an operator stop (motor stop
    /// sent, abort logged), otherwise it finishes normally.
    fn close(&mut self) {
        if let Some(mut plant) = self.plant.take() {
            if let Some(signal) = crate::stop::requested() {
                let session = plant.session();
                if !matches!(session.state(), SessionState::Done | SessionState::Aborted) {
                    session.abort(AbortReason::Operator);
                    if self.abort.is_none() {
                        self.abort = Some(format!(
                            "session aborted by the operator ({}): {:?}",
                            signal.name(),
                            AbortReason::Operator
                        ));
                    }
                }
            }
            match plant.finish() {
                Ok(r) => self.report = Some(r),
                Err(e) => {
                    if self.abort.is_none() {
                        self.abort = Some(format!("closing the session failed: {e}"));
                    }
                }
            }
        }
    }
}

impl SimulationUnit for HilUnit {
    fn name(&self) -> &str {
        &self.name
    }

    fn variables(&self) -> &[UnitVariable] {
        &self.vars
    }

    fn setup(&mut self, start_time: f64, _stop_time: Option<f64>) -> Result<()> {
        self.time = start_time;
        Ok(())
    }

    fn enter_initialization(&mut self) -> Result<()> {
        Ok(())
    }

    /// Connects, arms and releases the robot: the run starts at the release.
    fn exit_initialization(&mut self) -> Result<()> {
        let cfg = self.session_config()?;
        let plant = HilPlant::start(cfg).map_err(|e| bad(&self.name, e.to_string()))?;
        self.plant = Some(plant);
        Ok(())
    }

    fn do_step(&mut self, t: f64, dt: f64) -> Result<StepStatus> {
        let Some(plant) = self.plant.as_mut() else {
            return Err(bad(&self.name, "do_step before the session started"));
        };
        if crate::stop::requested().is_some() {
            // SIGINT / SIGTERM: the operator stop; the session aborts at this step.
            plant
                .session()
                .operator_stop_flag()
                .store(true, Ordering::SeqCst);
        }
        for (i, n) in INPUTS.iter().enumerate() {
            plant.set_input(n, self.inputs[i]);
        }
        match plant.do_step(dt) {
            Ok(()) => {
                self.time = t + dt;
                Ok(StepStatus::Completed)
            }
            Err(SessionError::Aborted(reason)) => {
                self.abort = Some(format!("session aborted at t = {t} s: {reason:?}"));
                self.close();
                Ok(StepStatus::Discarded {
                    terminated: true,
                    last_successful_time: Some(t),
                })
            }
            Err(e) => Err(bad(&self.name, e.to_string())),
        }
    }

    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        let mut truth = None;
        for (vr, v) in vrs.iter().zip(values.iter_mut()) {
            *v = self.value(*vr, &mut truth)?;
        }
        Ok(())
    }

    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        for (vr, v) in vrs.iter().zip(values) {
            self.set(*vr, *v)?;
        }
        Ok(())
    }

    fn get_integer(&mut self, vrs: &[u32], _values: &mut [i32]) -> Result<()> {
        Err(bad(
            &self.name,
            format!("has no Integer variables (asked for {vrs:?})"),
        ))
    }

    fn set_integer(&mut self, vrs: &[u32], _values: &[i32]) -> Result<()> {
        Err(bad(
            &self.name,
            format!("has no Integer variables (asked for {vrs:?})"),
        ))
    }

    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<()> {
        let mut truth = None;
        for (vr, v) in vrs.iter().zip(values.iter_mut()) {
            *v = self.value(*vr, &mut truth)? != 0.0;
        }
        Ok(())
    }

    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        for (vr, v) in vrs.iter().zip(values) {
            self.set(*vr, f64::from(u8::from(*v)))?;
        }
        Ok(())
    }

    fn get_string(&mut self, vrs: &[u32]) -> Result<Vec<String>> {
        Err(bad(
            &self.name,
            format!("has no String variables (asked for {vrs:?})"),
        ))
    }

    fn set_string(&mut self, vrs: &[u32], _values: &[&str]) -> Result<()> {
        Err(bad(
            &self.name,
            format!("has no String variables (asked for {vrs:?})"),
        ))
    }

    /// Ends the session (motor stop) and keeps its report; stops the emulator last.
    fn terminate(&mut self) -> Result<()> {
        self.close();
        Ok(())
    }

    fn run_report(&self) -> Option<serde_json::Value> {
        self.report_json()
    }
}

impl Drop for HilUnit {
    fn drop(&mut self) {
        self.close();
        if let Some(e) = self.emulator.take() {
            e.stop();
        }
    }
}
