//! The discrete geometric attitude controller of DESIGN section 5 (paper section IV.B), with its
//! reference governor, momentum-exchange allocation and gear trigger. One [`Controller::step`]
//! per sample of interval `h` (default 5 ms, the 200 Hz of the motion capture):
//!
//! 1. Measurement: `R_m` = the rotation nearest to the raw matrix ([`So3::nearest`]); the body
//!    rate `W_m` from the rate input, or by default from consecutive distinct attitudes
//!    `W_m = vee(log(R_m[j-1]^T R_m[j])) / (t[j] - t[j-1])` over the true time between them (0 at
//!    the first sample: released at rest). Then the state when the command will apply (see
//!    *Timing*); below, `R_m` and `W_m` stand for that predicted state.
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
//!    - spherical: all three components, `A = diag(rho_x, rho_y, rho_z)`, clamped by norm.
//!      Default `(0.3, 0.4, 0.3)`: the model's ratios swing over a flip (about the bob's rod,
//!      `z`, from 0.06 folded to 0.67 half out), and the folded value 0.06 once used for `z`
//!      makes that axis' loop gain up to 11 times the design's: stable only without loop
//!      delay (a one-step delay made the 3-D case tumble).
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
//! Timing ([`Measurement`]): each sample carries its time and the loop delay, the time from the
//! sample until the master hands the command to the plant (0 when a master sets the attitude and
//! reads the command at the same instant, `h` when it reads the command after its step); the
//! parameter `command_delay` adds the robot's own latency after that (its link). The control
//! law acts on the state when the plant starts applying the command: the last distinct attitude
//! dead-reckoned with the nominal model's body rate under the commands already sent
//! ([`ModelTrack`]); nothing is predicted for a new sample with no delay, so the loop of DESIGN
//! section 5 is unchanged there. A sample that repeats the last raw attitude bit for bit is not
//! a new measurement: its rate is held and the prediction starts from the attitude's own time.
//! Whenever there is a prediction, the governor's angle and eq. 4 constraints hold both for the
//! predicted state and for the measured one (at a repeated attitude, eq. 4 holds for the
//! predicted rate and, while the delay is uncertain, the earliest instant's: the held rate is
//! the rate at no instant the command may apply); the trigger holds for the predicted state and,
//! while the loop delay is uncertain, for the state at the earliest instant the command may
//! apply. A caller that cannot tell
//! whether the command applies at once or a step later (Gauss-Seidel and Jacobi masters look
//! the same to an FMU) gives both (`delay_min = 0`, `delay = h`); the controller then finds
//! which one the plant follows from how the measured rate follows the model's
//! ([`DelayIdentification`]; a revolute flip decides by 50 ms, the coarser spherical model does
//! not decide and the constraints keep holding for both).
//!
//! A sample whose command will never be applied is no decision: [`Controller::coast`] takes
//! none. The controller FMU meets one when the master's step spans two samples at a point where
//! it sets the attitude before it reads the command (a lost motion-capture frame in the paced
//! HIL loop): the first sample's command is sent, the second's would be replaced at the next
//! point before anyone reads it, and the robot keeps the first for the whole step. Coasting
//! advances the joint estimates and the model track under the command in force and holds
//! everything else (`W_c`, the reference, the latch, the last measurement), so the models stay
//! in step with the robot; taking that sample with [`Controller::step`] instead would dead-reckon
//! a command the robot never got.
//!
//! Joint-state estimates: the controller measures the body attitude only, so it dead-reckons the
//! bob from its own commands through the nominal model of the rate servo
//! (`tau = clamp(k_v (omega_cmd - omega_rel), tau_max)`, `I_eff d omega_rel/dt = tau`,
//! `I_eff` the joint inertia at zero momentum), or, without `bob_servo_model`, by integrating the
//! command directly. Deterministic; no measurement of the joint is needed. Two estimates: the
//! *servo* estimate (`ControllerState::joint`, first-order servo only) feeds the lead `T`, the
//! schedule and the locked inertia as the gains were tuned; it drifts (by a rad or more over a
//! flip); the *motion* estimate (`ControllerState::motion`) adds the revolute joint's
//! velocity-product term, `I theta'' = tau - 1/2 I'(theta) theta'^2`, tracks the nominal plant
//! to 0.03 rad through the swing and feeds the prediction (0.5 deg error over a 5 ms step at
//! 40 rad/s instead of 2 deg). The lead on the motion estimate flies the nominal cases as well
//! but fires the +30 % body / -30 % appendage mismatch with a 5 ms sensor delay at 0.465 s
//! instead of 0.44 s, hence two.
//!
//! Default gains (retuned from DESIGN's `K2 = 400 I`, `K_omega = 40`, `theta_max = 60 deg` on the
//! closed loop of `tests/closed_loop.rs`): `K2 = 600 I`, `K_omega = 60`, `gov_theta_max = 70 deg`,
//! `gov_mv_factor = 2`, `rho = 0.4`, lead on. Chosen as the grid point that passes every case
//! including the +-30 % mass-property mismatch with 5 ms delay and noise (DESIGN's gains fire
//! at 0.23 s nominally but, mismatched, at 0.36 s with a 6.2 deg true error or only at 0.45 s).
//!
//! Faults: a non-finite matrix, one [`So3::nearest`] refuses, or one further than
//! `meas_orth_tol` from orthogonal (`||M^T M - I||_F`), a missing/non-finite rate when
//! `use_rate_input`, a non-finite time or delay, or a distinct attitude whose time does not
//! advance, is a fault: the last command is held, `fault` is raised, nothing fires (a latch set
//! before stays set: the gear is already out), the reference is held. At the first valid sample
//! after a gap, the rate divides by the true time since the last valid attitude.

use crate::governor::{GovernorLimits, GovernorReport, Prediction, ReferenceGovernor};
use harpoon_dynamics::mechanics::Geometry;
use harpoon_dynamics::moser_veselov::{existence_brake_direction, ExistenceMargin};
use harpoon_dynamics::params::{JointKind, ParamError, PlantParams};
use harpoon_dynamics::so3::{sin_cos_small, vee, So3};
use harpoon_dynamics::sym3::min_eigenvalue_sym3;
pub use harpoon_dynamics::CarriedTrig;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Smallest accepted allocation ratio (`rho`, `rho_x/y/z`, `rho_min`): the allocation divides
/// by it.
pub const RATIO_MIN: f64 = 1e-6;

/// The controller's nominal model failed at a sample: a singular matrix or a non-finite value
/// where the model needs an inverse. Impossible for validated parameters
/// ([`harpoon_dynamics::params::MASS_CONDITION_MAX`], [`RATIO_MIN`]) and finite inputs; reported instead
/// of going on with zeros.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("controller nominal model: {0}")]
pub struct ControllerError(pub String);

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
    /// Governor: resolution of the search on `alpha`, `2^-gov_iterations` (see
    /// [`GovernorLimits::iterations`]).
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
    /// Gain `L` of the body-rate observer (`0 < L <= 1`): at a new attitude the estimate is
    /// `W_pred + L (W_diff - W_pred)`, `W_diff` the rate differenced from the last two attitudes
    /// and `W_pred` the last estimate advanced by the nominal model's body-rate increment
    /// ([`ModelTrack`]). 1 (default) takes `W_diff` as it is; below 1 the motion capture's noise,
    /// which differencing over 5 ms amplifies (0.1 deg per axis makes 0.5 rad/s), is filtered
    /// at the price of trusting the model. Not applied to a rate input, nor to the first
    /// difference (there is no estimate before it: the release is assumed at rest). Below 1
    /// every difference, the mean rate over its interval, is also taken to the interval's
    /// midpoint by the model: `W_diff + W(t_mid) - mean W`, with `W` the model's rate
    /// ([`ModelTrack`]). After a lost frame the interval is 10 ms, and near the swing's peak
    /// its mean lay up to 2.5 rad/s below the rate at its midpoint: one frame lost there made
    /// most of issue 13's late flights late (`bench/tests/tune.rs`). On the nominal flip with
    /// frames lost through the swing, the rate at a lost sample estimated from the difference
    /// after it: 0.79 rad/s RMS (1.92 worst) differenced, 0.27 (0.66) at the midpoint
    /// (`tests/closed_loop.rs`).
    pub rate_gain: f64,
    /// Command delay (s, `0..=4 h`): from the instant the master reads a command until the
    /// robot starts applying it (the radio link and the robot's own latency: the fit's
    /// `delay_ms`), on top of the loop delay of each [`Measurement`]. The controller predicts
    /// over both, so a master that reads the command at once (feedthrough) need not spend a
    /// whole sample of loop delay to tell it.
    pub command_delay: f64,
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
            rho_axes: [0.3, 0.4, 0.3],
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
            rate_gain: 1.0,
            command_delay: 0.0,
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
        // Allocation ratios are inverted: at least RATIO_MIN keeps the inverse finite.
        let ratio = |x: f64| x.is_finite() && x >= RATIO_MIN;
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
            ratio(self.rho),
            "rho",
            self.rho,
            "must be >= 1e-6 (body rate per joint rate)",
        )?;
        check(
            ratio(self.rho_min),
            "rho_min",
            self.rho_min,
            "must be >= 1e-6",
        )?;
        for (i, name) in ["rho_x", "rho_y", "rho_z"].iter().enumerate() {
            check(
                ratio(self.rho_axes[i]),
                name,
                self.rho_axes[i],
                "must be >= 1e-6",
            )?;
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
        check(
            self.rate_gain > 0.0 && self.rate_gain <= 1.0,
            "rate_gain",
            self.rate_gain,
            "must be in (0, 1]",
        )?;
        check(
            (0.0..=4.0 * self.h).contains(&self.command_delay),
            "command_delay",
            self.command_delay,
            "must be in [0, 4 h] s",
        )?;
        self.model.validate()
    }

    /// `R_d = Rz(yaw_d) Ry(pitch_d) Rx(roll_d)`.
    pub fn desired(&self) -> So3 {
        So3::from_euler_zyx(self.roll_d, self.pitch_d, self.yaw_d)
    }
}

