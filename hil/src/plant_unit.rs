//! [`HilPlant`]: the HIL session behind the plant FMU's variable names (DESIGN section 7), so
//! the bench's unit adapter only maps value references to these names.
//!
//! Inputs: `omega_cmd_x/y/z` (rad/s), `fire` (Boolean as 0/1). Outputs from the motion capture:
//! `q_w q_x q_y q_z`, `R_11 ... R_33` (row-major), `roll pitch yaw pitch_planar` (ZYX), body rates
//! `omega_b_x/y/z` (finite difference of successive fresh attitudes over their HIL times, the
//! mocap clock: `vee(log(R[k-1]^T R[k])) / dt`, as the controller's default estimator), `p_x/y/z`;
//! from the robot's status: `theta theta_dot tau_y gear_fired`; and `mocap_age` (s since the
//! fresh pose arrived, at the end of the step) and `frame_number`.
//!
//! [`HilPlant::time`] is the HIL time of the pose held (the session's, on the mocap clock): a
//! master paces its run by it. At a held slot ([`crate::session::LostFrames::Hold`], the
//! default: a lost frame) it is the slot's instant on the mocap grid, the pose outputs (attitude,
//! rates, position) repeat the last fresh pose's bit for bit (a controller sees a repeated
//! attitude), `frame_number` is that pose's, `mocap_age` keeps growing, and the status outputs
//! are the robot's latest; the next fresh pose's rate divides by the time since the last fresh
//! one. With [`crate::session::LostFrames::Wait`] a lost frame makes a longer step instead.

use crate::link::status_flags;
use crate::preflight::{self, PreflightLimits, PreflightReport};
use crate::session::{HilSession, MocapPose, SessionConfig, SessionError, SessionReport};
use harpoon_dynamics::So3;
use harpoon_interface::plant;
use nalgebra::{Matrix3, Vector3};
use std::time::{Duration, Instant};

/// Input names, in value-reference order (the plant FMU's, from `harpoon_interface`).
pub const INPUTS: [&str; 4] = [
    plant::OMEGA_CMD[0],
    plant::OMEGA_CMD[1],
    plant::OMEGA_CMD[2],
    plant::FIRE,
];

/// Output: seconds since the (last fresh) pose held arrived, at the end of the step (HIL only).
pub const MOCAP_AGE: &str = "mocap_age";
/// Output: the motion capture's frame number of the pose held (HIL only).
pub const FRAME_NUMBER: &str = "frame_number";

/// Output names, in value-reference order: the plant FMU's (from `harpoon_interface`), then
/// the two HIL-only ones.
pub const OUTPUTS: [&str; 29] = [
    plant::Q[0],
    plant::Q[1],
    plant::Q[2],
    plant::Q[3],
    plant::R[0],
    plant::R[1],
    plant::R[2],
    plant::R[3],
    plant::R[4],
    plant::R[5],
    plant::R[6],
    plant::R[7],
    plant::R[8],
    plant::ROLL,
    plant::PITCH,
    plant::YAW,
    plant::PITCH_PLANAR,
    plant::OMEGA_B[0],
    plant::OMEGA_B[1],
    plant::OMEGA_B[2],
    plant::P[0],
    plant::P[1],
    plant::P[2],
    plant::THETA,
    plant::THETA_DOT,
    plant::TAU[1],
    plant::GEAR_FIRED,
    MOCAP_AGE,
    FRAME_NUMBER,
];

/// The HIL session as a plant unit.
pub struct HilPlant {
    session: HilSession,
    omega_cmd: [f64; 3],
    fire: bool,
    fire_sent: bool,
    values: [f64; OUTPUTS.len()],
    /// The pose held now (fresh, or a held slot).
    last: MocapPose,
    /// The last fresh pose's attitude and HIL time (the rate's finite difference).
    last_r: Matrix3<f64>,
    fresh_time: f64,
    nominal_dt: f64,
}

fn attitude(q: [f64; 4]) -> Matrix3<f64> {
    So3::from_quaternion(q)
        .map(|r| *r.matrix())
        .unwrap_or_else(|_| Matrix3::identity())
}

impl HilPlant {
    /// Connects, waits for a tracked pose, arms and releases: the plant is then at its start
    /// time with the first pose after the release as outputs.
    pub fn start(cfg: SessionConfig) -> Result<Self, SessionError> {
        Self::start_checked(cfg, None, |_| true)
    }

