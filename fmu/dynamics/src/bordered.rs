//! Closed-form solves of the bordered 4x4 systems of the revolute joint (Newton Jacobian and
//! mass matrix `B^T M6 B`): a 3x3 block for the body rotation bordered by one row and column for
//! the joint angle.

use crate::sym3::adjugate_sym3;
use nalgebra::{Matrix3, Vector3};
#[cfg(test)]
use nalgebra::{Matrix4, Vector4};

/// `[[A, b], [c^T, d]] (x, y) = (r, q)` factored once by the Schur complement
/// `s = d - c^T A^-1 b` (closed-form 3x3 inverse, no pivoting: both systems have a
/// well-conditioned leading block), then solved in about 30 flops per right-hand side.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Bordered3 {
    a_inv: Matrix3<f64>,
    a_inv_b: Vector3<f64>,
    c: Vector3<f64>,
    s: f64,
}

impl Bordered3 {
    /// Factors the system; `None` if `A` or the Schur complement is singular or not finite.
    #[inline(always)]
    pub(crate) fn new(
        a: &Matrix3<f64>,
        b: &Vector3<f64>,
        c: &Vector3<f64>,
        d: f64,
    ) -> Option<Self> {
        let a_inv = inverse3(a)?;
        let a_inv_b = a_inv * b;
        let s = d - c.dot(&a_inv_b);
        // A non-finite entry of `A^-1` makes that row of `A^-1 b` infinite or NaN (`inf * 0` is
        // NaN), and every product with it in `c . A^-1 b` too: a finite `s` implies finite
        // factors.
        (s.is_finite() && s != 0.0).then_some(Bordered3 {
            a_inv,
            a_inv_b,
            c: *c,
            s,
        })
    }

    /// Factors a symmetric system (`c = b`); `None` unless it is positive definite (Sylvester's
    /// criterion on `A`, then `s > 0`).
    pub(crate) fn new_spd(a: &Matrix3<f64>, b: &Vector3<f64>, d: f64) -> Option<Self> {
        // The symmetric inverse by cofactors (A is read as symmetric: its upper triangle).
        let adj = adjugate_sym3(a);
        let det = a[(0, 0)] * adj[(0, 0)] + a[(0, 1)] * adj[(0, 1)] + a[(0, 2)] * adj[(0, 2)];
        // Sylvester's criterion: leading minors a00, the 2x2 one (adj[(2, 2)]) and det positive.
        if !(a[(0, 0)] > 0.0 && adj[(2, 2)] > 0.0 && det > 0.0 && det.is_finite()) {
            return None;
        }
        let a_inv = adj / det;
        let a_inv_b = a_inv * b;
        let s = d - b.dot(&a_inv_b);
        (s > 0.0 && s.is_finite()).then_some(Bordered3 {
            a_inv,
            a_inv_b,
            c: *b,
            s,
        })
    }

    /// For a symmetric positive definite system, only `y` of the solution for `(r, q)` and the
    /// inverse's corner `1 / s`, without forming `A^-1`: `y = (q - (A^-1 b) . r) / s` (`A`
    /// symmetric, so `b^T A^-1 r = (A^-1 b) . r`), `A^-1 b = adj(A) b / det A`. The same
    /// positive-definiteness test as [`Bordered3::new_spd`]; `None` where it fails.
    #[inline(always)]
    pub(crate) fn spd_last(
        a: &Matrix3<f64>,
        b: &Vector3<f64>,
        d: f64,
        r: &Vector3<f64>,
        q: f64,
    ) -> Option<(f64, f64)> {
        let adj = adjugate_sym3(a);
        let det = a[(0, 0)] * adj[(0, 0)] + a[(0, 1)] * adj[(0, 1)] + a[(0, 2)] * adj[(0, 2)];
        if !(a[(0, 0)] > 0.0 && adj[(2, 2)] > 0.0 && det > 0.0 && det.is_finite()) {
            return None;
        }
        let a_inv_b = (adj * b) / det;
        let s = d - b.dot(&a_inv_b);
        (s > 0.0 && s.is_finite()).then(|| ((q - a_inv_b.dot(r)) / s, 1.0 / s))
    }

    /// The solution `(x, y)` for the right-hand side `(r, q)`.
    #[inline(always)]
    pub(crate) fn solve(&self, r: &Vector3<f64>, q: f64) -> (Vector3<f64>, f64) {
        let x0 = self.a_inv * r;
        let y = (q - self.c.dot(&x0)) / self.s;
        (x0 - y * self.a_inv_b, y)
    }

    /// `y` of the solution for `(0, 1)`: the last diagonal entry of the inverse, `1 / s`.
    #[cfg(test)]
    pub(crate) fn inverse_corner(&self) -> f64 {
        1.0 / self.s
    }

    /// `A^-1 b`.
    pub(crate) fn a_inv_b(&self) -> &Vector3<f64> {
        &self.a_inv_b
    }

    /// The Schur complement `s = d - c^T A^-1 b`.
    pub(crate) fn schur_complement(&self) -> f64 {
        self.s
    }
}