/// One sample of the controller's inputs, with its timing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Measured body attitude, raw (noisy; may be garbage: it is checked).
    pub r: Matrix3<f64>,
    /// Measured body rate (body frame, rad/s); read only with `use_rate_input`.
    pub omega: Option<Vector3<f64>>,
    /// The operator's arm switch: nothing fires without it.
    pub arm: bool,
    /// Sample time (s): when `r` was taken. Samples must come in increasing time.
    pub time: f64,
    /// Loop delay (s, >= 0): from `time` to the instant the plant starts applying the command
    /// this sample produces; the control law acts on the state predicted for that instant. 0
    /// when the command is applied at once (a master that sets the attitude and reads the
    /// command at the same communication point); `h` when it is read after the step and
    /// applied over the next one.
    pub delay: f64,
    /// The shortest the loop delay may be (s, `0 <= delay_min <= delay`): when the caller cannot
    /// tell (a master that reads the command after the step may apply it over that step, as
    /// Gauss-Seidel does, or over the next, as Jacobi does), the fire trigger must hold at
    /// `time + delay_min` as well (the governor's constraints hold at the measurement whenever
    /// there is a prediction).
    pub delay_min: f64,
}

impl Measurement {
    /// An attitude-only, armed sample taken at `time` whose command is applied at once.
    pub fn attitude(r: Matrix3<f64>, time: f64) -> Self {
        Measurement {
            r,
            omega: None,
            arm: true,
            time,
            delay: 0.0,
            delay_min: 0.0,
        }
    }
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
    /// Body rate the control law acted on (rad/s): the rate estimate at the instant the command
    /// applies.
    pub omega_m: Vector3<f64>,
    /// Attitude the control law acted on: the measurement, dead-reckoned to the instant the
    /// command applies (the measurement itself when the sample is new and both the loop delay
    /// and `command_delay` are 0).
    pub attitude: So3,
    /// Loop delay the command was computed for (s; `command_delay` comes on top).
    pub delay: f64,
    /// Whether that delay is certain (given by the caller or identified); if not, the trigger
    /// also held for the shortest candidate (the governor's constraints hold at the measurement
    /// whenever there is a prediction).
    pub delay_known: bool,
    /// Estimated joint angle about the model axis (rad): the dead-reckoned bob.
    pub theta_est: f64,
    /// Allocation ratio used along the joint axis (revolute; spherical: the pitch entry).
    pub rho_used: f64,
    /// The governor's decision and its constraint values for the chosen reference.
    pub governor: GovernorReport,
}

/// Everything that changes from sample to sample: `Controller::state`/`set_state` (and the serde
/// form of [`Controller`]) give bit-exact save and restore. `Copy`: the rollback copy of
/// [`Controller::step`] and the source state [`Controller::step_from`] starts from are one block
/// copy, not a field-by-field clone.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ControllerState {
    /// Samples taken.
    pub samples: u64,
    /// Last valid measured attitude (re-normalised).
    pub r_last: Option<So3>,
    /// The raw matrix of that attitude: a sample that repeats it bit for bit is not a new
    /// measurement.
    pub r_raw_last: Option<Matrix3<f64>>,
    /// Time the last valid attitude was taken (s).
    pub t_last: f64,
    /// Body-rate estimate from the last two distinct valid attitudes (rad/s), held while the
    /// attitude repeats.
    pub w_last: Vector3<f64>,
    /// The instant that estimate belongs to (s): midway between the two attitudes (a backward
    /// difference is the mean rate over its interval), the sample time for a rate input.
    pub t_w_last: f64,
    /// The rate differenced from those two attitudes (or the rate input) before the observer's
    /// blend (below `rate_gain` 1 taken to the interval's midpoint): what the delay
    /// identification compares (rad/s).
    #[serde(default)]
    pub w_diff_last: Vector3<f64>,
    /// The nominal model's body rate at the instants the last commands started to apply: the
    /// prediction from a measurement to the application of the next command.
    pub track: ModelTrack,
    /// Which of the two candidate loop delays the measurements follow (when the caller gives
    /// two).
    pub delay_id: DelayIdentification,

    /// Reference `Gamma[k-1]`; `None` before the first valid sample.
    pub gamma: Option<So3>,
    /// Integrated body-rate command `W_c` (rad/s).
    pub w_c: Vector3<f64>,
    /// The joint dead-reckoned through the first-order servo model: the servo lead, the
    /// allocation schedule and the locked inertia are taken at it (as tuned).
    pub joint: JointEstimate,
    /// The joint dead-reckoned through the nominal model's zero-momentum motion, velocity-product
    /// terms included: the prediction's body rate ([`ModelTrack`]) is taken at it.
    pub motion: JointEstimate,
    /// Fire latch.
    pub fired: bool,
    /// Refused samples so far.
    pub faults: u64,
    /// The last output (held on a fault).
    pub last: ControllerOutput,
}

/// The nominal model's body rate along the joint estimate: `W(t) = -A^-1 C omega_rel` of
/// [`JointModel`] at the instants the last [`ModelTrack::LEN`] commands started to apply,
/// piecewise linear in between and constant outside. The controller's prediction from a
/// measurement to the next command's application adds its increments to the measured rate, so
/// the nonlinear exchange of joint and body rate (0.014 to 0.37 over a turn) is the model's, not
/// the fixed allocation ratio's.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelTrack {
    times: [f64; ModelTrack::LEN],
    rates: [Vector3<f64>; ModelTrack::LEN],
    len: usize,
}

impl ModelTrack {
    /// Points remembered: the longest prediction spans this many samples.
    pub const LEN: usize = 8;

    /// Appends the model's body rate at `t`; points at or after `t` are replaced (a newer
    /// command supersedes them).
    pub fn push(&mut self, t: f64, rate: Vector3<f64>) {
        while self.len > 0 && self.times[self.len - 1] >= t {
            self.len -= 1;
        }
        if self.len == Self::LEN {
            self.times.copy_within(1.., 0);
            self.rates.copy_within(1.., 0);
            self.len -= 1;
        }
        self.times[self.len] = t;
        self.rates[self.len] = rate;
        self.len += 1;
    }

    /// The points `(t, W)`, oldest first.
    pub fn points(&self) -> impl Iterator<Item = (f64, Vector3<f64>)> + '_ {
        self.times[..self.len]
            .iter()
            .copied()
            .zip(self.rates[..self.len].iter().copied())
    }

    /// The model's body rate at `t`.
    pub fn rate_at(&self, t: f64) -> Vector3<f64> {
        let (times, rates) = (&self.times[..self.len], &self.rates[..self.len]);
        match times.iter().position(|&ti| ti > t) {
            None => rates.last().copied().unwrap_or_else(Vector3::zeros),
            Some(0) => rates[0],
            Some(i) => {
                let s = (t - times[i - 1]) / (times[i] - times[i - 1]);
                rates[i - 1] + s * (rates[i] - rates[i - 1])
            }
        }
    }

    /// `int_a^b W(t) dt` (exact for the piecewise-linear track), `a <= b`.
    pub fn integral(&self, a: f64, b: f64) -> Vector3<f64> {
        let mut sum = Vector3::zeros();
        let mut t = a;
        let mut w = self.rate_at(a);
        for &ti in self.times[..self.len]
            .iter()
            .filter(|&&ti| ti > a && ti < b)
        {
            let wi = self.rate_at(ti);
            sum += (0.5 * (ti - t)) * (w + wi);
            t = ti;
            w = wi;
        }
        let wb = self.rate_at(b);
        sum + (0.5 * (b - t)) * (w + wb)
    }

    /// Predicts the body from a rate `w` measured at `t_w` and an attitude at `t_m >= t_w` to
    /// `t_a`: the rate `w + W(t_a) - W(t_w)` and the body-frame rotation vector of
    /// `R(t_m)^T R(t_a)`, `int_{t_m}^{t_a} (w + W(t) - W(t_w)) dt`.
    pub fn predict(
        &self,
        t_w: f64,
        w: &Vector3<f64>,
        t_m: f64,
        t_a: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let offset = w - self.rate_at(t_w);
        let phi = (t_a - t_m) * offset + self.integral(t_m, t_a);
        (phi, offset + self.rate_at(t_a))
    }
}