    /// [`HilPlant::start`] with the pre-flight check ([`crate::preflight`]) on the session
    /// between the handshake and the arm, when `limits` are given: its report goes to
    /// `accept`, and the robot is armed and released only if `accept` returns true (else the
    /// session closes with [`SessionError::PreflightRefused`]; the motor was never enabled).
    pub fn start_checked(
        cfg: SessionConfig,
        limits: Option<&PreflightLimits>,
        accept: impl FnOnce(&PreflightReport) -> bool,
    ) -> Result<Self, SessionError> {
        let nominal_dt = 1.0 / cfg.mocap_rate_hz;
        let mut session = HilSession::connect(cfg)?;
        if let Some(limits) = limits {
            let report = preflight::check_session(&mut session, limits)?;
            if !accept(&report) {
                let failed = report
                    .first_failure()
                    .map(|c| format!("{}: {}", c.kind.name(), c.detail))
                    .unwrap_or_else(|| "refused".into());
                session.close(Duration::from_millis(20))?;
                return Err(SessionError::PreflightRefused(failed));
            }
        }
        session.wait_pose()?;
        session.arm()?;
        let pose = session.release()?;
        let r = attitude(pose.q);
        let mut p = Self {
            session,
            omega_cmd: [0.0; 3],
            fire: false,
            fire_sent: false,
            values: [0.0; OUTPUTS.len()],
            last: pose,
            last_r: r,
            fresh_time: pose.time.unwrap_or(0.0),
            nominal_dt,
        };
        p.update_pose(&pose, Vector3::zeros());
        p.update_status();
        Ok(p)
    }

    /// Sets an input by name; false if there is no such input.
    pub fn set_input(&mut self, name: &str, value: f64) -> bool {
        match INPUTS.iter().position(|n| *n == name) {
            Some(i @ 0..=2) => self.omega_cmd[i] = value,
            Some(3) => self.fire = value != 0.0,
            _ => return false,
        }
        true
    }

    /// An output by name.
    pub fn output(&self, name: &str) -> Option<f64> {
        let age = Instant::now().saturating_duration_since(self.last.received_at);
        if name == MOCAP_AGE {
            return Some(age.as_secs_f64());
        }
        OUTPUTS
            .iter()
            .position(|n| *n == name)
            .map(|i| self.values[i])
    }

    /// The HIL time (s since the release frame, mocap clock) of the pose held now (of the slot,
    /// for a held one).
    pub fn time(&self) -> f64 {
        self.last.time.unwrap_or(0.0)
    }

    /// Whether the pose held now is a held slot ([`MocapPose::held`]), not a fresh pose.
    pub fn is_held(&self) -> bool {
        self.last.is_held()
    }

    /// One communication step: fires if `fire` became true (the session refuses when the last
    /// fresh pose is older than its mocap timeout, also at a held slot), sends the
    /// command and waits for the next pose (or slot). `dt` is the bench's step; the pace is the
    /// mocap's ([`HilPlant::time`] then says how far the step went).
    pub fn do_step(&mut self, _dt: f64) -> Result<(), SessionError> {
        if self.fire && !self.fire_sent {
            self.session.fire()?;
            self.fire_sent = true;
        }
        let pose = self.session.step(self.omega_cmd)?;
        if !pose.is_held() {
            let r = attitude(pose.q);
            let dt = pose.time.unwrap_or(f64::NAN) - self.fresh_time;
            let dt = if dt.is_finite() && dt > 0.0 {
                dt
            } else {
                self.nominal_dt
            };
            let w = So3::from_matrix(&(self.last_r.transpose() * r), 1e-6)
                .map(|d| d.log() / dt)
                .unwrap_or_else(|_| Vector3::zeros());
            self.last_r = r;
            self.fresh_time = pose.time.unwrap_or(self.fresh_time + dt);
            self.update_pose(&pose, w);
        }
        self.update_status();
        self.last = pose;
        Ok(())
    }

    /// The outputs from a fresh pose (body rate `w`).
    fn update_pose(&mut self, pose: &MocapPose, w: Vector3<f64>) {
        let r = attitude(pose.q);
        let v = &mut self.values;
        v[..4].copy_from_slice(&pose.q);
        for i in 0..3 {
            for j in 0..3 {
                v[4 + 3 * i + j] = r[(i, j)];
            }
        }
        v[13] = r[(2, 1)].atan2(r[(2, 2)]);
        v[14] = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
        v[15] = r[(1, 0)].atan2(r[(0, 0)]);
        v[16] = r[(0, 2)].atan2(r[(2, 2)]);
        v[17..20].copy_from_slice(w.as_slice());
        v[20..23].copy_from_slice(&pose.position);
        v[27] = 0.0;
        v[28] = pose.frame_number as f64;
    }

    /// The outputs from the robot's last status.
    fn update_status(&mut self) {
        let status = self.session.robot_status().unwrap_or_default();
        let v = &mut self.values;
        v[23] = status.theta as f64;
        v[24] = status.theta_dot as f64;
        v[25] = status.tau as f64;
        v[26] = f64::from(u8::from(status.flags & status_flags::GEAR_FIRED != 0));
    }

    /// The session (timing, counters, abort).
    pub fn session(&mut self) -> &mut HilSession {
        &mut self.session
    }

    /// Ends the run (motor stop) and reports.
    pub fn finish(self) -> Result<SessionReport, SessionError> {
        self.session.close(Duration::from_millis(20))
    }
}
