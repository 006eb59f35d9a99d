//! The Moser-Veselov rigid-body map `h hat(Pi) = F J_d - J_d F^T` (paper eqs. 1-4), solved for
//! `F` in SO(3) by two independent methods:
//!
//! - [`MvSolver::NewtonRodrigues`]: Newton on the exponential coordinates `f` (`F = exp(hat f)`)
//!   of `h Pi = sin|f|/|f| J f + (1-cos|f|)/|f|^2 f x J f`, analytic Jacobian.
//! - [`MvSolver::HamiltonianSchur`]: the stable invariant subspace of the Hamiltonian matrix of
//!   the Riccati equation `S^2 + S A - A S - (J_d^2 + A^2) = 0`, `A = h hat(Pi)/2`, computed with
//!   the matrix sign function; then `F = (S + A) J_d^-1`. The stable subspace is the branch that
//!   tends to `S = J_d` as `h -> 0`.
//!
//! Existence (eq. 4): `(h hat(Pi))^2 + 4 J_d^2` positive semidefinite. Outside it both solvers
//! return [`MvError::NoSolution`]; a solver never returns a non-orthogonal `F`.

use crate::so3::{hat, sinc_and_versinc, vee2, So3};
use crate::sym3::{eigenvector_sym3, min_eigenvalue_sym3};
use nalgebra::{Matrix3, Matrix6, SMatrix, SymmetricEigen, Vector3};

use serde::{Deserialize, Serialize};

/// `(h hat Pi)^2 + 4 J_d^2`, the matrix of the existence condition (eq. 4), symmetrised.
fn existence_matrix(j_d: &Matrix3<f64>, h: f64, pi: &Vector3<f64>) -> Matrix3<f64> {
    existence_matrix_with(&(4.0 * j_d * j_d), h, pi)
}

/// [`existence_matrix`] with `4 J_d^2` given.
fn existence_matrix_with(four_jd2: &Matrix3<f64>, h: f64, pi: &Vector3<f64>) -> Matrix3<f64> {
    let k = hat(&(h * pi));
    let m = k * k + four_jd2;
    0.5 * (m + m.transpose())
}

/// Eq. 4's margin for one inertia `J`, with `4 J_d^2` formed once: [`existence_margin`] for a
/// caller that evaluates it for many momenta (the governor, once per candidate reference).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExistenceMargin {
    four_jd2: Matrix3<f64>,
}

impl ExistenceMargin {
    /// For the inertia `j` (body frame).
    pub fn new(j: &Matrix3<f64>) -> Self {
        let jd = 0.5 * j.trace() * Matrix3::identity() - j;
        ExistenceMargin {
            four_jd2: 4.0 * jd * jd,
        }
    }

    /// The smallest eigenvalue of `(h hat Pi)^2 + 4 J_d^2`: equal to
    /// `existence_margin(j, h, pi)`, bit for bit.
    pub fn at(&self, h: f64, pi: &Vector3<f64>) -> f64 {
        min_eigenvalue_sym3(&existence_matrix_with(&self.four_jd2, h, pi))
    }
}

/// The body-rate direction along which eq. 4's margin falls fastest at the rate `w`
/// (momentum `Pi = J w`): `J (Pi - (v.Pi) v)`, `v` the eigenvector of the smallest eigenvalue of
/// `(h hat Pi)^2 + 4 J_d^2`. The governor's retreat brakes along it.
pub fn existence_brake_direction(j: &Matrix3<f64>, h: f64, w: &Vector3<f64>) -> Vector3<f64> {
    let pi = j * w;
    let jd = 0.5 * j.trace() * Matrix3::identity() - j;
    let m = existence_matrix(&jd, h, &pi);
    let v = eigenvector_sym3(&m, min_eigenvalue_sym3(&m));
    j * (pi - v.dot(&pi) * v)
}

/// Eq. 4 margin: smallest eigenvalue of `(h hat Pi)^2 + 4 J_d^2`, `J_d = tr(J)/2 I - J`.
pub fn existence_margin(j: &Matrix3<f64>, h: f64, pi: &Vector3<f64>) -> f64 {
    let jd = 0.5 * j.trace() * Matrix3::identity() - j;
    min_eigenvalue_sym3(&existence_matrix(&jd, h, pi))
}

/// Which Moser-Veselov solver to use. The integer codes are the FMU's `mv_solver` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum MvSolver {
    /// Newton on the rotation vector (code 1).
    #[default]
    NewtonRodrigues,
    /// Hamiltonian invariant subspace by the matrix sign function (code 2).
    HamiltonianSchur,
}

