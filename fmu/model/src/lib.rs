//! Harpoon physics and control. Physics: the SO(3) toolkit, the Moser-Veselov rigid-body map,
//! the body-appendage plant integrated by a Lie group variational integrator (LGVI), its rate
//! servo and landing gear, and the continuous model used as the test oracle. Control: the
//! discrete geometric attitude controller ([`controller`]) and its reference governor
//! ([`governor`]), which use the physics modules for their model of the robot. Nothing here
//! knows about FMI.
//!
//! Conventions and equations: `shared/DESIGN.md` sections 2-6.

mod bordered;
pub mod continuous;
pub mod controller;
pub mod gear;
pub mod governor;
pub mod mechanics;
pub mod moser_veselov;
pub mod params;
pub mod plant;
pub mod servo;
pub mod so3;
pub mod sym3;

pub use continuous::{ContinuousModel, OracleState};
pub use controller::{
    Controller, ControllerError, ControllerOutput, ControllerParams, ControllerSnapshot,
    ControllerState, JointModel, Measurement,
};
pub use gear::{Gear, GearFlight};
pub use governor::{GovernorLimits, GovernorReport, Prediction, ReferenceGovernor};
pub use mechanics::Geometry;
pub use moser_veselov::{MoserVeselov, MvError, MvSolver};
pub use params::{JointKind, ParamError, PlantParams, MASS_CONDITION_MAX};
pub use plant::{Momenta, Plant, PlantError, PlantOutputs, PlantState, Rates};
pub use servo::RateServo;
pub use so3::{hat, vee, So3};
