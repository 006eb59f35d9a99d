//! The perching flip's figures, from a run's recorded results (simulated or HIL), one run or
//! several overlaid ([`figures`]): attitude with the governor's reference and the goal, the
//! joint-rate command with its limits, the attitude error on a log axis with the fire threshold
//! and instant, the gear's flight to the ceiling (side view), and the invariants (angular momentum
//! drift, kinetic energy).

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use super::{unwrap_angle, Colour, Figure, Legend, Marker, Series, Style};
use crate::observer::{ColumnData, TimeSeriesRecorder};
use crate::system::FlipUnits;
use crate::unit::SimulationUnit;
use harpoon_interface::{controller, plant};

/// Variables the flip figures read, as `(role, variable)` (roles `plant` and `controller`: the
/// units of the system's `[flip]`), recorded in every flip run where the units have them (in
/// addition to the system file's `record`). Names from `harpoon_interface`.
pub const RECORDED: &[(&str, &str)] = &[
    ("plant", plant::ROLL),
    ("plant", plant::PITCH),
    ("plant", plant::YAW),
    ("plant", plant::PITCH_PLANAR),
    ("plant", plant::P[0]),
    ("plant", plant::P[2]),
    ("plant", plant::GEAR_P[0]),
    ("plant", plant::GEAR_P[2]),
    ("plant", plant::GEAR_FIRED),
    ("plant", plant::GEAR_HIT),
    ("plant", plant::L[0]),
    ("plant", plant::L[1]),
    ("plant", plant::L[2]),
    ("plant", plant::ENERGY),
    ("controller", controller::OMEGA_CMD[0]),
    ("controller", controller::OMEGA_CMD[1]),
    ("controller", controller::OMEGA_CMD[2]),
    ("controller", controller::THETA_ERR),
    ("controller", controller::FIRE),
    ("controller", controller::REF_Q[0]),
    ("controller", controller::REF_Q[1]),
    ("controller", controller::REF_Q[2]),
    ("controller", controller::REF_Q[3]),
];

/// A plant variable's column in a flip run's results (`plant.NAME`).
fn plant_col(name: &str) -> String {
    format!("plant.{name}")
}

/// A controller variable's column (`controller.NAME`).
fn controller_col(name: &str) -> String {
    format!("controller.{name}")
}

/// The parameters the flip figures draw as guides (read from the units after a run; `None`
/// where a unit has no such variable, e.g. an external robot's ceiling).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FlipParameters {
    /// Goal roll (rad).
    pub roll_d: Option<f64>,
    /// Goal pitch (rad).
    pub pitch_d: Option<f64>,
    /// Goal yaw (rad).
    pub yaw_d: Option<f64>,
    /// Joint-rate limit (rad/s).
    pub omega_max: Option<f64>,
    /// The governor's bound on the predicted command, as a fraction of `omega_max`.
    pub gov_rate_margin: Option<f64>,
    /// Fire threshold on the attitude error (rad).
    pub fire_angle: Option<f64>,
    /// Ceiling height (m).
    pub ceiling_height: Option<f64>,
}

impl FlipParameters {
    /// Reads the parameters from the run's units in the flip's roles.
    pub fn read(units: &mut [Box<dyn SimulationUnit>], roles: &FlipUnits) -> Self {
        let mut get = |role: &str, var: &str| -> Option<f64> {
            let unit = roles.unit_of(role)?;
            let u = units.iter_mut().find(|u| u.name() == unit)?;
            let vr = u.variables().iter().find(|v| v.name == var)?.vr;
            let mut x = [0.0];
            u.get_real(&[vr], &mut x).ok()?;
            x[0].is_finite().then_some(x[0])
        };
        FlipParameters {
            roll_d: get("controller", controller::ROLL_D),
            pitch_d: get("controller", controller::PITCH_D),
            yaw_d: get("controller", controller::YAW_D),
            omega_max: get("controller", controller::OMEGA_MAX),
            gov_rate_margin: get("controller", controller::GOV_RATE_MARGIN),
            fire_angle: get("controller", controller::FIRE_ANGLE),
            ceiling_height: get("plant", plant::CEILING_HEIGHT),
        }
    }

