//! A sweep's figures: the distributions of the fire time, the attitude error at fire and the
//! gear's hit angle ([`histogram`], from the sweep's bounded [`Sketch`]es), and each of them
//! against every swept parameter ([`scatter`], of a bounded subset of the samples, the failures
//! marked).
//!
//! Memory does not grow with the number of samples: a histogram reads a sketch (its bins depend
//! on the range of the values, not on their number), and the scatter plots draw the at most
//! [`SCATTER_POINTS`] samples a [`SampleSubset`] keeps as the rows go by.

use super::{Colour, Figure, Legend, Marker, Series, Style};
use crate::sweep::{ColumnStats, Sketch, SplitMix64, SweptParameter};

/// The most samples a scatter plot draws.
pub const SCATTER_POINTS: usize = 5_000;

/// Seed of the subset's random choice (fixed: a sweep and its merged shards draw the same).
const SUBSET_SEED: u64 = 0x5EED_F16A_2026_0011;

/// One sample as the figures see it (`samples.csv`'s units: s, rad).
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Sample index.
    pub index: u64,
    /// The swept values, in the order of the parameters.
    pub values: Vec<f64>,
    /// Fire time (s), if it fired.
    pub t_fire: Option<f64>,
    /// Attitude error at fire (rad), if it fired.
    pub theta_err_at_fire: Option<f64>,
    /// Gear hit angle to the ceiling's normal (rad), if the gear hit.
    pub gear_hit_angle: Option<f64>,
    /// The controller fired the gear.
    pub fired: bool,
    /// The gear hit the ceiling.
    pub gear_hit: bool,
    /// The sample's run failed (an FMU or master error).
    pub run_failed: bool,
}

impl Sample {
    /// A failed sample: its run failed, it did not fire, or its gear missed.
    pub fn failed(&self) -> bool {
        self.run_failed || !self.fired || !self.gear_hit
    }
}

/// A uniform random sample (Algorithm R) of at most `capacity` of the samples offered.
#[derive(Debug, Clone)]
struct Reservoir {
    seen: u64,
    kept: Vec<Sample>,
    rng: SplitMix64,
}

impl Reservoir {
    fn new(seed: u64) -> Self {
        Reservoir {
            seen: 0,
            kept: Vec::new(),
            rng: SplitMix64::new(seed),
        }
    }

    fn add(&mut self, s: Sample, capacity: usize) {
        self.seen += 1;
        if self.kept.len() < capacity {
            self.kept.push(s);
        } else {
            let j = self.rng.next_u64() % self.seen;
            if let Some(slot) = usize::try_from(j).ok().and_then(|j| self.kept.get_mut(j)) {
                *slot = s;
            }
        }
    }

    /// `m` of the kept samples, chosen at random (a prefix of a reservoir is not uniform), in
    /// index order.
    fn choose(&self, m: usize, seed: u64) -> Vec<&Sample> {
        let mut all: Vec<&Sample> = self.kept.iter().collect();
        if m < all.len() {
            let mut rng = SplitMix64::new(seed);
            for i in 0..m {
                let j = i + (rng.next_u64() % (all.len() - i) as u64) as usize;
                all.swap(i, j);
            }
            all.truncate(m);
        }
        all.sort_by_key(|s| s.index);
        all
    }
}

/// The samples the scatter plots draw, kept in bounded memory as the rows go by: at most
/// `capacity` failures and `capacity` others (each a uniform random sample with a fixed seed),
/// of which [`SampleSubset::selection`] draws at most `capacity` in all.
#[derive(Debug, Clone)]
pub struct SampleSubset {
    capacity: usize,
    failures: Reservoir,
    others: Reservoir,
    /// Failures that fired (their gear missed).
    fired_missed: u64,
}

impl Default for SampleSubset {
    fn default() -> Self {
        SampleSubset::new(SCATTER_POINTS)
    }
}

/// The samples a scatter plot draws, and how many there were.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection<'a> {
    /// Failed samples drawn.
    pub failures: Vec<&'a Sample>,
    /// Other samples drawn.
    pub others: Vec<&'a Sample>,
    /// Failed samples in the sweep.
    pub failures_seen: u64,
    /// Other samples in the sweep.
    pub others_seen: u64,
    /// Failed samples in the sweep that fired (their gear missed).
    pub fired_missed_seen: u64,
}

