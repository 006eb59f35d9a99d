//! The Harpoon controller FMU (`harpoon_controller`, FMI 2.0 and 3.0 Co-Simulation): DESIGN
//! section 7's controller variables mapped onto [`harpoon_control::Controller`].
//!
//! A sampled-data controller with sampling interval `h` (parameter, default 5 ms): sample `k` is
//! taken at `t_k = startTime + k h` from the inputs as they are then. Timing, whatever the
//! master (the FMU's `documentation/index.html` says the same for users):
//!
//! - The outputs a master reads at a communication point `t` are the command to apply from `t`
//!   on; they do not change at `t` once read.
//! - At a sample instant, if the master has set inputs since the last `fmi2DoStep` before it
//!   first reads an output (the feedthrough order: set the attitude, read the command, step),
//!   the sample at `t_k` answers those inputs at once: loop delay 0 (the loop of the library's
//!   closed-loop tests, bit for bit).
//! - If it reads first (libcosim, FMU containers, Gauss-Seidel, a loop that reads right after
//!   `fmi2DoStep`), it gets the outputs of the last step, and the sample at `t_k` is taken at
//!   `fmi2DoStep` from the inputs held then; its command is read after the step. Whether the
//!   plant then applies it over the step just taken (Gauss-Seidel) or over the next (Jacobi)
//!   is invisible to an FMU, so the controller predicts one step ahead, keeps its constraints
//!   for both, and finds which the plant follows within the first 50 ms of a flip
//!   (`loop_delay_used`, `loop_delay_known`). `loop_delay` (samples) fixes the delay instead.
//! - Reads in initialization mode give the initial outputs (no command) and take no sample.
//! - An attitude set again unchanged is no new measurement (the rate is held, never 0; the
//!   next distinct attitude's rate divides by the true time since the last one).
//!
//! `fmi2DoStep` commits every sample in `[t, t + step)`, later ones with the inputs held. A
//! step spanning several samples from a feedthrough point (the paced HIL loop's step after a
//! lost motion-capture frame) shows the first sample's command for the whole step, and the
//! master sets the next attitude before it reads again: no later sample's command is ever
//! read, so those samples coast ([`Controller::coast`]: the joint estimates advance under the
//! command shown, no new command, the reference held). From a point read first (or with
//! `loop_delay >= 1`) the last sample's command is the one read after the step: every sample
//! there is taken with [`Controller::step`].

use harpoon_control::{
    Controller, ControllerError, ControllerOutput, ControllerParams, Measurement,
};
use harpoon_dynamics::JointKind;
use harpoon_fmi::{
    boolean_input, boolean_output, boolean_parameter, integer_parameter, real_input, real_output,
    real_parameter, DefaultExperiment, Events, Feedthrough, Model, ModelError, ModelInfo,
    StepError, UnitDefinition, Variable,
};
use harpoon_interface::controller;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// The controller FMU's inputs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControllerInputs {
    /// Measured attitude, row-major (`R_11 ... R_33`).
    pub r: [[f64; 3]; 3],
    /// Measured body rate (`omega_b_x/y/z`), read only with `use_rate_input`.
    pub omega_b: [f64; 3],
    /// Arm switch.
    pub arm: bool,
}

impl Default for ControllerInputs {
    fn default() -> Self {
        ControllerInputs {
            r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            omega_b: [0.0; 3],
            arm: false,
        }
    }
}

impl ControllerInputs {
    /// As the library's measurement taken at `time`, its command applying `delay` later (or
    /// `delay_min`, when the master does not tell).
    pub fn measurement(&self, time: f64, delay: f64, delay_min: f64) -> Measurement {
        let r = &self.r;
        Measurement {
            r: Matrix3::new(
                r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
            ),
            omega: Some(Vector3::from(self.omega_b)),
            arm: self.arm,
            time,
            delay,
            delay_min,
        }
    }
}

/// How the outputs at the current communication point were first asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum PointTiming {
    /// Not read yet at this point.
    #[default]
    Open,
    /// First read after inputs were set here: the sample here answers them (loop delay 0).
    Feedthrough,
    /// First read before any input was set here: the last step's outputs stay shown; the
    /// sample here is taken at `fmi2DoStep`.
    Held,
}

/// The outputs an `fmi2Get*` reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Shown {
    /// The last committed sample's (the initial outputs before the first; none before
    /// initialization).
    #[default]
    Committed,
    /// The pending sample's: a feedthrough point, inputs set before the read.
    Pending,
}

/// A sample computed from the current inputs but not yet committed by `fmi2DoStep`; the
/// controller after it is [`ControllerFmu`]'s `scratch`.
#[derive(Debug, Clone)]
struct PendingSample {
    inputs: ControllerInputs,
    timing: (f64, f64),
    output: ControllerOutput,
}

