//! `harpoon-bench compare`: several run directories (of `harpoon-bench run`: HIL against
//! simulation, two parameter sets, two masters) overlaid on the same flip figures, and the
//! differences of their summary fields tabulated (`compare.json`, `table.txt`, `report.html`).
//!
//! A run directory is read back from its files only: `summary.json` (required), `results.csv`
//! (the figures' data; read row by row into a bounded, evenly decimated copy) and `run.json`
//! (the figures' guides and the provenance; older runs without it are drawn without guides).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::figures::flip::{FlipParameters, FlipRun};
use crate::figures::{self, Figure};
use crate::report::{PageFigure, Provenance, Report, Table};
use crate::run::RunRecord;

/// Samples kept per run for the figures (every k-th row of `results.csv` beyond this).
pub const RETAINED_ROWS: usize = 20_000;

/// The summary fields compared: (key, label, scale, unit).
const FIELDS: &[(&str, &str, f64, &str)] = &[
    ("fired", "gear fired", 1.0, ""),
    ("t_fire", "fire time", 1.0, "s"),
    (
        "theta_err_at_fire",
        "attitude error at fire",
        180.0 / std::f64::consts::PI,
        "deg",
    ),
    ("gear_hit", "gear hit the ceiling", 1.0, ""),
    (
        "gear_hit_angle",
        "hit angle",
        180.0 / std::f64::consts::PI,
        "deg",
    ),
    ("t_hit", "hit time", 1.0, "s"),
    (
        "max_abs_omega_cmd",
        "largest joint-rate command",
        1.0,
        "rad/s",
    ),
    ("momentum_drift", "angular momentum drift", 1.0, "N m s"),
    ("steps", "macro steps", 1.0, ""),
    ("end_time", "end time", 1.0, "s"),
    ("real_time_factor", "real-time factor", 1.0, "x"),
];

/// One run directory read back.
#[derive(Debug, Clone)]
pub struct RunDir {
    /// The directory.
    pub dir: PathBuf,
    /// Its label in legends and tables.
    pub label: String,
    /// `summary.json`.
    pub summary: serde_json::Value,
    /// `run.json`, if the run wrote one.
    pub record: Option<RunRecord>,
    /// The decimated results.
    pub run: FlipRun,
}

impl RunDir {
    /// Reads `dir` (a `harpoon-bench run` output directory).
    pub fn read(dir: &Path, label: &str) -> Result<RunDir> {
        let bad = |path: PathBuf, detail: String| Error::BadResults { path, detail };
        if !dir.is_dir() {
            return Err(bad(
                dir.to_path_buf(),
                "not a directory: compare takes the output directories of `harpoon-bench run`"
                    .into(),
            ));
        }
        let summary_path = dir.join("summary.json");
        let text = std::fs::read_to_string(&summary_path).map_err(|e| {
            bad(
                summary_path.clone(),
                format!("{e}: not a run directory (harpoon-bench run writes summary.json)"),
            )
        })?;
        let summary: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
            bad(
                summary_path.clone(),
                format!("not JSON ({e}); run the system again"),
            )
        })?;
        let record_path = dir.join("run.json");
        let record = match std::fs::read_to_string(&record_path) {
            Ok(t) => Some(serde_json::from_str::<RunRecord>(&t).map_err(|e| {
                bad(
                    record_path.clone(),
                    format!("not a run record ({e}); run the system again"),
                )
            })?),
            Err(_) => None,
        };
        let (time, columns) = read_results(&dir.join("results.csv"))?;
        let roles = record
            .as_ref()
            .map(|r| r.flip_units.clone())
            .unwrap_or_default();
        let columns = columns
            .into_iter()
            .filter_map(|(name, v)| Some((roles.role_of(&name)?, v)))
            .collect();
        let params = record
            .as_ref()
            .and_then(|r| r.flip_parameters.clone())
            .unwrap_or_else(FlipParameters::default);
        Ok(RunDir {
            dir: dir.to_path_buf(),
            label: label.into(),
            run: FlipRun {
                label: label.into(),
                time,
                columns,
                params,
                summary: summary.clone(),
            },
            summary,
            record,
        })
    }
}

