//! A joint angle's sine and cosine carried from one step to the next by angle addition: the
//! plant's revolute step and the controller's joint estimates advance their angle by small
//! increments, and each takes the new sine and cosine from the old by angle addition instead of
//! calling `sin_cos` again.

use serde::{Deserialize, Serialize};

/// An angle's sine and cosine carried from one step to the next. They are used only while the
/// angle is still [`CarriedTrig::theta`], bit for bit ([`CarriedTrig::belongs_to`]), and they
/// are taken from the angle again once they have been advanced by the carrier's limit of angle
/// additions ([`CarriedTrig::after_additions`]: the plant's revolute step 16, one per 1 ms
/// step; the controller's joint estimates 80, five per 5 ms sample), so that the additions'
/// rounding does not accumulate. A stored pair is always younger than its carrier's limit.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CarriedTrig {
    /// The angle they belong to (rad).
    pub theta: f64,
    /// `sin theta`.
    pub sin: f64,
    /// `cos theta`.
    pub cos: f64,
    /// Angle additions they have been advanced by since they were taken from the angle.
    pub age: u32,
}

impl CarriedTrig {
    /// How far `(sin, cos)` may be from `sin_cos(theta)` in a valid state, per radian of
    /// `|theta|` above 1. Advanced `n` times, they part from it by the rounding of the
    /// increments' sum to `theta` (at most `n / 2` ulp of `theta`) and of the additions (about
    /// 2e-16 each): for 80 additions at most 2.5e-14 per radian, 4.9e-14 measured on a swing of
    /// +-15 rad (the controller's test). Forty times that, and far below what would change an
    /// attitude or a command.
    pub const TOLERANCE: f64 = 1e-12;

    /// How far `sin^2 + cos^2` may be from 1 in a valid state, whatever the angle: each
    /// addition moves the pair off the unit circle by a few 1e-16 at most (the angle's own
    /// rounding only moves it along the circle), so a pair farther off would bend a rotation
    /// built from it.
    pub const NORM_TOLERANCE: f64 = 1e-12;

    /// `theta`'s own sine and cosine (age 0).
    pub fn of(theta: f64) -> Self {
        let (sin, cos) = theta.sin_cos();
        CarriedTrig {
            theta,
            sin,
            cos,
            age: 0,
        }
    }

    /// The pair advanced to `theta` by `age` additions, or `theta`'s own ([`CarriedTrig::of`])
    /// once `age` reaches `max_additions`.
    pub fn after_additions(
        theta: f64,
        (sin, cos): (f64, f64),
        age: u32,
        max_additions: u32,
    ) -> Self {
        if age < max_additions {
            CarriedTrig {
                theta,
                sin,
                cos,
                age,
            }
        } else {
            Self::of(theta)
        }
    }

    /// Whether they are the sine and cosine of `theta` (the angle they were carried for, bit for
    /// bit: an angle set since takes its own).
    pub fn belongs_to(&self, theta: f64) -> bool {
        self.theta.to_bits() == theta.to_bits()
    }

    /// [`CarriedTrig::TOLERANCE`] at the angle `theta`.
    pub fn tolerance(theta: f64) -> f64 {
        Self::TOLERANCE * theta.abs().max(1.0)
    }

    /// Why these cannot be a valid state's for a carrier that takes them from the angle after
    /// `max_additions`: not finite, not their angle's sine and cosine to
    /// [`CarriedTrig::tolerance`], off the unit circle by more than
    /// [`CarriedTrig::NORM_TOLERANCE`], or that old. Checked whether or not they belong to the
    /// carrier's angle now: that angle may come back bit for bit.
    pub fn invalid(&self, max_additions: u32) -> Option<String> {
        let (sin, cos) = self.theta.sin_cos();
        let off = (self.sin - sin).abs().max((self.cos - cos).abs());
        let tolerance = Self::tolerance(self.theta);
        // (`f64::max` drops a NaN: the values' finiteness is checked on its own.)
        let finite = [self.theta, self.sin, self.cos]
            .iter()
            .all(|x| x.is_finite());
        if !finite || off > tolerance {
            return Some(format!(
                "the carried (sin, cos) = ({}, {}) of the joint angle {} are {off:e} from its \
                 sine and cosine (at most {tolerance:e})",
                self.sin, self.cos, self.theta,
            ));
        }
        let norm = (self.sin * self.sin + self.cos * self.cos - 1.0).abs();
        if norm > Self::NORM_TOLERANCE {
            return Some(format!(
                "the carried (sin, cos) = ({}, {}) of the joint angle {} are {norm:e} off the \
                 unit circle (at most {:e})",
                self.sin,
                self.cos,
                self.theta,
                Self::NORM_TOLERANCE
            ));
        }
        (self.age >= max_additions).then(|| {
            format!(
                "the carried (sin, cos) of the joint angle {} are {} angle additions old (at \
                 most {})",
                self.theta,
                self.age,
                max_additions.saturating_sub(1)
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::CarriedTrig;

    /// The pair is kept while younger than the limit and taken from the angle at it; it belongs
    /// only to its angle bit for bit; a wrong, non-finite or too old pair is refused.
    #[test]
    fn a_carried_pair_is_kept_refreshed_and_validated() {
        let theta = 2.5_f64;
        let advanced = (theta.sin() + 1e-15, theta.cos() - 1e-15);
        let kept = CarriedTrig::after_additions(theta, advanced, 15, 16);
        assert_eq!((kept.sin, kept.cos, kept.age), (advanced.0, advanced.1, 15));
        assert_eq!(
            CarriedTrig::after_additions(theta, advanced, 16, 16),
            CarriedTrig::of(theta)
        );
        assert!(kept.belongs_to(theta));
        assert!(!kept.belongs_to(theta + f64::EPSILON * theta));
        assert!(!CarriedTrig::of(0.0).belongs_to(-0.0));
        assert_eq!(kept.invalid(16), None);
        let too_old = CarriedTrig { age: 16, ..kept };
        assert!(too_old
            .invalid(16)
            .unwrap()
            .contains("16 angle additions old"));
        for bad in [
            CarriedTrig {
                sin: kept.sin + 2e-12 * theta,
                ..kept
            },
            CarriedTrig {
                cos: f64::NAN,
                ..kept
            },
            CarriedTrig {
                theta: f64::INFINITY,
                ..kept
            },
        ] {
            assert!(bad.invalid(16).is_some(), "{bad:?}");
        }
        // The tolerance grows with the angle (1e-12 per radian above 1) along the unit circle,
        // not off it.
        let far = CarriedTrig::of(1000.0);
        let (s, c) = (1000.0 + 5e-10_f64).sin_cos();
        let along = CarriedTrig {
            sin: s,
            cos: c,
            ..far
        };
        assert_eq!(along.invalid(16), None);
        let off = CarriedTrig {
            sin: far.sin + 5e-10,
            ..far
        };
        assert!(
            off.invalid(16).unwrap().contains("off the unit circle"),
            "{off:?}"
        );
    }
}
