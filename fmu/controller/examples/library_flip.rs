//! The library-level closed-loop 180 deg flip (harpoon-v2 defaults, controller at 200 Hz on the
//! plant, attitude measured only), printed as JSON: the reference the FMU closed loop in
//! `tests/python/test_closed_loop.py` must reproduce.
//!
//! `cargo run --release -p harpoon-controller --example library_flip [-- STOP_TIME]`
//!
//! Per sample `k`: `out = controller.step(R(t_k))`; if `out.fire`, fire the plant's gear at
//! `t_k`; the plant holds `out.omega_cmd` over `[t_k, t_k + h]`.

use harpoon_control::{Controller, ControllerParams, Measurement};
use harpoon_dynamics::{Plant, PlantParams};

fn main() {
    let stop: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("STOP_TIME in s"))
        .unwrap_or(0.6);
    let params = ControllerParams::default();
    let h = params.h;
    let mut controller = Controller::new(params).expect("default controller");
    let mut plant = Plant::new(PlantParams::harpoon_v2()).expect("default plant");
    let steps = (stop / h).round() as usize;
    let (mut t_fire, mut err_fire) = (None, None);
    let (mut time, mut pitch, mut cmd) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..steps {
        let t = k as f64 * h;
        let out = controller
            .step(&Measurement::attitude(*plant.r_body().matrix(), t))
            .unwrap();
        if out.fire && t_fire.is_none() {
            t_fire = Some(t);
            err_fire = Some(out.theta_err);
            plant.fire();
        }
        plant.set_command(out.omega_cmd);
        plant.do_step(h).expect("plant step");
        time.push(t + h);
        pitch.push(plant.outputs().pitch_planar);
        cmd.push(out.omega_cmd.y);
    }
    let o = plant.outputs();
    let json = format!(
        "{{\"h\": {h:?}, \"t_fire\": {}, \"err_fire\": {}, \"gear_hit\": {}, \
         \"gear_hit_angle\": {:?}, \"t_hit\": {:?}, \"time\": {:?}, \"pitch_planar\": {:?}, \
         \"omega_cmd_y\": {:?}}}",
        t_fire.map_or("null".to_string(), |t| format!("{t:?}")),
        err_fire.map_or("null".to_string(), |e| format!("{e:?}")),
        o.gear_hit,
        o.gear_hit_angle,
        o.t_hit,
        time,
        pitch,
        cmd
    );
    println!("{json}");
}
