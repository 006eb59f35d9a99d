//! Controller tuning for a fitted robot (issue 13): the controller's parameters for flying the
//! robot a fit described, chosen by flying it in simulation under the conditions of a HIL flight.
//!
//! [`tune`] sets the controller's nominal model (`model_*`) to the fitted plant and picks the
//! gains (`rho`, `K_R_*`, `K_omega`, `gov_theta_max`, `servo_lead`, `fire_angle`, `rate_gain`)
//! and how the robot's delay is told (`command_delay` or the controller FMU's `loop_delay`) on a
//! small grid ([`Grid`]). Every candidate flies the closed loop ([`fly`]) on the library plant
//! over several noise seeds and over a spread of the robot around the fit ([`Deviation`]: the
//! fitted parameters a few percent and the delay a fraction of a ms, either way). A flight that
//! breaks one of the governor's constraints disqualifies the candidate. A flight that does not
//! fire, fires with a true attitude error above [`TuneConditions::error_max`] or (by default)
//! meets a sample without an admissible reference has failed and counts as late. Candidates are
//! scored by the fire time that [`TuneConditions::quantile`] of their flights meet within the
//! limits (90 %: the worst case of 72 flights chose gains that were late in most flights, to
//! spare one unlucky draw of noise and frame loss; and when one failed flight disqualified a
//! candidate, the more seeds were flown the slower the choice, as the fast gains' rare failures
//! came to be drawn: on issue 13's robot, from 16 seeds, gains that fired 75 of 200 held-out
//! flights by 0.25 s instead of 179, measured before the rate observer took its differences to
//! their midpoints). Of the candidates whose score is within [`TuneConditions::band`] (one
//! sample) of the earliest, the earliest worst case wins (the score alone preferred long
//! tails); then the better score, the default gains, the lower median. The defaults are flown
//! in the same conditions for comparison ([`Tuning`]).
//!
//! The flights mirror the controller FMU in the bench's HIL loop (`algorithm = "feedthrough"`,
//! paced by the motion capture, `bench/src/hil.rs` and `bench/src/master.rs`):
//!
//! - a pose every `h` with per-axis attitude noise; a lost frame ([`LostFrames`]) is by default
//!   a communication point with the held (bit for bit repeated) attitude, as the HIL loop's
//!   `lost_frames = "hold"` keeps the frame's slot; with `Wait` it is none: the master's step
//!   spans two samples and the controller FMU takes the second from the held attitude;
//! - with `loop_delay <= 0` the command of a sample at a communication point is read at once
//!   (feedthrough) and sent; it moves the robot `delay` later, and the controller predicts over
//!   its `command_delay` (by default 0; the tuner also tries the robot's `delay`); a sample that
//!   is no communication point is no decision: the FMU coasts over it
//!   ([`harpoon_control::Controller::coast`]), its models advancing under the command sent;
//! - with `loop_delay = L >= 1` the FMU takes the sample at `fmi2DoStep` and shows its command
//!   after the step: the master sends it at the next communication point, so it moves the
//!   robot one step plus `delay` after its sample, and the controller is told `L h`; inside a
//!   longer step both samples are decisions, and the command sent at the next frame is the
//!   second's (the first one's is never read). A robot whose commands arrive `delay` after they
//!   are sent is therefore told its whole delay by `loop_delay = 1 + delay / h` (2 for a 5 ms
//!   delay at 200 Hz), never by 1.
//!
//! The gear fires when the command carrying `fire` reaches the robot; a flight's time of fire
//! and its error are the plant's then. The governor's constraints are checked at every sample,
//! recomputed from the outputs as `harpoon-control`'s closed-loop tests do: the reference within
//! `gov_theta_max` of the measured attitude and of the attitude acted on, the command within
//! `omega_max`, eq. 4 at the step `h` for the predicted momentum `J_b (W + h u)`. Samples where
//! the governor finds no admissible reference at all ([`harpoon_control::GovernorReport`]'s
//! `feasible` false, when even full braking breaks a constraint) are counted as well and, by
//! default ([`TuneConditions::require_feasible`]), fail the flight.

use super::{changed_parameters, fittable_names, DELAY};
use harpoon_control::{Controller, ControllerOutput, ControllerParams, Measurement};
use harpoon_dynamics::{MoserVeselov, ParamError, Plant, PlantError, PlantParams, So3};
use harpoon_hil::session::{LostFrames, SessionConfig};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::VecDeque;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Two event times closer than this are the same instant (s).
const SAME_INSTANT: f64 = 1e-9;

/// Why a tuning could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TuneError {
    /// The plant (or the controller built on it) refuses a parameter.
    #[error("invalid parameter: {0}")]
    Param(#[from] ParamError),
    /// The conditions make no sense (named).
    #[error("invalid tuning conditions: {0}")]
    Conditions(String),
    /// A flight failed in the plant or the controller (a solver failure, a non-physical
    /// inertia).
    #[error("simulated flight failed: {0}")]
    Flight(String),
    /// No candidate of the grid fired the score's share of its flights within the limits
    /// without breaking a governor constraint: the robot cannot be flown as asked with these
    /// gains. The defaults' figures in the same conditions.
    #[error(
        "no candidate of the grid fires {:.0} % of its flights with a true error at fire <= \
         {:.2} deg and keeps the governor's constraints in all ({} candidates); defaults: {}, \
         default gains with the fitted model: {}",
        quantile * 100.0, error_max / DEG, candidates, defaults, default_gains
    )]
    NothingAdmissible {
        /// [`TuneConditions::quantile`].
        quantile: f64,
        /// [`TuneConditions::error_max`] (rad).
        error_max: f64,
        /// Candidates tried.
        candidates: usize,
        /// `ControllerParams::default()` (nominal model) in the same flights.
        defaults: Box<Stats>,
        /// The default gains with the fitted model.
        default_gains: Box<Stats>,
    },
}

impl From<PlantError> for TuneError {
    fn from(e: PlantError) -> Self {
        TuneError::Flight(e.to_string())
    }
}

