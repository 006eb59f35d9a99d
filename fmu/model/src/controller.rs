//! The discrete geometric attitude controller of DESIGN section 5 (paper section IV.B), with its
//! reference governor, momentum-exchange allocation and gear trigger. One [`Controller::step`]
//! per sample of interval `h` (default 5 ms, the 200 Hz of the motion capture):
//!
//! 1. Measurement: `R_m` = the rotation nearest to the raw matrix ([`So3::nearest`]); the body
//!    rate `W_m` from the rate input, or by default from consecutive attitudes
//!    `W_m = vee(log(R_m[k-1]^T R_m[k])) / h` (0 at the first sample: released at rest).
//! 2. Desired attitude `R_d = Rz(yaw_d) Ry(pitch_d) Rx(roll_d)`.
//! 3. Reference governor ([`ReferenceGovernor`]):
//!    `Gamma[k] = exp(alpha log(R_d Gamma[k-1]^T)) Gamma[k-1]`, `Gamma[-1] = R_m[0]`, with the
//!    largest admissible `alpha` in `[0, 1]` (`alpha = 1`, `Gamma = R_d`, when disabled). Its
//!    one-step prediction for a candidate `Gamma`: `u` of step 4, the command of step 5 before
//!    the clamp (kept `<= gov_rate_margin omega_max`), the angle `angle(Gamma, R_m)` (kept
//!    `<= gov_theta_max`) and eq. 4 for the predicted momentum `Pi = J (W_m + h u)` checked with
//!    the step `gov_mv_factor h` (`J` = the body inertia `J_b` as in the paper, or the locked
//!    inertia with `gov_mv_locked`). When even `alpha = 0` is inadmissible the reference
//!    retreats towards `R_m` and on to a braking reference (see [`crate::governor`]).
//! 4. Control: `e = vee(K2 Gamma^T R_m - R_m^T Gamma K2)`, `u = -K_omega W_m - e`,
//!    `K2 = diag(K_R_x, K_R_y, K_R_z)`: a body angular-acceleration demand (inertia-free).
//! 5. Allocation by momentum exchange, at the level of the Lie algebra. At zero angular momentum
//!    the body rate is `W_b = -A(Q) omega_rel`, `Q = R_b^T R_a` (see [`JointModel`]). The
//!    controller integrates a body-rate command `W_c[k+1] = W_c[k] + h u` and sends
//!    `omega_cmd = -A^-1 (W_c[k+1] + T u)`, clamped to `omega_max` (then `W_c` is recomputed
//!    from the clamped command: anti-windup):
//!    - revolute: only the axis component, `omega_cmd = -(n.W_c + T n.u) / rho n`;
//!    - spherical: all three components, `A = diag(rho_x, rho_y, rho_z)` (per-axis ratios: the
//!      bob's spin about its own rod is the weak axis), clamped by norm.
//!
//!    `T = I_eff / k_v` (`servo_lead`) is the nominal rate servo's time constant at the
//!    estimated joint state, 9 ms (bob extended) to 33 ms (folded): the lead cancels the
//!    first-order servo lag in its linear range. Without `servo_lead` and with a fixed `rho`
//!    this is exactly DESIGN's `omega_cmd[k+1] = omega_cmd[k] - h u / rho`.
//!    With `rho_schedule` the ratio is the nominal model's `A(Q_est)` (floored at `rho_min`)
//!    instead: the body rate per joint rate swings from 0.014 (bob folded) to 0.37 (extended)
//!    over a turn. Off by default: near the folded bob `1/rho` saturates the joint rate and the
//!    fixed ratio with the lead settles better in closed loop.
//! 6. Trigger: `theta[k] = acos((tr(R_d^T R_m) - 1) / 2)`; `fire` latches true at the first
//!    valid sample with `theta <= fire_angle`, `|W_m| <= fire_rate_max` and `arm`.
//!
//! Joint-state estimate: the controller measures the body attitude only, so it dead-reckons the
//! bob from its own commands through the nominal model of the rate servo
//! (`tau = clamp(k_v (omega_cmd - omega_rel), tau_max)`, `d omega_rel/dt = I_eff^-1 tau`,
//! `I_eff` the joint inertia at zero momentum), or, without `bob_servo_model`, by integrating the
//! command directly. Deterministic; no measurement of the joint is needed. The estimate feeds
//! the lead `T`, the schedule and the locked inertia; it drifts (by a rad or more over a flip:
//! velocity-product terms are not modelled), which is why the defaults lean on it only for `T`.
//!
//! Default gains (retuned from DESIGN's `K2 = 400 I`, `K_omega = 40`, `theta_max = 60 deg` on the
//! closed loop of `tests/closed_loop.rs`): `K2 = 600 I`, `K_omega = 60`, `gov_theta_max = 70 deg`,
//! `gov_mv_factor = 2`, `rho = 0.4`, lead on. Chosen as the grid point that passes every case
//! including the +-30 % mass-property mismatch with 5 ms delay and noise (DESIGN's gains fire
//! at 0.23 s nominally but, mismatched, at 0.36 s with a 6.2 deg true error or only at 0.45 s).
//!
//! Faults: a non-finite matrix, one [`So3::nearest`] refuses, or one further than
//! `meas_orth_tol` from orthogonal (`||M^T M - I||_F`), or a missing/non-finite rate when
//! `use_rate_input`, is a fault: the last command is held, `fault` is raised, nothing fires (a
//! latch set before stays set: the gear is already out), the reference is held. At the first
//! valid sample after a gap of `n` samples, the rate is `vee(log(R_last^T R_m)) / (n h)`.