/// The controller FMU's model.
#[derive(Debug, Clone)]
pub struct ControllerFmu {
    /// Parameters (start values: `ControllerParams::default()`).
    pub params: ControllerParams,
    /// Loop delay in samples between a sample and its command's application, or -1: found
    /// from the master's calls and the measurements (module docs).
    pub loop_delay: i32,
    /// Inputs.
    pub inputs: ControllerInputs,
    /// `startTime`: sample k is at `start_time + k h`.
    pub start_time: f64,
    /// Samples committed.
    pub samples: u64,
    /// The controller after the last committed sample, once initialized.
    pub controller: Option<Box<Controller>>,
    /// Which outputs are shown now: the pending sample's at a feedthrough point, else the last
    /// committed (read in place, not copied per call).
    pub shown: Shown,
    /// Inputs were set since the last `fmi2DoStep` (or since initialization mode ended).
    pub inputs_fresh: bool,
    /// How the current communication point was first read.
    pub point: PointTiming,
    /// Initialization mode is over.
    pub stepping: bool,
    pending: Option<PendingSample>,
    /// The controller after the pending sample while there is one, else spare: a pending
    /// sample is stepped into it from the committed state (`Controller::step_from`: a state
    /// copy, not a clone), and a commit swaps it with `controller` (two pointers).
    scratch: Option<Box<Controller>>,
}

/// The controller FMU's complete state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ControllerFmuSnapshot {
    /// Parameters.
    pub params: ControllerParams,
    /// `loop_delay`.
    pub loop_delay: i32,
    /// Inputs.
    pub inputs: ControllerInputs,
    /// `startTime`.
    pub start_time: f64,
    /// Samples committed.
    pub samples: u64,
    /// The controller (parameters and state), once initialized.
    pub controller: Option<Controller>,
    /// Inputs set since the last step.
    pub inputs_fresh: bool,
    /// How the current point was first read.
    pub point: PointTiming,
    /// Initialization mode is over.
    pub stepping: bool,
}

impl ControllerFmu {
    fn out<T>(&self, f: impl Fn(&ControllerOutput) -> T) -> Option<T> {
        let output = match self.shown {
            Shown::Pending => self.pending.as_ref().map(|p| &p.output),
            Shown::Committed => self.controller.as_deref().map(Controller::output),
        };
        output.map(f)
    }

    /// Time of the next sample to commit.
    fn next_sample_time(&self) -> f64 {
        self.start_time + self.samples as f64 * self.params.h
    }

    /// Tolerance for "at a sample instant" (s).
    fn tolerance(&self) -> f64 {
        1e-6 * self.params.h
    }

    /// `(delay, delay_min)` for a sample taken at `fmi2DoStep`: one step or none when not told.
    fn step_timing(&self) -> (f64, f64) {
        let h = self.params.h;
        match self.loop_delay {
            d if d < 0 => (h, 0.0),
            d => (d as f64 * h, d as f64 * h),
        }
    }

    /// The sample at the next sample instant with the current inputs, taken with `timing`
    /// (cached while inputs and timing are unchanged); `None` before initialization.
    fn pending(&mut self, timing: (f64, f64)) -> Result<Option<&PendingSample>, ControllerError> {
        let Some(controller) = self.controller.as_ref() else {
            return Ok(None);
        };
        let time = self.next_sample_time();
        let fresh = self
            .pending
            .as_ref()
            .is_some_and(|p| p.inputs == self.inputs && p.timing == timing);
        if !fresh {
            self.pending = None;
            let after = self
                .scratch
                .get_or_insert_with(|| Box::new(Controller::clone(controller)));
            let output = after.step_from(
                controller,
                &self.inputs.measurement(time, timing.0, timing.1),
            )?;
            self.pending = Some(PendingSample {
                inputs: self.inputs,
                timing,
                output,
            });
        }
        Ok(self.pending.as_ref())
    }
}

impl Model for ControllerFmu {
    type Snapshot = ControllerFmuSnapshot;

