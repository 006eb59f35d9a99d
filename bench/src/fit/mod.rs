//! Calibration of the robot from its flights (issue 13): the plant's parameters estimated by
//! nonlinear least squares on the LGVI model, replaying the logged commands ([`replay()`]), with
//! their standard errors, 95 % intervals and correlations.
//!
//! The unknowns are the free plant parameters (as the plant FMU names them; scale parameters
//! fitted as `ln(value / nominal)`, so they stay positive and their intervals are the
//! asymmetric ones a ratio has), the command-to-motion delay `delay_ms`, and per flight three
//! nuisance parameters: the release attitude's small rotation from the first measured pose
//! (which carries the motion capture's noise); a HIL flight whose joint angles carry the
//! robot's own time stamps ([`Flight::theta_stamped`]) adds a fourth, the correction of the
//! clock offset that put those stamps on the HIL axis (estimated from receive times, it keeps
//! their latency: tens of µs, a fraction of a degree of joint angle at full rate). The residuals are the attitude errors
//! `vee(log(R_sim^T R_meas))` at every pose and the joint-angle errors at every status, each
//! group scaled by its own noise level, estimated from the data: a first fit with nominal
//! scales, then the scales from that fit's residual RMS (the joint angle's no finer than
//! [`THETA_SIGMA_MIN`]), widened by the residuals' autocorrelation (a model error that runs
//! along the flight is not independent noise), then the final fit. The covariance is
//! `s^2 (J^T J)^-1` with `s^2` the residual variance per degree of freedom.
//!
//! What attitude data can tell apart (with zero angular momentum the body turns against the
//! joint by a ratio of mass properties, and the servo sets how fast the joint follows its
//! command): the body inertia about the joint axis relative to the appendage's, the
//! appendage's mass (through the coupling term that varies with the joint angle), the servo
//! gain `servo_kv` and the delay. A common scale of every inertia and mass cannot be seen at
//! all (nothing external acts on the attitude); the estimate's correlation matrix shows what
//! else is confounded in a given flight.

pub mod lm;
pub mod logs;
pub mod output;
pub mod replay;
pub mod tune;

use harpoon_dynamics::{PlantParams, So3};
use lm::{LmError, LmSolution};
use nalgebra::{DVector, Vector3};
pub use replay::{replay, replay_shifted, Flight, Replayed};
use serde::Serialize;

/// The smallest joint-angle noise a fit assumes (rad): a 12-bit encoder's quantization,
/// `(2 pi / 4096) / sqrt(12)` = 0.025 deg. Joint angles reported more finely (an emulator's are
/// exact) are still compared no finer, since the replay's own discretization (the LGVI at
/// `h_max` on a different partition of the flight than the robot's) is of that order; weighing
/// them by their digits would make the intervals claim what the model cannot hold.
pub const THETA_SIGMA_MIN: f64 = 2.0 * std::f64::consts::PI / 4096.0 / 3.464_101_615_137_754_6;

/// How far (a factor) a short window of the continuation may move a parameter from its
/// nominal value before the next window restarts it there ([`fit`]).
const WANDERED: f64 = 20.0;

/// The same for a joint-angle clock correction (ms): more than a few times the latency it
/// corrects.
const WANDERED_CLOCK_MS: f64 = 2.0;

/// The delay's name among the free parameters (ms; 0 nominal).
pub const DELAY: &str = "delay_ms";

/// Parameters `fit` can free by default: identifiable from attitude and joint-angle data.
pub const DEFAULT_FREE: [&str; 4] = ["J_body_yy", "m_app", "servo_kv", DELAY];

/// Plant parameters a fit can free (the plant FMU's names, as [`PlantParams::named_mut`]
/// reaches them): the mass properties and the servo.
const FITTABLE: [&str; 10] = [
    "m_body",
    "m_app",
    "J_body_xx",
    "J_body_yy",
    "J_body_zz",
    "J_app_xx",
    "J_app_yy",
    "J_app_zz",
    "servo_kv",
    "servo_tau_max",
];

/// The value of a fittable parameter.
fn value_of(p: &PlantParams, name: &str) -> f64 {
    p.clone().named_mut(name).map_or(f64::NAN, |v| *v)
}