impl Selection<'_> {
    /// The sentence on what is drawn: all samples, or which subset.
    pub fn description(&self) -> String {
        let (f, o) = (self.failures.len() as u64, self.others.len() as u64);
        let total = self.failures_seen + self.others_seen;
        if f + o == total {
            return format!("All {} samples are drawn.", thousands(total));
        }
        let part = |kept: u64, seen: u64, one: &str, many: &str| {
            let what = if seen == 1 { one } else { many };
            if kept == seen && seen == 1 {
                format!("the 1 {what}")
            } else if kept == seen {
                format!("all {} {what}", thousands(seen))
            } else {
                format!("{} of the {} {what}", thousands(kept), thousands(seen))
            }
        };
        format!(
            "Drawn: {} of {} samples ({} and {}, chosen at random with a fixed seed).",
            thousands(f + o),
            thousands(total),
            part(f, self.failures_seen, "failure", "failures"),
            part(o, self.others_seen, "other", "others"),
        )
    }
}

impl SampleSubset {
    /// A subset of at most `capacity` samples (at least 2).
    pub fn new(capacity: usize) -> Self {
        SampleSubset {
            capacity: capacity.max(2),
            failures: Reservoir::new(SUBSET_SEED),
            others: Reservoir::new(SUBSET_SEED ^ 1),
            fired_missed: 0,
        }
    }

    /// Takes one sample.
    pub fn add(&mut self, s: Sample) {
        if s.failed() {
            self.fired_missed += u64::from(s.fired && !s.run_failed);
            self.failures.add(s, self.capacity);
        } else {
            self.others.add(s, self.capacity);
        }
    }

    /// Samples offered.
    pub fn seen(&self) -> u64 {
        self.failures.seen + self.others.seen
    }

    /// Samples held now (at most twice the capacity).
    pub fn held(&self) -> usize {
        self.failures.kept.len() + self.others.kept.len()
    }

    /// At most `capacity` samples: every failure if there are at most `capacity` minus the
    /// others, else at least half the capacity of failures and the rest others (so that rare
    /// failures are all drawn, and neither kind disappears when both are many).
    pub fn selection(&self) -> Selection<'_> {
        let c = self.capacity as u64;
        let (fs, os) = (self.failures.seen, self.others.seen);
        let f = fs.min(c.saturating_sub(os).max(c / 2));
        let o = os.min(c - f);
        Selection {
            failures: self.failures.choose(f as usize, SUBSET_SEED ^ 2),
            others: self.others.choose(o as usize, SUBSET_SEED ^ 3),
            failures_seen: fs,
            others_seen: os,
            fired_missed_seen: self.fired_missed,
        }
    }
}

/// `n` with thousands separators (5,000).
pub fn thousands(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::with_capacity(s.len() + s.len() / 3);
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// One quantity a sweep's figures show.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Fire time (s).
    FireTime,
    /// Attitude error at fire (deg).
    ErrorAtFire,
    /// Gear hit angle (deg).
    HitAngle,
}

impl Quantity {
    /// The three, in the order of the figures.
    pub const ALL: [Quantity; 3] = [
        Quantity::FireTime,
        Quantity::ErrorAtFire,
        Quantity::HitAngle,
    ];

