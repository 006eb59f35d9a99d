//! Figures: what a figure shows (series, markers, axes, caption) kept apart from how it is drawn.
//! Every figure of the bench (a run's flip figures, HIL timing, sweep histograms, a system file's
//! `[[plot]]`s, compare overlays) is a [`Figure`], drawn by [`Figure::render`] as PNG and SVG
//! with one style: titles, axis labels with units, legends, the Okabe-Ito colour-blind-safe
//! palette, gaps where a value is missing.
//!
//! The figure definitions live in the submodules: [`flip`] (the perching flip, simulated or
//! HIL, one run or several overlaid), [`hil`] (session timing), [`sweep`] (Monte Carlo
//! distributions), and [`system_plot`] for a system file's own plots.

pub mod flip;
pub mod hil;
pub mod sweep;

use std::path::{Path, PathBuf};

use plotters::chart::SeriesAnno;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Error, Result};

/// The Okabe-Ito palette without its yellow (too light on white), darkest contrast first.
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(0x00, 0x72, 0xB2), // blue
    RGBColor(0xD5, 0x5E, 0x00), // vermillion
    RGBColor(0x00, 0x9E, 0x73), // bluish green
    RGBColor(0xCC, 0x79, 0xA7), // reddish purple
    RGBColor(0xE6, 0x9F, 0x00), // orange
    RGBColor(0x56, 0xB4, 0xE9), // sky blue
    RGBColor(0x00, 0x00, 0x00), // black
];

/// Grey for limits, thresholds and other guides.
const GUIDE: RGBColor = RGBColor(0x55, 0x55, 0x55);

/// Pixel size of every figure (PNG and SVG).
pub const SIZE: (u32, u32) = (960, 540);

/// A colour: a palette entry (index wraps) or the guide grey.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Colour {
    /// [`PALETTE`]`[i % 7]`.
    Palette(usize),
    /// Grey, for limits and thresholds.
    Guide,
}

impl Colour {
    fn rgb(self) -> RGBColor {
        match self {
            Colour::Palette(i) => PALETTE[i % PALETTE.len()],
            Colour::Guide => GUIDE,
        }
    }
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// A solid line (the measured or simulated quantity).
    Line,
    /// A dashed line (a reference).
    Dashed,
    /// A dotted line (a goal, a prediction).
    Dotted,
    /// Markers at the points, no line (samples, scatter).
    Points,
    /// Hollow markers (failed samples in a scatter).
    Crosses,
    /// Bars from 0: each point is (left edge, height), all of this width.
    Bars(f64),
}

/// One series: points (x, y); a non-finite y leaves a gap.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text (empty: not in the legend).
    pub label: String,
    /// The points.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub colour: Colour,
    /// Drawing style.
    pub style: Style,
}

impl Series {
    /// A series of `style` in `colour`.
    pub fn new(
        label: impl Into<String>,
        points: Vec<(f64, f64)>,
        colour: Colour,
        style: Style,
    ) -> Self {
        Series {
            label: label.into(),
            points,
            colour,
            style,
        }
    }
}

/// A guide drawn across the plot, with its legend text.
#[derive(Debug, Clone, PartialEq)]
pub enum Marker {
    /// A vertical line at `x` (an instant: the fire, an abort).
    VLine {
        /// Position.
        x: f64,
        /// Legend text.
        label: String,
        /// Colour.
        colour: Colour,
    },
    /// A horizontal line at `y` (a threshold, a limit, a goal).
    HLine {
        /// Position.
        y: f64,
        /// Legend text (empty: not in the legend, e.g. the lower of a pair of limits).
        label: String,
        /// Colour.
        colour: Colour,
    },
    /// A marked point (the hit point, the fire).
    Point {
        /// Position.
        at: (f64, f64),
        /// Legend text.
        label: String,
        /// Colour.
        colour: Colour,
    },
    /// A shaded interval of x (a dropout).
    Span {
        /// Start.
        from: f64,
        /// End.
        to: f64,
        /// Legend text (empty: not in the legend).
        label: String,
        /// Colour.
        colour: Colour,
    },
}

