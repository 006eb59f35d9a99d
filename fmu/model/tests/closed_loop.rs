//! Closed-loop acceptance of issue 3: the controller at 200 Hz on the LGVI plant (h_max = 1 ms),
//! measuring attitude only, its command held over each 5 ms step, the gear fired with
//! `plant.fire()` when the controller's latch goes true. Every closed-loop run with the governor
//! checks its constraints at every step, recomputed independently from the outputs.
//!
//! `cargo test --release -p harpoon-model --test closed_loop -- --nocapture` prints the numbers.

use harpoon_model::moser_veselov::existence_margin;
use harpoon_model::{
    Controller, ControllerOutput, ControllerParams, JointKind, Measurement, MoserVeselov, Plant,
    PlantParams, So3,
};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Measurement imperfections.
#[derive(Clone, Copy, Default)]
struct Sensor {
    /// Samples of delay (1 = 5 ms).
    delay: usize,
    /// Per-axis attitude noise, standard deviation (rad).
    noise: f64,
    seed: u64,
}

/// What a run measured.
#[derive(Debug, Default)]
struct Run {
    t_fire: Option<f64>,
    err_at_fire: f64,
    hit: bool,
    hit_angle: f64,
    max_cmd: f64,
    /// (time, theta_err) per sample.
    errors: Vec<(f64, f64)>,
    outputs: Vec<ControllerOutput>,
    /// Samples where the governor could not keep its own margins (only the constraints).
    margin_misses: usize,
}

