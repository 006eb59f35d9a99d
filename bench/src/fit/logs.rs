//! Flights read back from run directories: a HIL session's `session.csv` (the poses as the
//! motion capture delivered them, the commands as sent, the joint angle of each status, all
//! on the HIL time axis) or, for a simulated run, its `results.csv` (the plant's attitude, the
//! command it applied over each step, its joint angle where recorded).

use super::Flight;
use crate::error::{Error, Result};
use harpoon_dynamics::So3;
use harpoon_hil::session::{LostFrames, SessionConfig};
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
///
/// Times. A pose's is its frame's own (`t_hil_s`: the motion capture's clock, when the frame
/// was taken). Every other line's `t_hil_s` is the last pose's time plus the host's time since
/// that pose arrived, which is early by however late the pose arrived (a frame the server or
/// the host was slow to pass on: milliseconds on a busy machine), so the commands are timed
/// by the host's own clock `t_s` instead, put on the HIL axis by the typical (median) arrival
/// latency of the poses: a constant left in it is part of the fitted delay. A status reports
/// the joint as the robot read it when it sent the status, stamped by the robot's clock
/// (`v5`); the host reads the robot's socket only between mocap frames, so its receive time is
/// later by up to a frame period (5 ms at 200 Hz whenever a frame is lost). The stamp is used,
/// on the HIL axis by the robot clock's median offset from the receive times (robust to those
/// late reads; the latency of tens of µs left in it is refined by the fit,
/// [`Flight::theta_stamped`]). A log without the stamps (written before the session recorded
/// them) times the joint angles by their receive times.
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
    let t_host = header.iter().position(|h| h == "t_s");
    let mut flight = Flight {
        label: label.to_string(),
        poses: Vec::new(),
        thetas: Vec::new(),
        commands: Vec::new(),
        theta0: f64::NAN,
        theta_stamped: false,
    };
    // Host receive latencies of the poses (HIL time minus host time).
    let mut latencies = Vec::new();
    // Commands and statuses as logged: (HIL time, host time, ...); the HIL time is empty
    // before the release frame. A status's stamp (s) is NaN in logs without it.
    let mut commands: Vec<(f64, Option<f64>, Vector3<f64>)> = Vec::new();
    let mut statuses: Vec<(Option<f64>, Option<f64>, f64, f64)> = Vec::new();
    for (line, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| bad(path, format!("line {}: {e}", line + 2)))?;
        let get = |i: usize| rec.get(i).unwrap_or("");
        let t = field(&rec, t_hil);
        let host = t_host.and_then(|c| field(&rec, c));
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
                if let Some(h) = host {
                    latencies.push(t - h);
                }
            }
            // A stop frame stops the motor: the command is zero from then on.
            ("out", "link", "stop", _) => {
                if let Some(t) = t {
                    commands.push((t, host, Vector3::zeros()));
                }
            }
            ("out", "link", "command", _) => {
                if let (Some(t), Some(x), Some(y), Some(z)) = (t, v(0), v(1), v(2)) {
                    commands.push((t, host, Vector3::new(x, y, z)));
                }
            }
            ("in", "link", "status", "ok") => {
                if let Some(theta) = v(2) {
                    let stamp = v(5).map_or(f64::NAN, |us| 1e-6 * us);
                    statuses.push((t, host, stamp, theta));
                }
            }
            _ => {}
        }
    }
    // The host clock on the HIL axis (every pose has its host time, or none has).
    let host_offset =
        (latencies.len() == flight.poses.len() && !latencies.is_empty()).then(|| median(latencies));
    let on_hil = |t_hil: f64, host: Option<f64>| match (host_offset, host) {
        (Some(c), Some(h)) => h + c,
        _ => t_hil,
    };
    flight.commands = commands
        .iter()
        .map(|&(t, host, c)| (on_hil(t, host), c))
        .collect();
    flight.commands.sort_by(|a, b| a.0.total_cmp(&b.0));
    let received: Vec<(Option<f64>, f64, f64)> = statuses
        .iter()
        .map(|&(t, host, stamp, theta)| (t.map(|t| on_hil(t, host)), stamp, theta))
        .collect();
    let offsets: Vec<f64> = received
        .iter()
        .filter_map(|&(t, stamp, _)| t.map(|t| t - stamp))
        .collect();
    let stamped = !offsets.is_empty() && offsets.iter().all(|d| d.is_finite());
    let mut theta_before = f64::NAN;
    if stamped {
        let offset = median(offsets);
        flight.theta_stamped = true;
        for &(_, stamp, theta) in &received {
            if stamp.is_finite() {
                let t = stamp + offset;
                if t < 0.0 {
                    theta_before = theta;
                } else {
                    flight.thetas.push((t, theta));
                }
            }
        }
    } else {
        for &(t, _, theta) in &received {
            match t {
                Some(t) => flight.thetas.push((t, theta)),
                None => theta_before = theta,
            }
        }
    }
    flight.thetas.sort_by(|a, b| a.0.total_cmp(&b.0));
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