/// Where the legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    /// Upper right (default).
    #[default]
    UpperRight,
    /// Upper left.
    UpperLeft,
    /// Middle of the right side.
    MiddleRight,
    /// Lower right.
    LowerRight,
    /// Lower left.
    LowerLeft,
}

/// A figure: data and labels, no drawing.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Figure {
    /// File stem (`NAME.png`, `NAME.svg`).
    pub name: String,
    /// Title drawn above the plot.
    pub title: String,
    /// One or two sentences on what the figure shows (the report's caption).
    pub caption: String,
    /// x axis label with its unit.
    pub x_label: String,
    /// y axis label with its unit.
    pub y_label: String,
    /// Logarithmic y axis (non-positive values are left out).
    pub y_log: bool,
    /// Fixed x range (default: the data's).
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range (default: the data's, padded).
    pub y_range: Option<(f64, f64)>,
    /// Equal scales on both axes (a side view in metres).
    pub equal_axes: bool,
    /// Series, drawn in order.
    pub series: Vec<Series>,
    /// Guides.
    pub markers: Vec<Marker>,
    /// Legend position.
    pub legend: Legend,
}

impl Figure {
    /// An empty figure with its labels.
    pub fn new(name: &str, title: &str, x_label: &str, y_label: &str) -> Self {
        Figure {
            name: name.into(),
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Figure::default()
        }
    }

    /// Whether any series has a finite point (a figure without data is not drawn).
    pub fn has_data(&self) -> bool {
        self.series.iter().any(|s| {
            s.points
                .iter()
                .any(|&(x, y)| x.is_finite() && y.is_finite())
        })
    }

    /// Draws the figure as `dir/NAME.png` and `dir/NAME.svg`; returns both paths.
    pub fn render(&self, dir: &Path) -> Result<[PathBuf; 2]> {
        register_font();
        let png = dir.join(format!("{}.png", self.name));
        let svg = dir.join(format!("{}.svg", self.name));
        let err = |path: &Path, e: String| Error::Output {
            path: path.to_path_buf(),
            detail: format!("drawing figure '{}': {e}", self.name),
        };
        {
            let root = BitMapBackend::new(&png, SIZE).into_drawing_area();
            self.draw(&root).map_err(|e| err(&png, e))?;
            root.present().map_err(|e| err(&png, e.to_string()))?;
        }
        {
            let root = SVGBackend::new(&svg, SIZE).into_drawing_area();
            self.draw(&root).map_err(|e| err(&svg, e))?;
            root.present().map_err(|e| err(&svg, e.to_string()))?;
        }
        Ok([png, svg])
    }

    /// The finite points a series contributes on this figure's axes.
    fn visible(&self, p: (f64, f64)) -> bool {
        p.0.is_finite() && p.1.is_finite() && (!self.y_log || p.1 > 0.0)
    }

    /// Data ranges (x, y) over series and markers, before padding.
    fn extent(&self) -> ((f64, f64), (f64, f64)) {
        let mut x = (f64::INFINITY, f64::NEG_INFINITY);
        let mut y = (f64::INFINITY, f64::NEG_INFINITY);
        let add = |p: (f64, f64), x: &mut (f64, f64), y: &mut (f64, f64)| {
            x.0 = x.0.min(p.0);
            x.1 = x.1.max(p.0);
            y.0 = y.0.min(p.1);
            y.1 = y.1.max(p.1);
        };
        for s in &self.series {
            for &p in &s.points {
                if self.visible(p) {
                    add(p, &mut x, &mut y);
                    if let Style::Bars(w) = s.style {
                        add((p.0 + w, 0.0), &mut x, &mut y);
                    }
                }
            }
        }
        for m in &self.markers {
            match *m {
                Marker::VLine { x: v, .. } if v.is_finite() => {
                    x.0 = x.0.min(v);
                    x.1 = x.1.max(v);
                }
                Marker::HLine { y: v, .. } if v.is_finite() && (!self.y_log || v > 0.0) => {
                    y.0 = y.0.min(v);
                    y.1 = y.1.max(v);
                }
                Marker::Point { at, .. } if self.visible(at) => add(at, &mut x, &mut y),
                _ => {}
            }
        }
        (x, y)
    }

