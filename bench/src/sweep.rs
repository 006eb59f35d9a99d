//! Monte Carlo sweeps of a flip system over the spreads of its `[sweep]` table, on all cores
//! (rayon), with deterministic per-sample seeds so that shards (`--shard K/N`, one per machine
//! of a Slurm or Kubernetes job array) merged with [`merge`] give exactly the single-machine
//! result.
//!
//! Memory does not grow with the number of samples: samples run in chunks, each chunk's rows go
//! to `samples.csv` in index order as it completes, and the statistics are kept in a bounded,
//! mergeable form ([`Aggregate`]: counts, Welford moments in index order, extremes, and a
//! log-linear histogram whose quantiles are within 2^-10 relative of the exact ones). `merge`
//! streams the shards' files (each sorted by index) through a k-way merge. Every output carries
//! the sweep's provenance ([`Provenance`]: the system file's SHA-256, seed, N, shard, bench
//! version, FMU GUIDs) in `sweep.json`; `merge` refuses shards whose provenance differs, gaps,
//! duplicates and interrupted shards, and marks a set of shards that misses some as incomplete.
//!
//! Every output (a sweep, a shard, a merge) also holds `system.toml` (a copy of the system
//! file), the figures ([`crate::figures::sweep`]: histograms from the aggregate's sketches,
//! scatter plots of at most 5,000 samples) under `figures/` and `report.html` (its samples table
//! at most [`TABLE_ROWS`] rows), all from a [`Tally`] kept in bounded memory as the rows go by.

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::figures::sweep::{thousands, ParameterAxis, Sample, SampleSubset, SweepData};
use crate::fmu::Fmu;
use crate::observer::{FlipSummary, FlipSummaryObserver};
use crate::system::{import_fmus, split_qualified, LoadedSystem, SystemFile};

/// SplitMix64 (Steele, Lea, Flood 2014): the per-sample generator and seed mixer.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> SplitMix64 {
        SplitMix64(seed)
    }
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The seed of sample `index` of a sweep with base seed `seed` (independent of sharding).
pub fn sample_seed(seed: u64, index: u64) -> u64 {
    SplitMix64::new(seed ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03)).next_u64()
}

/// A shard `K/N` (1-based K): the samples i with i % N == K - 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based shard number.
    pub k: u64,
    /// Number of shards.
    pub n: u64,
}

impl std::str::FromStr for Shard {
    type Err = Error;
    fn from_str(s: &str) -> Result<Shard> {
        let bad = || Error::Usage(format!("--shard '{s}': use K/N with 1 <= K <= N"));
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (u64, u64) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if n == 0 || k == 0 || k > n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

/// One sample's inputs and outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleResult {
    /// Sample index.
    pub index: u64,
    /// Its seed.
    pub seed: u64,
    /// The sampled values, in the order of the spreads.
    pub values: Vec<f64>,
    /// The flip summary (timing fields are not part of the merged result).
    pub summary: FlipSummary,
    /// The error, if the sample failed.
    pub error: Option<String>,
}

/// Draws the spread values of one sample.
pub fn draw(file: &SystemFile, nominal: &[f64], seed: u64) -> Vec<f64> {
    let mut rng = SplitMix64::new(seed);
    let spreads = file.spreads();
    spreads
        .iter()
        .zip(nominal)
        .map(|(sp, &nom)| {
            let u = sp.low + (sp.high - sp.low) * rng.next_f64();
            if sp.relative {
                nom * (1.0 + u)
            } else {
                nom + u
            }
        })
        .collect()
}

/// The swept parameters of `file`: each spread with its nominal value (the system's start value,
/// else the model description's) and the variable's unit and description.
pub fn swept_parameters(file: &SystemFile, fmus: &[Fmu]) -> Result<Vec<SweptParameter>> {
    let spreads = file.spreads();
    spreads
        .iter()
        .map(|sp| {
            let (u, v) = split_qualified(&sp.variable).unwrap_or_default();
            let ui = file.unit_index(&u).ok_or_else(|| Error::UnknownUnit {
                unit: u.clone(),
                known: file
                    .units
                    .iter()
                    .map(|x| x.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
            let var = fmus[ui]
                .variable_info(&v)
                .ok_or_else(|| Error::UnknownVariable {
                    unit: u.clone(),
                    variable: v.clone(),
                    hint: String::new(),
                })?;
            let start = file.units[ui]
                .start
                .get(&v)
                .and_then(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)));
            let nominal = start.unwrap_or_else(|| {
                var.start
                    .as_deref()
                    .and_then(|s| s.parse().ok())
                    .unwrap_or(0.0)
            });
            Ok(SweptParameter {
                variable: sp.variable.clone(),
                nominal,
                low: sp.low,
                high: sp.high,
                relative: sp.relative,
                unit: var.unit.clone(),
                description: var.description.clone(),
            })
        })
        .collect()
}

fn run_sample(
    path: &Path,
    file: &SystemFile,
    fmus: &[Fmu],
    index: u64,
    seed: u64,
    values: Vec<f64>,
) -> SampleResult {
    let spreads = file.spreads();
    let overrides: Vec<(String, String, toml::Value)> = spreads
        .iter()
        .zip(&values)
        .map(|(sp, &x)| {
            let (u, v) = split_qualified(&sp.variable).unwrap_or_default();
            (u, v, toml::Value::Float(x))
        })
        .collect();
    let outcome = (|| -> Result<FlipSummary> {
        let LoadedSystem { mut master, .. } =
            LoadedSystem::build(path, file.clone(), fmus.to_vec(), &overrides)?;
        let mut flip =
            FlipSummaryObserver::new(master.units(), &file.flip.plant, &file.flip.controller)?;
        let started = std::time::Instant::now();
        let report = master.run(&mut [&mut flip], &mut [])?;
        let wall = started.elapsed().as_secs_f64();
        flip.finish(
            master.units_mut(),
            &report,
            wall,
            report.end_time - file.start_time,
        )?;
        Ok(flip.summary)
    })();
    match outcome {
        Ok(summary) => SampleResult {
            index,
            seed,
            values,
            summary,
            error: None,
        },
        Err(e) => SampleResult {
            index,
            seed,
            values,
            summary: FlipSummary::default(),
            error: Some(e.to_string()),
        },
    }
}

/// Samples run per chunk: each chunk runs in parallel, then its rows are written.
const CHUNK: usize = 512;

/// Where a sweep's numbers come from: two sweeps with the same provenance computed the same
/// samples.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Provenance {
    /// The system file's name.
    pub system: String,
    /// SHA-256 of the system file's bytes (hex).
    pub system_sha256: String,
    /// The base seed of `[sweep]`.
    pub seed: u64,
    /// Samples of the whole sweep (all shards together).
    pub samples: u64,
    /// The shard `[K, N]` this output holds; none for the whole sweep (a full merge too).
    pub shard: Option<[u64; 2]>,
    /// `harpoon-bench`'s version.
    pub bench_version: String,
    /// Each unit's FMU: `unit: GUID`.
    pub fmus: std::collections::BTreeMap<String, String>,
}

/// One swept parameter: `variable` is set to `nominal + U(low, high)`, or with `relative` to
/// `nominal * (1 + U(low, high))`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SweptParameter {
    /// `unit.variable` (its `samples.csv` column).
    pub variable: String,
    /// The value without spread: the system's start value, else the model description's.
    pub nominal: f64,
    /// Lower bound of the offset.
    pub low: f64,
    /// Upper bound of the offset.
    pub high: f64,
    /// Relative (multiplicative) spread.
    pub relative: bool,
    /// The variable's unit in its model description.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// The variable's description in its model description.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
}