    fn info() -> &'static ModelInfo<Self> {
        &INFO
    }

    fn new() -> Self {
        ControllerFmu {
            params: ControllerParams::default(),
            loop_delay: -1,
            inputs: ControllerInputs::default(),
            start_time: 0.0,
            samples: 0,
            controller: None,
            shown: Shown::Committed,
            inputs_fresh: false,
            point: PointTiming::Open,
            stepping: false,
            pending: None,
            scratch: None,
        }
    }

    fn initialize(&mut self, start_time: f64, events: &mut Events) -> Result<(), ModelError> {
        self.controller = None;
        self.shown = Shown::Committed;
        self.pending = None;
        self.scratch = None;
        self.samples = 0;
        self.start_time = start_time;
        self.point = PointTiming::Open;
        self.stepping = false;
        let controller = Controller::new(self.params.clone()).map_err(|p| {
            ModelError::invalid_parameter(&INFO, &["model_"], &p.field, &p.value, &p.expected)
        })?;
        events.push(format!(
            "controller built: target roll/pitch/yaw = {:?} rad, sampling h = {} s, loop delay {}",
            [self.params.roll_d, self.params.pitch_d, self.params.yaw_d],
            self.params.h,
            match self.loop_delay {
                d if d < 0 => "found from the master's calls".to_string(),
                d => format!("{d} sample(s)"),
            }
        ));
        self.controller = Some(Box::new(controller));
        Ok(())
    }

    fn start_stepping(&mut self) {
        self.stepping = true;
        self.inputs_fresh = false;
        self.point = PointTiming::Open;
        self.pending = None;
    }

    fn inputs_set(&mut self) {
        self.inputs_fresh = true;
    }

    fn calculate(&mut self, time: f64) -> Result<(), ModelError> {
        let at_sample = self.stepping && (time - self.next_sample_time()).abs() <= self.tolerance();
        if at_sample && self.point == PointTiming::Open {
            self.point = if self.inputs_fresh && self.loop_delay <= 0 {
                PointTiming::Feedthrough
            } else {
                PointTiming::Held
            };
        }
        self.shown = Shown::Committed;
        if at_sample && self.point == PointTiming::Feedthrough {
            let pending = self
                .pending((0.0, 0.0))
                .map_err(|e| ModelError(e.to_string()))?;
            if pending.is_some() {
                self.shown = Shown::Pending;
            }
        }
        Ok(())
    }

    fn do_step(&mut self, time: f64, step: f64, events: &mut Events) -> Result<(), StepError> {
        let end = time + step;
        let mut first = true;
        while self.next_sample_time() < end - self.tolerance() {
            if !first && self.point == PointTiming::Feedthrough {
                // The master set the inputs before it read the command here, and will again at
                // the next point, so no command computed inside this step is ever read: the
                // controller coasts under the one shown (module docs).
                let time = self.next_sample_time();
                self.controller
                    .as_mut()
                    .ok_or_else(|| StepError::Error("the controller is not initialized".into()))?
                    .coast(time)
                    .map_err(|e| StepError::Error(e.to_string()))?;
                self.samples += 1;
                continue;
            }
            let was_fired = self.controller.as_deref().is_some_and(Controller::fired);
            let timing = if first && self.point == PointTiming::Feedthrough {
                (0.0, 0.0)
            } else {
                self.step_timing()
            };
            first = false;
            // The sample is computed (or still cached) for these inputs and this timing, then
            // taken over whole: the scratch controller it was stepped into becomes the
            // committed one without another copy.
            let computed = self
                .pending(timing)
                .map_err(|e| StepError::Error(e.to_string()))?
                .is_some();
            let Some(sample) = self.pending.take().filter(|_| computed) else {
                return Err(StepError::Error("the controller is not initialized".into()));
            };
            if sample.output.fire && !was_fired {
                events.push(format!(
                    "fire latched at t = {} s, error {:.3} deg",
                    self.next_sample_time(),
                    sample.output.theta_err.to_degrees()
                ));
            }
            let known = self
                .controller
                .as_ref()
                .is_some_and(|c| c.output().delay_known);
            if sample.output.delay_known && !known && timing.0 != timing.1 {
                events.push(format!(
                    "loop delay identified at t = {} s: {} s (the master applies the command \
                     {})",
                    self.next_sample_time(),
                    sample.output.delay,
                    if sample.output.delay == 0.0 {
                        "over the step it was read after, as Gauss-Seidel does"
                    } else {
                        "over the step after it was read, as Jacobi does"
                    }
                ));
            }
            std::mem::swap(&mut self.controller, &mut self.scratch);
            self.samples += 1;
        }
        self.shown = Shown::Committed;
        self.inputs_fresh = false;
        self.point = PointTiming::Open;
        Ok(())
    }

    fn snapshot(&self) -> ControllerFmuSnapshot {
        ControllerFmuSnapshot {
            params: self.params.clone(),
            loop_delay: self.loop_delay,
            inputs: self.inputs,
            start_time: self.start_time,
            samples: self.samples,
            controller: self.controller.as_deref().cloned(),
            inputs_fresh: self.inputs_fresh,
            point: self.point,
            stepping: self.stepping,
        }
    }

    /// `model_joint_type=<code>`: a state restores only into a controller whose nominal model
    /// has the same joint type.
    fn snapshot_kind(snapshot: &ControllerFmuSnapshot) -> String {
        model_joint_kind(snapshot.params.model.joint_type)
    }

    fn state_kind(&self) -> String {
        model_joint_kind(self.params.model.joint_type)
    }

    /// Restores a snapshot. Its controller's parameters and state are checked (also when read
    /// from bytes, by `Controller`'s serde form); once stepping, its parameters must be the
    /// FMU's (no parameter changes after initialization).
    fn is_initialized(&self) -> bool {
        self.controller.is_some()
    }

    fn restore(&mut self, s: ControllerFmuSnapshot) -> Result<(), ModelError> {
        if !s.start_time.is_finite() {
            return Err(ModelError(format!(
                "the snapshot's startTime {} is not finite",
                s.start_time
            )));
        }
        if let Some(c) = &s.controller {
            if s.stepping && c.params() != &s.params {
                return Err(ModelError(
                    "the snapshot's controller was built from other parameters than the FMU's"
                        .into(),
                ));
            }
            Controller::check_state(c.state()).map_err(|e| ModelError(e.to_string()))?;
        }
        self.params = s.params;
        self.loop_delay = s.loop_delay;
        self.inputs = s.inputs;
        self.start_time = s.start_time;
        self.samples = s.samples;
        self.shown = Shown::Committed;
        self.controller = s.controller.map(Box::new);
        self.inputs_fresh = s.inputs_fresh;
        self.point = s.point;
        self.stepping = s.stepping;
        self.pending = None;
        // The spare controller is rebuilt from the restored one at the next sample: parameters
        // that compare equal as numbers (`-0.0 == 0.0`) may still differ in the model they
        // built, and `Controller::step_from` copies only the state between equal ones.
        self.scratch = None;
        Ok(())
    }
}