    /// The axis ranges to draw: fixed where given, else the data's (padded; a decade-aligned
    /// range on a log axis; a unit range around a constant).
    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let (dx, dy) = self.extent();
        let span = |(lo, hi): (f64, f64), pad: f64| -> (f64, f64) {
            if !(lo.is_finite() && hi.is_finite()) {
                return (0.0, 1.0);
            }
            if hi - lo <= f64::EPSILON * hi.abs().max(lo.abs()).max(1e-300) {
                let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
                return (lo - d, hi + d);
            }
            let p = pad * (hi - lo);
            (lo - p, hi + p)
        };
        let x = self.x_range.unwrap_or_else(|| span(dx, 0.0));
        let y = self.y_range.unwrap_or_else(|| {
            if self.y_log {
                if !(dy.0.is_finite() && dy.1.is_finite()) {
                    return (1e-3, 1.0);
                }
                let lo = 10f64.powf(dy.0.log10().floor());
                let hi = 10f64.powf(dy.1.log10().ceil());
                (lo, if hi > lo { hi } else { lo * 10.0 })
            } else if self
                .series
                .iter()
                .any(|s| matches!(s.style, Style::Bars(_)))
            {
                // Bars stand on 0.
                (dy.0.min(0.0), span(dy, 0.06).1)
            } else {
                span(dy, 0.06)
            }
        });
        if !self.equal_axes {
            return (x, y);
        }
        // Same metres per pixel on both axes: widen the narrower range about its centre.
        let (w, h) = plot_area();
        let sx = (x.1 - x.0) / w;
        let sy = (y.1 - y.0) / h;
        if sx > sy {
            let c = 0.5 * (y.0 + y.1);
            let half = 0.5 * sx * h;
            (x, (c - half, c + half))
        } else {
            let c = 0.5 * (x.0 + x.1);
            let half = 0.5 * sy * w;
            ((c - half, c + half), y)
        }
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String> {
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (x, y) = self.ranges();
        let mut builder = ChartBuilder::on(root);
        builder
            .caption(&self.title, ("sans-serif", 24))
            .margin(MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA);
        if self.y_log {
            // plotters' log axis has no ticks below 2.2e-16 (it takes them for 0): draw values
            // that small scaled up, and label the ticks with the true values.
            let k = if y.0 < 1e-12 {
                10f64.powf(-y.0.log10().floor())
            } else {
                1.0
            };
            let scaled = self.scaled_y(k);
            let y = (y.0 * k, y.1 * k);
            let chart = builder
                .build_cartesian_2d(x.0..x.1, (y.0..y.1).log_scale())
                .map_err(|e| e.to_string())?;
            scaled.draw_on(chart, y, move |v| log_tick(v / k))
        } else {
            let chart = builder
                .build_cartesian_2d(x.0..x.1, y.0..y.1)
                .map_err(|e| e.to_string())?;
            self.draw_on(chart, y, tick)
        }
    }

    /// This figure with every y value multiplied by `k`.
    fn scaled_y(&self, k: f64) -> Figure {
        let mut f = self.clone();
        if k == 1.0 {
            return f;
        }
        for s in &mut f.series {
            for p in &mut s.points {
                p.1 *= k;
            }
        }
        for m in &mut f.markers {
            match m {
                Marker::HLine { y, .. } => *y *= k,
                Marker::Point { at, .. } => at.1 *= k,
                Marker::VLine { .. } | Marker::Span { .. } => {}
            }
        }
        f.y_range = f.y_range.map(|(a, b)| (a * k, b * k));
        f
    }