    /// Whether the goal leaves the sagittal plane (roll or yaw): then roll, pitch and yaw are
    /// drawn (ZYX), else the planar pitch over its full range.
    pub fn three_d(&self) -> bool {
        self.roll_d.unwrap_or(0.0).abs() > 1e-9 || self.yaw_d.unwrap_or(0.0).abs() > 1e-9
    }
}

/// One run's data for the flip figures.
#[derive(Debug, Clone, Default)]
pub struct FlipRun {
    /// Legend text of this run (compare), e.g. its directory name.
    pub label: String,
    /// Sample times (s).
    pub time: Vec<f64>,
    /// Numeric columns by role and variable (`plant.pitch_planar`, `controller.theta_err`).
    pub columns: HashMap<String, Vec<f64>>,
    /// Guides.
    pub params: FlipParameters,
    /// `summary.json`.
    pub summary: serde_json::Value,
}

impl FlipRun {
    /// From a run's recorder (its retained samples); the columns of the units in `roles` go
    /// under their role's name.
    pub fn from_recorder(
        label: &str,
        rec: &TimeSeriesRecorder,
        roles: &FlipUnits,
        params: FlipParameters,
        summary: serde_json::Value,
    ) -> Self {
        let columns = rec
            .columns
            .iter()
            .filter_map(|c| match &c.data {
                ColumnData::Numeric(v) => Some((roles.role_of(&c.name)?, v.clone())),
                ColumnData::Text(_) => None,
            })
            .collect();
        FlipRun {
            label: label.into(),
            time: rec.time.clone(),
            columns,
            params,
            summary,
        }
    }

    fn col(&self, name: &str) -> Option<&[f64]> {
        self.columns
            .get(name)
            .map(Vec::as_slice)
            .filter(|v| v.len() == self.time.len() && v.iter().any(|x| x.is_finite()))
    }

    /// (t, k * y) for a column.
    fn series(&self, name: &str, k: f64) -> Option<Vec<(f64, f64)>> {
        self.col(name)
            .map(|v| self.time.iter().zip(v).map(|(&t, &y)| (t, k * y)).collect())
    }

    fn summary_f64(&self, key: &str) -> Option<f64> {
        self.summary.get(key).and_then(serde_json::Value::as_f64)
    }

    /// The governor's reference attitude (ZYX roll, pitch, yaw and planar pitch), per sample.
    fn reference(&self) -> Option<[Vec<f64>; 4]> {
        let q: Vec<&[f64]> = controller::REF_Q
            .iter()
            .map(|n| self.col(&controller_col(n)))
            .collect::<Option<_>>()?;
        let mut out: [Vec<f64>; 4] = Default::default();
        for (((&w, &x), &y), &z) in q[0].iter().zip(q[1]).zip(q[2]).zip(q[3]) {
            let a = euler_of_quaternion([w, x, y, z]);
            for (o, x) in out.iter_mut().zip(a) {
                o.push(x);
            }
        }
        Some(out)
    }
}

/// ZYX roll, pitch, yaw and the planar pitch `atan2(R13, R33)` of a unit quaternion (w, x, y,
/// z); NaN for a zero quaternion.
pub fn euler_of_quaternion(q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if n.is_nan() || n <= 0.0 {
        return [f64::NAN; 4];
    }
    let [w, x, y, z] = q.map(|c| c / n);
    let r11 = 1.0 - 2.0 * (y * y + z * z);
    let r13 = 2.0 * (x * z + w * y);
    let r21 = 2.0 * (x * y + w * z);
    let r31 = 2.0 * (x * z - w * y);
    let r32 = 2.0 * (y * z + w * x);
    let r33 = 1.0 - 2.0 * (x * x + y * y);
    [
        r32.atan2(r33),
        (-r31).clamp(-1.0, 1.0).asin(),
        r21.atan2(r11),
        r13.atan2(r33),
    ]
}

/// The flip figures of one run, or of several overlaid (one colour per run).
pub fn figures(runs: &[FlipRun]) -> Vec<Figure> {
    let Some(first) = runs.first() else {
        return Vec::new();
    };
    [
        attitude(runs, first),
        command(runs, first),
        error(runs, first),
        gear(runs, first),
        momentum(runs),
        energy(runs),
    ]
    .into_iter()
    .filter(Figure::has_data)
    .collect()
}