    /// The key in `samples.csv` and `sweep.json`'s `aggregate`.
    pub fn key(self) -> &'static str {
        match self {
            Quantity::FireTime => "t_fire",
            Quantity::ErrorAtFire => "theta_err_at_fire",
            Quantity::HitAngle => "gear_hit_angle",
        }
    }

    /// Capitalised name for titles.
    pub fn title(self) -> &'static str {
        match self {
            Quantity::FireTime => "Fire time",
            Quantity::ErrorAtFire => "Attitude error at fire",
            Quantity::HitAngle => "Gear hit angle",
        }
    }

    /// Axis label with its unit.
    pub fn axis(self) -> &'static str {
        match self {
            Quantity::FireTime => "fire time (s)",
            Quantity::ErrorAtFire => "attitude error at fire (deg)",
            Quantity::HitAngle => "gear hit angle to the ceiling's normal (deg)",
        }
    }

    /// The unit drawn.
    pub fn unit(self) -> &'static str {
        match self {
            Quantity::FireTime => "s",
            _ => "deg",
        }
    }

    /// Factor from `samples.csv`'s unit to the unit drawn.
    pub fn scale(self) -> f64 {
        match self {
            Quantity::FireTime => 1.0,
            _ => 180.0 / std::f64::consts::PI,
        }
    }

    /// The value of a sample (drawn unit), if it has one.
    pub fn of(self, s: &Sample) -> Option<f64> {
        match self {
            Quantity::FireTime => s.t_fire,
            Quantity::ErrorAtFire => s.theta_err_at_fire,
            Quantity::HitAngle => s.gear_hit_angle,
        }
        .filter(|x| x.is_finite())
        .map(|x| x * self.scale())
    }

    /// Which samples have the quantity.
    fn who(self) -> &'static str {
        match self {
            Quantity::FireTime | Quantity::ErrorAtFire => "fired",
            Quantity::HitAngle => "hit the ceiling",
        }
    }

    /// Which samples lack it.
    fn lacking(self) -> &'static str {
        match self {
            Quantity::FireTime | Quantity::ErrorAtFire => "did not fire or whose run failed",
            Quantity::HitAngle => "missed, did not fire or whose run failed",
        }
    }

    /// Number format of a value in the drawn unit.
    fn format(self, x: f64) -> String {
        match self {
            Quantity::FireTime => format!("{x:.3} s"),
            _ => format!("{x:.2} deg"),
        }
    }
}

/// A swept parameter as an axis: `shown = (value - offset) * scale`.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterAxis {
    /// `unit.variable` (the `samples.csv` column).
    pub variable: String,
    /// Axis label with its unit.
    pub label: String,
    /// What the variable is (its model description's text), if known.
    pub description: Option<String>,
    /// Subtracted before scaling.
    pub offset: f64,
    /// Factor to the drawn unit.
    pub scale: f64,
}

impl ParameterAxis {
    /// The axis of `variable`: a relative spread in % from its nominal value, an angle (rad) in
    /// degrees, else in the variable's unit (none when `info` is unknown, e.g. an old shard).
    pub fn of(variable: &str, info: Option<&SweptParameter>) -> Self {
        let mut axis = ParameterAxis {
            variable: variable.into(),
            label: variable.into(),
            description: info.and_then(|p| p.description.clone()),
            offset: 0.0,
            scale: 1.0,
        };
        let Some(p) = info else {
            return axis;
        };
        let unit = p.unit.as_deref().unwrap_or("");
        if p.relative && p.nominal != 0.0 && p.nominal.is_finite() {
            axis.offset = p.nominal;
            axis.scale = 100.0 / p.nominal;
            let nominal = format!("{} {unit}", super::tick(p.nominal));
            axis.label = format!("{variable} (% from nominal {})", nominal.trim_end());
        } else if unit == "rad" {
            axis.scale = 180.0 / std::f64::consts::PI;
            axis.label = format!("{variable} (deg)");
        } else if !unit.is_empty() {
            axis.label = format!("{variable} ({unit})");
        }
        axis
    }

    /// A value in the drawn unit.
    pub fn shown(&self, value: f64) -> f64 {
        (value - self.offset) * self.scale
    }
}

/// What a sweep's figures are drawn from.
#[derive(Debug, Clone)]
pub struct SweepData<'a> {
    /// The swept parameters, in the order of [`Sample::values`].
    pub parameters: Vec<ParameterAxis>,
    /// Each quantity's sketch and statistics (`samples.csv`'s units), in [`Quantity::ALL`]'s
    /// order.
    pub distributions: [(&'a Sketch, &'a ColumnStats); 3],
    /// The samples the scatter plots draw.
    pub subset: &'a SampleSubset,
    /// The grid the fire times lie on: (start time, communication step), in s.
    pub fire_time_grid: Option<(f64, f64)>,
}

/// The sweep's figures: the three histograms, then each quantity against each parameter (those
/// without data are left out).
pub fn figures(d: &SweepData) -> Vec<Figure> {
    let total = d.subset.seen();
    let selection = d.subset.selection();
    let mut out = Vec::new();
    for (q, (sketch, stats)) in Quantity::ALL.into_iter().zip(d.distributions) {
        let grid = d.fire_time_grid.filter(|_| q == Quantity::FireTime);
        out.extend(histogram(q, sketch, stats, total, grid));
    }
    for q in Quantity::ALL {
        for (i, axis) in d.parameters.iter().enumerate() {
            out.extend(scatter(q, axis, i, &selection));
        }
    }
    out
}