    /// Draws mesh, series, markers and legend on a built chart (linear or log y).
    fn draw_on<'a, DB, Y>(
        &self,
        mut chart: ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
        y: (f64, f64),
        y_tick: impl Fn(f64) -> String,
    ) -> std::result::Result<(), String>
    where
        DB: DrawingBackend + 'a,
        Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        let x_tick = |v: &f64| tick(*v);
        let y_fmt = |v: &f64| y_tick(*v);
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .x_label_formatter(&x_tick)
            .y_label_formatter(&y_fmt)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .light_line_style(RGBColor(0xEE, 0xEE, 0xEE))
            .bold_line_style(RGBColor(0xD8, 0xD8, 0xD8))
            .draw()
            .map_err(e)?;
        let (x0, x1) = {
            let r = chart.x_range();
            (r.start, r.end)
        };
        let mut legend = false;
        // Shaded spans first, under the data.
        for m in &self.markers {
            if let Marker::Span {
                from,
                to,
                label,
                colour,
            } = m
            {
                let c = colour.rgb().mix(0.18);
                let a = chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(*from, y.0), (*to, y.1)],
                        c.filled(),
                    )))
                    .map_err(e)?;
                if !label.is_empty() {
                    legend = true;
                    a.label(label.as_str()).legend(move |(px, py)| {
                        Rectangle::new([(px, py - 6), (px + 20, py + 6)], c.filled())
                    });
                }
            }
        }
        for s in &self.series {
            let colour = s.colour.rgb();
            let stroke = colour.stroke_width(2);
            let style = s.style;
            let label = (!s.label.is_empty()).then_some(s.label.as_str());
            legend |= label.is_some();
            // Each drawn part; the first carries the legend entry.
            let mut labelled = false;
            let mut anno = |a: &mut SeriesAnno<'a, DB>| {
                if let (Some(l), false) = (label, labelled) {
                    a.label(l)
                        .legend(move |(px, py)| legend_glyph::<'a, DB>(px, py, colour, style));
                }
                labelled = true;
            };
            match s.style {
                Style::Line | Style::Dashed | Style::Dotted => {
                    for seg in segments(&s.points, |p| self.visible(p)) {
                        anno(
                            match s.style {
                                Style::Line => chart.draw_series(LineSeries::new(seg, stroke)),
                                Style::Dashed => {
                                    chart.draw_series(DashedLineSeries::new(seg, 9, 6, stroke))
                                }
                                _ => chart.draw_series(DashedLineSeries::new(seg, 3, 4, stroke)),
                            }
                            .map_err(e)?,
                        );
                    }
                }
                Style::Points | Style::Crosses => {
                    let pts = s.points.iter().copied().filter(|&p| self.visible(p));
                    anno(
                        if s.style == Style::Points {
                            chart.draw_series(pts.map(|p| Circle::new(p, 3, colour.filled())))
                        } else {
                            chart.draw_series(pts.map(|p| Cross::new(p, 5, colour.stroke_width(2))))
                        }
                        .map_err(e)?,
                    );
                }
                Style::Bars(w) => {
                    let base = if self.y_log { y.0 } else { 0.0 };
                    anno(
                        chart
                            .draw_series(s.points.iter().filter(|&&p| self.visible(p)).map(
                                |&(l, h)| {
                                    Rectangle::new(
                                        [(l, base), (l + w, h)],
                                        colour.mix(0.75).filled(),
                                    )
                                },
                            ))
                            .map_err(e)?,
                    );
                }
            }
        }
        for m in &self.markers {
            let (points, label, colour, style): (Vec<(f64, f64)>, &str, Colour, Style) = match m {
                Marker::VLine { x, label, colour } if x.is_finite() => {
                    (vec![(*x, y.0), (*x, y.1)], label, *colour, Style::Dashed)
                }
                Marker::HLine {
                    y: v,
                    label,
                    colour,
                } if v.is_finite() && (!self.y_log || *v > 0.0) => {
                    (vec![(x0, *v), (x1, *v)], label, *colour, Style::Dotted)
                }
                Marker::Point { at, label, colour } if self.visible(*at) => {
                    (vec![*at], label, *colour, Style::Points)
                }
                _ => continue,
            };
            let c = colour.rgb();
            let a = if points.len() == 1 {
                chart
                    .draw_series(std::iter::once(Circle::new(points[0], 6, c.filled())))
                    .map_err(e)?
            } else if style == Style::Dashed {
                chart
                    .draw_series(DashedLineSeries::new(points, 8, 5, c.stroke_width(2)))
                    .map_err(e)?
            } else {
                chart
                    .draw_series(DashedLineSeries::new(points, 3, 4, c.stroke_width(2)))
                    .map_err(e)?
            };
            if !label.is_empty() {
                legend = true;
                let glyph = if style == Style::Points {
                    Style::Points
                } else {
                    style
                };
                a.label(label)
                    .legend(move |(px, py)| legend_glyph::<'a, DB>(px, py, c, glyph));
            }
        }
        if legend {
            chart
                .configure_series_labels()
                .position(match self.legend {
                    Legend::UpperRight => SeriesLabelPosition::UpperRight,
                    Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
                    Legend::MiddleRight => SeriesLabelPosition::MiddleRight,
                    Legend::LowerRight => SeriesLabelPosition::LowerRight,
                    Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
                })
                .background_style(WHITE.mix(0.9))
                .border_style(RGBColor(0xAA, 0xAA, 0xAA))
                .label_font(("sans-serif", 15))
                .draw()
                .map_err(e)?;
        }
        Ok(())
    }
}

