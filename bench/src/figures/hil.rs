//! A HIL session's timing figures, from its session log (`hil/PROTOCOL.md`, section 4): the loop
//! period's distribution, the frame-to-command latency and the mocap age over HIL time, with the
//! motion-capture dropouts shaded and the abort instant marked.

use std::path::Path;

use super::{histogram, Colour, Figure, Legend, Marker, Series, Style};
use crate::error::{Error, Result};

/// The session log lines the figures read.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SessionLog {
    /// (receive clock s, HIL time s) of every fresh pose.
    pub fresh: Vec<(f64, Option<f64>)>,
    /// (receive clock s, HIL time s) of every held slot (`lost_frames = "hold"`: the last
    /// fresh pose handed on again at a lost frame's instant).
    pub held: Vec<(f64, Option<f64>)>,
    /// (receive clock s, HIL time s) of every command sent.
    pub commands: Vec<(f64, Option<f64>)>,
    /// (HIL time s, reason) of an abort.
    pub abort: Option<(Option<f64>, String)>,
}

impl SessionLog {
    /// Reads a session log.
    pub fn read(path: &Path) -> Result<SessionLog> {
        let bad = |detail: String| Error::BadResults {
            path: path.to_path_buf(),
            detail,
        };
        let mut r = csv::ReaderBuilder::new()
            .flexible(true)
            .from_path(path)
            .map_err(|e| bad(e.to_string()))?;
        let headers = r.headers().map_err(|e| bad(e.to_string()))?.clone();
        let col = |name: &str| {
            headers.iter().position(|h| h == name).ok_or_else(|| {
                bad(format!(
                    "not a session log: no column '{name}' (header: {})",
                    headers.iter().collect::<Vec<_>>().join(",")
                ))
            })
        };
        let (t_s, dir, channel, kind, result, t_hil) = (
            col("t_s")?,
            col("dir")?,
            col("channel")?,
            col("kind")?,
            col("result")?,
            col("t_hil_s")?,
        );
        let mut log = SessionLog::default();
        for rec in r.records() {
            let rec = rec.map_err(|e| bad(e.to_string()))?;
            let f = |i: usize| rec.get(i).unwrap_or("");
            let Ok(t) = f(t_s).parse::<f64>() else {
                continue;
            };
            let th = f(t_hil).parse::<f64>().ok();
            match (f(dir), f(channel), f(kind), f(result)) {
                ("in", "mocap", "frame", "fresh") => log.fresh.push((t, th)),
                ("event", "session", "held", _) => log.held.push((t, th)),
                ("out", "link", "command", _) => log.commands.push((t, th)),
                ("event", _, "abort", reason) if log.abort.is_none() => {
                    log.abort = Some((th, reason.to_string()));
                }
                _ => {}
            }
        }
        Ok(log)
    }

    /// Intervals between consecutive commands after the release (s).
    pub fn periods(&self) -> Vec<f64> {
        let t: Vec<f64> = self
            .commands
            .iter()
            .filter(|c| c.1.is_some())
            .map(|c| c.0)
            .collect();
        t.windows(2).map(|w| w[1] - w[0]).collect()
    }

    /// (HIL time, s from the last fresh pose's arrival, or from the last held slot when that
    /// came later, to the command) for every command after the release.
    pub fn latencies(&self) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        let (mut k, mut j) = (0, 0);
        for &(t, th) in &self.commands {
            while k < self.fresh.len() && self.fresh[k].0 <= t {
                k += 1;
            }
            while j < self.held.len() && self.held[j].0 <= t {
                j += 1;
            }
            let fresh = k.checked_sub(1).map(|k| self.fresh[k].0);
            let held = j.checked_sub(1).map(|j| self.held[j].0);
            if let (Some(th), Some(from)) = (th, fresh) {
                out.push((th, t - held.map_or(from, |h| h.max(from))));
            }
        }
        out
    }

    /// Mocap dropouts after the release: HIL-time intervals between fresh poses longer than
    /// 1.5 frame periods (`period` s), and the one from the last fresh pose to an abort.
    pub fn dropouts(&self, period: f64) -> Vec<(f64, f64)> {
        let t: Vec<f64> = self.fresh.iter().filter_map(|f| f.1).collect();
        let mut d: Vec<(f64, f64)> = t
            .windows(2)
            .filter(|w| w[1] - w[0] > 1.5 * period)
            .map(|w| (w[0], w[1]))
            .collect();
        if let (Some(&last), Some((Some(abort), _))) = (t.last(), &self.abort) {
            if abort - last > 1.5 * period {
                d.push((last, *abort));
            }
        }
        d
    }
}