use crate::governor::{GovernorLimits, GovernorReport, Prediction, ReferenceGovernor};
use crate::mechanics::Geometry;
use crate::moser_veselov::{existence_brake_direction, existence_margin};
use crate::params::{JointKind, ParamError, PlantParams};
use crate::so3::{vee, vee2, So3};
use crate::sym3::min_eigenvalue_sym3;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Controller configuration. Field names are the FMU's parameter names (DESIGN section 7), with
/// vectors as arrays (`k_r = [K_R_x, K_R_y, K_R_z]`, `rho_axes = [rho_x, rho_y, rho_z]`).
/// Angles in rad, rates in rad/s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerParams {
    /// Sampling interval `h` (s).
    pub h: f64,
    /// Desired roll (rad).
    pub roll_d: f64,
    /// Desired pitch (rad); pi is the perching flip.
    pub pitch_d: f64,
    /// Desired yaw (rad).
    pub yaw_d: f64,
    /// Attitude gains `K2 = diag(K_R_x, K_R_y, K_R_z)` (1/s^2).
    pub k_r: [f64; 3],
    /// Rate gain `K_omega` (1/s).
    pub k_omega: f64,
    /// Fixed body rate per joint rate along the joint axis (revolute), used without
    /// `rho_schedule`.
    pub rho: f64,
    /// Fixed per-axis body rate per relative rate (spherical), used without `rho_schedule`.
    pub rho_axes: [f64; 3],
    /// Schedule the allocation on the nominal model at the estimated joint state.
    pub rho_schedule: bool,
    /// Floor of the scheduled ratios: near the folded bob the model ratio falls to 0.014 and
    /// `1/rho` would demand joint rates far beyond `omega_max`.
    pub rho_min: f64,
    /// Dead-reckon the joint through the nominal servo model (else: integrate the command).
    pub bob_servo_model: bool,
    /// Lead the command by the nominal servo lag `T = I_eff / k_v` at the estimated joint state:
    /// `omega_cmd = -A^-1 (W_c + T u)`, which cancels the first-order servo in the linear range.
    pub servo_lead: bool,
    /// Joint-rate command limit (rad/s).
    pub omega_max: f64,
    /// Largest eigen-axis error at which the gear may fire (rad).
    pub fire_angle: f64,
    /// Largest measured body-rate norm at which the gear may fire (rad/s).
    pub fire_rate_max: f64,
    /// Take `W_m` from the rate input instead of differencing attitudes.
    pub use_rate_input: bool,
    /// A measured matrix with `||M^T M - I||_F` above this is refused (a fault).
    pub meas_orth_tol: f64,
    /// Enable the reference governor (else `Gamma = R_d`, `alpha = 1`).
    pub gov_enable: bool,
    /// Governor: largest angle between `Gamma` and `R_m` (rad).
    pub gov_theta_max: f64,
    /// Governor: predicted joint-rate command kept below `gov_rate_margin * omega_max`.
    pub gov_rate_margin: f64,
    /// Governor: bisection steps on `alpha`.
    pub gov_iterations: u32,
    /// Governor: take eq. 4 with the locked inertia at the estimated joint state and the locked
    /// momentum `J_lock W` (DESIGN's prototype), instead of the paper's body inertia `J_b` and
    /// body momentum `Pi_b = J_b W` (default). With the bob extended the locked `J_d,x` is
    /// about 2e-6 kg m^2, so at h = 5 ms the locked form caps the pitch rate near 22 rad/s;
    /// the body form binds at roll rates of about 5 rad/s (`J_d,y` = 1e-7) and at 80 rad/s in
    /// pitch.
    pub gov_mv_locked: bool,
    /// Governor: eq. 4 is checked with the step `gov_mv_factor * h` (>= 1): a margin for the
    /// one-step prediction, which does not see the joint's coupling (3-D case).
    pub gov_mv_factor: f64,
    /// The controller's nominal model of the robot: joint kind and axis, masses and inertias
    /// (allocation schedule, joint estimate, eq. 4 of the governor), servo, `theta0`.
    pub model: PlantParams,
}

