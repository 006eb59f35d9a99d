//! The continuous body-appendage model of DESIGN section 3, integrated by an adaptive
//! high-order Runge-Kutta method (Dormand-Prince 8(5,3), crate `ode_solvers`) at tight
//! tolerance. This is the test oracle the LGVI must converge to, not the product.
//!
//! The dynamics are Newton-Euler with the joint force eliminated (`lambda = -mu z_ddot`):
//! `M6(Q) v_dot = g(R, v) + [-tau_int; Q^T tau_int]` with
//! `g = [-W_b x J_b W_b + mu hat(d_b) R_b^T c; -W_a x J_a W_a - mu hat(d_a) R_a^T c]`,
//! `c = R_a W_a x (W_a x d_a) - R_b W_b x (W_b x d_b)`. For the revolute and locked joints the
//! velocities are `v = B (W_b, theta_dot)` and the constraint torques drop out of `B^T (...)`.
//!
//! State layout (`OracleState`, 25 entries): `R_b` row-major (0..9), `W_b` (9..12), then
//! revolute/locked: `theta` (12), `theta_dot` (13); spherical: `R_a` row-major (12..21) and
//! `W_a` (21..24); time (24).
//!
//! Time is carried as a state (`t' = 1`) and the solver's own time argument is ignored:
//! `ode_solvers` 0.6.2's DOP853 evaluates non-autonomous right-hand sides at wrong stage times
//! (measured: first-order error on `y' = cos 10t`), while autonomous problems are integrated
//! correctly.

use crate::mechanics::Geometry;
use crate::params::{JointKind, ParamError, PlantParams};
use crate::servo::RateServo;
use crate::so3::{hat, So3};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3, Vector4, Vector6};
use ode_solvers::{Dop853, System};

/// The oracle's state vector (layout in the module docs).
pub type OracleState = SVector<f64, 25>;

/// The continuous model with its servo.
#[derive(Debug, Clone)]
pub struct ContinuousModel {
    geo: Geometry,
    servo: RateServo,
}

fn mat_at(y: &OracleState, k: usize) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| y[k + 3 * i + j])
}

fn put_mat(y: &mut OracleState, k: usize, m: &Matrix3<f64>) {
    for i in 0..3 {
        for j in 0..3 {
            y[k + 3 * i + j] = m[(i, j)];
        }
    }
}

fn vec_at(y: &OracleState, k: usize) -> Vector3<f64> {
    Vector3::new(y[k], y[k + 1], y[k + 2])
}

fn put_vec(y: &mut OracleState, k: usize, v: &Vector3<f64>) {
    y[k] = v.x;
    y[k + 1] = v.y;
    y[k + 2] = v.z;
}

struct Rhs<'a, C: Fn(f64) -> Vector3<f64>> {
    model: &'a ContinuousModel,
    cmd: &'a C,
}

impl<C: Fn(f64) -> Vector3<f64>> System<f64, OracleState> for Rhs<'_, C> {
    fn system(&self, _t: f64, y: &OracleState, dy: &mut OracleState) {
        *dy = self.model.derivative(y[24], y, self.cmd);
    }
}

impl ContinuousModel {
    /// Builds the model from validated parameters.
    pub fn new(params: &PlantParams) -> Result<Self, ParamError> {
        Ok(ContinuousModel {
            geo: Geometry::new(params)?,
            servo: RateServo {
                kv: params.servo_kv,
                tau_max: params.servo_tau_max,
                rate_max: params.servo_rate_max,
            },
        })
    }

    /// The geometry.
    pub fn geometry(&self) -> &Geometry {
        &self.geo
    }

    /// The release state of `params` (same conventions as the plant).
    pub fn initial_state(&self, params: &PlantParams) -> OracleState {
        let mut y = OracleState::zeros();
        let r_b = So3::from_euler_zyx(params.roll0, params.pitch0, params.yaw0);
        put_mat(&mut y, 0, r_b.matrix());
        let w_b = Vector3::from(params.omega_b0);
        put_vec(&mut y, 9, &w_b);
        match self.geo.joint {
            JointKind::Locked => {
                y[12] = params.theta0;
            }
            JointKind::Revolute => {
                y[12] = params.theta0;
                y[13] = params.theta_dot0;
            }
            JointKind::Spherical => {
                let e = self.geo.joint_rotation(params.theta0);
                put_mat(&mut y, 12, (r_b * e).matrix());
                let w_a = e.transpose() * w_b + params.theta_dot0 * self.geo.n;
                put_vec(&mut y, 21, &w_a);
            }
        }
        y
    }