impl MvSolver {
    /// The FMU code: 1 Newton-Rodrigues, 2 Schur.
    pub fn code(self) -> i32 {
        match self {
            MvSolver::NewtonRodrigues => 1,
            MvSolver::HamiltonianSchur => 2,
        }
    }

    /// Inverse of [`MvSolver::code`].
    pub fn from_code(code: i32) -> Option<Self> {
        match code {
            1 => Some(MvSolver::NewtonRodrigues),
            2 => Some(MvSolver::HamiltonianSchur),
            _ => None,
        }
    }
}

/// Why the map could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MvError {
    /// The inertia is not symmetric positive definite with a positive definite `J_d`
    /// (triangle inequality of the principal moments).
    #[error("inertia is not physical: {0}")]
    BadInertia(&'static str),
    /// Eq. 4 fails: `(h hat Pi)^2 + 4 J_d^2` has a negative eigenvalue; no rotation solves the map.
    #[error(
        "Moser-Veselov map has no solution (eq. 4): min eigenvalue of (h hat Pi)^2 + 4 J_d^2 is \
         {min_eigenvalue:e} (step h = {h} s, |Pi| = {pi_norm:e} N m s); reduce the step or the rate"
    )]
    NoSolution {
        /// Smallest eigenvalue of `(h hat Pi)^2 + 4 J_d^2` (kg^2 m^4).
        min_eigenvalue: f64,
        /// The step.
        h: f64,
        /// The momentum norm.
        pi_norm: f64,
    },
    /// The iteration did not converge (close to the existence boundary, or a non-finite input).
    #[error("Moser-Veselov {solver:?} solver did not converge (residual {residual:e})")]
    NotConverged {
        /// The solver that failed.
        solver: MvSolver,
        /// Last residual or update norm.
        residual: f64,
    },
}

/// The Moser-Veselov map for one rigid body of inertia `J` (about its COM, in its frame).
#[derive(Debug, Clone, PartialEq)]
pub struct MoserVeselov {
    j: Matrix3<f64>,
    j_d: Matrix3<f64>,
    j_d_inv: Matrix3<f64>,
    /// Largest eigenvalue of `J_d`: the scale that makes the Riccati problem O(1).
    scale: f64,
}

impl MoserVeselov {
    /// Builds the map for a symmetric inertia `J` whose `J_d = tr(J)/2 I - J` is positive
    /// definite (strict triangle inequality).
    pub fn new(j: Matrix3<f64>) -> Result<Self, MvError> {
        if j.iter().any(|x| !x.is_finite()) {
            return Err(MvError::BadInertia("non-finite entry"));
        }
        if (j - j.transpose()).norm() > 1e-12 * j.norm() {
            return Err(MvError::BadInertia("not symmetric"));
        }
        let j = 0.5 * (j + j.transpose());
        let j_d = 0.5 * j.trace() * Matrix3::identity() - j;
        let eig = SymmetricEigen::new(j_d).eigenvalues;
        let (lo, hi) = (eig.min(), eig.max());
        if lo.is_nan() || lo <= 1e-12 * hi {
            return Err(MvError::BadInertia(
                "J_d = tr(J)/2 I - J is not positive definite (triangle inequality fails)",
            ));
        }
        let j_d_inv = j_d
            .try_inverse()
            .ok_or(MvError::BadInertia("J_d singular"))?;
        Ok(MoserVeselov {
            j,
            j_d,
            j_d_inv,
            scale: hi,
        })
    }

    /// The inertia `J`.
    pub fn inertia(&self) -> &Matrix3<f64> {
        &self.j
    }

    /// `J_d = tr(J)/2 I - J`.
    pub fn j_d(&self) -> &Matrix3<f64> {
        &self.j_d
    }

    /// Smallest eigenvalue of `(h hat Pi)^2 + 4 J_d^2` (eq. 4 holds iff it is >= 0).
    pub fn existence_margin(&self, h: f64, pi: &Vector3<f64>) -> f64 {
        SymmetricEigen::new(existence_matrix(&self.j_d, h, pi))
            .eigenvalues
            .min()
    }

    /// Eq. 4 as a check: `Ok` inside, [`MvError::NoSolution`] outside. A Cholesky factorisation
    /// decides the common, strictly inside case; the eigenvalue is computed only near or past
    /// the boundary.
    pub fn check_existence(&self, h: f64, pi: &Vector3<f64>) -> Result<(), MvError> {
        let m = existence_matrix(&self.j_d, h, pi);
        if m.cholesky().is_some() {
            return Ok(());
        }
        let margin = SymmetricEigen::new(m).eigenvalues.min();
        if margin >= 0.0 {
            Ok(())
        } else {
            Err(MvError::NoSolution {
                min_eigenvalue: margin,
                h,
                pi_norm: pi.norm(),
            })
        }
    }

