//! Monte Carlo sweeps of a flip system over the spreads of its `[sweep]` table, on all cores
//! (rayon), with deterministic per-sample seeds so that shards (`--shard K/N`, one per machine
//! of a Slurm or Kubernetes job array) merged with [`merge_samples`] give exactly the
//! single-machine result.

use std::path::Path;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::fmi2::ImportedFmu;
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

fn nominal_values(file: &SystemFile, fmus: &[ImportedFmu]) -> Result<Vec<f64>> {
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
            if let Some(x) = file.units[ui].start.get(&v) {
                if let Some(f) = x.as_float().or_else(|| x.as_integer().map(|i| i as f64)) {
                    return Ok(f);
                }
            }
            let var = fmus[ui].model_description().variable(&v).ok_or_else(|| {
                Error::UnknownVariable {
                    unit: u.clone(),
                    variable: v.clone(),
                    hint: String::new(),
                }
            })?;
            Ok(var
                .attributes
                .start
                .as_deref()
                .and_then(|s| s.parse().ok())
                .unwrap_or(0.0))
        })
        .collect()
}

fn run_sample(
    path: &Path,
    file: &SystemFile,
    fmus: &[ImportedFmu],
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
        let mut flip = FlipSummaryObserver::new(master.units(), "plant", "controller")?;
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

/// Runs the samples of `shard` (all when None) of a sweep of `samples` samples in parallel.
/// `progress` is called after each finished sample.
pub fn run_sweep(
    path: &Path,
    samples: u64,
    shard: Option<Shard>,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<SampleResult>> {
    let file = SystemFile::read(path)?;
    if file.summary.as_deref() != Some("flip") {
        return Err(Error::SystemFile {
            path: path.to_path_buf(),
            detail: "sweeps need summary = \"flip\" (units plant and controller)".into(),
        });
    }
    let base_seed = file.sweep.as_ref().map(|s| s.seed).unwrap_or(0);
    let fmus = import_fmus(path, &file)?;
    let nominal = nominal_values(&file, &fmus)?;
    let indices: Vec<u64> = (0..samples)
        .filter(|i| shard.is_none_or(|s| i % s.n == s.k - 1))
        .collect();
    let mut results: Vec<SampleResult> = indices
        .par_iter()
        .map(|&i| {
            let seed = sample_seed(base_seed, i);
            let values = draw(&file, &nominal, seed);
            let r = run_sample(path, &file, &fmus, i, seed, values);
            progress();
            r
        })
        .collect();
    results.sort_by_key(|r| r.index);
    Ok(results)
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
        s.gear_hit as i32,
        opt(s.gear_hit_angle),
        opt(s.t_hit),
        crate::observer::format_real(s.max_abs_omega_cmd),
        crate::observer::format_real(s.momentum_drift),
        r.error.as_deref().unwrap_or("").replace([',', '\n'], ";")
    ));
    row
}

/// Writes `samples.csv`.
pub fn write_samples(path: &Path, header: &str, rows: &[String]) -> Result<()> {
    let mut text = String::with_capacity(rows.len() * 120);
    text.push_str(header);
    text.push('\n');
    for r in rows {
        text.push_str(r);
        text.push('\n');
    }
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

/// Merges shard `samples.csv` files: same header, no duplicate sample, sorted by sample.
/// Returns the header and the rows.
pub fn merge_samples(files: &[&Path]) -> Result<(String, Vec<String>)> {
    let mut header: Option<String> = None;
    let mut rows: Vec<(u64, String)> = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(f).map_err(|e| Error::io(*f, e))?;
        let mut lines = text.lines();
        let h = lines.next().unwrap_or_default().to_string();
        match &header {
            None => header = Some(h),
            Some(prev) if *prev != h => {
                return Err(Error::Usage(format!(
                    "{}: header differs from the first file's; shards must come from the same system file",
                    f.display()
                )))
            }
            _ => {}
        }
        for l in lines.filter(|l| !l.is_empty()) {
            let i: u64 = l
                .split(',')
                .next()
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| {
                    Error::Usage(format!("{}: row '{l}' has no sample index", f.display()))
                })?;
            rows.push((i, l.to_string()));
        }
    }
    rows.sort_by_key(|(i, _)| *i);
    for w in rows.windows(2) {
        if w[0].0 == w[1].0 {
            return Err(Error::Usage(format!(
                "sample {} appears twice; were shards overlapping?",
                w[0].0
            )));
        }
    }
    Ok((
        header.unwrap_or_default(),
        rows.into_iter().map(|(_, r)| r).collect(),
    ))
}

