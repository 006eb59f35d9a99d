//! What `harpoon-bench fit` writes: `fit.json` (the estimates), `model.toml` (the fitted
//! model as system-file start values: the controller's `model_*` and the plant's), and the
//! figures of measured against replayed attitude with the nominal and the fitted model, and
//! `report.html` (the page of all three).

use super::tune::{start_toml, Tuning};
use super::{changed_parameters, replay, FitResult, Flight, DELAY};
use crate::error::{Error, Result};
use crate::figures::{Colour, Figure, Series, Style};
use harpoon_dynamics::{PlantParams, So3};
use std::fmt::Write as _;
use std::path::Path;

/// `fit.json`: the result, and the controller's tuning if one was made.
pub fn fit_json(result: &FitResult, tuning: Option<&Tuning>) -> serde_json::Value {
    serde_json::json!({
        "tuning": tuning,
        "parameters": result.parameters,
        "correlation": result.correlation,
        "free": result.parameters.iter().filter(|e| !e.fixed).map(|e| &e.name).collect::<Vec<_>>(),
        "fixed": result.parameters.iter().filter(|e| e.fixed).map(|e| &e.name).collect::<Vec<_>>(),
        "residual_rms_deg": result.residual_rms_deg,
        "nominal_rms_deg": result.nominal_rms_deg,
        "theta_rms_deg": result.theta_rms_deg,
        "samples": {"poses": result.samples[0], "joint_angles": result.samples[1]},
        "iterations": result.iterations,
        "flights": result.flights,
    })
}

