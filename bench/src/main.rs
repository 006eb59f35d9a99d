//! `harpoon-bench`: run co-simulation systems, simulate or inspect single FMUs.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use harpoon_bench::fmi2::import::FmuListing;
use harpoon_bench::fmu::{inspect, Listing};
use harpoon_bench::run::{run_system_with, simulate_fmu, RunOptions, SimulateOptions};
use harpoon_bench::Error;

#[derive(Parser)]
#[command(
    name = "harpoon-bench",
    version,
    about = "FMI 2.0 co-simulation bench for the Harpoon FMUs"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a system file; writes DIR/results.csv, summary.json, run.json, the figures
    /// (DIR/figures/*.png, *.svg) and DIR/report.html.
    Run {
        /// The system file (TOML), or an SSP 1.0 archive (*.ssp).
        system: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Extra start value `unit.variable=value` (repeatable).
        #[arg(long = "set", value_name = "UNIT.NAME=VALUE")]
        set: Vec<String>,
        /// Start values for UNIT from FILE's `[unit.start]` table, e.g. the model.toml of
        /// `fit` for the controller (repeatable; applied before `--set`).
        #[arg(long = "start-file", value_name = "UNIT=FILE")]
        start_file: Vec<String>,
        /// Skip the figures (report.html is still written, without them).
        #[arg(long, alias = "no-figures")]
        no_plots: bool,
        /// Release a HIL robot without the pre-flight check (for experts: the check is what
        /// catches an up-axis mismatch, a silent robot or a slow link before the release).
        #[arg(long)]
        skip_preflight: bool,
    },
    /// Check a HIL system before a release, without arming the robot: motion capture streaming
    /// and its rate, the rigid body seen and tracked, the pose against the release attitude,
    /// the robot's answer and the link round trip (pings, p50/p99 over a second), its status,
    /// and its clock. Prints each check with PASS/FAIL; exits 0 only if all pass, else with
    /// the first failure's HIL exit code (8 connect / rigid body, 10 robot, 11 attitude).
    Preflight {
        /// The system file (TOML) with a `kind = "hil"` unit.
        system: PathBuf,
        /// Write DIR/preflight.json and the check's session log DIR/preflight-session.csv.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Simulate a single FMU (fmusim/FMPy style); CSV with `time` then the outputs.
    Simulate {
        /// The FMU.
        fmu: PathBuf,
        /// Start time (default: the FMU's DefaultExperiment, else 0).
        #[arg(long, allow_negative_numbers = true)]
        start_time: Option<f64>,
        /// Stop time (default: the FMU's DefaultExperiment, else start + 1).
        #[arg(long, allow_negative_numbers = true)]
        stop_time: Option<f64>,
        /// Communication step (default: the FMU's DefaultExperiment).
        #[arg(long, allow_negative_numbers = true, alias = "output-interval")]
        step_size: Option<f64>,
        /// Output CSV file.
        #[arg(long, alias = "output-file")]
        output: PathBuf,
        /// Start value NAME=VALUE (repeatable).
        #[arg(long = "start", value_name = "NAME=VALUE")]
        start: Vec<String>,
        /// Input CSV (time first, then input names): continuous Real inputs linear between
        /// rows (a repeated time is a step), discrete, Integer and Boolean inputs held.
        #[arg(long, alias = "input-file")]
        input: Option<PathBuf>,
        /// Hold every input piecewise constant between rows (no interpolation).
        #[arg(long, requires = "input")]
        hold_inputs: bool,
        /// Record only these variables (repeatable; default all outputs).
        #[arg(long)]
        record: Vec<String>,
        /// Turn the FMU's debug logging on (messages go to stderr).
        #[arg(long)]
        log: bool,
    },
    /// Monte Carlo sweep of a flip system over its [sweep] spreads, on all cores.
    Sweep {
        /// The system file (TOML) with a [sweep] table.
        system: PathBuf,
        /// Number of samples of the whole sweep (all shards together).
        #[arg(long)]
        samples: u64,
        /// Run only shard K of N (1-based), e.g. $SLURM_ARRAY_TASK_ID/$N.
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
        /// Output directory (samples.csv, sweep.json, table.txt, system.toml, figures/, report.html).
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Merge the samples.csv of sweep shards (files or their directories).
    Merge {
        /// Shard outputs: samples.csv files or directories holding one.
        inputs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Write a system file as an SSP 1.0 archive (SystemStructure.ssd, the FMUs under
    /// resources/, start values as parameter bindings), runnable by libcosim and by `run`.
    ExportSsp {
        /// The system file (TOML).
        system: PathBuf,
        /// The archive to write (*.ssp).
        #[arg(long)]
        out: PathBuf,
    },
    /// Overlay run directories (of `run`) on the same flip figures and tabulate the differences
    /// of their summaries: DIR/figures, compare.json, table.txt, report.html.
    Compare {
        /// Run directories (two or more); the first is the baseline of the differences.
        #[arg(num_args = 2.., required = true)]
        runs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Calibrate the robot from flights: estimate the plant's parameters from the logs of run
    /// directories (a HIL session log, or a simulated run's results) by replaying the logged
    /// commands on the LGVI model; writes DIR/fit.json, model.toml, figures/ and report.html.
    Fit {
        /// Run directories (one or more flights).
        #[arg(num_args = 1.., required = true)]
        runs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Parameters to estimate, comma separated (the plant FMU's names, and `delay_ms`);
        /// default J_body_yy,m_app,servo_kv,delay_ms. The others stay at harpoon-v2's values.
        #[arg(long, value_delimiter = ',')]
        free: Vec<String>,
        /// Also tune the controller for the fitted robot: its gains and `loop_delay` chosen by
        /// flying the fitted model in simulation, with the flights' noise, frame loss and
        /// delay (about 1-2 s); model.toml's controller block then holds them.
        #[arg(long)]
        tune: bool,
    },
    /// Print an FMU's model description.
    Info {
        /// The FMU.
        fmu: PathBuf,
    },
}

fn split_assignment(s: &str) -> Result<(String, String), Error> {
    s.split_once('=')
        .map(|(a, b)| (a.trim().to_string(), b.trim().to_string()))
        .filter(|(a, _)| !a.is_empty())
        .ok_or_else(|| Error::Usage(format!("'{s}' is not NAME=VALUE")))
}

fn toml_value(text: &str) -> toml::Value {
    if let Ok(i) = text.parse::<i64>() {
        toml::Value::Integer(i)
    } else if let Ok(x) = text.parse::<f64>() {
        toml::Value::Float(x)
    } else if let Ok(b) = text.parse::<bool>() {
        toml::Value::Boolean(b)
    } else {
        toml::Value::String(text.to_string())
    }
}

/// Writes to stdout; a closed pipe (`| head`) ends the output quietly instead of panicking.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let mut text = format!($($arg)*);
        text.push('\n');
        let mut stdout = std::io::stdout().lock();
        match stdout.write_all(text.as_bytes()).and_then(|()| stdout.flush()) {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {}
            Err(e) => eprintln!("harpoon-bench: warning: cannot write to stdout: {e}"),
            Ok(()) => {}
        }
    }};
}

fn print_info(path: &std::path::Path, listing: &FmuListing) {
    let md = &listing.model_description;
    out!("FMU:          {}", path.display());
    out!("FMI version:  {}", md.fmi_version);
    out!("model name:   {}", md.model_name);
    out!("GUID:         {}", md.guid);
    if let Some(d) = &md.description {
        out!("description:  {d}");
    }
    if let Some(g) = &md.generation_tool {
        out!("generated by: {g}");
    }
    out!(
        "binaries:     {}{}",
        if listing.platforms.is_empty() {
            "none".to_string()
        } else {
            listing.platforms.join(", ")
        },
        if listing.runs_here {
            " (runs here: linux64)"
        } else {
            "; no binaries/linux64 binary: it cannot run here (inspect only)"
        }
    );
    if let Some(cs) = &md.co_simulation {
        out!(
            "co-simulation: {} (variable step {}, get/set state {}, serialize {})",
            cs.model_identifier,
            cs.can_handle_variable_communication_step_size,
            cs.can_get_and_set_fmu_state,
            cs.can_serialize_fmu_state
        );
    }
    if let Some(de) = &md.default_experiment {
        let show = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_else(|| "-".into());
        out!(
            "default experiment: start {} stop {} step {} tolerance {}",
            show(de.start_time),
            show(de.stop_time),
            show(de.step_size),
            show(de.tolerance)
        );
    }
    out!("variables ({}):", md.model_variables.len());
    out!(
        "  {:<24} {:>6} {:<12} {:<20} {:<12} {:<10} description",
        "name",
        "vr",
        "type",
        "causality",
        "start",
        "unit"
    );
    for v in &md.model_variables {
        out!(
            "  {:<24} {:>6} {:<12} {:<20} {:<12} {:<10} {}",
            v.name,
            v.value_reference,
            v.kind().name(),
            format!("{:?}/{:?}", v.causality, v.variability),
            v.attributes.start.clone().unwrap_or_default(),
            v.attributes.unit.clone().unwrap_or_default(),
            v.description.clone().unwrap_or_default()
        );
    }
}

/// `info` of an FMI 3.0 FMU: the instantiation token, the Co-Simulation capabilities, every
/// variable with its type, dimensions, causality/variability/initial, start and unit.
fn print_info3(path: &std::path::Path, listing: &harpoon_bench::fmi3::import::FmuListing) {
    let md = &listing.model_description;
    out!("FMU:          {}", path.display());
    out!("FMI version:  {}", md.fmi_version);
    out!("model name:   {}", md.model_name);
    out!("instantiationToken: {}", md.instantiation_token);
    if let Some(d) = &md.description {
        out!("description:  {d}");
    }
    if let Some(g) = &md.generation_tool {
        out!("generated by: {g}");
    }
    out!(
        "binaries:     {}{}",
        if listing.platforms.is_empty() {
            "none".to_string()
        } else {
            listing.platforms.join(", ")
        },
        if listing.runs_here {
            " (runs here: x86_64-linux)"
        } else {
            "; no binaries/x86_64-linux binary: it cannot run here (inspect only)"
        }
    );
    if let Some(cs) = &md.co_simulation {
        out!(
            "co-simulation: {} (variable step {}, get/set state {}, serialize {}, event mode {}, early return {}{})",
            cs.model_identifier,
            cs.can_handle_variable_communication_step_size,
            cs.can_get_and_set_fmu_state,
            cs.can_serialize_fmu_state,
            cs.has_event_mode,
            cs.might_return_early_from_do_step || cs.can_return_early_after_intermediate_update,
            cs.fixed_internal_step_size
                .map(|h| format!(", fixed internal step {h}"))
                .unwrap_or_default()
        );
    }
    if let Some(de) = &md.default_experiment {
        let show = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_else(|| "-".into());
        out!(
            "default experiment: start {} stop {} step {} tolerance {}",
            show(de.start_time),
            show(de.stop_time),
            show(de.step_size),
            show(de.tolerance)
        );
    }
    out!("variables ({}):", md.model_variables.len());
    out!(
        "  {:<24} {:>6} {:<14} {:<36} {:<12} {:<10} description",
        "name",
        "vr",
        "type",
        "causality/variability/initial",
        "start",
        "unit"
    );
    for v in &md.model_variables {
        let dims = match md.shape(v) {
            Some(s) if !s.is_empty() => {
                format!(
                    "[{}]",
                    s.iter().map(u64::to_string).collect::<Vec<_>>().join(",")
                )
            }
            Some(_) => String::new(),
            None => "[?]".into(),
        };
        out!(
            "  {:<24} {:>6} {:<14} {:<36} {:<12} {:<10} {}",
            v.name,
            v.value_reference,
            format!("{}{dims}", v.kind.name()),
            format!(
                "{}/{}/{}",
                v.causality.as_str(),
                v.variability.as_str(),
                v.effective_initial().map_or("-", |i| i.as_str())
            ),
            v.start.join(" "),
            md.unit_of(v).unwrap_or_default(),
            v.description.clone().unwrap_or_default()
        );
    }
}

/// Runs the command; `Ok` holds the exit code of a run that completed and wrote its results
/// but whose HIL session failed (0 otherwise).
fn execute(cli: Cli) -> Result<u8, Error> {
    match cli.command {
        Command::Run {
            system,
            out,
            set,
            start_file,
            no_plots,
            skip_preflight,
        } => {
            let mut overrides = Vec::new();
            for s in &start_file {
                let (unit, file) = s
                    .split_once('=')
                    .filter(|(u, f)| !u.trim().is_empty() && !f.trim().is_empty())
                    .ok_or_else(|| {
                        Error::Usage(format!(
                            "--start-file '{s}': use UNIT=FILE, e.g. controller=fit/model.toml"
                        ))
                    })?;
                overrides.extend(harpoon_bench::system::start_file_overrides(
                    unit.trim(),
                    std::path::Path::new(file.trim()),
                )?);
            }
            for s in &set {
                let (lhs, rhs) = split_assignment(s)?;
                let (u, v) = harpoon_bench::system::split_qualified(&lhs)
                    .ok_or_else(|| Error::Usage(format!("--set '{s}': use unit.variable=value")))?;
                overrides.push((u, v, toml_value(&rhs)));
            }
            let outcome = run_system_with(
                &system,
                Some(&out),
                &overrides,
                &RunOptions {
                    plots: !no_plots,
                    preflight: !skip_preflight,
                },
            )?;
            out!(
                "{}",
                serde_json::to_string_pretty(&outcome.summary_json).unwrap_or_default()
            );
            // A HIL session that failed (results written) names its reason first and sets the
            // exit code (8-11; a signal's 130/143 take precedence in `main`).
            let mut code = 0;
            match (&outcome.failure, &outcome.report.ended_early) {
                (Some(e), _) => {
                    eprintln!("harpoon-bench: error: {e}");
                    code = e.exit_code() as u8;
                }
                (None, Some(reason)) => eprintln!("harpoon-bench: note: {reason}"),
                (None, None) => {}
            }
            eprintln!("{}", flip_headline(&outcome.summary_json));
            eprintln!(
                "harpoon-bench: results, figures and report in {}; open {}",
                out.display(),
                out.join("report.html").display()
            );
            Ok(code)
        }
        Command::Preflight { system, out } => {
            let checked = harpoon_bench::preflight::preflight_system(&system, out.as_deref())?;
            for c in &checked {
                out!(
                    "pre-flight check of unit '{}' ({}):",
                    c.unit,
                    system.display()
                );
                out!("{}", c.report);
            }
            if let Some(dir) = &out {
                eprintln!(
                    "harpoon-bench: {} and the session log in {}",
                    harpoon_bench::preflight::JSON_FILE,
                    dir.display()
                );
            }
            match checked.into_iter().find_map(|c| c.error) {
                Some(e) => Err(e),
                None => Ok(0),
            }
        }
        Command::Fit {
            runs,
            out,
            free,
            tune,
        } => {
            use harpoon_bench::fit;
            let flights = runs
                .iter()
                .map(|d| fit::logs::read_flight(d))
                .collect::<Result<Vec<_>, _>>()?;
            let free: Vec<&str> = if free.is_empty() {
                fit::DEFAULT_FREE.to_vec()
            } else {
                free.iter().map(String::as_str).collect()
            };
            let nominal = harpoon_dynamics::PlantParams::harpoon_v2();
            let result = fit::fit(&flights, &nominal, &free).map_err(|e| match e {
                fit::FitError::UnknownParameter(_) => Error::Usage(e.to_string()),
                fit::FitError::NoData(_) | fit::FitError::NoMotion(_) => {
                    Error::FitInput(e.to_string())
                }
                fit::FitError::Solver(_) => Error::FitFailed(e.to_string()),
            })?;
            let tuning = if tune {
                let loops = runs
                    .iter()
                    .map(|d| fit::logs::read_lost_frame_handling(d))
                    .collect::<Result<Vec<_>, _>>()?;
                let (conditions, note) =
                    fit::tune::TuneConditions::measured(&result, &flights).measured_loop(&loops);
                if let Some(note) = note {
                    eprintln!("harpoon-bench: {note}");
                }
                eprintln!(
                    "harpoon-bench: tuning the controller for the fitted robot (delay {:.2} ms, \
                     noise {:.3} deg, {:.0} % of the frames lost, lost frames {}{})",
                    1e3 * result.delay,
                    conditions.noise.to_degrees(),
                    100.0 * conditions.frame_loss,
                    conditions.lost_frames.name(),
                    match conditions.lost_frames {
                        harpoon_hil::session::LostFrames::Hold =>
                            format!(" after {} of a period", conditions.hold_margin),
                        _ => String::new(),
                    }
                );
                match fit::tune::tune(&result.plant, result.delay, &conditions) {
                    Ok(t) => Some(t),
                    Err(e) => {
                        // The fit stands: it is written; the tuning it was asked for failed.
                        fit::output::write(&out, &result, None, &flights, &nominal)?;
                        return Err(Error::TuneFailed {
                            out: out.clone(),
                            detail: e.to_string(),
                        });
                    }
                }
            } else {
                None
            };
            fit::output::write(&out, &result, tuning.as_ref(), &flights, &nominal)?;
            out!(
                "{:<16} {:>14} {:>14} {:>30} {:>14}",
                "parameter",
                "estimate",
                "stderr",
                "95 % interval",
                "nominal"
            );
            for e in &result.parameters {
                if e.fixed {
                    continue;
                }
                out!(
                    "{:<16} {:>14.6e} {:>14.3e} {:>14.6e} {:>14.6e}  {:>14.6e}",
                    e.name,
                    e.estimate,
                    e.stderr,
                    e.ci95[0],
                    e.ci95[1],
                    e.nominal
                );
            }
            let fixed = |scaled: bool| {
                result
                    .parameters
                    .iter()
                    .filter(|e| e.fixed && (e.estimate != e.nominal) == scaled)
                    .map(|e| e.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            out!("fixed at nominal: {}", fixed(false));
            let scaled = fixed(true);
            if !scaled.is_empty() {
                out!("not estimated, scaled with their body's free moments (its shape held): {scaled}");
            }
            out!(
                "attitude residual RMS {:.3} deg (nominal model {:.3} deg); {} poses, {} joint angles",
                result.residual_rms_deg,
                result.nominal_rms_deg,
                result.samples[0],
                result.samples[1]
            );
            if let Some(t) = &tuning {
                out!("controller tuned for the fitted robot, in simulation:");
                out!("  tuned:                       {}", t.tuned);
                out!("  defaults (nominal model):    {}", t.defaults);
                out!("  default gains, fitted model: {}", t.default_gains);
            }
            eprintln!(
                "harpoon-bench: fit.json, model.toml, figures and report in {}; open {}\n\
                 harpoon-bench: fly the fitted model: harpoon-bench run SYSTEM --start-file \
                 controller={} --out DIR",
                out.display(),
                out.join("report.html").display(),
                out.join("model.toml").display()
            );
            Ok(0)
        }
        Command::Compare { runs, out } => {
            let (_, table) = harpoon_bench::compare::compare(&runs, &out)?;
            out!("{}", table.trim_end());
            eprintln!(
                "harpoon-bench: compare.json, table.txt, figures and report in {}; open {}",
                out.display(),
                out.join("report.html").display()
            );
            Ok(0)
        }
        Command::Simulate {
            fmu,
            start_time,
            stop_time,
            step_size,
            output,
            start,
            input,
            hold_inputs,
            record,
            log,
        } => {
            if let Some(h) = step_size.filter(|h| !(h.is_finite() && *h > 0.0)) {
                return Err(Error::Usage(format!(
                    "--step-size {h}: the communication step must be a positive number of seconds"
                )));
            }
            let opts = SimulateOptions {
                start_time,
                stop_time,
                step_size,
                start_values: start
                    .iter()
                    .map(|s| split_assignment(s))
                    .collect::<Result<_, _>>()?,
                input,
                interpolation: if hold_inputs {
                    harpoon_bench::run::InputInterpolation::Hold
                } else {
                    harpoon_bench::run::InputInterpolation::Linear
                },
                record,
                logging: log,
                output: Some(output.clone()),
            };
            let (_, report) = simulate_fmu(&fmu, &opts)?;
            if let Some(reason) = &report.ended_early {
                eprintln!("harpoon-bench: note: {reason}");
            }
            eprintln!(
                "harpoon-bench: {} steps to t = {} s written to {}",
                report.steps,
                report.end_time,
                output.display()
            );
            Ok(0)
        }
        Command::Sweep {
            system,
            samples,
            shard,
            out,
            jobs,
        } => {
            use harpoon_bench::sweep::*;
            let shard: Option<Shard> = shard.as_deref().map(str::parse).transpose()?;
            if let Some(j) = jobs {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(j.max(1))
                    .build_global()
                    .map_err(|e| Error::Usage(format!("--jobs: {e}")))?;
            }
            let count = match shard {
                Some(s) => samples.saturating_sub(s.k - 1).div_ceil(s.n),
                None => samples,
            };
            let bar = indicatif::ProgressBar::new(count);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} samples, {elapsed} elapsed, eta {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            let report = run_sweep(&system, samples, shard, &out, &|| bar.inc(1))?;
            bar.finish_and_clear();
            out!("{}", report_table(&report).trim_end());
            if let Some(why) = &report.incomplete {
                eprintln!("harpoon-bench: note: {why}");
            }
            Ok(0)
        }
        Command::Merge { inputs, out } => {
            let report = harpoon_bench::sweep::merge(&inputs, &out)?;
            out!("{}", harpoon_bench::sweep::report_table(&report).trim_end());
            if let Some(why) = &report.incomplete {
                eprintln!("harpoon-bench: warning: INCOMPLETE merge: {why}");
            }
            Ok(0)
        }
        Command::ExportSsp { system, out } => {
            if !out
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("ssp"))
            {
                return Err(Error::Usage(format!(
                    "--out {}: an SSP archive's name ends in .ssp",
                    out.display()
                )));
            }
            harpoon_bench::ssp::export(&system, &out)?;
            eprintln!("harpoon-bench: wrote {}", out.display());
            Ok(0)
        }
        Command::Info { fmu } => {
            match inspect(&fmu)? {
                Listing::Fmi2(listing) => print_info(&fmu, &listing),
                Listing::Fmi3(listing) => print_info3(&fmu, &listing),
            }
            Ok(0)
        }
    }
}

/// Prints `log` records at warn level and above to stderr (info with HARPOON_BENCH_LOG=info).
struct StderrLogger(log::LevelFilter);

impl log::Log for StderrLogger {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= self.0
    }
    fn log(&self, r: &log::Record) {
        if self.enabled(r.metadata()) {
            eprintln!("{} {}: {}", r.level(), r.target(), r.args());
        }
    }
    fn flush(&self) {}
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // SIGINT / SIGTERM: every command stops at its next step, writes what it computed and exits
    // 130 / 143 (a HIL session sends the motor stop first); a second signal exits at once.
    if let Err(e) = harpoon_bench::stop::install() {
        eprintln!("harpoon-bench: warning: signals cannot be handled ({e}); Ctrl-C will kill");
    }
    let fmu_logging = matches!(cli.command, Command::Simulate { log: true, .. });
    let level = match std::env::var("HARPOON_BENCH_LOG").as_deref() {
        Ok("debug") => log::LevelFilter::Debug,
        Ok("info") => log::LevelFilter::Info,
        Ok("error") => log::LevelFilter::Error,
        _ if fmu_logging => log::LevelFilter::Info,
        _ => log::LevelFilter::Warn,
    };
    let logger: &'static StderrLogger = Box::leak(Box::new(StderrLogger(level)));
    if log::set_logger(logger).is_ok() {
        log::set_max_level(level);
    }
    match execute(cli) {
        Ok(code) => match harpoon_bench::stop::requested() {
            Some(signal) => ExitCode::from(signal.exit_code()),
            None => ExitCode::from(code),
        },
        Err(e) => {
            eprintln!("harpoon-bench: error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

/// One human line from a run summary: the flip's outcome when it is a flip, else the run size.
fn flip_headline(summary: &serde_json::Value) -> String {
    let num = |k: &str| summary.get(k).and_then(serde_json::Value::as_f64);
    let deg = |k: &str| num(k).map(f64::to_degrees);
    let mut line = String::from("harpoon-bench: ");
    match (
        summary.get("fired").and_then(serde_json::Value::as_bool),
        num("t_fire"),
    ) {
        (Some(true), Some(t)) => line.push_str(&format!(
            "fired at {t:.3} s with {:.2} deg error; ",
            deg("theta_err_at_fire").unwrap_or(f64::NAN)
        )),
        (Some(false), _) => line.push_str("never fired; "),
        _ => {}
    }
    match (
        summary.get("gear_hit").and_then(serde_json::Value::as_bool),
        num("t_hit"),
    ) {
        (Some(true), Some(t)) => line.push_str(&format!(
            "gear hit the ceiling at {t:.3} s, {:.1} deg from vertical; ",
            deg("gear_hit_angle").unwrap_or(f64::NAN)
        )),
        (Some(false), _) => line.push_str("gear did not hit the ceiling; "),
        _ => {}
    }
    line.push_str(&format!(
        "{} steps, {:.0}x real time",
        num("steps").unwrap_or(0.0),
        num("real_time_factor").unwrap_or(f64::NAN)
    ));
    line
}