/// Statistics of one column.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ColumnStats {
    /// Samples with a value.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub sd: f64,
    /// Minimum.
    pub min: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Maximum.
    pub max: f64,
}

fn stats(mut v: Vec<f64>) -> ColumnStats {
    if v.is_empty() {
        return ColumnStats::default();
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let mean = v.iter().sum::<f64>() / n as f64;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n.max(2) - 1) as f64;
    let q = |p: f64| v[((p * (n - 1) as f64).round() as usize).min(n - 1)];
    ColumnStats {
        n,
        mean,
        sd: var.sqrt(),
        min: v[0],
        p50: q(0.5),
        p95: q(0.95),
        max: v[n - 1],
    }
}

/// The aggregate of a sweep, computed from `samples.csv` rows only.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct SweepAggregate {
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
    /// Fire times (s), for histograms.
    #[serde(skip)]
    pub t_fire_values: Vec<f64>,
    /// Hit angles (rad), for histograms.
    #[serde(skip)]
    pub gear_hit_angle_values: Vec<f64>,
}

/// Aggregates `samples.csv` rows.
pub fn aggregate(header: &str, rows: &[String]) -> Result<SweepAggregate> {
    let cols: Vec<&str> = header.split(',').collect();
    let col = |name: &str| {
        cols.iter()
            .position(|c| *c == name)
            .ok_or_else(|| Error::Usage(format!("samples.csv lacks column '{name}'")))
    };
    let (fired, t_fire, err, hit, angle, cmd, error) = (
        col("fired")?,
        col("t_fire")?,
        col("theta_err_at_fire")?,
        col("gear_hit")?,
        col("gear_hit_angle")?,
        col("max_abs_omega_cmd")?,
        col("error")?,
    );
    let mut a = SweepAggregate {
        samples: rows.len(),
        ..Default::default()
    };
    let (mut tf, mut te, mut ga, mut mc) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut n_fired, mut n_hit) = (0usize, 0usize);
    for r in rows {
        let c: Vec<&str> = r.split(',').collect();
        let num = |i: usize| c.get(i).and_then(|s| s.parse::<f64>().ok());
        if c.get(error).is_some_and(|s| !s.is_empty()) {
            a.failed += 1;
            continue;
        }
        if c.get(fired) == Some(&"1") {
            n_fired += 1;
        }
        if c.get(hit) == Some(&"1") {
            n_hit += 1;
        }
        tf.extend(num(t_fire));
        te.extend(num(err));
        ga.extend(num(angle));
        mc.extend(num(cmd));
    }
    let n = rows.len().max(1) as f64;
    a.fired_fraction = n_fired as f64 / n;
    a.gear_hit_fraction = n_hit as f64 / n;
    a.t_fire_values = tf.clone();
    a.gear_hit_angle_values = ga.clone();
    a.t_fire = stats(tf);
    a.theta_err_at_fire = stats(te);
    a.gear_hit_angle = stats(ga);
    a.max_abs_omega_cmd = stats(mc);
    Ok(a)
}

/// The aggregate as a text table (angles in degrees).
pub fn aggregate_table(a: &SweepAggregate) -> String {
    let deg = 180.0 / std::f64::consts::PI;
    let mut t = format!(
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
    );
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

/// Writes `sweep.json`, `table.txt` and the histograms `t_fire.png`, `gear_hit_angle.png`.
pub fn write_aggregate(dir: &Path, a: &SweepAggregate) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let json = dir.join("sweep.json");
    std::fs::write(
        &json,
        serde_json::to_string_pretty(a).unwrap_or_default() + "\n",
    )
    .map_err(|e| Error::io(&json, e))?;
    let table = dir.join("table.txt");
    std::fs::write(&table, aggregate_table(a)).map_err(|e| Error::io(&table, e))?;
    let deg: Vec<f64> = a
        .gear_hit_angle_values
        .iter()
        .map(|x| x.to_degrees())
        .collect();
    crate::observer::write_histogram(&a.t_fire_values, "fire time (s)", &dir.join("t_fire.png"))?;
    crate::observer::write_histogram(
        &deg,
        "gear hit angle (deg)",
        &dir.join("gear_hit_angle.png"),
    )?;
    Ok(())
}