impl Default for ControllerParams {
    fn default() -> Self {
        ControllerParams {
            h: 0.005,
            roll_d: 0.0,
            pitch_d: std::f64::consts::PI,
            yaw_d: 0.0,
            k_r: [600.0; 3],
            k_omega: 60.0,
            rho: 0.4,
            rho_axes: [0.4, 0.4, 0.06],
            rho_schedule: false,
            rho_min: 0.1,
            bob_servo_model: true,
            servo_lead: true,
            omega_max: 150.0,
            fire_angle: 3f64.to_radians(),
            fire_rate_max: 20.0,
            use_rate_input: false,
            meas_orth_tol: 0.1,
            gov_enable: true,
            gov_theta_max: 70f64.to_radians(),
            gov_rate_margin: 0.9,
            gov_iterations: 12,
            gov_mv_locked: false,
            gov_mv_factor: 2.0,
            model: PlantParams::harpoon_v2(),
        }
    }
}

impl ControllerParams {
    /// Checks every field; the error names the first bad one (FMU name) and what it should be.
    pub fn validate(&self) -> Result<(), ParamError> {
        fn check(
            ok: bool,
            name: &str,
            v: impl std::fmt::Debug,
            what: &str,
        ) -> Result<(), ParamError> {
            if ok {
                Ok(())
            } else {
                Err(ParamError::new(name, v, what))
            }
        }
        let pos = |x: f64| x.is_finite() && x > 0.0;
        check(
            self.h.is_finite() && self.h > 0.0 && self.h <= 0.1,
            "h",
            self.h,
            "must be in (0, 0.1] s (0.005 is the default)",
        )?;
        for (name, x) in [
            ("roll_d", self.roll_d),
            ("pitch_d", self.pitch_d),
            ("yaw_d", self.yaw_d),
        ] {
            check(x.is_finite(), name, x, "must be a finite angle in rad")?;
        }
        for (i, name) in ["K_R_x", "K_R_y", "K_R_z"].iter().enumerate() {
            check(pos(self.k_r[i]), name, self.k_r[i], "must be > 0 (1/s^2)")?;
        }
        check(
            self.k_omega.is_finite() && self.k_omega >= 0.0,
            "K_omega",
            self.k_omega,
            "must be >= 0 (1/s)",
        )?;
        check(
            pos(self.rho),
            "rho",
            self.rho,
            "must be > 0 (body rate per joint rate)",
        )?;
        check(pos(self.rho_min), "rho_min", self.rho_min, "must be > 0")?;
        for (i, name) in ["rho_x", "rho_y", "rho_z"].iter().enumerate() {
            check(pos(self.rho_axes[i]), name, self.rho_axes[i], "must be > 0")?;
        }
        check(
            pos(self.omega_max),
            "omega_max",
            self.omega_max,
            "must be > 0 (rad/s)",
        )?;
        check(
            self.fire_angle.is_finite() && (0.0..=std::f64::consts::PI).contains(&self.fire_angle),
            "fire_angle",
            self.fire_angle,
            "must be in [0, pi] rad",
        )?;
        check(
            self.fire_rate_max.is_finite() && self.fire_rate_max >= 0.0,
            "fire_rate_max",
            self.fire_rate_max,
            "must be >= 0 (rad/s)",
        )?;
        check(
            pos(self.meas_orth_tol),
            "meas_orth_tol",
            self.meas_orth_tol,
            "must be > 0 (Frobenius norm of R^T R - I)",
        )?;
        check(
            pos(self.gov_theta_max) && self.gov_theta_max <= std::f64::consts::PI,
            "gov_theta_max",
            self.gov_theta_max,
            "must be in (0, pi] rad",
        )?;
        check(
            pos(self.gov_rate_margin) && self.gov_rate_margin <= 1.0,
            "gov_rate_margin",
            self.gov_rate_margin,
            "must be in (0, 1]",
        )?;
        check(
            (1..=60).contains(&self.gov_iterations),
            "gov_iterations",
            self.gov_iterations,
            "must be in 1..=60",
        )?;
        check(
            self.gov_mv_factor.is_finite() && self.gov_mv_factor >= 1.0,
            "gov_mv_factor",
            self.gov_mv_factor,
            "must be >= 1",
        )?;
        self.model.validate()
    }

    /// `R_d = Rz(yaw_d) Ry(pitch_d) Rx(roll_d)`.
    pub fn desired(&self) -> So3 {
        So3::from_euler_zyx(self.roll_d, self.pitch_d, self.yaw_d)
    }
}

/// One sample of the controller's inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Measured body attitude, raw (noisy; may be garbage: it is checked).
    pub r: Matrix3<f64>,
    /// Measured body rate (body frame, rad/s); read only with `use_rate_input`.
    pub omega: Option<Vector3<f64>>,
    /// The operator's arm switch: nothing fires without it.
    pub arm: bool,
}

