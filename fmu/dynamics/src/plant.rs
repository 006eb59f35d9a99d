//! The plant: body + appendage integrated by the Lie group variational integrator of DESIGN
//! section 4, with free-fall COM, body position, the rate servo, the gear and diagnostics.
//!
//! Discrete Lagrangian (`F_i = R_i[k]^T R_i[k+1]`, `J_d = tr(J)/2 I - J`,
//! `Dz = R_a[k](F_a - I) d_a - R_b[k](F_b - I) d_b`):
//! `L_d = (1/h)[tr((I - F_b) J_d,b) + tr((I - F_a) J_d,a)] + mu/(2h) |Dz|^2`.
//! Discrete Legendre transforms (body-frame momenta, `mv(F, Jd) = vee(F Jd - Jd F^T)`,
//! `mv'(F, Jd) = vee(Jd F - F^T Jd)`):
//! `P_b- = mv(F_b)/h + mu/h (R_b[k]^T Dz) x d_b`, `P_a- = mv(F_a)/h - mu/h (R_a[k]^T Dz) x d_a`,
//! `P_b+ = mv'(F_b)/h + mu/h (R_b[k+1]^T Dz) x d_b`, `P_a+ = mv'(F_a)/h - mu/h (R_a[k+1]^T Dz) x d_a`.
//! The motor torque enters by the trapezoidal discrete Lagrange-d'Alembert rule
//! (`f- = h/2 tau[k]`, `f+ = h/2 tau[k+1]`); the servo's `tau[k+1]` is solved exactly.
//! The implicit equations are solved by Newton on the Lie algebra (right perturbations
//! `F <- F exp(hat d)`) with an analytic Jacobian; `R[k+1] = R[k] F[k]` keeps SO(3) by
//! construction.
//!
//! Round-off: increments `X = F - I` are carried instead of `F` (no digits lost in
//! `F J_d - J_d F^T`), `R[k+1] = R[k] + R[k] X` (unbiased rounding), and the total body-frame
//! momentum is advanced by the discrete Noether identity `P[k+1] = F_b^T P[k]` (equal to the
//! Legendre-transform sum at the solution) so that it is rotated, never summed from large,
//! cancelling body and appendage terms. Measured over 1e6 steps: orthogonality ~1e-13, momentum
//! ~1e-13 relative.

use crate::bordered::Bordered3;
use crate::carried_trig::CarriedTrig;
use crate::gear::Gear;
use crate::instruction_set::{run_on, InstructionSet, Kernel};
use crate::mechanics::Geometry;
use crate::moser_veselov::{MoserVeselov, MvError};
use crate::params::{JointKind, ParamError, PlantParams};
use crate::servo::RateServo;
use crate::so3::{
    compose_increments, exp_minus_identity, hat, increment_log, inverse_right_jacobian_times,
    sinc_and_versinc, So3,
};
use nalgebra::{Cholesky, Matrix3, SMatrix, Vector3, Vector6, U3};
use std::cell::Cell;

/// Why the plant could not be built or stepped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// A parameter is invalid.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The implicit step equations could not be solved, even with sub-divided steps.
    #[error("LGVI step at t = {t} s (h = {h} s) failed: {detail}")]
    Solver {
        /// Time at the start of the failing step.
        t: f64,
        /// Step size.
        h: f64,
        /// What failed.
        detail: String,
    },
    /// The Moser-Veselov map failed (locked joint).
    #[error("locked-joint Moser-Veselov step at t = {t} s failed: {source}")]
    MoserVeselov {
        /// Time at the start of the failing step.
        t: f64,
        /// The map's error.
        source: MvError,
    },
    /// A step size or command was not finite, or the step not positive.
    #[error("invalid step input: {0}")]
    BadInput(String),
    /// A state given to [`Plant::set_state`] does not belong to this plant (another joint
    /// type, non-finite values, attitudes off SO(3) or inconsistent with the joint angle, a
    /// gear of other parameters), or a mass matrix could not be factorised.
    #[error("invalid plant state: {0}")]
    InvalidState(String),
}

/// Momenta, the LGVI's state besides the attitudes.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Momenta {
    /// Total angular momentum in the body frame.
    Locked {
        /// `P`.
        p: Vector3<f64>,
    },
    /// Total body-frame momentum `P = P_b + E P_a` and the joint momentum `p_theta = n . P_a`.
    Revolute {
        /// `P`.
        p: Vector3<f64>,
        /// `p_theta`.
        p_theta: f64,
    },
    /// Body and appendage momenta, each in its own frame.
    Spherical {
        /// `P_b`.
        p_b: Vector3<f64>,
        /// `P_a`.
        p_a: Vector3<f64>,
    },
}

/// Solutions of the last steps (rotation vectors of `F_b`, `F_a`, and the joint increment),
/// from which the next step's Newton guess is extrapolated.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
struct Guess {
    h: f64,
    f_b: Vector3<f64>,
    f_a: Vector3<f64>,
    dtheta: f64,
    /// The step before, if it had the same size.
    prev: Option<(Vector3<f64>, Vector3<f64>, f64)>,
    /// The step before that, if all three had the same size.
    #[serde(default)]
    prev2: Option<(Vector3<f64>, Vector3<f64>, f64)>,
    /// And the one before that, if all four had.
    #[serde(default)]
    prev3: Option<(Vector3<f64>, Vector3<f64>, f64)>,
    /// Revolute joint: the joint angle's sine and cosine at the end of the step, advanced from
    /// the step's start by angle addition (see [`JOINT_TRIG_MAX_ADDITIONS`]). A state saved
    /// before they carried their age (an array `[theta, cos, sin]`) reads as carrying none.
    #[serde(default, deserialize_with = "joint_trig_of_any_version")]
    joint_trig: Option<CarriedTrig>,
}

/// [`Guess::joint_trig`] as saved by this version (a map, whose errors name its field), or by
/// one before it (the array `[theta, cos, sin]`, read as carrying nothing: the next step takes
/// them from the angle); `null` is none.
fn joint_trig_of_any_version<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<Option<CarriedTrig>, D::Error> {
    use serde::de::{Deserialize, IgnoredAny, MapAccess, SeqAccess, Visitor};
    struct AnyVersion;
    impl<'de> Visitor<'de> for AnyVersion {
        type Value = Option<CarriedTrig>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a carried (sin, cos) map, an earlier version's [theta, cos, sin], or null")
        }
        fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Self::Value, A::Error> {
            CarriedTrig::deserialize(serde::de::value::MapAccessDeserializer::new(map)).map(Some)
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            // Three numbers, read and not used.
            for i in 0..3 {
                seq.next_element::<f64>()?
                    .ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
            }
            match seq.next_element::<IgnoredAny>()? {
                Some(_) => Err(serde::de::Error::invalid_length(4, &self)),
                None => Ok(None),
            }
        }
        fn visit_unit<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_none<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_some<D2: serde::Deserializer<'de>>(self, d: D2) -> Result<Self::Value, D2::Error> {
            d.deserialize_any(AnyVersion)
        }
    }
    d.deserialize_any(AnyVersion)
}

impl Guess {
    /// Linear extrapolation `2 x[k-1] - x[k-2]` for a step of the same size, else the last
    /// solution scaled to the new step.
    #[inline(always)]
    fn predict(&self, h: f64) -> (Vector3<f64>, Vector3<f64>, f64) {
        match self.prev {
            Some((fb, fa, dt)) if h == self.h => (
                2.0 * self.f_b - fb,
                2.0 * self.f_a - fa,
                2.0 * self.dtheta - dt,
            ),
            _ => {
                let r = h / self.h;
                (r * self.f_b, r * self.f_a, r * self.dtheta)
            }
        }
    }

    /// Cubic extrapolation `4 x[k-1] - 6 x[k-2] + 4 x[k-3] - x[k-4]` of `F_b`'s rotation vector
    /// and the joint increment where four steps of the same size are known, quadratic
    /// `3 x[k-1] - 3 x[k-2] + x[k-3]` where three are, else [`Guess::predict`]. Each order
    /// gains about a factor 10 at 1 ms: the cubic guess is within ~1e-7 rad of the solution,
    /// close enough for one Newton correction to reach round-off (the linear one, 2e-5, needs
    /// two).
    #[inline(always)]
    fn predict_cubic(&self, h: f64) -> (Vector3<f64>, f64) {
        if h == self.h {
            match (self.prev, self.prev2, self.prev3) {
                (Some((b1, _, d1)), Some((b2, _, d2)), Some((b3, _, d3))) => {
                    return (
                        4.0 * (self.f_b + b2) - 6.0 * b1 - b3,
                        4.0 * (self.dtheta + d2) - 6.0 * d1 - d3,
                    );
                }
                (Some((b1, _, d1)), Some((b2, _, d2)), None) => {
                    return (3.0 * (self.f_b - b1) + b2, 3.0 * (self.dtheta - d1) + d2);
                }
                _ => {}
            }
        }
        let (fb, _, dt) = self.predict(h);
        (fb, dt)
    }

