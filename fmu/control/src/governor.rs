//! The reference governor of DESIGN section 5 step 3 (paper section IV.B, after Gilbert and
//! Kolmanovsky): it moves the reference `Gamma` along the geodesic towards the desired attitude
//! `R_d`,
//!
//! `Gamma[k] = exp(alpha log(R_d Gamma[k-1]^T)) Gamma[k-1]`, `alpha` in `[0, 1]`,
//!
//! taking the largest `alpha` on the grid of spacing `2^-iterations` for which the one-step
//! prediction made by the caller keeps every constraint (the point a bisection of `iterations`
//! steps ends on, found by interpolating the constraints' slacks: `GridSearch`; only
//! evaluated, admissible candidates are ever chosen):
//!
//! - the angle between `Gamma` and the measured attitude stays `<= theta_max` (the geometric
//!   controller has an unstable equilibrium at an error of pi: a raw 180 deg step never moves);
//! - the predicted joint-rate command stays `<= cmd_limit` (a fraction of `omega_max`);
//! - the Moser-Veselov existence condition (paper eq. 4) holds for the predicted momentum:
//!   the smallest eigenvalue of `(h hat Pi)^2 + 4 J_d^2` is `>= 0`.
//!
//! At an angle of exactly pi the log takes the axis of the Euler construction ([`So3::log`]).
//!
//! Retreat (an extension of the paper's rule): the prediction is one step ahead, so holding the
//! reference (`alpha = 0`) can itself be inadmissible, e.g. when the bob passes its folded
//! position, the body stalls and the integrated command keeps growing. Then the reference
//! retreats along the geodesic towards the measured attitude,
//! `Gamma[k] = exp(s log(R_m Gamma[k-1]^T)) Gamma[k-1]`, `s` in `(0, 1]`, and if even
//! `Gamma = R_m` is inadmissible (eq. 4 binds on the rate the body already has) on to a braking
//! reference `R_m exp(-(s - 1) theta_max b)`, `s` in `(1, 2]`, whose error opposes a braking
//! direction `b` given by the caller (tried in turn if several); the smallest admissible `s` is
//! taken, and `s = 2` reported infeasible if none is.
//! The governor knows nothing of the controller: the caller passes the prediction as a closure.

use harpoon_dynamics::so3::So3;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The governor's bounds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GovernorLimits {
    /// Largest angle between `Gamma` and the measured attitude (rad).
    pub theta_max: f64,
    /// Largest predicted joint-rate command norm (rad/s).
    pub cmd_limit: f64,
    /// Resolution of the search: `alpha` (and the retreat's `s`) on the grid of spacing
    /// `2^-iterations`, the resolution of as many bisection steps.
    pub iterations: u32,
}

/// What the caller predicts for one candidate reference.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Prediction {
    /// Angle between the candidate `Gamma` and the measured attitude (rad).
    pub angle: f64,
    /// Norm of the joint-rate command the allocation would send, before its clamp (rad/s).
    pub cmd_norm: f64,
    /// Smallest eigenvalue of `(h hat Pi)^2 + 4 J_d^2` for the predicted momentum (kg^2 m^4);
    /// eq. 4 holds iff it is `>= 0`.
    pub mv_margin: f64,
}

impl Prediction {
    /// Whether every constraint holds: `angle <= theta_max`, `cmd_norm <= cmd_limit`,
    /// `mv_margin >= 0` (a NaN anywhere is a violation).
    pub fn admissible(&self, limits: &GovernorLimits) -> bool {
        self.angle <= limits.theta_max && self.cmd_norm <= limits.cmd_limit && self.mv_margin >= 0.0
    }
}

/// The governor's decision at one sample, with the constraint values of the reference it chose:
/// the per-step diagnostics that tests assert on.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct GovernorReport {
    /// The step taken along the geodesic, in `[0, 1]`.
    pub alpha: f64,
    /// Whether the chosen reference meets every constraint. `false` only when even `alpha = 0`
    /// (holding the previous reference) violates one: the reference is then held.
    pub feasible: bool,
    /// Constraint values predicted for the chosen reference.
    pub prediction: Prediction,
    /// Predictions evaluated in the search.
    pub evaluations: u32,
    /// Angle still to go from the chosen reference to `R_d` (rad).
    pub remaining: f64,
    /// Retreat `s` in `[0, 2]`: towards the measured attitude up to 1, braking beyond (0 unless
    /// `alpha = 0` was inadmissible).
    pub retreat: f64,
}

