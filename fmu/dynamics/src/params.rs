//! The plant's parameters: one typed, serde-(de)serialisable configuration, with the default
//! "harpoon-v2" set of DESIGN section 6 and validation that names the offending field.
//!
//! Field names are the FMU's parameter names (DESIGN section 7), with vectors as arrays
//! (`j_body = [J_body_xx, J_body_yy, J_body_zz]`).

use crate::moser_veselov::MvSolver;
use serde::{Deserialize, Serialize};

/// Joint between body and appendage. The integer codes are the FMU's `joint_type` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    /// One rigid body with the locked inertia (code 0).
    Locked,
    /// Hinge about `axis` (code 1, the Harpoon hardware).
    #[default]
    Revolute,
    /// Ball joint, motor torque a 3-vector (code 2, the paper's 3-D case).
    Spherical,
}

impl JointKind {
    /// The FMU code: 0 locked, 1 revolute, 2 spherical.
    pub fn code(self) -> i32 {
        match self {
            JointKind::Locked => 0,
            JointKind::Revolute => 1,
            JointKind::Spherical => 2,
        }
    }

    /// Inverse of [`JointKind::code`].
    pub fn from_code(code: i32) -> Option<Self> {
        match code {
            0 => Some(JointKind::Locked),
            1 => Some(JointKind::Revolute),
            2 => Some(JointKind::Spherical),
            _ => None,
        }
    }
}

/// A parameter value that cannot be used, with what is expected instead.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid parameter `{field}` = {value}: {expected}")]
pub struct ParamError {
    /// The parameter (FMU variable name).
    pub field: String,
    /// The offending value, as given.
    pub value: String,
    /// What a valid value is.
    pub expected: String,
}

impl ParamError {
    /// `field = value` is invalid; a valid value is `expected`.
    pub fn new(field: impl Into<String>, value: impl std::fmt::Debug, expected: &str) -> Self {
        ParamError {
            field: field.into(),
            value: format!("{value:?}"),
            expected: expected.to_string(),
        }
    }
}

/// Largest accepted [`PlantParams::mass_condition_bound`].
///
/// For every rotation `Q` and `v = (W_b, W_a)`,
/// `v^T M6(Q) v = W_b^T J_b W_b + W_a^T J_a W_a + mu |hat(d_b) W_b - Q hat(d_a) W_a|^2`,
/// so `J_min |v|^2 <= v^T M6 v <= (J_max + 2 mu d_max^2) |v|^2` and
/// `cond(M6) <= mass_condition_bound`. The revolute mass matrix `B^T M6 B` (`B^T B` has
/// eigenvalues in `[0.38, 2.62]`) and its leading block, the locked inertia, are within a
/// factor 6.9 of that, and so is the spherical joint's effective inertia. With the bound at 1e4
/// the factorisations the plant and the controller rely on cannot fail in floating point:
/// Cholesky needs `cond < 1e14` (6x6), and the closed-form bordered solve (cofactor inverse of
/// the 3x3 block, then its Schur complement) has a relative error below `163 u cond^3 < 0.02`.
/// The Harpoon's own set is at about 170.
pub const MASS_CONDITION_MAX: f64 = 1e4;