/// Identifies which of two candidate loop delays, `delay_min` or `delay` of [`Measurement`], the
/// plant follows, from how the measured body rate follows the nominal model's ([`ModelTrack`]):
/// at each new attitude the measured rate's increment is compared with the model's over the
/// same interval shifted by each candidate. The squared residuals are summed with forgetting;
/// once the measured increments have carried [`DelayIdentification::EXCITATION`] and one
/// candidate's sum is below [`DelayIdentification::RATIO`] times the other's, that candidate is
/// taken for the rest of the run. A flip decides within its first 50 ms (the rate changes by
/// several rad/s per sample while the two candidates differ by a sample).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DelayIdentification {
    /// Residual sums for the short and the long candidate ((rad/s)^2).
    pub residual: [f64; 2],
    /// Sum of the squared measured increments ((rad/s)^2).
    pub excitation: f64,
    /// The candidate found: `Some(true)` the short one, `Some(false)` the long one.
    pub short: Option<bool>,
}

impl DelayIdentification {
    /// Measured excitation needed before deciding ((rad/s)^2).
    pub const EXCITATION: f64 = 1.0;
    /// Decisive ratio of the residual sums.
    pub const RATIO: f64 = 0.25;
    /// Forgetting factor per sample.
    pub const FORGET: f64 = 0.9;

    /// Takes one measured rate increment `dw` over `[t0, t1]` (the instants of two
    /// successive rate estimates), with `track` built for the long candidate and `shift` the
    /// difference of the candidates (s).
    pub fn update(
        &mut self,
        track: &ModelTrack,
        shift: f64,
        (t0, t1): (f64, f64),
        dw: &Vector3<f64>,
    ) {
        if self.short.is_some() {
            return;
        }
        // Long candidate: the track's own times; short: the command applied `shift` earlier.
        let model = |s: f64| track.rate_at(t1 + s) - track.rate_at(t0 + s);
        let [short, long] = &mut self.residual;
        *short = Self::FORGET * *short + (dw - model(shift)).norm_squared();
        *long = Self::FORGET * *long + (dw - model(0.0)).norm_squared();
        self.excitation += dw.norm_squared();
        if self.excitation >= Self::EXCITATION {
            if *short < Self::RATIO * *long {
                self.short = Some(true);
            } else if *long < Self::RATIO * *short {
                self.short = Some(false);
            }
        }
    }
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

/// A joint state of the nominal model dead-reckoned from the controller's own commands.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct JointEstimate {
    /// Relative rotation `Q = R_b^T R_a` (spherical; revolute: `exp(theta hat n)`).
    pub q: So3,
    /// Joint angle about the model axis (rad).
    pub theta: f64,
    /// Relative rate (body frame, rad/s).
    pub rate: Vector3<f64>,
    /// The revolute angle's sine and cosine as the servo's sub-steps left them (advanced by
    /// angle addition; revolute joint with `bob_servo_model` only): the next sample starts from
    /// them instead of calling `sin_cos` while they belong to `theta`
    /// ([`CarriedTrig::belongs_to`]), taken from the angle again after
    /// [`JointEstimate::TRIG_MAX_ADDITIONS`]; a `theta` changed since, or `None` (a state saved
    /// before this field existed), takes them from the angle.
    #[serde(default)]
    pub trig: Option<CarriedTrig>,
}

impl JointEstimate {
    /// Angle additions (servo sub-steps) after which the carried sine and cosine are taken
    /// from the angle again, at the end of the sample that reaches this many (with 5 ms
    /// samples of five sub-steps: every 16th sample; a sample of 80 sub-steps or more, every
    /// time). They then part from `sin_cos(theta)` by at most 2.5e-14 per radian of `|theta|`
    /// above 1, well inside what [`CarriedTrig::invalid`] accepts.
    pub const TRIG_MAX_ADDITIONS: u32 = 80;

    /// At rest at angle `theta` about the unit axis `n`, carrying its sine and cosine.
    pub fn at_rest(theta: f64, n: &Vector3<f64>) -> Self {
        JointEstimate {
            q: So3::exp(&(theta * n)),
            theta,
            rate: Vector3::zeros(),
            trig: Some(CarriedTrig::of(theta)),
        }
    }

    /// The carried sine and cosine, if they belong to the current angle.
    fn carried_trig(&self) -> Option<CarriedTrig> {
        self.trig.filter(|t| t.belongs_to(self.theta))
    }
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

    /// `Q` of an estimate (revolute: `exp(theta hat n)`).
    pub fn rotation(&self, est: &JointEstimate) -> So3 {
        match self.geo.joint {
            JointKind::Spherical => est.q,
            _ => self.geo.joint_rotation(est.theta),
        }
    }

    /// The body rate at zero momentum with the joint at `est`: `-A^-1 C omega_rel` (zero for
    /// the locked joint).
    pub fn body_rate(&self, est: &JointEstimate) -> Result<Vector3<f64>, ControllerError> {
        self.body_rate_with(est, self.sin_cos(est))
    }

    /// `(sin theta, cos theta)` of a revolute estimate's angle (unused otherwise: `(0, 1)`),
    /// for [`JointModel::body_rate_with`] and [`JointModel::advance_with`]: a caller that needs
    /// both at the same estimate computes it once. The values the last servo advance carried
    /// ([`JointEstimate::trig`]) where they belong to the angle, else `sin_cos`.
    pub fn sin_cos(&self, est: &JointEstimate) -> (f64, f64) {
        match self.geo.joint {
            JointKind::Spherical => (0.0, 1.0),
            _ => match est.carried_trig() {
                Some(t) => (t.sin, t.cos),
                None => est.theta.sin_cos(),
            },
        }
    }

    /// [`JointModel::body_rate`] with `sin_cos = self.sin_cos(est)` given.
    pub fn body_rate_with(
        &self,
        est: &JointEstimate,
        (sin, cos): (f64, f64),
    ) -> Result<Vector3<f64>, ControllerError> {
        match self.geo.joint {
            JointKind::Locked => Ok(Vector3::zeros()),
            // Revolute: A W + side theta' = 0 with the bordered mass matrix's blocks.
            JointKind::Revolute => self
                .geo
                .revolute_body_rate_per_joint_rate_at(cos, sin)
                .map(|r| r * self.geo.n.dot(&est.rate))
                .ok_or_else(|| not_definite(est.theta)),
            JointKind::Spherical => Ok(-(self.blocks(&est.q)?.ratio * est.rate)),
        }
    }

    /// Advances `est` over `h` with the command `cmd` held: through the nominal rate servo
    /// (`tau = clamp(k_v (cmd - omega_rel), tau_max)`, `I_eff d omega_rel/dt = tau`,
    /// semi-implicit sub-steps of at most 1 ms), or with `servo` false by integrating the
    /// command. With `velocity_terms` the revolute joint moves as the nominal model does at zero
    /// momentum, `I(theta) theta'' = tau - 1/2 I'(theta) theta'^2` (the product term matters at
    /// the 100 rad/s of a flip); the spherical joint's are not modelled. A singular inertia is an
    /// error (`est` then as it was for a revolute joint through the servo, else partly
    /// advanced).
    pub fn advance(
        &self,
        est: &mut JointEstimate,
        m: &PlantParams,
        cmd: &Vector3<f64>,
        h: f64,
        servo: bool,
        velocity_terms: bool,
    ) -> Result<(), ControllerError> {
        let sin_cos = self.sin_cos(est);
        self.advance_with(est, sin_cos, m, cmd, h, servo, velocity_terms)
    }

    /// [`JointModel::advance`] with `sin_cos = self.sin_cos(est)` given.
    #[allow(clippy::too_many_arguments)]
    pub fn advance_with(
        &self,
        est: &mut JointEstimate,
        (mut sin, mut cos): (f64, f64),
        m: &PlantParams,
        cmd: &Vector3<f64>,
        h: f64,
        servo: bool,
        velocity_terms: bool,
    ) -> Result<(), ControllerError> {
        let geo = &self.geo;
        let kind = geo.joint;
        if kind == JointKind::Locked {
            return Ok(());
        }
        let (n_sub, dt) = sub_steps(h);
        let kv = m.servo_kv;
        if kind == JointKind::Revolute && servo {
            let cmd = axis_command(&geo.n, m, cmd);
            let mut axis = AxisMotion::of(est, &geo.n, (sin, cos));
            for _ in 0..n_sub {
                axis.servo_substep(geo, m, cmd, dt, velocity_terms)?;
            }
            axis.store(est, &geo.n);
            return Ok(());
        }
        let cmd = match kind {
            JointKind::Revolute => axis_command(&geo.n, m, cmd) * geo.n,
            _ => clamp_norm(*cmd, m.servo_rate_max).0,
        };
        // The revolute joint's (sin, cos) are advanced by angle addition over the sub-steps (one
        // library call per sample instead of one per sub-step).
        for _ in 0..n_sub {
            let rate = if !servo {
                cmd
            } else {
                let i_eff = self.blocks(&est.q)?.eff_inertia;
                let i_inv = inverse(&i_eff, "effective joint inertia")?;
                let lin = inverse(
                    &(Matrix3::identity() + kv * dt * i_inv),
                    "implicit servo matrix I + k_v dt I_eff^-1",
                )? * (kv * (cmd - est.rate));
                let (tau, _) = clamp_norm(lin, m.servo_tau_max);
                est.rate + dt * (i_inv * tau)
            };
            est.rate = rate;
            if kind == JointKind::Revolute {
                let step = dt * geo.n.dot(&rate);
                est.theta += step;
                (sin, cos) = advance_sin_cos((sin, cos), step);
            } else {
                est.q = So3::exp(&(dt * rate)) * est.q;
                est.theta = vee(&(est.q.matrix() - Matrix3::identity()))
                    .dot(&geo.n)
                    .atan2(0.5 * (est.q.matrix().trace() - 1.0));
            }
        }
        Ok(())
    }