/// Figure names the bench draws itself for a flip or HIL run (a `[[plot]]` may not reuse them).
pub const BUILT_IN: &[&str] = &[
    "attitude",
    "command",
    "error",
    "gear",
    "momentum",
    "energy",
    "hil_period",
    "hil_latency",
    "hil_mocap_age",
];

/// A system file's `[[plot]]`: its recorded variables against time. The y label is the
/// variables' unit (`unit_of`), "deg" when converted, and their names when units differ.
pub fn system_plot(
    spec: &crate::system::PlotSpec,
    rec: &crate::observer::TimeSeriesRecorder,
    unit_of: impl Fn(&str) -> Option<String>,
) -> Figure {
    let k = if spec.degrees {
        180.0 / std::f64::consts::PI
    } else {
        1.0
    };
    let mut f = Figure::new(&spec.name, &spec.name, "time (s)", "");
    f.caption = format!(
        "System file plot '{}': {}.",
        spec.name,
        spec.variables.join(", ")
    );
    let mut units: Vec<String> = Vec::new();
    for (i, name) in spec.variables.iter().enumerate() {
        let Some(v) = rec.numeric(name) else {
            continue;
        };
        let v = if spec.unwrap {
            unwrap_angle(v)
        } else {
            v.to_vec()
        };
        let pts = rec.time.iter().zip(&v).map(|(&t, &y)| (t, k * y)).collect();
        f.series.push(Series::new(
            name.as_str(),
            pts,
            Colour::Palette(i),
            Style::Line,
        ));
        let u = if spec.degrees {
            "deg".to_string()
        } else {
            unit_of(name).unwrap_or_else(|| "1".into())
        };
        if !units.contains(&u) {
            units.push(u);
        }
    }
    f.y_label = match units.as_slice() {
        [u] if spec.variables.len() == 1 => format!("{} ({u})", spec.variables[0]),
        [u] => format!("value ({u})"),
        _ => format!("value ({})", units.join(", ")),
    };
    f
}

const MARGIN: u32 = 14;
const X_LABEL_AREA: u32 = 50;
const Y_LABEL_AREA: u32 = 80;

/// The plot area's size in pixels (approximately: the caption's height is estimated).
fn plot_area() -> (f64, f64) {
    let w = SIZE.0 - 2 * MARGIN - Y_LABEL_AREA;
    let h = SIZE.1 - 2 * MARGIN - X_LABEL_AREA - 34;
    (f64::from(w), f64::from(h))
}