/// A run's legend prefix: empty for a single run.
fn prefix(runs: &[FlipRun], r: &FlipRun, what: &str) -> String {
    if runs.len() == 1 {
        what.to_string()
    } else if what.is_empty() {
        r.label.clone()
    } else {
        format!("{}: {what}", r.label)
    }
}

fn fire_markers(runs: &[FlipRun], f: &mut Figure) {
    for (i, r) in runs.iter().enumerate() {
        if let Some(t) = r.summary_f64("t_fire") {
            let colour = if runs.len() == 1 {
                Colour::Guide
            } else {
                Colour::Palette(i)
            };
            f.markers.push(Marker::VLine {
                x: t,
                label: prefix(runs, r, &format!("fire at {t:.3} s")),
                colour,
            });
        }
    }
}

fn attitude(runs: &[FlipRun], first: &FlipRun) -> Figure {
    let deg = 180.0 / std::f64::consts::PI;
    let three_d = first.params.three_d();
    let mut f = Figure::new(
        "attitude",
        if three_d {
            "Attitude: roll, pitch, yaw (ZYX) with the governor's reference"
        } else {
            "Attitude: pitch with the governor's reference"
        },
        "time (s)",
        "angle (deg)",
    );
    f.caption = if three_d {
        "Measured ZYX Euler angles (solid), the reference governor's attitude (dashed) and the goal (dotted)."
    } else {
        "Planar pitch atan2(R13, R33), unwrapped (solid); the reference governor's attitude (dashed) and the goal (dotted)."
    }
    .into();
    f.legend = if three_d {
        Legend::MiddleRight
    } else {
        Legend::LowerRight
    };
    // (label, measured column, reference index, goal)
    let angles: Vec<(&str, String, usize, Option<f64>)> = if three_d {
        vec![
            ("roll", plant_col(plant::ROLL), 0, first.params.roll_d),
            ("pitch", plant_col(plant::PITCH), 1, first.params.pitch_d),
            ("yaw", plant_col(plant::YAW), 2, first.params.yaw_d),
        ]
    } else {
        vec![(
            "pitch",
            plant_col(plant::PITCH_PLANAR),
            3,
            first.params.pitch_d,
        )]
    };
    for (ri, r) in runs.iter().enumerate() {
        let reference = r.reference();
        for (ai, (name, col, k, _)) in angles.iter().enumerate() {
            let (name, k) = (*name, *k);
            let colour = Colour::Palette(if runs.len() == 1 { ai } else { ri });
            let style = if runs.len() > 1 && three_d {
                [Style::Line, Style::Dashed, Style::Dotted][ai]
            } else {
                Style::Line
            };
            if let Some(v) = r.col(col) {
                let v = if three_d { v.to_vec() } else { unwrap_angle(v) };
                let pts = r.time.iter().zip(&v).map(|(&t, &y)| (t, y * deg)).collect();
                f.series
                    .push(Series::new(prefix(runs, r, name), pts, colour, style));
            }
            if let (Some(rf), false) = (&reference, runs.len() > 1 && three_d) {
                let v = if three_d {
                    rf[k].clone()
                } else {
                    unwrap_angle(&rf[k])
                };
                let pts = r.time.iter().zip(&v).map(|(&t, &y)| (t, y * deg)).collect();
                let what = format!("{name} reference");
                f.series.push(Series::new(
                    prefix(runs, r, &what),
                    pts,
                    colour,
                    Style::Dashed,
                ));
            }
        }
    }
    for (ai, &(name, _, _, goal)) in angles.iter().enumerate() {
        if let Some(g) = goal {
            let colour = if three_d && runs.len() == 1 {
                Colour::Palette(ai)
            } else {
                Colour::Guide
            };
            f.markers.push(Marker::HLine {
                y: g * deg,
                label: format!("goal {name} {:.0} deg", g * deg),
                colour,
            });
        }
    }
    fire_markers(runs, &mut f);
    f
}

