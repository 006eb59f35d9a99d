//! The rotation group SO(3): hat/vee, exp/log, Rodrigues parameters, quaternions, ZYX Euler
//! angles, `pitch_planar` and geodesic interpolation.
//!
//! Conventions (DESIGN section 2): `hat(v) w = v x w`; quaternions are Hamilton, scalar first
//! `(w, x, y, z)`; Euler angles are ZYX, `R = Rz(yaw) Ry(pitch) Rx(roll)`.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use std::ops::Mul;

/// `hat(v)`: the skew matrix with `hat(v) w = v x w`.
#[inline]
pub fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `vee(M)`: the inverse of `hat`, applied to the skew part of `M`.
#[inline]
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    0.5 * vee2(m)
}

/// `vee(M - M^T)`: twice the vee of the skew part, without forming the transpose.
#[inline]
pub fn vee2(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    )
}

/// `sin(x)/x` and `(1 - cos x)/x^2`, accurate for all `x >= 0` (no cancellation near 0).
/// Below 0.05 rad (every Newton correction, most per-step rotations) a Taylor series to `x^8`
/// replaces the trigonometric calls; its truncation error is below 1e-20.
#[inline]
pub(crate) fn sinc_and_versinc(x: f64) -> (f64, f64) {
    if x < 0.05 {
        let x2 = x * x;
        // Horner in x^2 with the coefficients 1/k! folded at compile time: multiplications
        // only (a chain of divisions by the factors costs ~13 cycles of latency each).
        let sinc = 1.0
            - x2 * (1.0 / 6.0 - x2 * (1.0 / 120.0 - x2 * (1.0 / 5040.0 - x2 * (1.0 / 362880.0))));
        let versinc = 0.5
            - x2 * (1.0 / 24.0
                - x2 * (1.0 / 720.0 - x2 * (1.0 / 40320.0 - x2 * (1.0 / 3628800.0))));
        (sinc, versinc)
    } else {
        let s = (0.5 * x).sin();
        (x.sin() / x, 2.0 * s * s / (x * x))
    }
}

/// `(sin x, cos x)`: below 0.25 rad by their Taylor series (to `x^11` and `x^12`; truncation
/// below 1e-17, a tenth of the cost of the library call), else [`f64::sin_cos`]. For advancing
/// an angle's sine and cosine by small increments (angle addition), where the result feeds the
/// next increment: the series are summed in Estrin's scheme (powers `y = x^2`, `y^2`, `y^4`
/// side by side, half the dependent operations of Horner's), as `x - x u` and `1 - v` so
/// that the last operation rounds once at the result's magnitude.
#[inline]
pub fn sin_cos_small(x: f64) -> (f64, f64) {
    if x.abs() >= 0.25 {
        return x.sin_cos();
    }
    // The coefficients 1/k! are folded at compile time (no division chain).
    let y = x * x;
    let y2 = y * y;
    let y4 = y2 * y2;
    // u = y/3! - y^2/5! + y^3/7! - y^4/9! + y^5/11!
    let u = (y * (1.0 / 6.0) - y2 * (1.0 / 120.0 - y * (1.0 / 5040.0)))
        - y4 * (1.0 / 362880.0 - y * (1.0 / 39916800.0));
    // v = y/2! - y^2/4! + y^3/6! - y^4/8! + y^5/10! - y^6/12!
    let v = (y * 0.5 - y2 * (1.0 / 24.0 - y * (1.0 / 720.0)))
        - y4 * ((1.0 / 40320.0 - y * (1.0 / 3628800.0)) + y2 * (1.0 / 479001600.0));
    (x - x * u, 1.0 - v)
}