/// The controller parameters the tuner chooses, by the controller FMU's names.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Gains {
    /// `rho`: fixed body rate per joint rate.
    pub rho: f64,
    /// `K_R_x`, `K_R_y`, `K_R_z` (1/s^2).
    pub k_r: [f64; 3],
    /// `K_omega` (1/s).
    pub k_omega: f64,
    /// `gov_theta_max` (rad).
    pub gov_theta_max: f64,
    /// `gov_rate_margin`.
    pub gov_rate_margin: f64,
    /// `servo_lead`.
    pub servo_lead: bool,
    /// `fire_angle`: largest estimated error at which the gear may fire (rad).
    pub fire_angle: f64,
    /// `fire_rate_max`: largest estimated body rate at which the gear may fire (rad/s).
    pub fire_rate_max: f64,
    /// The controller FMU's `loop_delay` (samples; -1 its default, see the module docs).
    pub loop_delay: i32,
    /// `rate_gain`: the body-rate observer's gain (1: the differenced rate as it is).
    pub rate_gain: f64,
    /// `command_delay`: the robot's latency the controller predicts over on top of the loop
    /// delay (s).
    pub command_delay: f64,
}

impl Gains {
    /// The gains of `params` with the FMU's `loop_delay`.
    pub fn of(params: &ControllerParams, loop_delay: i32) -> Self {
        Gains {
            rho: params.rho,
            k_r: params.k_r,
            k_omega: params.k_omega,
            gov_theta_max: params.gov_theta_max,
            gov_rate_margin: params.gov_rate_margin,
            servo_lead: params.servo_lead,
            fire_angle: params.fire_angle,
            fire_rate_max: params.fire_rate_max,
            loop_delay,
            rate_gain: params.rate_gain,
            command_delay: params.command_delay,
        }
    }

    /// The controller's defaults (`ControllerParams::default()`, `loop_delay = -1`).
    pub fn defaults() -> Self {
        Gains::of(&ControllerParams::default(), -1)
    }

    /// `base` with these gains and `model` as the controller's nominal model.
    pub fn apply(&self, base: &ControllerParams, model: &PlantParams) -> ControllerParams {
        ControllerParams {
            rho: self.rho,
            k_r: self.k_r,
            k_omega: self.k_omega,
            gov_theta_max: self.gov_theta_max,
            gov_rate_margin: self.gov_rate_margin,
            servo_lead: self.servo_lead,
            fire_angle: self.fire_angle,
            fire_rate_max: self.fire_rate_max,
            rate_gain: self.rate_gain,
            command_delay: self.command_delay,
            model: model.clone(),
            ..base.clone()
        }
    }

    /// Whether these are the default gains (the delays told aside).
    fn same_gains_as(&self, other: &Gains) -> bool {
        Gains {
            loop_delay: other.loop_delay,
            command_delay: other.command_delay,
            ..*self
        } == *other
    }

    /// Whether the controller is told none of the robot's delay (the FMU's default timing).
    fn untold(&self) -> bool {
        self.loop_delay == -1 && self.command_delay == 0.0
    }
}

/// The candidates: every combination of the lists (the same `K_R` on all axes, `K_omega` as
/// `ratio * sqrt(K_R)`, the critically damped scaling of a double integrator), plus the
/// default gains.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Grid {
    /// `rho` values.
    pub rho: Vec<f64>,
    /// `K_R` values (all axes, 1/s^2).
    pub k_r: Vec<f64>,
    /// `K_omega / sqrt(K_R)` values (the default gains' is 60 / sqrt(600) = 2.45).
    pub k_omega_ratio: Vec<f64>,
    /// `gov_theta_max` values (rad).
    pub gov_theta_max: Vec<f64>,
    /// `gov_rate_margin` values.
    pub gov_rate_margin: Vec<f64>,
    /// `servo_lead` values.
    pub servo_lead: Vec<bool>,
    /// `fire_angle` values (rad).
    pub fire_angle: Vec<f64>,
    /// `fire_rate_max` values (rad/s).
    pub fire_rate_max: Vec<f64>,
    /// `rate_gain` values.
    pub rate_gain: Vec<f64>,
    /// Also tell the controller the robot's delay, in two ways besides the FMU's default
    /// timing (`loop_delay = -1`, nothing told): as `command_delay` at feedthrough timing, and
    /// as the `loop_delay` of the whole delay (`1 + delay / h`, rounded: a sample later).
    pub told_delay: bool,
    /// With `told_delay`, the `command_delay` values told besides the robot's delay itself:
    /// the delay shifted by each of these (s; the result kept in `[0, 4 h]`). Telling a little
    /// less than the fit hedges towards a shorter delay: on issue 13's robot, fitted at 5.14 ms,
    /// the best gains told 5.14 ms fired one flight of 72 at 4.2 deg and lost to gains that
    /// fire 50 ms later; told 4.84 ms they fired all 72 within 3 deg.
    pub command_delay_shifts: Vec<f64>,
}

impl Default for Grid {
    /// 4 x 3 x 2 x 2 x 2 x 2 x 2 gains (`rho` 0.25 to 0.4, `K_R` 400 to 800, two dampings,
    /// `gov_theta_max` 70 and 80 deg (90 deg steps from the 180 deg start stalled the flip on
    /// noise draws the tuner's seeds had not shown, measured on a held-out seed of
    /// `tests/tune.rs`), lead on and off, `fire_angle` 3 and 2 deg, `rate_gain` 1 and 0.6), the
    /// default rate margin and rate limit at fire, each with nothing told, with the delay as
    /// `command_delay` (the fitted delay and 0.3 ms less, the tuner's spread of the delay) and
    /// as `loop_delay`.
    fn default() -> Self {
        Grid {
            rho: vec![0.25, 0.3, 0.35, 0.4],
            k_r: vec![400.0, 600.0, 800.0],
            k_omega_ratio: vec![1.96, 2.45],
            gov_theta_max: vec![70.0 * DEG, 80.0 * DEG],
            gov_rate_margin: vec![ControllerParams::default().gov_rate_margin],
            servo_lead: vec![true, false],
            fire_angle: vec![3.0 * DEG, 2.0 * DEG],
            fire_rate_max: vec![ControllerParams::default().fire_rate_max],
            rate_gain: vec![1.0, 0.6],
            told_delay: true,
            command_delay_shifts: vec![-0.3e-3],
        }
    }
}

