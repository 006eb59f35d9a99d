//! The landing gear: shot on command from the body COM along body `-z` at `gear_speed` relative
//! to the body, then ballistic. The ceiling hit is found exactly (the first root of the ballistic
//! height reaching `ceiling_height`); the hit angle is the angle between the gear axis and +Z.

use crate::so3::So3;
use nalgebra::Vector3;

/// A launched gear's flight, fixed at the firing instant.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GearFlight {
    /// Firing time (s).
    pub t_fire: f64,
    /// Launch position (world, m).
    pub p0: Vector3<f64>,
    /// Launch velocity (world, m/s).
    pub v0: Vector3<f64>,
    /// Gear axis (world unit vector, body -z at firing).
    pub axis: Vector3<f64>,
    /// Time the gear reaches the ceiling, if it does.
    pub t_hit: Option<f64>,
    /// Angle between the gear axis and +Z (rad).
    pub hit_angle: f64,
    /// Gravitational acceleration.
    pub gravity: f64,
}

/// The gear: stowed until fired.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Gear {
    /// Launch speed relative to the body (m/s).
    speed: f64,
    /// Ceiling height (m).
    ceiling: f64,
    /// Gravitational acceleration (m/s^2).
    gravity: f64,
    flight: Option<GearFlight>,
}

/// First `tau >= 0` with `z0 + vz tau - g/2 tau^2 = c`, if any.
fn first_crossing(z0: f64, vz: f64, g: f64, c: f64) -> Option<f64> {
    let rise = c - z0;
    if rise <= 0.0 {
        return Some(0.0);
    }
    if g == 0.0 {
        return (vz > 0.0).then(|| rise / vz);
    }
    let disc = vz * vz - 2.0 * g * rise;
    if disc < 0.0 || vz <= 0.0 {
        return None;
    }
    // Stable form of (vz - sqrt(disc)) / g.
    Some(2.0 * rise / (vz + disc.sqrt()))
}

impl Gear {
    /// A stowed gear shot at `speed` (m/s) below a ceiling at height `ceiling` (m).
    pub fn new(speed: f64, ceiling: f64, gravity: f64) -> Self {
        Gear {
            speed,
            ceiling,
            gravity,
            flight: None,
        }
    }

    /// Fires the gear at `t` from a body at `p_body` with velocity `v_body` and attitude `r_b`.
    /// A second call does nothing: the gear fires once.
    pub fn fire(&mut self, t: f64, p_body: Vector3<f64>, v_body: Vector3<f64>, r_b: &So3) {
        if self.flight.is_some() {
            return;
        }
        let (speed, ceiling, gravity) = (self.speed, self.ceiling, self.gravity);
        let axis = r_b * &Vector3::new(0.0, 0.0, -1.0);
        let v0 = v_body + speed * axis;
        let t_hit = first_crossing(p_body.z, v0.z, gravity, ceiling).map(|tau| t + tau);
        self.flight = Some(GearFlight {
            t_fire: t,
            p0: p_body,
            v0,
            axis,
            t_hit,
            hit_angle: axis.z.clamp(-1.0, 1.0).acos(),
            gravity,
        });
    }

    /// Checks a restored gear against `expected`, the gear of the plant's parameters: the same
    /// speed, ceiling and gravity (bit for bit), and a flight of finite values at a time >= 0.
    pub fn check(&self, expected: &Gear) -> Result<(), String> {
        let same = self.speed.to_bits() == expected.speed.to_bits()
            && self.ceiling.to_bits() == expected.ceiling.to_bits()
            && self.gravity.to_bits() == expected.gravity.to_bits();
        if !same {
            return Err(format!(
                "gear of speed {} m/s, ceiling {} m, gravity {} m/s^2 for a plant with {}, {}, {}",
                self.speed,
                self.ceiling,
                self.gravity,
                expected.speed,
                expected.ceiling,
                expected.gravity
            ));
        }
        if let Some(f) = &self.flight {
            let finite3 = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
            let ok = f.t_fire.is_finite()
                && f.t_fire >= 0.0
                && finite3(&f.p0)
                && finite3(&f.v0)
                && finite3(&f.axis)
                && (f.axis.norm() - 1.0).abs() <= 1e-9
                && f.t_hit.is_none_or(|t| t.is_finite() && t >= f.t_fire)
                && f.hit_angle.is_finite()
                && f.gravity.to_bits() == self.gravity.to_bits();
            if !ok {
                return Err(format!("gear flight {f:?} is not consistent"));
            }
        }
        Ok(())
    }

    /// The flight, once fired.
    pub fn flight(&self) -> Option<&GearFlight> {
        self.flight.as_ref()
    }

    /// Whether the gear has been fired.
    pub fn fired(&self) -> bool {
        self.flight.is_some()
    }

    /// Whether the gear has reached the ceiling by time `t`.
    pub fn hit(&self, t: f64) -> bool {
        matches!(self.flight, Some(GearFlight { t_hit: Some(th), .. }) if t >= th)
    }

    /// Gear position at time `t` (stuck at the hit point after the hit); `None` before firing.
    pub fn position(&self, t: f64) -> Option<Vector3<f64>> {
        let f = self.flight.as_ref()?;
        let t_end = match f.t_hit {
            Some(th) => t.min(th),
            None => t,
        };
        let tau = (t_end - f.t_fire).max(0.0);
        Some(f.p0 + f.v0 * tau - Vector3::new(0.0, 0.0, 0.5 * f.gravity * tau * tau))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upside_down_gear_hits_the_ceiling_at_the_exact_time_and_height() {
        let mut g = Gear::new(10.0, 2.0, 9.81);
        let r = So3::ry(std::f64::consts::PI);
        g.fire(
            0.25,
            Vector3::new(0.0, 0.0, 1.3),
            Vector3::new(0.0, 0.0, -2.45),
            &r,
        );
        let f = *g.flight().unwrap();
        let th = f.t_hit.unwrap();
        assert!(f.hit_angle.abs() < 1e-12);
        let p = g.position(th).unwrap();
        assert!((p.z - 2.0).abs() < 1e-12, "{p:?}");
        assert!(!g.hit(th - 1e-9) && g.hit(th));
        assert_eq!(g.position(th + 1.0).unwrap(), p);
    }

    #[test]
    fn a_gear_shot_downward_or_too_slowly_never_hits() {
        let mut g = Gear::new(10.0, 2.0, 9.81);
        g.fire(
            0.0,
            Vector3::new(0.0, 0.0, 1.6),
            Vector3::zeros(),
            &So3::identity(),
        );
        assert!(g.flight().unwrap().t_hit.is_none());
        // At 6 m/s from a body already falling at 2.5 m/s the gear tops out below the ceiling.
        let mut g = Gear::new(6.0, 2.0, 9.81);
        let r = So3::ry(std::f64::consts::PI);
        g.fire(
            0.0,
            Vector3::new(0.0, 0.0, 1.3),
            Vector3::new(0.0, 0.0, -2.5),
            &r,
        );
        assert!(g.flight().unwrap().t_hit.is_none());
    }
}