/// The search for the largest admissible grid point `j` in `(lo, hi)`, `alpha = j / cells`,
/// between an admissible `lo` and an inadmissible `hi`: the point bisection would end on when
/// admissibility is an interval in `alpha` (it is on a flip: every constraint grows with the step
/// taken), found with fewer predictions. Each constraint's slack (`theta_max - angle`,
/// `cmd_limit - cmd_norm`, `mv_margin`) is interpolated linearly between the bracket's ends
/// (regula falsi, Illinois-weighted so that a curved slack does not pin one end); the first
/// crossing, rounded down to the grid, is tried next. A step that fails to halve the bracket is
/// followed by a bisection step after [`GridSearch::PATIENCE`] of them, which bounds the worst
/// case at a few times bisection's `log2(cells)` predictions (typically 3 to 5 instead of 12). Only evaluated points move the bracket's ends, so
/// `lo` is always a point whose prediction was admissible.
#[derive(Debug, Clone)]
struct GridSearch {
    limits: GovernorLimits,
    cells: u64,
    lo: u64,
    hi: u64,
    slack_lo: [f64; 3],
    slack_hi: [f64; 3],
    /// Illinois weights of the ends' slacks: halved for an end kept twice in a row.
    weight_lo: f64,
    weight_hi: f64,
    /// Which end the last prediction replaced (`true`: `lo`).
    last_was_lo: Option<bool>,
    /// Interpolation steps in a row that did not halve the bracket (at [`GridSearch::PATIENCE`]
    /// the next step bisects).
    slow_steps: u32,
}

impl GridSearch {
    /// Slow interpolation steps tolerated in a row before a bisection step.
    const PATIENCE: u32 = 3;

    fn new(cells: u64, at_lo: Prediction, at_hi: Prediction, limits: &GovernorLimits) -> Self {
        GridSearch {
            limits: *limits,
            cells,
            lo: 0,
            hi: cells,
            slack_lo: Self::slacks(&at_lo, limits),
            slack_hi: Self::slacks(&at_hi, limits),
            weight_lo: 1.0,
            weight_hi: 1.0,
            last_was_lo: None,
            slow_steps: 0,
        }
    }

    /// The constraints' slacks: all `>= 0` exactly when the prediction is admissible.
    fn slacks(p: &Prediction, limits: &GovernorLimits) -> [f64; 3] {
        [
            limits.theta_max - p.angle,
            limits.cmd_limit - p.cmd_norm,
            p.mv_margin,
        ]
    }

    /// The next grid point to predict, `None` once `lo` and `hi` are neighbours.
    fn next_point(&mut self) -> Option<u64> {
        if self.hi - self.lo <= 1 {
            return None;
        }
        let mid = self.lo + (self.hi - self.lo) / 2;
        if self.slow_steps >= Self::PATIENCE {
            self.slow_steps = 0;
            return Some(mid);
        }
        // The first crossing of a slack that is violated at `hi`, on the linear model.
        let width = (self.hi - self.lo) as f64;
        let mut crossing = f64::INFINITY;
        for (&a, &b) in self.slack_lo.iter().zip(&self.slack_hi) {
            if b < 0.0 {
                let (a, b) = (self.weight_lo * a, self.weight_hi * b);
                crossing = crossing.min(a / (a - b));
            }
        }
        if !(0.0..=1.0).contains(&crossing) {
            // A NaN slack (or round-off): no model, bisect.
            return Some(mid);
        }
        let j = self.lo + (crossing * width).floor() as u64;
        let j = j.clamp(self.lo + 1, self.hi - 1);
        // Counted as slow unless it halves the bracket whichever way it goes.
        let worst = (j - self.lo).max(self.hi - j);
        if 2 * worst > self.hi - self.lo {
            self.slow_steps += 1;
        } else {
            self.slow_steps = 0;
        }
        Some(j)
    }