/// The legend's sample of a style (one element type for all: the parts a style does not use are
/// transparent).
fn legend_glyph<'a, DB: DrawingBackend + 'a>(
    px: i32,
    py: i32,
    c: RGBColor,
    style: Style,
) -> impl IntoDynElement<'a, DB, (i32, i32)> + 'a {
    let on = |yes: bool| {
        if yes {
            c.stroke_width(2)
        } else {
            TRANSPARENT.stroke_width(0)
        }
    };
    let fill = |yes: bool| {
        if yes {
            c.mix(0.75).filled()
        } else {
            TRANSPARENT.filled()
        }
    };
    // Three dashes: one long line, three dashes, or three dots.
    let dashes: [(i32, i32); 3] = match style {
        Style::Line => [(0, 22), (0, 0), (0, 0)],
        Style::Dashed => [(0, 8), (13, 22), (0, 0)],
        Style::Dotted => [(0, 3), (9, 12), (18, 21)],
        _ => [(0, 0), (0, 0), (0, 0)],
    };
    let line = matches!(style, Style::Line | Style::Dashed | Style::Dotted);
    EmptyElement::at((px, py))
        + PathElement::new(vec![(dashes[0].0, 0), (dashes[0].1, 0)], on(line))
        + PathElement::new(
            vec![(dashes[1].0, 0), (dashes[1].1, 0)],
            on(line && dashes[1] != (0, 0)),
        )
        + PathElement::new(
            vec![(dashes[2].0, 0), (dashes[2].1, 0)],
            on(line && dashes[2] != (0, 0)),
        )
        + Circle::new((11, 0), 4, fill(style == Style::Points))
        + Cross::new((11, 0), 5, on(style == Style::Crosses))
        + Rectangle::new([(0, -6), (22, 6)], fill(matches!(style, Style::Bars(_))))
}

/// The runs of consecutive visible points (a missing value breaks a line).
fn segments(points: &[(f64, f64)], visible: impl Fn((f64, f64)) -> bool) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for &p in points {
        if visible(p) {
            cur.push(p);
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// A tick label of a log axis (decades): `0.01`, `100`, `1e-20`.
pub fn log_tick(v: f64) -> String {
    if (1e-3..1e5).contains(&v.abs()) {
        tick(v)
    } else {
        format!("{v:.0e}")
    }
}

/// A tick label: a few significant digits, no "-0".
pub fn tick(v: f64) -> String {
    if v == 0.0 || v.abs() < 1e-12 {
        return "0".into();
    }
    let a = v.abs();
    let s = if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let digits = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        let s = format!("{v:.digits$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Registers the bundled DejaVu Sans as "sans-serif" for the PNG backend (once).
fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ =
            plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, FONT);
    });
}

/// Removes the 2 pi jumps of a wrapped angle (each step's change taken in `(-pi, pi]`).
pub fn unwrap_angle(v: &[f64]) -> Vec<f64> {
    use std::f64::consts::{PI, TAU};
    let mut out = Vec::with_capacity(v.len());
    let mut offset = 0.0;
    let mut last = f64::NAN;
    for &x in v {
        if x.is_finite() && last.is_finite() {
            let d = x - last;
            if d > PI {
                offset -= TAU;
            } else if d < -PI {
                offset += TAU;
            }
        }
        if x.is_finite() {
            last = x;
        }
        out.push(x + offset);
    }
    out
}