/// The median of `v` (not empty).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// How the HIL loop of a run met lost frames: `summary.json`'s `plant.lost_frames` and
/// `plant.hold_margin` (the session's settings); `None` for a run that does not record them (a
/// simulated run, or a HIL run from before they were reported). A `summary.json` that cannot
/// be read, or holds values no session uses, is an error naming the file.
pub fn read_lost_frame_handling(dir: &Path) -> Result<Option<(LostFrames, f64)>> {
    let path = dir.join("summary.json");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(None);
    };
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(&path, format!("not JSON: {e}")))?;
    let (Some(lost), Some(margin)) = (
        v.pointer("/plant/lost_frames"),
        v.pointer("/plant/hold_margin"),
    ) else {
        return Ok(None);
    };
    let lost_frames = lost
        .as_str()
        .and_then(|s| s.parse::<LostFrames>().ok())
        .ok_or_else(|| {
            bad(
                &path,
                format!("plant.lost_frames = {lost}: not \"hold\" or \"wait\""),
            )
        })?;
    let hold_margin = margin
        .as_f64()
        .filter(|m| SessionConfig::valid_hold_margin(*m))
        .ok_or_else(|| {
            bad(
                &path,
                format!("plant.hold_margin = {margin}: not in (0, 1)"),
            )
        })?;
    Ok(Some((lost_frames, hold_margin)))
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
        theta_stamped: false,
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

#[cfg(test)]
mod tests {
    use super::read_lost_frame_handling;
    use harpoon_hil::session::LostFrames;

    #[test]
    fn a_hil_runs_lost_frame_handling_is_read_from_its_summary() {
        let dir = tempfile::tempdir().unwrap();
        let write = |text: &str| std::fs::write(dir.path().join("summary.json"), text).unwrap();
        // No summary.json, or one without the settings (a simulated run): none.
        assert_eq!(read_lost_frame_handling(dir.path()).unwrap(), None);
        write(r#"{"fired": true, "plant": {}}"#);
        assert_eq!(read_lost_frame_handling(dir.path()).unwrap(), None);
        write(r#"{"plant": {"lost_frames": "hold", "hold_margin": 0.25}}"#);
        assert_eq!(
            read_lost_frame_handling(dir.path()).unwrap(),
            Some((LostFrames::Hold, 0.25))
        );
        write(r#"{"plant": {"lost_frames": "wait", "hold_margin": 0.5}}"#);
        assert_eq!(
            read_lost_frame_handling(dir.path()).unwrap(),
            Some((LostFrames::Wait, 0.5))
        );
        // Values no session uses, or no JSON: an error naming the file.
        for bad in [
            r#"{"plant": {"lost_frames": "skip", "hold_margin": 0.5}}"#,
            r#"{"plant": {"lost_frames": "hold", "hold_margin": 1.5}}"#,
            "{not json",
        ] {
            write(bad);
            let e = read_lost_frame_handling(dir.path())
                .unwrap_err()
                .to_string();
            assert!(e.contains("summary.json"), "{bad}: {e}");
        }
    }
}
