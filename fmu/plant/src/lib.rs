//! The Harpoon plant FMU (`harpoon_plant`, FMI 2.0 and 3.0 Co-Simulation): DESIGN section 7's plant
//! variables mapped onto [`harpoon_dynamics::Plant`]. Everything FMI is in `harpoon-fmi`; this crate
//! is the variable table and five small functions.
//!
//! Parameters are set in the instantiated and initialization states; the plant is built (and
//! the parameters validated) when outputs are first read in initialization mode and at
//! `fmi2ExitInitializationMode`. Inputs take effect at the next `fmi2DoStep`: `omega_cmd` is held
//! over the step (`Plant::do_step`, internal steps of at most `h_max`), and a true `fire` fires
//! the gear at the step's start (once). No output depends directly on an input.

use harpoon_dynamics::{
    JointKind, MvSolver, Plant, PlantError, PlantOutputs, PlantParams, PlantState,
};
use harpoon_fmi::{
    boolean_input, boolean_output, integer_parameter, real_input, real_output, real_parameter,
    DefaultExperiment, Events, Model, ModelError, ModelInfo, StepError, UnitDefinition, Variable,
};
use harpoon_interface::plant;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The plant FMU's model: parameters, inputs and (after initialization) the plant.
#[derive(Debug, Clone)]
pub struct PlantFmu {
    /// Parameters (start values: `PlantParams::harpoon_v2()`).
    pub params: PlantParams,
    /// Input `omega_cmd_x/y/z` (rad/s).
    pub omega_cmd: [f64; 3],
    /// Input `fire`.
    pub fire: bool,
    /// `startTime` of the experiment: plant time 0 is the release.
    pub start_time: f64,
    /// The plant, once initialized.
    pub plant: Option<Plant>,
    /// The outputs at the current time, once initialized (computed lazily after a step).
    pub outputs: Option<PlantOutputs>,
    /// `outputs` is older than the plant's state.
    pub outputs_stale: bool,
}

/// The plant FMU's complete state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlantSnapshot {
    /// Parameters.
    pub params: PlantParams,
    /// Inputs.
    pub omega_cmd: [f64; 3],
    /// Input `fire`.
    pub fire: bool,
    /// `startTime`.
    pub start_time: f64,
    /// The plant's dynamic state, once initialized.
    pub state: Option<PlantState>,
}

impl PlantFmu {
    /// An output, read from the current outputs.
    fn out<T>(&self, f: impl Fn(&PlantOutputs) -> T) -> Option<T> {
        self.outputs.as_ref().map(f)
    }

    /// Component `i` of the command the last step held.
    fn applied(&self, i: usize) -> Option<f64> {
        self.plant.as_ref().map(|p| p.state().cmd[i])
    }

    fn refresh(&mut self) {
        self.outputs = self.plant.as_ref().map(Plant::outputs);
        self.outputs_stale = false;
    }
}

impl Model for PlantFmu {
    type Snapshot = PlantSnapshot;