/// The timing figures of a session with mocap frame period `period` (s); `mocap_age` is the
/// HIL unit's recorded `mocap_age` output as (HIL time, s), if recorded.
pub fn figures(log: &SessionLog, period: f64, mocap_age: Option<Vec<(f64, f64)>>) -> Vec<Figure> {
    let dropouts = log.dropouts(period);
    let marks = |f: &mut Figure| {
        for (i, &(a, b)) in dropouts.iter().enumerate() {
            f.markers.push(Marker::Span {
                from: a,
                to: b,
                label: if i == 0 {
                    "mocap dropout".into()
                } else {
                    String::new()
                },
                colour: Colour::Palette(1),
            });
        }
        if let Some((Some(t), reason)) = &log.abort {
            f.markers.push(Marker::VLine {
                x: *t,
                label: format!("abort: {reason}"),
                colour: Colour::Palette(1),
            });
        }
    };

    let mut jitter = Figure::new(
        "hil_period",
        "HIL loop period",
        "loop period (ms)",
        "commands",
    );
    jitter.caption = format!(
        "Distribution of the intervals between consecutive commands sent to the robot after the release; the motion capture's frame period ({:.1} ms) is marked.",
        period * 1e3
    );
    let periods: Vec<f64> = log.periods().iter().map(|p| p * 1e3).collect();
    let (bars, w) = histogram(&periods, 40);
    jitter.series.push(Series::new(
        format!("{} intervals", periods.len()),
        bars,
        Colour::Palette(0),
        Style::Bars(w),
    ));
    jitter.markers.push(Marker::VLine {
        x: period * 1e3,
        label: format!("frame period {:.1} ms", period * 1e3),
        colour: Colour::Guide,
    });

    let mut latency = Figure::new(
        "hil_latency",
        "Frame-to-command latency",
        "HIL time (s)",
        "latency (us, log scale)",
    );
    latency.caption = "For every command: the time from the arrival of the pose it was computed from (at a held slot, from the instant the slot was held) to its sending, on the host's clock.".into();
    latency.y_log = true;
    latency.legend = Legend::UpperLeft;
    let lat: Vec<(f64, f64)> = log
        .latencies()
        .into_iter()
        .map(|(t, l)| (t, l * 1e6))
        .collect();
    latency.series.push(Series::new(
        "command",
        lat,
        Colour::Palette(0),
        Style::Points,
    ));
    marks(&mut latency);

    let mut age = Figure::new(
        "hil_mocap_age",
        "Motion-capture age",
        "HIL time (s)",
        "age of the pose (ms)",
    );
    age.caption = "The age of the pose the loop holds (the HIL unit's mocap_age output) at every communication point; dropouts shaded, the abort marked.".into();
    age.legend = Legend::UpperLeft;
    if let Some(a) = mocap_age {
        let pts = a.into_iter().map(|(t, x)| (t, x * 1e3)).collect();
        age.series.push(Series::new(
            "mocap_age",
            pts,
            Colour::Palette(2),
            Style::Line,
        ));
    }
    marks(&mut age);

    [jitter, latency, age]
        .into_iter()
        .filter(Figure::has_data)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log() -> SessionLog {
        // Fresh poses every 5 ms with a 20 ms gap; a command 0.1 ms after each.
        let mut fresh = Vec::new();
        let mut commands = Vec::new();
        for i in 0..20 {
            if (8..11).contains(&i) {
                continue;
            }
            let t = 1.0 + i as f64 * 0.005;
            fresh.push((t, Some(i as f64 * 0.005)));
            commands.push((t + 1e-4, Some(i as f64 * 0.005)));
        }
        SessionLog {
            fresh,
            held: Vec::new(),
            commands,
            abort: Some((Some(0.09), "operator stop".into())),
        }
    }

    #[test]
    fn latencies_and_dropouts_from_the_log() {
        let l = log();
        assert!(l.latencies().iter().all(|&(_, x)| (x - 1e-4).abs() < 1e-9));
        let d = l.dropouts(0.005);
        assert_eq!(
            d.len(),
            1,
            "the abort 0.09 s comes 5 ms after the last pose: no dropout"
        );
        assert!(
            (d[0].0 - 0.035).abs() < 1e-12 && (d[0].1 - 0.055).abs() < 1e-12,
            "{d:?}"
        );
        assert_eq!(l.periods().iter().filter(|&&p| p > 0.01).count(), 1);
    }

    #[test]
    fn a_command_at_a_held_slot_is_timed_from_the_slot() {
        // The gap's three frames held 2.5 ms after each was due, a command 0.1 ms later.
        let mut l = log();
        for i in 8..11 {
            let t = 1.0 + i as f64 * 0.005 + 0.0025;
            l.held.push((t, Some(i as f64 * 0.005)));
            l.commands.push((t + 1e-4, Some(i as f64 * 0.005 + 0.0025)));
        }
        l.commands.sort_by(|a, b| a.0.total_cmp(&b.0));
        let lat = l.latencies();
        assert_eq!(lat.len(), 20);
        assert!(lat.iter().all(|&(_, x)| (x - 1e-4).abs() < 1e-9), "{lat:?}");
        // The frames were still lost: the gap stays shaded.
        assert_eq!(l.dropouts(0.005).len(), 1);
    }

    #[test]
    fn a_dropout_that_ends_in_an_abort_is_shaded_up_to_it() {
        let mut l = log();
        l.abort = Some((Some(0.2), "mocap lost".into()));
        let d = l.dropouts(0.005);
        assert_eq!(d.len(), 2);
        assert!((d[1].0 - 0.095).abs() < 1e-12 && d[1].1 == 0.2, "{d:?}");
    }

    #[test]
    fn figures_mark_the_dropout_and_the_abort() {
        let figs = figures(&log(), 0.005, Some(vec![(0.0, 0.001), (0.05, 0.02)]));
        assert_eq!(figs.len(), 3);
        let lat = &figs[1];
        assert!(lat.markers.iter().any(|m| matches!(m, Marker::Span { .. })));
        assert!(lat
            .markers
            .iter()
            .any(|m| matches!(m, Marker::VLine { label, .. } if label.contains("operator stop"))));
    }
}
