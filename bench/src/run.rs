//! Runs of a system file or of a single FMU, wiring the master to its observers and writing
//! `results.csv`, `summary.json` and plots.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::error::{Error, Result};
use crate::figures::flip::{FlipParameters, FlipRun};
use crate::figures::{self, Figure};
use crate::fmu::Fmu;
use crate::master::{Algorithm, CoSimMaster, Experiment, Manipulator, Observer, RunReport};
use crate::observer::{FlipSummary, FlipSummaryObserver, TimeSeriesRecorder};
use crate::report::{PageFigure, Provenance, Report};
use crate::system::{LoadedSystem, SystemFile};
use crate::unit::{SimulationUnit, Value};

/// The result of a system run.
#[derive(Debug)]
pub struct SystemOutcome {
    /// How the master's run ended.
    pub report: RunReport,
    /// The flip summary, if the system asked for it.
    pub flip: Option<FlipSummary>,
    /// The recorded time series.
    pub recorder: TimeSeriesRecorder,
    /// Wall-clock seconds of the stepping loop, with the recorder's last rows written.
    pub wall_s: f64,
    /// The summary as JSON.
    pub summary_json: serde_json::Value,
    /// A unit's own failure that ended the run (a HIL abort), reported after the results.
    pub failure: Option<Error>,
}

/// How [`run_system`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunOptions {
    /// Draw the figures (with an output directory).
    pub plots: bool,
    /// Run the HIL units' pre-flight check before their release (where `[unit.hil.preflight]`
    /// enables it, the default); false skips it (`run --skip-preflight`).
    pub preflight: bool,
}

impl RunOptions {
    /// Figures and pre-flight checks.
    pub const FULL: RunOptions = RunOptions {
        plots: true,
        preflight: true,
    };
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions::FULL
    }
}

/// Runs a system file (TOML, or an SSP 1.0 archive `*.ssp`: [`crate::ssp`]); with `out` writes
/// `results.csv`, `summary.json`, `run.json` (provenance, figure parameters) and `report.html`
/// there, and with `plots` the figures (`figures/*.png`, `*.svg`: [`crate::figures`]). `overrides` are `unit.variable=value`
/// start values applied after the file's.
pub fn run_system(
    path: &Path,
    out: Option<&Path>,
    overrides: &[(String, String, toml::Value)],
    plots: bool,
) -> Result<SystemOutcome> {
    run_system_with(
        path,
        out,
        overrides,
        &RunOptions {
            plots,
            ..RunOptions::FULL
        },
    )
}

