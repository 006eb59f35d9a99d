//! Closed-loop runs of the paper's three cases (120 deg and 180 deg pitch with the revolute joint,
//! roll -20 / pitch 60 deg with the spherical joint): the controller at 200 Hz on the LGVI plant,
//! attitude measured only, the gear fired when the latch goes true. Writes one CSV per case
//! (`pitch120.csv`, `pitch180.csv`, `roll20_pitch60.csv`, first column `time`) and
//! `summary.csv` into the directory given as the first argument (default `out/closed-loop`).
//! `scripts/plot-closed-loop` turns them into PNGs.
//!
//! Run: `cargo run --release -p harpoon-model --example closed_loop -- out/closed-loop`.

use harpoon_model::{
    Controller, ControllerParams, JointKind, Measurement, Plant, PlantParams, So3,
};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const DEG: f64 = std::f64::consts::PI / 180.0;

struct Case {
    name: &'static str,
    joint: JointKind,
    roll_d: f64,
    pitch_d: f64,
    t_end: f64,
}

const HEADER: &str = "time,pitch_planar,roll,pitch,yaw,ref_q_w,ref_q_x,ref_q_y,ref_q_z,\
ref_pitch_planar,ref_roll,ref_pitch,ref_yaw,omega_cmd_x,omega_cmd_y,omega_cmd_z,\
omega_rel_x,omega_rel_y,omega_rel_z,theta,theta_est,theta_err,alpha,fire,fault,u_x,u_y,u_z,\
omega_m_x,omega_m_y,omega_m_z,gov_angle,gov_cmd_norm,gov_mv_margin,gov_retreat,gear_fired";

fn run(case: &Case, dir: &Path) -> Result<String, Box<dyn std::error::Error>> {
    let mut pp = PlantParams::harpoon_v2();
    pp.joint_type = case.joint;
    let mut cp = ControllerParams {
        roll_d: case.roll_d,
        pitch_d: case.pitch_d,
        ..ControllerParams::default()
    };
    cp.model.joint_type = case.joint;
    let h = cp.h;
    let mut plant = Plant::new(pp)?;
    let mut ctl = Controller::new(cp)?;
    let mut csv = String::from(HEADER);
    csv.push('\n');
    let mut t_fire = None;
    let mut err_fire = f64::NAN;
    let mut max_err_04: f64 = 0.0;
    let mut max_err_05: f64 = 0.0;
    let n = (case.t_end / h).round() as usize;
    for _ in 0..=n {
        let t = plant.time();
        let out = ctl
            .step(&Measurement::attitude(*plant.r_body().matrix(), t))
            .unwrap();
        if out.fire && t_fire.is_none() {
            t_fire = Some(t);
            err_fire = out.theta_err;
            plant.fire();
        }
        if t >= 0.4 - 1e-9 {
            max_err_04 = max_err_04.max(out.theta_err);
        }
        if t >= 0.5 - 1e-9 {
            max_err_05 = max_err_05.max(out.theta_err);
        }
        let o = plant.outputs();
        let gamma = So3::from_quaternion(out.ref_q)?;
        let (gr, gp, gy) = gamma.to_euler_zyx();
        let g = &out.governor;
        let p = &g.prediction;
        let row = [
            t,
            o.pitch_planar,
            o.roll,
            o.pitch,
            o.yaw,
            out.ref_q[0],
            out.ref_q[1],
            out.ref_q[2],
            out.ref_q[3],
            gamma.pitch_planar(),
            gr,
            gp,
            gy,
            out.omega_cmd.x,
            out.omega_cmd.y,
            out.omega_cmd.z,
            o.omega_rel[0],
            o.omega_rel[1],
            o.omega_rel[2],
            o.theta,
            out.theta_est,
            out.theta_err,
            out.alpha,
            f64::from(u8::from(out.fire)),
            f64::from(u8::from(out.fault)),
            out.u.x,
            out.u.y,
            out.u.z,
            out.omega_m.x,
            out.omega_m.y,
            out.omega_m.z,
            p.angle,
            p.cmd_norm,
            p.mv_margin,
            g.retreat,
            f64::from(u8::from(o.gear_fired)),
        ];
        let line: Vec<String> = row.iter().map(|x| format!("{x:.9e}")).collect();
        csv.push_str(&line.join(","));
        csv.push('\n');
        plant.set_command(out.omega_cmd);
        plant.do_step(h)?;
    }
    std::fs::write(dir.join(format!("{}.csv", case.name)), csv)?;
    let o = plant.outputs();
    let mut s = String::new();
    write!(
        s,
        "{},{},{},{},{},{},{},{}",
        case.name,
        t_fire.map_or(f64::NAN, |t| t),
        err_fire / DEG,
        u8::from(o.gear_hit),
        if o.gear_fired {
            o.gear_hit_angle / DEG
        } else {
            f64::NAN
        },
        max_err_04 / DEG,
        max_err_05 / DEG,
        case.t_end
    )?;
    Ok(s)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir: PathBuf = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "out/closed-loop".into())
        .into();
    std::fs::create_dir_all(&dir)?;
    let cases = [
        Case {
            name: "pitch120",
            joint: JointKind::Revolute,
            roll_d: 0.0,
            pitch_d: 120.0 * DEG,
            t_end: 1.0,
        },
        Case {
            name: "pitch180",
            joint: JointKind::Revolute,
            roll_d: 0.0,
            pitch_d: 180.0 * DEG,
            t_end: 1.0,
        },
        Case {
            name: "roll20_pitch60",
            joint: JointKind::Spherical,
            roll_d: -20.0 * DEG,
            pitch_d: 60.0 * DEG,
            t_end: 1.0,
        },
    ];
    let mut summary = String::from(
        "case,t_fire,err_at_fire_deg,gear_hit,gear_hit_angle_deg,max_err_from_0.4s_deg,\
         max_err_from_0.5s_deg,t_end\n",
    );
    println!(
        "{:<16} {:>8} {:>13} {:>9} {:>13} {:>17} {:>17}",
        "case",
        "fire (s)",
        "err@fire(deg)",
        "gear hit",
        "hit ang.(deg)",
        "max err>0.4s(deg)",
        "max err>0.5s(deg)"
    );
    for case in &cases {
        let line = run(case, &dir)?;
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| {
            f[i].parse::<f64>()
                .map(|x| format!("{x:.3}"))
                .unwrap_or("-".into())
        };
        println!(
            "{:<16} {:>8} {:>13} {:>9} {:>13} {:>17} {:>17}",
            f[0],
            num(1),
            num(2),
            if f[3] == "1" { "yes" } else { "no" },
            num(4),
            num(5),
            num(6)
        );
        summary.push_str(&line);
        summary.push('\n');
    }
    std::fs::write(dir.join("summary.csv"), summary)?;
    println!("wrote {}", dir.display());
    Ok(())
}
