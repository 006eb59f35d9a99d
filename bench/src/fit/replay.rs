//! One flight as a fit sees it ([`Flight`]: measured attitudes and joint angles with their
//! times, the commands sent with theirs) and its replay on the LGVI plant ([`replay`]): the
//! logged commands applied from their send time plus the delay, the plant sampled at every
//! measurement time.

use harpoon_dynamics::{Plant, PlantError, PlantParams, So3};
use nalgebra::{Matrix3, Vector3};

/// A measured flight, times in seconds since the release (HIL time, or simulation time).
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    /// Where the flight came from (a run directory).
    pub label: String,
    /// Measured body attitudes `(t, R_b)`, ascending in `t`.
    pub poses: Vec<(f64, Matrix3<f64>)>,
    /// Measured joint angles `(t, theta)` (the robot's status), ascending; may be empty.
    pub thetas: Vec<(f64, f64)>,
    /// Commands `(t, omega_cmd)` as sent, ascending: each holds until the next.
    pub commands: Vec<(f64, Vector3<f64>)>,
    /// The joint angle at the release (rad); NaN if not measured (the plant's nominal one).
    pub theta0: f64,
    /// The joint angles' times are the robot's own stamps put on the HIL axis by a clock
    /// offset estimated from the log (a HIL session): a fit refines that offset per flight.
    /// False when they are on the measurement axis already (a simulation's, or a log that
    /// has only receive times).
    pub theta_stamped: bool,
}

impl Flight {
    /// The last time any sample or command refers to.
    pub fn end(&self) -> f64 {
        let last = |v: Option<f64>| v.unwrap_or(0.0);
        last(self.poses.last().map(|p| p.0))
            .max(last(self.thetas.last().map(|p| p.0)))
            .max(last(self.commands.last().map(|p| p.0)))
    }
}

/// What the plant shows at the measurement times of a flight.
#[derive(Debug, Clone, PartialEq)]
pub struct Replayed {
    /// Attitude at each pose time.
    pub attitudes: Vec<So3>,
    /// Joint angle at each theta time.
    pub thetas: Vec<f64>,
}

/// Replays `flight` on a plant with `params`, released at attitude `r0` at rest with the
/// flight's joint angle: each command acts from its time plus `delay` (s) until the next's.
/// The plant is advanced to every command switch and every sample time exactly (the emulated
/// and the real robot apply a command when it arrives, not on a step grid).
pub fn replay(
    flight: &Flight,
    params: &PlantParams,
    r0: &So3,
    delay: f64,
) -> Result<Replayed, PlantError> {
    replay_shifted(flight, params, r0, delay, 0.0)
}

/// [`replay`] with the joint angles sampled `theta_shift` (s) after their logged times: a
/// correction of the clock offset that put the robot's stamps on the HIL axis.
pub fn replay_shifted(
    flight: &Flight,
    params: &PlantParams,
    r0: &So3,
    delay: f64,
    theta_shift: f64,
) -> Result<Replayed, PlantError> {
    let mut p = params.clone();
    let (roll, pitch, yaw) = r0.to_euler_zyx();
    (p.roll0, p.pitch0, p.yaw0) = (roll, pitch, yaw);
    if flight.theta0.is_finite() {
        p.theta0 = flight.theta0;
    }
    p.omega_b0 = [0.0; 3];
    p.theta_dot0 = 0.0;
    let mut plant = Plant::new(p)?;
    // Events: (time, kind, index): 0 command switch, 1 pose sample, 2 theta sample. At equal
    // times a switch comes first, as the command acts from its arrival.
    let mut events: Vec<(f64, u8, usize)> =
        Vec::with_capacity(flight.commands.len() + flight.poses.len() + flight.thetas.len());
    events.extend(
        flight
            .commands
            .iter()
            .enumerate()
            .map(|(i, c)| (c.0 + delay, 0, i)),
    );
    events.extend(flight.poses.iter().enumerate().map(|(i, s)| (s.0, 1, i)));
    events.extend(
        flight
            .thetas
            .iter()
            .enumerate()
            .map(|(i, s)| (s.0 + theta_shift, 2, i)),
    );
    events.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut out = Replayed {
        attitudes: vec![So3::identity(); flight.poses.len()],
        thetas: vec![0.0; flight.thetas.len()],
    };
    for (t, kind, i) in events {
        if t > plant.time() {
            plant.do_step(t - plant.time())?;
        }
        match kind {
            0 => plant.set_command(flight.commands[i].1),
            1 => out.attitudes[i] = *plant.r_body(),
            _ => out.thetas[i] = plant.theta(),
        }
    }
    Ok(out)
}
