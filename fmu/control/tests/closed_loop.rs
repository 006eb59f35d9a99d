//! Closed-loop acceptance of issue 3: the controller at 200 Hz on the LGVI plant (h_max = 1 ms),
//! measuring attitude only, its command held over each 5 ms step, the gear fired with
//! `plant.fire()` when the controller's latch goes true. Every closed-loop run with the governor
//! checks its constraints at every step, recomputed independently from the outputs; the loop
//! timings of the co-simulation masters (issue 9) are checked against the plant's own
//! trajectory.
//!
//! `cargo test --release -p harpoon-control --test closed_loop -- --nocapture` prints the numbers.

use harpoon_control::{Controller, ControllerOutput, ControllerParams, Measurement};
use harpoon_dynamics::moser_veselov::existence_margin;
use harpoon_dynamics::{JointKind, MoserVeselov, Plant, PlantParams, So3};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Measurement imperfections.
#[derive(Clone, Copy, Default)]
struct Sensor {
    /// Samples the measurement is late, unknown to the controller (1 = 5 ms).
    delay: usize,
    /// Per-axis attitude noise, standard deviation (rad).
    noise: f64,
    seed: u64,
}

/// When the plant applies a command, and what the controller is told about it: the timings the
/// co-simulation masters produce.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Timing {
    /// The command applies over the step that starts at its sample, and the controller knows
    /// (a master that sets the attitude and reads the command at the same point).
    Feedthrough,
    /// It applies one step later (Jacobi: the command is read after the step); the controller
    /// is told "0 or 1 step".
    Jacobi,
    /// It applies at once (Gauss-Seidel: read after the step, applied over it); the
    /// controller is told "0 or 1 step".
    GaussSeidel,
    /// It applies one step later and the controller is told so.
    KnownDelay,
    /// It is read at once and applies one step later (a robot link's latency); the controller
    /// is told nothing about the loop (`command_delay` says the rest, or nothing).
    LinkDelay,
}

impl Timing {
    /// Samples between a command's sample and its application.
    fn actual(self) -> usize {
        match self {
            Timing::Feedthrough | Timing::GaussSeidel => 0,
            Timing::Jacobi | Timing::KnownDelay | Timing::LinkDelay => 1,
        }
    }

    /// `(delay, delay_min)` the controller is told, in samples.
    fn told(self) -> (usize, usize) {
        match self {
            Timing::Feedthrough | Timing::LinkDelay => (0, 0),
            Timing::Jacobi | Timing::GaussSeidel => (1, 0),
            Timing::KnownDelay => (1, 1),
        }
    }
}

