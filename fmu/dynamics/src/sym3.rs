//! Symmetric 3x3 eigenproblems in closed form (no iteration): the smallest eigenvalue and an
//! eigenvector, used by the Moser-Veselov existence condition and the controller's allocation;
//! and the adjugate, for the closed-form inverses of the revolute joint's solves.

use nalgebra::{Matrix3, Vector3};

/// Smallest eigenvalue of a symmetric 3x3 matrix (closed form, trigonometric).
pub fn min_eigenvalue_sym3(m: &Matrix3<f64>) -> f64 {
    let p1 = m[(0, 1)].powi(2) + m[(0, 2)].powi(2) + m[(1, 2)].powi(2);
    let q = m.trace() / 3.0;
    if p1 <= 1e-30 * (m[(0, 0)].powi(2) + m[(1, 1)].powi(2) + m[(2, 2)].powi(2)) {
        return m[(0, 0)].min(m[(1, 1)]).min(m[(2, 2)]);
    }
    let p2 = (m[(0, 0)] - q).powi(2) + (m[(1, 1)] - q).powi(2) + (m[(2, 2)] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let b = (m - q * Matrix3::identity()) / p;
    let r = (0.5 * b.determinant()).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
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
