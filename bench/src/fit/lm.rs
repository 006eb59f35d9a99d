//! Levenberg-Marquardt for small nonlinear least-squares problems whose residuals come from a
//! simulation: `min_x 1/2 |r(x)|^2`, `x` of a few parameters, `r` of thousands of samples, the
//! Jacobian by central differences (a simulation has no analytic derivative at hand, and the
//! forward sensitivities of the LGVI through its Newton solve would cost as much as the two
//! extra runs per parameter). Written here rather than taken from a crate: the problems are
//! tiny (n <= 10), the step is a 10x10 Cholesky solve, and what matters is the covariance at
//! the solution and clear failure reports, which the crates leave to the caller.

use nalgebra::{DMatrix, DVector};

/// Why a fit stopped without a solution.
#[derive(Debug, Clone, PartialEq)]
pub enum LmError {
    /// The residuals could not be evaluated at the start point.
    Start(String),
    /// No step reduced the cost within the iteration limit.
    NoConvergence {
        /// Iterations done.
        iterations: usize,
        /// Cost reached.
        cost: f64,
    },
    /// The model failed near the current point (while differencing).
    Evaluation,
    /// The Jacobian is rank deficient: some parameter (combination) does not change the
    /// residuals.
    Singular,
}

impl std::fmt::Display for LmError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LmError::Start(e) => write!(f, "the model cannot be evaluated at the start: {e}"),
            LmError::NoConvergence { iterations, cost } => write!(
                f,
                "no convergence after {iterations} iterations (cost {cost:e})"
            ),
            LmError::Evaluation => f.write_str(
                "the model cannot be evaluated next to the current estimate (parameters at a physical limit?)",
            ),
            LmError::Singular => f.write_str(
                "the residuals do not depend on some free parameter (or combination): fix it",
            ),
        }
    }
}

/// A solution.
#[derive(Debug, Clone)]
pub struct LmSolution {
    /// The parameters.
    pub x: DVector<f64>,
    /// The residuals at `x`.
    pub r: DVector<f64>,
    /// The Jacobian at `x`.
    pub jacobian: DMatrix<f64>,
    /// `(J^T J)^-1` at `x` (multiply by the residual variance for the covariance); `None`
    /// when `J^T J` is singular (a parameter, or combination, the data do not determine).
    pub jtj_inverse: Option<DMatrix<f64>>,
    /// Iterations done.
    pub iterations: usize,
}

/// Central-difference Jacobian of `f` at `x` with steps `h`; `None` if an evaluation fails.
pub fn jacobian(
    f: &mut impl FnMut(&DVector<f64>) -> Option<DVector<f64>>,
    x: &DVector<f64>,
    m: usize,
    h: &[f64],
) -> Option<DMatrix<f64>> {
    let mut j = DMatrix::zeros(m, x.len());
    for i in 0..x.len() {
        let mut xp = x.clone();
        let mut xm = x.clone();
        xp[i] += h[i];
        xm[i] -= h[i];
        let d = (f(&xp)? - f(&xm)?) / (2.0 * h[i]);
        if d.len() != m {
            return None;
        }
        j.set_column(i, &d);
    }
    Some(j)
}

/// Minimises `|f(x)|^2` from `x0` (steps `h` for the differences). Stops when a step lowers
/// the cost by less than a relative `1e-9` or moves `x` by less than `1e-10`; gives up after
/// `max_iter` iterations.
pub fn solve(
    mut f: impl FnMut(&DVector<f64>) -> Option<DVector<f64>>,
    x0: DVector<f64>,
    h: &[f64],
    max_iter: usize,
) -> Result<LmSolution, LmError> {
    let mut x = x0;
    let mut r = f(&x).ok_or_else(|| LmError::Start("simulation failed".into()))?;
    let m = r.len();
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    let mut j = jacobian(&mut f, &x, m, h)
        .ok_or_else(|| LmError::Start("simulation failed near the start".into()))?;
    for it in 0..max_iter {
        let g = j.transpose() * &r;
        let a = j.transpose() * &j;
        let mut stepped = false;
        for _ in 0..30 {
            let mut damped = a.clone();
            for k in 0..x.len() {
                damped[(k, k)] += lambda * a[(k, k)].max(1e-300);
            }
            let Some(chol) = damped.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let dx = -chol.solve(&g);
            let xn = &x + &dx;
            match f(&xn) {
                Some(rn) if rn.norm_squared() < cost => {
                    let new_cost = rn.norm_squared();
                    // Converged when the cost no longer falls (relative 1e-9: below the
                    // accuracy of differenced simulations) or the step vanishes.
                    let small =
                        (cost - new_cost) <= 1e-9 * cost || dx.norm() <= 1e-10 * (1.0 + x.norm());
                    x = xn;
                    r = rn;
                    cost = new_cost;
                    lambda = (lambda / 3.0).max(1e-12);
                    stepped = true;
                    j = jacobian(&mut f, &x, m, h).ok_or(LmError::Evaluation)?;
                    if small {
                        return finish(x, r, j, it + 1);
                    }
                    break;
                }
                _ => lambda *= 4.0,
            }
        }
        if !stepped {
            // No descent at any damping: a minimum to within the differences' accuracy.
            return finish(x, r, j, it + 1);
        }
    }
    Err(LmError::NoConvergence {
        iterations: max_iter,
        cost,
    })
}

fn finish(
    x: DVector<f64>,
    r: DVector<f64>,
    jacobian: DMatrix<f64>,
    iterations: usize,
) -> Result<LmSolution, LmError> {
    let a = jacobian.transpose() * &jacobian;
    let jtj_inverse = a.cholesky().map(|c| c.inverse());
    Ok(LmSolution {
        x,
        r,
        jacobian,
        jtj_inverse,
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An exponential decay `a exp(-b t)` fitted to exact data: the solution is found to
    /// round-off and `(J^T J)^-1` is the inverse of the normal matrix.
    #[test]
    fn fits_an_exponential_decay() {
        let t: Vec<f64> = (0..50).map(|k| 0.1 * k as f64).collect();
        let (a, b) = (2.5, 0.7);
        let y: Vec<f64> = t.iter().map(|t| a * (-b * t).exp()).collect();
        let f = |x: &DVector<f64>| {
            Some(DVector::from_iterator(
                t.len(),
                t.iter().zip(&y).map(|(t, y)| x[0] * (-x[1] * t).exp() - y),
            ))
        };
        let s = solve(f, DVector::from_vec(vec![1.0, 0.1]), &[1e-6, 1e-6], 100).unwrap();
        assert!(
            (s.x[0] - a).abs() < 1e-9 && (s.x[1] - b).abs() < 1e-9,
            "{}",
            s.x
        );
        let id = (s.jacobian.transpose() * &s.jacobian) * s.jtj_inverse.as_ref().unwrap();
        assert!((id - DMatrix::identity(2, 2)).norm() < 1e-9);
    }

    /// A parameter the residuals do not depend on gets no covariance.
    #[test]
    fn an_unidentifiable_parameter_has_no_covariance() {
        let f = |x: &DVector<f64>| Some(DVector::from_vec(vec![x[0] - 1.0, 2.0 * (x[0] - 1.0)]));
        let s = solve(f, DVector::from_vec(vec![0.0, 0.0]), &[1e-6, 1e-6], 50).unwrap();
        assert!((s.x[0] - 1.0).abs() < 1e-9);
        assert!(s.jtj_inverse.is_none());
    }
}