/// What the controller outputs at one sample (DESIGN section 7 plus diagnostics).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ControllerOutput {
    /// Joint-rate command to hold until the next sample (body frame, rad/s).
    pub omega_cmd: Vector3<f64>,
    /// Fire latch.
    pub fire: bool,
    /// Angular-acceleration demand `u` (rad/s^2); 0 on a fault.
    pub u: Vector3<f64>,
    /// Eigen-axis error to `R_d` (rad); the last valid value on a fault.
    pub theta_err: f64,
    /// Governor step (0 on a fault, 1 without the governor).
    pub alpha: f64,
    /// Reference `Gamma` as a Hamilton quaternion `(w, x, y, z)`.
    pub ref_q: [f64; 4],
    /// The measurement was refused at this sample; the command is held.
    pub fault: bool,
    /// Body rate used (rad/s).
    pub omega_m: Vector3<f64>,
    /// Estimated joint angle about the model axis (rad): the dead-reckoned bob.
    pub theta_est: f64,
    /// Allocation ratio used along the joint axis (revolute; spherical: the pitch entry).
    pub rho_used: f64,
    /// The governor's decision and its constraint values for the chosen reference.
    pub governor: GovernorReport,
}

/// Everything that changes from sample to sample: `Controller::state`/`set_state` (and the serde
/// form of [`Controller`]) give bit-exact save and restore.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ControllerState {
    /// Samples taken.
    pub samples: u64,
    /// Last valid measured attitude.
    pub r_last: Option<So3>,
    /// Samples since the last valid one (1 in normal operation).
    pub gap: u32,
    /// Reference `Gamma[k-1]`; `None` before the first valid sample.
    pub gamma: Option<So3>,
    /// Integrated body-rate command `W_c` (rad/s).
    pub w_c: Vector3<f64>,
    /// Estimated relative rotation `Q = R_b^T R_a`.
    pub bob_q: So3,
    /// Estimated joint angle about the axis (revolute).
    pub bob_theta: f64,
    /// Estimated relative rate (body frame).
    pub bob_rate: Vector3<f64>,
    /// Fire latch.
    pub fired: bool,
    /// Refused samples so far.
    pub faults: u64,
    /// The last output (held on a fault).
    pub last: ControllerOutput,
}

/// Zero-momentum joint mechanics of the nominal model. With `v = (W_b, W_a)`,
/// `W_a = Q^T (W_b + omega_rel)`, the kinetic energy in `(W_b, omega_rel)` has the blocks
/// `A = M_bb + M_ba Q^T + Q M_ba^T + Q M_aa Q^T` (the locked inertia), `C = M_ba Q^T + Q M_aa Q^T`,
/// `D = Q M_aa Q^T`. Zero total momentum `A W_b + C omega_rel = 0` gives
/// `W_b = -A^-1 C omega_rel`; the joint's inertia there is `I_eff = D - C^T A^-1 C`.
#[derive(Debug, Clone, PartialEq)]
pub struct JointModel {
    geo: Geometry,
}

/// The joint quantities at one relative attitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointBlocks {
    /// Locked inertia `A` (body frame).
    pub locked: Matrix3<f64>,
    /// `A^-1 C`: body rate per relative rate is `-A^-1 C`.
    pub ratio: Matrix3<f64>,
    /// `I_eff = D - C^T A^-1 C`.
    pub eff_inertia: Matrix3<f64>,
}

impl JointModel {
    /// From a validated nominal model.
    pub fn new(model: &PlantParams) -> Result<Self, ParamError> {
        Ok(JointModel {
            geo: Geometry::new(model)?,
        })
    }

    /// The geometry.
    pub fn geometry(&self) -> &Geometry {
        &self.geo
    }

    /// `A`, `A^-1 C` and `I_eff` at `Q`.
    pub fn blocks(&self, q: &So3) -> JointBlocks {
        let g = &self.geo;
        let (mbb, maa) = (&g.m_bb, &g.m_aa);
        let qm = q.matrix();
        let mba = g.coupling_block(qm);
        let d = qm * maa * qm.transpose();
        let c = mba * qm.transpose() + d;
        let a = mbb + mba * qm.transpose() + qm * mba.transpose() + d;
        let a_inv = a.try_inverse().unwrap_or_else(Matrix3::zeros);
        let ratio = a_inv * c;
        JointBlocks {
            locked: a,
            ratio,
            eff_inertia: d - c.transpose() * ratio,
        }
    }
}

/// The controller: parameters, the nominal joint model, the governor and the state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ControllerSnapshot", into = "ControllerSnapshot")]
pub struct Controller {
    params: ControllerParams,
    joint: JointModel,
    governor: ReferenceGovernor,
    r_d: So3,
    state: ControllerState,
}

/// The serde form of a [`Controller`]: its parameters and state (the rest is derived).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerSnapshot {
    /// Parameters.
    pub params: ControllerParams,
    /// State.
    pub state: ControllerState,
}

impl TryFrom<ControllerSnapshot> for Controller {
    type Error = ParamError;
    fn try_from(s: ControllerSnapshot) -> Result<Self, ParamError> {
        let mut c = Controller::new(s.params)?;
        c.state = s.state;
        Ok(c)
    }
}