impl Grid {
    /// The candidates for a robot with command delay `delay` (s) at sampling interval `h`:
    /// the default gains first, then the grid's combinations (without repeats).
    pub fn candidates(&self, delay: f64, h: f64) -> Vec<Gains> {
        /// Each of `gains` with each of `values` set.
        fn cross<T: Copy>(
            gains: Vec<Gains>,
            values: &[T],
            set: impl Fn(&mut Gains, T),
        ) -> Vec<Gains> {
            gains
                .iter()
                .flat_map(|g| {
                    values.iter().map(|&x| {
                        let mut g = *g;
                        set(&mut g, x);
                        g
                    })
                })
                .collect()
        }
        let mut timings = vec![(-1, 0.0)];
        if self.told_delay {
            timings.push((-1, delay.min(4.0 * h)));
            for shift in &self.command_delay_shifts {
                let told = (delay + shift).clamp(0.0, 4.0 * h);
                if !timings.contains(&(-1, told)) {
                    timings.push((-1, told));
                }
            }
            timings.push((1 + (delay / h).round() as i32, 0.0));
        }
        let mut c = vec![Gains::defaults()];
        c = cross(c, &timings, |g, (l, d)| {
            g.loop_delay = l;
            g.command_delay = d;
        });
        c = cross(c, &self.rho, |g, x| g.rho = x);
        c = cross(c, &self.k_r, |g, x| g.k_r = [x; 3]);
        c = cross(c, &self.k_omega_ratio, |g, x| {
            g.k_omega = x * g.k_r[1].sqrt()
        });
        c = cross(c, &self.gov_theta_max, |g, x| g.gov_theta_max = x);
        c = cross(c, &self.gov_rate_margin, |g, x| g.gov_rate_margin = x);
        c = cross(c, &self.servo_lead, |g, x| g.servo_lead = x);
        c = cross(c, &self.fire_angle, |g, x| g.fire_angle = x);
        c = cross(c, &self.fire_rate_max, |g, x| g.fire_rate_max = x);
        c = cross(c, &self.rate_gain, |g, x| g.rate_gain = x);
        let mut out = vec![Gains::defaults()];
        for g in c {
            if !out.contains(&g) {
                out.push(g);
            }
        }
        out
    }
}

/// One way the robot may differ from the fit: a plant parameter (the plant FMU's name)
/// scaled by `1 +- amount`, or the command delay ([`DELAY`], `delay_ms`) shifted by
/// `+- amount` ms. `J_body_yy` scales all three body inertias (the planar flip sees only
/// `J_body_yy`; alone, `J_body_yy` x1.05 breaks the triangle inequality of a robot whose body
/// is as flat as harpoon-v2's).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Deviation {
    /// The parameter: a plant FMU name, or `delay_ms`.
    pub name: String,
    /// Relative for a plant parameter, ms for the delay (>= 0).
    pub amount: f64,
}

impl Deviation {
    /// A deviation of `name` by `amount` (see the type's docs).
    pub fn new(name: &str, amount: f64) -> Self {
        Deviation {
            name: name.into(),
            amount,
        }
    }

    /// The free parameters of a fit at `sigmas` standard errors each (the delay's in ms,
    /// the others relative to their estimate).
    pub fn from_fit(result: &super::FitResult, sigmas: f64) -> Vec<Deviation> {
        result
            .parameters
            .iter()
            .filter(|e| !e.fixed && e.stderr > 0.0)
            .map(|e| {
                let amount = if e.name == DELAY {
                    sigmas * e.stderr
                } else {
                    sigmas * e.stderr / e.estimate.abs()
                };
                Deviation::new(&e.name, amount)
            })
            .collect()
    }

    /// The robot and delay (s) with this deviation applied `sign` (+1 or -1) times.
    fn apply(&self, plant: &PlantParams, delay: f64, sign: f64) -> (PlantParams, f64) {
        let mut p = plant.clone();
        if self.name == DELAY {
            return (p, (delay + sign * 1e-3 * self.amount).max(0.0));
        }
        let factor = 1.0 + sign * self.amount;
        if self.name == "J_body_yy" {
            p.j_body = p.j_body.map(|j| j * factor);
        } else if let Some(v) = p.named_mut(&self.name) {
            *v *= factor;
        }
        (p, delay)
    }
}

/// The conditions of a HIL flight, as [`fly`] simulates them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlightConditions {
    /// Command-to-motion delay (s): from the instant a command is sent until the robot moves
    /// by it (the fit's `delay_ms`).
    pub delay: f64,
    /// Attitude noise of the motion capture, standard deviation per body axis (rad).
    pub noise: f64,
    /// Probability of losing a motion-capture frame (the first one, the release, never is).
    pub frame_loss: f64,
    /// The flight's end (s): a flight that has not fired by then did not fire.
    pub t_end: f64,
    /// How the HIL loop meets a lost frame, as `[unit.hil] lost_frames` (module docs).
    pub lost_frames: LostFrames,
    /// With [`LostFrames::Hold`], how long after its instant a held slot's command is sent (s):
    /// the HIL session holds a slot once the frame is `hold_margin` of a period overdue
    /// ([`TuneConditions::hold_margin`]; by default [`SessionConfig::DEFAULT_HOLD_MARGIN`],
    /// half a period).
    pub hold_wait: f64,
}

/// What [`tune`] flies each candidate in, and how it scores them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneConditions {
    /// Everything the tuner does not choose: the goal (`roll_d`, `pitch_d`, `yaw_d`), `h`,
    /// `omega_max`, the trigger. Its gains and model are replaced.
    #[serde(skip)]
    pub base: ControllerParams,
    /// Motion-capture noise per body axis, 1 sigma (rad).
    pub noise: f64,
    /// Probability of losing a motion-capture frame.
    pub frame_loss: f64,
    /// The flights' end (s).
    pub t_end: f64,
    /// Noise and frame-loss seeds: every candidate flies each (common random numbers).
    pub seeds: Vec<u64>,
    /// The robot around the fit: every deviation at `+` and `-`, one at a time, besides the
    /// fit itself.
    pub spread: Vec<Deviation>,
    /// Largest accepted true attitude error at fire (rad): by default the acceptance's 3 deg.
    pub error_max: f64,
    /// The score's quantile: a candidate is scored by the fire time this share of its flights
    /// meet within the limits (a failed flight counts as late); 1 is the worst case, every
    /// flight within the limits.
    pub quantile: f64,
    /// Candidates whose score is within this of the best score (s) are ranked by their worst
    /// case: the quantile alone preferred gains with a long tail (on issue 13's robot, 5 ms
    /// earlier at the 90 % point but 0.485 s worst against 0.290 s, and 165 against 187 of 200
    /// held-out flights by 0.25 s). By default one sample (`h`), the grid fire times fall on.
    pub band: f64,
    /// Lost frames as [`FlightConditions::lost_frames`].
    pub lost_frames: LostFrames,
    /// With [`LostFrames::Hold`], how overdue a frame is when its slot is held, in mocap
    /// periods (`[unit.hil] hold_margin`; [`TuneConditions::measured_loop`] takes the flights').
    pub hold_margin: f64,
    /// A flight with a sample where its governor finds no admissible reference has failed.
    pub require_feasible: bool,
    /// The candidates.
    pub grid: Grid,
    /// Worker threads (1 or 2).
    pub threads: usize,
}