    fn info() -> &'static ModelInfo<Self> {
        &INFO
    }

    fn new() -> Self {
        PlantFmu {
            params: PlantParams::harpoon_v2(),
            omega_cmd: [0.0; 3],
            fire: false,
            start_time: 0.0,
            plant: None,
            outputs: None,
            outputs_stale: false,
        }
    }

    fn initialize(&mut self, start_time: f64, events: &mut Events) -> Result<(), ModelError> {
        self.plant = None;
        self.outputs = None;
        self.start_time = start_time;
        let plant = Plant::new(self.params.clone()).map_err(|e| describe_error(&e))?;
        events.push(format!(
            "plant built: {:?} joint, released at p0 = {:?} m, h_max = {} s",
            self.params.joint_type, self.params.p0, self.params.h_max
        ));
        self.plant = Some(plant);
        self.refresh();
        Ok(())
    }

    fn do_step(&mut self, time: f64, step: f64, events: &mut Events) -> Result<(), StepError> {
        let start = self.start_time;
        let plant = self
            .plant
            .as_mut()
            .ok_or_else(|| StepError::Error("the plant is not initialized".into()))?;
        plant.set_command(Vector3::from(self.omega_cmd));
        if self.fire && !plant.gear().fired() {
            plant.fire();
            events.push(format!("gear fired at t = {time} s"));
        }
        let was_hit = plant.gear().hit(plant.time());
        let result = plant.do_step(step);
        let reached = start + plant.time();
        if plant.gear().hit(plant.time()) && !was_hit {
            if let Some(flight) = plant.gear().flight() {
                events.push(format!(
                    "gear hit the ceiling at t = {} s, {:.2} deg from vertical",
                    start + flight.t_hit.unwrap_or(0.0),
                    flight.hit_angle.to_degrees()
                ));
            }
        }
        // Outputs are computed when first read (`calculate`), not after every step.
        self.outputs_stale = true;
        match result {
            Ok(()) => Ok(()),
            Err(e @ PlantError::Solver { .. }) | Err(e @ PlantError::MoserVeselov { .. }) => {
                Err(StepError::Discard {
                    message: e.to_string(),
                    last_successful_time: reached,
                })
            }
            Err(e) => Err(StepError::Error(e.to_string())),
        }
    }

    fn calculate(&mut self, _time: f64) -> Result<(), ModelError> {
        if self.outputs_stale {
            self.refresh();
        }
        Ok(())
    }

    /// `joint_type=<code>`: a state restores only into a plant of the same joint type.
    fn snapshot_kind(snapshot: &PlantSnapshot) -> String {
        joint_kind(snapshot.params.joint_type)
    }

    fn state_kind(&self) -> String {
        joint_kind(self.params.joint_type)
    }

    fn is_initialized(&self) -> bool {
        self.plant.is_some()
    }

    fn snapshot(&self) -> PlantSnapshot {
        PlantSnapshot {
            params: self.params.clone(),
            omega_cmd: self.omega_cmd,
            fire: self.fire,
            start_time: self.start_time,
            state: self.plant.as_ref().map(|p| p.state().clone()),
        }
    }

    /// Restores a snapshot: without a plant state, the parameters and inputs as they are (they
    /// are validated at initialization, as set ones are); with one, the plant is rebuilt from
    /// the snapshot's parameters (validated) and the state checked against it
    /// ([`Plant::set_state`]: joint type, finite values, rotations, gear).
    fn restore(&mut self, s: PlantSnapshot) -> Result<(), ModelError> {
        if !s.omega_cmd.iter().all(|x| x.is_finite()) || !s.start_time.is_finite() {
            return Err(ModelError(format!(
                "the snapshot's inputs {:?} or startTime {} are not finite",
                s.omega_cmd, s.start_time
            )));
        }
        let plant = match s.state {
            Some(state) => {
                let mut plant = Plant::new(s.params.clone()).map_err(|e| describe_error(&e))?;
                plant
                    .set_state(state)
                    .map_err(|e| ModelError(e.to_string()))?;
                Some(plant)
            }
            None => None,
        };
        self.params = s.params;
        self.omega_cmd = s.omega_cmd;
        self.fire = s.fire;
        self.start_time = s.start_time;
        self.plant = plant;
        self.refresh();
        Ok(())
    }
}

/// The plant's state kind: its joint type as the FMU variable.
fn joint_kind(joint: JointKind) -> String {
    format!("joint_type={}", joint.code())
}

/// A plant error with the parameter named as FMU variables (`J_body` ->
/// `J_body (J_body_xx, J_body_yy, J_body_zz)`).
fn describe_error(e: &PlantError) -> ModelError {
    match e {
        PlantError::Param(p) => {
            ModelError::invalid_parameter(&INFO, &[], &p.field, &p.value, &p.expected)
        }
        other => ModelError(other.to_string()),
    }
}