/// [`run_system`] with every option (`run --skip-preflight` turns the HIL pre-flight check
/// off).
pub fn run_system_with(
    path: &Path,
    out: Option<&Path>,
    overrides: &[(String, String, toml::Value)],
    options: &RunOptions,
) -> Result<SystemOutcome> {
    let plots = options.plots;
    // An SSP is unpacked for the run; its directory goes when the run ends.
    let (mut file, _ssp) = if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("ssp"))
    {
        let ssp = crate::ssp::import(path)?;
        (ssp.file.clone(), Some(ssp))
    } else {
        (SystemFile::read(path)?, None)
    };
    if !options.preflight {
        for hil in file.units.iter_mut().filter_map(|u| u.hil.as_mut()) {
            hil.preflight.enabled = false;
        }
    }
    let LoadedSystem {
        mut master,
        file,
        fmus,
    } = LoadedSystem::load_with_hil(path, file, overrides, out.unwrap_or(Path::new(".")))?;
    let flip_run = file.summary.as_deref() == Some("flip");
    let mut record = file.record.clone();
    if flip_run && !record.is_empty() {
        let hil: Vec<&str> = file
            .units
            .iter()
            .filter(|u| u.hil.is_some())
            .map(|u| u.name.as_str())
            .collect();
        record.extend(figure_variables(master.units(), &file.flip, &hil));
    }
    let mut recorder = TimeSeriesRecorder::new(master.units(), &record, true)?;
    recorder.reserve(master.experiment().steps().saturating_add(1));
    if plots {
        // Before the run (a HIL flight cannot be repeated for a typo in a plot).
        check_plots(path, &file, &recorder, flip_run)?;
    }
    if let Some(dir) = out {
        // Rows go to disk as they are taken; the directory must be writable before a (real)
        // run starts.
        std::fs::create_dir_all(dir).map_err(|e| Error::Output {
            path: dir.to_path_buf(),
            detail: e.to_string(),
        })?;
        recorder.stream_to(&dir.join("results.csv"))?;
    }
    let mut flip = match file.summary.as_deref() {
        Some("flip") => Some(FlipSummaryObserver::new(
            master.units(),
            &file.flip.plant,
            &file.flip.controller,
        )?),
        _ => None,
    };
    let started = Instant::now();
    let report = {
        let mut observers: Vec<&mut dyn Observer> = vec![&mut recorder];
        if let Some(f) = flip.as_mut() {
            observers.push(f);
        }
        master.run(&mut observers, &mut [])?
    };
    // The results' last rows are written and flushed (their writer thread joined) inside the
    // timed loop: `wall_s` is the run with its recording.
    recorder.finish()?;
    let wall_s = started.elapsed().as_secs_f64();
    let simulated = report.end_time - file.start_time;
    let flip = match flip.as_mut() {
        Some(f) => {
            f.finish(master.units_mut(), &report, wall_s, simulated)?;
            Some(f.summary.clone())
        }
        None => None,
    };
    let mut summary_json = match &flip {
        Some(s) => serde_json::to_value(s).unwrap_or_default(),
        None => serde_json::json!({
            "steps": report.steps,
            "wall_s": wall_s,
            "steps_per_s": if wall_s > 0.0 { report.steps as f64 / wall_s } else { 0.0 },
            "end_time": report.end_time,
            "ended_early": report.ended_early,
            "rollbacks": report.rollbacks,
        }),
    };
    // Units' own reports (the HIL session's timing, counts and abort reason) by unit name.
    for u in master.units() {
        if let (Some(r), Some(obj)) = (u.run_report(), summary_json.as_object_mut()) {
            obj.insert(u.name().to_string(), r);
        }
    }
    let failure = master.units().iter().find_map(|u| u.failure());
    let params = flip
        .is_some()
        .then(|| FlipParameters::read(master.units_mut(), &file.flip));
    // The units of measure of the recorded columns, for the y labels of `[[plot]]`s.
    let units_of: std::collections::HashMap<String, String> = if plots && out.is_some() {
        recorder
            .columns
            .iter()
            .filter_map(|c| {
                let v = master.units()[c.unit]
                    .variables()
                    .iter()
                    .find(|v| v.name == c.variable)?;
                Some((c.name.clone(), v.unit.clone()?))
            })
            .collect()
    } else {
        Default::default()
    };
    let provenance = Provenance::now(
        file.units
            .iter()
            .filter(|u| u.kind.as_deref() != Some("hil"))
            .zip(&fmus)
            .map(|(u, f)| {
                (
                    u.name.clone(),
                    f.path().display().to_string(),
                    f.token().to_string(),
                )
            })
            .collect(),
    );
    drop(master);
    drop(fmus);
    recorder.finish()?;
    if let Some(dir) = out {
        let summary_path = dir.join("summary.json");
        let text = serde_json::to_string_pretty(&summary_json).unwrap_or_default();
        std::fs::write(&summary_path, text + "\n").map_err(|e| Error::Output {
            path: summary_path.clone(),
            detail: e.to_string(),
        })?;
        let figures = if plots {
            run_figures(&file, &recorder, &summary_json, params.clone(), |n| {
                units_of.get(n).cloned()
            })?
        } else {
            Vec::new()
        };
        write_report(
            dir,
            path,
            &summary_json,
            &figures,
            params.as_ref(),
            &file.flip,
            &provenance,
        )?;
    }
    Ok(SystemOutcome {
        report,
        flip,
        recorder,
        wall_s,
        summary_json,
        failure,
    })
}

/// Every `[[plot]]` variable is a recorded numeric column, and no `[[plot]]` takes the name of a
/// figure the bench draws itself.
fn check_plots(path: &Path, file: &SystemFile, rec: &TimeSeriesRecorder, flip: bool) -> Result<()> {
    let bad = |detail: String| Error::SystemFile {
        path: path.to_path_buf(),
        detail,
    };
    for p in &file.plots {
        if flip && figures::BUILT_IN.contains(&p.name.as_str()) {
            return Err(bad(format!(
                "[[plot]] '{}': a flip run draws a figure of that name itself (built in: {}); \
                 give this plot another name",
                p.name,
                figures::BUILT_IN.join(", ")
            )));
        }
        for v in &p.variables {
            if rec.numeric(v).is_none() {
                let recorded: Vec<&str> = rec.columns.iter().map(|c| c.name.as_str()).collect();
                return Err(bad(format!(
                    "[[plot]] '{}': {v} is not a recorded numeric variable (recorded: {}); add it to record or fix the name",
                    p.name,
                    recorded.join(", ")
                )));
            }
        }
    }
    Ok(())
}