/// Most bars of a histogram of continuous values.
const MAX_BARS: usize = 40;

/// Most bars of a histogram on a grid (one per grid point up to this many).
const MAX_GRID_BARS: usize = 60;

/// Histogram bars (left edge, count) and their width from a sketch's `(midpoint, count)` bins
/// scaled by `scale` and clamped to `[min, max]` (scaled). On a `grid` (origin, step), as the
/// fire time is (a communication point), each value goes to its nearest grid point and a bar
/// spans one or more whole steps centred on grid points (so that no bar holds more grid points
/// than another); else the bars are equal bins over the range, `sqrt(n)` of them within
/// 10..=`MAX_BARS`. Every count goes into exactly one bar.
pub fn bars(
    sketch: &Sketch,
    scale: f64,
    min: f64,
    max: f64,
    grid: Option<(f64, f64)>,
) -> (Vec<(f64, f64)>, f64) {
    let (lo, hi) = {
        let (a, b) = (min * scale, max * scale);
        (a.min(b), a.max(b))
    };
    let point = |x: f64| (x * scale).clamp(lo, hi);
    let n: u64 = sketch.bins().map(|(_, c)| c).sum();
    if n == 0 {
        return (Vec::new(), 1.0);
    }
    let grid = grid
        .map(|(o, h)| (o * scale, h * scale))
        .filter(|&(o, h)| o.is_finite() && h.is_finite() && h > 0.0 && (hi - lo) / h < 1e7);
    // (start, width, bars, the bar of a value)
    let (start, width, count, index): (f64, f64, usize, Box<dyn Fn(f64) -> usize>) =
        if let Some((o, h)) = grid {
            let k = move |x: f64| ((x - o) / h).round();
            let (k0, k1) = (k(lo), k(hi));
            let points = (k1 - k0) as usize + 1;
            let merge = points.div_ceil(MAX_GRID_BARS);
            let count = points.div_ceil(merge);
            let index = move |x: f64| ((k(x) - k0).max(0.0) as usize / merge).min(count - 1);
            (o + (k0 - 0.5) * h, h * merge as f64, count, Box::new(index))
        } else if hi > lo {
            let target = ((n as f64).sqrt().ceil() as usize).clamp(10, MAX_BARS);
            let w = nice_width((hi - lo) / target as f64);
            let start = (lo / w).floor() * w;
            let count = (((hi - start) / w).ceil() as usize).max(1);
            let index = move |x: f64| (((x - start) / w).floor().max(0.0) as usize).min(count - 1);
            (start, w, count, Box::new(index))
        } else {
            // One value: one bar around it.
            let w = if lo == 0.0 { 1.0 } else { 0.02 * lo.abs() };
            (lo - 0.5 * w, w, 1, Box::new(|_| 0))
        };
    let mut counts = vec![0u64; count];
    for (x, c) in sketch.bins() {
        counts[index(point(x))] += c;
    }
    let bars = counts
        .into_iter()
        .enumerate()
        .map(|(i, c)| (start + i as f64 * width, c as f64))
        .collect();
    (bars, width)
}

/// The smallest width of 1, 2, 2.5 or 5 times a power of ten that is at least `raw`.
fn nice_width(raw: f64) -> f64 {
    let decade = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0]
        .into_iter()
        .map(|m| m * decade)
        .find(|&w| w >= raw * (1.0 - 1e-12))
        .unwrap_or(10.0 * decade)
}