/// `exp(hat(w)) - I`, computed without forming the identity, so that a small rotation's
/// increment keeps full relative precision: `sin|w|/|w| hat(w) + (1-cos|w|)/|w|^2 hat(w)^2`.
#[inline]
pub fn exp_minus_identity(w: &Vector3<f64>) -> Matrix3<f64> {
    let x2 = w.norm_squared();
    let (s, c) = sinc_and_versinc(x2.sqrt());
    // s hat(w) + c (w w^T - |w|^2 I), written out (hat(w)^2 = w w^T - |w|^2 I).
    let (a, b, d) = (s * w.x, s * w.y, s * w.z);
    let (xx, yy, zz) = (
        c * (w.x * w.x - x2),
        c * (w.y * w.y - x2),
        c * (w.z * w.z - x2),
    );
    let (xy, xz, yz) = (c * w.x * w.y, c * w.x * w.z, c * w.y * w.z);
    Matrix3::new(xx, xy - d, xz + b, xy + d, yy, yz - a, xz - b, yz + a, zz)
}

/// `Jr(w)^-1 d`, the increment of the rotation vector that a right perturbation `exp(d)` makes to
/// first order (`exp(w) exp(d) = exp(w + Jr(w)^-1 d + O(|d|^2 |w|))`, `Jr` the right Jacobian of
/// the exponential map): `d + 1/2 w x d + c w x (w x d)`,
/// `c = 1/|w|^2 - (1 + cos|w|) / (2 |w| sin|w|)` (its series `1/12 + |w|^2/720 + ...` below
/// 0.1 rad). For `|w| < pi`.
#[inline]
pub fn inverse_right_jacobian_times(w: &Vector3<f64>, d: &Vector3<f64>) -> Vector3<f64> {
    let x2 = w.norm_squared();
    let c = if x2 < 0.01 {
        1.0 / 12.0 + x2 * (1.0 / 720.0 + x2 * (1.0 / 30240.0 + x2 / 1209600.0))
    } else {
        let x = x2.sqrt();
        1.0 / x2 - (1.0 + x.cos()) / (2.0 * x * x.sin())
    };
    let wd = w.cross(d);
    d + 0.5 * wd + c * w.cross(&wd)
}

/// The rotation vector of a small increment `x = F - I` (rotation angle below pi/2), from its
/// skew part `vee(x) = sin|w|/|w| w`, without forming `F`: full relative precision for small
/// angles.
#[inline]
pub fn increment_log(x: &Matrix3<f64>) -> Vector3<f64> {
    let skew = vee(x);
    let s = skew.norm();
    if s < 1e-8 {
        return skew * (1.0 + s * s / 6.0);
    }
    skew * (s.min(1.0).asin() / s)
}

/// The increment of a product: `(I + x)(I + y) - I = x + y + x y`.
#[inline]
pub fn compose_increments(x: &Matrix3<f64>, y: &Matrix3<f64>) -> Matrix3<f64> {
    x + y + x * y
}

/// Why a matrix was refused as a rotation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RotationError {
    /// An entry is NaN or infinite.
    #[error("rotation matrix has a non-finite entry")]
    NonFinite,
    /// `||M^T M - I||` exceeds the tolerance, or `det M <= 0`.
    #[error("matrix is not a proper rotation: ||M^T M - I|| = {orthogonality:e}, det = {det}")]
    NotARotation {
        /// Frobenius norm of `M^T M - I`.
        orthogonality: f64,
        /// Determinant of the matrix.
        det: f64,
    },
}

/// An element of SO(3). It can only be built by `exp`, Rodrigues parameters, quaternions, Euler
/// angles, products of rotations, or a checked conversion from a matrix, so it always holds a
/// proper rotation (up to the round-off of those constructions).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "Matrix3<f64>", into = "Matrix3<f64>")]
pub struct So3(Matrix3<f64>);

impl TryFrom<Matrix3<f64>> for So3 {
    type Error = RotationError;
    /// Deserialisation accepts a matrix orthogonal to 1e-9 (serialised rotations are exact).
    fn try_from(m: Matrix3<f64>) -> Result<Self, RotationError> {
        So3::from_matrix(&m, 1e-9)
    }
}

impl From<So3> for Matrix3<f64> {
    fn from(r: So3) -> Matrix3<f64> {
        r.0
    }
}

impl Default for So3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl So3 {
    /// The identity rotation.
    pub fn identity() -> Self {
        So3(Matrix3::identity())
    }