    /// The guess after a step of size `h` solved with `(f_b, f_a, dtheta)`.
    #[inline(always)]
    fn after(
        previous: Option<Guess>,
        h: f64,
        f_b: Vector3<f64>,
        f_a: Vector3<f64>,
        dtheta: f64,
    ) -> Guess {
        let same = previous.filter(|g| g.h == h);
        Guess {
            h,
            f_b,
            f_a,
            dtheta,
            prev: same.map(|g| (g.f_b, g.f_a, g.dtheta)),
            prev2: same.and_then(|g| g.prev),
            prev3: same.and_then(|g| g.prev2),
            joint_trig: None,
        }
    }

    /// Whether every stored number of the predictor is finite and the step positive (the
    /// carried joint sine and cosine are checked by [`CarriedTrig::invalid`]).
    fn is_finite(&self) -> bool {
        let finite3 = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
        let step = |s: &Option<(Vector3<f64>, Vector3<f64>, f64)>| {
            s.is_none_or(|(b, a, d)| finite3(&b) && finite3(&a) && d.is_finite())
        };
        self.h.is_finite()
            && self.h > 0.0
            && finite3(&self.f_b)
            && finite3(&self.f_a)
            && self.dtheta.is_finite()
            && step(&self.prev)
            && step(&self.prev2)
            && step(&self.prev3)
    }
}

/// The complete dynamic state of the plant (everything a step reads), for FMU state save/restore.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlantState {
    /// Time (s).
    pub t: f64,
    /// Body attitude.
    pub r_b: So3,
    /// Appendage attitude.
    pub r_a: So3,
    /// Joint angle (revolute and locked).
    pub theta: f64,
    /// Momenta.
    pub momenta: Momenta,
    /// Applied motor torque at `t` (body frame).
    pub tau: Vector3<f64>,
    /// Command the stored torque was computed with.
    pub tau_cmd: Vector3<f64>,
    /// Current joint-rate command.
    pub cmd: Vector3<f64>,
    guess: Option<Guess>,
    /// System COM position at t = 0.
    pub x_c0: Vector3<f64>,
    /// System COM velocity at t = 0.
    pub v_c0: Vector3<f64>,
    /// The gear.
    pub gear: Gear,
    /// Internal steps taken.
    pub steps: u64,
}

/// Body and appendage rates derived from the momenta.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rates {
    /// Body rate (body frame).
    pub w_b: Vector3<f64>,
    /// Appendage rate (appendage frame).
    pub w_a: Vector3<f64>,
    /// Joint rate about `n` (revolute; 0 for locked; `n . omega_rel` for spherical).
    pub theta_dot: f64,
    /// Appendage rate relative to the body, body frame.
    pub omega_rel: Vector3<f64>,
}

/// Everything the plant FMU reports (DESIGN section 7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantOutputs {
    /// Body attitude quaternion `(w, x, y, z)`.
    pub q: [f64; 4],
    /// Body attitude matrix, row-major `R[i][j]`.
    pub r: [[f64; 3]; 3],
    /// ZYX roll (rad).
    pub roll: f64,
    /// ZYX pitch (rad).
    pub pitch: f64,
    /// ZYX yaw (rad).
    pub yaw: f64,
    /// `atan2(R13, R33)` (rad).
    pub pitch_planar: f64,
    /// Body rate, body frame (rad/s).
    pub omega_b: [f64; 3],
    /// Joint angle (rad).
    pub theta: f64,
    /// Joint rate (rad/s).
    pub theta_dot: f64,
    /// Appendage rate relative to the body, body frame (rad/s).
    pub omega_rel: [f64; 3],
    /// Body COM position (m).
    pub p: [f64; 3],
    /// Body COM velocity (m/s).
    pub v: [f64; 3],
    /// Total angular momentum about the system COM, world (N m s).
    pub l: [f64; 3],
    /// Attitude kinetic energy (J).
    pub energy: f64,
    /// Applied motor torque, body frame (N m).
    pub tau: [f64; 3],
    /// Gear fired.
    pub gear_fired: bool,
    /// Gear reached the ceiling.
    pub gear_hit: bool,
    /// Gear position (m); the body position before firing.
    pub gear_p: [f64; 3],
    /// Angle between gear axis and +Z at the hit (rad); 0 until fired.
    pub gear_hit_angle: f64,
    /// Hit time (s); 0 until the gear has hit.
    pub t_hit: f64,
}

/// The body-appendage plant (LGVI).
#[derive(Debug, Clone)]
pub struct Plant {
    params: PlantParams,
    geo: Geometry,
    servo: RateServo,
    /// The locked joint's map and inverse inertia (locked joint only), built at `theta0`.
    lock: Option<LockedJoint>,
    /// Total angular momentum at release (world).
    pi0: Vector3<f64>,
    state: PlantState,
    /// Newton stopping tolerance (rad), [`NEWTON_TOL`] unless changed for accuracy studies.
    newton_tol: f64,
    /// The joint axis's constant matrices and vectors (revolute step).
    axis: JointAxis,
    /// The rates last computed and the state they are of: a communication step needs them
    /// twice at the same state, for the outputs after it and for the servo's torque when the
    /// next command arrives. Filled when first needed (a loop that reads no outputs and holds
    /// its command computes none). Boxed: inline, it rearranged the plant's hot fields and cost
    /// the LGVI step 2 % (criterion `lgvi_step_1ms/revolute`).
    rates_memo: Box<Cell<Option<(RatesInput, Rates)>>>,
}

/// What a locked or revolute state's rates depend on besides the geometry, bit for bit: the
/// momenta and the joint angle (the joint type is the plant's). A spherical state's rates are
/// not memoised (their key, the two attitudes, would cost as much as it saves).
#[derive(Debug, Clone, Copy, PartialEq)]
struct RatesInput([u64; 5]);

impl RatesInput {
    fn of(s: &PlantState) -> Option<Self> {
        let key = match s.momenta {
            Momenta::Locked { p } => [p.x, p.y, p.z, 0.0, s.theta],
            Momenta::Revolute { p, p_theta } => [p.x, p.y, p.z, p_theta, s.theta],
            Momenta::Spherical { .. } => return None,
        };
        Some(RatesInput(key.map(f64::to_bits)))
    }
}

/// What the locked joint needs besides the geometry: one rigid body of the locked inertia at
/// `theta0`.
#[derive(Debug, Clone)]
struct LockedJoint {
    /// The Moser-Veselov map of the locked inertia.
    mv: MoserVeselov,
    /// The locked inertia's Cholesky factor (body rate from momentum).
    inertia: Cholesky<f64, U3>,
}

/// Largest `||R^T R - I||_F` of a restored attitude, and of `R_b^T R_a - E(theta)` for the
/// locked and revolute joints: far above what 1e6 steps of round-off reach (1e-13), far below
/// anything that changes the physics.
const STATE_ROTATION_TOL: f64 = 1e-8;

/// `vee(F hat(x) Jd - (F hat(x) Jd)^T)` as a matrix in `x`: the derivative of `mv(F, Jd)`
/// under `F <- F (I + hat x)`, for `Jd = diag(jd)`. Closed form `(tr(F Jd) I - F Jd) F` (from
/// `A hat(x) A^T = hat(cof(A) x)` and `hat(y) G + G^T hat(y) = hat((tr G I - G) y)`).
#[inline]
fn dmv(f: &Matrix3<f64>, jd: &Vector3<f64>) -> Matrix3<f64> {
    let g = times_diagonal(f, jd);
    (g.trace() * Matrix3::identity() - g) * f
}

/// `X diag(d)`: column `j` scaled by `d[j]`.
#[inline]
fn times_diagonal(x: &Matrix3<f64>, d: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| x[(i, j)] * d[j])
}