/// Sample times and the numeric columns by name.
pub type Columns = (Vec<f64>, HashMap<String, Vec<f64>>);

/// Reads `results.csv` (first column `time`; Booleans as 0/1 or true/false) into at most
/// about [`RETAINED_ROWS`] evenly spaced rows: the stride doubles each time the copy fills.
pub fn read_results(path: &Path) -> Result<Columns> {
    let bad = |detail: String| Error::BadResults {
        path: path.to_path_buf(),
        detail,
    };
    let mut r = csv::ReaderBuilder::new().from_path(path).map_err(|e| {
        bad(format!(
            "{e}: the run's results (harpoon-bench run writes results.csv)"
        ))
    })?;
    let headers: Vec<String> = r
        .headers()
        .map_err(|e| bad(e.to_string()))?
        .iter()
        .map(str::to_string)
        .collect();
    if headers.first().map(String::as_str) != Some("time") {
        return Err(bad(format!(
            "the first column is '{}', not 'time': not a results file of harpoon-bench",
            headers.first().cloned().unwrap_or_default()
        )));
    }
    let mut rows: Vec<Vec<f64>> = vec![Vec::new(); headers.len()];
    let mut stride = 1usize;
    for (n, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| bad(format!("{e}; the file is damaged or was cut short")))?;
        if n % stride != 0 {
            continue;
        }
        for (k, col) in rows.iter_mut().enumerate() {
            let v = rec.get(k).unwrap_or("");
            col.push(match v {
                "true" => 1.0,
                "false" => 0.0,
                v => v.trim().parse().unwrap_or(f64::NAN),
            });
        }
        if rows[0].len() >= 2 * RETAINED_ROWS {
            for col in &mut rows {
                let kept: Vec<f64> = col.iter().step_by(2).copied().collect();
                *col = kept;
            }
            stride *= 2;
        }
    }
    let mut it = headers.into_iter().zip(rows);
    let time = it.next().map(|(_, t)| t).unwrap_or_default();
    Ok((time, it.collect()))
}

/// Labels for run directories: their names, made unique with the parent's where they repeat.
pub fn labels(dirs: &[PathBuf]) -> Vec<String> {
    let name = |d: &Path| {
        d.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| d.display().to_string())
    };
    let names: Vec<String> = dirs.iter().map(|d| name(d)).collect();
    names
        .iter()
        .zip(dirs)
        .enumerate()
        .map(|(i, (n, d))| {
            if names.iter().filter(|m| *m == n).count() > 1 {
                let parent = d.parent().map(name).unwrap_or_default();
                let l = format!("{parent}/{n}");
                if parent.is_empty() {
                    format!("{n} ({})", i + 1)
                } else {
                    l
                }
            } else {
                n.clone()
            }
        })
        .collect()
}

/// The outcome of a compare.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Comparison {
    /// The runs, in the order given: label, directory, and the compared summary fields.
    pub runs: Vec<serde_json::Value>,
    /// For each compared field present in some run: the values and their differences to the
    /// first run (`null` where either is missing or not a number).
    pub fields: serde_json::Map<String, serde_json::Value>,
}

/// A number of a summary field (Booleans as 0/1).
fn field_number(v: Option<&serde_json::Value>) -> Option<f64> {
    match v? {
        serde_json::Value::Bool(b) => Some(f64::from(u8::from(*b))),
        v => v.as_f64(),
    }
}

