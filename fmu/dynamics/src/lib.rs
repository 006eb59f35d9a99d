//! Harpoon dynamics: the SO(3) toolkit, the Moser-Veselov rigid-body map, the body-appendage
//! plant integrated by a Lie group variational integrator (LGVI), its rate servo and landing
//! gear, and the continuous model used as the test oracle. The controller is in
//! `harpoon-control`, which uses these modules for its model of the robot. Nothing here knows
//! about FMI.
//!
//! Conventions and equations: `shared/DESIGN.md` sections 2-4.

mod bordered;
pub mod carried_trig;
pub mod continuous;
pub mod gear;
pub mod instruction_set;
pub mod mechanics;
pub mod moser_veselov;
pub mod params;
pub mod plant;
pub mod servo;
pub mod so3;
pub mod sym3;

pub use carried_trig::CarriedTrig;
pub use continuous::{ContinuousModel, OracleState};
pub use gear::{Gear, GearFlight};
pub use instruction_set::InstructionSet;
pub use mechanics::Geometry;
pub use moser_veselov::{MoserVeselov, MvError, MvSolver};
pub use params::{JointKind, ParamError, PlantParams, MASS_CONDITION_MAX};
pub use plant::{Momenta, Plant, PlantError, PlantOutputs, PlantState, Rates};
pub use servo::RateServo;
pub use so3::{hat, vee, So3};