/// The fittable parameters whose value in `plant` differs from `nominal`, in `FITTABLE`'s
/// order: what a fitted model changes (`model.toml`, the tuned controller's block).
pub fn changed_parameters(plant: &PlantParams, nominal: &PlantParams) -> Vec<(&'static str, f64)> {
    FITTABLE
        .iter()
        .filter_map(|name| {
            let v = value_of(plant, name);
            (v != value_of(nominal, name)).then_some((*name, v))
        })
        .collect()
}

/// The names `--free` accepts.
pub fn fittable_names() -> Vec<&'static str> {
    FITTABLE.iter().copied().chain([DELAY]).collect()
}

/// Why a fit could not be made.
#[derive(Debug, Clone, PartialEq)]
pub enum FitError {
    /// A free parameter that is not fittable.
    UnknownParameter(String),
    /// No flight, or a flight without enough samples.
    NoData(String),
    /// A flight shows no motion to learn from.
    NoMotion(String),
    /// The optimiser failed.
    Solver(LmError),
}

impl std::fmt::Display for FitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FitError::UnknownParameter(n) => write!(
                f,
                "cannot fit `{n}`: the parameters a fit can free are {}",
                fittable_names().join(", ")
            ),
            FitError::NoData(m) | FitError::NoMotion(m) => f.write_str(m),
            FitError::Solver(e) => write!(f, "the fit failed: {e}"),
        }
    }
}

impl std::error::Error for FitError {}

/// One parameter of the result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    /// The plant FMU's name (or `delay_ms`).
    pub name: String,
    /// Estimated value (if fixed: the nominal one, or the scaled one for a principal moment).
    pub estimate: f64,
    /// Standard error (0 if fixed).
    pub stderr: f64,
    /// 95 % interval.
    pub ci95: [f64; 2],
    /// The nominal value the fit started from.
    pub nominal: f64,
    /// Not estimated: held at its nominal value (a principal moment of a body with free
    /// moments: scaled with them, the body's shape held).
    pub fixed: bool,
}

/// A fit's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitResult {
    /// The free parameters, then the fixed fittable ones.
    pub parameters: Vec<Estimate>,
    /// Correlation matrix of the free parameters, in their order.
    pub correlation: Vec<Vec<f64>>,
    /// Attitude residual RMS after the fit (deg, per axis).
    pub residual_rms_deg: f64,
    /// The same with the nominal parameters (deg).
    pub nominal_rms_deg: f64,
    /// Joint-angle residual RMS after the fit (deg), if joint angles were measured.
    pub theta_rms_deg: Option<f64>,
    /// Samples used: poses, joint angles.
    pub samples: [usize; 2],
    /// Optimiser iterations (both passes).
    pub iterations: usize,
    /// The flights, by label.
    pub flights: Vec<String>,
    /// The fitted plant (free parameters at their estimates, principal moments raised where
    /// the triangle inequality needs it).
    #[serde(skip)]
    pub plant: PlantParams,
    /// The fitted delay (s).
    #[serde(skip)]
    pub delay: f64,
    /// The fitted release attitude of each flight.
    #[serde(skip)]
    pub releases: Vec<So3>,
    /// Per flight, the fitted correction of its joint angles' clock offset (ms; the replay
    /// samples the joint at the logged time plus this), `None` where it was not fitted.
    #[serde(skip)]
    pub clock_shifts_ms: Vec<Option<f64>>,
}

impl FitResult {
    /// The estimate of `name`.
    pub fn get(&self, name: &str) -> Option<&Estimate> {
        self.parameters.iter().find(|e| e.name == name)
    }
}

/// How a free parameter is carried in the optimiser's vector.
#[derive(Debug, Clone, Copy)]
enum Carrier {
    /// `ln(value / nominal)` of the plant parameter of this name.
    LogRatio(&'static str),
    /// The delay in ms.
    DelayMs,
}

struct Problem<'a> {
    flights: &'a [Flight],
    nominal: PlantParams,
    free: Vec<(String, Carrier, f64)>,
    /// First measured attitude of each flight.
    r0: Vec<So3>,
    /// Per flight, the index in the parameter vector of its joint-angle clock correction (ms).
    clock: Vec<Option<usize>>,
    /// Noise scales (rad): attitude, joint angle.
    sigma: [f64; 2],
    /// Only samples up to this time count (s).
    horizon: f64,
}