    /// Records the prediction at grid point `j`; returns whether it was admissible (then `j` is
    /// the new `lo`).
    fn record(&mut self, j: u64, p: Prediction) -> bool {
        debug_assert!(self.lo < j && j < self.hi && self.hi <= self.cells);
        let slacks = Self::slacks(&p, &self.limits);
        let admissible = p.admissible(&self.limits);
        if admissible {
            self.lo = j;
            self.slack_lo = slacks;
            self.weight_lo = 1.0;
            if self.last_was_lo == Some(true) {
                self.weight_hi *= 0.5;
            }
        } else {
            self.hi = j;
            self.slack_hi = slacks;
            self.weight_hi = 1.0;
            if self.last_was_lo == Some(false) {
                self.weight_lo *= 0.5;
            }
        }
        self.last_was_lo = Some(admissible);
        admissible
    }
}

/// The reference governor: the limits and the geodesic search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReferenceGovernor {
    /// Its bounds.
    pub limits: GovernorLimits,
}

impl ReferenceGovernor {
    /// A governor with these bounds.
    pub fn new(limits: GovernorLimits) -> Self {
        ReferenceGovernor { limits }
    }

    /// `exp(alpha w) Gamma[k-1]` with `w = log(R_d Gamma[k-1]^T)`.
    pub fn candidate(gamma_prev: &So3, w: &Vector3<f64>, alpha: f64) -> So3 {
        So3::exp(&(alpha * w)) * *gamma_prev
    }

    /// One governor step from `gamma_prev` towards `r_d`, with `r_m` the measured attitude and
    /// `brakes` the braking directions the retreat may use (body frame, tried in order; computed
    /// only if the retreat needs them). `predict(Gamma)` returns the constraint values of a
    /// candidate. Tries `alpha = 1`, then `alpha = 0`, then searches the grid
    /// `alpha = j / 2^iterations` for the largest admissible `j` (`GridSearch`: the grid point
    /// bisection would end on, found by interpolating the constraint slacks). The reference
    /// returned is always one whose prediction was evaluated admissible. If `alpha = 0` is
    /// already inadmissible, it retreats (module docs).
    pub fn step<B: AsRef<[Vector3<f64>]>>(
        &self,
        gamma_prev: &So3,
        r_d: &So3,
        r_m: &So3,
        brakes: impl FnOnce() -> B,
        mut predict: impl FnMut(&So3) -> Prediction,
    ) -> (So3, GovernorReport) {
        let (g, report, ()) = self.step_with(gamma_prev, r_d, r_m, brakes, |g| (predict(g), ()));
        (g, report)
    }

    /// [`ReferenceGovernor::step`] where `predict` also returns what the caller computed on
    /// the way for a candidate (`X`: the controller's demand and command), returned for the
    /// chosen reference so that the caller need not compute it again.
    pub fn step_with<B: AsRef<[Vector3<f64>]>, X: Copy>(
        &self,
        gamma_prev: &So3,
        r_d: &So3,
        r_m: &So3,
        brakes: impl FnOnce() -> B,
        mut predict: impl FnMut(&So3) -> (Prediction, X),
    ) -> (So3, GovernorReport, X) {
        let w = (*r_d * gamma_prev.transpose()).log();
        let total = w.norm();
        let mut evaluations = 0;
        let mut eval = |alpha: f64| {
            evaluations += 1;
            let g = Self::candidate(gamma_prev, &w, alpha);
            let (p, x) = predict(&g);
            (g, p, x)
        };
        let (g1, p1, x1) = eval(1.0);
        if p1.admissible(&self.limits) {
            return (
                g1,
                GovernorReport {
                    alpha: 1.0,
                    feasible: true,
                    prediction: p1,
                    evaluations,
                    remaining: 0.0,
                    retreat: 0.0,
                },
                x1,
            );
        }
        let (g0, p0, x0) = eval(0.0);
        if !p0.admissible(&self.limits) {
            let brakes = brakes();
            let (g, report, x) =
                self.retreat(gamma_prev, r_m, brakes.as_ref(), predict, p0, evaluations);
            let remaining = r_d.angle_to(&g);
            return (
                g,
                GovernorReport {
                    remaining,
                    ..report
                },
                x,
            );
        }
        let cells = 1u64 << self.limits.iterations;
        let mut search = GridSearch::new(cells, p0, p1, &self.limits);
        let mut best = (g0, p0, x0);
        while let Some(j) = search.next_point() {
            let (g, p, x) = eval(j as f64 / cells as f64);
            if search.record(j, p) {
                best = (g, p, x);
            }
        }
        let alpha = search.lo as f64 / cells as f64;
        (
            best.0,
            GovernorReport {
                alpha,
                feasible: true,
                prediction: best.1,
                evaluations,
                remaining: (1.0 - alpha) * total,
                retreat: 0.0,
            },
            best.2,
        )
    }