/// What a sweep or merge produced.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SweepReport {
    /// Provenance.
    pub provenance: Provenance,
    /// Whether every sample of the shard (or sweep) is in the output.
    pub complete: bool,
    /// Why not, when it is not (a signal, missing shards).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub incomplete: Option<String>,
    /// The statistics.
    pub aggregate: AggregateSummary,
    /// The swept parameters (empty in the output of an older bench).
    #[serde(default)]
    pub parameters: Vec<SweptParameter>,
}

/// The provenance of the sweep of `file` at `path` with these FMUs.
pub fn provenance(
    path: &Path,
    file: &SystemFile,
    fmus: &[Fmu],
    samples: u64,
    shard: Option<Shard>,
) -> Result<Provenance> {
    use sha2::Digest;
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let digest = sha2::Sha256::digest(&bytes);
    Ok(Provenance {
        system: path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        system_sha256: digest.iter().map(|b| format!("{b:02x}")).collect(),
        seed: file.sweep.as_ref().map(|s| s.seed).unwrap_or(0),
        samples,
        shard: shard.map(|s| [s.k, s.n]),
        bench_version: env!("CARGO_PKG_VERSION").to_string(),
        fmus: file
            .units
            .iter()
            .zip(fmus)
            .map(|(u, f)| (u.name.clone(), f.token().to_string()))
            .collect(),
    })
}

/// The indices of `shard` (all when None) among `samples`, lazily.
fn shard_indices(samples: u64, shard: Option<Shard>) -> impl Iterator<Item = u64> {
    let (first, step) = shard.map_or((0, 1), |s| (s.k - 1, s.n));
    (first..samples).step_by(step as usize)
}

/// Runs the samples of `shard` (all when None) of a sweep of `samples` samples in parallel and
/// writes `samples.csv` into `out` as it goes, then `sweep.json`, `table.txt`, `system.toml`,
/// the figures (`figures/`) and `report.html`.
/// `progress` is called after each finished sample. A SIGINT or SIGTERM ([`crate::stop`]) stops
/// the sweep after the samples running then; what was computed is written, marked incomplete.
pub fn run_sweep(
    path: &Path,
    samples: u64,
    shard: Option<Shard>,
    out: &Path,
    progress: &(dyn Fn() + Sync),
) -> Result<SweepReport> {
    let file = SystemFile::read(path)?;
    if file.summary.as_deref() != Some("flip") {
        return Err(Error::SystemFile {
            path: path.to_path_buf(),
            detail: "sweeps need summary = \"flip\" (units plant and controller)".into(),
        });
    }
    if samples == 0 {
        return Err(Error::Usage(
            "--samples 0: a sweep needs at least one sample".into(),
        ));
    }
    let base_seed = file.sweep.as_ref().map(|s| s.seed).unwrap_or(0);
    let fmus = import_fmus(path, &file)?;
    let parameters = swept_parameters(&file, &fmus)?;
    let nominal: Vec<f64> = parameters.iter().map(|p| p.nominal).collect();
    let provenance = provenance(path, &file, &fmus, samples, shard)?;
    let system_text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut writer = SamplesWriter::create(out, &samples_header(&file))?;
    let mut tally = Tally::new(&writer.columns);
    let mut indices = shard_indices(samples, shard);
    let mut stopped = None;
    loop {
        let chunk: Vec<u64> = indices.by_ref().take(CHUNK).collect();
        if chunk.is_empty() {
            break;
        }
        let results: Vec<Option<SampleResult>> = chunk
            .par_iter()
            .map(|&i| {
                if crate::stop::requested().is_some() {
                    return None;
                }
                let seed = sample_seed(base_seed, i);
                let values = draw(&file, &nominal, seed);
                let r = run_sample(path, &file, &fmus, i, seed, values);
                progress();
                Some(r)
            })
            .collect();
        for r in results.iter().flatten() {
            let row = sample_row(r);
            writer.row(&row)?;
            tally.add_row(&writer.columns, &row);
        }
        if let Some(signal) = crate::stop::requested() {
            stopped = Some(signal);
            break;
        }
    }
    writer.finish()?;
    let report = SweepReport {
        provenance,
        complete: stopped.is_none(),
        incomplete: stopped.map(|s| {
            format!(
                "stopped by {} after {} samples; samples.csv holds those",
                s.name(),
                tally.aggregate.samples
            )
        }),
        aggregate: tally.aggregate.summary(),
        parameters,
    };
    let page_fmus = file
        .units
        .iter()
        .zip(&fmus)
        .map(|(u, f)| {
            (
                u.name.clone(),
                f.path().display().to_string(),
                f.token().to_string(),
            )
        })
        .collect();
    write_outputs(false, out, &report, &tally, Some(&system_text), page_fmus)?;
    Ok(report)
}

fn opt(x: Option<f64>) -> String {
    x.map(crate::observer::format_real).unwrap_or_default()
}

/// The header of `samples.csv` for a system's spreads.
pub fn samples_header(file: &SystemFile) -> String {
    let mut h = String::from("sample,seed");
    for sp in file.spreads() {
        h.push(',');
        h.push_str(&sp.variable);
    }
    h.push_str(",fired,t_fire,theta_err_at_fire,gear_hit,gear_hit_angle,t_hit,max_abs_omega_cmd,momentum_drift,error");
    h
}

/// One `samples.csv` row (deterministic: no timing fields).
pub fn sample_row(r: &SampleResult) -> String {
    let s = &r.summary;
    let mut row = format!("{},{}", r.index, r.seed);
    for v in &r.values {
        row.push(',');
        row.push_str(&crate::observer::format_real(*v));
    }
    row.push_str(&format!(
        ",{},{},{},{},{},{},{},{},{}",
        s.fired as i32,
        opt(s.t_fire),
        opt(s.theta_err_at_fire),
        // A sweep's plants are simulated: the gear is always measured.
        s.gear_hit.unwrap_or(false) as i32,
        opt(s.gear_hit_angle),
        opt(s.t_hit),
        crate::observer::format_real(s.max_abs_omega_cmd),
        opt(s.momentum_drift),
        r.error.as_deref().unwrap_or("").replace([',', '\n'], ";")
    ));
    row
}

