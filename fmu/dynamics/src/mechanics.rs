//! Body-appendage mechanics shared by the continuous model and the LGVI (DESIGN section 3):
//! masses, the 6x6 mass matrix `M6(Q)`, the Legendre map and its inverse, kinetic energy and
//! total angular momentum.
//!
//! `v = (W_b, W_a)` (body rates in their own frames), `Q = R_b^T R_a`,
//! `M_bb = J_b - mu hat(d_b)^2`, `M_aa = J_a - mu hat(d_a)^2`, `M_ba = mu hat(d_b) Q hat(d_a)`.

use crate::params::{JointKind, ParamError, PlantParams};
use crate::so3::{hat, So3};
use crate::sym3::adjugate_sym3;
use nalgebra::{Matrix3, Matrix4, Matrix6, SMatrix, Vector3, Vector4, Vector6};

/// Mass properties and joint geometry derived from [`PlantParams`].
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// Joint kind.
    pub joint: JointKind,
    /// Body mass.
    pub m_b: f64,
    /// Appendage mass.
    pub m_a: f64,
    /// `mu = m_a m_b / (m_a + m_b)`.
    pub mu: f64,
    /// Body inertia (body frame).
    pub j_b: Matrix3<f64>,
    /// Appendage inertia (appendage frame).
    pub j_a: Matrix3<f64>,
    /// Diagonal of `J_d = tr(J)/2 I - J` of the body (diagonal: principal axes).
    pub jd_b: Vector3<f64>,
    /// Diagonal of `J_d` of the appendage.
    pub jd_a: Vector3<f64>,
    /// Body COM to joint (body frame).
    pub d_b: Vector3<f64>,
    /// Appendage COM to joint (appendage frame).
    pub d_a: Vector3<f64>,
    /// Unit joint axis (body frame; also appendage frame, as `E n = n`).
    pub n: Vector3<f64>,
    /// `M_bb = J_b - mu hat(d_b)^2`, the constant body block of `M6`.
    pub m_bb: Matrix3<f64>,
    /// `M_aa = J_a - mu hat(d_a)^2`, the constant appendage block of `M6`.
    pub m_aa: Matrix3<f64>,
    /// The revolute mass matrix as a trigonometric polynomial of the joint angle.
    revolute_trig: RevoluteMassTrig,
    /// The revolute joint's inertia at zero momentum as a ratio of trigonometric polynomials.
    joint_inertia_trig: JointInertiaTrig,
    /// `det(top)` and `adj(top) side` of the revolute mass matrix: the body rate per joint rate
    /// at zero momentum is `-adj(top) side / det(top)`.
    rate_ratio_trig: TrigPolys<4>,
}

/// The blocks of the revolute mass matrix `B^T M6 B` as trigonometric polynomials of the joint
/// angle: with `E(theta) = A_0 + cos(theta) A_1 + sin(theta) A_2` (`A_0 = n n^T`,
/// `A_1 = I - n n^T`, `A_2 = hat(n)`) every block is a polynomial in `k = (1, cos, sin)`:
/// `top = sum T_m k^m` over the monomials `1, c, s, c^2, s^2, c s`, `side = S_0 + c S_1 + s S_2`.
/// About 70 flops per evaluation instead of five 3x3 products.
#[derive(Debug, Clone, PartialEq)]
struct RevoluteMassTrig {
    top: [Matrix3<f64>; 6],
    side: [Vector3<f64>; 3],
    corner: f64,
}

impl RevoluteMassTrig {
    fn new(
        m_bb: &Matrix3<f64>,
        m_aa: &Matrix3<f64>,
        mu: f64,
        d_b: &Vector3<f64>,
        d_a: &Vector3<f64>,
        n: &Vector3<f64>,
    ) -> Self {
        let a = [
            n * n.transpose(),
            Matrix3::identity() - n * n.transpose(),
            hat(n),
        ];
        let (hb, ha) = (hat(d_b), hat(d_a));
        // Q_ij: the top block's term in k_i k_j (Mba E^T, its transpose, E Maa E^T).
        let q = |i: usize, j: usize| {
            let x = mu * hb * a[i] * ha * a[j].transpose();
            x + x.transpose() + a[i] * m_aa * a[j].transpose()
        };
        RevoluteMassTrig {
            top: [
                m_bb + q(0, 0),
                q(0, 1) + q(1, 0),
                q(0, 2) + q(2, 0),
                q(1, 1),
                q(2, 2),
                q(1, 2) + q(2, 1),
            ],
            side: [0, 1, 2].map(|i| mu * hb * a[i] * ha * n + a[i] * m_aa * n),
            corner: n.dot(&(m_aa * n)),
        }
    }