    /// The retreat: the smallest admissible `s` in `(0, 2]` on the grid of spacing
    /// `2^-iterations` along the path of [`ReferenceGovernor::retreat_candidate`] (the point
    /// bisection would end on, by [`GridSearch`]). `at_zero` is the prediction at `s = 0`
    /// (holding `Gamma[k-1]`, inadmissible).
    fn retreat<X: Copy>(
        &self,
        gamma_prev: &So3,
        r_m: &So3,
        brakes: &[Vector3<f64>],
        mut predict: impl FnMut(&So3) -> (Prediction, X),
        at_zero: Prediction,
        mut evaluations: u32,
    ) -> (So3, GovernorReport, X) {
        let w = (*r_m * gamma_prev.transpose()).log();
        // Just inside the bound, so that round-off cannot put the braking reference outside.
        let scale = self.limits.theta_max * (1.0 - 1e-9);
        let unit = |v: &Vector3<f64>| v.try_normalize(1e-12).unwrap_or_else(Vector3::zeros) * scale;
        let mut b = brakes.first().map(unit).unwrap_or_else(Vector3::zeros);
        let mut eval = |s: f64, b: &Vector3<f64>| {
            evaluations += 1;
            let g = Self::retreat_candidate(gamma_prev, r_m, &w, b, s);
            let (p, x) = predict(&g);
            (g, p, x)
        };
        let (g1, p1, x1) = eval(1.0, &b);
        // The bracket `[s_lo, s_lo + 1]`: inadmissible at `s_lo`, admissible at its other end.
        let (s_lo, at_lo, mut best, feasible) = if p1.admissible(&self.limits) {
            (0.0, at_zero, (g1, p1, x1), true)
        } else {
            // Full braking along each direction in turn; the first admissible one is refined.
            let mut found = None;
            for d in brakes.iter().map(unit) {
                let (g2, p2, x2) = eval(2.0, &d);
                let ok = p2.admissible(&self.limits);
                if found.is_none() || ok {
                    b = d;
                    found = Some((g2, p2, x2, ok));
                }
                if ok {
                    break;
                }
            }
            let (g2, p2, x2, ok) = found.unwrap_or((g1, p1, x1, false));
            (1.0, p1, (g2, p2, x2), ok)
        };
        // The smallest admissible grid point `s = s_lo + k / cells`, by the grid search run from
        // the admissible end (`j = cells - k`).
        let cells = 1u64 << self.limits.iterations;
        let s_at = |j: u64| s_lo + (cells - j) as f64 / cells as f64;
        let mut retreat = s_lo + 1.0;
        if feasible {
            let mut search = GridSearch::new(cells, best.1, at_lo, &self.limits);
            while let Some(j) = search.next_point() {
                let (g, p, x) = eval(s_at(j), &b);
                if search.record(j, p) {
                    best = (g, p, x);
                }
            }
            retreat = s_at(search.lo);
        }
        (
            best.0,
            GovernorReport {
                alpha: 0.0,
                feasible,
                prediction: best.1,
                evaluations,
                // Set by `step`, which knows `R_d`.
                remaining: f64::NAN,
                retreat,
            },
            best.2,
        )
    }