impl Default for TuneConditions {
    /// A HIL flight of issue 13: the 180 deg flip, 0.1 deg noise, 10 % of the frames lost and
    /// held, 0.6 s, seeds 0 to 7, the robot +-3 % in `J_body_yy` (all body inertias), `m_app`
    /// and `servo_kv` and +-0.3 ms in the delay (ten times the fit's error on emulated flights,
    /// `tests/fit_emulated.rs`; at +-5 % and 0.5 ms, when one failed flight still disqualified
    /// a candidate, none that fires the perturbed robot by 0.25 s in most flights kept every
    /// flight within 3 deg), an error at fire of at most 3 deg (the acceptance's; a tighter
    /// margin disqualified the controller's own defaults on the nominal robot, whose trigger
    /// holds them under 3 deg, for a less robust choice), the 90 % score, the default [`Grid`],
    /// two threads.
    fn default() -> Self {
        TuneConditions {
            base: ControllerParams::default(),
            noise: 0.1 * DEG,
            frame_loss: 0.1,
            t_end: 0.6,
            lost_frames: LostFrames::Hold,
            hold_margin: SessionConfig::DEFAULT_HOLD_MARGIN,
            seeds: (0..8).collect(),
            spread: vec![
                Deviation::new("J_body_yy", 0.03),
                Deviation::new("m_app", 0.03),
                Deviation::new("servo_kv", 0.03),
                Deviation::new(DELAY, 0.3),
            ],
            error_max: 3.0 * DEG,
            quantile: 0.9,
            band: ControllerParams::default().h,
            require_feasible: true,
            grid: Grid::default(),
            threads: 2,
        }
    }
}

impl TuneConditions {
    /// The default conditions with the noise and frame loss the fitted flights showed: the
    /// noise the fit's attitude residual RMS per axis (what the fitted model leaves is the
    /// motion capture's noise), the frame loss the share of `h`-spaced poses missing from the
    /// logs (at most 0.5).
    pub fn measured(result: &super::FitResult, flights: &[super::Flight]) -> Self {
        let base = TuneConditions::default();
        let h = base.base.h;
        let (mut expected, mut seen) = (0.0, 0.0);
        for f in flights {
            if let (Some(first), Some(last)) = (f.poses.first(), f.poses.last()) {
                expected += ((last.0 - first.0) / h).round() + 1.0;
                seen += f.poses.len() as f64;
            }
        }
        let frame_loss = if expected > 0.0 {
            (1.0 - seen / expected).clamp(0.0, 0.5)
        } else {
            base.frame_loss
        };
        let noise = result.residual_rms_deg * DEG;
        TuneConditions {
            noise: if noise.is_finite() { noise } else { base.noise },
            frame_loss,
            ..base
        }
    }

    /// These conditions with the flights' own handling of lost frames (`summary.json`'s
    /// `lost_frames` and `hold_margin` of each HIL run, `None` for a simulated run): the one
    /// they share, else (none recorded, or flights that differ) the defaults', returned with
    /// why.
    pub fn measured_loop(self, loops: &[Option<(LostFrames, f64)>]) -> (Self, Option<String>) {
        let recorded: Vec<(LostFrames, f64)> = loops.iter().flatten().copied().collect();
        match recorded.first() {
            None => (self, None),
            Some(&first)
                if recorded.len() == loops.len() && recorded.iter().all(|&l| l == first) =>
            {
                let (lost_frames, hold_margin) = first;
                (
                    TuneConditions {
                        lost_frames,
                        hold_margin,
                        ..self
                    },
                    None,
                )
            }
            Some(_) => (
                self,
                Some(
                    "the flights differ in `lost_frames` / `hold_margin` (or some do not \
                     record them): tuned for the defaults"
                        .into(),
                ),
            ),
        }
    }

    /// Of `n` flights, how many may fire later than the score ([`TuneConditions::quantile`]).
    fn late_allowed(&self, n: usize) -> usize {
        ((1.0 - self.quantile) * n as f64 + 1e-9).floor() as usize
    }

    /// The flight conditions for a robot with command delay `delay` (s).
    pub fn flight(&self, delay: f64) -> FlightConditions {
        FlightConditions {
            delay,
            noise: self.noise,
            frame_loss: self.frame_loss,
            t_end: self.t_end,
            lost_frames: self.lost_frames,
            hold_wait: self.hold_margin * self.base.h,
        }
    }

    /// The robots flown: the fit, then each deviation at `+` and `-`, with their delays (s).
    pub fn robots(&self, plant: &PlantParams, delay: f64) -> Vec<(PlantParams, f64)> {
        let mut out = vec![(plant.clone(), delay)];
        for d in &self.spread {
            for sign in [1.0, -1.0] {
                out.push(d.apply(plant, delay, sign));
            }
        }
        out
    }

    fn check(&self, plant: &PlantParams, delay: f64) -> Result<(), TuneError> {
        let bad = |what: &str| Err(TuneError::Conditions(what.into()));
        self.base.validate()?;
        plant.validate()?;
        if !(delay.is_finite() && delay >= 0.0) {
            return bad("the delay must be finite and >= 0 s");
        }
        if !(self.noise.is_finite() && self.noise >= 0.0) {
            return bad("noise must be finite and >= 0 rad");
        }
        if !(0.0..1.0).contains(&self.frame_loss) {
            return bad("frame_loss must be in [0, 1)");
        }
        if !SessionConfig::valid_hold_margin(self.hold_margin) {
            return bad("hold_margin must be in (0, 1) mocap periods");
        }
        if !(self.t_end.is_finite() && self.t_end > 0.0) {
            return bad("t_end must be > 0 s");
        }
        if self.seeds.is_empty() {
            return bad("no seed");
        }
        if !(self.error_max.is_finite() && self.error_max > 0.0) {
            return bad("error_max must be > 0 rad");
        }
        if !(self.quantile > 0.0 && self.quantile <= 1.0) {
            return bad("quantile must be in (0, 1]");
        }
        if !(self.band.is_finite() && self.band >= 0.0) {
            return bad("band must be finite and >= 0 s");
        }
        if !(1..=2).contains(&self.threads) {
            return bad("threads must be 1 or 2");
        }
        for d in &self.spread {
            let known = d.name == DELAY || fittable_names().contains(&d.name.as_str());
            let relative_ok = d.name == DELAY || d.amount < 1.0;
            if !(known && d.amount.is_finite() && d.amount >= 0.0 && relative_ok) {
                return Err(TuneError::Conditions(format!(
                    "spread `{}` by {}: a fittable parameter by a fraction in [0, 1), or {DELAY} \
                     by >= 0 ms",
                    d.name, d.amount
                )));
            }
        }
        for (p, _) in self.robots(plant, delay) {
            p.validate()?;
        }
        Ok(())
    }
}

