//! The controller tuner (`harpoon_bench::fit::tune`) on issue 13's perturbed robot and on the
//! nominal one: the tuned parameters against the controller's defaults and against the
//! defaults with the exact model, each flown on 20 seeds the tuner never saw, in the conditions
//! of a HIL flight (5 ms command delay, 0.1 deg attitude noise per axis, 10 % of the
//! motion-capture frames lost and their slots held, 200 Hz, the controller FMU's timing in the
//! bench's paced loop).
//!
//! `cargo test --release -p harpoon-bench --test tune -- --nocapture` prints the numbers.

use harpoon_bench::fit::tune::{self, FlightOutcome, Gains, TuneConditions, Tuning};
use harpoon_control::ControllerParams;
use harpoon_dynamics::PlantParams;

const DEG: f64 = std::f64::consts::PI / 180.0;
/// The acceptance's limits (issue 13).
const T_FIRE_MAX: f64 = 0.25;
const ERROR_MAX: f64 = 3.0 * DEG;
const DELAY: f64 = 0.005;
/// Seeds the tuner does not fly (its own are `TuneConditions::default().seeds`, 0 to 7).
const HELD_OUT: std::ops::Range<u64> = 1000..1020;

/// Issue 13's perturbed robot: all body inertias x1.3, `m_app` x0.8, `servo_kv` x2.
fn perturbed() -> PlantParams {
    let mut p = PlantParams::harpoon_v2();
    for j in &mut p.j_body {
        *j *= 1.3;
    }
    p.m_app *= 0.8;
    p.servo_kv *= 2.0;
    p
}

/// The held-out flights of `params` (with the FMU's `loop_delay`) on `truth`.
fn held_out(truth: &PlantParams, params: &ControllerParams, loop_delay: i32) -> Vec<FlightOutcome> {
    held_out_in(&TuneConditions::default(), truth, params, loop_delay)
}

/// [`held_out`] in `conditions`.
fn held_out_in(
    conditions: &TuneConditions,
    truth: &PlantParams,
    params: &ControllerParams,
    loop_delay: i32,
) -> Vec<FlightOutcome> {
    for seed in HELD_OUT {
        assert!(
            !conditions.seeds.contains(&seed),
            "seed {seed} is the tuner's"
        );
    }
    HELD_OUT
        .map(|seed| tune::fly(truth, params, loop_delay, &conditions.flight(DELAY), seed).unwrap())
        .collect()
}

/// What the flights measured.
struct Summary {
    /// Latest fire (s); infinite if a flight did not fire.
    worst: f64,
    median: f64,
    /// Largest true error at fire (rad) over the flights that fired.
    worst_error: f64,
    not_fired: usize,
    /// Flights within the acceptance: fired by 0.25 s with a true error of at most 3 deg.
    accepted: usize,
}

fn summarise(label: &str, flights: &[FlightOutcome]) -> Summary {
    let mut t: Vec<f64> = flights
        .iter()
        .map(|o| o.t_fire.unwrap_or(f64::INFINITY))
        .collect();
    t.sort_by(f64::total_cmp);
    let s = Summary {
        worst: *t.last().unwrap(),
        median: t[t.len() / 2],
        worst_error: flights
            .iter()
            .filter(|o| o.t_fire.is_some())
            .map(|o| o.error_at_fire)
            .fold(0.0, f64::max),
        not_fired: flights.iter().filter(|o| o.t_fire.is_none()).count(),
        accepted: flights
            .iter()
            .filter(|o| {
                o.t_fire.is_some_and(|t| t <= T_FIRE_MAX + 1e-9) && o.error_at_fire <= ERROR_MAX
            })
            .count(),
    };
    let each: Vec<String> = flights
        .iter()
        .map(|o| match o.t_fire {
            Some(t) => format!("{t:.3}/{:.1}", o.error_at_fire / DEG),
            None => "none".into(),
        })
        .collect();
    println!(
        "{label}: t_fire worst {:.3} s, median {:.3} s, worst true error {:.2} deg, {} not \
         fired, {} of {} within 0.25 s and 3 deg, {} infeasible samples\n  t_fire/error: {}",
        s.worst,
        s.median,
        s.worst_error / DEG,
        s.not_fired,
        s.accepted,
        flights.len(),
        flights.iter().map(|o| o.infeasible).sum::<usize>(),
        each.join(" ")
    );
    s
}

/// The tuning of the perturbed robot, made once for the tests that share it.
fn perturbed_tuning() -> &'static Tuning {
    static TUNING: std::sync::OnceLock<Tuning> = std::sync::OnceLock::new();
    TUNING.get_or_init(|| tuned(&perturbed()))
}

fn tuned(plant: &PlantParams) -> Tuning {
    let t = tune::tune(plant, DELAY, &TuneConditions::default()).unwrap();
    println!(
        "tuned in {:.2} s: {} candidates, {} flights ({} per candidate)\n  {:?}\n  tuned: {}\n  \
         defaults: {}\n  default gains, fitted model: {}\n{}",
        t.elapsed.as_secs_f64(),
        t.candidates,
        t.flights,
        t.flights_per_candidate,
        t.gains,
        t.tuned,
        t.defaults,
        t.default_gains,
        tune::start_toml(&t)
    );
    t
}

/// The three controllers on `truth`'s held-out flights: tuned, defaults, default gains with
/// the exact model.
fn compare(truth: &PlantParams, t: &Tuning) -> [Summary; 3] {
    let defaults = ControllerParams::default();
    let model_only = Gains::defaults().apply(&defaults, truth);
    [
        summarise("tuned", &held_out(truth, &t.params, t.gains.loop_delay)),
        summarise("defaults", &held_out(truth, &defaults, -1)),
        summarise("defaults + exact model", &held_out(truth, &model_only, -1)),
    ]
}