/// The histogram of quantity `q` over the samples that have it (`total` samples in the sweep),
/// on `grid` (origin, step; `samples.csv`'s unit) if its values lie on one; `None` when no
/// sample has it.
pub fn histogram(
    q: Quantity,
    sketch: &Sketch,
    stats: &ColumnStats,
    total: u64,
    grid: Option<(f64, f64)>,
) -> Option<Figure> {
    if stats.n == 0 {
        return None;
    }
    let k = q.scale();
    let (bars, width) = bars(sketch, k, stats.min, stats.max, grid);
    // The legend goes to the side whose third of the bars is lower.
    let third = bars.len().div_ceil(3);
    let peak = |b: &[(f64, f64)]| b.iter().map(|p| p.1).fold(0.0, f64::max);
    let legend = if peak(&bars[..third]) < peak(&bars[bars.len() - third..]) {
        Legend::UpperLeft
    } else {
        Legend::UpperRight
    };
    let top = bars.iter().map(|b| b.1).fold(0.0, f64::max);
    let mut f = Figure::new(
        &format!("hist_{}", q.key()),
        &format!("{}: distribution over the sweep", q.title()),
        q.axis(),
        "samples",
    );
    f.legend = legend;
    let n = stats.n as u64;
    f.series.push(Series::new(
        format!("{} samples that {}", thousands(n), q.who()),
        bars,
        Colour::Palette(0),
        Style::Bars(width),
    ));
    f.markers.push(Marker::VLine {
        x: stats.p50 * k,
        label: format!("median {}", q.format(stats.p50 * k)),
        colour: Colour::Guide,
    });
    f.markers.push(Marker::VLine {
        x: stats.p95 * k,
        label: format!("95th percentile {}", q.format(stats.p95 * k)),
        colour: Colour::Palette(2),
    });
    // Room above the bars for the legend; at least 0..10 so that the ticks are whole counts.
    f.y_range = Some((0.0, (top * 1.35).max(10.0)));
    let missing = total.saturating_sub(n);
    let lacking = if missing == 0 {
        String::new()
    } else {
        format!(
            " The {} that {} have none.",
            thousands(missing),
            q.lacking()
        )
    };
    let on_grid = if grid.is_some() {
        format!(
            "; bars {} {} wide, centred on communication points",
            super::tick(width),
            q.unit()
        )
    } else {
        format!("; bars {} {} wide", super::tick(width), q.unit())
    };
    f.caption = format!(
        "{} of the {} of {} samples that {}{on_grid}.{lacking} Binned from the sweep's bounded \
         histogram (each value within 0.1 % of the exact one); median and 95th percentile \
         dashed.",
        q.title(),
        thousands(n),
        thousands(total),
        q.who(),
    );
    Some(f)
}

/// Quantity `q` against parameter `axis` (index `i` of the values) of the selected samples:
/// samples that hit as dots, failures as vermillion crosses at their value, and those without a
/// value in a band below the data. `None` when no selected sample has a value.
pub fn scatter(q: Quantity, axis: &ParameterAxis, i: usize, sel: &Selection) -> Option<Figure> {
    let x_of = |s: &Sample| s.values.get(i).copied().map(|v| axis.shown(v));
    let mut ok = Vec::new();
    let mut failed = Vec::new();
    let mut missing_x = Vec::new();
    for s in &sel.others {
        match (x_of(s), q.of(s)) {
            (Some(x), Some(y)) => ok.push((x, y)),
            (Some(x), None) => missing_x.push(x),
            _ => {}
        }
    }
    for s in &sel.failures {
        match (x_of(s), q.of(s)) {
            (Some(x), Some(y)) => failed.push((x, y)),
            (Some(x), None) => missing_x.push(x),
            _ => {}
        }
    }
    let (lo, hi) = ok
        .iter()
        .chain(&failed)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    if !lo.is_finite() {
        return None;
    }
    let span = if hi > lo {
        hi - lo
    } else if lo != 0.0 {
        0.1 * lo.abs()
    } else {
        1.0
    };
    let band = lo - 0.12 * span;
    let what = axis
        .description
        .as_deref()
        .map(|d| format!(": {}", lower_first(d.trim_end_matches('.'))))
        .unwrap_or_default();
    let mut f = Figure::new(
        &format!("{}_vs_{}", q.key(), file_stem(&axis.variable)),
        &format!("{} against {}{what}", q.title(), axis.variable),
        &axis.label,
        q.axis(),
    );
    f.legend = Legend::UpperRight;
    let (n_ok, n_failed, n_missing) = (ok.len(), failed.len(), missing_x.len());
    // How many are drawn, and of how many when not all.
    let count = |drawn: usize, seen: u64| {
        if drawn as u64 == seen {
            thousands(seen)
        } else {
            format!("{} drawn of {}", thousands(drawn as u64), thousands(seen))
        }
    };
    let missing_seen = match q {
        Quantity::HitAngle => sel.failures_seen,
        _ => sel.failures_seen - sel.fired_missed_seen,
    };
    f.series.push(Series::new(
        format!("gear hit ({})", count(n_ok, sel.others_seen)),
        ok,
        Colour::Palette(0),
        Style::Points,
    ));
    if n_failed > 0 {
        f.series.push(Series::new(
            format!(
                "fired, gear missed ({})",
                count(n_failed, sel.fired_missed_seen)
            ),
            failed,
            Colour::Palette(1),
            Style::Crosses,
        ));
    }
    if n_missing > 0 {
        let label = match q {
            Quantity::HitAngle => "no hit: missed, not fired or run failed",
            _ => "not fired or run failed",
        };
        f.series.push(Series::new(
            format!(
                "{label} ({}), in the band below",
                count(n_missing, missing_seen)
            ),
            missing_x.into_iter().map(|x| (x, band)).collect(),
            Colour::Palette(1),
            Style::Crosses,
        ));
        f.markers.push(Marker::HLine {
            y: lo - 0.06 * span,
            label: String::new(),
            colour: Colour::Guide,
        });
    }
    // A margin left and right so that no marker is cut at the frame.
    let (x0, x1) = f
        .series
        .iter()
        .flat_map(|s| &s.points)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    if x1 > x0 {
        let pad = 0.02 * (x1 - x0);
        f.x_range = Some((x0 - pad, x1 + pad));
    }
    // The band below the data, and room above it for the legend.
    let bottom = if n_missing > 0 {
        lo - 0.2 * span
    } else {
        lo - 0.06 * span
    };
    f.y_range = Some((bottom, hi + 0.45 * span));
    let band_note = if n_missing > 0 {
        " Samples without a value are drawn in the band at the bottom, below the dotted line, at \
         their parameter value (their height there means nothing)."
            .to_string()
    } else {
        String::new()
    };
    f.caption = format!(
        "{} of each sample against its {} (dots: the gear hit; vermillion crosses: failures, \
         i.e. the sample did not fire, its gear missed or its run failed).{band_note} {}",
        q.title(),
        axis.variable,
        sel.description()
    );
    Some(f)
}