/// One simulated flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlightOutcome {
    /// When the gear fired (s), if it did by the flight's end.
    pub t_fire: Option<f64>,
    /// The true attitude's error to the goal then (rad; NaN if it did not fire).
    pub error_at_fire: f64,
    /// Controller samples taken.
    pub samples: usize,
    /// Samples where the governor found no admissible reference.
    pub infeasible: usize,
    /// Samples where a governor constraint, recomputed from the outputs, did not hold.
    pub violations: usize,
}

impl FlightOutcome {
    /// Fired, within `error_max`, every constraint kept (and, with `require_feasible`, the
    /// governor always feasible).
    pub fn accepted(&self, error_max: f64, require_feasible: bool) -> bool {
        self.t_fire.is_some()
            && self.error_at_fire <= error_max
            && self.violations == 0
            && (!require_feasible || self.infeasible == 0)
    }
}

/// Box-Muller.
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Whether a governor constraint fails at a sample, recomputed from the output: the
/// reference within `gov_theta_max` of the (re-normalised) measurement and of the attitude
/// acted on, the command within `omega_max`, eq. 4 at the step `h` for `J_b (W + h u)` (the
/// Moser-Veselov module's margin, with `J_b` the controller's model).
fn violates_constraints(
    params: &ControllerParams,
    mv: &MoserVeselov,
    r_meas: &Matrix3<f64>,
    out: &ControllerOutput,
) -> bool {
    let (Ok(gamma), Ok(r_m)) = (So3::from_quaternion(out.ref_q), So3::nearest(r_meas)) else {
        return true;
    };
    let limit = params.gov_theta_max + 1e-9;
    if gamma.angle_to(&r_m) > limit || gamma.angle_to(&out.attitude) > limit {
        return true;
    }
    if out.omega_cmd.norm() > params.omega_max + 1e-9 {
        return true;
    }
    let pi = mv.inertia() * (out.omega_m + params.h * out.u);
    let scale = 4.0 * mv.j_d().norm_squared();
    mv.existence_margin(params.h, &pi) < -1e-12 * scale
}

/// Flies `params` with the FMU's `loop_delay` on the robot `truth` in `conditions` (module
/// docs), the noise and frame losses drawn from `seed`; stops at the fire.
pub fn fly(
    truth: &PlantParams,
    params: &ControllerParams,
    loop_delay: i32,
    conditions: &FlightConditions,
    seed: u64,
) -> Result<FlightOutcome, TuneError> {
    fly_until(
        truth,
        params,
        loop_delay,
        conditions,
        seed,
        conditions.t_end,
    )
}

/// [`fly`] to `t_stop` (<= the conditions' end; a fire later than that is not seen).
fn fly_until(
    truth: &PlantParams,
    params: &ControllerParams,
    loop_delay: i32,
    conditions: &FlightConditions,
    seed: u64,
    t_stop: f64,
) -> Result<FlightOutcome, TuneError> {
    let h = params.h;
    let mut plant = Plant::new(truth.clone())?;
    let mut ctl = Controller::new(params.clone())?;
    let r_d = *ctl.desired();
    let mv = MoserVeselov::new(ctl.joint_model().geometry().j_b)
        .map_err(|e| TuneError::Flight(e.to_string()))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut outcome = FlightOutcome {
        t_fire: None,
        error_at_fire: f64::NAN,
        samples: 0,
        infeasible: 0,
        violations: 0,
    };
    // Commands on their way to the robot: (arrival, command, fire).
    let mut pending: VecDeque<(f64, Vector3<f64>, bool)> = VecDeque::new();
    // Applies the commands that arrive by `t`; Some(outcome) once the gear has fired.
    let arrive = |plant: &mut Plant,
                  pending: &mut VecDeque<(f64, Vector3<f64>, bool)>,
                  t: f64|
     -> Result<Option<(f64, f64)>, TuneError> {
        while let Some(&(ta, cmd, fire)) = pending.front() {
            if ta > t + SAME_INSTANT {
                break;
            }
            if ta - plant.time() > SAME_INSTANT {
                plant.do_step(ta - plant.time())?;
            }
            plant.set_command(cmd);
            pending.pop_front();
            if fire {
                return Ok(Some((ta, r_d.angle_to(plant.r_body()))));
            }
        }
        Ok(None)
    };
    // Only samples at a frame (feedthrough, `loop_delay <= 0`) or taken at `fmi2DoStep`
    // (`loop_delay >= 1`) come here: a held sample at feedthrough timing coasts.
    let (delay, delay_min) = match loop_delay {
        d if d >= 1 => (d as f64 * h, d as f64 * h),
        _ => (0.0, 0.0),
    };
    let mut held_pose: Option<Matrix3<f64>> = None;
    let mut k = 0usize;
    loop {
        let t = k as f64 * h;
        if t > t_stop + SAME_INSTANT {
            break;
        }
        if let Some((t_fire, err)) = arrive(&mut plant, &mut pending, t)? {
            outcome.t_fire = Some(t_fire);
            outcome.error_at_fire = err;
            return Ok(outcome);
        }
        if t - plant.time() > SAME_INSTANT {
            plant.do_step(t - plant.time())?;
        }
        let xi = Vector3::from_fn(|_, _| conditions.noise * gaussian(&mut rng));
        let lost = k > 0 && rng.gen::<f64>() < conditions.frame_loss;
        let (pose, held) = match (lost, held_pose) {
            (true, Some(p)) => (p, true),
            _ => (plant.r_body().matrix() * So3::exp(&xi).matrix(), false),
        };
        // A communication point of the master: every frame, and a held slot with `Hold`, whose
        // command goes out when the session gives up waiting for the frame.
        let point = !held || conditions.lost_frames == LostFrames::Hold;
        let sent = if held { t + conditions.hold_wait } else { t };
        if point && loop_delay >= 1 {
            // Held timing: the command shown now is the last step's.
            let last = *ctl.output();
            pending.push_back((sent + conditions.delay, last.omega_cmd, last.fire));
        }
        if !point && loop_delay <= 0 {
            // Feedthrough timing: the held sample's command is never read; the FMU coasts.
            ctl.coast(t).map_err(|e| TuneError::Flight(e.to_string()))?;
            outcome.samples += 1;
            k += 1;
            continue;
        }
        let out = ctl
            .step(&Measurement {
                delay,
                delay_min,
                ..Measurement::attitude(pose, t)
            })
            .map_err(|e| TuneError::Flight(e.to_string()))?;
        outcome.samples += 1;
        outcome.infeasible += usize::from(!out.governor.feasible);
        outcome.violations += usize::from(violates_constraints(params, &mv, &pose, &out));
        if point && loop_delay <= 0 {
            pending.push_back((sent + conditions.delay, out.omega_cmd, out.fire));
        }
        held_pose = Some(pose);
        k += 1;
    }
    if let Some((t_fire, err)) = arrive(&mut plant, &mut pending, t_stop)? {
        outcome.t_fire = Some(t_fire);
        outcome.error_at_fire = err;
    }
    Ok(outcome)
}