    /// The two revolute estimates of a sample advanced through the servo in one loop, each
    /// exactly as [`JointModel::advance_with`] advances it (`first` without, `second` with the
    /// velocity-product terms): the sub-steps of the two are independent chains of dependent
    /// divisions and trigonometry, and interleaved the processor overlaps them. Other joints
    /// and `servo` false: the two calls of `advance_with`.
    #[allow(clippy::too_many_arguments)]
    pub fn advance_pair_with(
        &self,
        (first, first_sc): (&mut JointEstimate, (f64, f64)),
        (second, second_sc): (&mut JointEstimate, (f64, f64)),
        m: &PlantParams,
        cmd: &Vector3<f64>,
        h: f64,
        servo: bool,
    ) -> Result<(), ControllerError> {
        let geo = &self.geo;
        if geo.joint != JointKind::Revolute || !servo {
            self.advance_with(first, first_sc, m, cmd, h, servo, false)?;
            return self.advance_with(second, second_sc, m, cmd, h, servo, true);
        }
        let (n_sub, dt) = sub_steps(h);
        let cmd = axis_command(&geo.n, m, cmd);
        let mut a = AxisMotion::of(first, &geo.n, first_sc);
        let mut b = AxisMotion::of(second, &geo.n, second_sc);
        for _ in 0..n_sub {
            a.servo_substep(geo, m, cmd, dt, false)?;
            b.servo_substep(geo, m, cmd, dt, true)?;
        }
        a.store(first, &geo.n);
        b.store(second, &geo.n);
        Ok(())
    }

    /// `A`, `A^-1 C` and `I_eff` at `Q`; an error if `A`, the locked inertia, has no finite
    /// inverse (never for a validated model and a finite `Q`).
    pub fn blocks(&self, q: &So3) -> Result<JointBlocks, ControllerError> {
        let g = &self.geo;
        let (mbb, maa) = (&g.m_bb, &g.m_aa);
        let qm = q.matrix();
        let mba = g.coupling_block(qm);
        let d = qm * maa * qm.transpose();
        let c = mba * qm.transpose() + d;
        let a = mbb + mba * qm.transpose() + qm * mba.transpose() + d;
        let a_inv = inverse(&a, "locked inertia")?;
        let ratio = a_inv * c;
        Ok(JointBlocks {
            locked: a,
            ratio,
            eff_inertia: d - c.transpose() * ratio,
        })
    }
}

/// `m^-1`, or an error naming `what` if it is singular or not finite.
fn inverse(m: &Matrix3<f64>, what: &str) -> Result<Matrix3<f64>, ControllerError> {
    m.try_inverse()
        .filter(|i| i.iter().all(|x| x.is_finite()))
        .ok_or_else(|| ControllerError(format!("{what} {m:?} has no finite inverse")))
}

/// The servo sub-steps of a sample of `h`: their number (at most 1 ms each) and length.
fn sub_steps(h: f64) -> (usize, f64) {
    let n_sub = (h / 1e-3).ceil().max(1.0) as usize;
    (n_sub, h / n_sub as f64)
}

/// The joint-rate command about the revolute axis `n`, clamped to the servo's rate limit.
fn axis_command(n: &Vector3<f64>, m: &PlantParams, cmd: &Vector3<f64>) -> f64 {
    n.dot(cmd).clamp(-m.servo_rate_max, m.servo_rate_max)
}

/// A revolute estimate on its axis through the servo's sub-steps: the joint rate and angle as
/// scalars, the angle's `(sin, cos)` advanced by angle addition (one library call per sample
/// instead of one per sub-step).
#[derive(Debug, Clone, Copy)]
struct AxisMotion {
    w: f64,
    theta: f64,
    sin_cos: (f64, f64),
    /// Angle additions since `sin_cos` was taken from the angle ([`CarriedTrig::age`]).
    age: u32,
}

impl AxisMotion {
    /// `est` (its rate along the unit axis `n`) at `(sin theta, cos theta)`.
    fn of(est: &JointEstimate, n: &Vector3<f64>, sin_cos: (f64, f64)) -> Self {
        AxisMotion {
            w: n.dot(&est.rate),
            theta: est.theta,
            sin_cos,
            age: est.carried_trig().map_or(0, |t| t.age),
        }
    }

    /// One semi-implicit sub-step of `dt` under the joint-rate command `cmd` (clamped):
    /// `tau = clamp(k_v (cmd - w) / (1 + k_v dt / I), tau_max)`, written `k_v (cmd - w) I /
    /// (I + k_v dt)` beside `1 / I` (two divisions side by side, not three in a chain), then
    /// `I w' = tau` (minus `1/2 I' w^2` with the velocity-product terms) and the angle by `dt w`.
    #[inline(always)]
    fn servo_substep(
        &mut self,
        geo: &Geometry,
        m: &PlantParams,
        cmd: f64,
        dt: f64,
        velocity_terms: bool,
    ) -> Result<(), ControllerError> {
        let (sin, cos) = self.sin_cos;
        // The mass matrix is positive definite for a validated model (its Schur complement,
        // the joint inertia, is then > 0).
        let (i, di) = if velocity_terms {
            geo.revolute_joint_inertia_slope_at(cos, sin)
        } else {
            geo.revolute_joint_inertia_at(cos, sin).map(|i| (i, 0.0))
        }
        .ok_or_else(|| not_definite(self.theta))?;
        let kv = m.servo_kv;
        let inv_i = 1.0 / i;
        let tau =
            (kv * (cmd - self.w) * i / (i + kv * dt)).clamp(-m.servo_tau_max, m.servo_tau_max);
        let product = if velocity_terms {
            0.5 * di * self.w * self.w
        } else {
            0.0
        };
        self.w += dt * (tau - product) * inv_i;
        let step = dt * self.w;
        self.theta += step;
        self.sin_cos = advance_sin_cos(self.sin_cos, step);
        self.age = self.age.saturating_add(1);
        Ok(())
    }

    /// Writes the rate (along `n`) and angle back, with the sine and cosine to carry to the
    /// next sample: the advanced ones, or the angle's own when they are due to be taken from
    /// it again. (Always `Some`: a `None` leaves the option's payload uninitialised, and the
    /// compiler may read it before the discriminant in [`JointEstimate::carried_trig`], which
    /// memory checkers report.)
    fn store(self, est: &mut JointEstimate, n: &Vector3<f64>) {
        est.rate = self.w * n;
        est.theta = self.theta;
        est.trig = Some(CarriedTrig::after_additions(
            self.theta,
            self.sin_cos,
            self.age,
            JointEstimate::TRIG_MAX_ADDITIONS,
        ));
    }
}

/// `(sin, cos)` of an angle advanced by a small `step` (angle addition, [`sin_cos_small`]).
#[inline(always)]
fn advance_sin_cos((sin, cos): (f64, f64), step: f64) -> (f64, f64) {
    let (s, c) = sin_cos_small(step);
    (sin * c + cos * s, cos * c - sin * s)
}

/// The revolute mass matrix refused at `theta`.
fn not_definite(theta: f64) -> ControllerError {
    ControllerError(format!(
        "revolute mass matrix not positive definite at theta = {theta}"
    ))
}

/// The controller: parameters, the nominal joint model, the governor and the state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ControllerSnapshot", into = "ControllerSnapshot")]
pub struct Controller {
    /// Shared by clones: [`Controller::step_from`] recognises a clone's parameters by the
    /// pointer before comparing them field by field.
    params: Arc<ControllerParams>,
    joint: JointModel,
    governor: ReferenceGovernor,
    /// Eq. 4's margin for the body inertia `J_b`, the governor's unless `gov_mv_locked`
    /// (formed once, not per sample).
    eq4_body: ExistenceMargin,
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
    type Error = ControllerError;
    /// Validates the parameters ([`Controller::new`]) and the state
    /// ([`Controller::check_state`]).
    fn try_from(s: ControllerSnapshot) -> Result<Self, ControllerError> {
        let mut c = Controller::new(s.params).map_err(|e| ControllerError(e.to_string()))?;
        c.set_state(s.state)?;
        Ok(c)
    }
}

