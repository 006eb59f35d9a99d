//! `report.html`: one self-contained page per run, compare and sweep output (no network; the
//! figures are the SVG files beside it): headline, summary table, figures with captions, tables
//! (sortable where asked), the system file and the provenance.
//!
//! The page is also checked by machine (`tests/python/test_report_browser.py`): every summary
//! value is an element with `data-key` (the dotted path of the value in the JSON file named by
//! `<meta name="harpoon-summary">`) and `data-value` (the value as serde_json prints it); sortable
//! tables have `<th data-sort>` headers, and rows `data-failed`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Where a run's results came from: bench version, FMUs, command line, date.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Provenance {
    /// `harpoon-bench` version.
    pub bench_version: String,
    /// (unit, FMU file, GUID) of every FMU unit.
    pub fmus: Vec<(String, String, String)>,
    /// The command line of the process that wrote the output.
    pub command_line: String,
    /// When (UTC, RFC 3339).
    pub date: String,
}

impl Provenance {
    /// The provenance of this process now, with its FMUs' (unit, file, GUID).
    pub fn now(fmus: Vec<(String, String, String)>) -> Self {
        Provenance {
            bench_version: env!("CARGO_PKG_VERSION").to_string(),
            fmus,
            command_line: std::env::args()
                .map(|a| {
                    if a.is_empty() || a.contains(char::is_whitespace) {
                        format!("'{a}'")
                    } else {
                        a
                    }
                })
                .collect::<Vec<_>>()
                .join(" "),
            date: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
        }
    }
}

/// One row of the summary table.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    /// What the value is.
    pub label: String,
    /// Dotted path of the value in the summary JSON (`data-key`).
    pub key: String,
    /// The value (a number, bool or null).
    pub value: serde_json::Value,
    /// How it is shown.
    pub shown: String,
}

impl SummaryRow {
    /// The row for `key` of `summary` (dotted path), shown by `fmt` (`None` for a missing value:
    /// shown as "n/a"). A key absent from the summary gives no row.
    pub fn of(
        summary: &serde_json::Value,
        label: &str,
        key: &str,
        fmt: impl Fn(&serde_json::Value) -> Option<String>,
    ) -> Option<SummaryRow> {
        let value = lookup(summary, key)?.clone();
        let shown = fmt(&value).unwrap_or_else(|| "n/a".into());
        Some(SummaryRow {
            label: label.into(),
            key: key.into(),
            value,
            shown,
        })
    }
}

/// The value at a dotted path.
pub fn lookup<'a>(v: &'a serde_json::Value, key: &str) -> Option<&'a serde_json::Value> {
    key.split('.').try_fold(v, |v, k| v.get(k))
}

/// A figure of the page: its SVG file (relative to the page) and caption.
#[derive(Debug, Clone, PartialEq)]
pub struct PageFigure {
    /// Title.
    pub title: String,
    /// Caption.
    pub caption: String,
    /// File, relative to the report.
    pub file: String,
}

impl From<&crate::figures::Figure> for PageFigure {
    /// The figure as rendered into `figures/` beside the page (its SVG), with its caption.
    fn from(f: &crate::figures::Figure) -> Self {
        PageFigure {
            title: f.title.clone(),
            caption: f.caption.clone(),
            file: format!("figures/{}.svg", f.name),
        }
    }
}

/// A table of the page.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// `id` of the element (`samples` for a sweep's samples).
    pub id: String,
    /// Heading above it.
    pub heading: String,
    /// A sentence below the heading.
    pub note: String,
    /// Column headers.
    pub headers: Vec<String>,
    /// Rows: cells and whether the row is a failure (shown first, marked).
    pub rows: Vec<(Vec<String>, bool)>,
    /// Headers sort the rows when clicked.
    pub sortable: bool,
}