    fn eval(&self, c: f64, s: f64) -> (Matrix3<f64>, Vector3<f64>, f64) {
        let t = &self.top;
        let top = t[0] + c * t[1] + s * t[2] + (c * c) * t[3] + (s * s) * t[4] + (c * s) * t[5];
        let side = self.side[0] + c * self.side[1] + s * self.side[2];
        (top, side, self.corner)
    }

    /// The derivatives of `top` and `side` with respect to the joint angle at `(cos, sin)`.
    fn slope(&self, c: f64, s: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let t = &self.top;
        let top = -s * t[1]
            + c * t[2]
            + (-2.0 * c * s) * t[3]
            + (2.0 * s * c) * t[4]
            + (c * c - s * s) * t[5];
        (top, -s * self.side[1] + c * self.side[2])
    }
}

/// Degree of the trigonometric polynomials of [`JointInertiaTrig`]: `det(top)` is a cubic form
/// in the degree-2 entries of `top`.
const JOINT_INERTIA_DEGREE: usize = 6;

/// The revolute joint's inertia at zero momentum, the Schur complement
/// `I(theta) = corner - side^T top^-1 side` of the revolute mass matrix, as
/// `corner - N(theta) / D(theta)` with `D = det(top)` and `N = side^T adj(top) side`: both
/// trigonometric polynomials of degree 6 (`top` is of degree 2 in `(cos, sin)`, `side` of degree
/// 1), stored by their Fourier coefficients. One evaluation, with its slope in closed form, is
/// about 100 flops instead of the 350 of evaluating the blocks and factorising them; the
/// controller's joint estimates take ten per sample.
#[derive(Debug, Clone, PartialEq)]
struct JointInertiaTrig {
    corner: f64,
    /// The constant terms of `D` and `N`.
    constant: [f64; 2],
    /// Per degree `k = 1, 2, ...`: the coefficients of `cos k theta` and `sin k theta` in `D`,
    /// then in `N`.
    terms: [[f64; 4]; JOINT_INERTIA_DEGREE],
    /// The same times `k`: the slopes' coefficients.
    slope_terms: [[f64; 4]; JOINT_INERTIA_DEGREE],
    /// The highest degree with a coefficient above the transform's round-off (the default
    /// geometry's are of degree 3 and 4: its axis is a principal axis).
    degree: usize,
}

impl JointInertiaTrig {
    /// The coefficients from `D` and `N` sampled at 16 equally spaced angles (exact for degree
    /// <= 7: the discrete Fourier transform of a trigonometric polynomial of lower degree than
    /// half the samples has no aliasing).
    fn new(trig: &RevoluteMassTrig) -> Self {
        const SAMPLES: usize = 16;
        let mut constant = [0.0; 2];
        let mut terms = [[0.0; 4]; JOINT_INERTIA_DEGREE];
        for m in 0..SAMPLES {
            let theta = 2.0 * std::f64::consts::PI * m as f64 / SAMPLES as f64;
            let (s, c) = theta.sin_cos();
            let (top, side, _) = trig.eval(c, s);
            let (d, n) = (top.determinant(), side.dot(&(adjugate_sym3(&top) * side)));
            constant[0] += d / SAMPLES as f64;
            constant[1] += n / SAMPLES as f64;
            for (k, t) in (1..).zip(terms.iter_mut()) {
                let (sk, ck) = (k as f64 * theta).sin_cos();
                let w = 2.0 / SAMPLES as f64;
                for (coef, term) in t.iter_mut().zip([d * ck, d * sk, n * ck, n * sk]) {
                    *coef += w * term;
                }
            }
        }
        // Coefficients at the level of the transform's round-off (1e-16 of the samples) are
        // zero in exact arithmetic; the degrees above the last significant one are not summed.
        let size =
            |col: usize| constant[col / 2].abs() + terms.iter().map(|t| t[col].abs()).sum::<f64>();
        let noise = [0, 1, 2, 3].map(|col| 1e-15 * size(col - col % 2));
        let degree = (1..=JOINT_INERTIA_DEGREE)
            .rev()
            .find(|&k| (0..4).any(|col| terms[k - 1][col].abs() > noise[col]))
            .unwrap_or(0);
        let mut slope_terms = terms;
        for (k, t) in (1..).zip(slope_terms.iter_mut()) {
            *t = t.map(|x| k as f64 * x);
        }
        JointInertiaTrig {
            corner: trig.corner,
            constant,
            terms,
            slope_terms,
            degree,
        }
    }