    /// `vee(F J_d - J_d F^T)`: the left side of the map, divided by nothing (so `h Pi`).
    pub fn apply(&self, f: &So3) -> Vector3<f64> {
        vee2(&(f.matrix() * self.j_d))
    }

    /// Solves `h hat(Pi) = F J_d - J_d F^T` with the chosen solver.
    pub fn solve(&self, h: f64, pi: &Vector3<f64>, solver: MvSolver) -> Result<So3, MvError> {
        match solver {
            MvSolver::NewtonRodrigues => self.solve_newton(h, pi, None),
            MvSolver::HamiltonianSchur => self.solve_schur(h, pi),
        }
    }

    /// Newton-Rodrigues, from `guess` (a rotation vector; default `h J^-1 Pi`).
    pub fn solve_newton(
        &self,
        h: f64,
        pi: &Vector3<f64>,
        guess: Option<&Vector3<f64>>,
    ) -> Result<So3, MvError> {
        self.check_existence(h, pi)?;
        let target = h * pi;
        let mut f = match guess {
            Some(g) => *g,
            None => self
                .j
                .try_inverse()
                .map(|ji| ji * target)
                .unwrap_or_else(Vector3::zeros),
        };
        let mut last = f64::INFINITY;
        for _ in 0..50 {
            let (res, jac) = self.rodrigues_residual(&f, &target);
            let Some(step) = jac.lu().solve(&(-res)) else {
                break;
            };
            f += step;
            last = step.norm();
            if !last.is_finite() {
                break;
            }
            if last <= 1e-9 {
                // Quadratic convergence: the error is now O(last^2); one more update reaches
                // round-off.
                let (res, jac) = self.rodrigues_residual(&f, &target);
                if let Some(s) = jac.lu().solve(&(-res)) {
                    f += s;
                }
                if f.norm().is_nan() || f.norm() >= std::f64::consts::PI {
                    break;
                }
                return Ok(So3::exp(&f));
            }
        }
        Err(MvError::NotConverged {
            solver: MvSolver::NewtonRodrigues,
            residual: last,
        })
    }

    /// Residual `s J f + c f x J f - h Pi` and its Jacobian in `f`.
    fn rodrigues_residual(
        &self,
        f: &Vector3<f64>,
        target: &Vector3<f64>,
    ) -> (Vector3<f64>, Matrix3<f64>) {
        let x = f.norm();
        let (s, c) = sinc_and_versinc(x);
        // ds/dx / x and dc/dx / x, by series where the closed forms cancel.
        let (ds, dc) = if x < 0.1 {
            let x2 = x * x;
            (
                -1.0 / 3.0 + x2 / 30.0 - x2 * x2 / 840.0,
                -1.0 / 12.0 + x2 / 180.0 - x2 * x2 / 6720.0,
            )
        } else {
            let (sn, cs) = x.sin_cos();
            (
                (x * cs - sn) / (x * x * x),
                (x * sn - 2.0 * (1.0 - cs)) / (x * x * x * x),
            )
        };
        let jf = self.j * f;
        let fxjf = f.cross(&jf);
        let res = s * jf + c * fxjf - target;
        let jac = s * self.j
            + jf * (ds * f.transpose())
            + c * (hat(f) * self.j - hat(&jf))
            + fxjf * (dc * f.transpose());
        (res, jac)
    }