/// Compares run directories: writes the overlaid figures (`figures/`), `compare.json`,
/// `table.txt` and `report.html` into `out`; returns the comparison and the table's text.
pub fn compare(dirs: &[PathBuf], out: &Path) -> Result<(Comparison, String)> {
    if dirs.len() < 2 {
        return Err(Error::Usage(format!(
            "compare needs at least two run directories (got {})",
            dirs.len()
        )));
    }
    let labels = labels(dirs);
    let runs: Vec<RunDir> = dirs
        .iter()
        .zip(&labels)
        .map(|(d, l)| RunDir::read(d, l))
        .collect::<Result<_>>()?;
    let mut fields = serde_json::Map::new();
    for &(key, _, _, _) in FIELDS {
        let values: Vec<serde_json::Value> = runs
            .iter()
            .map(|r| {
                r.summary
                    .get(key)
                    .cloned()
                    .unwrap_or(serde_json::Value::Null)
            })
            .collect();
        if values.iter().all(serde_json::Value::is_null) {
            continue;
        }
        let base = field_number(Some(&values[0]));
        let differences: Vec<serde_json::Value> = values
            .iter()
            .map(|v| match (base, field_number(Some(v))) {
                (Some(a), Some(b)) => serde_json::json!(b - a),
                _ => serde_json::Value::Null,
            })
            .collect();
        fields.insert(
            key.into(),
            serde_json::json!({ "values": values, "differences": differences }),
        );
    }
    let comparison = Comparison {
        runs: runs
            .iter()
            .map(|r| {
                serde_json::json!({
                    "label": r.label,
                    "dir": r.dir.display().to_string(),
                    "system": r.record.as_ref().map(|x| x.system.clone()),
                })
            })
            .collect(),
        fields,
    };
    let (headers, cells) = table_cells(&runs, &comparison);
    let table = text_table(&headers, &cells);
    let out_err = |p: &Path, e: std::io::Error| Error::output(p, e);
    let fig_dir = out.join("figures");
    std::fs::create_dir_all(&fig_dir).map_err(|e| out_err(&fig_dir, e))?;
    let flip_runs: Vec<FlipRun> = runs.iter().map(|r| r.run.clone()).collect();
    let figs: Vec<Figure> = figures::flip::figures(&flip_runs);
    let mut page = Vec::new();
    for f in &figs {
        f.render(&fig_dir)?;
        page.push(PageFigure {
            caption: format!("{} Runs overlaid: {}.", f.caption, labels.join(", ")),
            ..PageFigure::from(f)
        });
    }
    let json_path = out.join("compare.json");
    std::fs::write(
        &json_path,
        serde_json::to_string_pretty(&comparison).unwrap_or_default() + "\n",
    )
    .map_err(|e| out_err(&json_path, e))?;
    let table_path = out.join("table.txt");
    std::fs::write(&table_path, &table).map_err(|e| out_err(&table_path, e))?;
    let headline = format!(
        "{} runs compared: {}.",
        runs.len(),
        runs.iter()
            .map(|r| format!(
                "{} ({})",
                r.label,
                crate::report::run_headline(&r.summary).trim_end_matches('.')
            ))
            .collect::<Vec<_>>()
            .join("; ")
    );
    Report {
        title: format!("harpoon-bench compare {}", labels.join(" vs ")),
        headline,
        summary_file: "compare.json".into(),
        summary: Vec::new(),
        figures: page,
        tables: vec![Table {
            id: "differences".into(),
            heading: "Summary fields".into(),
            note: format!(
                "Each run's value and its difference to the first run ({}).",
                labels[0]
            ),
            headers,
            rows: cells.into_iter().map(|r| (r, false)).collect(),
            sortable: false,
        }],
        listings: Vec::new(),
        system_file: None,
        provenance: Some(Provenance::now(
            runs.iter()
                .filter_map(|r| r.record.as_ref())
                .flat_map(|rec| rec.provenance.fmus.iter().cloned())
                .collect(),
        )),
    }
    .write(out)?;
    Ok((comparison, table))
}

/// A compared value as shown: yes/no for Booleans, whole numbers for counts.
fn fmt_field(key: &str, v: Option<f64>, difference: bool) -> String {
    match (key, v) {
        ("fired" | "gear_hit", Some(x)) if !difference => {
            if x != 0.0 { "yes" } else { "no" }.into()
        }
        ("fired" | "gear_hit", Some(x)) => if x == 0.0 { "same" } else { "differs" }.into(),
        ("steps", Some(x)) => format!("{x:.0}"),
        _ => fmt_value(v),
    }
}