/// A candidate's flights, summarised.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stats {
    /// Flights flown (fewer than planned when the candidate was dropped early).
    pub flights: usize,
    /// Flights that did not fire by the end, fired beyond the error limit, broke a constraint
    /// or (with [`TuneConditions::require_feasible`]) met no admissible reference.
    pub failures: usize,
    /// Latest fire over the flights (s); infinite if any failed.
    pub worst_t_fire: f64,
    /// The tuner's score: the fire time that [`TuneConditions::quantile`] of the flights meet
    /// within the limits (s; a failed flight counts as never fired); infinite if more failed
    /// than the quantile leaves, or if any broke a constraint.
    pub score_t_fire: f64,
    /// Median fire over the flights that fired (s; NaN if none).
    pub median_t_fire: f64,
    /// Largest true error at fire over the flights that fired (rad; NaN if none).
    pub worst_error: f64,
    /// Flights that did not fire at all.
    pub not_fired: usize,
    /// Samples without an admissible reference, over all flights.
    pub infeasible_samples: usize,
    /// Samples breaking a governor constraint, over all flights.
    pub violations: usize,
}

impl Stats {
    fn of(outcomes: &[FlightOutcome], conditions: &TuneConditions) -> Stats {
        let (error_max, require_feasible) = (conditions.error_max, conditions.require_feasible);
        let mut fired: Vec<f64> = outcomes.iter().filter_map(|o| o.t_fire).collect();
        fired.sort_by(f64::total_cmp);
        let failures = outcomes
            .iter()
            .filter(|o| !o.accepted(error_max, require_feasible))
            .count();
        let median_t_fire = match fired.len() {
            0 => f64::NAN,
            n if n % 2 == 1 => fired[n / 2],
            n => 0.5 * (fired[n / 2 - 1] + fired[n / 2]),
        };
        // The fire times within the limits, a failed flight's infinite; no score for a
        // candidate whose governor broke a constraint.
        let mut within: Vec<f64> = outcomes
            .iter()
            .map(|o| match o.t_fire {
                Some(t) if o.accepted(error_max, require_feasible) => t,
                _ => f64::INFINITY,
            })
            .collect();
        within.sort_by(f64::total_cmp);
        let broke = outcomes.iter().any(|o| o.violations > 0);
        // The fire time of the flight `late` from the last.
        let from_last = |late: usize| {
            let fire = within.len().checked_sub(1 + late).map(|i| within[i]);
            fire.filter(|_| !broke).unwrap_or(f64::INFINITY)
        };
        Stats {
            flights: outcomes.len(),
            failures,
            worst_t_fire: from_last(0),
            score_t_fire: from_last(conditions.late_allowed(outcomes.len())),
            median_t_fire,
            worst_error: outcomes
                .iter()
                .filter(|o| o.t_fire.is_some())
                .map(|o| o.error_at_fire)
                .fold(f64::NAN, f64::max),
            not_fired: outcomes.iter().filter(|o| o.t_fire.is_none()).count(),
            infeasible_samples: outcomes.iter().map(|o| o.infeasible).sum(),
            violations: outcomes.iter().map(|o| o.violations).sum(),
        }
    }
}

impl std::fmt::Display for Stats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} flights, {} failed ({} not fired), t_fire score {:.3} s worst {:.3} s median {:.3} \
             s, worst error {:.2} deg, {} infeasible samples, {} constraint violations",
            self.flights,
            self.failures,
            self.not_fired,
            self.score_t_fire,
            self.worst_t_fire,
            self.median_t_fire,
            self.worst_error / DEG,
            self.infeasible_samples,
            self.violations
        )
    }
}

/// The tuner's choice and what it measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tuning {
    /// The chosen gains and `loop_delay`.
    pub gains: Gains,
    /// The controller's parameters for flying the robot: `conditions.base` with the gains and
    /// the fitted plant as its model.
    #[serde(skip)]
    pub params: ControllerParams,
    /// The chosen candidate over every flight.
    pub tuned: Stats,
    /// `ControllerParams::default()` (nominal model, `loop_delay = -1`) in the same flights.
    pub defaults: Stats,
    /// The default gains with the fitted model (`loop_delay = -1`) in the same flights.
    pub default_gains: Stats,
    /// Candidates on the grid.
    pub candidates: usize,
    /// Flights flown by the search (candidates are dropped at their first flight worse than
    /// the best worst case so far).
    pub flights: usize,
    /// Flights per candidate: seeds x robots.
    pub flights_per_candidate: usize,
    /// The score's quantile ([`TuneConditions::quantile`]).
    pub quantile: f64,
    /// How the flights met lost frames ([`TuneConditions::lost_frames`]).
    pub lost_frames: LostFrames,
    /// With `hold`, how overdue a frame was when its slot was held, in mocap periods
    /// ([`TuneConditions::hold_margin`]).
    pub hold_margin: f64,
    /// Wall time of the whole tuning.
    #[serde(skip)]
    pub elapsed: Duration,
}