#[test]
fn the_tuned_controller_flies_the_perturbed_robot_faster_and_within_3_deg() {
    let t = perturbed_tuning();
    assert!(t.tuned.worst_t_fire.is_finite() && t.tuned.failures == 0);
    let [tuned, defaults, model_only] = compare(&perturbed(), t);
    // Every held-out flight fires, within 3 deg; the worst case is earlier than either
    // default's (which miss the error limit or do not fire at all in some flights).
    assert_eq!(tuned.not_fired, 0);
    assert!(
        tuned.worst_error <= ERROR_MAX,
        "{} deg",
        tuned.worst_error / DEG
    );
    for other in [&defaults, &model_only] {
        let other_worst = if other.worst_error <= ERROR_MAX {
            other.worst
        } else {
            f64::INFINITY
        };
        assert!(
            tuned.worst < other_worst,
            "{} vs {}",
            tuned.worst,
            other_worst
        );
    }
}

/// Issue 13's acceptance in the library simulation: "the controller with the fitted model_*
/// flies the perturbed robot with t_fire <= 0.25 s and error at fire <= 3 deg", on 20 held-out
/// flights with a 5 ms delay, 0.1 deg noise and 10 % of the frames lost (their slots held, each
/// held command sent half a period late as the HIL session does). Measured: 20 of 20 by 0.25 s
/// within 3 deg, median 0.235 s, worst 0.240 s (18 of 20 and 0.270 s before the rate observer
/// took a difference to its midpoint, 16 of 20 and 0.285 s while eq. 4 was checked at a held
/// frame's stale rate); the defaults: none, median 0.470 s. Over 200 seeds (4000 to 4199) the
/// tuned controller fires 186 by 0.25 s, the others by 0.285 s.
#[test]
fn acceptance_the_tuned_controller_fires_by_a_quarter_second_within_3_deg() {
    let t = perturbed_tuning();
    let [tuned, defaults, _] = compare(&perturbed(), t);
    assert_eq!(tuned.accepted, HELD_OUT.count(), "worst {}", tuned.worst);
    assert!(tuned.worst_error <= ERROR_MAX);
    assert_eq!(defaults.accepted, 0);
}

/// What made the late flights late was the lost frames: the same tuned controller in the same
/// held-out flights with no frame lost fires every one by 0.25 s within 3 deg (measured: 20 of
/// 20, worst 0.235 s; 200 of 200 over seeds 4000 to 4199, 186 of those with 10 % of the frames
/// lost and held). The loss that mattered most was one frame at the swing's peak rate, 80 ms
/// in: the 10 ms difference after it, the mean rate over the peak, read the rate 2.5 rad/s low
/// until the observer took it to its midpoint (`harpoon_control::ControllerParams::rate_gain`).
#[test]
fn without_lost_frames_the_tuned_controller_fires_every_flight_by_a_quarter_second() {
    let t = perturbed_tuning();
    let lossless = TuneConditions {
        frame_loss: 0.0,
        ..TuneConditions::default()
    };
    let flights = held_out_in(&lossless, &perturbed(), &t.params, t.gains.loop_delay);
    let s = summarise("tuned, no frame lost", &flights);
    assert_eq!(s.accepted, HELD_OUT.count(), "worst {}", s.worst);
}

#[test]
fn on_the_nominal_robot_the_tuner_is_no_worse_than_the_defaults() {
    let nominal = PlantParams::harpoon_v2();
    let t = tuned(&nominal);
    let [tuned, defaults, _] = compare(&nominal, &t);
    assert_eq!(tuned.not_fired, 0);
    assert!(
        tuned.worst_error <= ERROR_MAX,
        "{} deg",
        tuned.worst_error / DEG
    );
    let defaults_worst = if defaults.worst_error <= ERROR_MAX {
        defaults.worst
    } else {
        f64::INFINITY
    };
    assert!(
        tuned.worst <= defaults_worst + 1e-9,
        "{} vs {defaults_worst}",
        tuned.worst
    );
}

#[test]
fn the_start_lines_are_toml_with_the_controller_fmu_names() {
    let t = perturbed_tuning();
    let text = tune::start_toml(t);
    let doc: toml::Table = toml::from_str(&text).unwrap();
    let start = doc["unit"]["start"].as_table().unwrap();
    let real = |k: &str| start[k].as_float().unwrap();
    assert_eq!(real("rho"), t.gains.rho);
    assert_eq!(real("K_R_y"), t.gains.k_r[1]);
    assert_eq!(real("K_omega"), t.gains.k_omega);
    assert_eq!(real("gov_theta_max"), t.gains.gov_theta_max);
    assert_eq!(real("fire_angle"), t.gains.fire_angle);
    assert_eq!(start["servo_lead"].as_bool(), Some(t.gains.servo_lead));
    assert_eq!(real("rate_gain"), t.gains.rate_gain);
    assert_eq!(real("command_delay"), t.gains.command_delay);
    assert_eq!(
        start["loop_delay"].as_integer(),
        Some(i64::from(t.gains.loop_delay))
    );
    let p = perturbed();
    assert_eq!(real("model_J_body_yy"), p.j_body[1]);
    assert_eq!(real("model_m_app"), p.m_app);
    assert_eq!(real("model_servo_kv"), p.servo_kv);
    assert!(
        !start.contains_key("model_m_body"),
        "unchanged from harpoon-v2"
    );
    // Bad conditions are refused with the reason.
    let bad = TuneConditions {
        threads: 3,
        ..TuneConditions::default()
    };
    let e = tune::tune(&perturbed(), DELAY, &bad).unwrap_err();
    assert!(e.to_string().contains("threads"), "{e}");
}