/// The controller's state kind: its nominal model's joint type as the FMU variable.
fn model_joint_kind(joint: JointKind) -> String {
    format!("model_joint_type={}", joint.code())
}

/// Units of the controller's variables.
pub const UNITS: &[UnitDefinition] = &[
    UnitDefinition::new("rad", 0, 0, 0, 1),
    UnitDefinition::new("rad/s", 0, 0, -1, 1),
    UnitDefinition::new("rad/s2", 0, 0, -2, 1),
    UnitDefinition::new("1/s", 0, 0, -1, 0),
    UnitDefinition::new("1/s2", 0, 0, -2, 0),
    UnitDefinition::new("s", 0, 0, 1, 0),
    UnitDefinition::new("m", 0, 1, 0, 0),
    UnitDefinition::new("kg", 1, 0, 0, 0),
    UnitDefinition::new("kg.m2", 1, 2, 0, 0),
    UnitDefinition::new("N.m", 1, 2, -2, 0),
    UnitDefinition::new("N.m.s/rad", 1, 2, -1, -1),
];

type C = ControllerFmu;

/// The variable table (DESIGN section 7). Value references are stable: new variables get new
/// numbers, existing ones never change.
pub static VARIABLES: &[Variable<ControllerFmu>] = &[
    // Inputs.
    real_input!(C, controller::R[0], 0, None, "Measured body attitude R_b (body to world), row 1 column 1", m => m.inputs.r[0][0]),
    real_input!(C, controller::R[1], 1, None, "Measured attitude, row 1 column 2", m => m.inputs.r[0][1]),
    real_input!(C, controller::R[2], 2, None, "Measured attitude, row 1 column 3", m => m.inputs.r[0][2]),
    real_input!(C, controller::R[3], 3, None, "Measured attitude, row 2 column 1", m => m.inputs.r[1][0]),
    real_input!(C, controller::R[4], 4, None, "Measured attitude, row 2 column 2", m => m.inputs.r[1][1]),
    real_input!(C, controller::R[5], 5, None, "Measured attitude, row 2 column 3", m => m.inputs.r[1][2]),
    real_input!(C, controller::R[6], 6, None, "Measured attitude, row 3 column 1", m => m.inputs.r[2][0]),
    real_input!(C, controller::R[7], 7, None, "Measured attitude, row 3 column 2", m => m.inputs.r[2][1]),
    real_input!(C, controller::R[8], 8, None, "Measured attitude, row 3 column 3", m => m.inputs.r[2][2]),
    real_input!(C, controller::OMEGA_B[0], 9, Some("rad/s"), "Measured body rate, body x (read only with use_rate_input)", m => m.inputs.omega_b[0]),
    real_input!(C, controller::OMEGA_B[1], 10, Some("rad/s"), "Measured body rate, body y", m => m.inputs.omega_b[1]),
    real_input!(C, controller::OMEGA_B[2], 11, Some("rad/s"), "Measured body rate, body z", m => m.inputs.omega_b[2]),
    boolean_input!(C, controller::ARM, 12, "Operator's arm switch: the gear never fires without it", m => m.inputs.arm),
    // Outputs.
    real_output!(C, controller::OMEGA_CMD[0], 100, Discrete, Some("rad/s"), "Joint-rate command, body x (held until the next sample)", m => m.out(|o| o.omega_cmd.x)),
    real_output!(C, controller::OMEGA_CMD[1], 101, Discrete, Some("rad/s"), "Joint-rate command, body y", m => m.out(|o| o.omega_cmd.y)),
    real_output!(C, controller::OMEGA_CMD[2], 102, Discrete, Some("rad/s"), "Joint-rate command, body z", m => m.out(|o| o.omega_cmd.z)),
    boolean_output!(C, controller::FIRE, 103, "Fire latch for the landing gear", m => m.out(|o| o.fire)),
    real_output!(C, "u_x", 104, Discrete, Some("rad/s2"), "Angular-acceleration demand u, body x", m => m.out(|o| o.u.x)),
    real_output!(C, "u_y", 105, Discrete, Some("rad/s2"), "Angular-acceleration demand u, body y", m => m.out(|o| o.u.y)),
    real_output!(C, "u_z", 106, Discrete, Some("rad/s2"), "Angular-acceleration demand u, body z", m => m.out(|o| o.u.z)),
    real_output!(C, controller::THETA_ERR, 107, Discrete, Some("rad"), "Eigen-axis angle between R_d and the attitude when the command applies (the measured one, predicted over the loop delay)", m => m.out(|o| o.theta_err)),
    real_output!(C, "alpha", 108, Discrete, None, "Reference-governor step in [0, 1]", m => m.out(|o| o.alpha)),
    real_output!(C, controller::REF_Q[0], 109, Discrete, None, "Governed reference Gamma as a quaternion, scalar part", m => m.out(|o| o.ref_q[0])),
    real_output!(C, controller::REF_Q[1], 110, Discrete, None, "Governed reference Gamma, x", m => m.out(|o| o.ref_q[1])),
    real_output!(C, controller::REF_Q[2], 111, Discrete, None, "Governed reference Gamma, y", m => m.out(|o| o.ref_q[2])),
    real_output!(C, controller::REF_Q[3], 112, Discrete, None, "Governed reference Gamma, z", m => m.out(|o| o.ref_q[3])),
    boolean_output!(C, "fault", 113, "The measurement was refused at this sample (command held)", m => m.out(|o| o.fault)),
    real_output!(C, "omega_m_x", 114, Discrete, Some("rad/s"), "Body rate used by the control law (from distinct attitudes over their true interval, predicted over the loop delay), body x", m => m.out(|o| o.omega_m.x)),
    real_output!(C, "omega_m_y", 115, Discrete, Some("rad/s"), "Body rate used, body y", m => m.out(|o| o.omega_m.y)),
    real_output!(C, "omega_m_z", 116, Discrete, Some("rad/s"), "Body rate used, body z", m => m.out(|o| o.omega_m.z)),
    real_output!(C, "theta_est", 117, Discrete, Some("rad"), "Dead-reckoned joint angle", m => m.out(|o| o.theta_est)),
    real_output!(C, "rho_used", 118, Discrete, None, "Allocation ratio used (body rate per joint rate)", m => m.out(|o| o.rho_used)),
    real_output!(C, "loop_delay_used", 119, Discrete, Some("s"), "Loop delay the command was computed for: 0 (read after its attitude was set, or Gauss-Seidel found), h (Jacobi)", m => m.out(|o| o.delay)),
    boolean_output!(C, "loop_delay_known", 120, "The loop delay is known (feedthrough, set by loop_delay, or identified); until then the constraints hold for 0 and h", m => m.out(|o| o.delay_known)),
    // Parameters.
    real_parameter!(C, "h", 200, Some("s"), "Sampling interval (use it as the communication step)", m => m.params.h),
    real_parameter!(C, controller::ROLL_D, 201, Some("rad"), "Desired roll (ZYX)", m => m.params.roll_d),
    real_parameter!(C, controller::PITCH_D, 202, Some("rad"), "Desired pitch (ZYX); pi is the perching flip", m => m.params.pitch_d),
    real_parameter!(C, controller::YAW_D, 203, Some("rad"), "Desired yaw (ZYX)", m => m.params.yaw_d),
    real_parameter!(C, "K_R_x", 204, Some("1/s2"), "Attitude gain K2, x", m => m.params.k_r[0]),
    real_parameter!(C, "K_R_y", 205, Some("1/s2"), "Attitude gain K2, y", m => m.params.k_r[1]),
    real_parameter!(C, "K_R_z", 206, Some("1/s2"), "Attitude gain K2, z", m => m.params.k_r[2]),
    real_parameter!(C, "K_omega", 207, Some("1/s"), "Rate gain", m => m.params.k_omega),
    real_parameter!(C, "rho", 208, None, "Fixed body rate per joint rate (revolute, without rho_schedule)", m => m.params.rho),
    real_parameter!(C, controller::OMEGA_MAX, 209, Some("rad/s"), "Joint-rate command limit", m => m.params.omega_max),
    real_parameter!(C, controller::FIRE_ANGLE, 210, Some("rad"), "Largest attitude error at which the gear may fire", m => m.params.fire_angle),
    real_parameter!(C, "fire_rate_max", 211, Some("rad/s"), "Largest body-rate norm at which the gear may fire", m => m.params.fire_rate_max),
    boolean_parameter!(C, "use_rate_input", 212, "Take the body rate from omega_b_* instead of differencing attitudes", m => m.params.use_rate_input),
    boolean_parameter!(C, "gov_enable", 213, "Enable the reference governor (else Gamma = R_d, alpha = 1)", m => m.params.gov_enable),
    real_parameter!(C, "gov_theta_max", 214, Some("rad"), "Governor: largest angle between Gamma and the measured attitude", m => m.params.gov_theta_max),
    real_parameter!(C, controller::GOV_RATE_MARGIN, 215, None, "Governor: predicted command kept below gov_rate_margin * omega_max", m => m.params.gov_rate_margin),
    integer_parameter!(C, "gov_iterations", 216, 1, 60, "Governor: bisection steps on alpha",
        m => m.params.gov_iterations as i32,
        (m, x) => m.params.gov_iterations = x.max(1) as u32),
    boolean_parameter!(C, "gov_mv_locked", 217, "Governor: Moser-Veselov existence with the locked inertia (else the body's)", m => m.params.gov_mv_locked),
    real_parameter!(C, "rho_x", 218, None, "Fixed per-axis allocation ratio, x (spherical, without rho_schedule)", m => m.params.rho_axes[0]),
    real_parameter!(C, "rho_y", 219, None, "Fixed per-axis allocation ratio, y", m => m.params.rho_axes[1]),
    real_parameter!(C, "rho_z", 220, None, "Fixed per-axis allocation ratio, z", m => m.params.rho_axes[2]),
    boolean_parameter!(C, "rho_schedule", 221, "Schedule the allocation on the nominal model at the estimated joint state", m => m.params.rho_schedule),
    real_parameter!(C, "rho_min", 222, None, "Floor of the scheduled allocation ratios", m => m.params.rho_min),
    boolean_parameter!(C, "bob_servo_model", 223, "Dead-reckon the joint through the nominal servo model (else integrate the command)", m => m.params.bob_servo_model),
    boolean_parameter!(C, "servo_lead", 224, "Lead the command by the nominal servo lag", m => m.params.servo_lead),
    real_parameter!(C, "meas_orth_tol", 225, None, "Measured matrices with ||M^T M - I||_F above this are refused", m => m.params.meas_orth_tol),
    integer_parameter!(C, "model_joint_type", 226, 0, 2, "Joint of the controller's nominal model: 0 locked, 1 revolute, 2 spherical",
        m => m.params.model.joint_type.code(),
        (m, x) => m.params.model.joint_type = JointKind::from_code(x).unwrap_or(m.params.model.joint_type)),
    // The nominal model of the robot (allocation schedule, joint estimate, servo lead, eq. 4):
    // the plant's parameter names with the prefix `model_`; set them to fly another robot.
    real_parameter!(C, "model_m_body", 227, Some("kg"), "Nominal model: body mass", min = Some(0.0), m => m.params.model.m_body),
    real_parameter!(C, "model_m_app", 228, Some("kg"), "Nominal model: appendage mass", min = Some(0.0), m => m.params.model.m_app),
    real_parameter!(C, "model_J_body_xx", 229, Some("kg.m2"), "Nominal model: body principal inertia, x", min = Some(0.0), m => m.params.model.j_body[0]),
    real_parameter!(C, "model_J_body_yy", 230, Some("kg.m2"), "Nominal model: body principal inertia, y", min = Some(0.0), m => m.params.model.j_body[1]),
    real_parameter!(C, "model_J_body_zz", 231, Some("kg.m2"), "Nominal model: body principal inertia, z", min = Some(0.0), m => m.params.model.j_body[2]),
    real_parameter!(C, "model_J_app_xx", 232, Some("kg.m2"), "Nominal model: appendage principal inertia, x", min = Some(0.0), m => m.params.model.j_app[0]),
    real_parameter!(C, "model_J_app_yy", 233, Some("kg.m2"), "Nominal model: appendage principal inertia, y", min = Some(0.0), m => m.params.model.j_app[1]),
    real_parameter!(C, "model_J_app_zz", 234, Some("kg.m2"), "Nominal model: appendage principal inertia, z", min = Some(0.0), m => m.params.model.j_app[2]),
    real_parameter!(C, "model_d_body_x", 235, Some("m"), "Nominal model: body COM to joint, body x", m => m.params.model.d_body[0]),
    real_parameter!(C, "model_d_body_y", 236, Some("m"), "Nominal model: body COM to joint, body y", m => m.params.model.d_body[1]),
    real_parameter!(C, "model_d_body_z", 237, Some("m"), "Nominal model: body COM to joint, body z", m => m.params.model.d_body[2]),
    real_parameter!(C, "model_d_app_x", 238, Some("m"), "Nominal model: appendage COM to joint, appendage x", m => m.params.model.d_app[0]),
    real_parameter!(C, "model_d_app_y", 239, Some("m"), "Nominal model: appendage COM to joint, appendage y", m => m.params.model.d_app[1]),
    real_parameter!(C, "model_d_app_z", 240, Some("m"), "Nominal model: appendage COM to joint, appendage z", m => m.params.model.d_app[2]),
    real_parameter!(C, "model_axis_x", 241, None, "Nominal model: revolute axis, body x (normalised on use)", m => m.params.model.axis[0]),
    real_parameter!(C, "model_axis_y", 242, None, "Nominal model: revolute axis, body y", m => m.params.model.axis[1]),
    real_parameter!(C, "model_axis_z", 243, None, "Nominal model: revolute axis, body z", m => m.params.model.axis[2]),
    real_parameter!(C, "model_servo_kv", 244, Some("N.m.s/rad"), "Nominal model: rate-servo gain k_v", min = Some(0.0), m => m.params.model.servo_kv),
    real_parameter!(C, "model_servo_tau_max", 245, Some("N.m"), "Nominal model: servo torque limit", min = Some(0.0), m => m.params.model.servo_tau_max),
    real_parameter!(C, "model_servo_rate_max", 246, Some("rad/s"), "Nominal model: servo command limit", min = Some(0.0), m => m.params.model.servo_rate_max),
    real_parameter!(C, "model_theta0", 247, Some("rad"), "Nominal model: joint angle at release (start of the joint estimate)", m => m.params.model.theta0),
    integer_parameter!(C, "loop_delay", 248, -1, 4, "Samples from an attitude sample until the plant applies its command; -1 (default): 0 when the master sets the attitude before it reads the command, else found from the measurements (0 Gauss-Seidel, 1 Jacobi)",
        m => m.loop_delay,
        (m, x) => m.loop_delay = x),
    real_parameter!(C, "command_delay", 249, Some("s"), "Robot latency after the master reads a command (link, firmware), 0 to 4 h: predicted over on top of the loop delay; the fit's delay_ms", min = Some(0.0), m => m.params.command_delay),
    real_parameter!(C, "rate_gain", 250, None, "Body-rate observer gain in (0, 1]: the differenced rate corrects the model-advanced estimate by this share; 1 takes the differenced rate as it is", min = Some(0.0), max = Some(1.0), m => m.params.rate_gain),
];