    /// `(I, dI/dtheta, D)` at `(cos theta, sin theta)`; the slope is 0 unless `with_slope`.
    #[inline(always)]
    fn eval(&self, c: f64, s: f64, with_slope: bool) -> (f64, f64, f64) {
        let [mut d, mut n] = self.constant;
        let (mut dd, mut dn) = (0.0, 0.0);
        let degree = self.degree;
        let multiples = multiple_angles(c, s, degree);
        for ((t, dt), &(ck, sk)) in self.terms[..degree]
            .iter()
            .zip(&self.slope_terms[..degree])
            .zip(&multiples)
        {
            d += t[0] * ck + t[1] * sk;
            n += t[2] * ck + t[3] * sk;
            if with_slope {
                dd += dt[1] * ck - dt[0] * sk;
                dn += dt[3] * ck - dt[2] * sk;
            }
        }
        // One division: the slope shares the reciprocal (the controller's sub-steps chain
        // these evaluations, so each division's latency counts).
        let inv_d = 1.0 / d;
        let ratio = n * inv_d;
        (self.corner - ratio, (ratio * dd - dn) * inv_d, d)
    }
}

/// `(cos k theta, sin k theta)` for `k = 1..=degree` (zeros above 4 when `degree <= 4`) from
/// `(c, s) = (cos theta, sin theta)` by complex multiplication in a tree (`m4 = m2^2`,
/// `m6 = m3^2`, the others `m(k-1) m1`: at most three dependent products deep, not `degree` as
/// in the chain `k -> k + 1`), for the controller's sub-steps, whose evaluations chain.
#[inline(always)]
fn multiple_angles(c: f64, s: f64, degree: usize) -> [(f64, f64); JOINT_INERTIA_DEGREE] {
    let times = |(a, b): (f64, f64), (x, y): (f64, f64)| (a * x - b * y, b * x + a * y);
    let m1 = (c, s);
    let m2 = times(m1, m1);
    let m3 = times(m2, m1);
    let m4 = times(m2, m2);
    let (m5, m6) = if degree > 4 {
        (times(m4, m1), times(m3, m3))
    } else {
        ((0.0, 0.0), (0.0, 0.0))
    };
    [m1, m2, m3, m4, m5, m6]
}

/// `K` trigonometric polynomials of degree at most 6 in the joint angle, by their Fourier
/// coefficients (from 16 equally spaced samples: exact, no aliasing, for degree <= 7).
#[derive(Debug, Clone, PartialEq)]
struct TrigPolys<const K: usize> {
    constant: [f64; K],
    /// Per degree `k = 1, 2, ...`: each polynomial's coefficients of `cos k theta`, `sin k theta`.
    terms: [[[f64; 2]; K]; JOINT_INERTIA_DEGREE],
    /// The highest degree with a coefficient above the transform's round-off.
    degree: usize,
}

impl<const K: usize> TrigPolys<K> {
    /// From the polynomials' values `sample(cos, sin)`.
    fn sampled(sample: impl Fn(f64, f64) -> [f64; K]) -> Self {
        const SAMPLES: usize = 16;
        let mut constant = [0.0; K];
        let mut terms = [[[0.0; 2]; K]; JOINT_INERTIA_DEGREE];
        for m in 0..SAMPLES {
            let theta = 2.0 * std::f64::consts::PI * m as f64 / SAMPLES as f64;
            let (s, c) = theta.sin_cos();
            let values = sample(c, s);
            for (sum, v) in constant.iter_mut().zip(values) {
                *sum += v / SAMPLES as f64;
            }
            for (k, t) in (1..).zip(terms.iter_mut()) {
                let (sk, ck) = (k as f64 * theta).sin_cos();
                let w = 2.0 / SAMPLES as f64;
                for (coef, v) in t.iter_mut().zip(values) {
                    coef[0] += w * v * ck;
                    coef[1] += w * v * sk;
                }
            }
        }
        // Coefficients at the transform's round-off (1e-16 of the samples) are zero in exact
        // arithmetic; degrees above the last significant one are not summed.
        let noise: [f64; K] = std::array::from_fn(|i| {
            let size = constant[i].abs()
                + terms
                    .iter()
                    .map(|t| t[i][0].abs() + t[i][1].abs())
                    .sum::<f64>();
            1e-15 * size
        });
        let degree = (1..=JOINT_INERTIA_DEGREE)
            .rev()
            .find(|&k| (0..K).any(|i| terms[k - 1][i].iter().any(|x| x.abs() > noise[i])))
            .unwrap_or(0);
        TrigPolys {
            constant,
            terms,
            degree,
        }
    }