/// The inverse of a general 3x3 matrix by its cofactors, `None` if the determinant is zero or
/// not finite (what nalgebra's `try_inverse` computes for 3x3, without its generic dispatch).
#[inline]
fn inverse3(a: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let m = |i: usize, j: usize| a[(i, j)];
    let c00 = m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1);
    let c01 = m(1, 2) * m(2, 0) - m(1, 0) * m(2, 2);
    let c02 = m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0);
    let det = m(0, 0) * c00 + m(0, 1) * c01 + m(0, 2) * c02;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let r = 1.0 / det;
    Some(Matrix3::new(
        c00 * r,
        (m(0, 2) * m(2, 1) - m(0, 1) * m(2, 2)) * r,
        (m(0, 1) * m(1, 2) - m(0, 2) * m(1, 1)) * r,
        c01 * r,
        (m(0, 0) * m(2, 2) - m(0, 2) * m(2, 0)) * r,
        (m(0, 2) * m(1, 0) - m(0, 0) * m(1, 2)) * r,
        c02 * r,
        (m(0, 1) * m(2, 0) - m(0, 0) * m(2, 1)) * r,
        (m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0)) * r,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assemble(a: &Matrix3<f64>, b: &Vector3<f64>, c: &Vector3<f64>, d: f64) -> Matrix4<f64> {
        let mut m = Matrix4::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(a);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(b);
        m.fixed_view_mut::<1, 3>(3, 0).copy_from(&c.transpose());
        m[(3, 3)] = d;
        m
    }

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    #[test]
    fn solves_agree_with_a_pivoted_lu_on_random_systems() {
        let mut seed = 7;
        let mut worst: f64 = 0.0;
        for _ in 0..2000 {
            let a = Matrix3::from_fn(|i, j| lcg(&mut seed) + if i == j { 3.0 } else { 0.0 });
            let b = Vector3::from_fn(|_, _| lcg(&mut seed));
            let c = Vector3::from_fn(|_, _| lcg(&mut seed));
            let d = 2.0 + lcg(&mut seed);
            let (r, q) = (Vector3::from_fn(|_, _| lcg(&mut seed)), lcg(&mut seed));
            let m = assemble(&a, &b, &c, d);
            let inv = m.try_inverse().unwrap();
            let f = Bordered3::new(&a, &b, &c, d).unwrap();
            let (x, y) = f.solve(&r, q);
            let want = inv * Vector4::new(r.x, r.y, r.z, q);
            let got = Vector4::new(x.x, x.y, x.z, y);
            // Relative error per unit condition number (Frobenius bound).
            let cond = m.norm() * inv.norm();
            worst = worst.max((got - want).norm() / want.norm() / cond);
            assert!((f.inverse_corner() - inv[(3, 3)]).abs() <= 1e-13 * cond * inv[(3, 3)].abs());
        }
        assert!(worst < 1e-15, "{worst:e}");
    }

    #[test]
    fn spd_factorisation_refuses_indefinite_matrices() {
        let a = Matrix3::from_diagonal(&Vector3::new(2.0, 3.0, 4.0));
        let b = Vector3::new(0.5, 0.1, -0.2);
        // s = d - b^T A^-1 b = d - 0.1383...
        for (d, spd) in [(1.0, true), (0.1, false)] {
            assert_eq!(Bordered3::new_spd(&a, &b, d).is_some(), spd);
            assert_eq!(assemble(&a, &b, &b, d).cholesky().is_some(), spd);
        }
        assert!(Bordered3::new_spd(&(-a), &b, 1.0).is_none());
        // A positive a00 but an indefinite 2x2 minor, then a positive 2x2 minor but det <= 0.
        let minor = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let det = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0);
        for m in [minor, det] {
            assert!(Bordered3::new_spd(&m, &b, 10.0).is_none());
            assert!(assemble(&m, &b, &b, 10.0).cholesky().is_none());
        }
    }

    #[test]
    fn singular_or_non_finite_systems_are_refused() {
        let eye = Matrix3::identity();
        let b = Vector3::new(1.0, 0.0, 0.0);
        // Singular A; a zero Schur complement (d = b^T A^-1 b); NaN entries.
        assert!(Bordered3::new(&Matrix3::zeros(), &b, &b, 1.0).is_none());
        assert!(Bordered3::new(&eye, &b, &b, 1.0).is_none());
        assert!(Bordered3::new(&eye, &b, &b, f64::NAN).is_none());
        assert!(Bordered3::new(&(eye * f64::NAN), &b, &b, 2.0).is_none());
        assert!(Bordered3::new_spd(&eye, &b, 1.0).is_none());
        assert!(Bordered3::new_spd(&eye, &(b * f64::INFINITY), 2.0).is_none());
        let f = Bordered3::new(&eye, &b, &b, 2.0).unwrap();
        assert_eq!(f.schur_complement(), 1.0);
        assert_eq!(
            f.solve(&Vector3::new(1.0, 1.0, 1.0), 1.0),
            (Vector3::new(1.0, 1.0, 1.0), 0.0)
        );
    }
}