/// The variables the built-in figures read that these units have ([`figures::flip::RECORDED`]
/// of the units in the flip's roles, the `mocap_age` of the HIL units `hil`).
fn figure_variables(
    units: &[Box<dyn SimulationUnit>],
    roles: &crate::system::FlipUnits,
    hil: &[&str],
) -> Vec<String> {
    let mut names: Vec<String> = figures::flip::RECORDED
        .iter()
        .filter_map(|(role, var)| roles.qualify(&format!("{role}.{var}")))
        .collect();
    names.extend(hil.iter().map(|u| format!("{u}.mocap_age")));
    names
        .into_iter()
        .filter(|n| {
            // Where the unit has it and measures it (an external robot has no gear sensor).
            crate::system::split_qualified(n).is_some_and(|(u, v)| {
                crate::system::resolve_variable(units, &u, &v)
                    .is_ok_and(|(i, _)| units[i].measures(&v))
            })
        })
        .collect()
}

/// The figures of a run: the flip's (with its parameters), each HIL unit's timing (from its
/// session log), the system file's `[[plot]]`s; a plot of the first recorded columns if none.
fn run_figures(
    file: &SystemFile,
    rec: &TimeSeriesRecorder,
    summary: &serde_json::Value,
    params: Option<FlipParameters>,
    unit_of: impl Fn(&str) -> Option<String>,
) -> Result<Vec<Figure>> {
    let mut out = Vec::new();
    if let Some(params) = params {
        let run = FlipRun::from_recorder("run", rec, &file.flip, params, summary.clone());
        out.extend(figures::flip::figures(std::slice::from_ref(&run)));
    }
    for u in &file.units {
        let (Some(hil), Some(log)) = (
            &u.hil,
            summary
                .get(&u.name)
                .and_then(|r| r.get("log"))
                .and_then(serde_json::Value::as_str),
        ) else {
            continue;
        };
        let log = figures::hil::SessionLog::read(Path::new(log))?;
        let age = rec.numeric(&format!("{}.mocap_age", u.name)).map(|a| {
            rec.time
                .iter()
                .zip(a)
                .map(|(&t, &x)| (t - file.start_time, x))
                .collect()
        });
        out.extend(figures::hil::figures(&log, 1.0 / hil.mocap_rate_hz, age));
    }
    for p in &file.plots {
        out.push(figures::system_plot(p, rec, &unit_of));
    }
    if out.is_empty() {
        let spec = crate::system::PlotSpec {
            name: "results".into(),
            variables: rec
                .columns
                .iter()
                .filter(|c| matches!(c.data, crate::observer::ColumnData::Numeric(_)))
                .take(6)
                .map(|c| c.name.clone())
                .collect(),
            degrees: false,
            unwrap: false,
        };
        let mut f = figures::system_plot(&spec, rec, &unit_of);
        f.title = "Recorded results".into();
        f.caption = "The first recorded numeric columns (the system file has no [[plot]]).".into();
        out.push(f);
    }
    Ok(out.into_iter().filter(Figure::has_data).collect())
}

/// What `run.json` holds: what a later `compare` needs to draw the run again.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct RunRecord {
    /// Where the results came from.
    pub provenance: Provenance,
    /// The system file (as given on the command line).
    pub system: String,
    /// The flip figures' guides, for flip runs.
    pub flip_parameters: Option<FlipParameters>,
    /// The units in the flip's roles (absent in runs of earlier versions: the defaults).
    #[serde(default)]
    pub flip_units: crate::system::FlipUnits,
    /// The figures drawn (names, under `figures/`).
    pub figures: Vec<String>,
}

/// Renders `figures` into `dir/figures/` and writes `run.json` and `report.html`.
fn write_report(
    dir: &Path,
    system: &Path,
    summary: &serde_json::Value,
    figures: &[Figure],
    params: Option<&FlipParameters>,
    roles: &crate::system::FlipUnits,
    provenance: &Provenance,
) -> Result<()> {
    let fig_dir = dir.join("figures");
    if !figures.is_empty() {
        std::fs::create_dir_all(&fig_dir).map_err(|e| Error::output(&fig_dir, e))?;
    }
    let mut page = Vec::new();
    for f in figures {
        f.render(&fig_dir)?;
        page.push(PageFigure::from(f));
    }
    let record = RunRecord {
        provenance: provenance.clone(),
        system: system.display().to_string(),
        flip_parameters: params.cloned(),
        flip_units: roles.clone(),
        figures: figures.iter().map(|f| f.name.clone()).collect(),
    };
    let run_json = dir.join("run.json");
    std::fs::write(
        &run_json,
        serde_json::to_string_pretty(&record).unwrap_or_default() + "\n",
    )
    .map_err(|e| Error::output(&run_json, e))?;
    let name = system
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    Report {
        title: format!("harpoon-bench run {name}"),
        headline: crate::report::run_headline(summary),
        summary_file: "summary.json".into(),
        summary: crate::report::run_rows(summary),
        figures: page,
        tables: Vec::new(),
        listings: Vec::new(),
        system_file: std::fs::read_to_string(system)
            .ok()
            .map(|t| (system.display().to_string(), t)),
        provenance: Some(provenance.clone()),
    }
    .write(dir)?;
    Ok(())
}