impl From<Controller> for ControllerSnapshot {
    fn from(c: Controller) -> Self {
        ControllerSnapshot {
            params: Arc::unwrap_or_clone(c.params),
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
    /// Spherical: the servo-lag lead `I_eff / k_v` (s), zero when off.
    lead: Matrix3<f64>,
    /// Revolute: the lead about the axis, `n^T I_eff n / k_v` (s), zero when off.
    lead_axis: f64,
}

impl Allocation {
    /// The command for a body-rate command `W_c` and demand `u`, before the clamp:
    /// `-A^-1 W_c - T A^-1 u`, `T = I_eff / k_v` the servo lag (zero without `servo_lead`).
    fn command(&self, w_c: &Vector3<f64>, u: &Vector3<f64>) -> Vector3<f64> {
        match self.kind {
            JointKind::Locked => Vector3::zeros(),
            JointKind::Revolute => {
                let t = self.lead_axis;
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
                let t = self.lead_axis;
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
        let eq4_body = ExistenceMargin::new(&joint.geo.j_b);
        let state = ControllerState {
            joint: JointEstimate::at_rest(params.model.theta0, &n),
            motion: JointEstimate::at_rest(params.model.theta0, &n),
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
            params: Arc::new(params),
            joint,
            governor,
            eq4_body,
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
    /// parameters, after [`Controller::check_state`]; on failure the controller is unchanged.
    pub fn set_state(&mut self, state: ControllerState) -> Result<(), ControllerError> {
        Self::check_state(&state)?;
        self.state = state;
        Ok(())
    }

    /// Whether `s` can be a controller's state: every number finite, every rotation on SO(3)
    /// (to 1e-8), the model track at most [`ModelTrack::LEN`] points at increasing times, the
    /// identification's sums >= 0, the joint estimates' carried sines and cosines those of
    /// their angles ([`CarriedTrig::tolerance`]) and younger than
    /// [`JointEstimate::TRIG_MAX_ADDITIONS`].
    pub fn check_state(s: &ControllerState) -> Result<(), ControllerError> {
        let bad = |what: &str| Err(ControllerError(format!("invalid controller state: {what}")));
        let finite = |xs: &[f64]| xs.iter().all(|x| x.is_finite());
        let finite3 = |v: &Vector3<f64>| finite(v.as_slice());
        let rotation = |r: &So3| r.orthogonality_error() <= 1e-8 && r.matrix().determinant() > 0.0;
        let t = &s.track;
        if t.len > ModelTrack::LEN {
            return bad(&format!(
                "model track of {} points (at most {})",
                t.len,
                ModelTrack::LEN
            ));
        }
        let (times, rates) = (&t.times[..t.len], &t.rates[..t.len]);
        if !finite(times) || !rates.iter().all(finite3) || times.windows(2).any(|w| w[0] >= w[1]) {
            return bad("model track not finite or not at increasing times");
        }
        let d = &s.delay_id;
        if !(finite(&d.residual) && d.excitation.is_finite())
            || d.residual.iter().chain([&d.excitation]).any(|x| *x < 0.0)
        {
            return bad("delay identification sums not finite and >= 0");
        }
        if !finite(&[s.t_last, s.t_w_last])
            || !finite3(&s.w_last)
            || !finite3(&s.w_diff_last)
            || !finite3(&s.w_c)
        {
            return bad("times or rates not finite");
        }
        if s.r_raw_last.is_some_and(|m| !finite(m.as_slice())) {
            return bad("last raw attitude not finite");
        }
        let rotations = [s.r_last, s.gamma, Some(s.joint.q), Some(s.motion.q)];
        if !rotations.iter().flatten().all(rotation) || !rotation(&s.last.attitude) {
            return bad("an attitude is not a rotation");
        }
        for e in [&s.joint, &s.motion] {
            if !(e.theta.is_finite() && finite3(&e.rate)) {
                return bad("joint estimate not finite");
            }
            if let Some(why) = e
                .trig
                .and_then(|t| t.invalid(JointEstimate::TRIG_MAX_ADDITIONS))
            {
                return bad(&why);
            }
        }
        let o = &s.last;
        let outputs = [o.theta_err, o.alpha, o.delay, o.theta_est, o.rho_used];
        if !(finite(&outputs)
            && finite(&o.ref_q)
            && finite3(&o.omega_cmd)
            && finite3(&o.u)
            && finite3(&o.omega_m))
        {
            return bad("last output not finite");
        }
        Ok(())
    }

    /// The last output (the initial one before the first sample).
    pub fn output(&self) -> &ControllerOutput {
        &self.state.last
    }

    /// Whether the gear has been commanded to fire.
    pub fn fired(&self) -> bool {
        self.state.fired
    }

    /// The nominal model's body rate at zero momentum along the motion estimate:
    /// `-A^-1 C omega_rel`.
    fn model_body_rate(&self) -> Result<Vector3<f64>, ControllerError> {
        self.joint.body_rate(&self.state.motion)
    }

    /// The joint estimates' `(sin theta, cos theta)` (servo estimate, motion estimate): each is
    /// read by the allocation or the model's body rate at the start of a sample and by the
    /// estimate's propagation at its end, with the angle unchanged in between.
    fn joint_sin_cos(&self) -> ((f64, f64), (f64, f64)) {
        (
            self.joint.sin_cos(&self.state.joint),
            self.joint.sin_cos(&self.state.motion),
        )
    }

    /// The allocation at the current joint estimate, and the inertia the governor checks eq. 4
    /// with there (`J_b`, or the locked inertia with `gov_mv_locked`).
    /// `joint_sin_cos`: the servo estimate's `(sin theta, cos theta)`.
    fn allocation(
        &self,
        (sin, cos): (f64, f64),
    ) -> Result<(Allocation, Matrix3<f64>), ControllerError> {
        let p = &self.params;
        let geo = &self.joint.geo;
        let kind = geo.joint;
        let n = geo.n;
        let kv = p.model.servo_kv;
        let lead_on = p.servo_lead && kv > 0.0;
        if kind != JointKind::Spherical {
            // About the axis only: the joint's scalar inertia, body rate per joint rate and
            // locked inertia of the revolute mass matrix (`JointModel::blocks` projected on `n`).
            let theta = self.state.joint.theta;
            let rho = if p.rho_schedule {
                let ratio = geo
                    .revolute_body_rate_per_joint_rate_at(cos, sin)
                    .ok_or_else(|| not_definite(theta))?;
                (-n.dot(&ratio)).max(p.rho_min)
            } else {
                p.rho
            };
            if !rho.is_finite() {
                return Err(ControllerError(format!(
                    "scheduled allocation ratio {rho} is not finite"
                )));
            }
            let lead_axis = if lead_on {
                geo.revolute_joint_inertia_at(cos, sin)
                    .ok_or_else(|| not_definite(theta))?
                    / kv
            } else {
                0.0
            };
            let j_mv = if p.gov_mv_locked {
                geo.revolute_mass_blocks_cs(cos, sin).0
            } else {
                geo.j_b
            };
            let alloc = Allocation {
                kind,
                n,
                rho,
                a: Matrix3::identity(),
                a_inv: Matrix3::identity(),
                lead: Matrix3::zeros(),
                lead_axis,
            };
            return Ok((alloc, j_mv));
        }
        let blocks = self.joint.blocks(&self.joint.rotation(&self.state.joint))?;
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
        // rho >= rho_min >= RATIO_MIN unless the schedule is not finite; `a` (diagonal >=
        // RATIO_MIN, or with its symmetric part floored at rho_min) is invertible.
        if !rho.is_finite() {
            return Err(ControllerError(format!(
                "scheduled allocation ratio {rho} is not finite"
            )));
        }
        let a_inv = inverse(&a, "allocation matrix")?;
        let lead = if lead_on {
            blocks.eff_inertia / kv
        } else {
            Matrix3::zeros()
        };
        let j_mv = if p.gov_mv_locked {
            blocks.locked
        } else {
            geo.j_b
        };
        let alloc = Allocation {
            kind,
            n,
            rho,
            a,
            a_inv,
            lead,
            lead_axis: 0.0,
        };
        Ok((alloc, j_mv))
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

    /// `e = vee(K2 Gamma^T R - R^T Gamma K2)` from `rel = Gamma^T R` (`K2` diagonal: the rows
    /// of `rel` scaled, only the off-diagonal entries read).
    fn attitude_error(&self, rel: &So3) -> Vector3<f64> {
        let (m, k) = (rel.matrix(), &self.params.k_r);
        Vector3::new(
            k[2] * m[(2, 1)] - k[1] * m[(1, 2)],
            k[0] * m[(0, 2)] - k[2] * m[(2, 0)],
            k[1] * m[(1, 0)] - k[0] * m[(0, 1)],
        )
    }

    /// One sample: measurement in, command out (held by the plant until the next sample).
    ///
    /// The control law acts on the body's attitude and rate at the instant the command will
    /// apply, `time + delay`: the last distinct valid attitude dead-reckoned over the commands
    /// already scheduled to apply in between (nothing to predict when the sample is new and the
    /// delay 0). A sample that repeats the last raw attitude bit for bit is no new measurement:
    /// the rate estimate is held and the prediction starts from that attitude's own time.
    ///
    /// A failure of the nominal model ([`ControllerError`], impossible for validated parameters
    /// and finite inputs) leaves the state as it was before the call.
    pub fn step(&mut self, meas: &Measurement) -> Result<ControllerOutput, ControllerError> {
        let before = self.state;
        let result = self.step_unchecked(meas);
        if result.is_err() {
            self.state = before;
        }
        result
    }

    /// [`Controller::step`] from `source`'s state: this controller takes `source`'s state and
    /// then the sample, so it ends as a clone of `source` stepped would, and `source` is left
    /// as it is. A controller of the same parameters copies only the state (the parameters and
    /// the nominal joint model, two thirds of the size, stay): how an FMU keeps a committed
    /// state and a sample computed ahead of its commit without cloning per sample. On failure
    /// this controller is left equal to `source`.
    pub fn step_from(
        &mut self,
        source: &Controller,
        meas: &Measurement,
    ) -> Result<ControllerOutput, ControllerError> {
        if Arc::ptr_eq(&self.params, &source.params) || self.params == source.params {
            self.state = source.state;
        } else {
            self.clone_from(source);
        }
        let result = self.step_unchecked(meas);
        if result.is_err() {
            self.state = source.state;
        }
        result
    }

    /// [`Controller::step`] without restoring the state on failure.
    fn step_unchecked(&mut self, meas: &Measurement) -> Result<ControllerOutput, ControllerError> {
        self.state.samples += 1;
        let h = self.params.h;
        let rate_input = if self.params.use_rate_input {
            meas.omega.filter(|w| w.iter().all(|x| x.is_finite()))
        } else {
            None
        };
        let timing = meas.time.is_finite()
            && meas.delay.is_finite()
            && (0.0..=meas.delay).contains(&meas.delay_min);
        let accepted = self
            .accept(&meas.r)
            .filter(|_| timing && (!self.params.use_rate_input || rate_input.is_some()));
        let Some(r_new) = accepted else {
            return self.hold_on_fault(meas);
        };
        // 1. Measurement: a new attitude (the rate over the true time since the last one), or
        // a repeat of the last (no new information: rate held).
        let repeat = self.state.r_raw_last == Some(meas.r);
        let (r_m, t_m, w_meas, t_w) = match self.state.r_last {
            None => (
                r_new,
                meas.time,
                rate_input.unwrap_or_else(Vector3::zeros),
                meas.time,
            ),
            Some(r_last) if repeat => match rate_input {
                Some(w) => (r_last, self.state.t_last, w, meas.time),
                None => (
                    r_last,
                    self.state.t_last,
                    self.state.w_last,
                    self.state.t_w_last,
                ),
            },
            Some(r_last) => {
                let dt = meas.time - self.state.t_last;
                if dt.is_nan() || dt <= 0.0 {
                    return self.hold_on_fault(meas);
                }
                match rate_input {
                    Some(w) => (r_new, meas.time, w, meas.time),
                    None => (
                        r_new,
                        meas.time,
                        (r_last.transpose() * r_new).log() / dt,
                        meas.time - 0.5 * dt,
                    ),
                }
            }
        };
        // The loop delay: the caller's, or of two candidates the one identified.
        let (delay, delay_min) = match self.state.delay_id.short {
            Some(short) if meas.delay_min < meas.delay => {
                let d = if short { meas.delay_min } else { meas.delay };
                (d, d)
            }
            _ => (meas.delay, meas.delay_min),
        };
        // The state when the command applies: predicted over the loop and command delays (and
        // the age of a repeated attitude), at most `ModelTrack::LEN` samples.
        let t_apply = meas.time + delay + self.params.command_delay;
        let (joint_sc, motion_sc) = self.joint_sin_cos();
        let model_rate = self.joint.body_rate_with(&self.state.motion, motion_sc)?;
        self.state.track.push(t_apply, model_rate);
        // The rate observer: a differenced rate corrects the last estimate advanced by the
        // nominal model's increment, the track now reaching this sample (`rate_gain` 1: the
        // differenced rate as it is).
        let fresh_difference = !repeat && rate_input.is_none() && self.state.r_last.is_some();
        let l = self.params.rate_gain;
        let track = &self.state.track;
        // The model's rate at the difference's instant, for the observer (`rate_gain` < 1).
        let model_at_t_w = (fresh_difference && l < 1.0).then(|| track.rate_at(t_w));
        // A difference is the mean rate over its interval; the observer, which trusts the
        // model, takes it to the interval's midpoint by the model's own difference of the two
        // (see `rate_gain`).
        let w_diff = match model_at_t_w {
            Some(at_t_w) => {
                let (t0, t1) = (self.state.t_last, meas.time);
                w_meas + at_t_w - track.integral(t0, t1) / (t1 - t0)
            }
            None => w_meas,
        };
        // The estimate to correct is a difference's (its instant before its attitude's), not the
        // first sample's assumed rest.
        let estimated = self.state.t_w_last < self.state.t_last;
        let w_meas = match model_at_t_w {
            Some(at_t_w) if estimated => {
                let w_pred = self.state.w_last + at_t_w - track.rate_at(self.state.t_w_last);
                w_pred + l * (w_diff - w_pred)
            }
            _ => w_diff,
        };
        if delay_min < delay && fresh_difference {
            // On the differenced rates: the observer's increments are the model's own.
            let dw = w_diff - self.state.w_diff_last;
            self.state.delay_id.update(
                &self.state.track,
                delay - delay_min,
                (self.state.t_w_last, t_w),
                &dw,
            );
        }
        let horizon = ModelTrack::LEN as f64 * h;
        let state_at = |t: f64| {
            let t = t.min(t_m + horizon);
            if t > t_m {
                let (phi, w) = self.state.track.predict(t_w, &w_meas, t_m, t);
                (r_m * So3::exp(&phi), w)
            } else {
                (r_m, w_meas)
            }
        };
        let (r_p, w_m) = state_at(t_apply);
        // The trigger holds when the command applies and, while the loop delay is uncertain, at
        // the earliest instant it may apply: the gear fires with the command.
        let earliest = (delay_min < delay)
            .then(|| state_at(meas.time + delay_min + self.params.command_delay));
        // The governor's angle and eq. 4 constraints hold for the predicted state and, when there
        // is a prediction, for the measured one: the command may apply at once (a master whose
        // delay is not known yet), what the controller measured is what an observer of the loop
        // sees, and the prediction's own error is covered. A repeated attitude (a lost frame
        // held) is the exception for eq. 4: its rate is the last difference's, from before the
        // last distinct attitude, the rate at no instant the command may apply, so eq. 4 holds
        // for the predicted rate and, while the delay is uncertain, for the rate at the earliest
        // instant. (Checked on a held frame's stale rate, eq. 4 read a body braking through
        // the swing as still at its peak rate and braked it to a stop 34 deg short of the goal:
        // issue 13's late flights, `bench/tests/tune.rs`.)
        let early = (t_apply > t_m).then(|| {
            let w_eq4 = match (repeat, earliest) {
                (false, _) => Some(w_meas),
                (true, Some((_, w_e))) => Some(w_e),
                (true, None) => None,
            };
            (r_m, w_eq4)
        });
        // 3. Governor.
        let gamma_prev = self.state.gamma.unwrap_or(r_p);
        let (alloc, j_mv) = self.allocation(joint_sc)?;
        let w_c = self.state.w_c;
        let k_omega = self.params.k_omega;
        let h_mv = self.params.gov_mv_factor * h;
        let eq4 = if self.params.gov_mv_locked {
            ExistenceMargin::new(&j_mv)
        } else {
            self.eq4_body
        };
        // A candidate's prediction, with the control law's demand, integrated body-rate
        // command and joint-rate command (before the clamp) for it: the chosen candidate's
        // are the sample's (steps 4 and 5).
        let predict = |g: &So3| {
            // Gamma^T R_p gives both the attitude error and the angle (`So3::angle_to`).
            let rel = g.transpose() * r_p;
            let u = -k_omega * w_m - self.attitude_error(&rel);
            let w_c_new = w_c + h * alloc.project(&u);
            let cmd = alloc.command(&w_c_new, &u);
            let mut angle = rel.angle();
            let mut mv_margin = eq4.at(h_mv, &(j_mv * (w_m + h * u)));
            if let Some((r_e, w_eq4)) = &early {
                angle = angle.max(g.angle_to(r_e));
                if let Some(w_e) = w_eq4 {
                    mv_margin = mv_margin.min(eq4.at(h_mv, &(j_mv * (w_e + h * u))));
                }
            }
            let prediction = Prediction {
                angle,
                cmd_norm: cmd.norm(),
                mv_margin,
            };
            (prediction, (u, w_c_new, cmd))
        };
        let (gamma, report, (u, mut w_c_new, raw)) = if self.params.gov_enable {
            // The retreat's braking directions: eq. 4's steepest direction at the measured rate,
            // the integrated body-rate command (whose growth the joint-rate limit bounds), the
            // measured rate.
            // Only a retreat needs them.
            let brakes = || [existence_brake_direction(&j_mv, h_mv, &w_m), w_c, w_m];
            self.governor
                .step_with(&gamma_prev, &self.r_d, &r_p, brakes, predict)
        } else {
            let (p, x) = predict(&self.r_d);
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
                x,
            )
        };
        // 4. Control law `u` and 5. allocation `raw` for `gamma`: computed with its
        // prediction. Clamp, anti-windup.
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
        // 6. Trigger, on the attitude and rate when the command (and the fire latch) apply.
        let error_to_target = |r: &So3| {
            // tr(R_d^T R) is the entrywise product's sum: no matrix product.
            let c = 0.5 * (self.r_d.matrix().dot(r.matrix()) - 1.0);
            c.clamp(-1.0, 1.0).acos()
        };
        let theta_err = error_to_target(&r_p);
        let within = |err: f64, w: &Vector3<f64>| {
            err <= self.params.fire_angle && w.norm() <= self.params.fire_rate_max
        };
        if meas.arm
            && within(theta_err, &w_m)
            && earliest.is_none_or(|(r_e, w_e)| within(error_to_target(&r_e), &w_e))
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
            attitude: r_p,
            delay,
            delay_known: delay_min == delay,
            theta_est: self.state.joint.theta,
            rho_used,
            governor: report,
        };
        self.state.gamma = Some(gamma);
        self.state.w_c = w_c_new;
        if !repeat {
            self.state.r_last = Some(r_m);
            self.state.r_raw_last = Some(meas.r);
            self.state.t_last = t_m;
            self.state.w_last = w_meas;
            self.state.w_diff_last = w_diff;
            self.state.t_w_last = t_w;
        }
        self.state.last = out;
        self.propagate_joint_with(&omega_cmd, joint_sc, motion_sc)?;
        Ok(out)
    }

    /// A sample whose command can never be applied (a master that steps over it and replaces its
    /// command before anyone reads it): no measurement, no decision. The joint and motion
    /// estimates advance by `h` under the command in force (the last output's), the model track
    /// gets its point at `time` plus that output's loop delay, and the sample is counted; the
    /// measurement bookkeeping, the delay identification, the reference, `W_c`, the fire latch
    /// and the fault count stay. Returns the output in force, unchanged. See *Timing*.
    ///
    /// A failure of the nominal model leaves the state as it was before the call.
    pub fn coast(&mut self, time: f64) -> Result<ControllerOutput, ControllerError> {
        let before = self.state;
        let result = self.coast_unchecked(time);
        if result.is_err() {
            self.state = before;
        }
        result
    }

    /// [`Controller::coast`] without restoring the state on failure.
    fn coast_unchecked(&mut self, time: f64) -> Result<ControllerOutput, ControllerError> {
        self.state.samples += 1;
        let out = self.state.last;
        let t_apply = time + out.delay + self.params.command_delay;
        if t_apply.is_finite() {
            let model_rate = self.model_body_rate()?;
            self.state.track.push(t_apply, model_rate);
        }
        self.propagate_joint(&out.omega_cmd)?;
        Ok(out)
    }

    /// A refused sample: hold the command, raise the fault, fire nothing new.
    fn hold_on_fault(&mut self, meas: &Measurement) -> Result<ControllerOutput, ControllerError> {
        self.state.faults += 1;
        let delay = match self.state.delay_id.short {
            Some(true) => meas.delay_min,
            _ => meas.delay,
        };
        let t_apply = meas.time + delay + self.params.command_delay;
        if t_apply.is_finite() {
            let model_rate = self.model_body_rate()?;
            self.state.track.push(t_apply, model_rate);
        }
        let out = ControllerOutput {
            fault: true,
            u: Vector3::zeros(),
            alpha: 0.0,
            fire: self.state.fired,
            theta_est: self.state.joint.theta,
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
        self.propagate_joint(&cmd)?;
        Ok(out)
    }

    /// Dead-reckons both joint estimates over one sample with `cmd` held.
    fn propagate_joint(&mut self, cmd: &Vector3<f64>) -> Result<(), ControllerError> {
        let (joint_sc, motion_sc) = self.joint_sin_cos();
        self.propagate_joint_with(cmd, joint_sc, motion_sc)
    }

    /// [`Controller::propagate_joint`] with the estimates' `joint_sin_cos` given.
    fn propagate_joint_with(
        &mut self,
        cmd: &Vector3<f64>,
        joint_sc: (f64, f64),
        motion_sc: (f64, f64),
    ) -> Result<(), ControllerError> {
        let (p, h) = (&self.params, self.params.h);
        let servo = p.bob_servo_model;
        self.joint.advance_pair_with(
            (&mut self.state.joint, joint_sc),
            (&mut self.state.motion, motion_sc),
            &p.model,
            cmd,
            h,
            servo,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use harpoon_dynamics::moser_veselov::{existence_margin, MoserVeselov};
    use harpoon_dynamics::sym3::eigenvector_sym3;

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
        assert_eq!(bad(|p| p.rate_gain = 0.0), "rate_gain");
        assert_eq!(bad(|p| p.rate_gain = 1.5), "rate_gain");
        assert_eq!(bad(|p| p.command_delay = -1e-3), "command_delay");
        assert_eq!(bad(|p| p.command_delay = 0.021), "command_delay");
        assert_eq!(bad(|p| p.command_delay = f64::NAN), "command_delay");
        assert_eq!(bad(|p| p.model.m_body = -1.0), "m_body");
        // Ratios the allocation divides by, and a nominal model too ill-conditioned to invert.
        assert_eq!(bad(|p| p.rho = 1e-9), "rho");
        assert_eq!(bad(|p| p.rho_min = 1e-300), "rho_min");
        assert_eq!(bad(|p| p.rho_axes[0] = 5e-7), "rho_x");
        assert_eq!(bad(|p| p.model.j_app = [1e-14; 3]), "J_app");
        Controller::new(ControllerParams {
            rho_axes: [RATIO_MIN; 3],
            rho: RATIO_MIN,
            ..Default::default()
        })
        .unwrap();
    }

    #[test]
    fn set_state_refuses_states_that_could_panic_or_mislead() {
        let mut c = Controller::new(ControllerParams::default()).unwrap();
        for k in 0..5 {
            let r = So3::ry(0.02 * k as f64);
            c.step(&Measurement::attitude(*r.matrix(), 0.005 * k as f64))
                .unwrap();
        }
        let good = *c.state();
        let refused = |c: &mut Controller, s: ControllerState, needle: &str| {
            let e = c.set_state(s).unwrap_err();
            assert!(e.to_string().contains(needle), "{e}");
        };
        // A track longer than its arrays once panicked on slicing.
        let mut s = good;
        s.track.len = ModelTrack::LEN + 1;
        refused(&mut c, s, "model track of 9 points");
        let mut s = good;
        s.track.times[1] = s.track.times[0];
        refused(&mut c, s, "increasing times");
        let mut s = good;
        s.w_c.x = f64::NAN;
        refused(&mut c, s, "not finite");
        let mut s = good;
        s.gamma = Some(So3::from_matrix(&(So3::ry(1.0).matrix() * 1.01), 1.0).unwrap());
        refused(&mut c, s, "not a rotation");
        let mut s = good;
        s.delay_id.residual[0] = -1.0;
        refused(&mut c, s, "delay identification");
        let mut s = good;
        s.last.omega_cmd.y = f64::INFINITY;
        refused(&mut c, s, "last output");
        assert_eq!(c.state(), &good, "unchanged");
        c.set_state(good).unwrap();
        // The serde form checks the same.
        let mut snapshot = ControllerSnapshot::from(c.clone());
        snapshot.state.track.len = 100;
        let text = serde_json::to_string(&snapshot).unwrap();
        let e = serde_json::from_str::<Controller>(&text).unwrap_err();
        assert!(e.to_string().contains("model track of 100 points"), "{e}");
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
            assert_eq!(ExistenceMargin::new(&j).at(0.005, &pi), a);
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
    fn model_track_is_piecewise_linear_and_a_newer_point_replaces_later_ones() {
        let mut t = ModelTrack::default();
        assert_eq!(t.rate_at(1.0), Vector3::zeros());
        let v = |y: f64| Vector3::new(0.0, y, 0.0);
        t.push(0.0, v(0.0));
        t.push(1.0, v(2.0));
        t.push(2.0, v(2.0));
        assert_eq!(t.rate_at(-1.0), v(0.0));
        assert_eq!(t.rate_at(0.5), v(1.0));
        assert_eq!(t.rate_at(5.0), v(2.0));
        // Trapezoids: 1 (0..1) + 2 (1..2) + 2 (2..3, held).
        assert!((t.integral(0.0, 3.0) - v(5.0)).norm() < 1e-15);
        assert!((t.integral(0.5, 1.5) - v(1.75)).norm() < 1e-15);
        // Prediction: measured 1 rad/s at 0.5 (the model 1), attitude at 1, to 2.
        let (phi, w) = t.predict(0.5, &v(1.0), 1.0, 2.0);
        assert!((w - v(2.0)).norm() < 1e-15, "{w:?}");
        assert!((phi - v(2.0)).norm() < 1e-15, "{phi:?}");
        // A point at or before the last replaces it.
        t.push(1.5, v(-1.0));
        assert_eq!(t.points().count(), 3);
        assert_eq!(t.rate_at(3.0), v(-1.0));
        for k in 0..20 {
            t.push(3.0 + k as f64, v(k as f64));
        }
        assert_eq!(t.points().count(), ModelTrack::LEN);
        assert_eq!(t.points().next().unwrap().0, 3.0 + 12.0);
    }

    #[test]
    fn delay_identification_takes_the_candidate_the_rate_follows_only_when_decisive() {
        // The model's rate ramps up from t = 1 (track times: the long candidate's).
        let mut track = ModelTrack::default();
        for k in 0..8 {
            let t = k as f64;
            track.push(t, Vector3::new(0.0, (t - 1.0).max(0.0), 0.0));
        }
        let measured = |shift: f64, t: f64| (t + shift - 1.0).max(0.0);
        for (shift, short) in [(0.0, false), (1.0, true)] {
            let mut id = DelayIdentification::default();
            for k in 1..6 {
                let (t0, t1) = (k as f64 - 0.5, k as f64 + 0.5);
                let dw = Vector3::new(0.0, measured(shift, t1) - measured(shift, t0), 0.0);
                id.update(&track, 1.0, (t0, t1), &dw);
            }
            assert_eq!(id.short, Some(short), "shift {shift}: {id:?}");
        }
        // No excitation, no decision.
        let mut id = DelayIdentification::default();
        for k in 1..6 {
            let t = k as f64 + 10.0;
            id.update(&track, 1.0, (t, t + 1.0), &Vector3::zeros());
        }
        assert_eq!(id.short, None);
        // Both candidates equally wrong: no decision either.
        let mut id = DelayIdentification::default();
        for k in 1..6 {
            let (t0, t1) = (k as f64 - 0.5, k as f64 + 0.5);
            id.update(&track, 1.0, (t0, t1), &Vector3::new(3.0, 0.0, 0.0));
        }
        assert_eq!(id.short, None, "{id:?}");
    }

    #[test]
    fn feedthrough_samples_predict_nothing_and_late_ones_hold_their_bounds_at_both_ends() {
        let r = Matrix3::identity();
        let mut now = Controller::new(ControllerParams::default()).unwrap();
        let out = now.step(&Measurement::attitude(r, 0.0)).unwrap();
        assert!(out.delay_known && out.delay == 0.0);
        assert_eq!(out.attitude, So3::identity());
        let mut late = Controller::new(ControllerParams::default()).unwrap();
        let h = late.params().h;
        let ambiguous = Measurement {
            delay: h,
            delay_min: 0.0,
            ..Measurement::attitude(r, 0.0)
        };
        let out = late.step(&ambiguous).unwrap();
        assert!(!out.delay_known && out.delay == h);
        // At rest the first prediction is the measurement; the governor's angle bound holds for
        // both.
        assert!(out.governor.prediction.angle <= late.params().gov_theta_max);
        // Timing that makes no sense is a fault, not a panic.
        for (delay, delay_min) in [(-h, -h), (h, 2.0 * h), (f64::NAN, 0.0)] {
            let bad = late
                .step(&Measurement {
                    delay,
                    delay_min,
                    ..Measurement::attitude(r, h)
                })
                .unwrap();
            assert!(bad.fault, "{delay} {delay_min}");
        }
        let t_bad = late.step(&Measurement::attitude(r, f64::INFINITY)).unwrap();
        assert!(t_bad.fault);
        // A distinct attitude at a time that does not advance is refused too.
        let mut c = Controller::new(ControllerParams::default()).unwrap();
        c.step(&Measurement::attitude(r, 0.01)).unwrap();
        let back = c
            .step(&Measurement::attitude(*So3::rx(0.01).matrix(), 0.005))
            .unwrap();
        assert!(back.fault);
    }

    #[test]
    fn first_sample_has_zero_rate_and_the_reference_starts_at_the_measurement() {
        let mut c = Controller::new(ControllerParams::default()).unwrap();
        let out = c
            .step(&Measurement {
                arm: false,
                ..Measurement::attitude(Matrix3::identity(), 0.0)
            })
            .unwrap();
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

    /// The interleaved pair advance is the two single advances bit for bit, through a swing
    /// with the servo saturated and reversing, at 5 and 2.5 ms samples (5 and 3 sub-steps).
    #[test]
    fn the_pair_advance_is_the_two_single_advances() {
        let m = PlantParams::default();
        let joint = JointModel::new(&m).unwrap();
        let n = joint.geo.n;
        for h in [0.005, 0.0025] {
            let mut pair = [
                JointEstimate::at_rest(0.3, &n),
                JointEstimate::at_rest(-1.1, &n),
            ];
            let mut single = pair;
            for k in 0..200 {
                let cmd = (150.0 * (0.05 * k as f64).sin()) * n;
                let [a, b] = &mut pair;
                let (sa, sb) = (joint.sin_cos(a), joint.sin_cos(b));
                joint
                    .advance_pair_with((a, sa), (b, sb), &m, &cmd, h, true)
                    .unwrap();
                for (est, velocity_terms) in single.iter_mut().zip([false, true]) {
                    let sc = joint.sin_cos(est);
                    joint
                        .advance_with(est, sc, &m, &cmd, h, true, velocity_terms)
                        .unwrap();
                }
                assert_eq!(pair, single, "sample {k}, h = {h}");
            }
            assert!(
                pair[1].theta.abs() > 1.0,
                "the estimates moved: {:?}",
                pair[1]
            );
        }
    }

    /// The sine and cosine a servo advance carries to the next sample stay within 2e-13 of the
    /// angle's own on a +-15 rad swing (their rounding bound there: 40 ulp of 15 rad plus 80
    /// angle additions, 8.7e-14; the tolerance 1.5e-11) and are taken from the angle again
    /// after `JointEstimate::TRIG_MAX_ADDITIONS` sub-steps; they are used only for the angle they
    /// belong to, and a state whose carried values do not belong to its angle is refused.
    #[test]
    fn carried_sine_and_cosine_stay_on_the_angle_and_are_refreshed() {
        let m = PlantParams::default();
        let joint = JointModel::new(&m).unwrap();
        let n = joint.geo.n;
        let mut pair = [
            JointEstimate::at_rest(0.3, &n),
            JointEstimate::at_rest(-1.1, &n),
        ];
        let (mut worst, mut swing, mut refreshed, mut oldest) = (0.0f64, 0.0f64, 0, 0);
        for k in 0..2000 {
            // Swings of +-150 rad/s: up to 0.15 rad per 1 ms sub-step.
            let cmd = (150.0 * (0.05 * k as f64).sin()) * n;
            let [a, b] = &mut pair;
            let (sa, sb) = (joint.sin_cos(a), joint.sin_cos(b));
            joint
                .advance_pair_with((a, sa), (b, sb), &m, &cmd, 0.005, true)
                .unwrap();
            for est in &pair {
                swing = swing.max(est.theta.abs());
                let t = est
                    .trig
                    .expect("a servo advance carries the sine and cosine");
                assert_eq!(t.theta.to_bits(), est.theta.to_bits());
                let (sin, cos) = est.theta.sin_cos();
                if t.age == 0 {
                    refreshed += 1;
                    assert_eq!((t.sin, t.cos), (sin, cos));
                }
                worst = worst.max((t.sin - sin).abs()).max((t.cos - cos).abs());
                oldest = oldest.max(t.age);
                assert_eq!(joint.sin_cos(est), (t.sin, t.cos));
            }
        }
        assert!(worst < 2e-13, "carried sine and cosine {worst:e} off");
        assert!(swing > 10.0, "the estimates swung to {swing} rad only");
        // Five sub-steps per 5 ms sample: carried 15 samples, taken from the angle at the 16th.
        assert_eq!(oldest, JointEstimate::TRIG_MAX_ADDITIONS - 5);
        assert_eq!(refreshed, 2 * 2000 / 16);
        // An angle changed since (a state set by hand) takes its own sine and cosine.
        let mut moved = pair[0];
        moved.theta += 0.5;
        assert_eq!(joint.sin_cos(&moved), moved.theta.sin_cos());
        // A state is refused whose carried values are not their angle's (whether that is the
        // estimate's angle now or not: it may come back), or older than a refresh allows; the
        // values of another angle than the estimate's are accepted when they are that angle's.
        let mut c = Controller::new(ControllerParams::default()).unwrap();
        let good = *c.state();
        let carrying = |theta: f64, sin_off: f64, age: u32| {
            let mut s = good;
            s.joint.trig = Some(CarriedTrig {
                theta,
                sin: theta.sin() + sin_off,
                cos: theta.cos(),
                age,
            });
            s
        };
        let theta = good.joint.theta;
        for (s, needle) in [
            (carrying(theta, 1e-9, 5), "carried (sin, cos)"),
            (carrying(theta + 1.0, f64::NAN, 5), "carried (sin, cos)"),
            (carrying(f64::INFINITY, 0.0, 5), "carried (sin, cos)"),
            (carrying(theta, 0.0, u32::MAX), "angle additions old"),
        ] {
            let e = c.set_state(s).unwrap_err();
            assert!(e.to_string().contains(needle), "{e}");
        }
        c.set_state(carrying(theta + 1.0, 0.0, 5)).unwrap();
        c.set_state(carrying(
            theta,
            1e-13,
            JointEstimate::TRIG_MAX_ADDITIONS - 1,
        ))
        .unwrap();
        // A state written before the field existed reads as carrying nothing.
        let mut json = serde_json::to_value(*c.state()).unwrap();
        json["joint"].as_object_mut().unwrap().remove("trig");
        let old: ControllerState = serde_json::from_value(json).unwrap();
        assert_eq!(old.joint.trig, None);
    }

    /// The rate observer corrects an estimate, never the first sample's assumed rest: a body
    /// already turning at release gets its differenced rate in full at the first difference
    /// (blended with the assumed rest it would be half of it at `rate_gain = 0.5`).
    #[test]
    fn the_rate_observer_starts_from_the_first_difference() {
        let h = 0.005;
        let w = Vector3::new(0.0, 10.0, 0.0);
        let mut c = Controller::new(ControllerParams {
            rate_gain: 0.5,
            ..ControllerParams::default()
        })
        .unwrap();
        let attitude = |k: usize| *So3::exp(&(k as f64 * h * w)).matrix();
        let quiet = |k: usize| Measurement {
            arm: false,
            ..Measurement::attitude(attitude(k), k as f64 * h)
        };
        c.step(&quiet(0)).unwrap();
        let first = c.step(&quiet(1)).unwrap();
        assert!((first.omega_m - w).norm() < 1e-9, "{:?}", first.omega_m);
    }
}
