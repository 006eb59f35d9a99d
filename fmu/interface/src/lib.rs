//! The Harpoon FMUs' interface: the names of the variables (DESIGN section 7) that code outside
//! the variable tables relies on. The FMUs' variable tables (`fmu/plant`, `fmu/controller`)
//! name these variables with these constants, and the HIL plant unit (`hil`) and the bench's
//! flip summary and figures (`bench`) look them up by the same constants, so a rename is one
//! edit and cannot leave a copy behind. Each FMU crate tests that every name of [`plant::ALL`]
//! / [`controller::ALL`] is in its table.
//!
//! Vectors are arrays in component order (`x, y, z`; quaternions `w, x, y, z`; rotation
//! matrices row-major `R_11 ... R_33`).

/// The plant FMU (`harpoon_plant`).
pub mod plant {
    /// Input: joint-rate command, body x, y, z (rad/s).
    pub const OMEGA_CMD: [&str; 3] = ["omega_cmd_x", "omega_cmd_y", "omega_cmd_z"];
    /// Input: fire the landing gear.
    pub const FIRE: &str = "fire";
    /// Output: body attitude quaternion (Hamilton, scalar first).
    pub const Q: [&str; 4] = ["q_w", "q_x", "q_y", "q_z"];
    /// Output: body attitude `R_b` (body to world), row-major.
    pub const R: [&str; 9] = [
        "R_11", "R_12", "R_13", "R_21", "R_22", "R_23", "R_31", "R_32", "R_33",
    ];
    /// Output: ZYX roll (rad).
    pub const ROLL: &str = "roll";
    /// Output: ZYX pitch (rad).
    pub const PITCH: &str = "pitch";
    /// Output: ZYX yaw (rad).
    pub const YAW: &str = "yaw";
    /// Output: longitudinal angle `atan2(R13, R33)` (rad).
    pub const PITCH_PLANAR: &str = "pitch_planar";
    /// Output: body rate, body x, y, z (rad/s).
    pub const OMEGA_B: [&str; 3] = ["omega_b_x", "omega_b_y", "omega_b_z"];
    /// Output: joint angle (rad).
    pub const THETA: &str = "theta";
    /// Output: joint rate (rad/s).
    pub const THETA_DOT: &str = "theta_dot";
    /// Output: body COM position, world x, y, z (m).
    pub const P: [&str; 3] = ["p_x", "p_y", "p_z"];
    /// Output: total angular momentum about the system COM, world x, y, z.
    pub const L: [&str; 3] = ["L_x", "L_y", "L_z"];
    /// Output: attitude kinetic energy (J).
    pub const ENERGY: &str = "energy";
    /// Output: applied motor torque, body x, y, z (N.m).
    pub const TAU: [&str; 3] = ["tau_x", "tau_y", "tau_z"];
    /// Output: the gear has been fired.
    pub const GEAR_FIRED: &str = "gear_fired";
    /// Output: the gear has reached the ceiling.
    pub const GEAR_HIT: &str = "gear_hit";
    /// Output: gear position, world x, y, z (m).
    pub const GEAR_P: [&str; 3] = ["gear_p_x", "gear_p_y", "gear_p_z"];
    /// Output: angle between the gear axis and +Z at firing (rad).
    pub const GEAR_HIT_ANGLE: &str = "gear_hit_angle";
    /// Output: time the gear hit the ceiling (s).
    pub const T_HIT: &str = "t_hit";
    /// Output: the command held over the last step, body x, y, z (rad/s).
    pub const CMD_APPLIED: [&str; 3] = ["cmd_applied_x", "cmd_applied_y", "cmd_applied_z"];
    /// Output: time the gear was fired (s).
    pub const T_FIRED: &str = "t_fired";
    /// Parameter: ceiling height, world z (m).
    pub const CEILING_HEIGHT: &str = "ceiling_height";

    /// Every name above.
    pub const ALL: &[&str] = &[
        OMEGA_CMD[0],
        OMEGA_CMD[1],
        OMEGA_CMD[2],
        FIRE,
        Q[0],
        Q[1],
        Q[2],
        Q[3],
        R[0],
        R[1],
        R[2],
        R[3],
        R[4],
        R[5],
        R[6],
        R[7],
        R[8],
        ROLL,
        PITCH,
        YAW,
        PITCH_PLANAR,
        OMEGA_B[0],
        OMEGA_B[1],
        OMEGA_B[2],
        THETA,
        THETA_DOT,
        P[0],
        P[1],
        P[2],
        L[0],
        L[1],
        L[2],
        ENERGY,
        TAU[0],
        TAU[1],
        TAU[2],
        GEAR_FIRED,
        GEAR_HIT,
        GEAR_P[0],
        GEAR_P[1],
        GEAR_P[2],
        GEAR_HIT_ANGLE,
        T_HIT,
        CMD_APPLIED[0],
        CMD_APPLIED[1],
        CMD_APPLIED[2],
        T_FIRED,
        CEILING_HEIGHT,
    ];
}

/// The controller FMU (`harpoon_controller`).
pub mod controller {
    /// Input: measured body attitude `R_b`, row-major (the plant's [`super::plant::R`]).
    pub const R: [&str; 9] = super::plant::R;
    /// Input: measured body rate, body x, y, z (rad/s).
    pub const OMEGA_B: [&str; 3] = super::plant::OMEGA_B;
    /// Input: arm the controller.
    pub const ARM: &str = "arm";
    /// Output: joint-rate command, body x, y, z (rad/s).
    pub const OMEGA_CMD: [&str; 3] = super::plant::OMEGA_CMD;
    /// Output: fire the gear.
    pub const FIRE: &str = "fire";
    /// Output: attitude error angle (rad).
    pub const THETA_ERR: &str = "theta_err";
    /// Output: the governor's reference attitude quaternion (w, x, y, z).
    pub const REF_Q: [&str; 4] = ["ref_q_w", "ref_q_x", "ref_q_y", "ref_q_z"];
    /// Parameter: goal roll (rad).
    pub const ROLL_D: &str = "roll_d";
    /// Parameter: goal pitch (rad).
    pub const PITCH_D: &str = "pitch_d";
    /// Parameter: goal yaw (rad).
    pub const YAW_D: &str = "yaw_d";
    /// Parameter: joint-rate limit (rad/s).
    pub const OMEGA_MAX: &str = "omega_max";
    /// Parameter: the governor's bound on the predicted command, a fraction of `omega_max`.
    pub const GOV_RATE_MARGIN: &str = "gov_rate_margin";
    /// Parameter: fire threshold on the attitude error (rad).
    pub const FIRE_ANGLE: &str = "fire_angle";

    /// Every name above.
    pub const ALL: &[&str] = &[
        R[0],
        R[1],
        R[2],
        R[3],
        R[4],
        R[5],
        R[6],
        R[7],
        R[8],
        OMEGA_B[0],
        OMEGA_B[1],
        OMEGA_B[2],
        ARM,
        OMEGA_CMD[0],
        OMEGA_CMD[1],
        OMEGA_CMD[2],
        FIRE,
        THETA_ERR,
        REF_Q[0],
        REF_Q[1],
        REF_Q[2],
        REF_Q[3],
        ROLL_D,
        PITCH_D,
        YAW_D,
        OMEGA_MAX,
        GOV_RATE_MARGIN,
        FIRE_ANGLE,
    ];
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_within_each_fmu() {
        for all in [plant::ALL, controller::ALL] {
            let mut names = all.to_vec();
            names.sort_unstable();
            names.dedup();
            assert_eq!(names.len(), all.len());
        }
    }
}