    /// The rotation matrix.
    #[inline]
    pub fn matrix(&self) -> &Matrix3<f64> {
        &self.0
    }

    /// The inverse rotation `R^T`.
    #[inline]
    pub fn transpose(&self) -> Self {
        So3(self.0.transpose())
    }

    /// The true matrix inverse: `R^T` up to the round-off that has moved `R` off SO(3).
    pub fn inverse_matrix(&self) -> Matrix3<f64> {
        self.0.try_inverse().unwrap_or_else(|| self.0.transpose())
    }

    /// Accepts `m` if `||m^T m - I||_F <= tol` and `det m > 0`.
    pub fn from_matrix(m: &Matrix3<f64>, tol: f64) -> Result<Self, RotationError> {
        if m.iter().any(|x| !x.is_finite()) {
            return Err(RotationError::NonFinite);
        }
        let orthogonality = (m.transpose() * m - Matrix3::identity()).norm();
        let det = m.determinant();
        if orthogonality > tol || det <= 0.0 {
            return Err(RotationError::NotARotation { orthogonality, det });
        }
        Ok(So3(*m))
    }

    /// The rotation nearest to `m` in the Frobenius norm (polar factor), used to re-normalise noisy
    /// measurements. Refuses non-finite or (near-)singular matrices, and reflections.
    pub fn nearest(m: &Matrix3<f64>) -> Result<Self, RotationError> {
        if m.iter().any(|x| !x.is_finite()) {
            return Err(RotationError::NonFinite);
        }
        let det = m.determinant();
        let scale = m.norm();
        if det.is_nan() || det <= 1e-6 * scale * scale * scale {
            return Err(RotationError::NotARotation {
                orthogonality: (m.transpose() * m - Matrix3::identity()).norm(),
                det,
            });
        }
        // Near-orthogonal input (every real attitude measurement): the Newton-Schulz iteration
        // X <- X + X (I - X^T X) / 2 converges quadratically to the same polar factor, at a tenth
        // of the SVD's cost. Once the error is at the 1e-15 level one more step takes it to
        // round-off (the iterates approach from one side, so stopping at the threshold would
        // leave a bias); an input already there (a rotation computed in floating point) takes
        // that one step only. Anything else, or no convergence, takes the SVD. The errors are
        // compared squared (no square root on the path).
        const START: f64 = 0.1 * 0.1;
        const DONE: f64 = 4e-15 * 4e-15;
        let eye = Matrix3::identity();
        let mut x = *m;
        let mut e = eye - x.transpose() * x;
        if e.norm_squared() <= START {
            for _ in 0..9 {
                let done = e.norm_squared() <= DONE;
                x += 0.5 * (x * e);
                if done {
                    return Ok(So3(x));
                }
                e = eye - x.transpose() * x;
            }
        }
        let svd = m.svd(true, true);
        let (u, v_t) = (svd.u.expect("u requested"), svd.v_t.expect("v_t requested"));
        Ok(So3(u * v_t))
    }

    /// The rotation by `theta` about the unit vector `n`, `cos I + sin hat(n) + (1 - cos) n n^T`:
    /// one `sin_cos` instead of the general [`So3::exp`] (joint rotations about a fixed axis).
    pub fn about_unit_axis(n: &Vector3<f64>, theta: f64) -> Self {
        let (s, c) = theta.sin_cos();
        Self::about_unit_axis_cs(n, c, s)
    }

    /// [`So3::about_unit_axis`] from the angle's cosine `c` and sine `s` (for callers that
    /// advance them by angle addition); `(c, s)` must be on the unit circle to round-off.
    #[inline]
    pub(crate) fn about_unit_axis_cs(n: &Vector3<f64>, c: f64, s: f64) -> Self {
        let v = 1.0 - c;
        let (sx, sy, sz) = (s * n.x, s * n.y, s * n.z);
        let (vx, vy) = (v * n.x, v * n.y);
        let (xy, xz, yz) = (vx * n.y, vx * n.z, vy * n.z);
        So3(Matrix3::new(
            c + vx * n.x,
            xy - sz,
            xz + sy,
            xy + sz,
            c + vy * n.y,
            yz - sx,
            xz - sy,
            yz + sx,
            c + v * n.z * n.z,
        ))
    }

