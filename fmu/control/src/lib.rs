//! Harpoon control: the discrete geometric attitude controller ([`controller`]) and its
//! reference governor ([`governor`]). The controller's model of the robot (mass properties,
//! the Moser-Veselov existence condition, SO(3)) is `harpoon-dynamics`'. Nothing here knows
//! about FMI.
//!
//! Conventions and equations: `shared/DESIGN.md` sections 5-6.

pub mod controller;
pub mod governor;

pub use controller::{
    Controller, ControllerError, ControllerOutput, ControllerParams, ControllerSnapshot,
    ControllerState, JointModel, Measurement,
};
pub use governor::{GovernorLimits, GovernorReport, Prediction, ReferenceGovernor};