fn command(runs: &[FlipRun], first: &FlipRun) -> Figure {
    let mut f = Figure::new(
        "command",
        "Joint-rate command",
        "time (s)",
        "joint-rate command (rad/s)",
    );
    f.caption = "The controller's joint-rate command to the servo, with the joint-rate limit omega_max and the governor's bound on its predicted command.".into();
    for (ri, r) in runs.iter().enumerate() {
        for (ci, c) in controller::OMEGA_CMD.iter().enumerate() {
            let name = controller_col(c);
            // A component that stays 0 (the planar flip's x and z) is left out.
            let Some(v) = r.col(&name).filter(|v| v.iter().any(|x| x.abs() > 1e-12)) else {
                continue;
            };
            let pts = r.time.iter().zip(v).map(|(&t, &y)| (t, y)).collect();
            let colour = Colour::Palette(if runs.len() == 1 { ci } else { ri });
            f.series
                .push(Series::new(prefix(runs, r, c), pts, colour, Style::Line));
        }
    }
    if let Some(w) = first.params.omega_max {
        for (s, label) in [
            (1.0, format!("limit ±omega_max = ±{w:.0} rad/s")),
            (-1.0, String::new()),
        ] {
            f.markers.push(Marker::HLine {
                y: s * w,
                label,
                colour: Colour::Guide,
            });
        }
        if let Some(m) = first.params.gov_rate_margin {
            for (s, label) in [
                (1.0, format!("governor bound ±{:.0} rad/s", m * w)),
                (-1.0, String::new()),
            ] {
                f.markers.push(Marker::HLine {
                    y: s * m * w,
                    label,
                    colour: Colour::Palette(4),
                });
            }
        }
    }
    fire_markers(runs, &mut f);
    f
}

fn error(runs: &[FlipRun], first: &FlipRun) -> Figure {
    let deg = 180.0 / std::f64::consts::PI;
    let mut f = Figure::new(
        "error",
        "Attitude error to the goal",
        "time (s)",
        "attitude error (deg, log scale)",
    );
    f.caption = "The angle between the measured and the goal attitude, on a log axis; the gear fires when it falls below the fire threshold (and the body rate is low enough).".into();
    f.y_log = true;
    for (ri, r) in runs.iter().enumerate() {
        if let Some(pts) = r.series(&controller_col(controller::THETA_ERR), deg) {
            f.series.push(Series::new(
                prefix(runs, r, "error"),
                pts,
                Colour::Palette(ri),
                Style::Line,
            ));
        }
        if let (Some(t), Some(e)) = (r.summary_f64("t_fire"), r.summary_f64("theta_err_at_fire")) {
            f.markers.push(Marker::Point {
                at: (t, e * deg),
                label: prefix(runs, r, &format!("fired: {:.2} deg at {t:.3} s", e * deg)),
                colour: Colour::Palette(if runs.len() == 1 { 1 } else { ri }),
            });
        }
    }
    if let Some(a) = first.params.fire_angle {
        f.markers.push(Marker::HLine {
            y: a * deg,
            label: format!("fire threshold {:.1} deg", a * deg),
            colour: Colour::Guide,
        });
    }
    f
}