    /// `exp(hat(w))` by Rodrigues' formula (series near 0).
    pub fn exp(w: &Vector3<f64>) -> Self {
        So3(Matrix3::identity() + exp_minus_identity(w))
    }

    /// `R (I + x) = R + R x`, for an increment `x = F - I` (as [`exp_minus_identity`] gives).
    /// Adding the small product to `R` (rather than multiplying by a rounded `I + x`) keeps the
    /// rounding errors of a long chain of near-identity steps unbiased, so orthogonality wanders
    /// like a random walk instead of drifting linearly.
    pub(crate) fn compose_increment(&self, x: &Matrix3<f64>) -> Self {
        So3(self.0 + self.0 * x)
    }

    /// `vee(log R)`: the rotation vector with angle in `[0, pi]`, robust near 0 and near pi.
    /// At an angle of exactly pi the axis is the one of the Euler construction (from the
    /// symmetric part), with its largest component positive.
    pub fn log(&self) -> Vector3<f64> {
        let r = &self.0;
        let skew = vee(r); // sin(theta) * axis
        let s = skew.norm();
        let c = 0.5 * (r.trace() - 1.0);
        // theta = atan(s / c) < s / c < 1e-4 (a small rotation, e.g. between a converged
        // reference and its goal): no `atan2` needed.
        if c > 0.0 && s < 1e-4 * c {
            // theta / sin(theta) = 1 + theta^2/6 + ...
            return skew * (1.0 + s * s / 6.0);
        }
        let theta = s.atan2(c);
        if theta < 1e-4 {
            return skew * (1.0 + s * s / 6.0);
        }
        if c > -0.7 {
            return skew * (theta / s);
        }
        // Near pi: axis from the symmetric part, a a^T = (sym(R) - c I) / (1 - c).
        let b = (0.5 * (r + r.transpose()) - c * Matrix3::identity()) / (1.0 - c);
        let i = (0..3)
            .max_by(|&i, &j| b[(i, i)].total_cmp(&b[(j, j)]))
            .unwrap_or(0);
        let mut axis = b.column(i) / b[(i, i)].max(0.0).sqrt();
        axis.normalize_mut();
        let d = axis.dot(&skew);
        if d < 0.0 || (d == 0.0 && axis[i] < 0.0) {
            axis = -axis;
        }
        axis * theta
    }

    /// Rotation angle in `[0, pi]`.
    pub fn angle(&self) -> f64 {
        let s = vee(&self.0).norm();
        let c = 0.5 * (self.0.trace() - 1.0);
        s.atan2(c)
    }

    /// Angle of the relative rotation `self^T other`, in `[0, pi]`.
    pub fn angle_to(&self, other: &So3) -> f64 {
        (self.transpose() * *other).angle()
    }

    /// Cayley map of the Rodrigues (Gibbs) parameters `g = tan(phi/2) axis`:
    /// `R = I + 2/(1+|g|^2) (hat g + hat g^2)`.
    pub fn from_rodrigues_parameters(g: &Vector3<f64>) -> Self {
        let k = hat(g);
        So3(Matrix3::identity() + (2.0 / (1.0 + g.norm_squared())) * (k + k * k))
    }

    /// Rodrigues (Gibbs) parameters `tan(phi/2) axis`; `None` at a half turn, where they are
    /// infinite.
    pub fn to_rodrigues_parameters(&self) -> Option<Vector3<f64>> {
        let den = 1.0 + self.0.trace();
        if den <= 1e-12 {
            return None;
        }
        Some(vee2(&self.0) / den)
    }

    /// From a Hamilton quaternion `(w, x, y, z)`; it is normalised first. Refuses a zero or
    /// non-finite quaternion.
    pub fn from_quaternion(q: [f64; 4]) -> Result<Self, RotationError> {
        let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !n.is_finite() {
            return Err(RotationError::NonFinite);
        }
        if n < 1e-12 {
            return Err(RotationError::NotARotation {
                orthogonality: f64::NAN,
                det: 0.0,
            });
        }
        let [w, x, y, z] = q.map(|c| c / n);
        Ok(So3(Matrix3::new(
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        )))
    }