/// The columns of `samples.csv` the statistics, figures and report read.
#[derive(Debug, Clone)]
pub struct SampleColumns {
    /// The swept parameters' columns (between `seed` and `fired`) and names.
    parameters: Vec<(usize, String)>,
    fired: usize,
    hit: usize,
    t_hit: usize,
    error: usize,
    /// t_fire, theta_err_at_fire, gear_hit_angle, max_abs_omega_cmd.
    quantities: [usize; 4],
}

impl SampleColumns {
    /// Finds the columns in a header.
    pub fn of(header: &str) -> Result<SampleColumns> {
        let cols: Vec<&str> = header.split(',').collect();
        let col = |name: &str| {
            cols.iter().position(|c| *c == name).ok_or_else(|| {
                Error::Usage(format!(
                    "samples.csv lacks column '{name}' (header: {header})"
                ))
            })
        };
        let fired = col("fired")?;
        let seed = col("seed")?;
        Ok(SampleColumns {
            parameters: (seed + 1..fired)
                .map(|i| (i, cols[i].to_string()))
                .collect(),
            fired,
            hit: col("gear_hit")?,
            t_hit: col("t_hit")?,
            error: col("error")?,
            quantities: [
                col("t_fire")?,
                col("theta_err_at_fire")?,
                col("gear_hit_angle")?,
                col("max_abs_omega_cmd")?,
            ],
        })
    }
}

/// `samples.csv`, written row by row.
struct SamplesWriter {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    columns: SampleColumns,
}

impl SamplesWriter {
    fn create(dir: &Path, header: &str) -> Result<SamplesWriter> {
        let output = |p: &Path, e: std::io::Error| Error::Output {
            path: p.to_path_buf(),
            detail: e.to_string(),
        };
        std::fs::create_dir_all(dir).map_err(|e| output(dir, e))?;
        let path = dir.join("samples.csv");
        let file = std::fs::File::create(&path).map_err(|e| output(&path, e))?;
        let mut out = std::io::BufWriter::new(file);
        writeln!(out, "{header}").map_err(|e| output(&path, e))?;
        Ok(SamplesWriter {
            columns: SampleColumns::of(header)?,
            path,
            out,
        })
    }

    fn row(&mut self, row: &str) -> Result<()> {
        writeln!(self.out, "{row}").map_err(|e| Error::output(&self.path, e))
    }

    fn finish(&mut self) -> Result<()> {
        self.out.flush().map_err(|e| Error::output(&self.path, e))
    }
}

/// A log-linear histogram of non-negative and negative values: a value's bin is its sign,
/// exponent and top [`Sketch::MANTISSA_BITS`] mantissa bits, so a quantile read from it is
/// within `2^-MANTISSA_BITS` relative of the exact one; counts add, so shards merge exactly.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sketch {
    bins: std::collections::BTreeMap<i64, u64>,
}

impl Sketch {
    /// Mantissa bits kept per bin.
    pub const MANTISSA_BITS: u32 = 10;

    /// A monotonic integer image of `x` (the order of `f64::total_cmp`), truncated to the bin.
    fn key(x: f64) -> i64 {
        let b = x.to_bits() as i64;
        let ordered = if b < 0 { b ^ i64::MAX } else { b };
        ordered >> (52 - Self::MANTISSA_BITS)
    }

    /// The midpoint of bin `key`.
    fn value(key: i64) -> f64 {
        let shift = 52 - Self::MANTISSA_BITS;
        let ordered = (key << shift) + (1i64 << (shift - 1));
        let b = if ordered < 0 {
            ordered ^ i64::MAX
        } else {
            ordered
        };
        f64::from_bits(b as u64)
    }

    /// Adds a finite value.
    pub fn add(&mut self, x: f64) {
        *self.bins.entry(Self::key(x)).or_insert(0) += 1;
    }

    /// The `p`-quantile (nearest rank), as the bin's midpoint clamped to `[min, max]`.
    pub fn quantile(&self, p: f64, n: u64, min: f64, max: f64) -> f64 {
        if n == 0 {
            return 0.0;
        }
        let rank = ((p * (n - 1) as f64).round() as u64).min(n - 1);
        let mut seen = 0;
        for (&k, &c) in &self.bins {
            seen += c;
            if seen > rank {
                return Self::value(k).clamp(min, max);
            }
        }
        max
    }

    /// `(bin midpoint, count)`, in increasing order.
    pub fn bins(&self) -> impl Iterator<Item = (f64, u64)> + '_ {
        self.bins.iter().map(|(&k, &c)| (Self::value(k), c))
    }
}

/// The statistics of one quantity, kept in bounded memory.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct QuantityStats {
    n: u64,
    mean: f64,
    m2: f64,
    min: f64,
    max: f64,
    sketch: Sketch,
}

impl QuantityStats {
    fn add(&mut self, x: f64) {
        self.n += 1;
        if self.n == 1 {
            (self.min, self.max) = (x, x);
        } else {
            self.min = self.min.min(x);
            self.max = self.max.max(x);
        }
        // Welford, in index order (the same sequence for a sweep and its merged shards).
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
        self.sketch.add(x);
    }

    fn summary(&self) -> ColumnStats {
        if self.n == 0 {
            return ColumnStats::default();
        }
        ColumnStats {
            n: self.n as usize,
            mean: self.mean,
            sd: (self.m2 / (self.n.max(2) - 1) as f64).sqrt(),
            min: self.min,
            p50: self.sketch.quantile(0.5, self.n, self.min, self.max),
            p95: self.sketch.quantile(0.95, self.n, self.min, self.max),
            max: self.max,
        }
    }
}

/// The statistics of a sweep as rows arrive in index order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Aggregate {
    samples: u64,
    failed: u64,
    fired: u64,
    hit: u64,
    quantities: [QuantityStats; 4],
}

impl Aggregate {
    /// Takes one `samples.csv` row.
    pub fn add_row(&mut self, cols: &SampleColumns, row: &str) {
        let c: Vec<&str> = row.split(',').collect();
        self.samples += 1;
        if c.get(cols.error).is_some_and(|s| !s.is_empty()) {
            self.failed += 1;
            return;
        }
        self.fired += u64::from(c.get(cols.fired) == Some(&"1"));
        self.hit += u64::from(c.get(cols.hit) == Some(&"1"));
        for (q, &i) in self.quantities.iter_mut().zip(&cols.quantities) {
            if let Some(x) = c.get(i).and_then(|s| s.parse::<f64>().ok()) {
                if x.is_finite() {
                    q.add(x);
                }
            }
        }
    }

