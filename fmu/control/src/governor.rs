//! The reference governor of DESIGN section 5 step 3 (paper section IV.B, after Gilbert and
//! Kolmanovsky): it moves the reference `Gamma` along the geodesic towards the desired attitude
//! `R_d`,
//!
//! `Gamma[k] = exp(alpha log(R_d Gamma[k-1]^T)) Gamma[k-1]`, `alpha` in `[0, 1]`,
//!
//! taking the largest `alpha` (bounded bisection) for which the one-step prediction made by the
//! caller keeps every constraint:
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
    /// Bisection steps on `alpha` (resolution `2^-iterations`).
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
    /// `brakes` the braking directions the retreat may use (body frame, tried in order).
    /// `predict(Gamma)` returns the constraint values of a candidate. Tries `alpha = 1`, then
    /// `alpha = 0`, then bisects between the largest admissible and the smallest inadmissible
    /// `alpha` found. If `alpha = 0` is already inadmissible, it retreats (module docs).
    pub fn step(
        &self,
        gamma_prev: &So3,
        r_d: &So3,
        r_m: &So3,
        brakes: &[Vector3<f64>],
        mut predict: impl FnMut(&So3) -> Prediction,
    ) -> (So3, GovernorReport) {
        let w = (*r_d * gamma_prev.transpose()).log();
        let total = w.norm();
        let mut evaluations = 0;
        let mut eval = |alpha: f64| {
            evaluations += 1;
            let g = Self::candidate(gamma_prev, &w, alpha);
            let p = predict(&g);
            (g, p)
        };
        let (g1, p1) = eval(1.0);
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
            );
        }
        let (g0, p0) = eval(0.0);
        if !p0.admissible(&self.limits) {
            return self.retreat(gamma_prev, r_d, r_m, brakes, predict, evaluations);
        }
        let (mut lo, mut hi) = (0.0, 1.0);
        let mut best = (g0, p0);
        for _ in 0..self.limits.iterations {
            let mid = 0.5 * (lo + hi);
            let (g, p) = eval(mid);
            if p.admissible(&self.limits) {
                lo = mid;
                best = (g, p);
            } else {
                hi = mid;
            }
        }
        (
            best.0,
            GovernorReport {
                alpha: lo,
                feasible: true,
                prediction: best.1,
                evaluations,
                remaining: (1.0 - lo) * total,
                retreat: 0.0,
            },
        )
    }

    /// The retreat: the smallest admissible `s` in `(0, 2]` along the path of
    /// [`ReferenceGovernor::retreat_candidate`], by bisection.
    fn retreat(
        &self,
        gamma_prev: &So3,
        r_d: &So3,
        r_m: &So3,
        brakes: &[Vector3<f64>],
        mut predict: impl FnMut(&So3) -> Prediction,
        mut evaluations: u32,
    ) -> (So3, GovernorReport) {
        let w = (*r_m * gamma_prev.transpose()).log();
        // Just inside the bound, so that round-off cannot put the braking reference outside.
        let scale = self.limits.theta_max * (1.0 - 1e-9);
        let unit = |v: &Vector3<f64>| v.try_normalize(1e-12).unwrap_or_else(Vector3::zeros) * scale;
        let mut b = brakes.first().map(unit).unwrap_or_else(Vector3::zeros);
        let mut eval = |s: f64, b: &Vector3<f64>| {
            evaluations += 1;
            let g = Self::retreat_candidate(gamma_prev, r_m, &w, b, s);
            let p = predict(&g);
            (g, p)
        };
        let (g1, p1) = eval(1.0, &b);
        let (mut lo, mut hi, mut best, feasible) = if p1.admissible(&self.limits) {
            (0.0, 1.0, (g1, p1), true)
        } else {
            // Full braking along each direction in turn; the first admissible one is refined.
            let mut found = None;
            for d in brakes.iter().map(unit) {
                let (g2, p2) = eval(2.0, &d);
                let ok = p2.admissible(&self.limits);
                if found.is_none() || ok {
                    b = d;
                    found = Some((g2, p2, ok));
                }
                if ok {
                    break;
                }
            }
            let (g2, p2, ok) = found.unwrap_or((g1, p1, false));
            (1.0, 2.0, (g2, p2), ok)
        };
        if feasible {
            for _ in 0..self.limits.iterations {
                let mid = 0.5 * (lo + hi);
                let (g, p) = eval(mid, &b);
                if p.admissible(&self.limits) {
                    hi = mid;
                    best = (g, p);
                } else {
                    lo = mid;
                }
            }
        }
        let remaining = r_d.angle_to(&best.0);
        (
            best.0,
            GovernorReport {
                alpha: 0.0,
                feasible,
                prediction: best.1,
                evaluations,
                remaining,
                retreat: hi,
            },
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
        let (g, rep) = gov.step(&r_m, &r_d, &r_m, &[], |g| Prediction {
            angle: r_m.angle_to(g),
            cmd_norm: 0.0,
            mv_margin: 1.0,
        });
        assert!(rep.feasible);
        assert!((rep.alpha - 0.5 / PI).abs() < 1e-8, "{}", rep.alpha);
        assert!(g.angle_to(&r_m) <= 0.5);
        // The exact half turn is taken about +y (the Euler axis).
        assert!((g.matrix() - So3::ry(0.5).matrix()).norm() < 1e-7);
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
        let (g, rep) = gov.step(&prev, &So3::ry(1.0), &r_m, &[], predict);
        assert!(rep.feasible);
        assert_eq!(rep.alpha, 0.0);
        assert!((rep.retreat - 0.75).abs() < 1e-8, "{}", rep.retreat);
        assert!((g.angle_to(&r_m) - 0.1).abs() < 1e-8);
        // Nothing admissible: full braking, reported infeasible.
        let brake = Vector3::new(0.0, 0.0, 3.0);
        let (g, rep) = gov.step(&prev, &So3::ry(1.0), &r_m, &[brake], |_| Prediction {
            angle: 0.0,
            cmd_norm: 2.0,
            mv_margin: 1.0,
        });
        assert!(!rep.feasible);
        assert_eq!(rep.retreat, 2.0);
        assert!((g.matrix() - (r_m * So3::rz(-0.5)).matrix()).norm() < 1e-8);
    }
}