impl From<Controller> for ControllerSnapshot {
    fn from(c: Controller) -> Self {
        ControllerSnapshot {
            params: c.params,
            state: c.state,
        }
    }
}

/// Clamps `v` to norm `max`; returns whether it clamped.
fn clamp_norm(v: Vector3<f64>, max: f64) -> (Vector3<f64>, bool) {
    let n = v.norm();
    if n > max {
        (v * (max / n), true)
    } else {
        (v, false)
    }
}

/// The allocation at one sample: `omega_cmd = -A^-1 W_c` with the joint's `A`.
#[derive(Debug, Clone, Copy)]
struct Allocation {
    kind: JointKind,
    n: Vector3<f64>,
    /// Revolute: body rate per joint rate along `n` (> 0 for the momentum-exchange sign).
    rho: f64,
    /// Spherical: `A` and `A^-1`.
    a: Matrix3<f64>,
    a_inv: Matrix3<f64>,
    /// Servo-lag lead `I_eff / k_v` (s; a matrix for the spherical joint), zero when off.
    lead: Matrix3<f64>,
}

impl Allocation {
    /// The command for a body-rate command `W_c` and demand `u`, before the clamp:
    /// `-A^-1 W_c - T A^-1 u`, `T = I_eff / k_v` the servo lag (zero without `servo_lead`).
    fn command(&self, w_c: &Vector3<f64>, u: &Vector3<f64>) -> Vector3<f64> {
        match self.kind {
            JointKind::Locked => Vector3::zeros(),
            JointKind::Revolute => {
                let t = self.n.dot(&(self.lead * self.n));
                -((self.n.dot(w_c) + t * self.n.dot(u)) / self.rho) * self.n
            }
            JointKind::Spherical => -(self.a_inv * w_c) - self.lead * (self.a_inv * u),
        }
    }

    /// The body-rate command `W_c` for which [`Allocation::command`] gives `cmd` (anti-windup).
    fn body_rate(&self, cmd: &Vector3<f64>, u: &Vector3<f64>) -> Vector3<f64> {
        match self.kind {
            JointKind::Locked => Vector3::zeros(),
            JointKind::Revolute => {
                let t = self.n.dot(&(self.lead * self.n));
                -(self.rho * self.n.dot(cmd) + t * self.n.dot(u)) * self.n
            }
            JointKind::Spherical => -(self.a * (cmd + self.lead * (self.a_inv * u))),
        }
    }

    /// The body-rate command kept by the integrator: the axis component (revolute).
    fn project(&self, w: &Vector3<f64>) -> Vector3<f64> {
        match self.kind {
            JointKind::Revolute => self.n.dot(w) * self.n,
            _ => *w,
        }
    }
}

impl Controller {
    /// Validates the parameters and builds a controller waiting for its first sample.
    pub fn new(params: ControllerParams) -> Result<Self, ParamError> {
        params.validate()?;
        let joint = JointModel::new(&params.model)?;
        let governor = ReferenceGovernor::new(GovernorLimits {
            theta_max: params.gov_theta_max,
            cmd_limit: params.gov_rate_margin * params.omega_max,
            iterations: params.gov_iterations,
        });
        let n = joint.geo.n;
        let state = ControllerState {
            gap: 1,
            bob_q: So3::exp(&(params.model.theta0 * n)),
            bob_theta: params.model.theta0,
            ..Default::default()
        };
        let r_d = params.desired();
        let last = ControllerOutput {
            ref_q: So3::identity().to_quaternion(),
            theta_err: r_d.angle(),
            rho_used: params.rho,
            theta_est: params.model.theta0,
            ..Default::default()
        };
        Ok(Controller {
            r_d,
            params,
            joint,
            governor,
            state: ControllerState { last, ..state },
        })
    }

    /// The parameters.
    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    /// The desired attitude `R_d`.
    pub fn desired(&self) -> &So3 {
        &self.r_d
    }

    /// The nominal joint model.
    pub fn joint_model(&self) -> &JointModel {
        &self.joint
    }

    /// The governor.
    pub fn governor(&self) -> &ReferenceGovernor {
        &self.governor
    }

    /// The state (for FMU state save).
    pub fn state(&self) -> &ControllerState {
        &self.state
    }

    /// Restores a state taken with [`Controller::state`] from a controller with the same
    /// parameters.
    pub fn set_state(&mut self, state: ControllerState) {
        self.state = state;
    }

    /// The last output (the initial one before the first sample).
    pub fn output(&self) -> &ControllerOutput {
        &self.state.last
    }

    /// Whether the gear has been commanded to fire.
    pub fn fired(&self) -> bool {
        self.state.fired
    }

    /// `Q` of the joint estimate (revolute: `exp(theta_est hat n)`).
    fn bob_rotation(&self) -> So3 {
        match self.joint.geo.joint {
            JointKind::Spherical => self.state.bob_q,
            _ => self.joint.geo.joint_rotation(self.state.bob_theta),
        }
    }