    /// The summary written to `sweep.json` and `table.txt`.
    pub fn summary(&self) -> AggregateSummary {
        let n = self.samples.max(1) as f64;
        AggregateSummary {
            samples: self.samples as usize,
            failed: self.failed as usize,
            fired_fraction: self.fired as f64 / n,
            gear_hit_fraction: self.hit as f64 / n,
            t_fire: self.quantities[0].summary(),
            theta_err_at_fire: self.quantities[1].summary(),
            gear_hit_angle: self.quantities[2].summary(),
            max_abs_omega_cmd: self.quantities[3].summary(),
        }
    }
}

/// Statistics of one column.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ColumnStats {
    /// Samples with a value.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub sd: f64,
    /// Minimum.
    pub min: f64,
    /// Median (within 2^-10 relative: [`Sketch`]).
    pub p50: f64,
    /// 95th percentile (within 2^-10 relative).
    pub p95: f64,
    /// Maximum.
    pub max: f64,
}

/// The aggregate of a sweep, computed from `samples.csv` rows only.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AggregateSummary {
    /// Samples.
    pub samples: usize,
    /// Failed samples.
    pub failed: usize,
    /// Fraction that fired.
    pub fired_fraction: f64,
    /// Fraction whose gear hit the ceiling.
    pub gear_hit_fraction: f64,
    /// Fire time (s).
    pub t_fire: ColumnStats,
    /// Error at fire (rad).
    pub theta_err_at_fire: ColumnStats,
    /// Gear hit angle (rad).
    pub gear_hit_angle: ColumnStats,
    /// Peak command (rad/s).
    pub max_abs_omega_cmd: ColumnStats,
}

/// The report as a text table (angles in degrees), with its provenance.
pub fn report_table(r: &SweepReport) -> String {
    let a = &r.aggregate;
    let p = &r.provenance;
    let deg = 180.0 / std::f64::consts::PI;
    let mut t = String::new();
    if let Some(why) = &r.incomplete {
        t.push_str(&format!("INCOMPLETE: {why}\n"));
    }
    t.push_str(&format!(
        "{} (sha256 {}), seed {}, {} samples{}, bench {}\n",
        p.system,
        &p.system_sha256[..p.system_sha256.len().min(12)],
        p.seed,
        p.samples,
        p.shard
            .map(|[k, n]| format!(", shard {k}/{n}"))
            .unwrap_or_default(),
        p.bench_version
    ));
    t.push_str(&format!(
        "samples {}  failed {}  fired {:.1} %  gear hit {:.1} %\n{:<24} {:>6} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}\n",
        a.samples,
        a.failed,
        100.0 * a.fired_fraction,
        100.0 * a.gear_hit_fraction,
        "quantity",
        "n",
        "mean",
        "sd",
        "min",
        "p50",
        "p95",
        "max"
    ));
    for (name, s, k) in [
        ("t_fire (s)", &a.t_fire, 1.0),
        ("theta_err_at_fire (deg)", &a.theta_err_at_fire, deg),
        ("gear_hit_angle (deg)", &a.gear_hit_angle, deg),
        ("max_abs_omega_cmd (rad/s)", &a.max_abs_omega_cmd, 1.0),
    ] {
        t.push_str(&format!(
            "{:<24} {:>6} {:>10.4} {:>10.4} {:>10.4} {:>10.4} {:>10.4} {:>10.4}\n",
            name,
            s.n,
            s.mean * k,
            s.sd * k,
            s.min * k,
            s.p50 * k,
            s.p95 * k,
            s.max * k
        ));
    }
    t
}

/// The copy of the system file in every sweep output (so that `merge` shows it too).
pub const SYSTEM_COPY: &str = "system.toml";

/// Rows of the report's samples table.
pub const TABLE_ROWS: usize = 2_000;

/// What a sweep's outputs are computed from, kept in bounded memory as the rows go by: the
/// statistics, the samples the scatter plots draw, and the rows of the report's table.
#[derive(Debug, Clone)]
pub struct Tally {
    /// The statistics.
    pub aggregate: Aggregate,
    /// The samples the scatter plots draw.
    pub subset: SampleSubset,
    /// The report's samples table.
    pub table: SampleTable,
    /// The swept parameters' names, in the order of the samples' values.
    pub parameters: Vec<String>,
}

impl Tally {
    /// An empty tally for rows with these columns: [`TABLE_ROWS`] table rows,
    /// [`crate::figures::sweep::SCATTER_POINTS`] samples for the scatter plots.
    pub fn new(cols: &SampleColumns) -> Self {
        Tally::with_bounds(cols, TABLE_ROWS, crate::figures::sweep::SCATTER_POINTS)
    }

    /// An empty tally keeping at most `table_rows` rows for the table and `scatter_points`
    /// samples for the scatter plots.
    pub fn with_bounds(cols: &SampleColumns, table_rows: usize, scatter_points: usize) -> Self {
        Tally {
            parameters: cols.parameters.iter().map(|(_, n)| n.clone()).collect(),
            aggregate: Aggregate::default(),
            subset: SampleSubset::new(scatter_points),
            table: SampleTable::new(cols, table_rows),
        }
    }

    /// Takes one `samples.csv` row.
    pub fn add_row(&mut self, cols: &SampleColumns, row: &str) {
        self.aggregate.add_row(cols, row);
        let c: Vec<&str> = row.split(',').collect();
        let cell = |i: usize| c.get(i).copied().unwrap_or("");
        let real = |i: usize| cell(i).parse::<f64>().ok().filter(|x| x.is_finite());
        let sample = Sample {
            index: cell(0).parse().unwrap_or(0),
            values: cols
                .parameters
                .iter()
                .map(|&(i, _)| real(i).unwrap_or(f64::NAN))
                .collect(),
            t_fire: real(cols.quantities[0]),
            theta_err_at_fire: real(cols.quantities[1]),
            gear_hit_angle: real(cols.quantities[2]),
            fired: cell(cols.fired) == "1",
            gear_hit: cell(cols.hit) == "1",
            run_failed: !cell(cols.error).is_empty(),
        };
        self.table.add(&sample, &c, cols);
        self.subset.add(sample);
    }
}

/// The rows of the report's samples table, bounded: the first `capacity` failures and the first
/// `capacity` others by index; [`SampleTable::rows`] shows at most `capacity`, failures first.
#[derive(Debug, Clone)]
pub struct SampleTable {
    capacity: usize,
    /// Columns 1..=parameters are the swept parameters.
    parameters: usize,
    headers: Vec<String>,
    failures: Vec<Vec<String>>,
    others: Vec<Vec<String>>,
    failures_seen: u64,
    others_seen: u64,
}

/// Characters of a run's error shown in the report's table (samples.csv holds all).
const ERROR_CHARS: usize = 100;

/// `s` cut to at most `n` characters, with an ellipsis where it was cut.
fn shortened(s: &str, n: usize) -> String {
    match s.char_indices().nth(n) {
        Some((i, _)) => format!("{}…", s[..i].trim_end()),
        None => s.to_string(),
    }
}