    /// The retreat path: for `s` in `[0, 1]` the geodesic from `Gamma[k-1]` to `R_m`,
    /// `exp(s w) Gamma[k-1]`, `w = log(R_m Gamma[k-1]^T)`; for `s` in `(1, 2]` the braking
    /// reference `R_m exp(-(s - 1) b)`, `b` = `theta_max` times the unit measured rate: an
    /// attitude error that opposes the body's motion.
    pub fn retreat_candidate(
        gamma_prev: &So3,
        r_m: &So3,
        w: &Vector3<f64>,
        b: &Vector3<f64>,
        s: f64,
    ) -> So3 {
        if s <= 1.0 {
            Self::candidate(gamma_prev, w, s)
        } else {
            *r_m * So3::exp(&(-(s - 1.0) * b))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn takes_the_largest_step_that_keeps_the_angle_bound() {
        let gov = ReferenceGovernor::new(GovernorLimits {
            theta_max: 0.5,
            cmd_limit: 1.0,
            iterations: 30,
        });
        let r_m = So3::identity();
        let r_d = So3::ry(PI);
        let (g, rep) = gov.step(
            &r_m,
            &r_d,
            &r_m,
            || [],
            |g| Prediction {
                angle: r_m.angle_to(g),
                cmd_norm: 0.0,
                mv_margin: 1.0,
            },
        );
        assert!(rep.feasible);
        assert!((rep.alpha - 0.5 / PI).abs() < 1e-8, "{}", rep.alpha);
        assert!(g.angle_to(&r_m) <= 0.5);
        // The exact half turn is taken about +y (the Euler axis).
        assert!((g.matrix() - So3::ry(0.5).matrix()).norm() < 1e-7);
    }

    /// The search it replaced: bisection on `alpha` between the admissible `alpha = 0` and the
    /// inadmissible `alpha = 1`.
    fn bisection(iterations: u32, admissible: impl Fn(f64) -> bool) -> f64 {
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..iterations {
            let mid = 0.5 * (lo + hi);
            if admissible(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// Bisection's grid point, with fewer predictions, whenever admissibility is an interval in
    /// `alpha`: straight, curved and kinked slacks, one or several constraints binding, a
    /// command that is violated only in the middle of the path (as on a flip, where the error
    /// at `alpha = 1`, a half turn, gives no torque). On an admissible set that is not an
    /// interval the answer may differ, but it is admissible.
    #[test]
    fn the_grid_search_ends_on_the_bisection_point_with_fewer_predictions() {
        let limits = GovernorLimits {
            theta_max: 1.0,
            cmd_limit: 1.0,
            iterations: 12,
        };
        let gov = ReferenceGovernor::new(limits);
        let r_m = So3::identity();
        let r_d = So3::ry(3.0);
        let (mut ours, mut theirs) = (0, 0);
        let mut seed = 11u64;
        let mut uniform = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for case in 0..400 {
            // The candidate's angle from R_m is 3 alpha; the constraints as functions of it.
            let (a, b, c) = (uniform(), uniform(), uniform());
            let cross = 0.05 + 0.9 * a;
            let interval = case % 4 != 3;
            // Where the angle bound binds: at `cross` or beyond.
            let angle_cross = cross + 0.3 * c * (1.0 - cross);
            let shape = move |x: f64| -> Prediction {
                let s = x / 3.0;
                let cmd = match case % 4 {
                    // Convex and concave slacks crossing at `cross`.
                    0 => (s / cross).powf(0.3 + 3.0 * b),
                    // A bump: violated from `cross` to beyond the angle bound only.
                    1 => (1.0 + 10.0 * (s - cross) * (angle_cross + 0.1 - s)).max(0.0),
                    // A kink where another constraint takes over.
                    2 => (s / cross).max(0.5 + 0.4 * c),
                    // Not an interval: admissible, then not, then admissible again.
                    _ => {
                        if (s - cross).abs() < 0.02 {
                            2.0
                        } else {
                            s / (cross + 0.3).min(0.99) * 0.9
                        }
                    }
                };
                Prediction {
                    angle: s / angle_cross,
                    cmd_norm: cmd,
                    mv_margin: 1.0,
                }
            };
            let predict = |g: &So3| shape(r_m.angle_to(g));
            let admissible = |alpha: f64| {
                let g = ReferenceGovernor::candidate(&r_m, &(r_d * r_m.transpose()).log(), alpha);
                predict(&g).admissible(&limits)
            };
            if admissible(1.0) || !admissible(0.0) {
                continue;
            }
            let (g, rep) = gov.step(&r_m, &r_d, &r_m, || [], predict);
            assert!(rep.feasible && rep.prediction.admissible(&limits), "{case}");
            assert_eq!(
                predict(&g),
                rep.prediction,
                "{case}: the reported prediction"
            );
            let want = bisection(limits.iterations, admissible);
            if interval {
                assert_eq!(rep.alpha, want, "case {case}");
                // Bisection: alpha = 1, alpha = 0 and 12 midpoints.
                ours += rep.evaluations;
                theirs += 2 + limits.iterations;
            }
        }
        // Strongly curved and kinked slacks here (63 %); 30-40 % of bisection's on a flip.
        assert!(
            theirs > 0 && 4 * ours < 3 * theirs,
            "{ours} vs {theirs} predictions"
        );
    }

    #[test]
    fn retreats_towards_the_measurement_when_holding_is_inadmissible() {
        let gov = ReferenceGovernor::new(GovernorLimits {
            theta_max: 0.5,
            cmd_limit: 1.0,
            iterations: 30,
        });
        let prev = So3::rx(0.4);
        let r_m = So3::identity();
        // The "command" grows with the error angle: admissible below 0.1 rad.
        let predict = |g: &So3| Prediction {
            angle: g.angle_to(&r_m),
            cmd_norm: 10.0 * g.angle_to(&r_m),
            mv_margin: 1.0,
        };
        let (g, rep) = gov.step(&prev, &So3::ry(1.0), &r_m, || [], predict);
        assert!(rep.feasible);
        assert_eq!(rep.alpha, 0.0);
        assert!((rep.retreat - 0.75).abs() < 1e-8, "{}", rep.retreat);
        assert!((g.angle_to(&r_m) - 0.1).abs() < 1e-8);
        // Nothing admissible: full braking, reported infeasible.
        let brake = Vector3::new(0.0, 0.0, 3.0);
        let (g, rep) = gov.step(
            &prev,
            &So3::ry(1.0),
            &r_m,
            || [brake],
            |_| Prediction {
                angle: 0.0,
                cmd_norm: 2.0,
                mv_margin: 1.0,
            },
        );
        assert!(!rep.feasible);
        assert_eq!(rep.retreat, 2.0);
        assert!((g.matrix() - (r_m * So3::rz(-0.5)).matrix()).norm() < 1e-8);
    }

    /// `step_with` returns the payload computed with the chosen reference's own prediction
    /// (here the candidate itself, and the evaluation's index) on each path: `alpha = 1`, the
    /// search, the retreat's search and the infeasible retreat.
    #[test]
    fn the_payload_returned_is_the_chosen_candidates() {
        let gov = ReferenceGovernor::new(GovernorLimits {
            theta_max: 0.5,
            cmd_limit: 1.0,
            iterations: 30,
        });
        let r_m = So3::identity();
        let brake = Vector3::new(0.0, 0.0, 3.0);
        // (Gamma[k-1], R_d, command per rad of angle, command offset, the path taken)
        let cases = [
            (r_m, So3::ry(0.3), 0.0, 0.0, "alpha = 1"),
            (r_m, So3::ry(PI), 0.0, 0.0, "search"),
            (So3::rx(0.4), So3::ry(1.0), 10.0, 0.0, "retreat"),
            (So3::rx(0.4), So3::ry(1.0), 0.0, 2.0, "infeasible"),
        ];
        for (prev, r_d, gain, offset, path) in cases {
            let prediction = |g: &So3| Prediction {
                angle: g.angle_to(&r_m),
                cmd_norm: gain * g.angle_to(&r_m) + offset,
                mv_margin: 1.0,
            };
            let mut k = 0;
            let (g, rep, (payload, index)) = gov.step_with(
                &prev,
                &r_d,
                &r_m,
                || [brake],
                |g| {
                    k += 1;
                    (prediction(g), (*g, k))
                },
            );
            let taken = match rep {
                r if !r.feasible => "infeasible",
                r if r.retreat > 0.0 => "retreat",
                r if r.alpha == 1.0 => "alpha = 1",
                _ => "search",
            };
            assert_eq!(taken, path, "{rep:?}");
            assert_eq!(payload, g, "{path}");
            assert!((1..=rep.evaluations).contains(&index), "{path}: {rep:?}");
            assert_eq!(rep.prediction, prediction(&g), "{path}");
            let plain = gov.step(&prev, &r_d, &r_m, || [brake], prediction);
            assert_eq!(plain, (g, rep), "{path}");
        }
    }
}
