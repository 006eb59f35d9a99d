//! What `harpoon-bench fit` writes: `fit.json` (the estimates), `model.toml` (the fitted
//! model as system-file start values: the controller's `model_*` and the plant's), and the
//! figures of measured against replayed attitude with the nominal and the fitted model.

use super::{replay, value_of, FitResult, Flight, DELAY, FITTABLE};
use crate::error::{Error, Result};
use crate::figures::{Colour, Figure, Series, Style};
use harpoon_dynamics::{PlantParams, So3};
use std::fmt::Write as _;
use std::path::Path;

/// `fit.json`: the result with the nominal model it started from.
pub fn fit_json(result: &FitResult) -> serde_json::Value {
    serde_json::json!({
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
/// fitted robot and (commented) the same values for a simulated plant.
pub fn model_toml(result: &FitResult, nominal: &PlantParams) -> String {
    let changed: Vec<(&str, f64)> = FITTABLE
        .iter()
        .filter_map(|name| {
            let v = value_of(&result.plant, name);
            (v != value_of(nominal, name)).then_some((*name, v))
        })
        .collect();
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
    let _ = writeln!(
        t,
        "# For the controller: under its [[unit]], its model of the robot.\n[unit.start]"
    );
    for (name, v) in &changed {
        let _ = writeln!(t, "model_{name} = {v:e}");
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
            f.poses.iter().map(|(t, r)| (*t, pitch(r))).collect(),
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
                    f.poses
                        .iter()
                        .zip(&sim.attitudes)
                        .map(|((t, _), r)| (*t, pitch(r.matrix())))
                        .collect(),
                    Colour::Palette(colour),
                    style,
                ));
            }
        }
        out.push(fig);
    }
    out
}

/// Writes `fit.json`, `model.toml` and `figures/` into `out` (created); the files appear only
/// once the fit has succeeded, each written whole (temporary file, then rename).
pub fn write(
    out: &Path,
    result: &FitResult,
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
    let json = serde_json::to_string_pretty(&fit_json(result)).map_err(|e| Error::Output {
        path: out.join("fit.json"),
        detail: e.to_string(),
    })?;
    put("fit.json", &json)?;
    put("model.toml", &model_toml(result, nominal))?;
    for f in figures(result, flights, nominal) {
        f.render(&figures_dir)?;
    }
    Ok(())
}