/// A report page.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Report {
    /// Page title.
    pub title: String,
    /// One sentence on the outcome.
    pub headline: String,
    /// File name of the summary JSON beside the page (`summary.json`, `sweep.json`).
    pub summary_file: String,
    /// Summary table.
    pub summary: Vec<SummaryRow>,
    /// Figures.
    pub figures: Vec<PageFigure>,
    /// Tables.
    pub tables: Vec<Table>,
    /// Text files shown whole, after the tables: (heading, file name, text).
    pub listings: Vec<(String, String, String)>,
    /// The system file: (name, text).
    pub system_file: Option<(String, String)>,
    /// Provenance.
    pub provenance: Option<Provenance>,
}

/// HTML text escaping (also for attribute values).
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

const STYLE: &str = "body{font-family:system-ui,'DejaVu Sans',sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;color:#222}
h1{font-size:1.6em;margin-bottom:.2em}.headline{font-size:1.15em;margin-top:0}
table{border-collapse:collapse;margin:.5em 0 1.5em}td,th{border:1px solid #ccc;padding:.25em .6em;text-align:left}
th{background:#f3f3f3}th[data-sort]{cursor:pointer}th[data-sort]:after{content:' \\2195';color:#999}
td.num{text-align:right;font-variant-numeric:tabular-nums}tr[data-failed=true]{background:#fde8e0}#samples td{white-space:nowrap}
figure{margin:1.5em 0}figure img{width:100%;height:auto;border:1px solid #ddd}figcaption{color:#444;font-size:.95em}
pre{background:#f7f7f7;border:1px solid #ddd;padding:.8em;overflow:auto;font-size:.85em}
.scroll{max-height:32em;overflow:auto}";

/// Sorts a table's rows by the clicked header (numbers numerically, n/a last; again to reverse).
const SORT_SCRIPT: &str = "document.querySelectorAll('table th[data-sort]').forEach(function(th){
th.addEventListener('click',function(){var table=th.closest('table'),body=table.tBodies[0],k=th.cellIndex;
var asc=th.getAttribute('data-order')!=='asc';table.querySelectorAll('th').forEach(function(h){h.removeAttribute('data-order')});
th.setAttribute('data-order',asc?'asc':'desc');var rows=Array.prototype.slice.call(body.rows);
function key(r){var t=r.cells[k].textContent.trim(),x=parseFloat(t);return isNaN(x)?t:x}
rows.sort(function(a,b){var x=key(a),y=key(b),c;if(typeof x==='number'&&typeof y==='number')c=x-y;
else if(typeof x==='number')c=-1;else if(typeof y==='number')c=1;else c=x<y?-1:x>y?1:0;return asc?c:-c});
rows.forEach(function(r){body.appendChild(r)})})});";

impl Report {
    /// The page as HTML.
    pub fn html(&self) -> String {
        let mut h = String::new();
        let _ = write!(
            h,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
             <meta name=\"harpoon-summary\" content=\"{}\">\n<title>{}</title>\n\
             <link rel=\"icon\" href=\"data:,\">\n<style>{STYLE}</style>\n</head>\n<body>\n\
             <h1>{}</h1>\n<p class=\"headline\">{}</p>\n",
            escape(&self.summary_file),
            escape(&self.title),
            escape(&self.title),
            escape(&self.headline),
        );
        if !self.summary.is_empty() {
            h.push_str("<h2>Summary</h2>\n<table id=\"summary\">\n<tbody>\n");
            for r in &self.summary {
                let _ = writeln!(
                    h,
                    "<tr><th>{}</th><td class=\"num\" data-key=\"{}\" data-value=\"{}\">{}</td></tr>",
                    escape(&r.label),
                    escape(&r.key),
                    escape(&r.value.to_string()),
                    escape(&r.shown)
                );
            }
            h.push_str("</tbody>\n</table>\n");
        }
        if !self.figures.is_empty() {
            h.push_str("<h2>Figures</h2>\n");
            for f in &self.figures {
                let _ = writeln!(
                    h,
                    "<figure><img src=\"{}\" alt=\"{}\" width=\"960\" height=\"540\">\
                     <figcaption><b>{}.</b> {}</figcaption></figure>",
                    escape(&f.file),
                    escape(&f.title),
                    escape(&f.title),
                    escape(&f.caption)
                );
            }
        }
        for t in &self.tables {
            self.table_html(&mut h, t);
        }
        let system_file = self
            .system_file
            .iter()
            .map(|(name, text)| ("System file", name.as_str(), text.as_str()));
        let listings = self
            .listings
            .iter()
            .map(|(heading, name, text)| (heading.as_str(), name.as_str(), text.as_str()));
        for (heading, name, text) in listings.chain(system_file) {
            let _ = writeln!(
                h,
                "<h2>{}</h2>\n<p><code>{}</code></p>\n<pre>{}</pre>",
                escape(heading),
                escape(name),
                escape(text)
            );
        }
        if let Some(p) = &self.provenance {
            h.push_str("<h2>Provenance</h2>\n<table id=\"provenance\">\n<tbody>\n");
            let _ = writeln!(
                h,
                "<tr><th>bench</th><td>harpoon-bench {}</td></tr>",
                escape(&p.bench_version)
            );
            for (unit, file, guid) in &p.fmus {
                let _ = writeln!(
                    h,
                    "<tr><th>FMU {}</th><td><code>{}</code> GUID <code>{}</code></td></tr>",
                    escape(unit),
                    escape(file),
                    escape(guid)
                );
            }
            let _ = writeln!(
                h,
                "<tr><th>command</th><td><code>{}</code></td></tr>",
                escape(&p.command_line)
            );
            let _ = writeln!(h, "<tr><th>date</th><td>{}</td></tr>", escape(&p.date));
            h.push_str("</tbody>\n</table>\n");
        }
        if self.tables.iter().any(|t| t.sortable) {
            let _ = writeln!(h, "<script>{SORT_SCRIPT}</script>");
        }
        h.push_str("</body>\n</html>\n");
        h
    }

    fn table_html(&self, h: &mut String, t: &Table) {
        let _ = writeln!(h, "<h2>{}</h2>", escape(&t.heading));
        if !t.note.is_empty() {
            let _ = writeln!(h, "<p>{}</p>", escape(&t.note));
        }
        let _ = writeln!(
            h,
            "<div class=\"scroll\"><table id=\"{}\">\n<thead><tr>",
            escape(&t.id)
        );
        for c in &t.headers {
            if t.sortable {
                let _ = write!(h, "<th data-sort>{}</th>", escape(c));
            } else {
                let _ = write!(h, "<th>{}</th>", escape(c));
            }
        }
        h.push_str("</tr></thead>\n<tbody>\n");
        let mut rows: Vec<&(Vec<String>, bool)> = t.rows.iter().collect();
        // Failures first (stable: otherwise in the given order).
        rows.sort_by_key(|r| !r.1);
        for (cells, failed) in rows {
            let _ = write!(h, "<tr data-failed=\"{failed}\">");
            for c in cells {
                let num = c.trim().parse::<f64>().is_ok();
                let _ = write!(
                    h,
                    "<td{}>{}</td>",
                    if num { " class=\"num\"" } else { "" },
                    escape(c)
                );
            }
            h.push_str("</tr>\n");
        }
        h.push_str("</tbody>\n</table></div>\n");
    }

    /// Writes `dir/report.html`.
    pub fn write(&self, dir: &Path) -> Result<PathBuf> {
        let path = dir.join("report.html");
        std::fs::write(&path, self.html()).map_err(|e| Error::Output {
            path: path.clone(),
            detail: e.to_string(),
        })?;
        Ok(path)
    }
}

/// Formats a JSON number with `decimals` after scaling by `k` and appends `unit`.
pub fn number(
    k: f64,
    decimals: usize,
    unit: &'static str,
) -> impl Fn(&serde_json::Value) -> Option<String> {
    move |v| {
        v.as_f64().map(|x| {
            let x = x * k;
            if unit.is_empty() {
                format!("{x:.decimals$}")
            } else {
                format!("{x:.decimals$} {unit}")
            }
        })
    }
}

/// Formats a JSON number in scientific notation with `unit`.
pub fn scientific(unit: &'static str) -> impl Fn(&serde_json::Value) -> Option<String> {
    move |v| {
        v.as_f64().map(|x| {
            let n = if x == 0.0 {
                "0".to_string()
            } else {
                format!("{x:.2e}")
            };
            format!("{n} {unit}").trim_end().to_string()
        })
    }
}

/// Formats a JSON bool as yes/no.
pub fn yes_no(v: &serde_json::Value) -> Option<String> {
    v.as_bool()
        .map(|b| if b { "yes" } else { "no" }.to_string())
}

/// The summary rows of a run: the flip's fields where the summary has them, the HIL session's
/// timing under its unit's name, else the run's counts.
pub fn run_rows(summary: &serde_json::Value) -> Vec<SummaryRow> {
    let deg = 180.0 / std::f64::consts::PI;
    let mut rows: Vec<Option<SummaryRow>> = vec![
        SummaryRow::of(summary, "gear fired", "fired", yes_no),
        SummaryRow::of(summary, "fire time", "t_fire", number(1.0, 3, "s")),
        SummaryRow::of(
            summary,
            "attitude error at fire",
            "theta_err_at_fire",
            number(deg, 2, "deg"),
        ),
        SummaryRow::of(summary, "gear hit the ceiling", "gear_hit", yes_no),
        SummaryRow::of(
            summary,
            "hit angle to the ceiling's normal",
            "gear_hit_angle",
            number(deg, 2, "deg"),
        ),
        SummaryRow::of(summary, "hit time", "t_hit", number(1.0, 3, "s")),
        SummaryRow::of(
            summary,
            "largest joint-rate command",
            "max_abs_omega_cmd",
            number(1.0, 1, "rad/s"),
        ),
        SummaryRow::of(
            summary,
            "angular momentum drift",
            "momentum_drift",
            scientific("N m s"),
        ),
        SummaryRow::of(summary, "macro steps", "steps", number(1.0, 0, "")),
        SummaryRow::of(summary, "end time", "end_time", number(1.0, 3, "s")),
        SummaryRow::of(
            summary,
            "wall time of the loop",
            "wall_s",
            number(1e3, 1, "ms"),
        ),
        SummaryRow::of(
            summary,
            "real-time factor",
            "real_time_factor",
            number(1.0, 1, "x"),
        ),
        SummaryRow::of(
            summary,
            "steps per second",
            "steps_per_s",
            number(1.0, 0, ""),
        ),
    ];
    if let Some(obj) = summary.as_object() {
        for (unit, v) in obj {
            if v.get("timing").is_none() {
                continue;
            }
            let k = |s: &str| format!("{unit}.{s}");
            rows.extend([
                SummaryRow::of(
                    summary,
                    &format!("{unit}: loop period p50"),
                    &k("timing.period.p50_us"),
                    number(1.0, 0, "us"),
                ),
                SummaryRow::of(
                    summary,
                    &format!("{unit}: loop period p99"),
                    &k("timing.period.p99_us"),
                    number(1.0, 0, "us"),
                ),
                SummaryRow::of(
                    summary,
                    &format!("{unit}: frame-to-command latency p50"),
                    &k("timing.latency.p50_us"),
                    number(1.0, 0, "us"),
                ),
                SummaryRow::of(
                    summary,
                    &format!("{unit}: frame-to-command latency p99"),
                    &k("timing.latency.p99_us"),
                    number(1.0, 0, "us"),
                ),
                SummaryRow::of(
                    summary,
                    &format!("{unit}: held slots (lost mocap frames bridged)"),
                    &k("counts.held_slots"),
                    number(1.0, 0, ""),
                ),
                SummaryRow::of(
                    summary,
                    &format!("{unit}: late mocap frames dropped"),
                    &k("counts.mocap_late"),
                    number(1.0, 0, ""),
                ),
                SummaryRow::of(
                    summary,
                    &format!("{unit}: abort time"),
                    &k("abort_time_s"),
                    number(1.0, 3, "s"),
                ),
            ]);
        }
    }
    rows.into_iter().flatten().collect()
}

/// One sentence on a run's outcome.
pub fn run_headline(summary: &serde_json::Value) -> String {
    let f = |k: &str| summary.get(k).and_then(serde_json::Value::as_f64);
    let mut s = match (
        summary.get("fired").and_then(serde_json::Value::as_bool),
        f("t_fire"),
    ) {
        (Some(true), Some(t)) => {
            let e = f("theta_err_at_fire")
                .map(|e| format!(" with {:.2} deg error", e.to_degrees()))
                .unwrap_or_default();
            let hit = match (
                summary.get("gear_hit").and_then(serde_json::Value::as_bool),
                f("gear_hit_angle"),
            ) {
                (Some(true), Some(a)) => format!(
                    "; the gear hit the ceiling {:.1} deg from its normal",
                    a.to_degrees()
                ),
                (Some(true), None) => "; the gear hit the ceiling".into(),
                (Some(false), _) => "; the gear missed the ceiling".into(),
                (None, _) => "; the gear's hit is not measured".into(),
            };
            format!("Fired at {t:.3} s{e}{hit}.")
        }
        (Some(false), _) => "The gear did not fire.".into(),
        _ => format!(
            "{} steps to t = {} s.",
            summary
                .get("steps")
                .map(|v| v.to_string())
                .unwrap_or_default(),
            f("end_time")
                .map(|t| format!("{t:.3}"))
                .unwrap_or_else(|| "?".into())
        ),
    };
    if let Some(why) = summary
        .get("ended_early")
        .and_then(serde_json::Value::as_str)
    {
        s.push_str(&format!(" Ended early: {why}."));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_escaped_and_keyed() {
        let summary = serde_json::json!({"t_fire": 0.215, "plant": {"timing": {"p99_us": 583.0}}, "gear_hit": true, "x": null});
        let r = Report {
            title: "a <b> & c".into(),
            summary_file: "summary.json".into(),
            summary: [
                SummaryRow::of(&summary, "fire", "t_fire", number(1.0, 3, "s")),
                SummaryRow::of(&summary, "p99", "plant.timing.p99_us", number(1.0, 0, "us")),
                SummaryRow::of(&summary, "hit", "gear_hit", yes_no),
                SummaryRow::of(&summary, "x", "x", number(1.0, 1, "")),
                SummaryRow::of(&summary, "absent", "nope", number(1.0, 1, "")),
            ]
            .into_iter()
            .flatten()
            .collect(),
            ..Report::default()
        };
        let h = r.html();
        assert!(h.contains("<title>a &lt;b&gt; &amp; c</title>"));
        assert!(h.contains("data-key=\"t_fire\" data-value=\"0.215\">0.215 s<"));
        assert!(h.contains("data-key=\"plant.timing.p99_us\" data-value=\"583.0\">583 us<"));
        assert!(h.contains("data-key=\"gear_hit\" data-value=\"true\">yes<"));
        assert!(h.contains("data-key=\"x\" data-value=\"null\">n/a<"));
        assert!(!h.contains("absent"));
        assert!(h.contains("<meta name=\"harpoon-summary\" content=\"summary.json\">"));
    }

    #[test]
    fn failures_come_first_and_sortable_tables_get_the_script() {
        let t = Table {
            id: "samples".into(),
            headers: vec!["i".into(), "t_fire".into()],
            rows: vec![
                (vec!["0".into(), "0.2".into()], false),
                (vec!["1".into(), "n/a".into()], true),
            ],
            sortable: true,
            ..Table::default()
        };
        let h = Report {
            tables: vec![t],
            ..Report::default()
        }
        .html();
        let failed = h.find("data-failed=\"true\"").unwrap();
        let ok = h.find("data-failed=\"false\"").unwrap();
        assert!(failed < ok);
        assert!(h.contains("<th data-sort>t_fire</th>") && h.contains("<script>"));
    }
}