impl Run {
    /// Largest error at samples `t >= t0`.
    fn max_err_from(&self, t0: f64) -> f64 {
        self.errors
            .iter()
            .filter(|(t, _)| *t >= t0 - 1e-9)
            .map(|(_, e)| *e)
            .fold(0.0, f64::max)
    }
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    // Box-Muller.
    let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// The per-step governor checks, recomputed from the outputs. The constraints themselves, always:
/// the chosen reference is within `gov_theta_max` of the (re-normalised) measurement,
/// `|omega_cmd| <= omega_max`, and eq. 4 holds at the sampling step `h` for the predicted body
/// momentum `J_b (W_m + h u)` (checked with the Moser-Veselov module, not the controller's
/// closed form). With `margins`, also the governor's own tighter targets: it found an admissible
/// reference, so the command stayed within `gov_rate_margin * omega_max` (no clamp) and eq. 4
/// held with the step `gov_mv_factor * h`.
fn assert_governor_constraints(
    cp: &ControllerParams,
    mv_body: &MoserVeselov,
    r_meas: &Matrix3<f64>,
    out: &ControllerOutput,
    t: f64,
    margins: bool,
) {
    let g = &out.governor;
    if margins {
        assert!(
            g.feasible,
            "t = {t}: governor found no admissible reference: {out:?}"
        );
    }
    let gamma = So3::from_quaternion(out.ref_q).unwrap();
    let r_m = So3::nearest(r_meas).unwrap();
    let angle = gamma.angle_to(&r_m);
    assert!(
        angle <= cp.gov_theta_max + 1e-9,
        "t = {t}: angle(Gamma, R_m) = {} deg > {} deg",
        angle / DEG,
        cp.gov_theta_max / DEG
    );
    let cmd = out.omega_cmd.norm();
    let limit = if margins {
        cp.gov_rate_margin * cp.omega_max
    } else {
        cp.omega_max
    };
    assert!(
        cmd <= limit + 1e-9,
        "t = {t}: |omega_cmd| = {cmd} beyond {limit}: {out:?}"
    );
    let j_b = *mv_body.inertia();
    let pi = j_b * (out.omega_m + cp.h * out.u);
    let margin = mv_body.existence_margin(cp.h, &pi);
    let scale = 4.0 * mv_body.j_d().norm_squared();
    assert!(
        margin >= -1e-12 * scale,
        "t = {t}: eq. 4 violated for the predicted momentum: margin {margin:e}"
    );
    // The controller's closed-form margin agrees with the Moser-Veselov module.
    let own = existence_margin(&j_b, cp.h, &pi);
    assert!(
        (own - margin).abs() <= 1e-9 * scale,
        "{own:e} vs {margin:e}"
    );
}

/// Runs the closed loop until `t_end`. `margins`: see [`assert_governor_constraints`].
fn simulate(
    pp: PlantParams,
    cp: ControllerParams,
    sensor: Sensor,
    t_end: f64,
    margins: bool,
) -> Run {
    let mut plant = Plant::new(pp).unwrap();
    let mut ctl = Controller::new(cp.clone()).unwrap();
    let mv_body = MoserVeselov::new(ctl.joint_model().geometry().j_b).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(sensor.seed);
    let mut history: Vec<Matrix3<f64>> = Vec::new();
    let h = cp.h;
    let n = (t_end / h).round() as usize;
    let mut run = Run::default();
    for _ in 0..n {
        let t = plant.time();
        let mut r = *plant.r_body().matrix();
        if sensor.noise > 0.0 {
            let xi = Vector3::from_fn(|_, _| sensor.noise * gaussian(&mut rng));
            // Rotation noise plus a small non-orthogonal part that re-normalisation removes.
            r = r * So3::exp(&xi).matrix() + Matrix3::from_fn(|_, _| 1e-4 * gaussian(&mut rng));
        }
        history.push(r);
        let r_meas = history[history.len().saturating_sub(1 + sensor.delay)];
        let out = ctl.step(&Measurement {
            r: r_meas,
            omega: None,
            arm: true,
        });
        assert!(out.omega_cmd.norm() <= cp.omega_max + 1e-9);
        assert!(!out.fault, "t = {t}: valid measurement refused");
        if cp.gov_enable {
            assert_governor_constraints(&cp, &mv_body, &r_meas, &out, t, margins);
            run.margin_misses += usize::from(!out.governor.feasible);
        }
        if out.fire && run.t_fire.is_none() {
            run.t_fire = Some(t);
            run.err_at_fire = out.theta_err;
            plant.fire();
        }
        run.max_cmd = run.max_cmd.max(out.omega_cmd.norm());
        // Error of the true attitude (the measured one may be noisy or delayed).
        run.errors.push((t, ctl.desired().angle_to(plant.r_body())));
        run.outputs.push(out);
        plant.set_command(out.omega_cmd);
        plant.do_step(h).unwrap();
    }
    let o = plant.outputs();
    run.hit = o.gear_hit;
    run.hit_angle = o.gear_hit_angle;
    run
}

fn flip(pitch_deg: f64) -> ControllerParams {
    ControllerParams {
        pitch_d: pitch_deg * DEG,
        ..ControllerParams::default()
    }
}

#[test]
fn flip_180_fires_fast_accurately_and_the_gear_hits_the_ceiling() {
    let cp = flip(180.0);
    let run = simulate(
        PlantParams::harpoon_v2(),
        cp.clone(),
        Sensor::default(),
        0.6,
        true,
    );
    let t_fire = run.t_fire.expect("the 180 deg flip must fire");
    println!(
        "180 deg: fired at {t_fire:.3} s, error at firing {:.2} deg, gear hit {} at {:.2} deg \
         from vertical, peak |omega_cmd| {:.1} rad/s, error from 0.4 s {:.2} deg",
        run.err_at_fire / DEG,
        run.hit,
        run.hit_angle / DEG,
        run.max_cmd,
        run.max_err_from(0.4) / DEG
    );
    assert!(t_fire <= 0.30 + 1e-9, "fired at {t_fire} s");
    assert!(run.err_at_fire <= 3.0 * DEG);
    assert!(run.max_cmd <= cp.omega_max);
    assert!(run.hit, "gear missed the ceiling");
    assert!(
        run.hit_angle <= 15.0 * DEG,
        "hit at {} deg",
        run.hit_angle / DEG
    );
}

#[test]
fn pitch_120_settles_within_3_deg_from_half_a_second() {
    let run = simulate(
        PlantParams::harpoon_v2(),
        flip(120.0),
        Sensor::default(),
        1.0,
        true,
    );
    let (e4, e5) = (run.max_err_from(0.4), run.max_err_from(0.5));
    println!(
        "120 deg: largest error from 0.4 s {:.2} deg, from 0.5 s {:.2} deg (fired at {:?} s)",
        e4 / DEG,
        e5 / DEG,
        run.t_fire
    );
    assert!(e5 <= 3.0 * DEG, "{} deg", e5 / DEG);
}

#[test]
fn spherical_roll_and_pitch_together_settle_within_3_deg() {
    let mut pp = PlantParams::harpoon_v2();
    pp.joint_type = JointKind::Spherical;
    let mut cp = ControllerParams {
        roll_d: -20.0 * DEG,
        pitch_d: 60.0 * DEG,
        ..ControllerParams::default()
    };
    cp.model.joint_type = JointKind::Spherical;
    let run = simulate(pp, cp, Sensor::default(), 1.0, true);
    let (e4, e5) = (run.max_err_from(0.4), run.max_err_from(0.5));
    println!(
        "3-D roll -20 / pitch 60: largest error from 0.4 s {:.2} deg, from 0.5 s {:.2} deg",
        e4 / DEG,
        e5 / DEG
    );
    assert!(e5 <= 3.0 * DEG, "{} deg", e5 / DEG);
}

#[test]
fn without_the_governor_a_180_deg_step_never_moves() {
    // alpha = 1: Gamma = R_d at once. At an error of exactly pi about y,
    // e = vee(K2 R_d^T R - R^T R_d K2) = 0: the antipodal equilibrium, so u = 0 and nothing moves.
    let cp = ControllerParams {
        gov_enable: false,
        ..flip(180.0)
    };
    let run = simulate(PlantParams::harpoon_v2(), cp, Sensor::default(), 1.0, true);
    let least = run
        .errors
        .iter()
        .map(|(_, e)| *e)
        .fold(f64::INFINITY, f64::min);
    let peak_u = run.outputs.iter().map(|o| o.u.norm()).fold(0.0, f64::max);
    println!(
        "180 deg without governor: smallest error over 1 s {:.3} deg, peak |u| {peak_u:.2e}, \
         fired {:?}",
        least / DEG,
        run.t_fire
    );
    assert!(run.outputs.iter().all(|o| o.alpha == 1.0));
    assert!(run.t_fire.is_none());
    assert!(least >= 179.0 * DEG, "{} deg", least / DEG);
    // With the governor the same step converges (the first test): the governor is why.
}

#[test]
fn robust_to_inertia_mismatch_delay_and_noise() {
    // Plant body and appendage mass properties scaled (masses and inertias: this scales the
    // body rate per joint rate seen by the fixed allocation), controller unchanged, 5 ms delay,
    // 0.1 deg (per axis, 1 sigma) attitude noise.
    let nominal = PlantParams::harpoon_v2();
    let g0 = harpoon_model::Geometry::new(&nominal).unwrap();
    for (i, (fb, fa)) in [(1.3, 0.7), (0.7, 1.3), (1.3, 1.3), (0.7, 0.7)]
        .into_iter()
        .enumerate()
    {
        let mut pp = nominal.clone();
        pp.m_body *= fb;
        pp.j_body = pp.j_body.map(|j| j * fb);
        pp.m_app *= fa;
        pp.j_app = pp.j_app.map(|j| j * fa);
        let g = harpoon_model::Geometry::new(&pp).unwrap();
        let sensor = Sensor {
            delay: 1,
            noise: 0.1 * DEG,
            seed: 42 + i as u64,
        };
        let run = simulate(pp, flip(180.0), sensor, 0.9, false);
        let t_fire = run.t_fire.expect("must fire");
        println!(
            "robust body x{fb} appendage x{fa} (rho extended {:.3} vs nominal {:.3}), 5 ms delay, \
             0.1 deg noise: fired at {t_fire:.3} s, error at firing {:.2} deg (measured), gear \
             hit {} at {:.2} deg, governor margins missed at {} samples",
            -g.body_rate_per_joint_rate(std::f64::consts::PI),
            -g0.body_rate_per_joint_rate(std::f64::consts::PI),
            run.err_at_fire / DEG,
            run.hit,
            run.hit_angle / DEG,
            run.margin_misses
        );
        assert!(t_fire <= 0.45 + 1e-9, "fired at {t_fire}");
        assert!(run.err_at_fire <= 5.0 * DEG);
        // The true error at firing (the latch sees a delayed, noisy attitude).
        let true_err = run
            .errors
            .iter()
            .find(|(t, _)| (*t - t_fire).abs() < 1e-9)
            .map(|(_, e)| *e)
            .unwrap();
        assert!(true_err <= 5.0 * DEG, "true error {} deg", true_err / DEG);
    }
}

#[test]
fn bad_measurements_hold_the_command_raise_a_fault_never_fire_and_recover() {
    let cp = flip(180.0);
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    let mut ctl = Controller::new(cp.clone()).unwrap();
    let mv_body = MoserVeselov::new(ctl.joint_model().geometry().j_b).unwrap();
    let garbage = [
        Matrix3::from_element(f64::NAN),
        Matrix3::from_element(f64::INFINITY),
        Matrix3::zeros(),
        -Matrix3::identity(),
        2.0 * Matrix3::identity(),
        Matrix3::new(1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
    ];
    let mut last_cmd = Vector3::zeros();
    let mut faults = 0;
    let mut t_fire = None;
    let mut fault_near_target = 0;
    for k in 0..120 {
        let t = plant.time();
        let truth = *plant.r_body().matrix();
        let err_now = ctl.desired().angle_to(plant.r_body());
        // Bursts of garbage during the swing and again right where the latch would fire.
        let bad = (16..22).contains(&k) || (err_now < 5.0 * DEG && faults < 12);
        let r = if bad {
            garbage[k % garbage.len()]
        } else {
            truth
        };
        let out = ctl.step(&Measurement {
            r,
            omega: None,
            arm: true,
        });
        if bad {
            faults += 1;
            if err_now < 5.0 * DEG {
                fault_near_target += 1;
            }
            assert!(out.fault, "k = {k}: garbage accepted");
            assert_eq!(out.omega_cmd, last_cmd, "k = {k}: command not held");
            assert!(t_fire.is_some() || !out.fire, "k = {k}: fired on garbage");
            assert!(out.omega_cmd.iter().all(|x| x.is_finite()) && out.theta_err.is_finite());
        } else {
            assert!(!out.fault, "k = {k}: valid data refused");
            assert_governor_constraints(&cp, &mv_body, &r, &out, t, true);
        }
        if out.fire && t_fire.is_none() {
            assert!(!bad);
            t_fire = Some(t);
            plant.fire();
        }
        last_cmd = out.omega_cmd;
        plant.set_command(out.omega_cmd);
        plant.do_step(cp.h).unwrap();
    }
    let o = plant.outputs();
    println!(
        "faults: {faults} garbage samples ({fault_near_target} within 5 deg of the target), \
         fired at {t_fire:?} s, gear hit {} at {:.2} deg",
        o.gear_hit,
        o.gear_hit_angle / DEG
    );
    assert_eq!(ctl.state().faults, faults as u64);
    assert!(
        fault_near_target >= 6,
        "the test must exercise the latch window"
    );
    let t_fire = t_fire.expect("recovers and fires");
    assert!(
        o.gear_hit && o.gear_hit_angle <= 15.0 * DEG,
        "t_fire {t_fire}"
    );

    // The rate input: missing or non-finite rates are faults when `use_rate_input`.
    let mut ctl = Controller::new(ControllerParams {
        use_rate_input: true,
        ..flip(180.0)
    })
    .unwrap();
    let ok = ctl.step(&Measurement {
        r: Matrix3::identity(),
        omega: Some(Vector3::zeros()),
        arm: true,
    });
    assert!(!ok.fault);
    for omega in [None, Some(Vector3::new(f64::NAN, 0.0, 0.0))] {
        let out = ctl.step(&Measurement {
            r: Matrix3::identity(),
            omega,
            arm: true,
        });
        assert!(out.fault && !out.fire && out.omega_cmd == ok.omega_cmd);
    }
}

#[test]
fn state_save_and_restore_is_bit_exact() {
    let cp = flip(180.0);
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    let mut ctl = Controller::new(cp.clone()).unwrap();
    let drive = |ctl: &mut Controller, plant: &mut Plant, n: usize| {
        let mut outs = Vec::new();
        for _ in 0..n {
            let out = ctl.step(&Measurement {
                r: *plant.r_body().matrix(),
                omega: None,
                arm: true,
            });
            plant.set_command(out.omega_cmd);
            plant.do_step(cp.h).unwrap();
            outs.push(out);
        }
        outs
    };
    drive(&mut ctl, &mut plant, 30);
    // TOML: Rust's float formatting and parsing round-trip exactly (serde_json's default
    // parser does not guarantee the last bit; its `float_roundtrip` feature does).
    let text = toml::to_string(&ctl).unwrap();
    let saved_state = ctl.state().clone();
    let saved_plant = plant.state().clone();
    let a = drive(&mut ctl, &mut plant, 40);
    // Restore from text into a fresh controller, and by set_state into the running one.
    let mut restored: Controller = toml::from_str(&text).unwrap();
    assert_eq!(restored.state(), &saved_state);
    plant.set_state(saved_plant.clone());
    let b = drive(&mut restored, &mut plant, 40);
    assert_eq!(a, b, "serde restore not bit-exact");
    ctl.set_state(saved_state);
    plant.set_state(saved_plant);
    let c = drive(&mut ctl, &mut plant, 40);
    assert_eq!(a, c, "set_state restore not bit-exact");
}