impl Problem<'_> {
    fn n_free(&self) -> usize {
        self.free.len()
    }

    /// Parameters and delay (s) of a point. A body with free principal moments keeps its
    /// shape: its fixed moments scale by the free ones' ratio to nominal (their geometric mean),
    /// since a planar flight does not see them and a body made heavier or lighter scales as a
    /// whole; holding them at nominal instead would leave a free moment that grows a body near
    /// the triangle inequality's edge (a lamina: `J_d` about that axis near 0, where the
    /// controller's eq. 4 check never holds and the fitted model never fires). Where free
    /// moments of one body disagree so much that the inequality still breaks, the largest of
    /// the other two is raised just enough.
    fn plant(&self, x: &DVector<f64>) -> (PlantParams, f64) {
        let mut p = self.nominal.clone();
        let mut delay = 0.0;
        for (i, (_, c, nominal)) in self.free.iter().enumerate() {
            match c {
                Carrier::LogRatio(name) => {
                    if let Some(v) = p.named_mut(name) {
                        *v = nominal * x[i].exp();
                    }
                }
                Carrier::DelayMs => delay = 1e-3 * x[i],
            }
        }
        let nominal = (self.nominal.j_body, self.nominal.j_app);
        for (name, j, j0) in [
            ("J_body_", &mut p.j_body, nominal.0),
            ("J_app_", &mut p.j_app, nominal.1),
        ] {
            let freed: [bool; 3] = ["xx", "yy", "zz"].map(|axis| {
                self.free
                    .iter()
                    .any(|(n, _, _)| n.strip_prefix(name) == Some(axis))
            });
            let free_ratios: Vec<f64> =
                (0..3).filter(|&k| freed[k]).map(|k| j[k] / j0[k]).collect();
            if !free_ratios.is_empty() && free_ratios.len() < 3 {
                let ratio = (free_ratios.iter().map(|r| r.ln()).sum::<f64>()
                    / free_ratios.len() as f64)
                    .exp();
                for k in (0..3).filter(|&k| !freed[k]) {
                    j[k] = j0[k] * ratio;
                }
            }
            for k in 0..3 {
                let (a, b) = ((k + 1) % 3, (k + 2) % 3);
                if freed[k] && j[a] + j[b] <= j[k] * (1.0 + 1e-9) {
                    let other = if j[a] >= j[b] { a } else { b };
                    let rest = j[3 - k - other];
                    j[other] = (j[k] - rest) * (1.0 + 1e-6);
                }
            }
        }
        (p, delay)
    }

    /// Weighted residuals; `None` if a replay fails (parameters the plant refuses).
    fn residuals(&self, x: &DVector<f64>) -> Option<DVector<f64>> {
        let (p, delay) = self.plant(x);
        let mut r = Vec::new();
        for (k, f) in self.flights.iter().enumerate() {
            let base = self.n_free() + 3 * k;
            let tilt = Vector3::new(x[base], x[base + 1], x[base + 2]);
            let r0 =
                So3::from_matrix(&(self.r0[k].matrix() * So3::exp(&tilt).matrix()), 1e-9).ok()?;
            let shift = self.clock[k].map_or(0.0, |i| 1e-3 * x[i]);
            let sim = replay_shifted(f, &p, &r0, delay, shift).ok()?;
            for ((t, meas), s) in f.poses.iter().zip(&sim.attitudes) {
                if *t > self.horizon {
                    break;
                }
                let e = So3::from_matrix(&(s.matrix().transpose() * meas), 1e-6)
                    .ok()?
                    .log();
                r.extend(e.iter().map(|v| v / self.sigma[0]));
            }
            for ((t, meas), s) in f.thetas.iter().zip(&sim.thetas) {
                if *t > self.horizon {
                    break;
                }
                r.push((meas - s) / self.sigma[1]);
            }
        }
        Some(DVector::from_vec(r))
    }

    /// RMS of the attitude and joint-angle residuals (rad, unweighted) at `x`.
    fn rms(&self, r: &DVector<f64>) -> (f64, Option<f64>) {
        let mut att = 0.0;
        let mut th = 0.0;
        let mut n_th = 0;
        let mut at = 0;
        let mut n_att = 0;
        for f in self.flights {
            for _ in f.poses.iter().take_while(|p| p.0 <= self.horizon) {
                for _ in 0..3 {
                    att += (r[at] * self.sigma[0]).powi(2);
                    at += 1;
                    n_att += 1;
                }
            }
            for _ in f.thetas.iter().take_while(|p| p.0 <= self.horizon) {
                th += (r[at] * self.sigma[1]).powi(2);
                at += 1;
                n_th += 1;
            }
        }
        (
            (att / n_att.max(1) as f64).sqrt(),
            (n_th > 0).then(|| (th / n_th as f64).sqrt()),
        )
    }

    /// Lag-one autocorrelation of the attitude residuals (each axis along each flight) and of
    /// the joint-angle residuals, from weighted residuals `r` over the whole flights.
    fn autocorrelation(&self, r: &DVector<f64>) -> [f64; 2] {
        let mut sums = [[0.0; 2]; 2]; // per group: sum r_k r_(k+1), sum r_k^2
        let mut at = 0;
        for f in self.flights {
            let n = f.poses.len();
            for axis in 0..3 {
                for k in 0..n {
                    let v = r[at + 3 * k + axis];
                    sums[0][1] += v * v;
                    if k + 1 < n {
                        sums[0][0] += v * r[at + 3 * (k + 1) + axis];
                    }
                }
            }
            at += 3 * n;
            let m = f.thetas.len();
            for k in 0..m {
                sums[1][1] += r[at + k] * r[at + k];
                if k + 1 < m {
                    sums[1][0] += r[at + k] * r[at + k + 1];
                }
            }
            at += m;
        }
        sums.map(|[lag, zero]| if zero > 0.0 { lag / zero } else { 0.0 })
    }

    /// Hands a short window's estimate on without what that window could not see: a
    /// parameter the data do not determine yet (the servo gain while the servo is saturated,
    /// as it is for most of the first tens of ms) wanders off in a window, and from beyond a
    /// factor of [`WANDERED`] of its nominal value (or a clock correction beyond
    /// [`WANDERED_CLOCK_MS`]) the next window restarts it from nominal.
    fn restart_unseen(&self, x: &mut DVector<f64>) {
        for (i, (_, c, _)) in self.free.iter().enumerate() {
            if matches!(c, Carrier::LogRatio(_)) && x[i].abs() > WANDERED.ln() {
                x[i] = 0.0;
            }
        }
        for i in self.clock.iter().flatten() {
            if x[*i].abs() > WANDERED_CLOCK_MS {
                x[*i] = 0.0;
            }
        }
    }

    fn steps(&self) -> Vec<f64> {
        let mut h: Vec<f64> = self
            .free
            .iter()
            .map(|(_, c, _)| match c {
                Carrier::LogRatio(_) => 1e-4,
                Carrier::DelayMs => 1e-2,
            })
            .collect();
        h.extend(std::iter::repeat_n(1e-6, 3 * self.flights.len()));
        // Clock corrections in ms: 1 µs.
        h.extend(self.clock.iter().flatten().map(|_| 1e-3));
        h
    }
}