fn fmt_value(v: Option<f64>) -> String {
    match v {
        None => "n/a".into(),
        Some(0.0) => "0".into(),
        Some(x) if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e6) => format!("{x:.3e}"),
        Some(x) => format!("{x:.4}"),
    }
}

/// The comparison's table: headers (field, each run, each run's difference to the first) and
/// one row of shown values per compared field.
fn table_cells(runs: &[RunDir], c: &Comparison) -> (Vec<String>, Vec<Vec<String>>) {
    let mut headers = vec!["field".to_string()];
    for (i, r) in runs.iter().enumerate() {
        headers.push(r.label.clone());
        if i > 0 {
            headers.push(format!("{} - {}", r.label, runs[0].label));
        }
    }
    let rows = FIELDS
        .iter()
        .filter(|(key, ..)| c.fields.contains_key(*key))
        .map(|&(key, label, k, unit)| {
            let mut row = vec![if unit.is_empty() {
                label.to_string()
            } else {
                format!("{label} ({unit})")
            }];
            let b = field_number(runs[0].summary.get(key));
            for (i, r) in runs.iter().enumerate() {
                let v = field_number(r.summary.get(key));
                row.push(fmt_field(key, v.map(|x| x * k), false));
                if i > 0 {
                    row.push(fmt_field(key, v.zip(b).map(|(x, y)| (x - y) * k), true));
                }
            }
            row
        })
        .collect();
    (headers, rows)
}

/// The table as text, columns aligned (printed and written to `table.txt`).
fn text_table(headers: &[String], cells: &[Vec<String>]) -> String {
    let rows: Vec<&[String]> = std::iter::once(headers)
        .chain(cells.iter().map(Vec::as_slice))
        .collect();
    let widths: Vec<usize> = (0..rows[0].len())
        .map(|j| rows.iter().map(|r| r[j].chars().count()).max().unwrap_or(0))
        .collect();
    let mut s = String::new();
    for r in rows {
        let line: Vec<String> = r
            .iter()
            .zip(&widths)
            .enumerate()
            .map(|(j, (c, w))| {
                if j == 0 {
                    format!("{c:<w$}")
                } else {
                    format!("{c:>w$}")
                }
            })
            .collect();
        s.push_str(line.join("  ").trim_end());
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_unique() {
        let l = labels(&[
            PathBuf::from("a/run"),
            PathBuf::from("b/run"),
            PathBuf::from("c/hil"),
        ]);
        assert_eq!(l, ["a/run", "b/run", "hil"]);
    }

    #[test]
    fn results_are_decimated_evenly_and_booleans_read() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("results.csv");
        let mut text = String::from("time,plant.x,plant.b\n");
        let n = 5 * RETAINED_ROWS;
        for i in 0..n {
            text.push_str(&format!(
                "{i},{},{}\n",
                2 * i,
                if i % 2 == 0 { "true" } else { "0" }
            ));
        }
        std::fs::write(&p, text).unwrap();
        let (t, cols) = read_results(&p).unwrap();
        assert!(
            t.len() <= 2 * RETAINED_ROWS && t.len() >= RETAINED_ROWS / 2,
            "{}",
            t.len()
        );
        let d = t[1] - t[0];
        assert!(t.windows(2).all(|w| w[1] - w[0] == d), "even spacing");
        assert_eq!(cols["plant.x"][3], 2.0 * t[3]);
        assert_eq!(cols["plant.b"][0], 1.0);
    }

    #[test]
    fn a_file_that_is_not_results_is_refused_with_its_name() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("results.csv");
        std::fs::write(&p, "a,b\n1,2\n").unwrap();
        let e = read_results(&p).unwrap_err().to_string();
        assert!(e.contains("results.csv") && e.contains("not 'time'"), "{e}");
    }
}
