//! Symmetric 3x3 eigenproblems in closed form (no iteration): the smallest eigenvalue and an
//! eigenvector, used by the Moser-Veselov existence condition and the controller's allocation.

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
