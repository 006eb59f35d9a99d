//! The closed-loop recording shared by the controller benchmark and the `profile_controller`
//! example: the attitudes the controller measures while flying a case on the LGVI plant.

use harpoon_control::{Controller, ControllerParams, Measurement};
use harpoon_dynamics::{JointKind, Plant, PlantParams};
use nalgebra::Matrix3;

/// The `n` measured attitudes of a closed-loop run (controller at 200 Hz on the LGVI plant, the
/// gear fired when the latch goes true) and the controller parameters that flew it.
pub fn record(
    joint: JointKind,
    roll_d: f64,
    pitch_d: f64,
    n: usize,
) -> (Vec<Matrix3<f64>>, ControllerParams) {
    let mut pp = PlantParams::harpoon_v2();
    pp.joint_type = joint;
    let mut cp = ControllerParams {
        roll_d,
        pitch_d,
        ..ControllerParams::default()
    };
    cp.model.joint_type = joint;
    let mut plant = Plant::new(pp).expect("default plant");
    let mut ctl = Controller::new(cp.clone()).expect("default controller");
    let mut rs = Vec::with_capacity(n);
    for _ in 0..n {
        let r = *plant.r_body().matrix();
        rs.push(r);
        let out = ctl.step(&Measurement::attitude(r, plant.time())).unwrap();
        if out.fire {
            plant.fire();
        }
        plant.set_command(out.omega_cmd);
        plant.do_step(cp.h).expect("plant step");
    }
    (rs, cp)
}

/// The `k`-th armed attitude-only measurement of a recording sampled at `h`.
pub fn meas(r: Matrix3<f64>, k: usize, h: f64) -> Measurement {
    Measurement::attitude(r, k as f64 * h)
}
