//! Symmetric 3x3 eigenproblems in closed form (no iteration): the smallest eigenvalue and an
//! eigenvector, used by the Moser-Veselov existence condition and the controller's allocation;
//! and the adjugate, for the closed-form inverses of the revolute joint's solves.

use nalgebra::{Matrix3, Vector3};

/// Smallest eigenvalue of a symmetric 3x3 matrix (closed form, trigonometric), read from its
/// upper triangle. One division (the entries of `(m - q I) / p` scaled by `1 / p`): the
/// governor evaluates it for every candidate reference.
pub fn min_eigenvalue_sym3(m: &Matrix3<f64>) -> f64 {
    let (a, b, c) = (m[(0, 0)], m[(1, 1)], m[(2, 2)]);
    let (d, e, f) = (m[(0, 1)], m[(0, 2)], m[(1, 2)]);
    let p1 = d * d + e * e + f * f;
    let q = (a + b + c) * (1.0 / 3.0);
    if p1 <= 1e-30 * (a * a + b * b + c * c) {
        return a.min(b).min(c);
    }
    let (a, b, c) = (a - q, b - q, c - q);
    let p = ((a * a + b * b + c * c + 2.0 * p1) * (1.0 / 6.0)).sqrt();
    // Scaled before the determinant, as `(m - q I) / p` was: no cube of p to overflow.
    let inv_p = 1.0 / p;
    let (a, b, c, d, e, f) = (
        a * inv_p,
        b * inv_p,
        c * inv_p,
        d * inv_p,
        e * inv_p,
        f * inv_p,
    );
    let det = a * (b * c - f * f) - d * (d * c - f * e) + e * (d * f - b * e);
    let r = (0.5 * det).clamp(-1.0, 1.0);
    let phi = r.acos() * (1.0 / 3.0);
    q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos()
}

/// A unit eigenvector of a symmetric 3x3 `m` for its eigenvalue `lambda`: the largest cross
/// product of two rows of `m - lambda I` (zero if `lambda` is not simple).
pub fn eigenvector_sym3(m: &Matrix3<f64>, lambda: f64) -> Vector3<f64> {
    let a = m - lambda * Matrix3::identity();
    let (r0, r1, r2) = (
        a.row(0).transpose(),
        a.row(1).transpose(),
        a.row(2).transpose(),
    );
    [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)]
        .into_iter()
        .max_by(|x, y| x.norm_squared().total_cmp(&y.norm_squared()))
        .and_then(|v| v.try_normalize(1e-300))
        .unwrap_or_else(Vector3::zeros)
}

/// The adjugate (transposed cofactor matrix) of a symmetric 3x3 matrix, read from its upper
/// triangle.
#[inline]
pub fn adjugate_sym3(a: &Matrix3<f64>) -> Matrix3<f64> {
    let (a00, a01, a02, a11, a12, a22) = (
        a[(0, 0)],
        a[(0, 1)],
        a[(0, 2)],
        a[(1, 1)],
        a[(1, 2)],
        a[(2, 2)],
    );
    let c00 = a11 * a22 - a12 * a12;
    let c01 = a02 * a12 - a01 * a22;
    let c02 = a01 * a12 - a02 * a11;
    let c11 = a00 * a22 - a02 * a02;
    let c12 = a01 * a02 - a00 * a12;
    let c22 = a00 * a11 - a01 * a01;
    Matrix3::new(c00, c01, c02, c01, c11, c12, c02, c12, c22)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against nalgebra's symmetric eigen-decomposition on random symmetric matrices of mixed
    /// scale (1e-126 to 1e126) and definiteness, near-diagonal ones, and ones with a double
    /// eigenvalue (where the closed form's `acos` argument is at +-1).
    #[test]
    fn the_smallest_eigenvalue_is_nalgebras() {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut uniform = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let mut worst = 0.0f64;
        for k in 0..20_000 {
            let scale = 10f64.powi(k % 13 - 6) * [1.0, 1e120, 1e-120][k as usize % 5 % 3];
            let off = [1.0, 1e-3, 1e-9][k as usize % 3];
            let (a, b, c) = (uniform(), uniform(), uniform());
            let (d, e, f) = (off * uniform(), off * uniform(), off * uniform());
            let mut m = scale * Matrix3::new(a, d, e, d, b, f, e, f, c);
            if k % 7 == 0 {
                // A double eigenvalue: v v^T scaled plus a multiple of I.
                let v = Vector3::new(uniform(), uniform(), uniform());
                m = scale * (v * v.transpose() + uniform() * Matrix3::identity());
            }
            let want = nalgebra::SymmetricEigen::new(m).eigenvalues.min();
            let got = min_eigenvalue_sym3(&m);
            let err = (got - want).abs() / m.norm();
            // Away from a double eigenvalue the closed form is accurate to round-off (worst
            // 2.4e-12 here, 9.9e-13 for the twelve-division form it replaced: nearly equal
            // random eigenvalues, where acos amplifies the determinant's rounding); at one,
            // acos's infinite slope at +-1 makes it ~sqrt(eps).
            let tol = if k % 7 == 0 { 1e-7 } else { 1e-11 };
            assert!(err < tol, "k = {k}: {got:e} vs {want:e} for {m}");
            if k % 7 != 0 {
                worst = worst.max(err);
            }
        }
        eprintln!("worst relative error away from double eigenvalues: {worst:e}");
    }
}