    /// Body attitude (the integrated matrix, orthogonal to the integration tolerance).
    pub fn r_body(&self, y: &OracleState) -> Matrix3<f64> {
        mat_at(y, 0)
    }

    /// Joint angle (revolute, locked).
    pub fn theta(&self, y: &OracleState) -> f64 {
        y[12]
    }

    /// Appendage attitude.
    pub fn r_app(&self, y: &OracleState) -> Matrix3<f64> {
        match self.geo.joint {
            JointKind::Spherical => mat_at(y, 12),
            _ => mat_at(y, 0) * self.geo.joint_rotation(y[12]).matrix(),
        }
    }

    /// `(Q, W_b, W_a, omega_rel)`.
    fn kinematics(
        &self,
        y: &OracleState,
    ) -> (Matrix3<f64>, Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let w_b = vec_at(y, 9);
        match self.geo.joint {
            JointKind::Spherical => {
                let q = mat_at(y, 0).transpose() * mat_at(y, 12);
                let w_a = vec_at(y, 21);
                (q, w_b, w_a, q * w_a - w_b)
            }
            JointKind::Revolute | JointKind::Locked => {
                let e = *self.geo.joint_rotation(y[12]).matrix();
                let td = if self.geo.joint == JointKind::Revolute {
                    y[13]
                } else {
                    0.0
                };
                (
                    e,
                    w_b,
                    e.transpose() * w_b + td * self.geo.n,
                    td * self.geo.n,
                )
            }
        }
    }

    /// Attitude kinetic energy `1/2 v^T M6 v`.
    pub fn energy(&self, y: &OracleState) -> f64 {
        let (q, w_b, w_a, _) = self.kinematics(y);
        let m = self.geo.mass_matrix_of(&q);
        let v = Vector6::new(w_b.x, w_b.y, w_b.z, w_a.x, w_a.y, w_a.z);
        0.5 * v.dot(&(m * v))
    }

    /// Total angular momentum about the COM, world: `R_b P_b + R_a P_a`.
    pub fn angular_momentum(&self, y: &OracleState) -> Vector3<f64> {
        let (q, w_b, w_a, _) = self.kinematics(y);
        let m = self.geo.mass_matrix_of(&q);
        let p = m * Vector6::new(w_b.x, w_b.y, w_b.z, w_a.x, w_a.y, w_a.z);
        let r_b = mat_at(y, 0);
        r_b * Vector3::new(p[0], p[1], p[2]) + r_b * q * Vector3::new(p[3], p[4], p[5])
    }