/// Physical and numerical parameters of the body-appendage plant (SI units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantParams {
    /// Joint kind.
    pub joint_type: JointKind,
    /// Body mass (kg).
    pub m_body: f64,
    /// Appendage mass (kg).
    pub m_app: f64,
    /// Body principal inertia about its COM, body frame (kg m^2).
    pub j_body: [f64; 3],
    /// Appendage principal inertia about its COM, appendage frame (kg m^2).
    pub j_app: [f64; 3],
    /// From body COM to the joint, body frame (m).
    pub d_body: [f64; 3],
    /// From appendage COM to the joint, appendage frame (m).
    pub d_app: [f64; 3],
    /// Revolute axis, body frame (normalised on use).
    pub axis: [f64; 3],
    /// Servo rate gain `k_v` (N m s/rad); 0 turns the motor off (free joint).
    pub servo_kv: f64,
    /// Servo torque limit (N m).
    pub servo_tau_max: f64,
    /// Servo command limit (rad/s).
    pub servo_rate_max: f64,
    /// Release roll (rad).
    pub roll0: f64,
    /// Release pitch (rad).
    pub pitch0: f64,
    /// Release yaw (rad).
    pub yaw0: f64,
    /// Release body rate, body frame (rad/s).
    pub omega_b0: [f64; 3],
    /// Release joint angle (rad); for a spherical joint, the relative rotation is about `axis`.
    pub theta0: f64,
    /// Release joint rate (rad/s), about `axis`.
    pub theta_dot0: f64,
    /// Release body COM position, world (m).
    pub p0: [f64; 3],
    /// Release body COM velocity, world (m/s).
    pub v0: [f64; 3],
    /// Largest internal step (s).
    pub h_max: f64,
    /// Moser-Veselov solver for the locked joint and the first predictor.
    pub mv_solver: MvSolver,
    /// Ceiling height, world z (m).
    pub ceiling_height: f64,
    /// Gear launch speed relative to the body, along body -z (m/s).
    pub gear_speed: f64,
    /// Gravitational acceleration (m/s^2), along -Z.
    pub gravity: f64,
}

impl Default for PlantParams {
    fn default() -> Self {
        Self::harpoon_v2()
    }
}

/// Principal inertia of a solid cuboid of mass `m` and edges `a, b, c` along x, y, z.
pub fn cuboid_inertia(m: f64, a: f64, b: f64, c: f64) -> [f64; 3] {
    [
        m / 12.0 * (b * b + c * c),
        m / 12.0 * (a * a + c * c),
        m / 12.0 * (a * a + b * b),
    ]
}

/// Principal inertia of a solid sphere of mass `m` and radius `r`.
pub fn sphere_inertia(m: f64, r: f64) -> [f64; 3] {
    [0.4 * m * r * r; 3]
}

/// The real-valued parameters by their plant FMU names (DESIGN section 7), for tools that set
/// them by name (the emulator's `[unit.hil.emulator.plant]`, the calibration fit). The plant
/// FMU's crate tests that each is the table's parameter of that name.
pub const NAMED_REALS: [&str; 38] = [
    "m_body",
    "m_app",
    "J_body_xx",
    "J_body_yy",
    "J_body_zz",
    "J_app_xx",
    "J_app_yy",
    "J_app_zz",
    "d_body_x",
    "d_body_y",
    "d_body_z",
    "d_app_x",
    "d_app_y",
    "d_app_z",
    "axis_x",
    "axis_y",
    "axis_z",
    "servo_kv",
    "servo_tau_max",
    "servo_rate_max",
    "roll0",
    "pitch0",
    "yaw0",
    "omega_b0_x",
    "omega_b0_y",
    "omega_b0_z",
    "theta0",
    "theta_dot0",
    "p0_x",
    "p0_y",
    "p0_z",
    "v0_x",
    "v0_y",
    "v0_z",
    "h_max",
    "ceiling_height",
    "gear_speed",
    "gravity",
];