/// `model.toml`: start values for a system file, the controller's nominal model set to the
/// fitted robot (with a tuning, the tuned controller's whole block) and (commented) the same
/// values for a simulated plant.
pub fn model_toml(result: &FitResult, tuning: Option<&Tuning>, nominal: &PlantParams) -> String {
    let changed = changed_parameters(&result.plant, nominal);
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# The model fitted by `harpoon-bench fit` to {}.\n# Free: {}; the other parameters are the nominal ones.\n",
        result.flights.join(", "),
        result
            .parameters
            .iter()
            .filter(|e| !e.fixed)
            .map(|e| e.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    match tuning {
        Some(tuning) => {
            let _ = writeln!(
                t,
                "# For the controller: under its [[unit]] (run --start-file controller=model.toml)."
            );
            t.push_str(&start_toml(tuning));
        }
        None => {
            let _ = writeln!(
                t,
                "# For the controller: under its [[unit]] (run --start-file controller=model.toml),\n\
                 # its model of the robot.\n[unit.start]"
            );
            for (name, v) in &changed {
                let _ = writeln!(t, "model_{name} = {v:e}");
            }
        }
    }
    let _ = writeln!(
        t,
        "\n# For a simulated robot like the one flown: under the plant's [[unit]].\n# [unit.start]"
    );
    for (name, v) in &changed {
        let _ = writeln!(t, "# {name} = {v:e}");
    }
    if let Some(d) = result.get(DELAY).filter(|e| !e.fixed) {
        let _ = writeln!(
            t,
            "\n# Command-to-motion delay: {:.3} ms (95 % interval [{:.3}, {:.3}]).",
            d.estimate, d.ci95[0], d.ci95[1]
        );
    }
    t
}

/// Angles in degrees made continuous: each sample moved by whole turns to within 180 deg of
/// the one before (a flip passes +-180 deg, where `atan2` jumps).
fn unwrapped(samples: impl Iterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (t, a) in samples {
        let a = match out.last() {
            Some(&(_, prev)) => a - 360.0 * ((a - prev) / 360.0).round(),
            None => a,
        };
        out.push((t, a));
    }
    out
}

/// Per flight, the measured planar pitch against its replay with the nominal and the fitted
/// model (deg).
pub fn figures(result: &FitResult, flights: &[Flight], nominal: &PlantParams) -> Vec<Figure> {
    let pitch = |r: &nalgebra::Matrix3<f64>| r[(0, 2)].atan2(r[(2, 2)]).to_degrees();
    let mut out = Vec::new();
    for (k, f) in flights.iter().enumerate() {
        let mut fig = Figure::new(
            &format!("fit_flight{}", k + 1),
            &format!("Flight {}: measured and replayed attitude", k + 1),
            "time (s)",
            "pitch (deg)",
        );
        fig.caption = format!(
            "{}: the measured longitudinal angle atan2(R13, R33) and the logged commands replayed on the nominal model and on the fitted one (residual RMS {:.3} deg after the fit, {:.3} deg before, over all flights).",
            f.label, result.residual_rms_deg, result.nominal_rms_deg
        );
        fig.series.push(Series::new(
            "measured",
            unwrapped(f.poses.iter().map(|(t, r)| (*t, pitch(r)))),
            Colour::Palette(0),
            Style::Line,
        ));
        let r0 = result
            .releases
            .get(k)
            .copied()
            .unwrap_or_else(So3::identity);
        for (label, params, delay, colour, style) in [
            ("nominal model", nominal, 0.0, 1, Style::Dashed),
            ("fitted model", &result.plant, result.delay, 2, Style::Line),
        ] {
            if let Ok(sim) = replay(f, params, &r0, delay) {
                fig.series.push(Series::new(
                    label,
                    unwrapped(
                        f.poses
                            .iter()
                            .zip(&sim.attitudes)
                            .map(|((t, _), r)| (*t, pitch(r.matrix()))),
                    ),
                    Colour::Palette(colour),
                    style,
                ));
            }
        }
        out.push(fig);
    }
    out
}

/// `report.html`: the fit's page, its numbers from `json` (`fit.json`, as [`fit_json`] gives it:
/// `data-key`), the parameters and their correlations as tables, the figures, and `model.toml`.
pub fn report(
    result: &FitResult,
    json: &serde_json::Value,
    tuning: Option<&Tuning>,
    figures: &[Figure],
    model: &str,
) -> crate::report::Report {
    use crate::report::{number, PageFigure, Provenance, Report, SummaryRow, Table};
    let free: Vec<&super::Estimate> = result.parameters.iter().filter(|e| !e.fixed).collect();
    let count = |v: &serde_json::Value| v.as_u64().map(|n| n.to_string());
    let headline = format!(
        "{} free parameters fitted to {} flight{} ({} poses, {} joint angles): attitude residual \
         RMS {:.3} deg, against {:.3} deg with the nominal model.",
        free.len(),
        result.flights.len(),
        if result.flights.len() == 1 { "" } else { "s" },
        result.samples[0],
        result.samples[1],
        result.residual_rms_deg,
        result.nominal_rms_deg
    );
    let summary = [
        SummaryRow::of(
            json,
            "attitude residual RMS, fitted",
            "residual_rms_deg",
            number(1.0, 3, "deg"),
        ),
        SummaryRow::of(
            json,
            "attitude residual RMS, nominal",
            "nominal_rms_deg",
            number(1.0, 3, "deg"),
        ),
        SummaryRow::of(
            json,
            "joint-angle residual RMS, fitted",
            "theta_rms_deg",
            number(1.0, 3, "deg"),
        ),
        SummaryRow::of(json, "poses", "samples.poses", count),
        SummaryRow::of(json, "joint angles", "samples.joint_angles", count),
        SummaryRow::of(json, "optimiser iterations", "iterations", count),
    ];
    let value = |name: &str, v: f64| {
        if name == DELAY {
            format!("{v:.3} ms")
        } else {
            format!("{v:.4e}")
        }
    };
    let parameters = Table {
        id: "parameters".into(),
        heading: "Parameters".into(),
        note: "Free parameters with their standard errors and 95 % intervals (scale parameters \
               are fitted as ln(value / nominal), so their intervals are a ratio's); fixed ones \
               are held at the nominal model's values, except the principal moments of a body with \
               free ones, which scale with them (the body's shape held)."
            .into(),
        headers: [
            "parameter",
            "estimate",
            "standard error",
            "95 % interval",
            "nominal",
            "estimate / nominal",
            "status",
        ]
        .map(String::from)
        .to_vec(),
        rows: result
            .parameters
            .iter()
            .map(|e| {
                let ratio = if e.nominal != 0.0 {
                    format!("{:.4}", e.estimate / e.nominal)
                } else {
                    "n/a".into()
                };
                let cells = if e.fixed {
                    vec![
                        e.name.clone(),
                        value(&e.name, e.estimate),
                        String::new(),
                        String::new(),
                        value(&e.name, e.nominal),
                        ratio,
                        if e.estimate == e.nominal {
                            "fixed"
                        } else {
                            "scaled with its body"
                        }
                        .into(),
                    ]
                } else {
                    vec![
                        e.name.clone(),
                        value(&e.name, e.estimate),
                        value(&e.name, e.stderr),
                        format!(
                            "[{}, {}]",
                            value(&e.name, e.ci95[0]),
                            value(&e.name, e.ci95[1])
                        ),
                        value(&e.name, e.nominal),
                        ratio,
                        "free".into(),
                    ]
                };
                (cells, false)
            })
            .collect(),
        sortable: false,
    };
    let correlation = Table {
        id: "correlation".into(),
        heading: "Correlations of the free parameters".into(),
        note: "Near +-1: the flights tell the two apart poorly (fly another manoeuvre).".into(),
        headers: std::iter::once(String::new())
            .chain(free.iter().map(|e| e.name.clone()))
            .collect(),
        rows: free
            .iter()
            .zip(&result.correlation)
            .map(|(e, row)| {
                let cells = std::iter::once(e.name.clone())
                    .chain(row.iter().map(|c| format!("{c:+.3}")))
                    .collect();
                (cells, false)
            })
            .collect(),
        sortable: false,
    };
    let mut tables = vec![parameters, correlation];
    if let Some(t) = tuning {
        tables.push(tuning_table(t));
    }
    Report {
        title: "Calibration fit".into(),
        headline,
        summary_file: "fit.json".into(),
        summary: summary.into_iter().flatten().collect(),
        figures: figures.iter().map(PageFigure::from).collect(),
        tables,
        listings: vec![(
            "Fitted model (start values)".into(),
            "model.toml".into(),
            model.to_string(),
        )],
        system_file: None,
        provenance: Some(Provenance::now(Vec::new())),
    }
}

/// The tuned controller against the defaults, in the tuner's simulated flights.
fn tuning_table(t: &Tuning) -> crate::report::Table {
    let seconds = |x: f64| {
        if x.is_finite() {
            format!("{x:.3} s")
        } else {
            "n/a".into()
        }
    };
    let row = |label: &str, s: &super::tune::Stats| {
        (
            vec![
                label.to_string(),
                s.flights.to_string(),
                s.failures.to_string(),
                seconds(s.score_t_fire),
                seconds(s.worst_t_fire),
                seconds(s.median_t_fire),
                if s.worst_error.is_finite() {
                    format!("{:.2} deg", s.worst_error.to_degrees())
                } else {
                    "n/a".into()
                },
            ],
            s.failures > 0,
        )
    };
    let g = &t.gains;
    crate::report::Table {
        id: "tuning".into(),
        heading: "Controller tuned for the fitted robot".into(),
        note: format!(
            "Simulated flights of the fitted robot (and of it a few percent off) with the \
             flights' delay, noise and frame loss. Chosen: rho {}, K_R {:?}, K_omega {:.1}, \
             gov_theta_max {:.0} deg, servo_lead {}, fire_angle {:.1} deg, rate_gain {}, \
             loop_delay {}, command_delay {} ms ({} candidates, {:.1} s; the earliest fire time \
             that {:.0} % of the flights meet, with none failing, wins). A failure did not fire, \
             fired beyond the error limit or broke a governor constraint.",
            g.rho,
            g.k_r,
            g.k_omega,
            g.gov_theta_max.to_degrees(),
            g.servo_lead,
            g.fire_angle.to_degrees(),
            g.rate_gain,
            g.loop_delay,
            g.command_delay * 1e3,
            t.candidates,
            t.elapsed.as_secs_f64(),
            t.quantile * 1e2
        ),
        headers: [
            "controller",
            "flights",
            "failures",
            "fire by (score)",
            "latest fire",
            "median fire",
            "worst error at fire",
        ]
        .map(String::from)
        .to_vec(),
        rows: vec![
            row("tuned, fitted model", &t.tuned),
            row("defaults, nominal model", &t.defaults),
            row("default gains, fitted model", &t.default_gains),
        ],
        sortable: false,
    }
}

/// Writes `fit.json`, `model.toml`, `figures/` and `report.html` into `out` (created); the
/// files appear only once the fit has succeeded, each written whole (temporary file, then
/// rename).
pub fn write(
    out: &Path,
    result: &FitResult,
    tuning: Option<&Tuning>,
    flights: &[Flight],
    nominal: &PlantParams,
) -> Result<()> {
    let figures_dir = out.join("figures");
    std::fs::create_dir_all(&figures_dir).map_err(|e| Error::output(&figures_dir, e))?;
    let put = |name: &str, text: &str| -> Result<()> {
        let path = out.join(name);
        let tmp = out.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, text).map_err(|e| Error::output(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| Error::output(&path, e))
    };
    let json = fit_json(result, tuning);
    let text = serde_json::to_string_pretty(&json).map_err(|e| Error::Output {
        path: out.join("fit.json"),
        detail: e.to_string(),
    })?;
    put("fit.json", &text)?;
    let model = model_toml(result, tuning, nominal);
    put("model.toml", &model)?;
    let figures = figures(result, flights, nominal);
    for f in &figures {
        f.render(&figures_dir)?;
    }
    put(
        "report.html",
        &report(result, &json, tuning, &figures, &model).html(),
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn unwrapped_angles_cross_180_deg_continuously() {
        let a = [0.0, 170.0, -175.0, -170.0, 175.0, 10.0];
        let u = super::unwrapped(a.iter().enumerate().map(|(i, &x)| (i as f64, x)));
        let got: Vec<f64> = u.iter().map(|p| p.1).collect();
        assert_eq!(got, [0.0, 170.0, 185.0, 190.0, 175.0, 10.0]);
    }
}