    /// The polynomials at `(cos theta, sin theta)`.
    #[inline]
    fn eval(&self, c: f64, s: f64) -> [f64; K] {
        let mut sum = self.constant;
        let (mut ck, mut sk) = (1.0, 0.0);
        for t in &self.terms[..self.degree] {
            (ck, sk) = (ck * c - sk * s, sk * c + ck * s);
            for (v, coef) in sum.iter_mut().zip(t) {
                *v += coef[0] * ck + coef[1] * sk;
            }
        }
        sum
    }
}

/// `J_d = tr(J)/2 I - J`.
pub fn j_d(j: &Matrix3<f64>) -> Matrix3<f64> {
    0.5 * j.trace() * Matrix3::identity() - j
}

impl Geometry {
    /// Validates `p` and derives the geometry.
    pub fn new(p: &PlantParams) -> Result<Self, ParamError> {
        p.validate()?;
        let j_b = Matrix3::from_diagonal(&Vector3::from(p.j_body));
        let j_a = Matrix3::from_diagonal(&Vector3::from(p.j_app));
        let mu = p.m_app * p.m_body / (p.m_app + p.m_body);
        let (d_b, d_a, n) = (
            Vector3::from(p.d_body),
            Vector3::from(p.d_app),
            p.unit_axis(),
        );
        let (hb, ha) = (hat(&d_b), hat(&d_a));
        let (m_bb, m_aa) = (j_b - mu * hb * hb, j_a - mu * ha * ha);
        let revolute_trig = RevoluteMassTrig::new(&m_bb, &m_aa, mu, &d_b, &d_a, &n);
        let rate_ratio_trig = TrigPolys::sampled(|c, s| {
            let (top, side, _) = revolute_trig.eval(c, s);
            let r = adjugate_sym3(&top) * side;
            [top.determinant(), r.x, r.y, r.z]
        });
        Ok(Geometry {
            joint_inertia_trig: JointInertiaTrig::new(&revolute_trig),
            rate_ratio_trig,
            revolute_trig,
            m_bb,
            m_aa,
            joint: p.joint_type,
            m_b: p.m_body,
            m_a: p.m_app,
            mu,
            jd_b: j_d(&j_b).diagonal(),
            jd_a: j_d(&j_a).diagonal(),
            j_b,
            j_a,
            d_b,
            d_a,
            n,
        })
    }

    /// `E(theta) = exp(theta hat(n))`.
    pub fn joint_rotation(&self, theta: f64) -> So3 {
        So3::about_unit_axis(&self.n, theta)
    }

    /// `M_ba = mu hat(d_b) Q hat(d_a)`, the coupling block of `M6` at `Q`.
    pub fn coupling_block(&self, q: &Matrix3<f64>) -> Matrix3<f64> {
        self.mu * hat(&self.d_b) * q * hat(&self.d_a)
    }

    /// `M6(Q)`.
    pub fn mass_matrix(&self, q: &So3) -> Matrix6<f64> {
        self.mass_matrix_of(q.matrix())
    }