/// Flies one candidate on every robot and seed; with `bound`, stops at the first flight that
/// breaks a governor constraint, or at the first flight failed or later than the bound beyond
/// the late ones the score allows ([`TuneConditions::quantile`]: a worse score than a
/// candidate already found), and returns `None`; else lowers the bound to its own score. A
/// flight not fired by the bound is flown on to the end, for the candidate's figures.
fn evaluate(
    params: &ControllerParams,
    loop_delay: i32,
    robots: &[(PlantParams, f64)],
    conditions: &TuneConditions,
    bound: Option<&AtomicU64>,
    flown: &AtomicU64,
) -> Result<Option<Vec<FlightOutcome>>, TuneError> {
    let n = robots.len() * conditions.seeds.len();
    let late_allowed = conditions.late_allowed(n);
    let mut late = 0;
    let mut outcomes = Vec::with_capacity(n);
    let accepted =
        |o: &FlightOutcome| o.accepted(conditions.error_max, conditions.require_feasible);
    for (truth, delay) in robots {
        let flight = conditions.flight(*delay);
        for &seed in &conditions.seeds {
            // A candidate within the band of the best score so far is kept (ranked by its worst
            // case among those).
            let cap = bound.map_or(f64::INFINITY, |b| {
                f64::from_bits(b.load(Ordering::Relaxed)) + conditions.band
            });
            let t_stop = conditions.t_end.min(cap + 0.5 * params.h);
            let mut o = fly_until(truth, params, loop_delay, &flight, seed, t_stop)?;
            flown.fetch_add(1, Ordering::Relaxed);
            if bound.is_some() {
                if o.violations > 0 {
                    return Ok(None);
                }
                let is_late = o.t_fire.is_none_or(|t| t > cap + SAME_INSTANT);
                if is_late && o.t_fire.is_none() && t_stop < conditions.t_end {
                    o = fly(truth, params, loop_delay, &flight, seed)?;
                    flown.fetch_add(1, Ordering::Relaxed);
                    if o.violations > 0 {
                        return Ok(None);
                    }
                }
                if is_late || !accepted(&o) {
                    late += 1;
                    if late > late_allowed {
                        return Ok(None);
                    }
                }
            }
            outcomes.push(o);
        }
    }
    if let Some(b) = bound {
        let s = Stats::of(&outcomes, conditions);
        // Non-negative floats order as their bits.
        b.fetch_min(s.score_t_fire.to_bits(), Ordering::Relaxed);
    }
    Ok(Some(outcomes))
}

/// Chooses the controller's parameters for flying `plant` (the fitted robot, which becomes the
/// controller's model) whose commands move it `delay` (s) after they are sent (module docs).
pub fn tune(
    plant: &PlantParams,
    delay: f64,
    conditions: &TuneConditions,
) -> Result<Tuning, TuneError> {
    let start = Instant::now();
    conditions.check(plant, delay)?;
    let base = &conditions.base;
    let robots = conditions.robots(plant, delay);
    let candidates = conditions.grid.candidates(delay, base.h);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(conditions.threads)
        .build()
        .map_err(|e| TuneError::Conditions(format!("thread pool: {e}")))?;
    let bound = AtomicU64::new(f64::INFINITY.to_bits());
    let flown = AtomicU64::new(0);
    let em = conditions.error_max;
    let defaults = Gains::defaults().apply(base, &PlantParams::harpoon_v2());
    let reference = [(defaults, -1), (Gains::defaults().apply(base, plant), -1)];
    let (found, compared) = pool.install(|| {
        let found: Result<Vec<_>, TuneError> = candidates
            .par_iter()
            .with_max_len(1)
            .map(|g| {
                let params = g.apply(base, plant);
                evaluate(
                    &params,
                    g.loop_delay,
                    &robots,
                    conditions,
                    Some(&bound),
                    &flown,
                )
            })
            .collect();
        let compared: Result<Vec<_>, TuneError> = reference
            .par_iter()
            .map(|(p, l)| evaluate(p, *l, &robots, conditions, None, &flown))
            .collect();
        (found, compared)
    });
    let compared = compared?;
    let stats = |o: &Option<Vec<FlightOutcome>>| Stats::of(o.as_deref().unwrap_or(&[]), conditions);
    let (defaults, default_gains) = (stats(&compared[0]), stats(&compared[1]));
    let scored: Vec<(Stats, &Gains)> = found?
        .iter()
        .zip(&candidates)
        .filter_map(|(o, g)| o.as_ref().map(|o| (Stats::of(o, conditions), g)))
        .collect();
    let best = choose(scored, conditions.band);
    let Some((tuned, gains)) = best else {
        return Err(TuneError::NothingAdmissible {
            quantile: conditions.quantile,
            error_max: em,
            candidates: candidates.len(),
            defaults: Box::new(defaults),
            default_gains: Box::new(default_gains),
        });
    };
    Ok(Tuning {
        gains: *gains,
        params: gains.apply(base, plant),
        tuned,
        defaults,
        default_gains,
        candidates: candidates.len(),
        flights: flown.load(Ordering::Relaxed) as usize,
        flights_per_candidate: robots.len() * conditions.seeds.len(),
        quantile: conditions.quantile,
        lost_frames: conditions.lost_frames,
        hold_margin: conditions.hold_margin,
        elapsed: start.elapsed(),
    })
}

/// The winner among scored candidates: of those whose score is within `band` (s) of the best
/// finite score, the earliest worst case; then the better score, the default gains (default
/// timing first), the lower median, the smaller error.
fn choose(scored: Vec<(Stats, &Gains)>, band: f64) -> Option<(Stats, &Gains)> {
    let default = Gains::defaults();
    let best_score = scored
        .iter()
        .map(|(s, _)| s.score_t_fire)
        .fold(f64::INFINITY, f64::min);
    let rank = |g: &Gains| match (g.same_gains_as(&default), g.untold()) {
        (true, true) => 0,
        (true, false) => 1,
        _ => 2,
    };
    // Fire times within SAME_INSTANT are equal.
    let by = |x: f64, y: f64| {
        if (x - y).abs() <= SAME_INSTANT {
            std::cmp::Ordering::Equal
        } else {
            x.total_cmp(&y)
        }
    };
    scored
        .into_iter()
        .filter(|(s, _)| {
            s.score_t_fire.is_finite() && s.score_t_fire <= best_score + band + SAME_INSTANT
        })
        .min_by(|(a, ga), (b, gb)| {
            by(a.worst_t_fire, b.worst_t_fire)
                .then(by(a.score_t_fire, b.score_t_fire))
                .then(rank(ga).cmp(&rank(gb)))
                .then(a.median_t_fire.total_cmp(&b.median_t_fire))
                .then(a.worst_error.total_cmp(&b.worst_error))
        })
}