/// A table number: `sig` significant digits, no exponent for everyday magnitudes.
fn significant(x: f64, sig: i32) -> String {
    if x == 0.0 || !x.is_finite() {
        return crate::observer::format_real(x);
    }
    let a = x.abs();
    if !(1e-6..1e9).contains(&a) {
        return format!("{x:.*e}", (sig - 1).max(0) as usize);
    }
    let decimals = (sig - 1 - a.log10().floor() as i32).max(0) as usize;
    format!("{x:.decimals$}")
}

impl SampleTable {
    /// An empty table of at most `capacity` rows for rows with these columns.
    pub fn new(cols: &SampleColumns, capacity: usize) -> Self {
        let mut headers = vec!["sample".to_string()];
        headers.extend(cols.parameters.iter().map(|(_, name)| name.clone()));
        let parameters = headers.len() - 1;
        headers.extend(
            [
                "fired",
                "fire time (s)",
                "error at fire (deg)",
                "gear hit",
                "hit angle (deg)",
                "hit time (s)",
                "max |omega_cmd| (rad/s)",
                "run error",
            ]
            .map(String::from),
        );
        SampleTable {
            capacity,
            parameters,
            headers,
            failures: Vec::new(),
            others: Vec::new(),
            failures_seen: 0,
            others_seen: 0,
        }
    }

    fn add(&mut self, s: &Sample, c: &[&str], cols: &SampleColumns) {
        let failed = s.failed();
        let (rows, seen) = if failed {
            (&mut self.failures, &mut self.failures_seen)
        } else {
            (&mut self.others, &mut self.others_seen)
        };
        *seen += 1;
        if rows.len() >= self.capacity {
            return;
        }
        let deg = 180.0 / std::f64::consts::PI;
        let real = |i: usize| c.get(i).and_then(|x| x.parse::<f64>().ok());
        let num = |x: Option<f64>, k: f64, sig: i32| {
            x.map_or_else(|| "n/a".to_string(), |x| significant(x * k, sig))
        };
        let yes_no = |b: bool| if b { "yes" } else { "no" }.to_string();
        let mut cells = vec![s.index.to_string()];
        cells.extend(s.values.iter().map(|&v| significant(v, 6)));
        cells.extend([
            yes_no(s.fired),
            num(s.t_fire, 1.0, 6),
            num(s.theta_err_at_fire, deg, 4),
            yes_no(s.gear_hit),
            num(s.gear_hit_angle, deg, 4),
            num(real(cols.t_hit), 1.0, 6),
            // A failed run measured nothing (samples.csv has the summary's default 0 there).
            num(real(cols.quantities[3]).filter(|_| !s.run_failed), 1.0, 5),
            shortened(c.get(cols.error).copied().unwrap_or(""), ERROR_CHARS),
        ]);
        rows.push(cells);
    }

    /// The rows shown (failures first) and the sentence on which they are.
    pub fn rows(&self) -> (Vec<(Vec<String>, bool)>, String) {
        let f = self.failures.len().min(self.capacity);
        let o = self.others.len().min(self.capacity - f);
        let rows = self.failures[..f]
            .iter()
            .map(|r| (r.clone(), true))
            .chain(self.others[..o].iter().map(|r| (r.clone(), false)))
            .collect();
        let total = self.failures_seen + self.others_seen;
        let shown = (f + o) as u64;
        let part = |kept: usize, seen: u64, one: &str, many: &str| {
            let what = if seen == 1 { one } else { many };
            if kept as u64 == seen && seen == 1 {
                format!("the 1 {what}")
            } else if kept as u64 == seen {
                format!("all {} {what}", thousands(seen))
            } else if kept == 0 {
                format!("none of the {} {what}", thousands(seen))
            } else {
                format!(
                    "the first {} of the {} {what} by index",
                    thousands(kept as u64),
                    thousands(seen)
                )
            }
        };
        let which = if shown == total {
            format!("All {} samples", thousands(total))
        } else {
            format!(
                "{} of {} samples: {}, then {}",
                thousands(shown),
                thousands(total),
                part(f, self.failures_seen, "failure", "failures"),
                part(o, self.others_seen, "other", "others")
            )
        };
        let note = format!(
            "{which}; failures (the sample did not fire, its gear missed or its run failed) \
             first, marked. samples.csv holds every sample with full precision (angles there in \
             rad) and the runs' whole error messages. Click a header to sort."
        );
        (rows, note)
    }
}

/// Writes `sweep.json`, `table.txt`, the copy of the system file, the figures (`figures/`,
/// PNG and SVG) and `report.html` of a sweep or (`merged`) a merge.
fn write_outputs(
    merged: bool,
    dir: &Path,
    r: &SweepReport,
    tally: &Tally,
    system_text: Option<&str>,
    page_fmus: Vec<(String, String, String)>,
) -> Result<()> {
    let output = |p: &Path, e: std::io::Error| Error::Output {
        path: p.to_path_buf(),
        detail: e.to_string(),
    };
    std::fs::create_dir_all(dir).map_err(|e| output(dir, e))?;
    let json_text = serde_json::to_string_pretty(r).map_err(|e| Error::Output {
        path: dir.join("sweep.json"),
        detail: format!("cannot serialize the sweep's report: {e}"),
    })? + "\n";
    let json = dir.join("sweep.json");
    std::fs::write(&json, &json_text).map_err(|e| output(&json, e))?;
    let table = dir.join("table.txt");
    std::fs::write(&table, report_table(r)).map_err(|e| output(&table, e))?;
    if let Some(text) = system_text {
        let copy = dir.join(SYSTEM_COPY);
        std::fs::write(&copy, text).map_err(|e| output(&copy, e))?;
    }
    let figures_dir = dir.join("figures");
    std::fs::create_dir_all(&figures_dir).map_err(|e| output(&figures_dir, e))?;
    let grid = system_text
        .and_then(|t| toml::from_str::<SystemFile>(t).ok())
        .map(|f| (f.start_time, f.step_size));
    let figures = sweep_figures(r, tally, grid);
    let rendered: Vec<Result<[PathBuf; 2]>> =
        figures.par_iter().map(|f| f.render(&figures_dir)).collect();
    for result in rendered {
        result?;
    }
    let json_value: serde_json::Value =
        serde_json::from_str(&json_text).map_err(|e| Error::Output {
            path: json.clone(),
            detail: format!("cannot read back the sweep's report: {e}"),
        })?;
    let page = report_page(
        merged,
        r,
        &json_value,
        tally,
        &figures,
        system_text,
        page_fmus,
    );
    page.write(dir)?;
    Ok(())
}