/// `vee2(X diag(d))`, the Moser-Veselov term `vee(F Jd - Jd F^T)` for `X = F - I`.
#[inline]
fn vee2_times_diagonal(x: &Matrix3<f64>, d: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        x[(2, 1)] * d[1] - x[(1, 2)] * d[2],
        x[(0, 2)] * d[2] - x[(2, 0)] * d[0],
        x[(1, 0)] * d[0] - x[(0, 1)] * d[1],
    )
}

/// `vee2(diag(d) X)`, the forward term `vee(Jd F - F^T Jd)` for `X = F - I`.
#[inline]
fn vee2_diagonal_times(d: &Vector3<f64>, x: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        d[2] * x[(2, 1)] - d[1] * x[(1, 2)],
        d[0] * x[(0, 2)] - d[2] * x[(2, 0)],
        d[1] * x[(1, 0)] - d[0] * x[(0, 1)],
    )
}

/// `hat(v) M`: the cross product of `v` with each column of `M` (18 flops fewer than the
/// product with `hat(v)`).
#[inline]
fn cross_columns(v: &Vector3<f64>, m: &Matrix3<f64>) -> Matrix3<f64> {
    let column = |j: usize| v.cross(&Vector3::new(m[(0, j)], m[(1, j)], m[(2, j)]));
    Matrix3::from_columns(&[column(0), column(1), column(2)])
}

/// What the revolute step reads at every Newton point that depends only on the joint angle at
/// `k` and the geometry: `E0 = E(theta[k])` with its cosine and sine, and the appendage offsets
/// and `mu/h`-scaled vectors taken into the body frame at `k` once per step.
#[derive(Debug, Clone, Copy)]
struct RevoluteFrame {
    e0: So3,
    e0t: Matrix3<f64>,
    /// `cos theta[k]`, `sin theta[k]`.
    c0: f64,
    s0: f64,
    /// `E0 d_a`.
    e0_da: Vector3<f64>,
    /// `mu/h (d_b - E0 d_a)`: the coupling term of `P_b- + E0 P_a-` is `Dz x` this.
    mu_dd: Vector3<f64>,
    /// `n x (mu/h E0 d_a)`: the coupling term of `n . P_a-` is this `. Dz`.
    w_n: Vector3<f64>,
    /// `mu/h d_a x n` (appendage frame), for `n . P_a+`.
    u_a: Vector3<f64>,
}

/// After this many angle additions (internal steps) the revolute step takes the joint angle's
/// cosine and sine from the angle (`sin_cos`, [`CarriedTrig::after_additions`]) instead of the
/// previous step's angle addition: the addition's rounding (~1e-16 per step) accumulates over
/// at most this many steps, and the joint rotation stays within ~4e-16 of `E(theta)` (as
/// before: `E0` is the rotation by the stored angle). A restored state's pair is validated by
/// [`CarriedTrig::invalid`].
const JOINT_TRIG_MAX_ADDITIONS: u32 = 16;

/// Constants of the joint axis: `E(theta) = n n^T + cos(theta) A1 + sin(theta) A2`.
#[derive(Debug, Clone, Copy)]
struct JointAxis {
    /// `A1 = I - n n^T`.
    a1: Matrix3<f64>,
    /// `A2 = hat(n)`.
    a2: Matrix3<f64>,
    /// `A1 d_a`, `A2 d_a`: `(E(theta') - E(theta)) d_a = dc A1 d_a + ds A2 d_a`.
    a1_da: Vector3<f64>,
    a2_da: Vector3<f64>,
    /// `d_a x n`.
    da_x_n: Vector3<f64>,
}

impl JointAxis {
    fn new(g: &Geometry) -> Self {
        let n = g.n;
        let a1 = Matrix3::identity() - n * n.transpose();
        let a2 = hat(&n);
        JointAxis {
            a1,
            a2,
            a1_da: a1 * g.d_a,
            a2_da: n.cross(&g.d_a),
            da_x_n: g.d_a.cross(&n),
        }
    }
}

impl RevoluteFrame {
    #[inline(always)]
    fn new(g: &Geometry, axis: &JointAxis, (c0, s0): (f64, f64), mu_h: f64) -> Self {
        let e0 = So3::about_unit_axis_cs(&g.n, c0, s0);
        let e0_da = e0.matrix() * g.d_a;
        let mu_da0 = mu_h * e0_da;
        RevoluteFrame {
            e0,
            e0t: e0.matrix().transpose(),
            c0,
            s0,
            e0_da,
            mu_dd: mu_h * g.d_b - mu_da0,
            w_n: g.n.cross(&mu_da0),
            u_a: mu_h * axis.da_x_n,
        }
    }
}

/// The revolute step's kinematics at one Newton point `(f_b, dtheta)`: what the residual, the
/// Jacobian and the forward Legendre transform read.
#[derive(Debug, Clone, Copy)]
struct RevolutePoint {
    /// `X_b = exp(f_b) - I`.
    x_b: Matrix3<f64>,
    /// `cos` and `sin` of `theta[k] + dtheta`, by angle addition from `E0`'s.
    c1: f64,
    s1: f64,
    /// `E1 = E(theta[k] + dtheta)` from `(c1, s1)`, which the next step starts from (and after
    /// [`JOINT_TRIG_MAX_ADDITIONS`] steps re-derives from the joint angle, so that round-off does
    /// not accumulate in the joint rotation).
    e1: So3,
    /// `X_a = F_a - I = E0^T (X_b E1) + (exp(dtheta hat n) - I)`.
    x_a: Matrix3<f64>,
    /// `P = F_b E1 = E0 F_a = E1 + X_b E1`.
    p: Matrix3<f64>,
    /// `Dz = E0 X_a d_a - X_b d_b` (body frame at `k`).
    dz: Vector3<f64>,
}

impl RevolutePoint {
    #[inline(always)]
    fn new(
        fr: &RevoluteFrame,
        axis: &JointAxis,
        n: &Vector3<f64>,
        d_b: &Vector3<f64>,
        f_b: &Vector3<f64>,
        dtheta: f64,
    ) -> Self {
        let x_b = exp_minus_identity(f_b);
        // sin(dtheta) and 1 - cos(dtheta), the latter at full relative precision (series below
        // 0.05 rad): the joint increment exp(dtheta hat n) - I = sd A2 - vd A1.
        let (sinc, versinc) = sinc_and_versinc(dtheta.abs());
        let (sd, vd) = (sinc * dtheta, versinc * (dtheta * dtheta));
        // Angle addition: cos(t0 + dt) - cos t0 = -(c0 vd + s0 sd), sin(t0 + dt) - sin t0 =
        // c0 sd - s0 vd; the differences are small, so (c1, s1) are as accurate as (c0, s0).
        let dc = -(fr.c0 * vd + fr.s0 * sd);
        let ds = fr.c0 * sd - fr.s0 * vd;
        let (c1, s1) = (fr.c0 + dc, fr.s0 + ds);
        let e1 = So3::about_unit_axis_cs(n, c1, s1);
        let x_d = sd * axis.a2 - vd * axis.a1;
        let xbe1 = x_b * e1.matrix();
        let x_a = fr.e0t * xbe1 + x_d;
        // E0 X_a = X_b E1 + (E1 - E0), so Dz = X_b (E1 d_a - d_b) + (E1 - E0) d_a with the
        // small (E1 - E0) d_a = dc A1 d_a + ds A2 d_a.
        let de_da = dc * axis.a1_da + ds * axis.a2_da;
        let dz = x_b * (fr.e0_da + de_da - d_b) + de_da;
        RevolutePoint {
            x_b,
            c1,
            s1,
            e1,
            x_a,
            p: e1.matrix() + xbe1,
            dz,
        }
    }

    /// The residual of `P_b- + E0 P_a- = P` and `n . P_a- = p_theta_target`. In the body frame
    /// at `k`: `E0 ((E0^T Dz) x d_a) = Dz x (E0 d_a)` and `n . ((E0^T Dz) x d_a) =
    /// -(n x E0 d_a) . Dz` (`E0 n = n`), so `E0^T Dz` is never formed.
    #[inline(always)]
    fn residual(
        &self,
        g: &Geometry,
        fr: &RevoluteFrame,
        inv_h: f64,
        p: &Vector3<f64>,
        p_theta_target: f64,
    ) -> (Vector3<f64>, f64) {
        let va = vee2_times_diagonal(&self.x_a, &g.jd_a) * inv_h;
        let r1 = vee2_times_diagonal(&self.x_b, &g.jd_b) * inv_h
            + fr.e0.matrix() * va
            + self.dz.cross(&fr.mu_dd)
            - p;
        let r2 = g.n.dot(&va) + fr.w_n.dot(&self.dz) - p_theta_target;
        (r1, r2)
    }
}