/// Estimates the `free` parameters (plant FMU names, or [`DELAY`]) from `flights`, the others
/// held at `nominal`.
pub fn fit(
    flights: &[Flight],
    nominal: &PlantParams,
    free: &[&str],
) -> Result<FitResult, FitError> {
    if let Some(unknown) = free.iter().find(|n| **n != DELAY && !FITTABLE.contains(n)) {
        return Err(FitError::UnknownParameter(unknown.to_string()));
    }
    if flights.is_empty() {
        return Err(FitError::NoData("no flight to fit".into()));
    }
    for f in flights {
        if f.poses.len() < 10 || f.commands.is_empty() {
            return Err(FitError::NoData(format!(
                "{}: {} poses and {} commands; a fit needs a flight of at least 10 poses with its commands (an empty or truncated log?)",
                f.label,
                f.poses.len(),
                f.commands.len()
            )));
        }
        let first = &f.poses[0].1;
        let turned = f
            .poses
            .iter()
            .map(|(_, r)| (first.transpose() * r).trace())
            .fold(3.0_f64, f64::min);
        // trace = 1 + 2 cos(angle): less than 1 deg of turn in the whole flight.
        if turned > 1.0 + 2.0 * 1f64.to_radians().cos() {
            return Err(FitError::NoMotion(format!(
                "{}: the body turns by less than 1 deg over the flight; there is nothing to fit (was the robot released and commanded?)",
                f.label
            )));
        }
    }
    let mut free_set = Vec::new();
    for name in free {
        let carrier = if *name == DELAY {
            Carrier::DelayMs
        } else {
            let known = FITTABLE
                .iter()
                .find(|n| *n == name)
                .ok_or_else(|| FitError::UnknownParameter(name.to_string()))?;
            Carrier::LogRatio(known)
        };
        if free_set
            .iter()
            .any(|(n, _, _): &(String, Carrier, f64)| n == name)
        {
            continue;
        }
        let nominal_value = match carrier {
            Carrier::LogRatio(name) => value_of(nominal, name),
            Carrier::DelayMs => 0.0,
        };
        free_set.push((name.to_string(), carrier, nominal_value));
    }
    let r0 = flights
        .iter()
        .map(|f| So3::from_matrix(&f.poses[0].1, 1e-3))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| FitError::NoData(format!("first pose is not a rotation: {e}")))?;
    let base = free_set.len() + 3 * flights.len();
    let mut clock = Vec::with_capacity(flights.len());
    let mut n_clock = 0;
    for f in flights {
        clock.push((f.theta_stamped && !f.thetas.is_empty()).then(|| {
            n_clock += 1;
            base + n_clock - 1
        }));
    }
    let mut problem = Problem {
        flights,
        nominal: nominal.clone(),
        free: free_set,
        r0,
        clock,
        sigma: [1e-3, 1e-3],
        horizon: f64::INFINITY,
    };
    let n = base + n_clock;
    let x0 = DVector::zeros(n);
    let nominal_r = problem.residuals(&x0).ok_or_else(|| {
        FitError::Solver(LmError::Start(
            "the nominal plant cannot replay the flight".into(),
        ))
    })?;
    let nominal_rms = problem.rms(&nominal_r).0;
    let h = problem.steps();
    // Continuation over the flight's length: a replay with wrong parameters drifts further
    // from the measurements the longer it runs, so the fit starts on the first 50 ms (where
    // the nominal model is close) and lengthens the window, warm-started, to the whole flight.
    let end = flights.iter().map(Flight::end).fold(0.0, f64::max);
    let mut x = x0;
    let mut iterations = 0;
    let mut horizon = 0.05;
    loop {
        let whole = horizon >= end;
        problem.horizon = if whole { f64::INFINITY } else { horizon };
        let solved = lm::solve(|x| problem.residuals(x), x.clone(), &h, 200);
        let s = match solved {
            Ok(s) => s,
            // A short window that does not settle only hands its start on to the next one.
            Err(_) if !whole => {
                horizon *= 1.6;
                continue;
            }
            Err(e) => return Err(FitError::Solver(e)),
        };
        iterations += s.iterations;
        if std::env::var_os("HARPOON_FIT_TRACE").is_some() {
            let (att, th) = problem.rms(&s.r);
            eprintln!(
                "fit: window {:.3} s: {} iterations, rms {:.4} deg, theta {:?} deg, x {:?}",
                horizon,
                s.iterations,
                att.to_degrees(),
                th.map(f64::to_degrees),
                s.x.as_slice()
            );
        }
        x = s.x;
        if !whole {
            problem.restart_unseen(&mut x);
        }
        if whole {
            let (att, th) = problem.rms(&s.r);
            problem.sigma = [att.max(1e-9), th.unwrap_or(1.0).max(THETA_SIGMA_MIN)];
            break;
        }
        horizon *= 1.6;
    }
    let s = lm::solve(|x| problem.residuals(x), x, &h, 200).map_err(FitError::Solver)?;
    iterations += s.iterations;
    // Residuals that follow each other (a model error along the flight, not sensor noise)
    // carry less information than their count: each group's scale is widened by the AR(1)
    // factor sqrt((1 + rho) / (1 - rho)) of its lag-one autocorrelation, and the fit redone.
    let rho = problem.autocorrelation(&s.r);
    for (g, r) in rho.iter().enumerate() {
        let r = r.clamp(0.0, 0.995);
        problem.sigma[g] *= ((1.0 + r) / (1.0 - r)).sqrt();
    }
    let last = lm::solve(|x| problem.residuals(x), s.x, &h, 200).map_err(FitError::Solver)?;
    iterations += last.iterations;
    let jtj_inverse = last
        .jtj_inverse
        .clone()
        .ok_or(FitError::Solver(LmError::Singular))?;
    // The replay's own discretization is a model error the residuals do not show as noise
    // (it runs smoothly along the flight, below the motion capture's noise): the estimate
    // with the replay at half the step differs by one Gauss-Newton step on the changed
    // residuals, and that shift is added to the covariance as a systematic error.
    let mut fine = problem.nominal.clone();
    fine.h_max *= 0.5;
    let coarse = std::mem::replace(&mut problem.nominal, fine);
    let refined = problem.residuals(&last.x);
    problem.nominal = coarse;
    let systematic = refined.map(|r| -(&jtj_inverse * (last.jacobian.transpose() * (r - &last.r))));
    Ok(result(
        &problem,
        &last,
        &jtj_inverse,
        systematic.as_ref(),
        nominal_rms,
        iterations,
    ))
}

