//! Runs of a system file or of a single FMU, wiring the master to its observers and writing
//! `results.csv`, `summary.json` and plots.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::error::{Error, Result};
use crate::fmi2::ImportedFmu;
use crate::master::{Algorithm, CoSimMaster, Experiment, Manipulator, Observer, RunReport};
use crate::observer::{write_plot, FlipSummary, FlipSummaryObserver, TimeSeriesRecorder};
use crate::system::{LoadedSystem, SystemFile};
use crate::unit::{FmuUnit, SimulationUnit, Value};

/// The result of a system run.
#[derive(Debug)]
pub struct SystemOutcome {
    /// How the master's run ended.
    pub report: RunReport,
    /// The flip summary, if the system asked for it.
    pub flip: Option<FlipSummary>,
    /// The recorded time series.
    pub recorder: TimeSeriesRecorder,
    /// Wall-clock seconds of the stepping loop.
    pub wall_s: f64,
    /// The summary as JSON.
    pub summary_json: serde_json::Value,
}

/// Runs a system file (TOML, or an SSP 1.0 archive `*.ssp`: [`crate::ssp`]); with `out` writes
/// `results.csv`, `summary.json` and PNG plots there. `overrides` are `unit.variable=value`
/// start values applied after the file's.
pub fn run_system(
    path: &Path,
    out: Option<&Path>,
    overrides: &[(String, String, toml::Value)],
    plots: bool,
) -> Result<SystemOutcome> {
    // An SSP is unpacked for the run; its directory goes when the run ends.
    let (file, _ssp) = if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("ssp"))
    {
        let ssp = crate::ssp::import(path)?;
        (ssp.file.clone(), Some(ssp))
    } else {
        (SystemFile::read(path)?, None)
    };
    let LoadedSystem {
        mut master,
        file,
        fmus,
    } = LoadedSystem::load_with_hil(path, file, overrides, out.unwrap_or(Path::new(".")))?;
    let mut recorder = TimeSeriesRecorder::new(master.units(), &file.record, true)?;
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
            "plant",
            "controller",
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
        if plots {
            write_system_plots(&file, &recorder, dir)?;
        }
    }
    Ok(SystemOutcome {
        report,
        flip,
        recorder,
        wall_s,
        summary_json,
    })
}

fn write_system_plots(file: &SystemFile, rec: &TimeSeriesRecorder, dir: &Path) -> Result<()> {
    if file.plots.is_empty() {
        let names: Vec<String> = rec
            .columns
            .iter()
            .filter(|c| matches!(c.data, crate::observer::ColumnData::Numeric(_)))
            .take(6)
            .map(|c| c.name.clone())
            .collect();
        return write_plot(
            rec,
            &names,
            false,
            false,
            "results",
            &dir.join("results.png"),
        );
    }
    for p in &file.plots {
        for v in &p.variables {
            if rec.numeric(v).is_none() {
                return Err(Error::Usage(format!(
                    "plot '{}': {v} is not a recorded numeric variable; add it to record",
                    p.name
                )));
            }
        }
        write_plot(
            rec,
            &p.variables,
            p.degrees,
            p.unwrap,
            &p.name,
            &dir.join(format!("{}.png", p.name)),
        )?;
    }
    Ok(())
}

/// Inputs from a CSV file (first column `time`, then input names), held piecewise constant.
#[derive(Debug, Clone)]
pub struct CsvInput {
    times: Vec<f64>,
    columns: Vec<(usize, Vec<Value>)>,
    unit: usize,
}

impl CsvInput {
    /// Reads `path` for the inputs of `units[unit]`.
    pub fn read(path: &Path, units: &[Box<dyn SimulationUnit>], unit: usize) -> Result<CsvInput> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let bad = |detail: String| Error::SystemFile {
            path: path.to_path_buf(),
            detail,
        };
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header: Vec<&str> = lines
            .next()
            .ok_or_else(|| bad("empty input file".into()))?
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
            if u.variables()[idx].causality != crate::fmi2::Causality::Input {
                return Err(bad(format!("column '{name}' is not an input of the FMU")));
            }
            columns.push((idx, Vec::new()));
        }
        let mut times = Vec::new();
        for (row, line) in lines.enumerate() {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if cells.len() != header.len() {
                return Err(bad(format!(
                    "row {}: {} cells, header has {}",
                    row + 2,
                    cells.len(),
                    header.len()
                )));
            }
            let t: f64 = cells[0].parse().map_err(|_| {
                bad(format!(
                    "row {}: time '{}' is not a number",
                    row + 2,
                    cells[0]
                ))
            })?;
            if times.last().is_some_and(|&p| t < p) {
                return Err(bad(format!("row {}: time {t} goes backwards", row + 2)));
            }
            times.push(t);
            for (k, (idx, col)) in columns.iter_mut().enumerate() {
                let var = &u.variables()[*idx];
                let v = Value::parse(var.kind, cells[k + 1]).ok_or_else(|| Error::BadValue {
                    unit: u.name().into(),
                    variable: var.name.clone(),
                    value: cells[k + 1].into(),
                    kind: var.kind.name().into(),
                })?;
                col.push(v);
            }
        }
        Ok(CsvInput {
            times,
            columns,
            unit,
        })
    }
}

impl Manipulator for CsvInput {
    fn apply(&mut self, t: f64, units: &mut [Box<dyn SimulationUnit>]) -> Result<()> {
        let row = match self.times.partition_point(|&x| x <= t + 1e-12) {
            0 => return Ok(()),
            n => n - 1,
        };
        for (idx, col) in &self.columns {
            units[self.unit].set_value(*idx, &col[row])?;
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
    let fmu = ImportedFmu::open(fmu_path)?;
    let de = fmu
        .model_description()
        .default_experiment
        .clone()
        .unwrap_or_default();
    let start_time = opts.start_time.or(de.start_time).unwrap_or(0.0);
    let stop_time = opts.stop_time.or(de.stop_time).unwrap_or(start_time + 1.0);
    let step_size = opts
        .step_size
        .or(de.step_size)
        .unwrap_or((stop_time - start_time) / 500.0);
    let name = fmu.model_description().model_name.clone();
    let unit: Box<dyn SimulationUnit> = Box::new(FmuUnit::new(&fmu, &name, opts.logging)?);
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
        let var = &u.variables()[idx];
        let value = Value::parse(var.kind, v).ok_or_else(|| Error::BadValue {
            unit: name.clone(),
            variable: n.clone(),
            value: v.clone(),
            kind: var.kind.name().into(),
        })?;
        u.set_value(idx, &value)?;
    }
    master.initialize()?;
    let specs: Vec<String> = opts.record.iter().map(|r| format!("{name}.{r}")).collect();
    let mut recorder = TimeSeriesRecorder::new(master.units(), &specs, false)?;
    if let Some(path) = &opts.output {
        recorder.stream_to(path)?;
    }
    let mut input = match &opts.input {
        Some(p) => Some(CsvInput::read(p, master.units(), 0)?),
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