fn gear(runs: &[FlipRun], first: &FlipRun) -> Figure {
    let mut f = Figure::new(
        "gear",
        "The gear's flight to the ceiling (side view)",
        "x (m)",
        "z (m)",
    );
    f.caption = "Side view in the world frame (z up): the body's centre of mass falling, the gear's path from the fire to the ceiling, and the hit point with its angle to the ceiling's normal.".into();
    f.equal_axes = true;
    f.legend = Legend::LowerRight;
    for (ri, r) in runs.iter().enumerate() {
        let (body_c, gear_c) = if runs.len() == 1 {
            (Colour::Palette(0), Colour::Palette(1))
        } else {
            (Colour::Palette(ri), Colour::Palette(ri))
        };
        let fired = r.col(&plant_col(plant::GEAR_FIRED));
        let hit = r.col(&plant_col(plant::GEAR_HIT));
        let hit_at = hit.and_then(|h| h.iter().position(|&v| v > 0.5));
        if let (Some(x), Some(z)) = (
            r.col(&plant_col(plant::P[0])),
            r.col(&plant_col(plant::P[2])),
        ) {
            // The body until the gear hits (after that it only falls).
            let end = hit_at.map_or(x.len(), |i| i + 1);
            let pts = x[..end].iter().zip(z).map(|(&a, &b)| (a, b)).collect();
            f.series.push(Series::new(
                prefix(runs, r, "body"),
                pts,
                body_c,
                Style::Line,
            ));
        }
        if let (Some(x), Some(z), Some(fired)) = (
            r.col(&plant_col(plant::GEAR_P[0])),
            r.col(&plant_col(plant::GEAR_P[2])),
            fired,
        ) {
            let pts = (0..r.time.len())
                .filter(|&i| fired[i] > 0.5)
                .map(|i| (x[i], z[i]))
                .collect();
            f.series.push(Series::new(
                prefix(runs, r, "gear"),
                pts,
                gear_c,
                Style::Dashed,
            ));
            if let Some(i) = hit_at {
                let angle = r
                    .summary_f64("gear_hit_angle")
                    .map(|a| format!(", {:.1} deg from the normal", a.to_degrees()))
                    .unwrap_or_default();
                f.markers.push(Marker::Point {
                    at: (x[i], z[i]),
                    label: prefix(
                        runs,
                        r,
                        &format!(
                            "hit at {:.3} s{angle}",
                            r.summary_f64("t_hit").unwrap_or(r.time[i])
                        ),
                    ),
                    colour: gear_c,
                });
            }
        }
    }
    if let Some(c) = first.params.ceiling_height {
        f.markers.push(Marker::HLine {
            y: c,
            label: format!("ceiling z = {c:.2} m"),
            colour: Colour::Guide,
        });
    }
    f
}

fn momentum(runs: &[FlipRun]) -> Figure {
    let mut f = Figure::new(
        "momentum",
        "Angular momentum drift about the centre of mass",
        "time (s)",
        "|L(t) - L(0)| (N m s, log scale)",
    );
    f.caption = "The total angular momentum is an invariant of the flip (internal torques and uniform gravity): its drift is integrator and round-off error. Zero drift is not drawn on the log axis.".into();
    f.y_log = true;
    for (ri, r) in runs.iter().enumerate() {
        let (Some(x), Some(y), Some(z)) = (
            r.col(&plant_col(plant::L[0])),
            r.col(&plant_col(plant::L[1])),
            r.col(&plant_col(plant::L[2])),
        ) else {
            continue;
        };
        let pts = (0..r.time.len())
            .map(|i| {
                let d =
                    ((x[i] - x[0]).powi(2) + (y[i] - y[0]).powi(2) + (z[i] - z[0]).powi(2)).sqrt();
                (r.time[i], d)
            })
            .collect();
        f.series.push(Series::new(
            prefix(runs, r, "|L - L0|"),
            pts,
            Colour::Palette(ri),
            Style::Points,
        ));
    }
    let exact = f.series.iter().all(|s| s.points.iter().all(|p| p.1 == 0.0));
    if exact && !f.series.is_empty() {
        // Nothing to draw on a log axis: say so, on a linear axis at the round-off scale.
        f.y_log = false;
        f.y_label = "|L(t) - L(0)| (N m s)".into();
        f.y_range = Some((-1e-15, 1e-15));
        f.title.push_str(": exactly 0");
        f.caption = "The total angular momentum is an invariant of the flip (internal torques and uniform gravity). Here its drift is exactly 0 at every sample: the variational integrator conserves the discrete momentum, and the flip starts from zero momentum.".into();
    }
    f
}