/// `M hat(v)`: row `i` is `m_i x v`.
#[inline]
fn times_hat(m: &Matrix3<f64>, v: &Vector3<f64>) -> Matrix3<f64> {
    let row = |i: usize| Vector3::new(m[(i, 0)], m[(i, 1)], m[(i, 2)]).cross(v);
    let (r0, r1, r2) = (row(0), row(1), row(2));
    Matrix3::new(r0.x, r0.y, r0.z, r1.x, r1.y, r1.z, r2.x, r2.y, r2.z)
}

/// The factorised Jacobian of the revolute step's residual at a Newton point, in `(delta, eps)`:
/// `F_b <- F_b exp(delta)`, `theta1 <- theta1 + eps`, so `F_a <- F_a exp(delta_a)` with
/// `delta_a = E1^T delta + n eps`. With `P = E0 F_a` (`= F_b E1`) every appendage term is taken
/// in the body frame at `k` (`E0 (a x M) = (E0 a) x (E0 M)`, `E0 n = n`); the body's and the
/// appendage's coupling terms share one column cross product with `mu/h (d_b - E0 d_a)`, and
/// the joint row's coupling terms are `M^T (n x mu/h E0 d_a)` (`n^T hat(a) = (n x a)^T`): three
/// 3x3 products and two column cross products.
#[inline(always)]
fn revolute_jacobian(
    g: &Geometry,
    at: &RevolutePoint,
    fr: &RevoluteFrame,
    inv_h: f64,
) -> Option<Bordered3> {
    let n = g.n;
    let (e0, e1) = (fr.e0.matrix(), at.e1.matrix());
    let eye = Matrix3::identity();
    let fbm = eye + at.x_b;
    let fam = eye + at.x_a;
    // d(Dz) = F_b hat(d_b) delta - E0 F_a hat(d_a) delta_a.
    let gb = times_hat(&fbm, &g.d_b);
    let ga = times_hat(&at.p, &g.d_a);
    // d(P_b- + E0 P_a-)/d(delta) through F_b, and through F_a (E0 dmv(F_a) =
    // (tr(F_a J_d) E0 - P J_d) F_a).
    let through_b = dmv(&fbm, &g.jd_b) * inv_h - cross_columns(&fr.mu_dd, &gb);
    let trace = (0..3).map(|i| fam[(i, i)] * g.jd_a[i]).sum::<f64>();
    let ma = (trace * e0 - times_diagonal(&at.p, &g.jd_a)) * fam * inv_h;
    let through_a = ma + cross_columns(&fr.mu_dd, &ga);
    let j11 = through_b + through_a * e1.transpose();
    let j12 = through_a * n;
    // n^T d(P_a-)/d(delta) and n^T d(P_a-)/d(delta_a), transposed.
    let t_b = gb.transpose() * fr.w_n;
    let t_a = ma.transpose() * n - ga.transpose() * fr.w_n;
    let j21 = t_b + e1 * t_a;
    let j22 = n.dot(&t_a);
    Bordered3::new(&j11, &j12, &j21, j22)
}
const NEWTON_MAX_ITER: usize = 30;
/// What the chord-Newton loop does after an update of norm `last` (the one before: `prev`).
#[derive(Debug, Clone, Copy, PartialEq)]
enum NewtonNext {
    /// Converged: the update, or the error it leaves (`last^2 / prev` under the observed linear
    /// contraction), is below the tolerance.
    Done,
    /// Contracting slowly: refresh the Jacobian (full Newton) and go on.
    RefreshJacobian,
    /// Go on with the same factorised Jacobian.
    Continue,
    /// The update is not finite: give up.
    Fail,
}

#[inline(always)]
fn newton_next(last: f64, prev: f64, tol: f64) -> NewtonNext {
    if !last.is_finite() {
        NewtonNext::Fail
    } else if last <= tol || (prev.is_finite() && last * last <= tol * prev) {
        NewtonNext::Done
    } else if last > 1e-2 * prev {
        NewtonNext::RefreshJacobian
    } else {
        NewtonNext::Continue
    }
}

/// Newton stops once the error left is below this (rad): the last update, or the error it leaves
/// under the chord iteration's observed contraction (`last^2 / prev`, typically 1e-16); the
/// revolute step also accepts a point (after at least one correction) whose own Newton
/// correction is below it (typically 1e-14).
pub const NEWTON_TOL: f64 = 1e-13;

impl Plant {
    /// Builds the plant at its release state. Validates the parameters.
    pub fn new(params: PlantParams) -> Result<Self, PlantError> {
        let geo = Geometry::new(&params)?;
        let servo = RateServo {
            kv: params.servo_kv,
            tau_max: params.servo_tau_max,
            rate_max: params.servo_rate_max,
        };
        let r_b = So3::from_euler_zyx(params.roll0, params.pitch0, params.yaw0);
        let e0 = geo.joint_rotation(params.theta0);
        let r_a = r_b * e0;
        let w_b = Vector3::from(params.omega_b0);
        let theta_dot0 = if params.joint_type == JointKind::Locked {
            0.0
        } else {
            params.theta_dot0
        };
        let w_a = e0.transpose() * w_b + theta_dot0 * geo.n;
        let v = Vector6::new(w_b.x, w_b.y, w_b.z, w_a.x, w_a.y, w_a.z);
        let pv = geo.mass_matrix(&e0) * v;
        let p_b: Vector3<f64> = pv.fixed_rows::<3>(0).into();
        let p_a: Vector3<f64> = pv.fixed_rows::<3>(3).into();
        let momenta = match params.joint_type {
            JointKind::Locked => Momenta::Locked { p: p_b + e0 * p_a },
            JointKind::Revolute => Momenta::Revolute {
                p: p_b + e0 * p_a,
                p_theta: geo.n.dot(&p_a),
            },
            JointKind::Spherical => Momenta::Spherical { p_b, p_a },
        };
        let lock = if params.joint_type == JointKind::Locked {
            let unusable = |e: &dyn std::fmt::Display| {
                PlantError::Param(ParamError::new(
                    "J_body",
                    params.j_body,
                    &format!("locked inertia unusable: {e}"),
                ))
            };
            let mv =
                MoserVeselov::new(geo.locked_inertia(params.theta0)).map_err(|e| unusable(&e))?;
            let inertia = mv
                .inertia()
                .cholesky()
                .ok_or_else(|| unusable(&"not positive definite"))?;
            Some(LockedJoint { mv, inertia })
        } else {
            None
        };
        let frac = geo.m_a / (geo.m_a + geo.m_b);
        let z0 = geo.relative_position(&r_b, &r_a);
        let zdot0 = geo.relative_velocity(&r_b, &r_a, &w_b, &w_a);
        let x_c0 = Vector3::from(params.p0) - frac * z0;
        let v_c0 = Vector3::from(params.v0) - frac * zdot0;
        let gear = Gear::new(params.gear_speed, params.ceiling_height, params.gravity);
        let axis = JointAxis::new(&geo);
        let mut plant = Plant {
            pi0: Vector3::zeros(),
            params,
            geo,
            servo,
            lock,
            newton_tol: NEWTON_TOL,
            axis,
            rates_memo: Box::new(Cell::new(None)),
            state: PlantState {
                t: 0.0,
                r_b,
                r_a,
                theta: 0.0,
                momenta,
                tau: Vector3::zeros(),
                tau_cmd: Vector3::zeros(),
                cmd: Vector3::zeros(),
                guess: None,
                x_c0,
                v_c0,
                gear,
                steps: 0,
            },
        };
        plant.state.theta = plant.params.theta0;
        plant.pi0 = plant.angular_momentum();
        let rates = plant.try_rates()?;
        plant.state.tau = plant.servo_torque(&Vector3::zeros(), &rates);
        Ok(plant)
    }

    /// Sets the Newton stopping tolerance (rad; default [`NEWTON_TOL`]). For accuracy studies
    /// and tests: a tighter value must not change the trajectory beyond round-off.
    pub fn set_newton_tolerance(&mut self, tol: f64) {
        self.newton_tol = tol;
    }

    /// The parameters.
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    /// The derived geometry.
    pub fn geometry(&self) -> &Geometry {
        &self.geo
    }

    /// The dynamic state.
    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// Restores a state taken with [`Plant::state`] from a plant with the same parameters.
    /// The state is checked first ([`Plant::check_state`]); a state that does not fit is
    /// [`PlantError::InvalidState`] and the plant is unchanged.
    pub fn set_state(&mut self, state: PlantState) -> Result<(), PlantError> {
        self.check_state(&state)?;
        self.state = state;
        Ok(())
    }