impl PlantParams {
    /// The real-valued parameter of plant FMU name `name` ([`NAMED_REALS`]), or `None`.
    pub fn named_mut(&mut self, name: &str) -> Option<&mut f64> {
        if let Some((head, tail)) = name.rsplit_once('_') {
            let (v, components): (Option<&mut [f64; 3]>, [&str; 3]) = match head {
                "J_body" => (Some(&mut self.j_body), ["xx", "yy", "zz"]),
                "J_app" => (Some(&mut self.j_app), ["xx", "yy", "zz"]),
                "d_body" => (Some(&mut self.d_body), ["x", "y", "z"]),
                "d_app" => (Some(&mut self.d_app), ["x", "y", "z"]),
                "axis" => (Some(&mut self.axis), ["x", "y", "z"]),
                "omega_b0" => (Some(&mut self.omega_b0), ["x", "y", "z"]),
                "p0" => (Some(&mut self.p0), ["x", "y", "z"]),
                "v0" => (Some(&mut self.v0), ["x", "y", "z"]),
                _ => (None, ["", "", ""]),
            };
            if let Some(v) = v {
                let i = components.iter().position(|c| *c == tail)?;
                return Some(&mut v[i]);
            }
        }
        Some(match name {
            "m_body" => &mut self.m_body,
            "m_app" => &mut self.m_app,
            "servo_kv" => &mut self.servo_kv,
            "servo_tau_max" => &mut self.servo_tau_max,
            "servo_rate_max" => &mut self.servo_rate_max,
            "roll0" => &mut self.roll0,
            "pitch0" => &mut self.pitch0,
            "yaw0" => &mut self.yaw0,
            "theta0" => &mut self.theta0,
            "theta_dot0" => &mut self.theta_dot0,
            "h_max" => &mut self.h_max,
            "ceiling_height" => &mut self.ceiling_height,
            "gear_speed" => &mut self.gear_speed,
            "gravity" => &mut self.gravity,
            _ => return None,
        })
    }

    /// The "harpoon-v2" set (DESIGN section 6). Facts from the paper: 30 g in total, appendage
    /// 16 %, density 2000 kg/m^3, COMs equidistant from the joint. Assumptions of this project:
    /// body a 30 x 7 x 60 mm cuboid (25.2 g), appendage a solid sphere of 4.8 g (r = 8.3057 mm),
    /// `d_b = d_a = (0, 0, 0.04)` m, axis y, servo `k_v = 2e-4`, `tau_max = 5e-3`,
    /// `rate_max = 150`, released upright at rest at (0, 0, 1.6) m below a ceiling at 2.0 m.
    pub fn harpoon_v2() -> Self {
        let m_body = 0.0252;
        let m_app = 0.0048;
        let density = 2000.0;
        let r_app = (3.0 * m_app / (4.0 * std::f64::consts::PI * density)).cbrt();
        PlantParams {
            joint_type: JointKind::Revolute,
            m_body,
            m_app,
            j_body: cuboid_inertia(m_body, 0.030, 0.007, 0.060),
            j_app: sphere_inertia(m_app, r_app),
            d_body: [0.0, 0.0, 0.040],
            d_app: [0.0, 0.0, 0.040],
            axis: [0.0, 1.0, 0.0],
            servo_kv: 2e-4,
            servo_tau_max: 5e-3,
            servo_rate_max: 150.0,
            roll0: 0.0,
            pitch0: 0.0,
            yaw0: 0.0,
            omega_b0: [0.0; 3],
            theta0: 0.0,
            theta_dot0: 0.0,
            p0: [0.0, 0.0, 1.6],
            v0: [0.0; 3],
            h_max: 1e-3,
            mv_solver: MvSolver::NewtonRodrigues,
            ceiling_height: 2.0,
            gear_speed: 10.0,
            gravity: 9.81,
        }
    }