    /// The Hamilton quaternion `(w, x, y, z)` with `w >= 0`.
    pub fn to_quaternion(&self) -> [f64; 4] {
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.0));
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        [s * q.w, s * q.i, s * q.j, s * q.k]
    }

    /// Rotation about x by `a`.
    pub fn rx(a: f64) -> Self {
        let (s, c) = a.sin_cos();
        So3(Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c))
    }

    /// Rotation about y by `a`.
    pub fn ry(a: f64) -> Self {
        let (s, c) = a.sin_cos();
        So3(Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c))
    }

    /// Rotation about z by `a`.
    pub fn rz(a: f64) -> Self {
        let (s, c) = a.sin_cos();
        So3(Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0))
    }

    /// `Rz(yaw) Ry(pitch) Rx(roll)`.
    pub fn from_euler_zyx(roll: f64, pitch: f64, yaw: f64) -> Self {
        So3::rz(yaw) * So3::ry(pitch) * So3::rx(roll)
    }

    /// ZYX Euler angles `(roll, pitch, yaw)`, pitch in `[-pi/2, pi/2]`. At gimbal lock
    /// (`|pitch| = pi/2`) roll is set to 0 and the rest goes to yaw.
    pub fn to_euler_zyx(&self) -> (f64, f64, f64) {
        let r = &self.0;
        let pitch = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
        if r[(2, 0)].abs() < 1.0 - 1e-12 {
            (
                r[(2, 1)].atan2(r[(2, 2)]),
                pitch,
                r[(1, 0)].atan2(r[(0, 0)]),
            )
        } else {
            (0.0, pitch, (-r[(0, 1)]).atan2(r[(1, 1)]))
        }
    }

    /// The longitudinal angle `atan2(R13, R33)` over the full `(-pi, pi]` (DESIGN section 2).
    pub fn pitch_planar(&self) -> f64 {
        self.0[(0, 2)].atan2(self.0[(2, 2)])
    }

    /// `||R^T R - I||_F`: how far round-off has moved the matrix off SO(3).
    pub fn orthogonality_error(&self) -> f64 {
        (self.0.transpose() * self.0 - Matrix3::identity()).norm()
    }

    /// Geodesic interpolation `exp(s log(A B^T)) B` from `b` (s = 0) to `a` (s = 1).
    pub fn geodesic(a: &So3, b: &So3, s: f64) -> So3 {
        So3::exp(&(s * (*a * b.transpose()).log())) * *b
    }
}

impl Mul for So3 {
    type Output = So3;
    #[inline]
    fn mul(self, rhs: So3) -> So3 {
        So3(self.0 * rhs.0)
    }
}

impl Mul<Vector3<f64>> for So3 {
    type Output = Vector3<f64>;
    #[inline]
    fn mul(self, rhs: Vector3<f64>) -> Vector3<f64> {
        self.0 * rhs
    }
}