    /// Whether `state` can be a state of this plant: its momenta are of this joint type; every
    /// number is finite; the time is >= 0; the attitudes are rotations (`||R^T R - I||_F` to
    /// 1e-8) related by the joint angle (locked, revolute; the locked joint's angle is
    /// `theta0`); the torque is within the servo's limit (along the axis for the revolute
    /// joint, zero for the locked); the gear has this plant's parameters; and the rates can be
    /// computed from the momenta.
    pub fn check_state(&self, s: &PlantState) -> Result<(), PlantError> {
        let bad = |m: String| Err(PlantError::InvalidState(m));
        let finite3 = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
        let joint = self.geo.joint;
        let fits = matches!(
            (joint, &s.momenta),
            (JointKind::Locked, Momenta::Locked { .. })
                | (JointKind::Revolute, Momenta::Revolute { .. })
                | (JointKind::Spherical, Momenta::Spherical { .. })
        );
        if !fits {
            return bad(format!(
                "momenta of another joint type ({}) for a {joint:?} joint",
                match s.momenta {
                    Momenta::Locked { .. } => "locked",
                    Momenta::Revolute { .. } => "revolute",
                    Momenta::Spherical { .. } => "spherical",
                }
            ));
        }
        let momenta_finite = match s.momenta {
            Momenta::Locked { p } => finite3(&p),
            Momenta::Revolute { p, p_theta } => finite3(&p) && p_theta.is_finite(),
            Momenta::Spherical { p_b, p_a } => finite3(&p_b) && finite3(&p_a),
        };
        if !momenta_finite {
            return bad("momenta not finite".into());
        }
        if !(s.t.is_finite() && s.t >= 0.0) {
            return bad(format!("time t = {} must be finite and >= 0", s.t));
        }
        if !s.theta.is_finite() {
            return bad(format!("joint angle theta = {} is not finite", s.theta));
        }
        for (name, v) in [
            ("tau", &s.tau),
            ("tau_cmd", &s.tau_cmd),
            ("cmd", &s.cmd),
            ("x_c0", &s.x_c0),
            ("v_c0", &s.v_c0),
        ] {
            if !finite3(v) {
                return bad(format!("{name} = {v:?} is not finite"));
            }
        }
        for (name, r) in [("R_b", &s.r_b), ("R_a", &s.r_a)] {
            let e = r.orthogonality_error();
            if e.is_nan() || e > STATE_ROTATION_TOL || r.matrix().determinant() <= 0.0 {
                return bad(format!("{name} is not a rotation (||R^T R - I|| = {e:e})"));
            }
        }
        if joint != JointKind::Spherical {
            let e = self.geo.joint_rotation(s.theta);
            let off = (s.r_b.matrix().transpose() * s.r_a.matrix() - e.matrix()).norm();
            if off.is_nan() || off > STATE_ROTATION_TOL {
                return bad(format!(
                    "R_b^T R_a is {off:e} away from the joint rotation at theta = {}",
                    s.theta
                ));
            }
        }
        if joint == JointKind::Locked && s.theta != self.params.theta0 {
            return bad(format!(
                "the locked joint's angle is theta0 = {}, not {}",
                self.params.theta0, s.theta
            ));
        }
        let tau_max = self.servo.tau_max * (1.0 + 1e-12);
        let tau_ok = match joint {
            JointKind::Locked => s.tau == Vector3::zeros(),
            JointKind::Revolute => {
                let along = self.geo.n.dot(&s.tau);
                along.abs() <= tau_max
                    && (s.tau - along * self.geo.n).norm() <= 1e-12 * s.tau.norm()
            }
            JointKind::Spherical => s.tau.norm() <= tau_max,
        };
        if !tau_ok {
            return bad(format!(
                "motor torque {:?} does not fit a {joint:?} joint with tau_max = {}",
                s.tau, self.servo.tau_max
            ));
        }
        if let Some(g) = &s.guess {
            if !g.is_finite() {
                return bad("the Newton predictor is not finite".into());
            }
            // Carried by angle addition for fewer than 16 steps, the pair stays on the unit
            // circle and within a few 1e-15 of its angle's (`CarriedTrig::invalid`).
            if let Some(why) = g
                .joint_trig
                .and_then(|t| t.invalid(JOINT_TRIG_MAX_ADDITIONS))
            {
                return bad(why);
            }
        }
        let expected = Gear::new(
            self.params.gear_speed,
            self.params.ceiling_height,
            self.params.gravity,
        );
        s.gear.check(&expected).map_err(PlantError::InvalidState)?;
        // With all of the above the mass matrices factorise (see `Plant::rates`); checked all
        // the same, on the state itself.
        self.rates_of(s).map(|_| ())
    }

    /// Time (s).
    pub fn time(&self) -> f64 {
        self.state.t
    }

    /// Body attitude `R_b`.
    pub fn r_body(&self) -> &So3 {
        &self.state.r_b
    }

    /// Appendage attitude `R_a`.
    pub fn r_app(&self) -> &So3 {
        &self.state.r_a
    }

    /// Joint angle (revolute, locked).
    pub fn theta(&self) -> f64 {
        self.state.theta
    }

    /// Internal steps taken so far.
    pub fn steps(&self) -> u64 {
        self.state.steps
    }

    /// Sets the joint-rate command (body frame, rad/s), held until changed.
    pub fn set_command(&mut self, omega_cmd: Vector3<f64>) {
        self.state.cmd = omega_cmd;
    }

    /// Fires the gear now (once).
    pub fn fire(&mut self) {
        let (p, v) = (self.body_position(), self.body_velocity());
        let s = &mut self.state;
        s.gear.fire(s.t, p, v, &s.r_b);
    }

    /// The gear.
    pub fn gear(&self) -> &Gear {
        &self.state.gear
    }

    /// Rates from the momenta (continuous Legendre map inverted).
    ///
    /// Never fails for a plant: the mass matrices factorise at every attitude and joint angle
    /// because [`PlantParams::validate`] bounds their condition number (see
    /// [`crate::params::MASS_CONDITION_MAX`]), the plant's attitudes and joint angle are finite
    /// (built by [`Plant::new`], checked by [`Plant::set_state`], and steps commit only
    /// converged, finite solutions), and its momenta are of its joint type (the same).
    pub fn rates(&self) -> Rates {
        self.try_rates()
            .expect("the rates of a validated plant exist (PlantParams::validate, set_state)")
    }

    /// [`Plant::rates`], with the (unreachable) failures as errors.
    fn try_rates(&self) -> Result<Rates, PlantError> {
        let Some(input) = RatesInput::of(&self.state) else {
            return self.rates_of(&self.state);
        };
        match self.rates_memo.get() {
            Some((memo, rates)) if memo == input => Ok(rates),
            _ => {
                let rates = self.rates_of(&self.state)?;
                self.rates_memo.set(Some((input, rates)));
                Ok(rates)
            }
        }
    }

    /// The rates of state `s` with this plant's geometry.
    fn rates_of(&self, s: &PlantState) -> Result<Rates, PlantError> {
        let g = &self.geo;
        let singular = |what: &str| {
            PlantError::InvalidState(format!(
                "{what} mass matrix not positive definite at t = {}",
                s.t
            ))
        };
        Ok(match s.momenta {
            Momenta::Locked { p } => {
                let lock = self.lock.as_ref().ok_or_else(|| {
                    PlantError::InvalidState(format!("locked momenta for a {:?} joint", g.joint))
                })?;
                let w_b = lock.inertia.solve(&p);
                let e = g.joint_rotation(s.theta);
                Rates {
                    w_b,
                    w_a: e.transpose() * w_b,
                    theta_dot: 0.0,
                    omega_rel: Vector3::zeros(),
                }
            }
            Momenta::Revolute { p, p_theta } => {
                let x = g
                    .revolute_velocities(s.theta, &p, p_theta)
                    .ok_or_else(|| singular("revolute"))?;
                let w_b = Vector3::new(x[0], x[1], x[2]);
                let e = g.joint_rotation(s.theta);
                Rates {
                    w_b,
                    w_a: e.transpose() * w_b + x[3] * g.n,
                    theta_dot: x[3],
                    omega_rel: x[3] * g.n,
                }
            }
            Momenta::Spherical { p_b, p_a } => {
                let q = s.r_b.transpose() * s.r_a;
                let m = g.mass_matrix(&q);
                let rhs = Vector6::new(p_b.x, p_b.y, p_b.z, p_a.x, p_a.y, p_a.z);
                let v = m
                    .cholesky()
                    .map(|c| c.solve(&rhs))
                    .ok_or_else(|| singular("spherical"))?;
                let w_b: Vector3<f64> = v.fixed_rows::<3>(0).into();
                let w_a: Vector3<f64> = v.fixed_rows::<3>(3).into();
                let omega_rel = q * w_a - w_b;
                Rates {
                    w_b,
                    w_a,
                    theta_dot: g.n.dot(&omega_rel),
                    omega_rel,
                }
            }
        })
    }