/// How an input CSV's rows become input values between rows.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum InputInterpolation {
    /// As fmusim and FMPy: continuous Real inputs linear between rows (a repeated time is a
    /// step: the later row holds from it on), discrete, Integer and Boolean inputs held.
    #[default]
    Linear,
    /// Every input held from its row until the next (piecewise constant).
    Hold,
}

/// Inputs from a CSV file (first column `time`, then input names), applied at each
/// communication point like FMPy does: before the first row the first row's values, after the
/// last the last row's, in between per [`InputInterpolation`].
#[derive(Debug, Clone)]
pub struct CsvInput {
    times: Vec<f64>,
    /// Variable index, whether it is interpolated linearly, one value per row.
    columns: Vec<(usize, bool, Vec<Value>)>,
    unit: usize,
}

/// FMPy's time comparison (`math.isclose`, relative tolerance 1e-9).
fn same_time(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

impl CsvInput {
    /// Reads `path` for the inputs of `units[unit]`, whose FMU says which inputs are continuous
    /// Reals or Floats (interpolated under [`InputInterpolation::Linear`]).
    pub fn read(
        path: &Path,
        units: &[Box<dyn SimulationUnit>],
        unit: usize,
        fmu: &Fmu,
        interpolation: InputInterpolation,
    ) -> Result<CsvInput> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let bad = |detail: String| Error::SystemFile {
            path: path.to_path_buf(),
            detail,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let header: Vec<&str> = lines
            .next()
            .ok_or_else(|| bad("empty input file".into()))?
            .1
            .split(',')
            .map(|s| s.trim().trim_matches('"'))
            .collect();
        if header.first() != Some(&"time") {
            return Err(bad("the first column must be 'time'".into()));
        }
        let u = &units[unit];
        let mut columns = Vec::new();
        for name in &header[1..] {
            let idx = u.variable_index(name)?;
            let var = &u.variables()[idx];
            if var.causality != crate::fmi2::Causality::Input {
                return Err(bad(format!("column '{name}' is not an input of the FMU")));
            }
            let continuous = fmu.is_continuous_float(name);
            let linear = continuous && interpolation == InputInterpolation::Linear;
            columns.push((idx, linear, Vec::new()));
        }
        let mut times = Vec::new();
        for (line_index, line) in lines {
            let row = line_index + 1;
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if cells.len() != header.len() {
                return Err(bad(format!(
                    "row {row}: {} cells, header has {}",
                    cells.len(),
                    header.len()
                )));
            }
            let t: f64 = cells[0]
                .parse()
                .ok()
                .filter(|t: &f64| t.is_finite())
                .ok_or_else(|| bad(format!("row {row}: time '{}' is not a number", cells[0])))?;
            if times.last().is_some_and(|&p| t < p) {
                return Err(bad(format!("row {row}: time {t} goes backwards")));
            }
            times.push(t);
            for (k, (idx, _, col)) in columns.iter_mut().enumerate() {
                let var = &u.variables()[*idx];
                let cell = cells[k + 1];
                let kind = u.variable_type(*idx);
                let v = Value::parse(kind, cell).ok_or_else(|| Error::BadValue {
                    unit: u.name().into(),
                    variable: var.name.clone(),
                    value: format!("{cell}' (row {row} of {}", path.display()),
                    kind: kind.name().into(),
                })?;
                if v.as_f64().is_some_and(|x| !x.is_finite()) {
                    return Err(bad(format!(
                        "row {row}, column '{}': {cell} is not a finite number; inputs must be finite",
                        var.name
                    )));
                }
                col.push(v);
            }
        }
        Ok(CsvInput {
            times,
            columns,
            unit,
        })
    }

    /// The value of column `col` at `t`.
    fn value_at(&self, t: f64, col: &[Value], linear: bool) -> Value {
        let n = self.times.len();
        // Rows at or before t (a time within FMPy's tolerance counts as reached).
        let reached = self.times.partition_point(|&x| x < t || same_time(x, t));
        if reached == 0 || n == 1 {
            return col[0].clone();
        }
        if reached == n || !linear || same_time(self.times[reached - 1], t) {
            return col[reached - 1].clone();
        }
        let (t0, t1) = (self.times[reached - 1], self.times[reached]);
        match (&col[reached - 1], &col[reached]) {
            (Value::Real(v0), Value::Real(v1)) => {
                let w0 = (t1 - t) / (t1 - t0);
                Value::Real(w0 * v0 + (1.0 - w0) * v1)
            }
            (v0, _) => v0.clone(),
        }
    }
}

impl Manipulator for CsvInput {
    fn apply(&mut self, t: f64, units: &mut [Box<dyn SimulationUnit>]) -> Result<()> {
        if self.times.is_empty() {
            return Ok(());
        }
        for (idx, linear, col) in &self.columns {
            let v = self.value_at(t, col, *linear);
            units[self.unit].set_value(*idx, &v)?;
        }
        Ok(())
    }
}

/// Options of a single-FMU simulation (`harpoon-bench simulate`).
#[derive(Debug, Clone, Default)]
pub struct SimulateOptions {
    /// Start time (default: DefaultExperiment or 0).
    pub start_time: Option<f64>,
    /// Stop time (default: DefaultExperiment or 1).
    pub stop_time: Option<f64>,
    /// Step size (default: DefaultExperiment or (stop-start)/500).
    pub step_size: Option<f64>,
    /// Start values `NAME=VALUE`.
    pub start_values: Vec<(String, String)>,
    /// Input CSV.
    pub input: Option<PathBuf>,
    /// How the input CSV is interpolated between rows.
    pub interpolation: InputInterpolation,
    /// Recorded variables (default: all outputs).
    pub record: Vec<String>,
    /// Ask the FMU to log.
    pub logging: bool,
    /// The CSV the rows are streamed to as they are taken, if any.
    pub output: Option<PathBuf>,
}

/// Simulates one FMU and returns the recorded series and report.
pub fn simulate_fmu(
    fmu_path: &Path,
    opts: &SimulateOptions,
) -> Result<(TimeSeriesRecorder, RunReport)> {
    let fmu = Fmu::open(fmu_path)?;
    let de = fmu.default_experiment();
    let start_time = opts.start_time.or(de.start_time).unwrap_or(0.0);
    let stop_time = opts.stop_time.or(de.stop_time).unwrap_or(start_time + 1.0);
    let step_size = opts
        .step_size
        .or(de.step_size)
        .unwrap_or((stop_time - start_time) / 500.0);
    let name = fmu.model_name().to_string();
    for (n, v) in &opts.start_values {
        let number = v.trim().parse::<f64>().ok();
        fmu.check_start_value(&name, n, number)?;
    }
    let unit: Box<dyn SimulationUnit> = fmu.unit(&name, opts.logging)?;
    let experiment = Experiment {
        start_time,
        stop_time,
        step_size,
        algorithm: Algorithm::Feedthrough,
        order: vec![0],
        rollback: false,
    };
    let mut master = CoSimMaster::new(vec![unit], &[], experiment)?;
    master.setup()?;
    for (n, v) in &opts.start_values {
        let u = &mut master.units_mut()[0];
        let idx = u.variable_index(n)?;
        let kind = u.variable_type(idx);
        let value = Value::parse(kind, v).ok_or_else(|| Error::BadValue {
            unit: name.clone(),
            variable: n.clone(),
            value: v.clone(),
            kind: kind.name().into(),
        })?;
        u.set_value(idx, &value)?;
    }
    master.initialize()?;
    let specs: Vec<String> = opts.record.iter().map(|r| format!("{name}.{r}")).collect();
    let mut recorder = TimeSeriesRecorder::new(master.units(), &specs, false)?;
    recorder.reserve(master.experiment().steps().saturating_add(1));
    if let Some(path) = &opts.output {
        recorder.stream_to(path)?;
    }
    let mut input = match &opts.input {
        Some(p) => Some(CsvInput::read(
            p,
            master.units(),
            0,
            &fmu,
            opts.interpolation,
        )?),
        None => None,
    };
    let report = {
        let mut manipulators: Vec<&mut dyn Manipulator> = Vec::new();
        if let Some(i) = input.as_mut() {
            manipulators.push(i);
        }
        master.run(&mut [&mut recorder], &mut manipulators)?
    };
    recorder.finish()?;
    Ok((recorder, report))
}