impl Mul<&Vector3<f64>> for &So3 {
    type Output = Vector3<f64>;
    #[inline]
    fn mul(self, rhs: &Vector3<f64>) -> Vector3<f64> {
        self.0 * rhs
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn hat_is_cross_product_and_vee_inverts_it() {
        let a = v(0.3, -1.2, 2.0);
        let b = v(-0.7, 0.4, 1.1);
        assert!((hat(&a) * b - a.cross(&b)).norm() < 1e-15);
        assert!((vee(&hat(&a)) - a).norm() < 1e-15);
    }

    #[test]
    fn exp_log_round_trip_over_all_angles() {
        let axis = v(0.2, -0.5, 0.8).normalize();
        for k in 0..=2000 {
            let theta = PI * k as f64 / 2000.0;
            let w = axis * theta;
            let r = So3::exp(&w);
            assert!(r.orthogonality_error() < 1e-14);
            let back = r.log();
            if theta < PI - 1e-9 {
                assert!(
                    (back - w).norm() < 1e-12,
                    "theta {theta}: {back:?} vs {w:?}"
                );
            } else {
                // Axis sign is a convention at exactly pi; the rotation must round-trip.
                assert!((So3::exp(&back).matrix() - r.matrix()).norm() < 1e-12);
            }
        }
        for theta in [1e-12, 1e-9, 1e-6, 1e-4, 1.0001e-4, PI - 1e-6, PI - 1e-9] {
            let w = axis * theta;
            let back = So3::exp(&w).log();
            // Near pi the angle is recovered from acos-like data: 1e-9 is the conditioning limit.
            let tol = if theta > 3.0 {
                1e-9
            } else {
                1e-12 * (1.0 + theta)
            };
            assert!(
                (back - w).norm() < tol,
                "theta {theta}: err {}",
                (back - w).norm()
            );
        }
    }

    #[test]
    fn log_at_exactly_pi_uses_the_euler_axis() {
        let r = So3::ry(PI);
        let w = r.log();
        assert!((w - v(0.0, PI, 0.0)).norm() < 1e-12, "{w:?}");
    }

    #[test]
    fn quaternion_round_trip_and_hamilton_convention() {
        // 90 deg about z: q = (cos 45, 0, 0, sin 45); maps x to y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let r = So3::from_quaternion([h, 0.0, 0.0, h]).unwrap();
        assert!((r * v(1.0, 0.0, 0.0) - v(0.0, 1.0, 0.0)).norm() < 1e-15);
        let r = So3::from_euler_zyx(0.3, -1.1, 2.5);
        let q = r.to_quaternion();
        let back = So3::from_quaternion(q).unwrap();
        assert!((back.matrix() - r.matrix()).norm() < 1e-14);
        assert!(So3::from_quaternion([0.0; 4]).is_err());
        assert!(So3::from_quaternion([f64::NAN, 0.0, 0.0, 1.0]).is_err());
    }

    #[test]
    fn euler_zyx_round_trip_and_pitch_planar() {
        let (roll, pitch, yaw) = (-0.35, 1.05, 0.7);
        let r = So3::from_euler_zyx(roll, pitch, yaw);
        let (a, b, c) = r.to_euler_zyx();
        assert!((a - roll).abs() < 1e-14 && (b - pitch).abs() < 1e-14 && (c - yaw).abs() < 1e-14);
        for p in [-3.0, -2.0, 0.5, 2.0, 3.1, PI] {
            assert!((So3::ry(p).pitch_planar() - p).abs() < 1e-14, "{p}");
        }
    }

    #[test]
    fn rodrigues_parameters_round_trip_and_match_exp() {
        let w = v(0.4, -0.9, 0.3);
        let g = w.normalize() * (0.5 * w.norm()).tan();
        let r = So3::from_rodrigues_parameters(&g);
        assert!((r.matrix() - So3::exp(&w).matrix()).norm() < 1e-14);
        assert!((r.to_rodrigues_parameters().unwrap() - g).norm() < 1e-14);
        assert!(So3::rx(PI).to_rodrigues_parameters().is_none());
    }

    #[test]
    fn geodesic_interpolation_hits_end_points_and_midpoint() {
        let a = So3::from_euler_zyx(0.1, 0.8, -0.4);
        let b = So3::from_euler_zyx(-0.3, 0.2, 0.5);
        assert!((So3::geodesic(&a, &b, 0.0).matrix() - b.matrix()).norm() < 1e-14);
        assert!((So3::geodesic(&a, &b, 1.0).matrix() - a.matrix()).norm() < 1e-14);
        let m = So3::geodesic(&a, &b, 0.5);
        let total = a.angle_to(&b);
        assert!((m.angle_to(&b) - 0.5 * total).abs() < 1e-13);
        assert!((m.angle_to(&a) - 0.5 * total).abs() < 1e-13);
    }

    #[test]
    fn nearest_rotation_repairs_noise_and_refuses_garbage() {
        let r = So3::from_euler_zyx(0.2, 0.4, 0.6);
        let noisy = r.matrix() + Matrix3::from_fn(|i, j| 1e-3 * ((i * 3 + j) as f64).sin());
        let fixed = So3::nearest(&noisy).unwrap();
        assert!(fixed.orthogonality_error() < 1e-14);
        assert!(fixed.angle_to(&r) < 2e-3);
        assert!(So3::nearest(&Matrix3::zeros()).is_err());
        assert!(So3::nearest(&-Matrix3::identity()).is_err());
        assert!(So3::from_matrix(&(2.0 * Matrix3::identity()), 1e-9).is_err());
    }

    #[test]
    fn inverse_right_jacobian_maps_right_perturbations_to_the_rotation_vector() {
        for w in [
            v(1e-4, -2e-4, 3e-5),
            v(0.02, 0.06, -0.03),
            v(0.4, -0.9, 0.3),
        ] {
            let d = v(1e-7, -2e-7, 1.5e-7);
            let lhs = So3::exp(&w) * So3::exp(&d);
            let rhs = So3::exp(&(w + inverse_right_jacobian_times(&w, &d)));
            // The O(|d|^2 |w|) remainder: 1e-14.
            assert!((lhs.matrix() - rhs.matrix()).norm() < 1e-13, "{w:?}");
            // A wrong coefficient leaves O(|d| |w|^2): 1e-8 for the largest w.
        }
    }

    #[test]
    fn small_angle_sine_and_cosine_match_the_library() {
        let mut worst: f64 = 0.0;
        for k in 0..=2000 {
            let x = -0.3 + 0.6 * k as f64 / 2000.0;
            let (s, c) = sin_cos_small(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst <= 2.3e-16, "{worst:e}");
    }

    #[test]
    fn rotation_about_a_unit_axis_is_exp() {
        let n = Vector3::new(0.3, -0.8, 0.5).normalize();
        let (mut diff, mut orth): (f64, f64) = (0.0, 0.0);
        for k in 0..100 {
            let theta = -10.0 + 0.2 * k as f64;
            let a = So3::about_unit_axis(&n, theta);
            diff = diff.max((a.matrix() - So3::exp(&(theta * n)).matrix()).norm());
            orth = orth.max(a.orthogonality_error());
        }
        assert!(diff < 3e-15 && orth < 2e-15, "{diff:e} {orth:e}");
    }

    /// The Newton-Schulz fast path gives the SVD's polar factor, from round-off-level noise up
    /// to the 0.1 limit of the fast path and beyond it (scaled and skewed matrices, SVD path).
    #[test]
    fn nearest_rotation_is_the_polar_factor_on_every_path() {
        let (mut worst, mut orth): (f64, f64) = (0.0, 0.0);
        for k in 0..300 {
            let r = So3::from_euler_zyx(0.1 * k as f64, 0.03 * k as f64 - 1.5, -0.07 * k as f64);
            let amp = [1e-14, 1e-9, 1e-4, 1e-2, 3e-2, 0.2][k % 6];
            let scale = if k % 7 == 0 { 1.7 } else { 1.0 };
            let m = scale * r.matrix()
                + Matrix3::from_fn(|i, j| amp * ((k * 9 + i * 3 + j) as f64 * 1.3).sin());
            let svd = m.svd(true, true);
            let polar = svd.u.unwrap() * svd.v_t.unwrap();
            let got = So3::nearest(&m).unwrap();
            worst = worst.max((got.matrix() - polar).norm());
            // Newton-Schulz (amp <= 1e-2, unscaled) ends at round-off, 5e-16; nalgebra's SVD
            // leaves about 3e-15.
            let fast = amp <= 1e-2 && scale == 1.0;
            let limit = if fast { 1e-15 } else { 5e-15 };
            assert!(
                got.orthogonality_error() < limit,
                "{k}: {:e}",
                got.orthogonality_error()
            );
            orth = orth.max(got.orthogonality_error());
        }
        assert!(worst < 1e-14, "{worst:e} (orthogonality at most {orth:e})");
    }
}