    /// `M6(Q)` for any matrix `Q`: the continuous model's integrated `Q` is orthogonal only to
    /// its tolerance, so it is not an [`So3`].
    pub fn mass_matrix_of(&self, q: &Matrix3<f64>) -> Matrix6<f64> {
        let mba = self.coupling_block(q);
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.m_bb);
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&mba);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&mba.transpose());
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.m_aa);
        m
    }

    /// The map `B(theta)` from `(W_b, theta_dot)` to `v = (W_b, E^T W_b + theta_dot n)`.
    pub fn revolute_velocity_map(&self, e: &So3) -> SMatrix<f64, 6, 4> {
        let mut b = SMatrix::<f64, 6, 4>::zeros();
        b.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        b.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&e.matrix().transpose());
        b.fixed_view_mut::<3, 1>(3, 3).copy_from(&self.n);
        b
    }

    /// Revolute mass matrix `B^T M6 B`: maps `(W_b, theta_dot)` to `(P, p_theta)`, with `P` the
    /// total angular momentum in the body frame and `p_theta = n . P_a`.
    pub fn revolute_mass_matrix(&self, theta: f64) -> Matrix4<f64> {
        self.revolute_mass_matrix_at(&self.joint_rotation(theta))
    }

    /// [`Geometry::revolute_mass_matrix`] at a given `E(theta)`, a rotation about `n` (see
    /// [`Geometry::revolute_mass_blocks`]).
    pub fn revolute_mass_matrix_at(&self, e: &So3) -> Matrix4<f64> {
        let (top, side, corner) = self.revolute_mass_blocks(e);
        let mut m = Matrix4::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&top);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&side);
        m.fixed_view_mut::<1, 3>(3, 0).copy_from(&side.transpose());
        m[(3, 3)] = corner;
        m
    }

    /// The blocks `(top, side, corner)` of the revolute mass matrix at `E(theta)`:
    /// `[[Mbb + Mba E^T + E Mab + E Maa E^T, (Mba + E Maa) n], [., n^T Maa n]]`
    /// (`B^T M6 B` with `B = [[I, 0], [E^T, n]]`). `e` must be a rotation about `n`:
    /// `cos(theta) = (tr E - 1)/2` and `sin(theta) = n . vee(E)` are read off it.
    pub fn revolute_mass_blocks(&self, e: &So3) -> (Matrix3<f64>, Vector3<f64>, f64) {
        let em = e.matrix();
        debug_assert!(
            (em * self.n - self.n).norm() < 1e-9,
            "revolute_mass_blocks: E is not a rotation about the joint axis"
        );
        let c = 0.5 * (em.trace() - 1.0);
        let s = self.n.dot(&crate::so3::vee(em));
        self.revolute_trig.eval(c, s)
    }

    /// [`Geometry::revolute_mass_blocks`] at joint angle `theta`.
    pub fn revolute_mass_blocks_at_angle(&self, theta: f64) -> (Matrix3<f64>, Vector3<f64>, f64) {
        let (s, c) = theta.sin_cos();
        self.revolute_trig.eval(c, s)
    }

    /// [`Geometry::revolute_mass_blocks`] at the joint angle's cosine `c` and sine `s`.
    pub fn revolute_mass_blocks_cs(&self, c: f64, s: f64) -> (Matrix3<f64>, Vector3<f64>, f64) {
        self.revolute_trig.eval(c, s)
    }

    /// The revolute mass matrix's blocks by the matrix products of their definition (the
    /// reference [`Geometry::revolute_mass_blocks`] is tested against).
    pub fn revolute_mass_blocks_by_products(&self, e: &So3) -> (Matrix3<f64>, Vector3<f64>, f64) {
        let em = e.matrix();
        let (mbb, maa) = (&self.m_bb, &self.m_aa);
        let mba = self.coupling_block(em);
        let mba_et = mba * em.transpose();
        let e_maa = em * maa;
        let top = mbb + mba_et + mba_et.transpose() + e_maa * em.transpose();
        let side = mba * self.n + e_maa * self.n;
        (top, side, self.n.dot(&(maa * self.n)))
    }

    /// The joint's effective inertia about `n` at angle `theta` with the body free (zero total
    /// momentum): the Schur complement `n^T Maa n - side^T top^-1 side` of the revolute mass
    /// matrix, i.e. `1 / (M4^-1)_33`. Evaluated as a ratio of trigonometric polynomials
    /// (`JointInertiaTrig`); `None` where the mass matrix is not positive definite.
    pub fn revolute_joint_inertia(&self, theta: f64) -> Option<f64> {
        let (s, c) = theta.sin_cos();
        self.revolute_joint_inertia_at(c, s)
    }

    /// [`Geometry::revolute_joint_inertia`] at the joint angle whose cosine and sine are
    /// `(c, s)` (for callers that advance them without calling `sin_cos`).
    #[inline]
    pub fn revolute_joint_inertia_at(&self, c: f64, s: f64) -> Option<f64> {
        self.joint_inertia_from_trig(c, s, false).map(|(i, _)| i)
    }

    /// [`Geometry::revolute_joint_inertia`] and its slope `dI/dtheta`. The slope carries the
    /// velocity-product term of the joint's motion at zero momentum,
    /// `I theta'' = tau - 1/2 dI/dtheta theta'^2`.
    pub fn revolute_joint_inertia_slope(&self, theta: f64) -> Option<(f64, f64)> {
        let (s, c) = theta.sin_cos();
        self.revolute_joint_inertia_slope_at(c, s)
    }

    /// [`Geometry::revolute_joint_inertia_slope`] at the joint angle whose cosine and sine are
    /// `(c, s)`.
    #[inline]
    pub fn revolute_joint_inertia_slope_at(&self, c: f64, s: f64) -> Option<(f64, f64)> {
        self.joint_inertia_from_trig(c, s, true)
    }

    /// The joint inertia (and slope) from the trigonometric ratio. Where the ratio is not
    /// positive (a mass matrix at the edge of validation, where its digits cancel), the
    /// factorisation of [`Geometry::revolute_joint_inertia_factorised`] decides.
    #[inline(always)]
    fn joint_inertia_from_trig(&self, c: f64, s: f64, with_slope: bool) -> Option<(f64, f64)> {
        let (i, di, det) = self.joint_inertia_trig.eval(c, s, with_slope);
        if det > 0.0 && i > 0.0 && i.is_finite() && di.is_finite() {
            Some((i, di))
        } else {
            self.revolute_joint_inertia_factorised(c, s)
                .map(|(i, di)| (i, if with_slope { di } else { 0.0 }))
        }
    }

    /// [`Geometry::revolute_joint_inertia_slope_at`] by factorising the revolute mass matrix's
    /// blocks (the reference the trigonometric form is tested against): with `x = top^-1 side`,
    /// `I = corner - side^T x` and `dI/dtheta = x^T top' x - 2 side'^T x`.
    pub fn revolute_joint_inertia_factorised(&self, c: f64, s: f64) -> Option<(f64, f64)> {
        let (top, side, corner) = self.revolute_trig.eval(c, s);
        let f = crate::bordered::Bordered3::new_spd(&top, &side, corner)?;
        let (dtop, dside) = self.revolute_trig.slope(c, s);
        let x = f.a_inv_b();
        Some((
            f.schur_complement(),
            x.dot(&(dtop * x)) - 2.0 * dside.dot(x),
        ))
    }

    /// The body rate per unit joint rate at zero momentum (body frame), at angle `theta`:
    /// `-top^-1 side` of the revolute mass matrix (its component along `n` is
    /// [`Geometry::body_rate_per_joint_rate`]).
    pub fn revolute_body_rate_per_joint_rate(&self, theta: f64) -> Option<Vector3<f64>> {
        let (s, c) = theta.sin_cos();
        self.revolute_body_rate_per_joint_rate_at(c, s)
    }

    /// [`Geometry::revolute_body_rate_per_joint_rate`] at the joint angle whose cosine and sine
    /// are `(c, s)`: `-adj(top) side / det(top)` as trigonometric polynomials, or by factorising
    /// the blocks where `det(top)` is not positive.
    pub fn revolute_body_rate_per_joint_rate_at(&self, c: f64, s: f64) -> Option<Vector3<f64>> {
        let [det, rx, ry, rz] = self.rate_ratio_trig.eval(c, s);
        let ratio = -Vector3::new(rx, ry, rz) / det;
        if det > 0.0 && ratio.iter().all(|x| x.is_finite()) {
            return Some(ratio);
        }
        let (top, side, corner) = self.revolute_trig.eval(c, s);
        crate::bordered::Bordered3::new_spd(&top, &side, corner).map(|f| -*f.a_inv_b())
    }

    /// Locked inertia about the system COM, body frame:
    /// `J_b + E J_a E^T + mu (|c|^2 I - c c^T)`, `c = E d_a - d_b`.
    pub fn locked_inertia(&self, theta: f64) -> Matrix3<f64> {
        let e = self.joint_rotation(theta);
        let c = e * self.d_a - self.d_b;
        self.j_b
            + e.matrix() * self.j_a * e.matrix().transpose()
            + self.mu * (c.norm_squared() * Matrix3::identity() - c * c.transpose())
    }

    /// Body rate per joint rate at zero momentum: the body pitch rate induced by unit joint rate
    /// (component along `n`), at joint angle `theta`; `None` if the locked inertia is singular
    /// (never for validated parameters, see [`crate::params::MASS_CONDITION_MAX`]).
    pub fn body_rate_per_joint_rate(&self, theta: f64) -> Option<f64> {
        let m4 = self.revolute_mass_matrix(theta);
        let mbb: Matrix3<f64> = m4.fixed_view::<3, 3>(0, 0).into();
        let mbt: Vector3<f64> = m4.fixed_view::<3, 1>(0, 3).into();
        // P = Mbb W_b + mbt theta_dot = 0.
        let w = -(mbb.try_inverse()? * mbt);
        let rate = w.dot(&self.n);
        rate.is_finite().then_some(rate)
    }

    /// Kinetic energy `1/2 v^T M6 v`.
    pub fn energy(&self, q: &So3, v: &Vector6<f64>) -> f64 {
        0.5 * v.dot(&(self.mass_matrix(q) * v))
    }

    /// `z = x_b - x_a = R_a d_a - R_b d_b` (world).
    pub fn relative_position(&self, r_b: &So3, r_a: &So3) -> Vector3<f64> {
        r_a * &self.d_a - r_b * &self.d_b
    }

    /// `z_dot = R_b hat(d_b) W_b - R_a hat(d_a) W_a` (world).
    pub fn relative_velocity(
        &self,
        r_b: &So3,
        r_a: &So3,
        w_b: &Vector3<f64>,
        w_a: &Vector3<f64>,
    ) -> Vector3<f64> {
        r_b * &self.d_b.cross(w_b) - r_a * &self.d_a.cross(w_a)
    }

    /// Solves `(P, p_theta) = B^T M6 B (W_b, theta_dot)`; `None` if the revolute mass matrix is
    /// not numerically positive definite at `theta` (never for validated parameters and a
    /// finite `theta`, see [`crate::params::MASS_CONDITION_MAX`]).
    pub fn revolute_velocities(
        &self,
        theta: f64,
        p: &Vector3<f64>,
        p_theta: f64,
    ) -> Option<Vector4<f64>> {
        let (top, side, corner) = self.revolute_mass_blocks_at_angle(theta);
        crate::bordered::Bordered3::new_spd(&top, &side, corner).map(|m| {
            let (w, theta_dot) = m.solve(p, p_theta);
            Vector4::new(w.x, w.y, w.z, theta_dot)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn body_rate_per_joint_rate_matches_design_folded_and_extended() {
        let g = Geometry::new(&PlantParams::harpoon_v2()).unwrap();
        let folded = g.body_rate_per_joint_rate(0.0).unwrap().abs();
        let extended = g
            .body_rate_per_joint_rate(std::f64::consts::PI)
            .unwrap()
            .abs();
        // DESIGN section 5 / issue 3: 0.014 folded, 0.37 extended.
        assert!((folded - 0.014).abs() < 0.001, "{folded}");
        assert!((extended - 0.37).abs() < 0.01, "{extended}");
    }

    #[test]
    fn revolute_mass_matrix_by_blocks_equals_b_transpose_m6_b() {
        let g = Geometry::new(&PlantParams::harpoon_v2()).unwrap();
        for theta in [0.0, 0.7, 2.0, 3.1] {
            let e = g.joint_rotation(theta);
            let b = g.revolute_velocity_map(&e);
            let full = b.transpose() * g.mass_matrix(&e) * b;
            assert!((full - g.revolute_mass_matrix_at(&e)).norm() < 1e-20);
        }
    }

    #[test]
    fn revolute_mass_blocks_as_trigonometric_polynomials_equal_the_products() {
        let mut p = PlantParams::harpoon_v2();
        let mut worst: f64 = 0.0;
        // The default geometry, then a skewed axis with off-axis joint offsets.
        for (axis, d_body, d_app) in [
            (p.axis, p.d_body, p.d_app),
            (
                [0.3, -0.8, 0.5],
                [0.01, -0.005, 0.04],
                [0.003, 0.002, 0.035],
            ),
        ] {
            (p.axis, p.d_body, p.d_app) = (axis, d_body, d_app);
            let g = Geometry::new(&p).unwrap();
            for k in 0..64 {
                let theta = -7.0 + 0.23 * k as f64;
                let e = g.joint_rotation(theta);
                let (t0, s0, _) = g.revolute_mass_blocks_by_products(&e);
                for (t, s, _) in [
                    g.revolute_mass_blocks(&e),
                    g.revolute_mass_blocks_at_angle(theta),
                ] {
                    worst = worst
                        .max((t - t0).norm() / t0.norm())
                        .max((s - s0).norm() / t0.norm());
                }
            }
        }
        assert!(worst < 1e-15, "{worst:e}");
    }

    #[test]
    fn revolute_joint_inertia_is_the_inverse_corner_of_the_mass_matrix() {
        let g = Geometry::new(&PlantParams::harpoon_v2()).unwrap();
        for theta in [0.0, 0.7, 2.0, 3.1, -2.5] {
            let inv = g.revolute_mass_matrix(theta).try_inverse().unwrap();
            let i = g.revolute_joint_inertia(theta).unwrap();
            assert!(
                (i * inv[(3, 3)] - 1.0).abs() < 1e-13,
                "{theta}: {i:e} vs {:e}",
                1.0 / inv[(3, 3)]
            );
        }
    }

    #[test]
    fn revolute_joint_inertia_slope_matches_central_differences() {
        let g = Geometry::new(&PlantParams::harpoon_v2()).unwrap();
        for theta in [0.0, 0.4, 1.3, 2.0, 3.1, -2.5, 7.0] {
            let (i, di) = g.revolute_joint_inertia_slope(theta).unwrap();
            assert_eq!(i, g.revolute_joint_inertia(theta).unwrap());
            let d = 1e-5;
            let fd = (g.revolute_joint_inertia(theta + d).unwrap()
                - g.revolute_joint_inertia(theta - d).unwrap())
                / (2.0 * d);
            assert!(
                (di - fd).abs() <= 1e-7 * i,
                "{theta}: {di:e} vs {fd:e} (I = {i:e})"
            );
        }
    }

    #[test]
    fn joint_inertia_as_a_trigonometric_ratio_equals_the_factorisation() {
        let mut p = PlantParams::harpoon_v2();
        let (mut worst_i, mut worst_slope): (f64, f64) = (0.0, 0.0);
        // The default geometry, then a skewed axis with off-axis joint offsets and a
        // non-spherical appendage.
        for (axis, d_body, d_app, j_app) in [
            (p.axis, p.d_body, p.d_app, p.j_app),
            (
                [0.3, -0.8, 0.5],
                [0.01, -0.005, 0.04],
                [0.003, 0.002, 0.035],
                [2e-7, 3e-7, 1.5e-7],
            ),
        ] {
            (p.axis, p.d_body, p.d_app, p.j_app) = (axis, d_body, d_app, j_app);
            let g = Geometry::new(&p).unwrap();
            for k in 0..500 {
                let theta = -20.0 + 0.0817 * k as f64;
                let (i, di) = g.revolute_joint_inertia_slope(theta).unwrap();
                let (sin, cos) = theta.sin_cos();
                let (i0, di0) = g.revolute_joint_inertia_factorised(cos, sin).unwrap();
                let scale = g.revolute_trig.corner;
                worst_i = worst_i.max((i - i0).abs() / i0);
                worst_slope = worst_slope.max((di - di0).abs() / scale);
            }
        }
        assert!(
            worst_i < 2e-14 && worst_slope < 5e-14,
            "{worst_i:e} {worst_slope:e}"
        );
    }

    #[test]
    fn body_rate_per_joint_rate_as_trigonometric_polynomials_equals_the_factorisation() {
        let mut p = PlantParams::harpoon_v2();
        let mut worst: f64 = 0.0;
        for axis in [p.axis, [0.3, -0.8, 0.5]] {
            p.axis = axis;
            let g = Geometry::new(&p).unwrap();
            for k in 0..200 {
                let theta = -9.0 + 0.0931 * k as f64;
                let w = g.revolute_body_rate_per_joint_rate(theta).unwrap();
                let (sin, cos) = theta.sin_cos();
                let (top, side, corner) = g.revolute_trig.eval(cos, sin);
                let f = crate::bordered::Bordered3::new_spd(&top, &side, corner).unwrap();
                worst = worst.max((w + f.a_inv_b()).norm() / w.norm());
            }
        }
        assert!(worst < 1e-13, "{worst:e}");
    }

    #[test]
    fn revolute_body_rate_per_joint_rate_is_the_zero_momentum_exchange() {
        let g = Geometry::new(&PlantParams::harpoon_v2()).unwrap();
        for theta in [0.0, 0.9, 2.2, 3.1, -1.4] {
            let w = g.revolute_body_rate_per_joint_rate(theta).unwrap();
            assert!((w.dot(&g.n) - g.body_rate_per_joint_rate(theta).unwrap()).abs() < 1e-14);
            // Zero total momentum: M4 (W_b, theta') = (0, p_theta) has no body part.
            let m4 = g.revolute_mass_matrix(theta);
            let v = Vector4::new(w.x, w.y, w.z, 1.0);
            let p = m4 * v;
            assert!(
                p.fixed_rows::<3>(0).norm() < 1e-12 * m4.norm(),
                "{theta}: {p:?}"
            );
        }
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite() {
        let g = Geometry::new(&PlantParams::harpoon_v2()).unwrap();
        let q = So3::from_euler_zyx(0.3, 1.2, -0.4);
        let m = g.mass_matrix(&q);
        assert!((m - m.transpose()).norm() < 1e-20);
        assert!(m.cholesky().is_some());
    }
}