/// `s` with its first letter in lower case unless it starts an acronym ("Release roll (ZYX)" ->
/// "release roll (ZYX)", "ZYX roll" unchanged).
fn lower_first(s: &str) -> String {
    let mut c = s.chars();
    match (c.next(), c.next()) {
        (Some(a), Some(b)) if a.is_uppercase() && !b.is_uppercase() => a
            .to_lowercase()
            .chain(std::iter::once(b))
            .chain(c)
            .collect(),
        _ => s.to_string(),
    }
}

/// A file name part: letters, digits and `_`.
fn file_stem(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(index: u64, fired: bool, hit: bool) -> Sample {
        let x = index as f64;
        Sample {
            index,
            values: vec![
                (x * 0.37).sin() * 0.05,
                0.0048 * (1.0 + 0.01 * (x * 0.11).cos()),
            ],
            t_fire: fired.then_some(0.2 + 0.005 * (index % 7) as f64),
            theta_err_at_fire: fired.then_some(0.04 + 0.001 * (x * 0.3).sin()),
            gear_hit_angle: hit.then_some(0.1 + 0.01 * (x * 0.7).cos()),
            fired,
            gear_hit: hit,
            run_failed: false,
        }
    }

    fn axes() -> Vec<ParameterAxis> {
        let p = |variable: &str, unit: &str, nominal: f64, relative: bool| SweptParameter {
            variable: variable.into(),
            nominal,
            low: -0.05,
            high: 0.05,
            relative,
            unit: Some(unit.into()),
            description: Some("Release roll (ZYX)".into()),
        };
        vec![
            ParameterAxis::of("plant.roll0", Some(&p("plant.roll0", "rad", 0.0, false))),
            ParameterAxis::of("plant.m_app", Some(&p("plant.m_app", "kg", 0.0048, true))),
        ]
    }

    #[test]
    fn parameter_axes_show_degrees_and_percent_from_nominal() {
        let a = axes();
        assert_eq!(a[0].label, "plant.roll0 (deg)");
        assert!((a[0].shown(std::f64::consts::PI) - 180.0).abs() < 1e-12);
        assert_eq!(a[1].label, "plant.m_app (% from nominal 0.0048 kg)");
        assert!((a[1].shown(0.0048 * 1.05) - 5.0).abs() < 1e-9);
        assert_eq!(ParameterAxis::of("plant.x", None).label, "plant.x");
    }

    #[test]
    fn failures_are_all_kept_and_marked_and_the_subset_is_bounded() {
        let mut subset = SampleSubset::new(500);
        let n = 20_000u64;
        let mut peak = 0;
        for i in 0..n {
            // 30 failures: 20 fired and missed, 10 did not fire.
            let s = match i % 661 {
                0 if i < 661 * 20 => sample(i, true, false),
                0 => sample(i, false, false),
                _ => sample(i, true, true),
            };
            subset.add(s);
            peak = peak.max(subset.held());
        }
        assert!(peak <= 2 * 500, "held {peak}");
        let sel = subset.selection();
        assert_eq!(sel.failures.len(), 31, "every failure is kept");
        assert_eq!(sel.failures.len() + sel.others.len(), 500);
        assert!(sel.others.windows(2).all(|w| w[0].index < w[1].index));
        assert_eq!(
            sel.description(),
            "Drawn: 500 of 20,000 samples (all 31 failures and 469 of the 19,969 others, chosen \
             at random with a fixed seed)."
        );
        let a = axes();
        let f = scatter(Quantity::FireTime, &a[0], 0, &sel).unwrap();
        let crosses: Vec<&Series> = f
            .series
            .iter()
            .filter(|s| s.style == Style::Crosses)
            .collect();
        assert!(crosses.iter().all(|s| s.colour == Colour::Palette(1)));
        assert_eq!(crosses.iter().map(|s| s.points.len()).sum::<usize>(), 31);
        // The ones that did not fire are in the band below every value.
        let (lo, _) = f.y_range.unwrap();
        let band = &crosses[1].points;
        assert_eq!(band.len(), 11);
        let least = f.series[0]
            .points
            .iter()
            .map(|p| p.1)
            .fold(f64::INFINITY, f64::min);
        assert!(band.iter().all(|p| p.1 > lo && p.1 < least));
        assert!(f.caption.contains("500 of 20,000 samples"), "{}", f.caption);
        assert_eq!(f.series[0].label, "gear hit (469 drawn of 19,969)");
        assert_eq!(crosses[0].label, "fired, gear missed (20)");
        assert_eq!(f.name, "t_fire_vs_plant_roll0");
        // No sample hit: no hit-angle scatter (nothing to draw but the band).
        let mut none = SampleSubset::new(10);
        none.add(sample(0, true, false));
        assert!(scatter(Quantity::HitAngle, &a[0], 0, &none.selection()).is_none());
    }

    #[test]
    fn a_subset_of_mostly_failures_keeps_both_kinds() {
        let mut subset = SampleSubset::new(100);
        for i in 0..10_000 {
            subset.add(sample(i, i % 10 == 0, i % 10 == 0));
        }
        let sel = subset.selection();
        assert_eq!((sel.failures.len(), sel.others.len()), (50, 50));
        let mut small = SampleSubset::new(100);
        for i in 0..30 {
            small.add(sample(i, i % 2 == 0, i % 2 == 0));
        }
        assert_eq!(small.selection().description(), "All 30 samples are drawn.");
    }

    #[test]
    fn histogram_counts_equal_the_sample_count() {
        // Fire times on the 5 ms communication grid: one bar per step, centred on it.
        let mut sk = Sketch::default();
        let mut stats = ColumnStats::default();
        let v: Vec<f64> = (0..1000)
            .map(|i| 0.2 + 0.005 * ((i * 37) % 9) as f64)
            .collect();
        for &x in &v {
            sk.add(x);
        }
        stats.n = v.len();
        (stats.min, stats.max) = (0.2, 0.24);
        (stats.p50, stats.p95) = (0.22, 0.235);
        let (b, w) = bars(&sk, 1.0, stats.min, stats.max, Some((0.0, 0.005)));
        assert!((w - 0.005).abs() < 1e-15, "{w}");
        assert_eq!(b.len(), 9);
        assert!((b[0].0 - 0.1975).abs() < 1e-12, "{b:?}");
        assert!(b.iter().all(|&(_, c)| c > 0.0));
        // A wide spread of grid points: bars of whole steps.
        let mut wide = Sketch::default();
        for i in 0..=200 {
            wide.add(0.1 + 0.005 * i as f64);
        }
        let (b, w) = bars(&wide, 1.0, 0.1, 1.1, Some((0.0, 0.005)));
        assert!((w - 0.02).abs() < 1e-15 && b.len() == 51, "{w} {}", b.len());
        assert_eq!(b.iter().map(|p| p.1).sum::<f64>(), 201.0);
        let f = histogram(Quantity::FireTime, &sk, &stats, 1200, Some((0.0, 0.005))).unwrap();
        assert_eq!(f.series[0].points.iter().map(|p| p.1).sum::<f64>(), 1000.0);
        assert!(
            f.caption.contains("1,000 of 1,200 samples")
                && f.caption.contains("The 200 that did not fire"),
            "{}",
            f.caption
        );
        // Continuous values (angles, drawn in degrees): equal bins over the range.
        let mut sk = Sketch::default();
        let v: Vec<f64> = (0..5000)
            .map(|i| 0.01 + 0.05 * ((i * 7919) % 5000) as f64 / 5000.0)
            .collect();
        for &x in &v {
            sk.add(x);
        }
        let (min, max) = (0.01, v.iter().copied().fold(0.0, f64::max));
        let (b, w) = bars(&sk, 180.0 / std::f64::consts::PI, min, max, None);
        assert!((w - 0.1).abs() < 1e-12, "a round width: {w}");
        assert!(b.len() <= MAX_BARS + 1);
        let (first, last) = (b[0].0, b[b.len() - 1].0 + w);
        assert!(
            first <= min.to_degrees() && last >= max.to_degrees() && first > min.to_degrees() - w
        );
        assert!(
            (first / w - (first / w).round()).abs() < 1e-9,
            "edges on multiples of the width"
        );
        assert_eq!(b.iter().map(|p| p.1).sum::<f64>(), 5000.0);
        // One value: one bar.
        let mut sk = Sketch::default();
        sk.add(0.3);
        let (b, _) = bars(&sk, 1.0, 0.3, 0.3, None);
        assert_eq!(b.len(), 1);
        assert!(histogram(
            Quantity::HitAngle,
            &Sketch::default(),
            &ColumnStats::default(),
            5,
            None
        )
        .is_none());
    }

    #[test]
    fn figures_render_and_name_every_parameter() {
        let mut subset = SampleSubset::new(200);
        let mut sketches: [Sketch; 3] = Default::default();
        let mut stats: [ColumnStats; 3] = Default::default();
        for i in 0..300 {
            let s = sample(i, i % 13 != 0, i % 11 != 0 && i % 13 != 0);
            for (j, q) in Quantity::ALL.into_iter().enumerate() {
                if let Some(x) = q.of(&s) {
                    let x = x / q.scale();
                    sketches[j].add(x);
                    let st = &mut stats[j];
                    st.min = if st.n == 0 { x } else { st.min.min(x) };
                    st.max = if st.n == 0 { x } else { st.max.max(x) };
                    st.n += 1;
                    (st.p50, st.p95) = (st.min, st.max);
                }
            }
            subset.add(s);
        }
        let d = SweepData {
            parameters: axes(),
            distributions: [
                (&sketches[0], &stats[0]),
                (&sketches[1], &stats[1]),
                (&sketches[2], &stats[2]),
            ],
            subset: &subset,
            fire_time_grid: Some((0.0, 0.005)),
        };
        let figs = figures(&d);
        let names: Vec<&str> = figs.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "hist_t_fire",
                "hist_theta_err_at_fire",
                "hist_gear_hit_angle",
                "t_fire_vs_plant_roll0",
                "t_fire_vs_plant_m_app",
                "theta_err_at_fire_vs_plant_roll0",
                "theta_err_at_fire_vs_plant_m_app",
                "gear_hit_angle_vs_plant_roll0",
                "gear_hit_angle_vs_plant_m_app",
            ]
        );
        assert!(figs.iter().all(|f| !f.caption.is_empty() && f.has_data()));
        let dir = tempfile::tempdir().unwrap();
        let [png, svg] = figs[3].render(dir.path()).unwrap();
        assert!(std::fs::metadata(png).unwrap().len() > 5_000);
        let text = std::fs::read_to_string(svg).unwrap();
        assert!(text.contains("plant.roll0 (deg)") && text.contains("in the band below"));
        assert_eq!(
            figs[3].title,
            "Fire time against plant.roll0: release roll (ZYX)"
        );
    }
}