    /// The allocation at the current joint estimate, and the locked inertia there.
    fn allocation(&self) -> (Allocation, Matrix3<f64>) {
        let p = &self.params;
        let kind = self.joint.geo.joint;
        let n = self.joint.geo.n;
        let blocks = self.joint.blocks(&self.bob_rotation());
        let (rho, a) = if p.rho_schedule {
            let rho = n.dot(&(blocks.ratio * n)).max(p.rho_min);
            // Floor the symmetric part's eigenvalues (spherical): A -> A + max(0, rho_min -
            // lambda_min) I keeps every direction at least rho_min.
            let lambda = min_eigenvalue_sym3(&(0.5 * (blocks.ratio + blocks.ratio.transpose())));
            let a = blocks.ratio + (p.rho_min - lambda).max(0.0) * Matrix3::identity();
            (rho, a)
        } else {
            (p.rho, Matrix3::from_diagonal(&Vector3::from(p.rho_axes)))
        };
        // A degenerate schedule (never for a physical model) falls back to the fixed ratios.
        let rho = if rho.is_finite() && rho > 1e-6 {
            rho
        } else {
            p.rho
        };
        let a_inv = a.try_inverse().unwrap_or_else(Matrix3::zeros);
        let kv = p.model.servo_kv;
        let lead = if p.servo_lead && kv > 0.0 {
            blocks.eff_inertia / kv
        } else {
            Matrix3::zeros()
        };
        (
            Allocation {
                kind,
                n,
                rho,
                a,
                a_inv,
                lead,
            },
            blocks.locked,
        )
    }

    /// Checks and re-normalises a raw attitude.
    fn accept(&self, m: &Matrix3<f64>) -> Option<So3> {
        if m.iter().any(|x| !x.is_finite()) {
            return None;
        }
        let orth = (m.transpose() * m - Matrix3::identity()).norm();
        if orth.is_nan() || orth > self.params.meas_orth_tol {
            return None;
        }
        So3::nearest(m).ok()
    }

    /// `e = vee(K2 Gamma^T R - R^T Gamma K2)`.
    fn attitude_error(&self, gamma: &So3, r: &So3) -> Vector3<f64> {
        let k2 = Matrix3::from_diagonal(&Vector3::from(self.params.k_r));
        vee2(&(k2 * gamma.transpose().matrix() * r.matrix()))
    }

    /// One sample: measurement in, command out (held by the plant until the next sample).
    pub fn step(&mut self, meas: &Measurement) -> ControllerOutput {
        self.state.samples += 1;
        let h = self.params.h;
        let rate_input = if self.params.use_rate_input {
            meas.omega.filter(|w| w.iter().all(|x| x.is_finite()))
        } else {
            None
        };
        let accepted = self
            .accept(&meas.r)
            .filter(|_| !self.params.use_rate_input || rate_input.is_some());
        let Some(r_m) = accepted else {
            return self.hold_on_fault();
        };
        // 1. Body rate.
        let w_m = match (rate_input, self.state.r_last) {
            (Some(w), _) => w,
            (None, Some(r_last)) => (r_last.transpose() * r_m).log() / (h * self.state.gap as f64),
            (None, None) => Vector3::zeros(),
        };
        // 3. Governor.
        let gamma_prev = self.state.gamma.unwrap_or(r_m);
        let (alloc, locked) = self.allocation();
        let j_mv = if self.params.gov_mv_locked {
            locked
        } else {
            self.joint.geo.j_b
        };
        let w_c = self.state.w_c;
        let k_omega = self.params.k_omega;
        let h_mv = self.params.gov_mv_factor * h;
        let predict = |g: &So3| {
            let u = -k_omega * w_m - self.attitude_error(g, &r_m);
            let cmd = alloc.command(&(w_c + h * alloc.project(&u)), &u);
            Prediction {
                angle: g.angle_to(&r_m),
                cmd_norm: cmd.norm(),
                mv_margin: existence_margin(&j_mv, h_mv, &(j_mv * (w_m + h * u))),
            }
        };
        let (gamma, report) = if self.params.gov_enable {
            // The retreat's braking directions: eq. 4's steepest direction at the measured rate,
            // the integrated body-rate command (whose growth the joint-rate limit bounds), the
            // measured rate.
            let brakes = [existence_brake_direction(&j_mv, h_mv, &w_m), w_c, w_m];
            self.governor
                .step(&gamma_prev, &self.r_d, &r_m, &brakes, predict)
        } else {
            let p = predict(&self.r_d);
            (
                self.r_d,
                GovernorReport {
                    alpha: 1.0,
                    feasible: p.admissible(&self.governor.limits),
                    prediction: p,
                    evaluations: 1,
                    remaining: 0.0,
                    retreat: 0.0,
                },
            )
        };
        // 4. Control law.
        let u = -k_omega * w_m - self.attitude_error(&gamma, &r_m);
        // 5. Allocation, clamp, anti-windup.
        let mut w_c_new = w_c + h * alloc.project(&u);
        let raw = alloc.command(&w_c_new, &u);
        let (omega_cmd, clamped) = match alloc.kind {
            JointKind::Spherical => clamp_norm(raw, self.params.omega_max),
            _ => {
                let c = raw.map(|x| x.clamp(-self.params.omega_max, self.params.omega_max));
                (c, c != raw)
            }
        };
        if clamped {
            w_c_new = alloc.body_rate(&omega_cmd, &u);
        }
        // 6. Trigger.
        let c = 0.5 * ((self.r_d.transpose() * r_m).matrix().trace() - 1.0);
        let theta_err = c.clamp(-1.0, 1.0).acos();
        if meas.arm
            && theta_err <= self.params.fire_angle
            && w_m.norm() <= self.params.fire_rate_max
        {
            self.state.fired = true;
        }
        let rho_used = match alloc.kind {
            JointKind::Spherical => alloc.a[(1, 1)],
            _ => alloc.rho,
        };
        let out = ControllerOutput {
            omega_cmd,
            fire: self.state.fired,
            u,
            theta_err,
            alpha: report.alpha,
            ref_q: gamma.to_quaternion(),
            fault: false,
            omega_m: w_m,
            theta_est: self.state.bob_theta,
            rho_used,
            governor: report,
        };
        self.state.gamma = Some(gamma);
        self.state.w_c = w_c_new;
        self.state.r_last = Some(r_m);
        self.state.gap = 1;
        self.state.last = out;
        self.propagate_joint(&omega_cmd);
        out
    }