fn energy(runs: &[FlipRun]) -> Figure {
    let mut f = Figure::new(
        "energy",
        "Attitude kinetic energy",
        "time (s)",
        "kinetic energy (mJ)",
    );
    f.caption = "The attitude kinetic energy T: the servo does work on the joint, so T rises as the bob swings and falls as it stops; it is conserved only while the motor torque is zero.".into();
    for (ri, r) in runs.iter().enumerate() {
        if let Some(pts) = r.series(&plant_col(plant::ENERGY), 1e3) {
            f.series.push(Series::new(
                prefix(runs, r, "T"),
                pts,
                Colour::Palette(ri),
                Style::Line,
            ));
        }
    }
    fire_markers(runs, &mut f);
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_angles_of_known_rotations() {
        let half = |a: f64| (0.5 * a).sin_cos();
        // Pitch 3 rad about y: ZYX pitch is folded into [-pi/2, pi/2], planar pitch is not.
        let (s, c) = half(3.0);
        let e = euler_of_quaternion([c, 0.0, s, 0.0]);
        assert!((e[3] - 3.0).abs() < 1e-12, "{e:?}");
        assert!((e[1] - (std::f64::consts::PI - 3.0)).abs() < 1e-12, "{e:?}");
        // Roll -20 deg about x.
        let (s, c) = half(-20f64.to_radians());
        let e = euler_of_quaternion([c, s, 0.0, 0.0]);
        assert!(
            (e[0] + 20f64.to_radians()).abs() < 1e-12 && e[1].abs() < 1e-12 && e[2].abs() < 1e-12
        );
        assert!(euler_of_quaternion([0.0; 4])[0].is_nan());
    }

    fn run(label: &str, t_fire: f64) -> FlipRun {
        let time: Vec<f64> = (0..100).map(|i| i as f64 * 0.01).collect();
        let mut columns = HashMap::new();
        let pitch: Vec<f64> = time
            .iter()
            .map(|t| (std::f64::consts::PI * t / 0.5).min(3.1))
            .collect();
        columns.insert(
            "plant.pitch_planar".into(),
            pitch.iter().map(|p| (p.sin()).atan2(p.cos())).collect(),
        );
        columns.insert(
            "controller.theta_err".into(),
            pitch.iter().map(|p| std::f64::consts::PI - p).collect(),
        );
        columns.insert(
            "controller.omega_cmd_y".into(),
            time.iter().map(|t| 100.0 * (10.0 * t).sin()).collect(),
        );
        columns.insert("controller.omega_cmd_x".into(), vec![0.0; 100]);
        FlipRun {
            label: label.into(),
            time,
            columns,
            params: FlipParameters {
                pitch_d: Some(std::f64::consts::PI),
                omega_max: Some(150.0),
                gov_rate_margin: Some(0.9),
                fire_angle: Some(3f64.to_radians()),
                ..FlipParameters::default()
            },
            summary: serde_json::json!({"t_fire": t_fire, "theta_err_at_fire": 0.04}),
        }
    }

    #[test]
    fn a_planar_flip_draws_unwrapped_pitch_its_limits_and_the_fire() {
        let figs = figures(&[run("a", 0.5)]);
        let names: Vec<&str> = figs.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(
            names,
            ["attitude", "command", "error"],
            "figures without data are left out"
        );
        let att = &figs[0];
        let pitch = &att.series[0].points;
        assert!(
            pitch.iter().all(|p| p.1 <= 180.0 && p.1 >= 0.0),
            "unwrapped, no -180 jump"
        );
        assert!(att
            .markers
            .iter()
            .any(|m| matches!(m, Marker::HLine { y, .. } if (y - 180.0).abs() < 1e-9)));
        assert!(att
            .markers
            .iter()
            .any(|m| matches!(m, Marker::VLine { x, .. } if (x - 0.5).abs() < 1e-12)));
        let cmd = &figs[1];
        assert_eq!(cmd.series.len(), 1, "the zero x component is left out");
        assert_eq!(cmd.y_label, "joint-rate command (rad/s)");
        assert!(cmd
            .markers
            .iter()
            .any(|m| matches!(m, Marker::HLine { y, .. } if *y == -150.0)));
        let err = &figs[2];
        assert!(err.y_log);
        assert!(err
            .markers
            .iter()
            .any(|m| matches!(m, Marker::HLine { y, .. } if (y - 3.0).abs() < 1e-9)));
    }

    #[test]
    fn overlaid_runs_get_one_colour_each_and_their_labels() {
        let figs = figures(&[run("sim", 0.2), run("hil", 0.25)]);
        let err = figs.iter().find(|f| f.name == "error").unwrap();
        let labels: Vec<&str> = err.series.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels, ["sim: error", "hil: error"]);
        assert_ne!(err.series[0].colour, err.series[1].colour);
    }
}