/// What a run measured.
#[derive(Debug, Default)]
struct Run {
    t_fire: Option<f64>,
    /// Error of the true attitude when the gear left (rad).
    err_at_fire: f64,
    hit: bool,
    hit_angle: f64,
    /// Largest norm of the commands the plant applied (rad/s).
    max_cmd: f64,
    /// (time, error of the true attitude) per sample.
    errors: Vec<(f64, f64)>,
    outputs: Vec<ControllerOutput>,
    /// Samples where the governor could not keep its own margins (only the constraints).
    margin_misses: usize,
    /// Largest angle between the reference of a command and the plant's attitude when it
    /// started to apply (rad).
    max_ref_angle_applied: f64,
    /// Smallest eq. 4 margin at the step `h` of the momentum the governor predicted for an
    /// applied command, `J_b (W_b + h u)`, with the plant's body rate `W_b` when it started to
    /// apply; relative to `4 |J_d|^2`.
    min_mv_margin: f64,
    /// First sample at which the controller's delay became known (identified), if it did.
    delay_known_at: Option<f64>,
    /// The delay it then used (s).
    delay_used: f64,
    /// The plant's body rate at each sample (rad/s).
    rates: Vec<Vector3<f64>>,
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

/// The governor's own admissibility, asserted at every sample of every closed-loop run: the
/// prediction it reports is the one of the reference the command was computed with
/// (recomputed here from the outputs: the angle to the attitude acted on, and to the
/// measurement when they differ; the command before its clamp; eq. 4 at the step
/// `gov_mv_factor h` for `J_b (W + h u)`), and whenever it reports the reference feasible that
/// prediction meets every limit exactly (`Prediction::admissible`, no tolerance). A search that
/// returned a reference it had not evaluated, or another candidate's prediction, fails here.
fn assert_governor_choice_admissible(
    ctl: &Controller,
    r_meas: &Matrix3<f64>,
    out: &ControllerOutput,
    t: f64,
) {
    let cp = ctl.params();
    let g = &out.governor;
    let p = &g.prediction;
    let limits = ctl.governor().limits;
    if g.feasible {
        assert!(
            p.admissible(&limits),
            "t = {t}: governor reports a feasible reference whose prediction violates its \
             limits: {p:?} vs {limits:?}"
        );
    }
    let gamma = So3::from_quaternion(out.ref_q).unwrap();
    let r_m = So3::nearest(r_meas).unwrap();
    let mut angle = gamma.angle_to(&out.attitude);
    let predicted = out.attitude != r_m;
    if predicted {
        angle = angle.max(gamma.angle_to(&r_m));
    }
    assert!(
        (p.angle - angle).abs() <= 1e-12,
        "t = {t}: reported angle {} vs the reference's {angle}",
        p.angle
    );
    let cmd = out.omega_cmd.norm();
    assert!(
        (p.cmd_norm.min(cp.omega_max) - cmd).abs() <= 1e-12 * cp.omega_max,
        "t = {t}: reported command {} vs the command sent {cmd}",
        p.cmd_norm
    );
    let j_b = ctl.joint_model().geometry().j_b;
    let own = existence_margin(
        &j_b,
        cp.gov_mv_factor * cp.h,
        &(j_b * (out.omega_m + cp.h * out.u)),
    );
    let scale = 4.0 * (0.5 * j_b.trace() * Matrix3::identity() - j_b).norm_squared();
    if predicted {
        // The measured state's margin enters too: the reported one is the smaller.
        assert!(p.mv_margin <= own + 1e-12 * scale, "t = {t}: eq. 4 margin");
    } else {
        assert!(
            (p.mv_margin - own).abs() <= 1e-12 * scale,
            "t = {t}: reported eq. 4 margin {:e} vs {own:e}",
            p.mv_margin
        );
    }
}

/// Runs the closed loop until `t_end`. `margins`: see [`assert_governor_constraints`].
fn simulate(
    pp: PlantParams,
    cp: ControllerParams,
    sensor: Sensor,
    t_end: f64,
    margins: bool,
) -> Run {
    simulate_timed(pp, cp, sensor, Timing::Feedthrough, t_end, margins)
}

/// [`simulate`] with the loop timing of a co-simulation master.
fn simulate_timed(
    pp: PlantParams,
    cp: ControllerParams,
    sensor: Sensor,
    timing: Timing,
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
    let (told, told_min) = timing.told();
    let lag = timing.actual();
    let mut run = Run {
        min_mv_margin: f64::INFINITY,
        ..Run::default()
    };
    // The plant applies the command computed `lag` samples back; before the first ones, the
    // initial output (zero command, no fire).
    let initial = *ctl.output();
    for k in 0..n {
        let t = plant.time();
        let mut r = *plant.r_body().matrix();
        if sensor.noise > 0.0 {
            let xi = Vector3::from_fn(|_, _| sensor.noise * gaussian(&mut rng));
            // Rotation noise plus a small non-orthogonal part that re-normalisation removes.
            r = r * So3::exp(&xi).matrix() + Matrix3::from_fn(|_, _| 1e-4 * gaussian(&mut rng));
        }
        history.push(r);
        run.rates.push(Vector3::from(plant.outputs().omega_b));
        let r_meas = history[history.len().saturating_sub(1 + sensor.delay)];
        let out = ctl
            .step(&Measurement {
                delay: told as f64 * h,
                delay_min: told_min as f64 * h,
                ..Measurement::attitude(r_meas, t)
            })
            .unwrap();
        assert!(out.omega_cmd.norm() <= cp.omega_max + 1e-9);
        assert!(!out.fault, "t = {t}: valid measurement refused");
        // (A plant that lags can repeat its first attitude bit for bit: a repeat is predicted.)
        if told == 0
            && lag == 0
            && cp.command_delay == 0.0
            && sensor.delay == 0
            && sensor.noise == 0.0
        {
            let r = So3::nearest(&r_meas).unwrap();
            assert_eq!(out.attitude, r, "nothing to predict");
        }
        if cp.gov_enable {
            assert_governor_choice_admissible(&ctl, &r_meas, &out, t);
            // At the measurement and at the prediction the command was computed for.
            assert_governor_constraints(&cp, &mv_body, &r_meas, &out, t, margins);
            assert_governor_constraints(&cp, &mv_body, out.attitude.matrix(), &out, t, margins);
            run.margin_misses += usize::from(!out.governor.feasible);
        }
        if out.delay_known && run.delay_known_at.is_none() && told != told_min {
            run.delay_known_at = Some(t);
            run.delay_used = out.delay;
        }
        run.outputs.push(out);
        let applied = if k >= lag {
            run.outputs[k - lag]
        } else {
            initial
        };
        // The governor's bound held for the state the plant was in when the command applied.
        if k >= lag && cp.gov_enable {
            let gamma = So3::from_quaternion(applied.ref_q).unwrap();
            run.max_ref_angle_applied = run
                .max_ref_angle_applied
                .max(gamma.angle_to(plant.r_body()));
        }
        // Eq. 4 for the momentum the governor predicted, J_b (W + h u), with the plant's own
        // rate when the command started to apply in place of the controller's estimate.
        if k >= lag && cp.gov_enable {
            let w_b = Vector3::from(plant.outputs().omega_b);
            let j_b = *mv_body.inertia();
            let scale = 4.0 * mv_body.j_d().norm_squared();
            let pi = j_b * (w_b + h * applied.u);
            run.min_mv_margin = run
                .min_mv_margin
                .min(mv_body.existence_margin(h, &pi) / scale);
        }
        let err_now = ctl.desired().angle_to(plant.r_body());
        if applied.fire && run.t_fire.is_none() {
            run.t_fire = Some(t);
            run.err_at_fire = err_now;
            plant.fire();
        }
        run.max_cmd = run.max_cmd.max(applied.omega_cmd.norm());
        run.errors.push((t, err_now));
        plant.set_command(applied.omega_cmd);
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
    let g0 = harpoon_dynamics::Geometry::new(&nominal).unwrap();
    for (i, (fb, fa)) in [(1.3, 0.7), (0.7, 1.3), (1.3, 1.3), (0.7, 0.7)]
        .into_iter()
        .enumerate()
    {
        let mut pp = nominal.clone();
        pp.m_body *= fb;
        pp.j_body = pp.j_body.map(|j| j * fb);
        pp.m_app *= fa;
        pp.j_app = pp.j_app.map(|j| j * fa);
        let g = harpoon_dynamics::Geometry::new(&pp).unwrap();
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
            -g.body_rate_per_joint_rate(std::f64::consts::PI).unwrap(),
            -g0.body_rate_per_joint_rate(std::f64::consts::PI).unwrap(),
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
        let out = ctl.step(&Measurement::attitude(r, t)).unwrap();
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
            assert_governor_choice_admissible(&ctl, &r, &out, t);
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
    let ok = ctl
        .step(&Measurement {
            omega: Some(Vector3::zeros()),
            ..Measurement::attitude(Matrix3::identity(), 0.0)
        })
        .unwrap();
    assert!(!ok.fault);
    for (k, omega) in [None, Some(Vector3::new(f64::NAN, 0.0, 0.0))]
        .into_iter()
        .enumerate()
    {
        let out = ctl
            .step(&Measurement {
                omega,
                ..Measurement::attitude(Matrix3::identity(), (k + 1) as f64 * 0.005)
            })
            .unwrap();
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
            let r = *plant.r_body().matrix();
            let out = ctl.step(&Measurement::attitude(r, plant.time())).unwrap();
            assert_governor_choice_admissible(ctl, &r, &out, plant.time());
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
    let saved_state = *ctl.state();
    let saved_plant = plant.state().clone();
    let a = drive(&mut ctl, &mut plant, 40);
    // Restore from text into a fresh controller, and by set_state into the running one.
    let mut restored: Controller = toml::from_str(&text).unwrap();
    assert_eq!(restored.state(), &saved_state);
    plant.set_state(saved_plant.clone()).unwrap();
    let b = drive(&mut restored, &mut plant, 40);
    assert_eq!(a, b, "serde restore not bit-exact");
    ctl.set_state(saved_state).unwrap();
    plant.set_state(saved_plant).unwrap();
    let c = drive(&mut ctl, &mut plant, 40);
    assert_eq!(a, c, "set_state restore not bit-exact");
}

#[test]
fn every_master_timing_flies_every_case_and_keeps_the_governor_bounds_on_the_plant() {
    // The timings the masters of issue 9 produce: feedthrough (the bench's ordered exchange, a
    // set-then-read FMPy loop), Jacobi (libcosim, FMU containers in parallel, an FMPy loop that
    // reads after doStep), Gauss-Seidel (either order, containers in sequence), and a delay the
    // controller is told. The cases' acceptance of issue 9, on the plant's own trajectory.
    let cases = [
        ("180", JointKind::Revolute, 0.0, 180.0),
        ("120", JointKind::Revolute, 0.0, 120.0),
        ("roll -20 / pitch 60", JointKind::Spherical, -20.0, 60.0),
    ];
    for (name, joint, roll, pitch) in cases {
        for timing in [
            Timing::Feedthrough,
            Timing::Jacobi,
            Timing::GaussSeidel,
            Timing::KnownDelay,
        ] {
            let mut pp = PlantParams::harpoon_v2();
            pp.joint_type = joint;
            let mut cp = ControllerParams {
                roll_d: roll * DEG,
                pitch_d: pitch * DEG,
                ..ControllerParams::default()
            };
            cp.model.joint_type = joint;
            let run = simulate_timed(pp, cp.clone(), Sensor::default(), timing, 1.0, false);
            let settle = run.max_err_from(0.5);
            println!(
                "{name:>19} {timing:?}: fired {:?} s at {:.2} deg, gear hit {}, error from 0.5 s \
                 {:.2} deg, max |omega_cmd| {:.1} rad/s, max angle(Gamma, R) when applied \
                 {:.2} deg, min eq. 4 margin {:.3e}, delay known at {:?} s ({:.3} s)",
                run.t_fire,
                run.err_at_fire / DEG,
                run.hit,
                settle / DEG,
                run.max_cmd,
                run.max_ref_angle_applied / DEG,
                run.min_mv_margin,
                run.delay_known_at,
                run.delay_used
            );
            let bound = cp.gov_rate_margin * cp.omega_max;
            assert!(run.max_cmd <= bound + 1e-9, "{name} {timing:?}: command");
            assert!(
                run.max_ref_angle_applied <= cp.gov_theta_max + 1e-9,
                "{name} {timing:?}: angle(Gamma, R) {} deg",
                run.max_ref_angle_applied / DEG
            );
            assert!(run.min_mv_margin >= 0.0, "{name} {timing:?}: eq. 4");
            if name == "180" {
                let t_fire = run.t_fire.expect("the 180 deg flip fires");
                assert!(t_fire <= 0.30 + 1e-9, "{timing:?}: fired at {t_fire} s");
                assert!(run.err_at_fire <= 3.0 * DEG, "{timing:?}: error at fire");
                assert!(run.hit, "{timing:?}: gear missed");
                assert!(settle <= 5.0 * DEG, "{timing:?}: {} deg", settle / DEG);
            } else {
                assert!(
                    settle <= 3.0 * DEG,
                    "{name} {timing:?}: {} deg",
                    settle / DEG
                );
            }
            // Told "0 or 1 step", the controller finds which while the body swings (revolute:
            // the model's body rate is exact enough to tell them apart by 50 ms); it never
            // takes the wrong one. The spherical model is too coarse to decide (residual ratio
            // about 0.3): the constraints then keep holding for both.
            if matches!(timing, Timing::Jacobi | Timing::GaussSeidel) {
                let want = timing.actual() as f64 * cp.h;
                if let Some(at) = run.delay_known_at {
                    assert!((run.delay_used - want).abs() < 1e-12, "{name} {timing:?}");
                    assert!(at <= 0.1, "{name} {timing:?}: identified at {at} s");
                }
                if joint == JointKind::Revolute {
                    assert!(run.delay_known_at.is_some(), "{name} {timing:?}");
                }
            }
        }
    }
}

/// `command_delay` is the loop delay moved to the robot's side: a plant that applies each
/// command a sample after it was read, the controller told so by `command_delay = h` at
/// feedthrough timing, flies bit for bit as with the same delay told as the loop delay (the
/// outputs differ only in the loop delay they report). (On harpoon-v2 with the default gains the
/// untold loop happens to fire earlier, 0.215 s against 0.235 s; the tuner chooses per robot,
/// `bench/src/fit/tune.rs`.)
#[test]
fn a_command_delay_flies_as_the_same_loop_delay() {
    let cp = flip(180.0);
    let pp = PlantParams::harpoon_v2();
    let loop_told = simulate_timed(
        pp.clone(),
        cp.clone(),
        Sensor::default(),
        Timing::KnownDelay,
        0.6,
        false,
    );
    let told = ControllerParams {
        command_delay: cp.h,
        ..cp.clone()
    };
    let link_told = simulate_timed(
        pp.clone(),
        told,
        Sensor::default(),
        Timing::LinkDelay,
        0.6,
        false,
    );
    let untold = simulate_timed(pp, cp, Sensor::default(), Timing::LinkDelay, 0.6, false);
    assert_eq!(loop_told.outputs.len(), link_told.outputs.len());
    for (k, (a, b)) in loop_told.outputs.iter().zip(&link_told.outputs).enumerate() {
        assert_eq!(b.delay, 0.0);
        assert_eq!(
            &ControllerOutput { delay: 0.0, ..*a },
            b,
            "sample {k}: the command delay differs from the same loop delay"
        );
    }
    println!(
        "5 ms link delay: told as command_delay, fires at {:?} s with {:.2} deg; untold at {:?} \
         s with {:.2} deg",
        link_told.t_fire,
        link_told.err_at_fire / DEG,
        untold.t_fire,
        untold.err_at_fire / DEG
    );
    assert!(link_told.t_fire.is_some() && link_told.err_at_fire <= 3.0 * DEG);
    assert!(untold.t_fire.is_some());
}

/// With the loop delay known, the trigger decides on the state when the command (and the fire)
/// applies, not on the older measurement: told one sample, the flip fires at a sample whose
/// measured attitude is still outside `fire_angle` (the rule before fired a sample later), and
/// the true error when the gear leaves is within it.
#[test]
fn a_known_delay_fires_on_the_predicted_state() {
    let cp = flip(180.0);
    let run = simulate_timed(
        PlantParams::harpoon_v2(),
        cp.clone(),
        Sensor::default(),
        Timing::KnownDelay,
        0.6,
        false,
    );
    let t_fire = run.t_fire.expect("fires");
    let k = run.outputs.iter().position(|o| o.fire).unwrap();
    let out = &run.outputs[k];
    let r_d = cp.desired();
    // The fresh sample's measurement is the plant's attitude at that sample (no noise).
    let (t_k, measured_err) = run.errors[k];
    println!(
        "known 5 ms delay: fire latched at {t_k:.3} s, predicted error {:.2} deg, measured {:.2} \
         deg; applied at {t_fire:.3} s with {:.2} deg",
        out.theta_err / DEG,
        measured_err / DEG,
        run.err_at_fire / DEG
    );
    assert!(out.delay_known && out.theta_err <= cp.fire_angle);
    assert!((r_d.angle_to(&out.attitude) - out.theta_err).abs() < 1e-9);
    assert!(
        measured_err > cp.fire_angle,
        "the measurement was within too: {} deg",
        measured_err / DEG
    );
    assert!(run.err_at_fire <= cp.fire_angle + 0.5 * DEG);
    assert!(run.hit, "gear missed");
}

/// The rate observer (`rate_gain` < 1) filters the motion capture's noise. The rate the control
/// law acts on at a fresh sample without delay is the differenced one, the mean over the last
/// 5 ms: it lags the plant's by up to 4 rad/s through the swing (1.55 rad/s RMS over the flip
/// differenced, 1.66 at `rate_gain = 0.6`, whose increments are the model's). Its noise part is
/// what 0.1 deg per axis adds to that RMS (`sqrt(noisy^2 - clean^2)`, the two independent): 0.76
/// rad/s differenced, 0.34 at `rate_gain = 0.6`, 0.20 at 0.4 (0.33 and 0.16 before the observer
/// took each difference to its midpoint). Each flip still fires within 3 deg. At 1 (the
/// default) the rate is the differenced one bit for bit (every other test).
#[test]
fn the_rate_observer_filters_the_noise() {
    let run = |rate_gain: f64, noise: f64| {
        let cp = ControllerParams {
            rate_gain,
            ..flip(180.0)
        };
        let sensor = Sensor {
            noise,
            seed: 7,
            ..Sensor::default()
        };
        simulate(PlantParams::harpoon_v2(), cp, sensor, 0.6, false)
    };
    // From the second sample (the first has no rate); feedthrough: the state acted on is the
    // sample's own.
    let rms = |r: &Run| {
        let n = r.outputs.len() - 1;
        let sum: f64 = (1..=n)
            .map(|k| (r.outputs[k].omega_m - r.rates[k]).norm_squared())
            .sum();
        (sum / n as f64).sqrt()
    };
    let noise_part = |gain: f64| {
        let (clean, noisy) = (run(gain, 0.0), run(gain, 0.1 * DEG));
        let (c, n) = (rms(&clean), rms(&noisy));
        println!(
            "rate_gain {gain}: rate error RMS {n:.3} rad/s with noise, {c:.3} without; fired \
             at {:?} s with {:.2} deg",
            noisy.t_fire,
            noisy.err_at_fire / DEG
        );
        assert!(noisy.t_fire.is_some() && noisy.err_at_fire <= 3.0 * DEG);
        (n * n - c * c).max(0.0).sqrt()
    };
    let raw = noise_part(1.0);
    for gain in [0.6, 0.4] {
        let filtered = noise_part(gain);
        assert!(
            filtered < 0.6 * raw,
            "rate_gain {gain}: {filtered} vs {raw} rad/s"
        );
    }
}

#[test]
fn a_repeated_attitude_is_no_new_sample() {
    // A stream whose attitude changes every 10 ms while the controller samples every 5 ms:
    // every other attitude repeats the last one (a plant stepped at twice the controller's
    // interval). At a distinct attitude the rate divides by the 10 ms that passed; at a repeat
    // it is held (never 0) and the attitude acted on is the held one dead-reckoned 5 ms on.
    let mut ctl = Controller::new(flip(180.0)).unwrap();
    let w = Vector3::new(0.0, 2.0, 0.0);
    for k in 0..8 {
        let taken = So3::exp(&((k / 2) as f64 * 0.010 * w));
        let out = ctl
            .step(&Measurement::attitude(*taken.matrix(), k as f64 * 0.005))
            .unwrap();
        if k == 0 {
            assert_eq!(out.omega_m, Vector3::zeros(), "released at rest");
        } else if k % 2 == 0 {
            assert!(
                (out.omega_m - w).norm() < 1e-9,
                "k = {k}: {:?}",
                out.omega_m
            );
            assert!(out.attitude.angle_to(&taken) < 1e-12, "k = {k}");
        } else if k > 1 {
            // (k = 1 repeats the release at rest: its held rate is 0, rightly.)
            assert!(out.omega_m.norm() > 1.0, "k = {k}: {:?}", out.omega_m);
            let advanced = taken.angle_to(&out.attitude);
            assert!(
                advanced > 0.0 && advanced < 0.05,
                "k = {k}: advanced {advanced} rad"
            );
        }
    }
}

#[test]
fn a_repeated_attitude_checks_eq4_at_the_predicted_rate_only() {
    // The stream of `a_repeated_attitude_is_no_new_sample`, with a robot that applies each
    // command 5 ms after it is read (`command_delay`), so every sample is predicted. At a
    // distinct attitude eq. 4 holds for the predicted rate and for the measured one (the
    // reported margin is the smaller); at a repeat its held rate is the last difference's, the
    // rate at no instant the command may apply, and eq. 4 holds for the predicted rate alone
    // (a held frame's stale rate once braked a swing to a stop 34 deg short of the goal).
    let cp = ControllerParams {
        command_delay: 0.005,
        ..flip(180.0)
    };
    let mut ctl = Controller::new(cp.clone()).unwrap();
    let w = Vector3::new(8.0, -40.0, 8.0);
    // (Off the principal axes and fast: the held rate's eq. 4 margin differs from the predicted one.)
    let j_b = ctl.joint_model().geometry().j_b;
    let h_mv = cp.gov_mv_factor * cp.h;
    let margin = |rate: &Vector3<f64>, u: &Vector3<f64>| {
        existence_margin(&j_b, h_mv, &(j_b * (rate + cp.h * u)))
    };
    let scale = 4.0 * (0.5 * j_b.trace() * Matrix3::identity() - j_b).norm_squared();
    let mut stale_would_bind = 0;
    for k in 2..12 {
        let taken = So3::exp(&((k / 2) as f64 * 0.010 * w));
        let out = ctl
            .step(&Measurement::attitude(*taken.matrix(), k as f64 * 0.005))
            .unwrap();
        let reported = out.governor.prediction.mv_margin;
        let predicted = margin(&out.omega_m, &out.u);
        if k == 2 {
            // The first sample: the release at rest, no difference yet.
            continue;
        }
        // The measured rate: the difference over the 10 ms between distinct attitudes.
        let measured = margin(&w, &out.u);
        if k % 2 == 0 {
            let both = predicted.min(measured);
            assert!(
                (reported - both).abs() <= 1e-12 * scale,
                "k = {k}: reported {reported:e}, predicted {predicted:e}, measured {measured:e}"
            );
        } else {
            assert!(
                (reported - predicted).abs() <= 1e-12 * scale,
                "k = {k}: reported {reported:e}, predicted {predicted:e}"
            );
            // (k = 3 repeats the release at rest: its held rate is 0.)
            if k > 3 {
                stale_would_bind += usize::from(measured < predicted - 1e-9 * scale);
            }
        }
    }
    // The test can tell the two rules apart: at some repeat the held rate's margin was the
    // smaller one.
    assert!(stale_would_bind > 0);
}

#[test]
fn a_plant_stepped_every_other_sample_still_flies() {
    // The controller at 5 ms on a plant whose attitude is refreshed every 10 ms (a multirate
    // master): each attitude is used once, with its own time.
    let cp = flip(180.0);
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    let mut ctl = Controller::new(cp.clone()).unwrap();
    let mut r = *plant.r_body().matrix();
    let (mut t_fire, mut err_fire) = (None, 0.0);
    let mut errors = Vec::new();
    for k in 0..200 {
        let t = k as f64 * cp.h;
        if k % 2 == 0 {
            r = *plant.r_body().matrix();
        }
        let out = ctl.step(&Measurement::attitude(r, t)).unwrap();
        assert_governor_choice_admissible(&ctl, &r, &out, t);
        if k > 0 {
            assert!(out.omega_m.norm() > 0.0, "k = {k}: zero rate");
        }
        if out.fire && t_fire.is_none() {
            t_fire = Some(t);
            err_fire = ctl.desired().angle_to(plant.r_body());
            plant.fire();
        }
        errors.push((t, ctl.desired().angle_to(plant.r_body())));
        plant.set_command(out.omega_cmd);
        plant.do_step(cp.h).unwrap();
    }
    let settle = errors
        .iter()
        .filter(|(t, _)| *t >= 0.5)
        .map(|(_, e)| *e)
        .fold(0.0, f64::max);
    let o = plant.outputs();
    println!(
        "attitude every 10 ms: fired at {t_fire:?} s, error {:.2} deg, gear hit {}, error from \
         0.5 s {:.2} deg",
        err_fire / DEG,
        o.gear_hit,
        settle / DEG
    );
    assert!(t_fire.is_some_and(|t| t <= 0.35), "{t_fire:?}");
    assert!(err_fire <= 5.0 * DEG && o.gear_hit && settle <= 5.0 * DEG);
}

/// What a closed loop with lost frames measured.
#[derive(Debug)]
struct LossRun {
    t_fire: Option<f64>,
    err_at_fire: f64,
    /// Largest `|theta_motion - theta_plant|` at the sample instants up to 0.15 s, the swing
    /// before the joint spins up past 60 rad/s (rad).
    joint_err_swing: f64,
    /// The same up to the fire (rad).
    joint_err: f64,
    lost: usize,
}

/// The paced HIL loop's feedthrough master on the library plant (nominal model, no noise):
/// at every received frame the attitude is set and the command read at once (loop delay 0)
/// and applied; a lost frame is no communication point, so the plant keeps the last command for
/// one more sample while the controller either coasts (`coast`) or, as before
/// [`Controller::coast`], takes a sample from the held attitude told "0 or 1 step" whose command
/// nobody applies. Frames are lost with probability `loss`, never the release frame.
fn fly_with_lost_frames(loss: f64, coast: bool, seed: u64) -> LossRun {
    let cp = flip(180.0);
    let h = cp.h;
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    let mut ctl = Controller::new(cp.clone()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut held = *plant.r_body().matrix();
    let mut run = LossRun {
        t_fire: None,
        err_at_fire: 0.0,
        joint_err_swing: 0.0,
        joint_err: 0.0,
        lost: 0,
    };
    for k in 0..120 {
        let t = k as f64 * h;
        // The motion estimate before a sample is the controller's model of the joint at `t`.
        let err = (ctl.state().motion.theta - plant.theta()).abs();
        run.joint_err = run.joint_err.max(err);
        if t <= 0.15 + 1e-9 {
            run.joint_err_swing = run.joint_err_swing.max(err);
        }
        let lost = k > 0 && rng.gen::<f64>() < loss;
        if lost {
            run.lost += 1;
            let before = *ctl.output();
            if coast {
                let samples = ctl.state().samples;
                assert_eq!(
                    ctl.coast(t).unwrap(),
                    before,
                    "t = {t}: the output in force"
                );
                assert_eq!(ctl.output(), &before);
                assert_eq!(ctl.state().samples, samples + 1);
            } else {
                ctl.step(&Measurement {
                    delay: h,
                    delay_min: 0.0,
                    ..Measurement::attitude(held, t)
                })
                .unwrap();
            }
        } else {
            held = *plant.r_body().matrix();
            let out = ctl.step(&Measurement::attitude(held, t)).unwrap();
            assert_governor_choice_admissible(&ctl, &held, &out, t);
            if out.fire {
                run.t_fire = Some(t);
                run.err_at_fire = ctl.desired().angle_to(plant.r_body());
                return run;
            }
            plant.set_command(out.omega_cmd);
        }
        plant.do_step(h).unwrap();
    }
    run
}

#[test]
fn lost_frames_coast_and_the_joint_estimate_stays_with_the_plant() {
    // Without loss the motion estimate dead-reckons exactly the commands the plant applied; its
    // distance from the plant's joint is the nominal model's own error (the controller's
    // zero-momentum motion model against the LGVI plant): measured 0.036 rad through the swing,
    // 0.20 rad by the fire after two turns at up to 130 rad/s. A coasting controller also
    // dead-reckons exactly the commands applied (the held one over a lost frame), so its error
    // is that same model error along a slightly different trajectory (fires 20 ms apart): bounded
    // by the lossless figures times 1.25 through the swing and 1.5 up to the fire, where the
    // drift of the spin-up depends on the trajectory (measured at most 1.05 and 1.31 times).
    // Taking the held sample instead dead-reckons a command the plant never got at every lost
    // frame (measured up to 0.58 rad through the swing). No noise: the trigger's 3 deg is on
    // the true attitude.
    let clean = fly_with_lost_frames(0.0, true, 0);
    println!("no loss: {clean:?}");
    assert_eq!(clean.lost, 0);
    let (swing_bound, bound) = (1.25 * clean.joint_err_swing, 1.5 * clean.joint_err);
    let mut deciding_worst: f64 = 0.0;
    for loss in [0.1, 0.3] {
        for seed in 1..=6 {
            let coasting = fly_with_lost_frames(loss, true, seed);
            let deciding = fly_with_lost_frames(loss, false, seed);
            println!(
                "{loss} loss, seed {seed}: coasting {coasting:?}; taking the held sample \
                 {deciding:?}"
            );
            assert!(coasting.lost > 0, "{loss}, seed {seed}: no frame lost");
            assert!(
                coasting.joint_err_swing <= swing_bound && coasting.joint_err <= bound,
                "{loss}, seed {seed}: joint estimate {} / {} rad off (bounds {swing_bound} / \
                 {bound} rad)",
                coasting.joint_err_swing,
                coasting.joint_err
            );
            assert!(
                coasting.t_fire.is_some() && coasting.err_at_fire <= 3.0 * DEG,
                "{loss}, seed {seed}: {coasting:?}"
            );
            deciding_worst = deciding_worst.max(deciding.joint_err_swing);
        }
    }
    // The measure sees the problem coasting solves.
    assert!(
        deciding_worst > 4.0 * swing_bound,
        "taking the held sample: {deciding_worst} rad"
    );
}

/// The nominal flip in the paced HIL loop with lost frames held (the slot's command computed
/// from the repeated attitude and applied): at each fresh sample that follows a lost one, the
/// error of the rate estimate (`ControllerState::w_last`, taken at the instant it belongs to,
/// the lost sample's) against the plant's rate then, largest and RMS, with `rate_gain` as given.
fn rate_error_after_lost_frames(rate_gain: f64, lost: &[usize]) -> (f64, f64) {
    let cp = ControllerParams {
        rate_gain,
        ..flip(180.0)
    };
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    let mut ctl = Controller::new(cp.clone()).unwrap();
    let mut held = *plant.r_body().matrix();
    let mut rates = Vec::new();
    let (mut worst, mut sum, mut n) = (0.0f64, 0.0, 0);
    for k in 0..40 {
        let t = k as f64 * cp.h;
        rates.push(Vector3::from(plant.outputs().omega_b));
        let lost_now = lost.contains(&k);
        if !lost_now {
            held = *plant.r_body().matrix();
        }
        let out = ctl.step(&Measurement::attitude(held, t)).unwrap();
        if !lost_now && k > 0 && lost.contains(&(k - 1)) {
            let s = ctl.state();
            assert!((s.t_w_last - (t - cp.h)).abs() < 1e-12, "midpoint of 10 ms");
            let e = (s.w_last - rates[k - 1]).norm();
            worst = worst.max(e);
            sum += e * e;
            n += 1;
        }
        plant.set_command(out.omega_cmd);
        plant.do_step(cp.h).unwrap();
    }
    (worst, (sum / n as f64).sqrt())
}

#[test]
fn after_a_lost_frame_the_observer_takes_the_difference_to_its_midpoint() {
    // Frames lost one at a time through the first swing (the body rate peaks near 38 rad/s at
    // 0.08 s): the difference after each spans 10 ms and is the mean rate over it, which near
    // the peak lies rad/s below the rate at its midpoint. The observer (`rate_gain` < 1, here
    // all but 1 so that only the midpoint correction differs from the raw difference) moves it
    // there by the model (exact here, the nominal robot).
    let lost = [9, 12, 14, 16, 18, 20, 22, 26];
    let (raw_worst, raw_rms) = rate_error_after_lost_frames(1.0, &lost);
    let (obs_worst, obs_rms) = rate_error_after_lost_frames(1.0 - 1e-9, &lost);
    println!(
        "rate at the lost sample, estimated from the 10 ms difference after it: differenced \
         {raw_worst:.3} rad/s worst, {raw_rms:.3} RMS; taken to the midpoint {obs_worst:.3} / \
         {obs_rms:.3}"
    );
    assert!(obs_rms < 0.5 * raw_rms && obs_worst < 0.5 * raw_worst);
}