/// Inputs the command and its diagnostics answer at a feedthrough point.
const MEASUREMENT: &[&str] = &[
    "R_11",
    "R_12",
    "R_13",
    "R_21",
    "R_22",
    "R_23",
    "R_31",
    "R_32",
    "R_33",
    "omega_b_x",
    "omega_b_y",
    "omega_b_z",
];

/// The outputs' direct dependencies (each output depends on the union of its groups): the fire
/// latch also on `arm`; the joint estimate, the allocation ratio and the loop delay only on the
/// controller's state.
pub static FEEDTHROUGH: &[Feedthrough] = &[
    Feedthrough {
        outputs: &[
            "omega_cmd_x",
            "omega_cmd_y",
            "omega_cmd_z",
            "fire",
            "u_x",
            "u_y",
            "u_z",
            "theta_err",
            "alpha",
            "ref_q_w",
            "ref_q_x",
            "ref_q_y",
            "ref_q_z",
            "fault",
            "omega_m_x",
            "omega_m_y",
            "omega_m_z",
        ],
        inputs: MEASUREMENT,
    },
    Feedthrough {
        outputs: &["fire"],
        inputs: &["arm"],
    },
];

/// The timing section of `documentation/index.html`.
const TIMING: &str = r#"<h2>Timing: what a master sees around fmi2DoStep</h2>
<p>The controller samples every <code>h</code> (parameter, default 5 ms, the 200 Hz of the motion
capture): sample <i>k</i> is taken at <i>t<sub>k</sub> = startTime + k h</i>. Use <code>h</code> as
the communication step. It works the same under every master:</p>
<ul>
<li><b>Outputs read at a communication point <i>t</i> are the command to apply from <i>t</i> on.</b>
Once read at <i>t</i> they do not change there.</li>
<li><b>Set, then read (feedthrough order</b>: the bench's <code>feedthrough</code> algorithm, an FMPy
loop that sets the attitude, reads the command, then steps): the sample at <i>t<sub>k</sub></i>
answers the attitude just set; loop delay 0. Setting the inputs again before
<code>fmi2DoStep</code> re-answers them; <code>fmi2DoStep</code> commits the last answer.</li>
<li><b>Read, then set (libcosim, FMU containers, Gauss-Seidel, an FMPy loop that reads right after
<code>fmi2DoStep</code>)</b>: the outputs are the last step's; the sample at <i>t<sub>k</sub></i> is
taken at <code>fmi2DoStep</code> from the inputs held then, and its command is read after the step.
A Jacobi master applies it over the next step (one step of delay), a Gauss-Seidel master over the
step just taken (none); the calls look the same, so the controller predicts the attitude one step
ahead with its nominal model, keeps the governor's constraints and the fire trigger for both, and
finds which one the plant follows from the measured motion (a 180 deg flip decides by 50 ms;
<code>loop_delay_used</code>, <code>loop_delay_known</code>). Set <code>loop_delay</code> to fix it
(0 for Gauss-Seidel, 1 for Jacobi, more for a master that adds steps).</li>
<li><b>A robot behind a link</b> (the HIL loop: the command moves the robot some ms after the master
reads it): set <code>command_delay</code> (s, up to 4 <code>h</code>; <code>harpoon-bench fit</code>
measures it as <code>delay_ms</code>). The controller predicts over it on top of the loop delay, so
a feedthrough master need not spend a whole sample of <code>loop_delay</code> to tell it: with
<code>command_delay = h</code> at feedthrough the commands are those of <code>loop_delay = 1</code>
bit for bit, a sample sooner. Once the loop delay is known the fire trigger decides on the
predicted state, when the gear will leave, not on the older measurement.</li>
<li><b>Noisy motion capture</b>: <code>rate_gain</code> &lt; 1 filters the differenced body rate
(0.1 deg per axis makes 0.5 rad/s of rate noise at 200 Hz) against the nominal model's
increments: the noise part of the rate falls from 0.76 to 0.33 rad/s RMS at 0.6 over a flip.</li>
<li><b>Initialization mode</b>: outputs are the initial ones (zero command, no fire); no sample is
taken.</li>
<li><b>The same attitude set twice</b> (a plant stepped less often than the controller): no new
measurement. The rate estimate is held (never 0), the attitude is dead-reckoned over its age, and
the next distinct attitude's rate divides by the true time since the last one.</li>
<li>A step longer than <code>h</code> commits every sample in <i>[t, t + step)</i> with the inputs
held; a shorter one commits the sample at its start when there is one. From a set-then-read point
(the paced HIL loop's step after a lost motion-capture frame) only the first sample's command is
ever read: the master sets the next attitude before it reads again. The later samples then make
no new command: the controller coasts over them under the command shown, so its joint estimates
follow what the robot got. From a read-then-set point, or with <code>loop_delay</code> &ge; 1, the
last sample's command is the one read after the step, and every sample is taken as a
decision.</li>
</ul>
<p>ModelStructure declares the dependencies exactly: the command and its diagnostics on
<code>R_*</code> and <code>omega_b_*</code>, <code>fire</code> also on <code>arm</code>,
<code>theta_est</code>, <code>rho_used</code> and the loop-delay outputs on none.</p>
"#;

/// The controller FMU's static description.
pub static INFO: ModelInfo<ControllerFmu> = ModelInfo::new(
    "harpoon_controller",
    "Harpoon discrete geometric attitude controller: reference governor, momentum-exchange \
     allocation to the appendage and landing-gear trigger, sampled at h (default 5 ms).",
    env!("CARGO_PKG_VERSION"),
    UNITS,
    DefaultExperiment {
        start_time: 0.0,
        stop_time: 0.6,
        step_size: 0.005,
    },
    VARIABLES,
    FEEDTHROUGH,
    TIMING,
);

harpoon_fmi::export_fmi2!(crate::ControllerFmu);
harpoon_fmi::export_fmi3!(crate::ControllerFmu);
