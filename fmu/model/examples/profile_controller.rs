//! Replays the 180 deg flip's measurements (1 s at 200 Hz) through a fresh controller 100
//! times; used with `valgrind --tool=callgrind` to profile `Controller::step`.
use harpoon_model::{Controller, ControllerParams, Measurement, Plant, PlantParams};

fn main() {
    let cp = ControllerParams {
        pitch_d: std::f64::consts::PI,
        ..ControllerParams::default()
    };
    let mut plant = Plant::new(PlantParams::harpoon_v2()).expect("default plant");
    let mut ctl = Controller::new(cp.clone()).expect("default controller");
    let mut rs = Vec::new();
    for _ in 0..200 {
        let r = *plant.r_body().matrix();
        rs.push(r);
        let out = ctl.step(&Measurement {
            r,
            omega: None,
            arm: true,
        });
        if out.fire {
            plant.fire();
        }
        plant.set_command(out.omega_cmd);
        plant.do_step(cp.h).expect("plant step");
    }
    let mut fired = 0;
    for _ in 0..100 {
        let mut ctl = Controller::new(cp.clone()).expect("default controller");
        for r in &rs {
            fired += ctl
                .step(&Measurement {
                    r: *r,
                    omega: None,
                    arm: true,
                })
                .fire as usize;
        }
    }
    println!("{fired} fire samples");
}