    /// A refused sample: hold the command, raise the fault, fire nothing new.
    fn hold_on_fault(&mut self) -> ControllerOutput {
        self.state.faults += 1;
        self.state.gap = self.state.gap.saturating_add(1);
        let out = ControllerOutput {
            fault: true,
            u: Vector3::zeros(),
            alpha: 0.0,
            fire: self.state.fired,
            theta_est: self.state.bob_theta,
            governor: GovernorReport {
                alpha: 0.0,
                feasible: true,
                evaluations: 0,
                ..self.state.last.governor
            },
            ..self.state.last
        };
        self.state.last = out;
        let cmd = out.omega_cmd;
        self.propagate_joint(&cmd);
        out
    }

    /// Dead-reckons the joint over one sample with `cmd` held: through the nominal rate servo
    /// (semi-implicit sub-steps of at most 1 ms) or by integrating the command.
    fn propagate_joint(&mut self, cmd: &Vector3<f64>) {
        let h = self.params.h;
        let geo = &self.joint.geo;
        let m = &self.params.model;
        let kind = geo.joint;
        if kind == JointKind::Locked {
            return;
        }
        let n_sub = (h / 1e-3).ceil().max(1.0) as usize;
        let dt = h / n_sub as f64;
        let kv = m.servo_kv;
        let cmd = match kind {
            JointKind::Revolute => {
                (geo.n.dot(cmd)).clamp(-m.servo_rate_max, m.servo_rate_max) * geo.n
            }
            _ => clamp_norm(*cmd, m.servo_rate_max).0,
        };
        for _ in 0..n_sub {
            let rate = if self.params.bob_servo_model {
                match kind {
                    JointKind::Revolute => {
                        // The mass matrix is positive definite for a validated model; should
                        // it not be, the appendage's own inertia about the axis stands in.
                        let i = geo
                            .revolute_joint_inertia(self.state.bob_theta)
                            .unwrap_or_else(|| geo.n.dot(&(geo.m_aa * geo.n)))
                            .max(1e-12);
                        let w = geo.n.dot(&self.state.bob_rate);
                        let tau = (kv * (geo.n.dot(&cmd) - w) / (1.0 + kv * dt / i))
                            .clamp(-m.servo_tau_max, m.servo_tau_max);
                        (w + dt * tau / i) * geo.n
                    }
                    _ => {
                        let i_eff = self.joint.blocks(&self.bob_rotation()).eff_inertia;
                        let i_inv = i_eff.try_inverse().unwrap_or_else(Matrix3::zeros);
                        let lin = (Matrix3::identity() + kv * dt * i_inv)
                            .try_inverse()
                            .map(|mi| mi * (kv * (cmd - self.state.bob_rate)))
                            .unwrap_or_else(Vector3::zeros);
                        let (tau, _) = clamp_norm(lin, m.servo_tau_max);
                        self.state.bob_rate + dt * (i_inv * tau)
                    }
                }
            } else {
                cmd
            };
            self.state.bob_rate = rate;
            match kind {
                JointKind::Revolute => self.state.bob_theta += dt * geo.n.dot(&rate),
                _ => {
                    self.state.bob_q = So3::exp(&(dt * rate)) * self.state.bob_q;
                    self.state.bob_theta = vee(&(self.state.bob_q.matrix() - Matrix3::identity()))
                        .dot(&geo.n)
                        .atan2(0.5 * (self.state.bob_q.matrix().trace() - 1.0))
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::moser_veselov::MoserVeselov;
    use crate::sym3::eigenvector_sym3;

    #[test]
    fn defaults_are_valid_and_validation_names_the_field() {
        ControllerParams::default().validate().unwrap();
        let bad = |f: fn(&mut ControllerParams)| {
            let mut p = ControllerParams::default();
            f(&mut p);
            Controller::new(p).unwrap_err().field
        };
        assert_eq!(bad(|p| p.h = 0.0), "h");
        assert_eq!(bad(|p| p.pitch_d = f64::NAN), "pitch_d");
        assert_eq!(bad(|p| p.k_r[1] = -1.0), "K_R_y");
        assert_eq!(bad(|p| p.k_omega = f64::INFINITY), "K_omega");
        assert_eq!(bad(|p| p.rho = 0.0), "rho");
        assert_eq!(bad(|p| p.rho_axes[2] = 0.0), "rho_z");
        assert_eq!(bad(|p| p.omega_max = -1.0), "omega_max");
        assert_eq!(bad(|p| p.fire_angle = 4.0), "fire_angle");
        assert_eq!(bad(|p| p.gov_theta_max = 0.0), "gov_theta_max");
        assert_eq!(bad(|p| p.gov_rate_margin = 1.5), "gov_rate_margin");
        assert_eq!(bad(|p| p.gov_iterations = 0), "gov_iterations");
        assert_eq!(bad(|p| p.gov_mv_factor = 0.5), "gov_mv_factor");
        assert_eq!(bad(|p| p.model.m_body = -1.0), "m_body");
    }

    #[test]
    fn params_round_trip_and_refuse_unknown_fields() {
        let p = ControllerParams::default();
        let text = toml::to_string(&p).unwrap();
        assert_eq!(toml::from_str::<ControllerParams>(&text).unwrap(), p);
        let partial: ControllerParams =
            toml::from_str("pitch_d = 2.0\nK_omega = 1.0").unwrap_or_default();
        assert_eq!(
            partial,
            ControllerParams::default(),
            "FMU names are not serde names"
        );
        let partial: ControllerParams = toml::from_str("pitch_d = 2.0\nk_omega = 1.0").unwrap();
        assert_eq!(partial.pitch_d, 2.0);
        assert_eq!(partial.k_r, p.k_r);
        assert!(toml::from_str::<ControllerParams>("pitch_dd = 1.0").is_err());
    }

    #[test]
    fn closed_form_eigen_and_margin_match_nalgebra_and_moser_veselov() {
        let j = Matrix3::from_diagonal(&Vector3::new(7.66e-6, 9.45e-6, 1.99e-6));
        let mv = MoserVeselov::new(j).unwrap();
        for w in [
            Vector3::new(0.0, 30.0, 0.0),
            Vector3::new(5.0, 1.0, -2.0),
            Vector3::new(-8.0, 17.0, -1.5),
            Vector3::zeros(),
        ] {
            let pi = j * w;
            let a = existence_margin(&j, 0.005, &pi);
            let b = mv.existence_margin(0.005, &pi);
            assert!(
                (a - b).abs() <= 1e-9 * 4.0 * mv.j_d().norm_squared(),
                "{a:e} {b:e}"
            );
        }
        let m = Matrix3::new(2.0, 0.3, -0.1, 0.3, 1.0, 0.2, -0.1, 0.2, 0.5);
        let lambda = min_eigenvalue_sym3(&m);
        let reference = nalgebra::SymmetricEigen::new(m).eigenvalues.min();
        assert!((lambda - reference).abs() < 1e-12);
        let v = eigenvector_sym3(&m, lambda);
        assert!((m * v - lambda * v).norm() < 1e-12);
    }

    #[test]
    fn first_sample_has_zero_rate_and_the_reference_starts_at_the_measurement() {
        let mut c = Controller::new(ControllerParams::default()).unwrap();
        let out = c.step(&Measurement {
            r: Matrix3::identity(),
            omega: None,
            arm: false,
        });
        assert_eq!(out.omega_m, Vector3::zeros());
        assert!(!out.fault && !out.fire);
        // Gamma moved from R_m[0] = I towards Ry(pi) by at most gov_theta_max, about +y.
        let g = So3::from_quaternion(out.ref_q).unwrap();
        assert!(g.angle() <= c.params().gov_theta_max + 1e-12);
        assert!(g.log().y > 0.0 && g.log().x.abs() < 1e-12);
        // A revolute joint gets the axis component only.
        assert_eq!(out.omega_cmd.x, 0.0);
        assert_eq!(out.omega_cmd.z, 0.0);
        assert!(out.omega_cmd.y < 0.0, "bob turns opposite to the body");
    }
}
