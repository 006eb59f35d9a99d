//! The fit on synthetic flights: the closed loop (the controller with its nominal model) flown
//! on a robot whose parameters differ from the nominal ones (issue 13's case: `J_body_yy`
//! x1.3 (with the body's other inertias, as physics requires), `m_app` x0.8, `servo_kv` x2, 5 ms command delay), measured as the HIL session logs
//! it: poses at 200 Hz with 0.1 deg noise per axis and 10 % of the frames lost, the joint angle
//! from the status every 10 ms, the commands with their send times. The estimates must be
//! within 5 % of the truth (the delay within 0.25 ms) and their 95 % intervals must cover it.
//! `HARPOON_FIT_SEEDS=N` repeats the coverage count over N seeds (default 4 here; the long
//! version, 20 seeds, at least 17 covering each parameter, is that with N = 20).

use harpoon_bench::fit::{self, Flight};
use harpoon_control::{Controller, ControllerParams, Measurement};
use harpoon_dynamics::{Plant, PlantParams, So3};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DELAY: f64 = 0.005;
const NOISE: f64 = 0.1 * std::f64::consts::PI / 180.0;

fn truth() -> PlantParams {
    let mut p = PlantParams::harpoon_v2();
    // J_body_yy x1.3 alone breaks the triangle inequality of harpoon-v2's flat body
    // (J_xx + J_zz = 9.65e-6 < 1.3 J_yy = 12.3e-6 kg m^2): the whole body's inertia grows.
    // The planar flip sees only J_body_yy; the fit holds J_body_xx and J_body_zz at nominal.
    for j in &mut p.j_body {
        *j *= 1.3;
    }
    p.m_app *= 0.8;
    p.servo_kv *= 2.0;
    p
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    // Box-Muller.
    let (u, v): (f64, f64) = (rng.gen_range(1e-12..1.0), rng.gen());
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// One closed-loop flight of 0.6 s on the perturbed robot; `pitch_d` the goal.
fn flight(seed: u64, pitch_d: f64) -> Flight {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut plant = Plant::new(truth()).unwrap();
    let cp = ControllerParams {
        pitch_d,
        ..ControllerParams::default()
    };
    let mut ctl = Controller::new(cp).unwrap();
    let h = 0.005;
    let mut poses = Vec::new();
    let mut thetas = Vec::new();
    let mut commands = Vec::new();
    let mut pending: Vec<(f64, Vector3<f64>)> = Vec::new();
    let mut last_cmd = Vector3::zeros();
    for k in 0..120 {
        let t = k as f64 * h;
        // Advance to t, applying the commands that arrive on the way, and sample the status.
        while let Some(&(ta, c)) = pending.first() {
            if ta > t {
                break;
            }
            if ta > plant.time() {
                plant.do_step(ta - plant.time()).unwrap();
            }
            plant.set_command(c);
            pending.remove(0);
        }
        if t > plant.time() {
            plant.do_step(t - plant.time()).unwrap();
        }
        if k % 2 == 0 {
            thetas.push((t, plant.theta() as f32 as f64));
        }
        let noisy = plant.r_body().matrix()
            * So3::exp(&Vector3::new(
                NOISE * gauss(&mut rng),
                NOISE * gauss(&mut rng),
                NOISE * gauss(&mut rng),
            ))
            .matrix();
        // 10 % of the frames lost: no pose, no new command (the host steps on poses).
        if k > 0 && rng.gen::<f64>() < 0.1 {
            continue;
        }
        poses.push((t, noisy));
        let out = ctl.step(&Measurement::attitude(noisy, t)).unwrap();
        if out.omega_cmd != last_cmd || commands.is_empty() {
            last_cmd = out.omega_cmd;
        }
        commands.push((t, out.omega_cmd));
        pending.push((t + DELAY, out.omega_cmd));
    }
    Flight {
        label: format!("seed {seed}, pitch {pitch_d:.2}"),
        poses,
        thetas,
        commands,
        theta0: PlantParams::harpoon_v2().theta0,
        theta_stamped: false,
    }
}

fn coverage_seeds() -> u64 {
    std::env::var("HARPOON_FIT_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(4)
}

#[test]
fn two_flights_identify_the_perturbed_robot() {
    let t = truth();
    let want = [
        ("J_body_yy", t.j_body[1]),
        ("m_app", t.m_app),
        ("servo_kv", t.servo_kv),
        (fit::DELAY, 1e3 * DELAY),
    ];
    let seeds = coverage_seeds();
    let mut covered = [0u64; 4];
    for seed in 0..seeds {
        let flights = [
            flight(2 * seed, std::f64::consts::PI),
            flight(2 * seed + 1, 2.0),
        ];
        let start = std::time::Instant::now();
        let r = fit::fit(&flights, &PlantParams::harpoon_v2(), &fit::DEFAULT_FREE).unwrap();
        println!(
            "seed {seed}: {:.2} s, {} iterations, rms {:.3} deg (nominal {:.3}), theta rms {:?}",
            start.elapsed().as_secs_f64(),
            r.iterations,
            r.residual_rms_deg,
            r.nominal_rms_deg,
            r.theta_rms_deg
        );
        for (i, (name, truth)) in want.iter().enumerate() {
            let e = r.get(name).unwrap();
            println!(
                "  {name}: {:.6e} +- {:.2e} [{:.6e}, {:.6e}], truth {truth:.6e}, nominal {:.6e}",
                e.estimate, e.stderr, e.ci95[0], e.ci95[1], e.nominal
            );
            if *name == fit::DELAY {
                assert!((e.estimate - truth).abs() < 0.25, "{name}: {e:?}");
            } else {
                assert!(((e.estimate - truth) / truth).abs() < 0.05, "{name}: {e:?}");
            }
            if e.ci95[0] <= *truth && *truth <= e.ci95[1] {
                covered[i] += 1;
            }
        }
        println!("  correlation {:?}", r.correlation);
    }
    println!("covered {covered:?} of {seeds}");
    // 95 % intervals: over N seeds, each covers the truth at least 85 % of the time (17 of 20).
    for (c, (name, _)) in covered.iter().zip(&want) {
        assert!(
            *c as f64 >= (0.85 * seeds as f64).floor(),
            "{name}: covered {c} of {seeds}"
        );
    }
}

#[test]
fn bad_input_is_refused_with_a_reason() {
    let f = flight(1, std::f64::consts::PI);
    let nominal = PlantParams::harpoon_v2();
    let e = fit::fit(std::slice::from_ref(&f), &nominal, &["J_bdy_yy"]).unwrap_err();
    assert!(e.to_string().contains("cannot fit `J_bdy_yy`"), "{e}");
    assert!(fit::fit(&[], &nominal, &fit::DEFAULT_FREE).is_err());
    let mut short = f.clone();
    short.poses.truncate(3);
    let e = fit::fit(&[short], &nominal, &fit::DEFAULT_FREE).unwrap_err();
    assert!(e.to_string().contains("truncated"), "{e}");
    let mut still = f;
    let r0 = still.poses[0].1;
    for p in &mut still.poses {
        p.1 = r0;
    }
    let e = fit::fit(&[still], &nominal, &fit::DEFAULT_FREE).unwrap_err();
    assert!(e.to_string().contains("nothing to fit"), "{e}");
}

/// `harpoon-bench fit` on bad input: an empty log, a truncated one, a flight without motion,
/// a free parameter that does not exist. Each is a clear message and a non-zero exit, and no
/// output directory claims a result.
#[test]
fn the_fit_command_refuses_bad_input_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let header = "t_s,dir,channel,kind,number,bytes,result,v0,v1,v2,v3,v4,v5,v6,t_hil_s\n";
    let pose = |k: usize, q: [f64; 4]| {
        format!(
            "{},in,mocap,frame,{k},164,fresh,0,0,1.6,{},{},{},{},{}\n",
            0.02 + 0.005 * k as f64,
            q[0],
            q[1],
            q[2],
            q[3],
            0.005 * k as f64
        )
    };
    let command = |k: usize| {
        format!(
            "{},out,link,command,{k},36,sent,0,-100,0,,,,,{}\n",
            0.0203 + 0.005 * k as f64,
            0.0003 + 0.005 * k as f64
        )
    };
    let still: String = (0..40)
        .map(|k| pose(k, [1.0, 0.0, 0.0, 0.0]) + &command(k))
        .collect();
    let cases: [(&str, String, &[&str], i32, &str); 4] = [
        ("empty", String::new(), &[], 4, "not a HIL session log"),
        (
            "truncated",
            format!("{header}{}{}", pose(0, [1.0, 0.0, 0.0, 0.0]), command(0)),
            &[],
            4,
            "truncated",
        ),
        (
            "still",
            format!("{header}{still}"),
            &[],
            4,
            "nothing to fit",
        ),
        (
            "unknown",
            format!("{header}{still}"),
            &["--free", "J_body_yy,stiffness"],
            2,
            "cannot fit `stiffness`",
        ),
    ];
    for (name, log, extra, code, want) in cases {
        let run = dir.path().join(name);
        std::fs::create_dir_all(&run).unwrap();
        std::fs::write(run.join("session.csv"), log).unwrap();
        let out = dir.path().join(format!("{name}-fit"));
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_harpoon-bench"))
            .arg("fit")
            .arg(&run)
            .arg("--out")
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        println!("{name}: exit {:?}: {}", o.status.code(), stderr.trim());
        assert_eq!(o.status.code(), Some(code), "{name}: {stderr}");
        assert!(stderr.contains(want), "{name}: {stderr}");
        assert!(!out.exists(), "{name}: {} was written", out.display());
    }
}