    /// `dy/dt` at time `t` with joint-rate command `cmd(t)` (the time entry of `y` is not read).
    pub fn derivative(
        &self,
        t: f64,
        y: &OracleState,
        cmd: &impl Fn(f64) -> Vector3<f64>,
    ) -> OracleState {
        let g = &self.geo;
        let r_b = mat_at(y, 0);
        let (q, w_b, w_a, omega_rel) = self.kinematics(y);
        let mu = g.mu;
        // R_b^T c and R_a^T c.
        let c_b = q * w_a.cross(&w_a.cross(&g.d_a)) - w_b.cross(&w_b.cross(&g.d_b));
        let c_a = q.transpose() * c_b;
        let gb = -w_b.cross(&(g.j_b * w_b)) + mu * g.d_b.cross(&c_b);
        let ga = -w_a.cross(&(g.j_a * w_a)) - mu * g.d_a.cross(&c_a);
        let gv = Vector6::new(gb.x, gb.y, gb.z, ga.x, ga.y, ga.z);
        let m6 = self.geo.mass_matrix_of(&q);
        let mut dy = OracleState::zeros();
        dy[24] = 1.0;
        put_mat(&mut dy, 0, &(r_b * hat(&w_b)));
        match g.joint {
            JointKind::Spherical => {
                let tau = self.servo.torque_vec(&cmd(t), &omega_rel);
                let qt = q.transpose() * tau;
                let rhs = gv + Vector6::new(-tau.x, -tau.y, -tau.z, qt.x, qt.y, qt.z);
                let acc = m6.cholesky().map(|c| c.solve(&rhs)).unwrap_or_default();
                put_vec(&mut dy, 9, &Vector3::new(acc[0], acc[1], acc[2]));
                put_mat(&mut dy, 12, &(mat_at(y, 12) * hat(&w_a)));
                put_vec(&mut dy, 21, &Vector3::new(acc[3], acc[4], acc[5]));
            }
            JointKind::Revolute => {
                let td = y[13];
                let tau = self.servo.torque(g.n.dot(&cmd(t)), td);
                let mut b = SMatrix::<f64, 6, 4>::zeros();
                b.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&Matrix3::identity());
                b.fixed_view_mut::<3, 3>(3, 0).copy_from(&q.transpose());
                b.fixed_view_mut::<3, 1>(3, 3).copy_from(&g.n);
                let bdot_x = -td * g.n.cross(&(q.transpose() * w_b));
                let corr = m6 * Vector6::new(0.0, 0.0, 0.0, bdot_x.x, bdot_x.y, bdot_x.z);
                let rhs = b.transpose() * (gv - corr) + Vector4::new(0.0, 0.0, 0.0, tau);
                let m4 = b.transpose() * m6 * b;
                let acc = m4.cholesky().map(|c| c.solve(&rhs)).unwrap_or_default();
                put_vec(&mut dy, 9, &Vector3::new(acc[0], acc[1], acc[2]));
                dy[12] = td;
                dy[13] = acc[3];
            }
            JointKind::Locked => {
                let mut b = SMatrix::<f64, 6, 3>::zeros();
                b.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&Matrix3::identity());
                b.fixed_view_mut::<3, 3>(3, 0).copy_from(&q.transpose());
                let m3 = b.transpose() * m6 * b;
                let acc = m3
                    .cholesky()
                    .map(|c| c.solve(&(b.transpose() * gv)))
                    .unwrap_or_default();
                put_vec(&mut dy, 9, &acc);
            }
        }
        dy
    }

    /// Integrates from `(t0, y0)` to `t1` with DOP853 at relative and absolute tolerance `tol`.
    pub fn integrate(
        &self,
        t0: f64,
        y0: &OracleState,
        t1: f64,
        cmd: &impl Fn(f64) -> Vector3<f64>,
        tol: f64,
    ) -> Result<OracleState, String> {
        if t1 <= t0 {
            return Ok(*y0);
        }
        let mut y0 = *y0;
        y0[24] = t0;
        let rhs = Rhs { model: self, cmd };
        // Stiffness detection off (n_stiff = u32::MAX): the problem is not stiff, and the
        // detector misfires at the tight tolerances an oracle needs.
        let mut solver = Dop853::from_param(
            rhs,
            t0,
            t1,
            t1 - t0,
            y0,
            tol,
            tol,
            0.9,
            0.0,
            0.333,
            6.0,
            t1 - t0,
            0.0,
            u32::MAX,
            u32::MAX,
            ode_solvers::OutputType::Sparse,
        );
        let stats = solver.integrate().map_err(|e| e.to_string())?;
        if std::env::var_os("HARPOON_ORACLE_STATS").is_some() {
            eprintln!("oracle: {stats:?}");
        }
        solver
            .y_out()
            .last()
            .copied()
            .ok_or_else(|| "integrator produced no output".to_string())
    }

    /// One classical RK4 step (the non-geometric comparison integrator).
    pub fn rk4_step(
        &self,
        t: f64,
        y: &OracleState,
        h: f64,
        cmd: &impl Fn(f64) -> Vector3<f64>,
    ) -> OracleState {
        let k1 = self.derivative(t, y, cmd);
        let k2 = self.derivative(t + 0.5 * h, &(y + 0.5 * h * k1), cmd);
        let k3 = self.derivative(t + 0.5 * h, &(y + 0.5 * h * k2), cmd);
        let k4 = self.derivative(t + h, &(y + h * k3), cmd);
        y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    }
}