/// Units of the plant's variables.
pub const UNITS: &[UnitDefinition] = &[
    UnitDefinition::new("rad", 0, 0, 0, 1),
    UnitDefinition::new("rad/s", 0, 0, -1, 1),
    UnitDefinition::new("s", 0, 0, 1, 0),
    UnitDefinition::new("m", 0, 1, 0, 0),
    UnitDefinition::new("m/s", 0, 1, -1, 0),
    UnitDefinition::new("m/s2", 0, 1, -2, 0),
    UnitDefinition::new("kg", 1, 0, 0, 0),
    UnitDefinition::new("kg.m2", 1, 2, 0, 0),
    UnitDefinition::new("kg.m2/s", 1, 2, -1, 0),
    UnitDefinition::new("N.m", 1, 2, -2, 0),
    UnitDefinition::new("N.m.s/rad", 1, 2, -1, -1),
    UnitDefinition::new("J", 1, 2, -2, 0),
];

type P = PlantFmu;

/// The variable table (DESIGN section 7). Value references are stable: new variables get new
/// numbers, existing ones never change.
pub static VARIABLES: &[Variable<PlantFmu>] = &[
    // Inputs.
    real_input!(P, plant::OMEGA_CMD[0], 0, Some("rad/s"), "Joint-rate command, body x (spherical joint)", m => m.omega_cmd[0]),
    real_input!(P, plant::OMEGA_CMD[1], 1, Some("rad/s"), "Joint-rate command, body y (the revolute axis)", m => m.omega_cmd[1]),
    real_input!(P, plant::OMEGA_CMD[2], 2, Some("rad/s"), "Joint-rate command, body z (spherical joint)", m => m.omega_cmd[2]),
    boolean_input!(P, plant::FIRE, 3, "Fire the landing gear (latched: it fires once, at the start of the next step)", m => m.fire),
    // Outputs.
    real_output!(P, plant::Q[0], 100, Continuous, None, "Body attitude quaternion, scalar part (Hamilton)", m => m.out(|o| o.q[0])),
    real_output!(P, plant::Q[1], 101, Continuous, None, "Body attitude quaternion, x", m => m.out(|o| o.q[1])),
    real_output!(P, plant::Q[2], 102, Continuous, None, "Body attitude quaternion, y", m => m.out(|o| o.q[2])),
    real_output!(P, plant::Q[3], 103, Continuous, None, "Body attitude quaternion, z", m => m.out(|o| o.q[3])),
    real_output!(P, plant::R[0], 104, Continuous, None, "Body attitude R_b (body to world), row 1 column 1", m => m.out(|o| o.r[0][0])),
    real_output!(P, plant::R[1], 105, Continuous, None, "Body attitude R_b, row 1 column 2", m => m.out(|o| o.r[0][1])),
    real_output!(P, plant::R[2], 106, Continuous, None, "Body attitude R_b, row 1 column 3", m => m.out(|o| o.r[0][2])),
    real_output!(P, plant::R[3], 107, Continuous, None, "Body attitude R_b, row 2 column 1", m => m.out(|o| o.r[1][0])),
    real_output!(P, plant::R[4], 108, Continuous, None, "Body attitude R_b, row 2 column 2", m => m.out(|o| o.r[1][1])),
    real_output!(P, plant::R[5], 109, Continuous, None, "Body attitude R_b, row 2 column 3", m => m.out(|o| o.r[1][2])),
    real_output!(P, plant::R[6], 110, Continuous, None, "Body attitude R_b, row 3 column 1", m => m.out(|o| o.r[2][0])),
    real_output!(P, plant::R[7], 111, Continuous, None, "Body attitude R_b, row 3 column 2", m => m.out(|o| o.r[2][1])),
    real_output!(P, plant::R[8], 112, Continuous, None, "Body attitude R_b, row 3 column 3", m => m.out(|o| o.r[2][2])),
    real_output!(P, plant::ROLL, 113, Continuous, Some("rad"), "ZYX roll", m => m.out(|o| o.roll)),
    real_output!(P, plant::PITCH, 114, Continuous, Some("rad"), "ZYX pitch (within +-pi/2)", m => m.out(|o| o.pitch)),
    real_output!(P, plant::YAW, 115, Continuous, Some("rad"), "ZYX yaw", m => m.out(|o| o.yaw)),
    real_output!(P, plant::PITCH_PLANAR, 116, Continuous, Some("rad"), "Longitudinal angle atan2(R13, R33), full +-pi", m => m.out(|o| o.pitch_planar)),
    real_output!(P, plant::OMEGA_B[0], 117, Continuous, Some("rad/s"), "Body rate, body x (gyro)", m => m.out(|o| o.omega_b[0])),
    real_output!(P, plant::OMEGA_B[1], 118, Continuous, Some("rad/s"), "Body rate, body y (gyro)", m => m.out(|o| o.omega_b[1])),
    real_output!(P, plant::OMEGA_B[2], 119, Continuous, Some("rad/s"), "Body rate, body z (gyro)", m => m.out(|o| o.omega_b[2])),
    real_output!(P, plant::THETA, 120, Continuous, Some("rad"), "Joint angle (revolute and locked; 0 for spherical)", m => m.out(|o| o.theta)),
    real_output!(P, plant::THETA_DOT, 121, Continuous, Some("rad/s"), "Joint rate about the axis", m => m.out(|o| o.theta_dot)),
    real_output!(P, "omega_rel_x", 122, Continuous, Some("rad/s"), "Appendage rate relative to the body, body x", m => m.out(|o| o.omega_rel[0])),
    real_output!(P, "omega_rel_y", 123, Continuous, Some("rad/s"), "Appendage rate relative to the body, body y", m => m.out(|o| o.omega_rel[1])),
    real_output!(P, "omega_rel_z", 124, Continuous, Some("rad/s"), "Appendage rate relative to the body, body z", m => m.out(|o| o.omega_rel[2])),
    real_output!(P, plant::P[0], 125, Continuous, Some("m"), "Body COM position, world x", m => m.out(|o| o.p[0])),
    real_output!(P, plant::P[1], 126, Continuous, Some("m"), "Body COM position, world y", m => m.out(|o| o.p[1])),
    real_output!(P, plant::P[2], 127, Continuous, Some("m"), "Body COM position, world z (up)", m => m.out(|o| o.p[2])),
    real_output!(P, "v_x", 128, Continuous, Some("m/s"), "Body COM velocity, world x", m => m.out(|o| o.v[0])),
    real_output!(P, "v_y", 129, Continuous, Some("m/s"), "Body COM velocity, world y", m => m.out(|o| o.v[1])),
    real_output!(P, "v_z", 130, Continuous, Some("m/s"), "Body COM velocity, world z", m => m.out(|o| o.v[2])),
    real_output!(P, plant::L[0], 131, Continuous, Some("kg.m2/s"), "Total angular momentum about the system COM, world x", m => m.out(|o| o.l[0])),
    real_output!(P, plant::L[1], 132, Continuous, Some("kg.m2/s"), "Total angular momentum about the system COM, world y", m => m.out(|o| o.l[1])),
    real_output!(P, plant::L[2], 133, Continuous, Some("kg.m2/s"), "Total angular momentum about the system COM, world z", m => m.out(|o| o.l[2])),
    real_output!(P, plant::ENERGY, 134, Continuous, Some("J"), "Attitude kinetic energy", m => m.out(|o| o.energy)),
    real_output!(P, plant::TAU[0], 135, Continuous, Some("N.m"), "Applied motor torque, body x", m => m.out(|o| o.tau[0])),
    real_output!(P, plant::TAU[1], 136, Continuous, Some("N.m"), "Applied motor torque, body y", m => m.out(|o| o.tau[1])),
    real_output!(P, plant::TAU[2], 137, Continuous, Some("N.m"), "Applied motor torque, body z", m => m.out(|o| o.tau[2])),
    boolean_output!(P, plant::GEAR_FIRED, 138, "The landing gear has been fired", m => m.out(|o| o.gear_fired)),
    boolean_output!(P, plant::GEAR_HIT, 139, "The landing gear has reached the ceiling", m => m.out(|o| o.gear_hit)),
    real_output!(P, plant::GEAR_P[0], 140, Continuous, Some("m"), "Gear position, world x (the body COM until fired)", m => m.out(|o| o.gear_p[0])),
    real_output!(P, plant::GEAR_P[1], 141, Continuous, Some("m"), "Gear position, world y", m => m.out(|o| o.gear_p[1])),
    real_output!(P, plant::GEAR_P[2], 142, Continuous, Some("m"), "Gear position, world z", m => m.out(|o| o.gear_p[2])),
    real_output!(P, plant::GEAR_HIT_ANGLE, 143, Discrete, Some("rad"), "Angle between the gear axis and +Z at firing (0 until fired)", m => m.out(|o| o.gear_hit_angle)),
    real_output!(P, plant::T_HIT, 144, Discrete, Some("s"), "Time the gear hit the ceiling (0 until it has)", m => m.out(|o| if o.gear_hit { o.t_hit + m.start_time } else { 0.0 })),
    // What the plant applied, whatever the master's call order: the record of a co-simulation.
    real_output!(P, plant::CMD_APPLIED[0], 145, Discrete, Some("rad/s"), "Joint-rate command held over the last step (the input at its fmi2DoStep; 0 before the first), body x", m => m.applied(0)),
    real_output!(P, plant::CMD_APPLIED[1], 146, Discrete, Some("rad/s"), "Joint-rate command held over the last step, body y", m => m.applied(1)),
    real_output!(P, plant::CMD_APPLIED[2], 147, Discrete, Some("rad/s"), "Joint-rate command held over the last step, body z", m => m.applied(2)),
    real_output!(P, plant::T_FIRED, 148, Discrete, Some("s"), "Time the gear was fired: the start of the step whose fire input was true (0 until fired)", m => m.plant.as_ref().map(|p| p.gear().flight().map_or(0.0, |f| f.t_fire + m.start_time))),
    // Parameters.
    integer_parameter!(P, "joint_type", 200, 0, 2, "Joint: 0 locked, 1 revolute (Harpoon), 2 spherical",
        m => m.params.joint_type.code(),
        (m, x) => m.params.joint_type = JointKind::from_code(x).unwrap_or(m.params.joint_type)),
    real_parameter!(P, "m_body", 201, Some("kg"), "Body mass", min = Some(0.0), m => m.params.m_body),
    real_parameter!(P, "m_app", 202, Some("kg"), "Appendage mass", min = Some(0.0), m => m.params.m_app),
    real_parameter!(P, "J_body_xx", 203, Some("kg.m2"), "Body principal inertia about its COM, body x", min = Some(0.0), m => m.params.j_body[0]),
    real_parameter!(P, "J_body_yy", 204, Some("kg.m2"), "Body principal inertia, body y", min = Some(0.0), m => m.params.j_body[1]),
    real_parameter!(P, "J_body_zz", 205, Some("kg.m2"), "Body principal inertia, body z", min = Some(0.0), m => m.params.j_body[2]),
    real_parameter!(P, "J_app_xx", 206, Some("kg.m2"), "Appendage principal inertia about its COM, appendage x", min = Some(0.0), m => m.params.j_app[0]),
    real_parameter!(P, "J_app_yy", 207, Some("kg.m2"), "Appendage principal inertia, appendage y", min = Some(0.0), m => m.params.j_app[1]),
    real_parameter!(P, "J_app_zz", 208, Some("kg.m2"), "Appendage principal inertia, appendage z", min = Some(0.0), m => m.params.j_app[2]),
    real_parameter!(P, "d_body_x", 209, Some("m"), "Body COM to joint, body x", m => m.params.d_body[0]),
    real_parameter!(P, "d_body_y", 210, Some("m"), "Body COM to joint, body y", m => m.params.d_body[1]),
    real_parameter!(P, "d_body_z", 211, Some("m"), "Body COM to joint, body z", m => m.params.d_body[2]),
    real_parameter!(P, "d_app_x", 212, Some("m"), "Appendage COM to joint, appendage x", m => m.params.d_app[0]),
    real_parameter!(P, "d_app_y", 213, Some("m"), "Appendage COM to joint, appendage y", m => m.params.d_app[1]),
    real_parameter!(P, "d_app_z", 214, Some("m"), "Appendage COM to joint, appendage z", m => m.params.d_app[2]),
    real_parameter!(P, "axis_x", 215, None, "Revolute axis, body x (normalised on use)", m => m.params.axis[0]),
    real_parameter!(P, "axis_y", 216, None, "Revolute axis, body y", m => m.params.axis[1]),
    real_parameter!(P, "axis_z", 217, None, "Revolute axis, body z", m => m.params.axis[2]),
    real_parameter!(P, "servo_kv", 218, Some("N.m.s/rad"), "Rate-servo gain k_v (0: motor off)", min = Some(0.0), m => m.params.servo_kv),
    real_parameter!(P, "servo_tau_max", 219, Some("N.m"), "Servo torque limit", min = Some(0.0), m => m.params.servo_tau_max),
    real_parameter!(P, "servo_rate_max", 220, Some("rad/s"), "Servo command limit", min = Some(0.0), m => m.params.servo_rate_max),
    real_parameter!(P, "roll0", 221, Some("rad"), "Release roll (ZYX)", m => m.params.roll0),
    real_parameter!(P, "pitch0", 222, Some("rad"), "Release pitch (ZYX)", m => m.params.pitch0),
    real_parameter!(P, "yaw0", 223, Some("rad"), "Release yaw (ZYX)", m => m.params.yaw0),
    real_parameter!(P, "omega_b0_x", 224, Some("rad/s"), "Release body rate, body x", m => m.params.omega_b0[0]),
    real_parameter!(P, "omega_b0_y", 225, Some("rad/s"), "Release body rate, body y", m => m.params.omega_b0[1]),
    real_parameter!(P, "omega_b0_z", 226, Some("rad/s"), "Release body rate, body z", m => m.params.omega_b0[2]),
    real_parameter!(P, "theta0", 227, Some("rad"), "Release joint angle", m => m.params.theta0),
    real_parameter!(P, "theta_dot0", 228, Some("rad/s"), "Release joint rate", m => m.params.theta_dot0),
    real_parameter!(P, "p0_x", 229, Some("m"), "Release body COM position, world x", m => m.params.p0[0]),
    real_parameter!(P, "p0_y", 230, Some("m"), "Release body COM position, world y", m => m.params.p0[1]),
    real_parameter!(P, "p0_z", 231, Some("m"), "Release body COM position, world z", m => m.params.p0[2]),
    real_parameter!(P, "v0_x", 232, Some("m/s"), "Release body COM velocity, world x", m => m.params.v0[0]),
    real_parameter!(P, "v0_y", 233, Some("m/s"), "Release body COM velocity, world y", m => m.params.v0[1]),
    real_parameter!(P, "v0_z", 234, Some("m/s"), "Release body COM velocity, world z", m => m.params.v0[2]),
    real_parameter!(P, "h_max", 235, Some("s"), "Largest internal LGVI step", m => m.params.h_max),
    integer_parameter!(P, "mv_solver", 236, 1, 2, "Moser-Veselov solver: 1 Newton-Rodrigues, 2 Hamiltonian/Schur",
        m => m.params.mv_solver.code(),
        (m, x) => m.params.mv_solver = MvSolver::from_code(x).unwrap_or(m.params.mv_solver)),
    real_parameter!(P, plant::CEILING_HEIGHT, 237, Some("m"), "Ceiling height, world z", m => m.params.ceiling_height),
    real_parameter!(P, "gear_speed", 238, Some("m/s"), "Gear launch speed relative to the body, along body -z", m => m.params.gear_speed),
    real_parameter!(P, "gravity", 239, Some("m/s2"), "Gravitational acceleration along -Z", m => m.params.gravity),
];

/// The plant FMU's static description.
pub static INFO: ModelInfo<PlantFmu> = ModelInfo::new(
    "harpoon_plant",
    "Harpoon 30 g self-flipping robot: body and appendage integrated by a Lie group variational \
     integrator, with rate servo, free-fall COM and landing gear (harpoon-v2 defaults).",
    env!("CARGO_PKG_VERSION"),
    UNITS,
    DefaultExperiment {
        start_time: 0.0,
        stop_time: 0.6,
        step_size: 0.005,
    },
    VARIABLES,
    &[],
    "",
);

harpoon_fmi::export_fmi2!(crate::PlantFmu);
harpoon_fmi::export_fmi3!(crate::PlantFmu);