/// The figures of a sweep ([`crate::figures::sweep`]); the fire times lie on `grid` (start
/// time, communication step) when the system file is known.
fn sweep_figures(
    r: &SweepReport,
    tally: &Tally,
    grid: Option<(f64, f64)>,
) -> Vec<crate::figures::Figure> {
    let parameters = tally
        .parameters
        .iter()
        .map(|name| ParameterAxis::of(name, r.parameters.iter().find(|p| &p.variable == name)))
        .collect();
    let q = &tally.aggregate.quantities;
    let a = &r.aggregate;
    crate::figures::sweep::figures(&SweepData {
        parameters,
        distributions: [
            (&q[0].sketch, &a.t_fire),
            (&q[1].sketch, &a.theta_err_at_fire),
            (&q[2].sketch, &a.gear_hit_angle),
        ],
        subset: &tally.subset,
        fire_time_grid: grid,
    })
}

/// The sweep's `report.html` page: headline, summary (keys into `sweep.json`), figures, the
/// samples table, the swept parameters, the sweep's provenance, the system file and the page's
/// provenance. `merged`: the output of `merge`.
fn report_page(
    merged: bool,
    r: &SweepReport,
    json: &serde_json::Value,
    tally: &Tally,
    figures: &[crate::figures::Figure],
    system_text: Option<&str>,
    page_fmus: Vec<(String, String, String)>,
) -> crate::report::Report {
    use crate::report::{number, yes_no, PageFigure, Report, SummaryRow, Table};
    let a = &r.aggregate;
    let p = &r.provenance;
    let of = thousands(p.samples);
    let scope = match (merged, p.shard) {
        (false, Some([k, n])) => format!("shard {k}/{n} of a sweep of {of}"),
        (false, None) => format!("a sweep of {of}"),
        (true, _) if r.complete => format!("the merged shards of a sweep of {of}"),
        (true, _) => format!("a partial merge of the shards of a sweep of {of}"),
    };
    let status = match &r.incomplete {
        None => "Complete.".to_string(),
        Some(why) => format!("INCOMPLETE: {why}."),
    };
    let without = if a.t_fire.n == 0 {
        " No sample fired: there are no figures of the fire time, the error at fire or the hit \
         angle."
    } else if a.gear_hit_angle.n == 0 {
        " No sample's gear hit: there are no figures of the hit angle."
    } else {
        ""
    };
    let headline = format!(
        "{} samples ({scope}): {:.1} % fired, {:.1} % gear hit, {} runs failed. {status}{without}",
        thousands(a.samples as u64),
        100.0 * a.fired_fraction,
        100.0 * a.gear_hit_fraction,
        thousands(a.failed as u64),
    );
    let count = |v: &serde_json::Value| v.as_u64().map(thousands);
    let mut summary: Vec<Option<SummaryRow>> = vec![
        SummaryRow::of(json, "complete", "complete", yes_no),
        SummaryRow::of(json, "samples in the sweep", "provenance.samples", count),
        SummaryRow::of(json, "samples here", "aggregate.samples", count),
        SummaryRow::of(
            json,
            "runs failed (FMU or master error)",
            "aggregate.failed",
            count,
        ),
        SummaryRow::of(
            json,
            "fired",
            "aggregate.fired_fraction",
            number(100.0, 1, "%"),
        ),
        SummaryRow::of(
            json,
            "gear hit",
            "aggregate.gear_hit_fraction",
            number(100.0, 1, "%"),
        ),
        SummaryRow::of(json, "seed", "provenance.seed", |v| {
            v.as_u64().map(|n| n.to_string())
        }),
    ];
    let deg = 180.0 / std::f64::consts::PI;
    for (key, what, stats, k, decimals, unit) in [
        ("t_fire", "fire time", &a.t_fire, 1.0, 4, "s"),
        (
            "theta_err_at_fire",
            "error at fire",
            &a.theta_err_at_fire,
            deg,
            3,
            "deg",
        ),
        (
            "gear_hit_angle",
            "gear hit angle",
            &a.gear_hit_angle,
            deg,
            3,
            "deg",
        ),
        (
            "max_abs_omega_cmd",
            "max |omega_cmd|",
            &a.max_abs_omega_cmd,
            1.0,
            2,
            "rad/s",
        ),
    ] {
        summary.push(SummaryRow::of(
            json,
            &format!("{what}: samples with a value"),
            &format!("aggregate.{key}.n"),
            count,
        ));
        // Without a value the statistics are 0 in sweep.json: shown as n/a.
        let shown = number(k, decimals, unit);
        let fmt = |v: &serde_json::Value| if stats.n == 0 { None } else { shown(v) };
        for (stat, label) in [
            ("mean", "mean"),
            ("sd", "standard deviation"),
            ("min", "minimum"),
            ("p50", "median"),
            ("p95", "95th percentile"),
            ("max", "maximum"),
        ] {
            summary.push(SummaryRow::of(
                json,
                &format!("{what}: {label}"),
                &format!("aggregate.{key}.{stat}"),
                fmt,
            ));
        }
    }
    let (rows, note) = tally.table.rows();
    let mut headers = tally.table.headers.clone();
    for h in headers.iter_mut().skip(1).take(tally.table.parameters) {
        if let Some(unit) = r
            .parameters
            .iter()
            .find(|p| &p.variable == h)
            .and_then(|p| p.unit.as_deref())
        {
            *h = format!("{h} ({unit})");
        }
    }
    let samples = Table {
        id: "samples".into(),
        heading: "Samples".into(),
        note,
        headers,
        rows,
        sortable: true,
    };
    let parameters = Table {
        id: "parameters".into(),
        heading: "Swept parameters".into(),
        note: "Each sample sets the variable to nominal + U(low, high), or for a relative \
               spread to nominal x (1 + U(low, high)), from a seed that depends only on the \
               sweep's seed and the sample's index."
            .into(),
        headers: [
            "variable", "what", "nominal", "low", "high", "spread", "unit",
        ]
        .map(String::from)
        .to_vec(),
        rows: r
            .parameters
            .iter()
            .map(|x| {
                (
                    vec![
                        x.variable.clone(),
                        x.description.clone().unwrap_or_default(),
                        x.nominal.to_string(),
                        x.low.to_string(),
                        x.high.to_string(),
                        if x.relative { "relative" } else { "absolute" }.into(),
                        x.unit.clone().unwrap_or_default(),
                    ],
                    false,
                )
            })
            .collect(),
        sortable: false,
    };
    let mut prov_rows = vec![
        vec!["system file".to_string(), p.system.clone()],
        vec!["system file SHA-256".into(), p.system_sha256.clone()],
        vec!["seed".into(), p.seed.to_string()],
        vec!["samples in the sweep".into(), p.samples.to_string()],
        vec![
            "shard".into(),
            p.shard.map_or_else(
                || "none (the whole sweep)".into(),
                |[k, n]| format!("{k}/{n}"),
            ),
        ],
        vec!["bench version".into(), p.bench_version.clone()],
    ];
    prov_rows.extend(
        p.fmus
            .iter()
            .map(|(u, g)| vec![format!("FMU GUID of {u}"), g.clone()]),
    );
    let provenance = Table {
        id: "sweep-provenance".into(),
        heading: "Sweep provenance".into(),
        note: "What the samples depend on (sweep.json's provenance): two outputs with the same \
               provenance hold the same samples, and merge refuses shards whose provenance \
               differs."
            .into(),
        headers: vec!["what".into(), "value".into()],
        rows: prov_rows.into_iter().map(|r| (r, false)).collect(),
        sortable: false,
    };
    let mut tables = vec![samples];
    if !r.parameters.is_empty() {
        tables.push(parameters);
    }
    tables.push(provenance);
    Report {
        title: format!("Sweep of {}", p.system),
        headline,
        summary_file: "sweep.json".into(),
        summary: summary.into_iter().flatten().collect(),
        figures: figures.iter().map(PageFigure::from).collect(),
        tables,
        listings: Vec::new(),
        system_file: system_text.map(|t| (p.system.clone(), t.to_string())),
        provenance: Some(crate::report::Provenance::now(page_fmus)),
    }
}