/// The `[unit.start]` lines that give the controller FMU the tuned parameters (its names):
/// the gains, `loop_delay`, and the `model_*` of the fitted plant where it differs from the
/// FMU's default model (harpoon-v2). It is the whole controller block for the fitted robot:
/// use it instead of the `[unit.start]` of `model.toml`, whose `model_*` it repeats (a key
/// given twice is a TOML error).
pub fn start_toml(tuning: &Tuning) -> String {
    let g = &tuning.gains;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# Controller tuned by `harpoon-bench fit` for the fitted robot: worst fire {:.3} s \
         (median {:.3} s, worst error {:.2} deg) over {} simulated flights; the controller's \
         defaults (nominal model): {}.",
        tuning.tuned.worst_t_fire,
        tuning.tuned.median_t_fire,
        tuning.tuned.worst_error / DEG,
        tuning.tuned.flights,
        if tuning.defaults.worst_t_fire.is_finite() {
            format!("worst fire {:.3} s", tuning.defaults.worst_t_fire)
        } else {
            format!(
                "{} of {} flights failed",
                tuning.defaults.failures, tuning.defaults.flights
            )
        }
    );
    let _ = writeln!(t, "[unit.start]");
    let _ = writeln!(t, "rho = {:?}", g.rho);
    for (axis, k) in ["x", "y", "z"].iter().zip(g.k_r) {
        let _ = writeln!(t, "K_R_{axis} = {k:?}");
    }
    let _ = writeln!(t, "K_omega = {:?}", g.k_omega);
    let _ = writeln!(
        t,
        "gov_theta_max = {:?} # {:.1} deg",
        g.gov_theta_max,
        g.gov_theta_max / DEG
    );
    let _ = writeln!(t, "gov_rate_margin = {:?}", g.gov_rate_margin);
    let _ = writeln!(t, "rate_gain = {:?}", g.rate_gain);
    let _ = writeln!(t, "servo_lead = {}", g.servo_lead);
    let _ = writeln!(
        t,
        "fire_angle = {:?} # {:.2} deg",
        g.fire_angle,
        g.fire_angle / DEG
    );
    let _ = writeln!(t, "fire_rate_max = {:?}", g.fire_rate_max);
    let _ = writeln!(t, "loop_delay = {}", g.loop_delay);
    let _ = writeln!(t, "command_delay = {:?} # s", g.command_delay);
    for (name, v) in changed_parameters(&tuning.params.model, &PlantParams::harpoon_v2()) {
        let _ = writeln!(t, "model_{name} = {v:e}");
    }
    t
}

#[cfg(test)]
mod tests {
    use super::{choose, FlightOutcome, Gains, Stats, TuneConditions, DEG};

    fn stats(score: f64, worst: f64, median: f64) -> Stats {
        Stats {
            flights: 72,
            failures: 0,
            worst_t_fire: worst,
            score_t_fire: score,
            median_t_fire: median,
            worst_error: 0.03,
            not_fired: 0,
            infeasible_samples: 0,
            violations: 0,
        }
    }

    /// The flights' own handling of lost frames is tuned for when they share it.
    #[test]
    fn the_flights_lost_frame_handling_is_tuned_for_when_they_share_it() {
        use harpoon_hil::session::LostFrames::{Hold, Wait};
        let base = || TuneConditions::default();
        let (c, note) = base().measured_loop(&[Some((Hold, 0.25)), Some((Hold, 0.25))]);
        assert_eq!((c.lost_frames, c.hold_margin, note), (Hold, 0.25, None));
        assert_eq!(c.flight(0.005).hold_wait, 0.25 * c.base.h);
        let (c, note) = base().measured_loop(&[Some((Wait, 0.5))]);
        assert_eq!((c.lost_frames, note), (Wait, None));
        // Simulated runs record none: the defaults, nothing to say.
        let (c, note) = base().measured_loop(&[None, None]);
        assert_eq!((c.lost_frames, c.hold_margin, note), (Hold, 0.5, None));
        // Flights that differ, or only some recorded: the defaults, said so.
        for loops in [
            vec![Some((Hold, 0.25)), Some((Hold, 0.5))],
            vec![Some((Hold, 0.25)), None],
        ] {
            let (c, note) = base().measured_loop(&loops);
            assert_eq!((c.lost_frames, c.hold_margin), (Hold, 0.5));
            assert!(note.unwrap().contains("differ"));
        }
    }

    /// A failed flight counts as late in the score, within the share the quantile leaves; a
    /// broken governor constraint leaves no score.
    #[test]
    fn a_failed_flight_counts_as_late_and_a_broken_constraint_as_no_score() {
        let c = TuneConditions::default();
        // 20 flights at 0.9: two may be late.
        let fired = |t: f64, err_deg: f64| FlightOutcome {
            t_fire: Some(t),
            error_at_fire: err_deg * DEG,
            samples: 50,
            infeasible: 0,
            violations: 0,
        };
        let mut flights: Vec<FlightOutcome> = (0..20)
            .map(|i| fired((200 + i) as f64 / 1000.0, 1.0))
            .collect();
        let s = Stats::of(&flights, &c);
        assert_eq!((s.failures, s.score_t_fire), (0, 0.217));
        // One flight beyond 3 deg and one never fired: both late, the score the last in time.
        flights[0] = fired(0.2, 4.0);
        flights[1].t_fire = None;
        let s = Stats::of(&flights, &c);
        assert_eq!((s.failures, s.not_fired), (2, 1));
        assert_eq!(s.score_t_fire, 0.219);
        assert_eq!(s.worst_t_fire, f64::INFINITY);
        // A third failure (no admissible reference) is one more than the quantile leaves.
        flights[2].infeasible = 1;
        assert_eq!(Stats::of(&flights, &c).score_t_fire, f64::INFINITY);
        let lenient = TuneConditions {
            require_feasible: false,
            ..TuneConditions::default()
        };
        assert_eq!(Stats::of(&flights, &lenient).score_t_fire, 0.219);
        // A broken constraint anywhere: no score.
        flights[2].infeasible = 0;
        flights[5].violations = 1;
        assert_eq!(Stats::of(&flights, &c).score_t_fire, f64::INFINITY);
    }

    /// Issue 13's two candidates (tuner flights on the fitted robot): the long tail loses
    /// within the band and wins without one; outside the band the score decides.
    #[test]
    fn within_the_band_the_earlier_worst_case_wins() {
        let (mut steady, mut tailed, mut late) =
            (Gains::defaults(), Gains::defaults(), Gains::defaults());
        steady.rho = 0.25;
        tailed.rho = 0.3;
        late.rho = 0.35;
        let scored = || {
            vec![
                (stats(0.2801, 0.2901, 0.2354), &steady),
                (stats(0.2751, 0.4851, 0.2276), &tailed),
                (stats(0.2951, 0.2960, 0.2900), &late),
                (stats(f64::INFINITY, f64::INFINITY, 0.2), &late),
            ]
        };
        assert_eq!(choose(scored(), 0.005).unwrap().1.rho, 0.25);
        assert_eq!(choose(scored(), 0.0).unwrap().1.rho, 0.3);
        assert_eq!(choose(scored(), 0.1).unwrap().1.rho, 0.25);
        assert!(choose(vec![(stats(f64::INFINITY, 0.3, 0.2), &late)], 0.005).is_none());
    }
}
