//! The joint motor: a rate servo (DESIGN section 3),
//! `tau = clamp(k_v (clamp(omega_cmd, +-rate_max) - omega_rel), +-tau_max)`, by norm for vectors.

use nalgebra::{Matrix3, Vector3};

/// Rate-servo parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateServo {
    /// Rate gain (N m s/rad).
    pub kv: f64,
    /// Torque limit (N m).
    pub tau_max: f64,
    /// Command limit (rad/s).
    pub rate_max: f64,
}

fn clamp_norm(v: Vector3<f64>, max: f64) -> Vector3<f64> {
    let n = v.norm();
    if n > max {
        v * (max / n)
    } else {
        v
    }
}

impl RateServo {
    /// Scalar law about the axis (revolute joint).
    pub fn torque(&self, cmd: f64, rate: f64) -> f64 {
        let cmd = cmd.clamp(-self.rate_max, self.rate_max);
        (self.kv * (cmd - rate)).clamp(-self.tau_max, self.tau_max)
    }

    /// Vector law (spherical joint): command and torque clamped by norm.
    pub fn torque_vec(&self, cmd: &Vector3<f64>, rate: &Vector3<f64>) -> Vector3<f64> {
        let cmd = clamp_norm(*cmd, self.rate_max);
        clamp_norm(self.kv * (cmd - rate), self.tau_max)
    }

    /// Solves `tau = torque(cmd, a + b tau)` for `b >= 0` (the rate at the end of a step is
    /// affine in the end torque). The law is decreasing in tau, so the unique fixed point is the
    /// clamp of the unsaturated solution.
    pub fn torque_implicit(&self, cmd: f64, a: f64, b: f64) -> f64 {
        let cmd = cmd.clamp(-self.rate_max, self.rate_max);
        (self.kv * (cmd - a) / (1.0 + self.kv * b)).clamp(-self.tau_max, self.tau_max)
    }

    /// Vector version of [`RateServo::torque_implicit`] for `rate = a + B tau`, `B` symmetric
    /// positive semidefinite: the linear solve, then (if saturated) fixed-point iterations of the
    /// norm-clamped law, a contraction when `k_v |B| < 1`.
    pub fn torque_vec_implicit(
        &self,
        cmd: &Vector3<f64>,
        a: &Vector3<f64>,
        b: &Matrix3<f64>,
    ) -> Vector3<f64> {
        let cmd = clamp_norm(*cmd, self.rate_max);
        let lin = (Matrix3::identity() + self.kv * b)
            .lu()
            .solve(&(self.kv * (cmd - a)))
            .unwrap_or_else(Vector3::zeros);
        if lin.norm() <= self.tau_max {
            return lin;
        }
        let mut tau = clamp_norm(lin, self.tau_max);
        for _ in 0..60 {
            let next = clamp_norm(self.kv * (cmd - a - b * tau), self.tau_max);
            let change = (next - tau).norm();
            tau = next;
            if change <= 1e-16 * self.tau_max {
                break;
            }
        }
        tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn implicit_torque_is_a_fixed_point_of_the_law() {
        let s = RateServo {
            kv: 2e-4,
            tau_max: 5e-3,
            rate_max: 150.0,
        };
        for (cmd, a, b) in [(10.0, 2.0, 30.0), (200.0, 0.0, 10.0), (-150.0, 5.0, 50.0)] {
            let t = s.torque_implicit(cmd, a, b);
            assert!(
                (t - s.torque(cmd, a + b * t)).abs() < 1e-18,
                "{cmd} {a} {b}"
            );
        }
        let bm = Matrix3::new(30.0, 2.0, 0.0, 2.0, 40.0, 1.0, 0.0, 1.0, 25.0);
        for cmd in [
            Vector3::new(1.0, 2.0, 3.0),
            Vector3::new(100.0, -100.0, 50.0),
        ] {
            let a = Vector3::new(0.5, -0.5, 1.0);
            let t = s.torque_vec_implicit(&cmd, &a, &bm);
            assert!((t - s.torque_vec(&cmd, &(a + bm * t))).norm() < 1e-17);
        }
    }
}