/// One shard output read back: its report and its `samples.csv` rows, streamed.
struct ShardInput {
    dir: PathBuf,
    report: SweepReport,
    header: String,
    lines: std::io::Lines<std::io::BufReader<std::fs::File>>,
    next: Option<(u64, String)>,
}

impl ShardInput {
    fn open(input: &Path) -> Result<ShardInput> {
        let dir = if input.is_dir() {
            input.to_path_buf()
        } else {
            input.parent().map(Path::to_path_buf).unwrap_or_default()
        };
        let bad = |detail: String| Error::SystemFile {
            path: input.to_path_buf(),
            detail,
        };
        let json = dir.join("sweep.json");
        let text = std::fs::read_to_string(&json).map_err(|e| {
            bad(format!(
                "no readable sweep.json beside samples.csv ({e}): merge takes the output \
                 directories of `harpoon-bench sweep`"
            ))
        })?;
        let report: SweepReport = serde_json::from_str(&text).map_err(|e| {
            bad(format!(
                "sweep.json has no provenance this bench reads ({e}); was it written by an \
                 older harpoon-bench? Re-run the shard"
            ))
        })?;
        let csv = dir.join("samples.csv");
        let file = std::fs::File::open(&csv).map_err(|e| Error::io(&csv, e))?;
        let mut lines = std::io::BufReader::new(file).lines();
        let header = lines
            .next()
            .transpose()
            .map_err(|e| Error::io(&csv, e))?
            .ok_or_else(|| bad("samples.csv is empty".into()))?;
        let mut s = ShardInput {
            dir,
            report,
            header,
            lines,
            next: None,
        };
        s.advance()?;
        Ok(s)
    }

    /// The text of the shard's copy of the system file (`system.toml`), if it is there and its
    /// SHA-256 is the provenance's.
    fn system_text(&self) -> Option<String> {
        use sha2::Digest;
        let path = self.dir.join(SYSTEM_COPY);
        let text = std::fs::read_to_string(&path).ok()?;
        let digest: String = sha2::Sha256::digest(text.as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        if digest == self.report.provenance.system_sha256 {
            Some(text)
        } else {
            log::warn!(
                "{}: not the system file of the sweep (SHA-256 differs); the merged report \
                 leaves the system file out",
                path.display()
            );
            None
        }
    }

    /// Reads the next row (skipping blank lines).
    fn advance(&mut self) -> Result<()> {
        self.next = None;
        for line in self.lines.by_ref() {
            let line = line.map_err(|e| Error::io(self.dir.join("samples.csv"), e))?;
            if line.is_empty() {
                continue;
            }
            let i = line
                .split(',')
                .next()
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| Error::SystemFile {
                    path: self.dir.join("samples.csv"),
                    detail: format!("row '{line}' has no sample index"),
                })?;
            self.next = Some((i, line));
            break;
        }
        Ok(())
    }
}

