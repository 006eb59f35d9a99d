//! Flights read back from run directories: a HIL session's `session.csv` (the poses as the
//! motion capture delivered them, the commands as sent, the joint angle of each status, all
//! on the HIL time axis) or, for a simulated run, its `results.csv` (the plant's attitude, the
//! command it applied over each step, its joint angle where recorded).

use super::Flight;
use crate::error::{Error, Result};
use harpoon_dynamics::So3;
use harpoon_interface::plant;
use nalgebra::{Matrix3, Vector3};
use std::path::Path;

fn bad(path: &Path, detail: impl Into<String>) -> Error {
    Error::BadResults {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

/// The flight of a run directory: `session.csv` if there is one (a HIL run), else
/// `results.csv` with `run.json`'s flip units.
pub fn read_flight(dir: &Path) -> Result<Flight> {
    let session = dir.join("session.csv");
    if session.is_file() {
        read_session_log(&session, &dir.display().to_string())
    } else {
        read_results(dir)
    }
}

fn field(fields: &csv::StringRecord, i: usize) -> Option<f64> {
    fields.get(i).and_then(|s| s.trim().parse().ok())
}

/// A HIL session log (hil/PROTOCOL.md section 4).
pub fn read_session_log(path: &Path, label: &str) -> Result<Flight> {
    let mut reader = csv::ReaderBuilder::new()
        .flexible(true)
        .from_path(path)
        .map_err(|e| bad(path, e.to_string()))?;
    let header = reader
        .headers()
        .map_err(|e| bad(path, e.to_string()))?
        .clone();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| bad(path, format!("no `{name}` column: not a HIL session log")))
    };
    let (dir_c, channel_c, kind_c, result_c, v0, t_hil) = (
        col("dir")?,
        col("channel")?,
        col("kind")?,
        col("result")?,
        col("v0")?,
        col("t_hil_s")?,
    );
    let mut flight = Flight {
        label: label.to_string(),
        poses: Vec::new(),
        thetas: Vec::new(),
        commands: Vec::new(),
        theta0: f64::NAN,
    };
    let mut theta_before = f64::NAN;
    for (line, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| bad(path, format!("line {}: {e}", line + 2)))?;
        let get = |i: usize| rec.get(i).unwrap_or("");
        let t = field(&rec, t_hil);
        let v = |k: usize| field(&rec, v0 + k);
        match (get(dir_c), get(channel_c), get(kind_c), get(result_c)) {
            ("in", "mocap", "frame", "fresh") => {
                let (Some(t), Some(w), Some(x), Some(y), Some(z)) = (t, v(3), v(4), v(5), v(6))
                else {
                    continue;
                };
                let r = So3::from_quaternion([w, x, y, z]).map_err(|e| {
                    bad(
                        path,
                        format!("line {}: pose is not a rotation: {e}", line + 2),
                    )
                })?;
                flight.poses.push((t, *r.matrix()));
            }
            // A stop frame stops the motor: the command is zero from then on.
            ("out", "link", "stop", _) => {
                if let Some(t) = t {
                    flight.commands.push((t, Vector3::zeros()));
                }
            }
            ("out", "link", "command", _) => {
                if let (Some(t), Some(x), Some(y), Some(z)) = (t, v(0), v(1), v(2)) {
                    flight.commands.push((t, Vector3::new(x, y, z)));
                }
            }
            ("in", "link", "status", "ok") => match (t, v(2)) {
                (Some(t), Some(theta)) => flight.thetas.push((t, theta)),
                (None, Some(theta)) => theta_before = theta,
                _ => {}
            },
            _ => {}
        }
    }
    flight.theta0 = if theta_before.is_finite() {
        theta_before
    } else {
        flight.thetas.first().map_or(0.0, |s| s.1)
    };
    // The release frame is HIL time 0; anything logged before it is not part of the flight.
    flight.poses.retain(|p| p.0 >= 0.0);
    flight.thetas.retain(|p| p.0 >= 0.0);
    Ok(flight)
}

/// A simulated run's `results.csv`, with the plant's unit from `run.json`.
pub fn read_results(dir: &Path) -> Result<Flight> {
    let path = dir.join("results.csv");
    if !path.is_file() {
        return Err(bad(
            dir,
            "neither session.csv nor results.csv: not a run directory of `harpoon-bench run`",
        ));
    }
    let plant_unit = std::fs::read_to_string(dir.join("run.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| {
            v.pointer("/flip_units/plant")
                .and_then(|p| p.as_str().map(str::to_string))
        })
        .unwrap_or_else(|| "plant".to_string());
    let mut reader = csv::Reader::from_path(&path).map_err(|e| bad(&path, e.to_string()))?;
    let header = reader
        .headers()
        .map_err(|e| bad(&path, e.to_string()))?
        .clone();
    let find = |name: &str| {
        let full = format!("{plant_unit}.{name}");
        header.iter().position(|h| h == full)
    };
    let need = |name: &str| {
        find(name).ok_or_else(|| {
            bad(
                &path,
                format!("no `{plant_unit}.{name}` column: record the plant's attitude and applied command (`record` in the system file)"),
            )
        })
    };
    let time = header
        .iter()
        .position(|h| h == "time")
        .ok_or_else(|| bad(&path, "no `time` column"))?;
    let r: Vec<usize> = plant::R.iter().map(|n| need(n)).collect::<Result<_>>()?;
    let cmd: Vec<usize> = plant::CMD_APPLIED
        .iter()
        .map(|n| need(n))
        .collect::<Result<_>>()?;
    let theta = find(plant::THETA);
    let mut flight = Flight {
        label: dir.display().to_string(),
        poses: Vec::new(),
        thetas: Vec::new(),
        commands: Vec::new(),
        theta0: 0.0,
    };
    let mut previous_t: Option<f64> = None;
    for (line, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| bad(&path, format!("line {}: {e}", line + 2)))?;
        let value = |i: usize| {
            field(&rec, i).ok_or_else(|| bad(&path, format!("line {}: not a number", line + 2)))
        };
        let t = value(time)?;
        let mut m = Matrix3::zeros();
        for (k, &c) in r.iter().enumerate() {
            m[(k / 3, k % 3)] = value(c)?;
        }
        flight.poses.push((t, m));
        // The command a row shows was held over the step that ends at it.
        if let Some(t0) = previous_t {
            flight.commands.push((
                t0,
                Vector3::new(value(cmd[0])?, value(cmd[1])?, value(cmd[2])?),
            ));
        }
        if let Some(c) = theta {
            let th = value(c)?;
            if previous_t.is_none() {
                flight.theta0 = th;
            }
            flight.thetas.push((t, th));
        }
        previous_t = Some(t);
    }
    Ok(flight)
}