fn result(
    p: &Problem<'_>,
    s: &LmSolution,
    jtj_inverse: &nalgebra::DMatrix<f64>,
    systematic: Option<&DVector<f64>>,
    nominal_rms: f64,
    iterations: usize,
) -> FitResult {
    let m = s.r.len();
    let n = s.x.len();
    let s2 = s.r.norm_squared() / (m.saturating_sub(n)).max(1) as f64;
    let mut cov = jtj_inverse * s2;
    if std::env::var_os("HARPOON_FIT_TRACE").is_some() {
        eprintln!(
            "fit: statistical sd {:?}",
            (0..n).map(|i| cov[(i, i)].sqrt()).collect::<Vec<_>>()
        );
        eprintln!(
            "fit: discretization shift {:?}",
            systematic.map(|d| d.as_slice().to_vec())
        );
    }
    if let Some(d) = systematic {
        cov += d * d.transpose();
    }
    let k = p.n_free();
    let mut parameters = Vec::new();
    for (i, (name, carrier, nominal)) in p.free.iter().enumerate() {
        let se = cov[(i, i)].max(0.0).sqrt();
        let (estimate, stderr, ci95) = match carrier {
            Carrier::LogRatio(_) => {
                let v = nominal * s.x[i].exp();
                (
                    v,
                    v * se,
                    [
                        nominal * (s.x[i] - 1.96 * se).exp(),
                        nominal * (s.x[i] + 1.96 * se).exp(),
                    ],
                )
            }
            Carrier::DelayMs => (s.x[i], se, [s.x[i] - 1.96 * se, s.x[i] + 1.96 * se]),
        };
        parameters.push(Estimate {
            name: name.clone(),
            estimate,
            stderr,
            ci95,
            nominal: *nominal,
            fixed: false,
        });
    }
    let (plant, delay) = p.plant(&s.x);
    for name in FITTABLE {
        if p.free.iter().all(|(n, _, _)| n != name) {
            // Not estimated: the nominal value, or for a principal moment of a body with free
            // ones, the nominal scaled with them (`Problem::plant`).
            let (v, nominal) = (value_of(&plant, name), value_of(&p.nominal, name));
            parameters.push(Estimate {
                name: name.to_string(),
                estimate: v,
                stderr: 0.0,
                ci95: [v, v],
                nominal,
                fixed: true,
            });
        }
    }
    if p.free.iter().all(|(n, _, _)| n != DELAY) {
        parameters.push(Estimate {
            name: DELAY.into(),
            estimate: 0.0,
            stderr: 0.0,
            ci95: [0.0, 0.0],
            nominal: 0.0,
            fixed: true,
        });
    }
    let correlation = (0..k)
        .map(|i| {
            (0..k)
                .map(|j| cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt())
                .collect()
        })
        .collect();
    let (att, th) = p.rms(&s.r);
    let releases =
        p.r0.iter()
            .enumerate()
            .map(|(k, r0)| {
                let b = k + p.n_free();
                let tilt = Vector3::new(s.x[b], s.x[b + 1], s.x[b + 2]);
                So3::from_matrix(&(r0.matrix() * So3::exp(&tilt).matrix()), 1e-9).unwrap_or(*r0)
            })
            .collect();
    let clock_shifts_ms = p.clock.iter().map(|c| c.map(|i| s.x[i])).collect();
    FitResult {
        plant,
        delay,
        releases,
        clock_shifts_ms,
        parameters,
        correlation,
        residual_rms_deg: att.to_degrees(),
        nominal_rms_deg: nominal_rms.to_degrees(),
        theta_rms_deg: th.map(f64::to_degrees),
        samples: [
            p.flights.iter().map(|f| f.poses.len()).sum(),
            p.flights.iter().map(|f| f.thetas.len()).sum(),
        ],
        iterations,
        flights: p.flights.iter().map(|f| f.label.clone()).collect(),
    }
}