/// Merges shard outputs (their directories, or their `samples.csv`) into `out`: the same
/// provenance but the shard, each shard complete, every index exactly once and where its shard
/// puts it. A set that misses shards is merged and marked incomplete. Writes what a sweep does
/// (the system file and the swept parameters come from the first shard).
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<SweepReport> {
    if inputs.is_empty() {
        return Err(Error::Usage("merge: name at least one shard output".into()));
    }
    let mut shards: Vec<ShardInput> = inputs
        .iter()
        .map(|p| ShardInput::open(p))
        .collect::<Result<_>>()?;
    let refuse = |s: &ShardInput, detail: String| Error::SystemFile {
        path: s.dir.clone(),
        detail,
    };
    let first = shards[0].report.provenance.clone();
    let Some([_, n]) = first.shard else {
        return Err(refuse(
            &shards[0],
            "is a whole sweep, not a shard (--shard K/N): there is nothing to merge it with".into(),
        ));
    };
    let mut seen_k = std::collections::BTreeSet::new();
    for s in &shards {
        let p = &s.report.provenance;
        let differs = |what: &str, a: &dyn std::fmt::Debug, b: &dyn std::fmt::Debug| {
            refuse(
                s,
                format!(
                    "{what} is {a:?} here but {b:?} in {}: shards must come from one sweep",
                    shards[0].dir.display()
                ),
            )
        };
        if p.system_sha256 != first.system_sha256 {
            return Err(differs(
                "the system file (SHA-256)",
                &p.system_sha256,
                &first.system_sha256,
            ));
        }
        if p.seed != first.seed {
            return Err(differs("the seed", &p.seed, &first.seed));
        }
        if p.samples != first.samples {
            return Err(differs("the number of samples", &p.samples, &first.samples));
        }
        if p.fmus != first.fmus {
            return Err(differs("the FMUs (GUIDs)", &p.fmus, &first.fmus));
        }
        if p.bench_version != first.bench_version {
            return Err(differs(
                "the bench version",
                &p.bench_version,
                &first.bench_version,
            ));
        }
        if s.header != shards[0].header {
            return Err(differs(
                "the samples.csv header",
                &s.header,
                &shards[0].header,
            ));
        }
        let Some([k, nk]) = p.shard else {
            return Err(refuse(s, "is a whole sweep, not a shard".into()));
        };
        if nk != n {
            return Err(differs("the shard count N", &nk, &n));
        }
        if !seen_k.insert(k) {
            return Err(refuse(s, format!("shard {k}/{n} is given twice")));
        }
        if !s.report.complete {
            return Err(refuse(
                s,
                format!(
                    "shard {k}/{n} is incomplete ({}): re-run it",
                    s.report.incomplete.as_deref().unwrap_or("interrupted")
                ),
            ));
        }
    }
    let missing: Vec<u64> = (1..=n).filter(|k| !seen_k.contains(k)).collect();
    let mut writer = SamplesWriter::create(out, &shards[0].header)?;
    let mut tally = Tally::new(&writer.columns);
    // Each shard k holds k-1, k-1+n, ...: check that as the rows go by, in index order.
    let mut expected: Vec<u64> = shards
        .iter()
        .map(|s| s.report.provenance.shard.map_or(0, |[k, _]| k - 1))
        .collect();
    while let Some(pick) = (0..shards.len())
        .filter(|&j| shards[j].next.is_some())
        .min_by_key(|&j| shards[j].next.as_ref().map(|(i, _)| *i))
    {
        let (i, row) = shards[pick].next.take().unwrap_or_default();
        if i != expected[pick] {
            let [k, _] = shards[pick].report.provenance.shard.unwrap_or([0, 0]);
            let detail = if i < expected[pick] {
                format!("sample {i} appears twice or out of order in shard {k}/{n}")
            } else if expected[pick] >= first.samples {
                format!("sample {i} is beyond the sweep's {} samples", first.samples)
            } else {
                format!(
                    "sample {} is missing in shard {k}/{n} (a gap before sample {i}): re-run it",
                    expected[pick]
                )
            };
            return Err(refuse(&shards[pick], detail));
        }
        expected[pick] += n;
        writer.row(&row)?;
        tally.add_row(&writer.columns, &row);
        shards[pick].advance()?;
    }
    for (s, e) in shards.iter().zip(&expected) {
        if *e < first.samples {
            let [k, _] = s.report.provenance.shard.unwrap_or([0, 0]);
            return Err(refuse(
                s,
                format!("shard {k}/{n} ends before sample {e}: its samples.csv is truncated"),
            ));
        }
    }
    writer.finish()?;
    let report = SweepReport {
        provenance: Provenance {
            shard: None,
            ..first.clone()
        },
        complete: missing.is_empty(),
        incomplete: (!missing.is_empty()).then(|| {
            format!(
                "shards {} of {n} are missing",
                missing
                    .iter()
                    .map(u64::to_string)
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }),
        aggregate: tally.aggregate.summary(),
        parameters: shards[0].report.parameters.clone(),
    };
    // Partial merges keep the shard count, so they are told apart from the whole sweep.
    let report = if report.complete {
        report
    } else {
        SweepReport {
            provenance: Provenance {
                shard: first.shard,
                ..report.provenance.clone()
            },
            ..report
        }
    };
    let system_text = shards[0].system_text();
    let written: Option<SystemFile> = system_text.as_deref().and_then(|t| toml::from_str(t).ok());
    let page_fmus = first
        .fmus
        .iter()
        .map(|(unit, guid)| {
            let fmu = written
                .as_ref()
                .and_then(|f| f.units.iter().find(|u| &u.name == unit))
                .and_then(|u| u.fmu.clone())
                .map(|f| format!("{f} (as the system file names it)"))
                .unwrap_or_else(|| "not recorded (see the shards' report.html)".into());
            (unit.clone(), fmu, guid.clone())
        })
        .collect();
    write_outputs(
        true,
        out,
        &report,
        &tally,
        system_text.as_deref(),
        page_fmus,
    )?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `samples.csv` row of sample `i` with one parameter: fired and hit unless told.
    fn row(i: u64, fired: bool, hit: bool, error: &str) -> String {
        let (t, e, a) = if fired {
            ("0.2", "0.04", if hit { "0.05" } else { "" })
        } else {
            ("", "", "")
        };
        format!(
            "{i},{},0.01,{},{t},{e},{},{a},,135,,{error}",
            sample_seed(1, i),
            fired as i32,
            (fired && hit) as i32
        )
    }

    const HEADER: &str = "sample,seed,plant.roll0,fired,t_fire,theta_err_at_fire,gear_hit,\
                          gear_hit_angle,t_hit,max_abs_omega_cmd,momentum_drift,error";

    #[test]
    fn the_samples_table_is_bounded_and_lists_failures_first() {
        let cols = SampleColumns::of(HEADER).unwrap();
        let mut tally = Tally::with_bounds(&cols, 10, 50);
        for i in 0..1000 {
            let r = match i % 97 {
                5 => row(i, false, false, ""),
                6 => row(i, true, false, ""),
                7 => row(i, false, false, "plant: fmi2DoStep failed; really"),
                _ => row(i, true, true, ""),
            };
            tally.add_row(&cols, &r);
        }
        let (rows, note) = tally.table.rows();
        assert_eq!(rows.len(), 10);
        // 33 failures (3 in every 97 rows): the first 10 fill the table.
        assert!(rows.iter().all(|r| r.1));
        assert_eq!(rows[0].0[0], "5");
        let run_failed = rows.iter().find(|r| r.0[0] == "7").unwrap();
        assert_eq!(run_failed.0[8], "n/a", "a failed run measured no command");
        assert_eq!(run_failed.0[9], "plant: fmi2DoStep failed; really");
        assert!(note.starts_with("10 of 1,000 samples: the first 10 of the 33 failures by index, then none of the 967 others;"), "{note}");
        let mut tally = Tally::with_bounds(&cols, 10, 50);
        for i in 0..100 {
            tally.add_row(&cols, &row(i, i != 42, i != 42, ""));
        }
        let (rows, note) = tally.table.rows();
        assert_eq!(
            rows.iter()
                .map(|r| (r.0[0].as_str(), r.1))
                .collect::<Vec<_>>()[..3],
            [("42", true), ("0", false), ("1", false)]
        );
        assert_eq!(rows.len(), 10);
        assert!(
            note.starts_with(
                "10 of 100 samples: the 1 failure, then the first 9 of the 99 others by index;"
            ),
            "{note}"
        );
        assert_eq!(rows[0].0[1], "0.0100000");
        assert_eq!(&rows[0].0[2..5], ["no", "n/a", "n/a"]);
        assert!(tally.subset.held() <= 100);
        assert_eq!(tally.parameters, ["plant.roll0"]);
    }

    #[test]
    fn sketch_quantiles_are_within_the_bin_width_and_order_preserving() {
        let mut sk = Sketch::default();
        let mut v: Vec<f64> = (0..5000)
            .map(|i| ((i * 7919) % 5000) as f64 * 1e-3 - 1.2)
            .collect();
        for &x in &v {
            sk.add(x);
        }
        v.sort_by(f64::total_cmp);
        let (min, max) = (v[0], v[v.len() - 1]);
        for p in [0.0, 0.1, 0.5, 0.95, 1.0] {
            let exact = v[((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
            let got = sk.quantile(p, v.len() as u64, min, max);
            let tol = exact.abs() * 2f64.powi(-(Sketch::MANTISSA_BITS as i32)) + 1e-300;
            assert!((got - exact).abs() <= tol, "p {p}: {got} vs {exact}");
        }
        let mids: Vec<f64> = sk.bins().map(|(x, _)| x).collect();
        assert!(mids.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(sk.bins().map(|(_, c)| c).sum::<u64>(), 5000);
    }
}