    fn servo_torque(&self, cmd: &Vector3<f64>, rates: &Rates) -> Vector3<f64> {
        match self.geo.joint {
            JointKind::Locked => Vector3::zeros(),
            JointKind::Revolute => {
                self.servo.torque(self.geo.n.dot(cmd), rates.theta_dot) * self.geo.n
            }
            JointKind::Spherical => self.servo.torque_vec(cmd, &rates.omega_rel),
        }
    }

    /// Total angular momentum about the system COM, world frame.
    pub fn angular_momentum(&self) -> Vector3<f64> {
        let s = &self.state;
        match s.momenta {
            Momenta::Locked { p } | Momenta::Revolute { p, .. } => s.r_b * p,
            Momenta::Spherical { p_b, p_a } => s.r_b * p_b + s.r_a * p_a,
        }
    }

    /// Total angular momentum at release.
    pub fn initial_angular_momentum(&self) -> Vector3<f64> {
        self.pi0
    }

    /// Attitude kinetic energy `1/2 v^T M6 v`.
    pub fn energy(&self) -> f64 {
        self.energy_at(&self.rates())
    }

    /// [`Plant::energy`] from already computed rates.
    fn energy_at(&self, r: &Rates) -> f64 {
        let q = self.state.r_b.transpose() * self.state.r_a;
        let v = Vector6::new(r.w_b.x, r.w_b.y, r.w_b.z, r.w_a.x, r.w_a.y, r.w_a.z);
        self.geo.energy(&q, &v)
    }

    /// System COM position (free fall).
    pub fn com_position(&self) -> Vector3<f64> {
        let t = self.state.t;
        self.state.x_c0 + self.state.v_c0 * t
            - Vector3::new(0.0, 0.0, 0.5 * self.params.gravity * t * t)
    }

    /// System COM velocity.
    pub fn com_velocity(&self) -> Vector3<f64> {
        self.state.v_c0 - Vector3::new(0.0, 0.0, self.params.gravity * self.state.t)
    }

    /// Body COM position `x_c + (m_a/M) z`.
    pub fn body_position(&self) -> Vector3<f64> {
        let frac = self.geo.m_a / (self.geo.m_a + self.geo.m_b);
        self.com_position() + frac * self.geo.relative_position(&self.state.r_b, &self.state.r_a)
    }

    /// Body COM velocity `v_c + (m_a/M) z_dot`.
    pub fn body_velocity(&self) -> Vector3<f64> {
        self.body_velocity_at(&self.rates())
    }

    /// [`Plant::body_velocity`] from already computed rates.
    fn body_velocity_at(&self, r: &Rates) -> Vector3<f64> {
        let frac = self.geo.m_a / (self.geo.m_a + self.geo.m_b);
        self.com_velocity()
            + frac
                * self
                    .geo
                    .relative_velocity(&self.state.r_b, &self.state.r_a, &r.w_b, &r.w_a)
    }