/// Bins `values` into `bins` equal bins over their range: (left edge, count) and the width.
pub fn histogram(values: &[f64], bins: usize) -> (Vec<(f64, f64)>, f64) {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let bins = bins.max(1);
    let (mut lo, mut hi) = finite
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    if finite.is_empty() {
        return (Vec::new(), 1.0);
    }
    if hi <= lo {
        let d = if lo == 0.0 { 0.5 } else { 0.05 * lo.abs() };
        lo -= d;
        hi += d;
    }
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for x in finite {
        counts[(((x - lo) / w) as usize).min(bins - 1)] += 1;
    }
    let bars = counts
        .into_iter()
        .enumerate()
        .map(|(i, c)| (lo + i as f64 * w, c as f64))
        .collect();
    (bars, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_have_no_negative_zero_and_few_digits() {
        assert_eq!(tick(-0.0), "0");
        assert_eq!(tick(-1e-17), "0");
        assert_eq!(tick(0.25), "0.25");
        assert_eq!(tick(180.0), "180");
        assert_eq!(tick(-135.0), "-135");
        assert_eq!(tick(2.5e-7), "2.5e-7");
        assert_eq!(log_tick(1e-20), "1e-20");
        assert_eq!(log_tick(0.01), "0.01");
    }

    #[test]
    fn gaps_split_lines() {
        let p = [(0.0, 1.0), (1.0, f64::NAN), (2.0, 2.0), (3.0, 3.0)];
        let s = segments(&p, |q| q.1.is_finite());
        assert_eq!(s, vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]);
    }

    #[test]
    fn log_ranges_are_whole_decades_and_drop_non_positive_values() {
        let mut f = Figure::new("e", "e", "t (s)", "e (deg)");
        f.y_log = true;
        f.series.push(Series::new(
            "e",
            vec![(0.0, 0.0), (0.5, 3e-4), (1.0, 120.0)],
            Colour::Palette(0),
            Style::Line,
        ));
        let (_, y) = f.ranges();
        assert!(
            (y.0 - 1e-4).abs() < 1e-18 && (y.1 - 1e3).abs() < 1e-9,
            "{y:?}"
        );
    }

    #[test]
    fn equal_axes_give_the_same_scale_on_both() {
        let mut f = Figure::new("g", "g", "x (m)", "z (m)");
        f.equal_axes = true;
        f.series.push(Series::new(
            "p",
            vec![(0.0, 0.0), (0.1, 2.0)],
            Colour::Palette(0),
            Style::Line,
        ));
        let (x, y) = f.ranges();
        let (w, h) = plot_area();
        assert!(((x.1 - x.0) / w - (y.1 - y.0) / h).abs() < 1e-12);
    }

    #[test]
    fn histogram_counts_every_finite_value_once() {
        let v = [0.0, 0.1, 0.2, 0.9, 1.0, f64::NAN];
        let (bars, w) = histogram(&v, 5);
        assert_eq!(bars.len(), 5);
        assert!((w - 0.2).abs() < 1e-12);
        assert_eq!(bars.iter().map(|b| b.1).sum::<f64>(), 5.0);
        assert_eq!(bars[4].1, 2.0, "the maximum goes into the last bin");
    }

    #[test]
    fn unwrap_removes_two_pi_jumps_across_gaps() {
        let v = [3.0, -3.0, f64::NAN, -2.9];
        let u = unwrap_angle(&v);
        assert!((u[1] - (-3.0 + std::f64::consts::TAU)).abs() < 1e-12);
        assert!(u[2].is_nan());
        assert!((u[3] - (-2.9 + std::f64::consts::TAU)).abs() < 1e-12);
    }

    #[test]
    fn a_figure_renders_png_and_svg() {
        let dir = tempfile::tempdir().unwrap();
        let mut f = Figure::new("t", "Test", "time (s)", "angle (deg)");
        f.series.push(Series::new(
            "a",
            vec![(0.0, 1.0), (1.0, 2.0)],
            Colour::Palette(0),
            Style::Line,
        ));
        f.series.push(Series::new(
            "b",
            vec![(0.0, 2.0), (1.0, 1.0)],
            Colour::Palette(1),
            Style::Dashed,
        ));
        f.markers.push(Marker::VLine {
            x: 0.5,
            label: "fire".into(),
            colour: Colour::Guide,
        });
        let [png, svg] = f.render(dir.path()).unwrap();
        assert!(std::fs::metadata(png).unwrap().len() > 1000);
        let text = std::fs::read_to_string(svg).unwrap();
        assert!(text.contains("<svg") && text.contains("Test") && text.contains("fire"));
    }
}