    /// Checks every field; the error names the first bad one and what it should be.
    pub fn validate(&self) -> Result<(), ParamError> {
        fn finite(name: &str, x: f64) -> Result<(), ParamError> {
            if x.is_finite() {
                Ok(())
            } else {
                Err(ParamError::new(name, x, "must be a finite number"))
            }
        }
        fn finite3(name: &str, v: &[f64; 3]) -> Result<(), ParamError> {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(ParamError::new(name, v, "all components must be finite"))
            }
        }
        fn positive(name: &str, x: f64, what: &str) -> Result<(), ParamError> {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                Err(ParamError::new(name, x, what))
            }
        }
        fn non_negative(name: &str, x: f64, what: &str) -> Result<(), ParamError> {
            if x.is_finite() && x >= 0.0 {
                Ok(())
            } else {
                Err(ParamError::new(name, x, what))
            }
        }
        fn inertia(name: &str, j: &[f64; 3]) -> Result<(), ParamError> {
            if !j.iter().all(|x| x.is_finite() && *x > 0.0) {
                return Err(ParamError::new(
                    name,
                    j,
                    "principal moments must be positive and finite (kg m^2)",
                ));
            }
            let [a, b, c] = *j;
            if !(a + b > c && b + c > a && a + c > b) {
                return Err(ParamError::new(
                    name,
                    j,
                    "principal moments must satisfy the strict triangle inequality \
                     (J_xx + J_yy > J_zz and permutations) to be a physical body",
                ));
            }
            Ok(())
        }
        positive("m_body", self.m_body, "must be a positive mass in kg")?;
        positive("m_app", self.m_app, "must be a positive mass in kg")?;
        inertia("J_body", &self.j_body)?;
        inertia("J_app", &self.j_app)?;
        finite3("d_body", &self.d_body)?;
        finite3("d_app", &self.d_app)?;
        finite3("axis", &self.axis)?;
        let n = self.axis.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n.is_nan() || n <= 1e-9 {
            return Err(ParamError::new(
                "axis",
                self.axis,
                "the joint axis must be a non-zero vector",
            ));
        }
        let kappa = self.mass_condition_bound();
        // NaN (non-finite or non-positive moments) is refused too.
        if kappa.is_nan() || kappa > MASS_CONDITION_MAX {
            // Name the body with the smallest moment: it sets the denominator.
            let min = |j: &[f64; 3]| j.iter().copied().fold(f64::INFINITY, f64::min);
            let (name, j) = if min(&self.j_app) < min(&self.j_body) {
                ("J_app", &self.j_app)
            } else {
                ("J_body", &self.j_body)
            };
            return Err(ParamError::new(
                name,
                j,
                &format!(
                    "the mass properties are too ill-conditioned: (J_max + 2 mu d_max^2) / J_min \
                     = {kappa:.3e} over the principal moments of body and appendage must be at \
                     most {MASS_CONDITION_MAX:e}"
                ),
            ));
        }
        non_negative(
            "servo_kv",
            self.servo_kv,
            "must be >= 0 (N m s/rad); 0 turns the motor off",
        )?;
        non_negative("servo_tau_max", self.servo_tau_max, "must be >= 0 (N m)")?;
        positive("servo_rate_max", self.servo_rate_max, "must be > 0 (rad/s)")?;
        for (name, x) in [
            ("roll0", self.roll0),
            ("pitch0", self.pitch0),
            ("yaw0", self.yaw0),
            ("theta0", self.theta0),
            ("theta_dot0", self.theta_dot0),
            ("ceiling_height", self.ceiling_height),
        ] {
            finite(name, x)?;
        }
        finite3("omega_b0", &self.omega_b0)?;
        finite3("p0", &self.p0)?;
        finite3("v0", &self.v0)?;
        if !(self.h_max.is_finite() && self.h_max > 0.0 && self.h_max <= 0.1) {
            return Err(ParamError::new(
                "h_max",
                self.h_max,
                "must be in (0, 0.1] s (1e-3 is the default)",
            ));
        }
        non_negative("gear_speed", self.gear_speed, "must be >= 0 (m/s)")?;
        non_negative("gravity", self.gravity, "must be >= 0 (m/s^2)")?;
        Ok(())
    }

    /// `(J_max + 2 mu d_max^2) / J_min`, `J_max` and `J_min` over the six principal moments of
    /// body and appendage, `d_max = max(|d_body|, |d_app|)`, `mu = m_b m_a / (m_b + m_a)`: an
    /// upper bound on the condition number of the mass matrix `M6(Q)` at every `Q` (see
    /// [`MASS_CONDITION_MAX`]). NaN for non-finite or non-positive values.
    pub fn mass_condition_bound(&self) -> f64 {
        let moments = self.j_body.iter().chain(&self.j_app).copied();
        let j_min = moments.clone().fold(f64::INFINITY, f64::min);
        let j_max = moments.fold(0.0, f64::max);
        let norm = |d: &[f64; 3]| d.iter().map(|x| x * x).sum::<f64>().sqrt();
        let d_max = norm(&self.d_body).max(norm(&self.d_app));
        let mu = self.m_app * self.m_body / (self.m_app + self.m_body);
        let kappa = (j_max + 2.0 * mu * d_max * d_max) / j_min;
        if j_min > 0.0 && kappa.is_finite() {
            kappa
        } else {
            f64::NAN
        }
    }

    /// The joint axis, normalised.
    pub fn unit_axis(&self) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::from(self.axis).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_match_design() {
        let p = PlantParams::harpoon_v2();
        p.validate().unwrap();
        assert!((p.m_body + p.m_app - 0.030).abs() < 1e-15);
        assert!((p.m_app / 0.030 - 0.16).abs() < 1e-12);
        let r = (p.j_app[0] / (0.4 * p.m_app)).sqrt();
        assert!((r - 8.3057e-3).abs() < 1e-7, "{r}");
        // J_d,y of the body is about 1e-7 kg m^2 (DESIGN section 4).
        let jdy = 0.5 * (p.j_body[0] + p.j_body[2] - p.j_body[1]);
        assert!((jdy - 1.029e-7).abs() < 1e-10, "{jdy}");
    }

    #[test]
    fn validation_names_the_field() {
        let mut p = PlantParams::harpoon_v2();
        p.m_body = -1.0;
        assert_eq!(p.validate().unwrap_err().field, "m_body");
        let mut p = PlantParams::harpoon_v2();
        p.j_body = [1.0, 1.0, 3.0];
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, "J_body");
        assert!(e.to_string().contains("triangle"), "{e}");
        let mut p = PlantParams::harpoon_v2();
        p.axis = [0.0; 3];
        assert_eq!(p.validate().unwrap_err().field, "axis");
        let mut p = PlantParams::harpoon_v2();
        p.omega_b0[1] = f64::NAN;
        assert_eq!(p.validate().unwrap_err().field, "omega_b0");
        let mut p = PlantParams::harpoon_v2();
        p.h_max = 0.0;
        assert_eq!(p.validate().unwrap_err().field, "h_max");
    }

    #[test]
    fn ill_conditioned_mass_properties_are_refused_naming_the_smaller_body() {
        let p = PlantParams::harpoon_v2();
        let kappa = p.mass_condition_bound();
        assert!((100.0..300.0).contains(&kappa), "{kappa}");
        // A point-like appendage: its moments 1e-7 of the default.
        let mut q = p.clone();
        q.j_app = q.j_app.map(|j| j * 1e-7);
        let e = q.validate().unwrap_err();
        assert_eq!(e.field, "J_app");
        assert!(e.expected.contains("ill-conditioned"), "{e}");
        // A long joint arm: 2 mu d^2 dominates.
        let mut q = p.clone();
        q.d_body = [0.0, 0.0, 5.0];
        let e = q.validate().unwrap_err();
        assert_eq!(e.field, "J_app");
        assert!(q.mass_condition_bound() > MASS_CONDITION_MAX);
        // A flat body (its moments satisfy the triangle inequality) with a heavy appendage.
        let mut q = p;
        q.j_body = [1e-12, 1e-6, 1e-6];
        q.j_app = [1e-5; 3];
        assert_eq!(q.validate().unwrap_err().field, "J_body");
    }

    #[test]
    fn round_trips_through_json_and_toml_and_fills_defaults() {
        let p = PlantParams::harpoon_v2();
        let json = serde_json::to_string(&p).unwrap();
        assert_eq!(serde_json::from_str::<PlantParams>(&json).unwrap(), p);
        let text = toml::to_string(&p).unwrap();
        assert_eq!(toml::from_str::<PlantParams>(&text).unwrap(), p);
        let partial: PlantParams =
            toml::from_str("joint_type = \"spherical\"\nm_app = 0.005").unwrap();
        assert_eq!(partial.joint_type, JointKind::Spherical);
        assert_eq!(partial.m_body, p.m_body);
        assert!(toml::from_str::<PlantParams>("m_bodyy = 1.0").is_err());
    }
}