    /// All outputs of DESIGN section 7.
    pub fn outputs(&self) -> PlantOutputs {
        let s = &self.state;
        let rates = self.rates();
        let m = s.r_b.matrix();
        let (roll, pitch, yaw) = s.r_b.to_euler_zyx();
        let p = self.body_position();
        let gear = &s.gear;
        let flight = gear.flight();
        let hit = gear.hit(s.t);
        PlantOutputs {
            q: s.r_b.to_quaternion(),
            r: [
                [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
                [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
            ],
            roll,
            pitch,
            yaw,
            pitch_planar: s.r_b.pitch_planar(),
            omega_b: rates.w_b.into(),
            theta: if self.geo.joint == JointKind::Spherical {
                0.0
            } else {
                s.theta
            },
            theta_dot: rates.theta_dot,
            omega_rel: rates.omega_rel.into(),
            p: p.into(),
            v: self.body_velocity_at(&rates).into(),
            l: self.angular_momentum().into(),
            energy: self.energy_at(&rates),
            tau: s.tau.into(),
            gear_fired: gear.fired(),
            gear_hit: hit,
            gear_p: gear.position(s.t).unwrap_or(p).into(),
            gear_hit_angle: flight.map(|f| f.hit_angle).unwrap_or(0.0),
            t_hit: if hit {
                flight.and_then(|f| f.t_hit).unwrap_or(0.0)
            } else {
                0.0
            },
        }
    }

    /// Advances by `dt` with the current command held, in equal internal steps of at most
    /// `h_max`. On a solver failure the state is left at the last good internal step.
    pub fn do_step(&mut self, dt: f64) -> Result<(), PlantError> {
        let cmd = self.state.cmd;
        self.advance(dt, |_| cmd)
    }

    /// Advances by `dt` with a time-varying command `cmd(t)` (evaluated at internal step ends),
    /// in equal internal steps of at most `h_max`.
    pub fn advance(
        &mut self,
        dt: f64,
        cmd: impl Fn(f64) -> Vector3<f64>,
    ) -> Result<(), PlantError> {
        self.advance_on(InstructionSet::selected(), dt, cmd)
    }

    /// [`Plant::advance`] with the internal steps compiled for `set` (the baseline if this
    /// processor lacks `set`). Every compilation steps the same bits; this is for tests and
    /// benchmarks that compare them.
    pub fn advance_on(
        &mut self,
        set: InstructionSet,
        dt: f64,
        cmd: impl Fn(f64) -> Vector3<f64>,
    ) -> Result<(), PlantError> {
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(PlantError::BadInput(format!(
                "communication step {dt} s must be finite and >= 0"
            )));
        }
        if dt == 0.0 {
            return Ok(());
        }
        let n = ((dt / self.params.h_max) * (1.0 - 1e-12)).ceil().max(1.0) as u64;
        let h = dt / n as f64;
        let t0 = self.state.t;
        for k in 0..n {
            let t_end = t0 + (k + 1) as f64 * h;
            self.step_subdividing(set, h, &cmd, t_end, 0)?;
        }
        self.state.cmd = cmd(self.state.t);
        Ok(())
    }

    fn step_subdividing(
        &mut self,
        set: InstructionSet,
        h: f64,
        cmd: &impl Fn(f64) -> Vector3<f64>,
        t_end: f64,
        depth: u32,
    ) -> Result<(), PlantError> {
        match self.step_once(set, h, cmd, t_end) {
            Ok(()) => Ok(()),
            Err(e) if depth >= 6 => Err(e),
            Err(_) => {
                self.state.guess = None;
                let mid = t_end - 0.5 * h;
                self.step_subdividing(set, 0.5 * h, cmd, mid, depth + 1)?;
                self.step_subdividing(set, 0.5 * h, cmd, t_end, depth + 1)
            }
        }
    }

    /// One internal LGVI step of size `h`, ending at `t_end` (the exact end time, to avoid
    /// accumulating round-off in `t`).
    fn step_once(
        &mut self,
        set: InstructionSet,
        h: f64,
        cmd: &impl Fn(f64) -> Vector3<f64>,
        t_end: f64,
    ) -> Result<(), PlantError> {
        let t0 = self.state.t;
        let c0 = cmd(t0);
        if !c0.iter().all(|x| x.is_finite()) {
            return Err(PlantError::BadInput(format!(
                "joint-rate command {c0:?} at t = {t0} is not finite"
            )));
        }
        if c0 != self.state.tau_cmd {
            let rates = self.try_rates()?;
            self.state.tau = self.servo_torque(&c0, &rates);
            self.state.tau_cmd = c0;
        }
        let c1 = cmd(t_end);
        if !c1.iter().all(|x| x.is_finite()) {
            return Err(PlantError::BadInput(format!(
                "joint-rate command {c1:?} at t = {t_end} is not finite"
            )));
        }
        run_on(
            set,
            JointStep {
                plant: self,
                h,
                cmd1: &c1,
            },
        )?;
        self.state.tau_cmd = c1;
        self.state.t = t_end;
        self.state.steps += 1;
        Ok(())
    }

    #[inline(always)]
    fn step_locked(&mut self, h: f64, p: Vector3<f64>) -> Result<(), PlantError> {
        // Locked momenta come with the locked joint's map (`new`, `check_state`).
        let Some(lock) = self.lock.as_ref() else {
            return Err(PlantError::InvalidState(format!(
                "locked momenta for a {:?} joint",
                self.geo.joint
            )));
        };
        let mv = &lock.mv;
        let t = self.state.t;
        let f = match self.params.mv_solver {
            crate::MvSolver::NewtonRodrigues => {
                let guess = self.state.guess.map(|g| g.predict(h).0);
                mv.solve_newton(h, &p, guess.as_ref())
            }
            solver => mv.solve(h, &p, solver),
        }
        .map_err(|source| PlantError::MoserVeselov { t, source })?;
        let s = &mut self.state;
        s.r_b = s.r_b * f;
        s.r_a = s.r_b * self.geo.joint_rotation(s.theta);
        s.momenta = Momenta::Locked {
            p: f.transpose() * p,
        };
        let fv = f.log();
        s.guess = Some(Guess::after(s.guess, h, fv, fv, 0.0));
        Ok(())
    }

    /// Revolute step: unknowns `F_b` and `theta[k+1]`, `F_a = E0^T F_b E1`;
    /// `P_b- + E0 P_a- = P[k]`, `n . P_a- = p_theta[k] + h/2 tau[k]`;
    /// then `P[k+1] = P_b+ + E1 P_a+`, `p_theta[k+1] = n . P_a+ + h/2 tau[k+1]`.
    /// Increments `X = F - I` are carried instead of `F` so that `F J_d - J_d F^T` loses no
    /// digits to cancellation (this is what keeps momentum at round-off over 1e6 steps).
    ///
    /// Newton's unknowns are `F_b`'s rotation vector `f_b` (so `X_b = exp(f_b) - I` is formed
    /// once per point, never composed) and the joint increment; the guess is the cubic
    /// extrapolation of the last four steps. The point at which the residual is evaluated is
    /// also the one whose forward Legendre transform ends the step: a point is accepted when the
    /// Newton correction it yields is below the tolerance (typically after one update: the
    /// guess is within ~1e-7 rad, so the first correction leaves ~1e-15), or when the chord
    /// iteration's contraction says the update that led to it left less ([`newton_next`]).
    #[inline(always)]
    fn step_revolute(
        &mut self,
        h: f64,
        p: Vector3<f64>,
        p_theta: f64,
        cmd1: &Vector3<f64>,
    ) -> Result<(), PlantError> {
        let g = &self.geo;
        let n = g.n;
        let inv_h = 1.0 / h;
        let tol = self.newton_tol;
        let theta0 = self.state.theta;
        // E0's cosine and sine as the last step left them, unless the joint angle has been set
        // since (or the guess is gone).
        let trig = self
            .state
            .guess
            .and_then(|gs| gs.joint_trig)
            .filter(|t| t.belongs_to(theta0))
            .unwrap_or_else(|| CarriedTrig::of(theta0));
        let fr = RevoluteFrame::new(g, &self.axis, (trig.cos, trig.sin), g.mu * inv_h);
        let tau0 = n.dot(&self.state.tau);
        let (mut f_b, mut dtheta) = match self.state.guess {
            Some(gs) => gs.predict_cubic(h),
            None => {
                let r = self.try_rates()?;
                let f = MoserVeselov::new(g.locked_inertia(theta0))
                    .and_then(|mv| mv.solve(h, &p, self.params.mv_solver))
                    .unwrap_or_else(|_| So3::exp(&(h * r.w_b)));
                (f.log(), h * r.theta_dot)
            }
        };
        let p_theta_target = p_theta + 0.5 * h * tau0;
        let mut accepted = None;
        // The last two updates applied (`last` the newer), infinite before there are any.
        let (mut last, mut prev) = (f64::INFINITY, f64::INFINITY);
        let mut lu: Option<Bordered3> = None;
        for _ in 0..NEWTON_MAX_ITER {
            let at = RevolutePoint::new(&fr, &self.axis, &n, &g.d_b, &f_b, dtheta);
            // The update that led here left an error below the tolerance.
            if newton_next(last, prev, tol) == NewtonNext::Done {
                accepted = Some(at);
                break;
            }
            let (r1, r2) = at.residual(g, &fr, inv_h, &p, p_theta_target);
            // Chord Newton: the factorised Jacobian is kept while the updates shrink fast.
            if lu.is_none() {
                lu = revolute_jacobian(g, &at, &fr, inv_h);
            }
            let Some((delta, eps)) = lu.as_ref().map(|f| f.solve(&-r1, -r2)) else {
                break;
            };
            let size = (delta.norm_squared() + eps * eps).sqrt();
            // Accepted as it is when its own Newton correction is below the tolerance; the guess
            // itself is always corrected once (as a plain Newton iteration would), so that a
            // body moving by less than the tolerance per step still moves.
            if size <= tol && last.is_finite() {
                accepted = Some(at);
                break;
            }
            match newton_next(size, last, tol) {
                NewtonNext::Fail => break,
                NewtonNext::RefreshJacobian => lu = None,
                NewtonNext::Done | NewtonNext::Continue => {}
            }
            // The right perturbation exp(f_b) exp(delta) is exp(f_b + Jr(f_b)^-1 delta) to
            // O(|delta|^2 |f_b|).
            f_b += inverse_right_jacobian_times(&f_b, &delta);
            dtheta += eps;
            (prev, last) = (last, size);
        }
        let Some(at) = accepted else {
            return Err(PlantError::Solver {
                t: self.state.t,
                h,
                detail: format!("revolute Newton did not converge (last update {last:e})"),
            });
        };
        // Forward Legendre transform at the accepted point.
        let theta1 = theta0 + dtheta;
        if !theta1.is_finite() {
            return Err(PlantError::Solver {
                t: self.state.t,
                h,
                detail: format!("joint angle {theta0} + {dtheta} is not finite"),
            });
        }
        let RevolutePoint {
            x_b,
            c1,
            s1,
            e1,
            x_a,
            p: fbe1,
            dz,
        } = at;
        // Only p_theta[k+1] = n . P_a+ is needed, P_a+ = vee2(J_d X_a)/h - a x m with
        // a = F_a^T E0^T Dz, m = mu/h d_a: its coupling term is -n . (a x m) = -a . (m x n) =
        // -Dz . (P (m x n)) with P = E0 F_a (`u_a` = m x n).
        let q1 = n.dot(&vee2_diagonal_times(&g.jd_a, &x_a)) * inv_h - dz.dot(&(fbe1 * fr.u_a));
        // P[k+1] = P_b+ + E1 P_a+ equals F_b^T P[k] at the solution (discrete Noether, paper
        // eq. 3); the rotated form keeps |P| and R_b P to round-off instead of summing the large,
        // cancelling coupling terms.
        let p1 = p + x_b.transpose() * p;
        // theta_dot[k+1] is affine in tau[k+1]: (W_b, theta_dot) = M4^-1 (P1, q1 + h/2 tau1);
        // only its joint component and the inverse's corner are needed.
        let (top, side, corner) = g.revolute_mass_blocks_cs(c1, s1);
        let (theta_dot0, corner_inv) = Bordered3::spd_last(&top, &side, corner, &p1, q1)
            .ok_or_else(|| PlantError::Solver {
                t: self.state.t,
                h,
                detail: "revolute mass matrix not positive definite".into(),
            })?;
        let tau1 = self
            .servo
            .torque_implicit(n.dot(cmd1), theta_dot0, 0.5 * h * corner_inv);
        let s = &mut self.state;
        s.r_b = s.r_b.compose_increment(&x_b);
        s.r_a = s.r_b * e1;
        s.theta = theta1;
        s.momenta = Momenta::Revolute {
            p: p1,
            p_theta: q1 + 0.5 * h * tau1,
        };
        s.tau = tau1 * n;
        s.guess = Some(Guess {
            joint_trig: Some(CarriedTrig::after_additions(
                theta1,
                (s1, c1),
                trig.age + 1,
                JOINT_TRIG_MAX_ADDITIONS,
            )),
            ..Guess::after(s.guess, h, f_b, Vector3::zeros(), dtheta)
        });
        Ok(())
    }

    /// Spherical step: unknowns `F_b`, `F_a`; `P_b- = P_b - h/2 tau[k]`,
    /// `P_a- = P_a + h/2 Q^T tau[k]`; then `P_b = P_b+ - h/2 tau[k+1]`,
    /// `P_a = P_a+ + h/2 Q[k+1]^T tau[k+1]`. Increments as in the revolute step.
    #[inline(always)]
    fn step_spherical(
        &mut self,
        h: f64,
        p_b: Vector3<f64>,
        p_a: Vector3<f64>,
        cmd1: &Vector3<f64>,
    ) -> Result<(), PlantError> {
        let g = &self.geo;
        let mu_h = g.mu / h;
        let tol = self.newton_tol;
        let q0 = self.state.r_b.transpose() * self.state.r_a;
        let q0m = *q0.matrix();
        let q0t = q0m.transpose();
        let tau0 = self.state.tau;
        let target_b = p_b - 0.5 * h * tau0;
        let target_a = p_a + 0.5 * h * q0t * tau0;
        let (mut x_b, mut x_a) = match self.state.guess {
            Some(gs) => {
                let (fb, fa, _) = gs.predict(h);
                (exp_minus_identity(&fb), exp_minus_identity(&fa))
            }
            None => {
                let r = self.try_rates()?;
                (
                    exp_minus_identity(&(h * r.w_b)),
                    exp_minus_identity(&(h * r.w_a)),
                )
            }
        };
        let ha = hat(&g.d_a);
        let hb = hat(&g.d_b);
        let eye = Matrix3::identity();
        let mut converged = false;
        let mut last = f64::INFINITY;
        let mut lu = None;
        for _ in 0..NEWTON_MAX_ITER {
            let dz = q0m * (x_a * g.d_a) - x_b * g.d_b;
            let dz_a = q0t * dz;
            let rb = vee2_times_diagonal(&x_b, &g.jd_b) / h + mu_h * dz.cross(&g.d_b) - target_b;
            let ra = vee2_times_diagonal(&x_a, &g.jd_a) / h - mu_h * dz_a.cross(&g.d_a) - target_a;
            if lu.is_none() {
                let fbm = eye + x_b;
                let fam = eye + x_a;
                let gb = fbm * hb;
                let ga = -(q0m * fam * ha);
                let mut jac = SMatrix::<f64, 6, 6>::zeros();
                jac.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&(dmv(&fbm, &g.jd_b) / h - mu_h * hb * gb));
                jac.fixed_view_mut::<3, 3>(0, 3)
                    .copy_from(&(-mu_h * hb * ga));
                jac.fixed_view_mut::<3, 3>(3, 0)
                    .copy_from(&(mu_h * ha * q0t * gb));
                jac.fixed_view_mut::<3, 3>(3, 3)
                    .copy_from(&(dmv(&fam, &g.jd_a) / h + mu_h * ha * q0t * ga));
                lu = Some(jac.lu());
            }
            let rhs = -Vector6::new(rb.x, rb.y, rb.z, ra.x, ra.y, ra.z);
            let Some(d) = lu.as_ref().and_then(|f| f.solve(&rhs)) else {
                break;
            };
            x_b = compose_increments(&x_b, &exp_minus_identity(&Vector3::new(d[0], d[1], d[2])));
            x_a = compose_increments(&x_a, &exp_minus_identity(&Vector3::new(d[3], d[4], d[5])));
            let prev = last;
            last = d.norm();
            match newton_next(last, prev, tol) {
                NewtonNext::Done => {
                    converged = true;
                    break;
                }
                NewtonNext::Fail => break,
                NewtonNext::RefreshJacobian => lu = None,
                NewtonNext::Continue => {}
            }
        }
        if !converged {
            return Err(PlantError::Solver {
                t: self.state.t,
                h,
                detail: format!("spherical Newton did not converge (last update {last:e})"),
            });
        }
        let f_b = increment_log(&x_b);
        let f_a = increment_log(&x_a);
        let x_b = exp_minus_identity(&f_b);
        let x_a = exp_minus_identity(&f_a);
        let dz = q0m * (x_a * g.d_a) - x_b * g.d_b;
        let dz_a = q0t * dz;
        // P_a+ = F_a^T P_a- - mu/h (F_a^T dz_a) x ((I - F_a^T) d_a): DESIGN section 4's transform
        // rewritten around the solved P_a- = target_a, so the large coupling terms are not formed.
        let fa_t = |v: &Vector3<f64>| v + x_a.transpose() * v;
        let pap = fa_t(&target_a) + mu_h * fa_t(&dz_a).cross(&(x_a.transpose() * g.d_a));
        // The total body-frame momentum P = P_b + Q P_a obeys P[k+1] = F_b^T P[k] (discrete
        // Noether; the motor torque is internal). Rotating it, and taking the body's share as
        // P - Q P_a, keeps R_b P_b + R_a P_a at round-off instead of summing two large,
        // opposite momenta every step.
        // The split P_b = P - Q P_a uses Q = R_b^-1 R_a (the true inverse), so that
        // R_b P_b + R_a P_a = R_b P exactly even where round-off has moved R_b off SO(3) by
        // 1e-13 (with R_b^T the diagnostic itself would be off by 1e-13 |P_a|).
        let split = |r_b: &So3, r_a: &So3| r_b.inverse_matrix() * r_a.matrix();
        let p_tot = p_b + split(&self.state.r_b, &self.state.r_a) * p_a;
        let p_tot1 = p_tot + x_b.transpose() * p_tot;
        let r_b1 = self.state.r_b.compose_increment(&x_b);
        let r_a1 = self.state.r_a.compose_increment(&x_a);
        let q1 = r_b1.transpose() * r_a1;
        let q1m = *q1.matrix();
        // P_b+ (before the end torque), consistent with the rotated total.
        let pbp = p_tot1 - q1m * pap;
        // omega_rel[k+1] = [-I, Q1] M6^-1 (pbp - h/2 tau1, pap + h/2 Q1^T tau1) = a + B tau1.
        let m6 = g.mass_matrix(&q1);
        let chol = m6.cholesky().ok_or_else(|| PlantError::Solver {
            t: self.state.t,
            h,
            detail: "mass matrix not positive definite".into(),
        })?;
        let v0 = chol.solve(&Vector6::new(pbp.x, pbp.y, pbp.z, pap.x, pap.y, pap.z));
        let rel = |v: &Vector6<f64>| -> Vector3<f64> {
            q1m * Vector3::new(v[3], v[4], v[5]) - Vector3::new(v[0], v[1], v[2])
        };
        let a = rel(&v0);
        let mut bmat = Matrix3::zeros();
        for i in 0..3 {
            let mut e = Vector3::zeros();
            e[i] = 0.5 * h;
            let on_app = q1m.transpose() * e;
            let col = chol.solve(&Vector6::new(
                -e.x, -e.y, -e.z, on_app.x, on_app.y, on_app.z,
            ));
            bmat.set_column(i, &rel(&col));
        }
        let bmat = 0.5 * (bmat + bmat.transpose());
        let tau1 = self.servo.torque_vec_implicit(cmd1, &a, &bmat);
        let s = &mut self.state;
        s.r_b = r_b1;
        s.r_a = r_a1;
        let p_a1 = pap + 0.5 * h * q1m.transpose() * tau1;
        s.momenta = Momenta::Spherical {
            p_b: p_tot1 - split(&r_b1, &r_a1) * p_a1,
            p_a: p_a1,
        };
        s.tau = tau1;
        s.guess = Some(Guess::after(s.guess, h, f_b, f_a, 0.0));
        Ok(())
    }
}

/// One internal LGVI step of the joint's kind, the integrator's hot code: a [`Kernel`], so that
/// it is compiled for each [`InstructionSet`] (the joints' steps and everything hot they call
/// are `#[inline(always)]` for that).
struct JointStep<'a> {
    plant: &'a mut Plant,
    h: f64,
    cmd1: &'a Vector3<f64>,
}

impl Kernel for JointStep<'_> {
    type Output = Result<(), PlantError>;

    #[inline(always)]
    fn run(self) -> Self::Output {
        let (plant, h) = (self.plant, self.h);
        match plant.state.momenta {
            Momenta::Locked { p } => plant.step_locked(h, p),
            Momenta::Revolute { p, p_theta } => plant.step_revolute(h, p, p_theta, self.cmd1),
            Momenta::Spherical { p_b, p_a } => plant.step_spherical(h, p_b, p_a, self.cmd1),
        }
    }
}