    /// Hamiltonian/Schur solver via the matrix sign function (scaled Newton iteration).
    pub fn solve_schur(&self, h: f64, pi: &Vector3<f64>) -> Result<So3, MvError> {
        self.check_existence(h, pi)?;
        // Scale so that J_d is O(1): the Riccati equation is homogeneous of degree 2.
        let sc = self.scale;
        let jd = self.j_d / sc;
        let a = hat(&(0.5 * h * pi / sc));
        let q = jd * jd + a * a;
        let mut ham = Matrix6::zeros();
        ham.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-a));
        ham.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-Matrix3::identity()));
        ham.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-q));
        ham.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-a));
        let w = matrix_sign(ham).ok_or(MvError::NotConverged {
            solver: MvSolver::HamiltonianSchur,
            residual: f64::NAN,
        })?;
        // The stable subspace span[I; S] is the kernel of (W + I):
        // [W12; W22 + I] S = -[W11 + I; W21].
        let mut lhs = SMatrix::<f64, 6, 3>::zeros();
        let mut rhs = SMatrix::<f64, 6, 3>::zeros();
        lhs.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&w.fixed_view::<3, 3>(0, 3));
        lhs.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(w.fixed_view::<3, 3>(3, 3) + Matrix3::identity()));
        rhs.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-(w.fixed_view::<3, 3>(0, 0) + Matrix3::identity())));
        rhs.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(-w.fixed_view::<3, 3>(3, 0)));
        let qr = lhs.qr();
        let r = qr.r();
        let qt_rhs = qr.q().transpose() * rhs;
        let s = r
            .solve_upper_triangular(&qt_rhs)
            .ok_or(MvError::NotConverged {
                solver: MvSolver::HamiltonianSchur,
                residual: f64::NAN,
            })?;
        let s = 0.5 * (s + s.transpose());
        let f = (s + a) * self.j_d_inv * sc;
        let err = (f.transpose() * f - Matrix3::identity()).norm();
        if err.is_nan() || err >= 1e-9 || f.determinant() <= 0.0 {
            return Err(MvError::NotConverged {
                solver: MvSolver::HamiltonianSchur,
                residual: err,
            });
        }
        // F is orthogonal to ~1e-14 here; its polar factor (`So3::nearest`, Newton-Schulz from
        // this close) removes that residue so that the returned value is in SO(3) to round-off,
        // like every other So3.
        So3::nearest(&f).map_err(|_| MvError::NotConverged {
            solver: MvSolver::HamiltonianSchur,
            residual: err,
        })
    }
}

/// Matrix sign function by the determinant-scaled Newton iteration `Z <- (cZ + (cZ)^-1)/2`.
/// `None` if it does not converge (eigenvalues on or too close to the imaginary axis).
fn matrix_sign(mut z: Matrix6<f64>) -> Option<Matrix6<f64>> {
    for it in 0..100 {
        let inv = z.try_inverse()?;
        let c = if it < 8 {
            let det = z.determinant().abs();
            if det > 0.0 && det.is_finite() {
                det.powf(-1.0 / 6.0)
            } else {
                1.0
            }
        } else {
            1.0
        };
        let next = 0.5 * (c * z + inv / c);
        let change = (next - z).norm();
        let size = next.norm();
        z = next;
        if !size.is_finite() {
            return None;
        }
        if change <= 1e-14 * size {
            return Some(z);
        }
        if it > 8 && change <= 1e-10 * size {
            // Quadratic phase: one more iteration reaches round-off.
            let inv = z.try_inverse()?;
            return Some(0.5 * (z + inv));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_body() -> MoserVeselov {
        // The harpoon-v2 body: a 25.2 g cuboid of 30 x 7 x 60 mm, nearly a lamina in x-z.
        let m = 0.0252;
        let (a, b, c) = (0.030_f64, 0.007_f64, 0.060_f64);
        let j = Matrix3::from_diagonal(&Vector3::new(
            m / 12.0 * (b * b + c * c),
            m / 12.0 * (a * a + c * c),
            m / 12.0 * (a * a + b * b),
        ));
        MoserVeselov::new(j).unwrap()
    }

    #[test]
    fn both_solvers_solve_the_map_and_agree() {
        let mv = default_body();
        let pi = Vector3::new(2e-5, 1e-5, -3e-6);
        let h = 1e-3;
        let fnr = mv.solve(h, &pi, MvSolver::NewtonRodrigues).unwrap();
        let fsc = mv.solve(h, &pi, MvSolver::HamiltonianSchur).unwrap();
        assert!((mv.apply(&fnr) - h * pi).norm() < 1e-13 * (h * pi).norm());
        assert!((fnr.matrix() - fsc.matrix()).norm() < 1e-12);
    }

    #[test]
    fn rejects_inertia_that_breaks_the_triangle_inequality() {
        let j = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 3.0));
        assert!(matches!(MoserVeselov::new(j), Err(MvError::BadInertia(_))));
    }

    #[test]
    fn rodrigues_jacobian_matches_finite_differences() {
        let mv = default_body();
        let f = Vector3::new(0.3, -0.2, 0.5);
        let t = Vector3::zeros();
        let (_, jac) = mv.rodrigues_residual(&f, &t);
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = 1e-6;
            let fd = (mv.rodrigues_residual(&(f + e), &t).0
                - mv.rodrigues_residual(&(f - e), &t).0)
                / 2e-6;
            assert!((fd - jac.column(k)).norm() < 1e-8 * jac.norm());
        }
    }
}
