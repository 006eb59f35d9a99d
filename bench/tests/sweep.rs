//! Sweeps: deterministic per-sample seeds, shards merged equal the single-machine run.

mod common;

use std::path::Path;
use std::process::Command;

use serde_json::Value;

use harpoon_bench::sweep::{sample_seed, Shard};

#[test]
fn shards_parse_and_seeds_do_not_depend_on_sharding() {
    assert_eq!("2/5".parse::<Shard>().unwrap(), Shard { k: 2, n: 5 });
    for bad in ["0/2", "3/2", "1/0", "x", "1-2"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
    assert_eq!(sample_seed(7, 3), sample_seed(7, 3));
    assert_ne!(sample_seed(7, 3), sample_seed(7, 4));
    assert_ne!(sample_seed(7, 3), sample_seed(8, 3));
}

fn sweep(args: &[&str], fmu_dir: &Path) -> String {
    let out = Command::new(common::bench_bin())
        .args(args)
        .env("HARPOON_FMU_DIR", fmu_dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn merged_shards_equal_the_single_machine_sweep() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let system = Path::new(env!("CARGO_MANIFEST_DIR")).join("../systems/flip180.toml");
    let s = system.to_str().unwrap();
    let d = common::scratch().join("sweep");
    let dir = |n: &str| d.join(n).to_str().unwrap().to_string();
    let table = sweep(
        &["sweep", s, "--samples", "6", "--out", &dir("all")],
        &fmu_dir,
    );
    assert!(table.contains("samples 6"), "{table}");
    sweep(
        &[
            "sweep",
            s,
            "--samples",
            "6",
            "--shard",
            "1/2",
            "--out",
            &dir("s1"),
        ],
        &fmu_dir,
    );
    sweep(
        &[
            "sweep",
            s,
            "--samples",
            "6",
            "--shard",
            "2/2",
            "--out",
            &dir("s2"),
            "--jobs",
            "1",
        ],
        &fmu_dir,
    );
    let merged = sweep(
        &["merge", &dir("s2"), &dir("s1"), "--out", &dir("merged")],
        &fmu_dir,
    );
    assert_eq!(merged, table);
    for f in ["samples.csv", "sweep.json", "table.txt"] {
        let a = std::fs::read(d.join("all").join(f)).unwrap();
        let b = std::fs::read(d.join("merged").join(f)).unwrap();
        assert_eq!(
            a, b,
            "{f} differs between the single run and the merged shards"
        );
    }
    // The merged output has the single run's figures and a report of its own numbers.
    assert_eq!(
        figure_files(&d.join("merged")),
        figure_files(&d.join("all"))
    );
    assert!(figure_files(&d.join("merged")).contains(&"hist_t_fire.svg".to_string()));
    let html = check_report_numbers(&d.join("merged"));
    assert!(
        html.contains("6 samples (the merged shards of a sweep of 6)"),
        "the headline says what the output is"
    );
    assert!(check_report_numbers(&d.join("s1")).contains("(shard 1/2 of a sweep of 6)"));
    assert_eq!(
        std::fs::read(d.join("merged/system.toml")).unwrap(),
        std::fs::read(&system).unwrap(),
        "merge copies the system file from the shards"
    );
    assert!(
        !d.join("merged/t_fire.png").exists(),
        "the histograms are under figures/ now"
    );
    // Every output carries its provenance.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("s1/sweep.json")).unwrap()).unwrap();
    let p = &json["provenance"];
    assert_eq!(p["system"], "flip180.toml");
    assert_eq!(p["system_sha256"].as_str().unwrap().len(), 64);
    assert_eq!(
        (p["samples"].as_u64(), p["seed"].as_u64()),
        (Some(6), Some(2026))
    );
    assert_eq!(p["shard"], serde_json::json!([1, 2]));
    assert!(p["fmus"]["plant"].as_str().unwrap().starts_with('{'));
    assert_eq!(json["complete"], true);
    let table = std::fs::read_to_string(d.join("s1/table.txt")).unwrap();
    assert!(
        table.contains("shard 1/2") && table.contains("seed 2026"),
        "{table}"
    );

    let refused = |inputs: &[String], want: &[&str]| {
        let mut args = vec!["merge".to_string()];
        args.extend(inputs.iter().cloned());
        args.extend(["--out".to_string(), dir("bad")]);
        let out = Command::new(common::bench_bin())
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(4), "{args:?}: {err}");
        for w in want {
            assert!(err.contains(w), "{args:?}: {err}");
        }
    };
    // The same shard twice.
    refused(&[dir("s1"), dir("s1")], &["s1", "shard 1/2 is given twice"]);
    // Another system (flip120), the same shard layout.
    let other = Path::new(env!("CARGO_MANIFEST_DIR")).join("../systems/flip120.toml");
    sweep(
        &[
            "sweep",
            other.to_str().unwrap(),
            "--samples",
            "6",
            "--shard",
            "2/2",
            "--out",
            &dir("o2"),
        ],
        &fmu_dir,
    );
    refused(&[dir("s1"), dir("o2")], &["o2", "system file (SHA-256)"]);
    // Another sample count.
    sweep(
        &[
            "sweep",
            s,
            "--samples",
            "8",
            "--shard",
            "2/2",
            "--out",
            &dir("n8"),
        ],
        &fmu_dir,
    );
    refused(&[dir("s1"), dir("n8")], &["n8", "number of samples"]);
    // A whole sweep is not a shard.
    refused(&[dir("all"), dir("s1")], &["all", "not a shard"]);
    // A gap: a row removed from a shard's samples.csv.
    let gap = d.join("gap");
    std::fs::create_dir_all(&gap).unwrap();
    std::fs::copy(d.join("s2/sweep.json"), gap.join("sweep.json")).unwrap();
    let rows = std::fs::read_to_string(d.join("s2/samples.csv")).unwrap();
    let kept: Vec<&str> = rows
        .lines()
        .enumerate()
        .filter(|(i, _)| *i != 2)
        .map(|(_, l)| l)
        .collect();
    std::fs::write(gap.join("samples.csv"), kept.join("\n") + "\n").unwrap();
    refused(
        &[dir("s1"), dir("gap")],
        &["gap", "sample 3 is missing in shard 2/2"],
    );
    // Not a sweep output at all.
    refused(
        &[dir("s1"), d.to_str().unwrap().to_string()],
        &["no readable sweep.json"],
    );
    // A lone shard merges, marked incomplete.
    let out = Command::new(common::bench_bin())
        .args(["merge", &dir("s1"), "--out", &dir("lone")])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr)
        .contains("INCOMPLETE merge: shards 2 of 2 are missing"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("lone/sweep.json")).unwrap()).unwrap();
    assert_eq!(json["complete"], false);
    assert!(std::fs::read_to_string(d.join("lone/table.txt"))
        .unwrap()
        .starts_with("INCOMPLETE"));
    let html = check_report_numbers(&d.join("lone"));
    assert!(
        html.contains("a partial merge") && html.contains("INCOMPLETE: shards 2 of 2 are missing"),
        "the report says the merge is incomplete"
    );
}

/// The figure files of a sweep output (`figures/`), sorted.
fn figure_files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir.join("figures"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// The value of attribute `name` in an HTML tag's text.
fn attribute<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let start = tag.find(&format!(" {name}=\""))? + name.len() + 3;
    let len = tag[start..].find('"')?;
    Some(&tag[start..start + len])
}

/// Every `(data-key, data-value)` of a report page, the value parsed as JSON.
fn keyed_values(html: &str) -> Vec<(String, Value)> {
    html.match_indices("<td ")
        .filter_map(|(i, _)| {
            let tag = &html[i..i + html[i..].find('>')?];
            let key = attribute(tag, "data-key")?;
            let value = attribute(tag, "data-value")?;
            Some((
                key.to_string(),
                serde_json::from_str(value).unwrap_or(Value::Null),
            ))
        })
        .collect()
}

/// The dotted keys of every leaf of a JSON object.
fn leaves(v: &Value, prefix: &str, out: &mut Vec<String>) {
    if let Value::Object(m) = v {
        for (k, x) in m {
            leaves(x, &format!("{prefix}{k}."), out);
        }
    } else {
        out.push(prefix.trim_end_matches('.').to_string());
    }
}

/// report.html's every data-key value is sweep.json's, and every leaf of the aggregate is shown.
fn check_report_numbers(dir: &Path) -> String {
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(html.contains("<meta name=\"harpoon-summary\" content=\"sweep.json\">"));
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sweep.json")).unwrap()).unwrap();
    let shown = keyed_values(&html);
    assert!(!shown.is_empty(), "no data-key in {}", dir.display());
    for (key, value) in &shown {
        let expected = harpoon_bench::report::lookup(&json, key)
            .unwrap_or_else(|| panic!("data-key {key} is not in sweep.json"));
        let same = match (value.as_f64(), expected.as_f64()) {
            (Some(a), Some(b)) => a == b || (a - b).abs() <= 1e-12 * b.abs(),
            _ => value == expected,
        };
        assert!(same, "{key}: page {value}, sweep.json {expected}");
    }
    let mut want = Vec::new();
    leaves(&json["aggregate"], "aggregate.", &mut want);
    for key in want {
        assert!(
            shown.iter().any(|(k, _)| *k == key),
            "{key} is not on the page"
        );
    }
    html
}

/// The rows of `<table id="samples">`: (sample index, data-failed).
fn sample_rows(html: &str) -> Vec<(u64, bool)> {
    let start = html
        .find("<table id=\"samples\">")
        .expect("a samples table");
    let table = &html[start..start + html[start..].find("</table>").unwrap()];
    table
        .match_indices("<tr data-failed=\"")
        .map(|(i, m)| {
            let rest = &table[i + m.len()..];
            let failed = rest.starts_with("true");
            let cell = rest.find("<td").unwrap();
            let text = &rest[cell..];
            let text = &text[text.find('>').unwrap() + 1..text.find("</td>").unwrap()];
            (text.parse().unwrap(), failed)
        })
        .collect()
}

#[test]
fn a_sweep_reports_its_numbers_figures_and_failures_first() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    // flip180 with a spread that makes part of the samples fail: m_body * (1 + u), u in
    // [-1.5, 0.5), is below the plant's minimum 0 for a quarter of them.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let d = common::scratch().join("report");
    std::fs::create_dir_all(&d).unwrap();
    let system = d.join("flip180-failing.toml");
    let text = std::fs::read_to_string(root.join("systems/flip180.toml")).unwrap()
        + "\n[[sweep.spread]]\nvariable = \"plant.m_body\"\nlow = -1.5\nhigh = 0.5\nrelative = true\n";
    std::fs::write(&system, &text).unwrap();
    // (Its FMUs are found through HARPOON_FMU_DIR, which `sweep` sets.)
    let out = d.join("out");
    sweep(
        &[
            "sweep",
            system.to_str().unwrap(),
            "--samples",
            "16",
            "--out",
            out.to_str().unwrap(),
        ],
        &fmu_dir,
    );
    let html = check_report_numbers(&out);
    // Failures first, every sample listed.
    let csv = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|c| *c == name).unwrap();
    let failed: Vec<u64> = csv
        .lines()
        .skip(1)
        .filter_map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            let bad =
                !c[col("error")].is_empty() || c[col("fired")] != "1" || c[col("gear_hit")] != "1";
            bad.then(|| c[0].parse().unwrap())
        })
        .collect();
    assert!(
        !failed.is_empty() && failed.len() < 16,
        "want some failures: {failed:?}"
    );
    let rows = sample_rows(&html);
    assert_eq!(rows.len(), 16);
    let first_ok = rows.iter().position(|r| !r.1).unwrap();
    assert!(
        rows[first_ok..].iter().all(|r| !r.1),
        "failures not first: {rows:?}"
    );
    let mut marked: Vec<u64> = rows.iter().filter(|r| r.1).map(|r| r.0).collect();
    marked.sort();
    assert_eq!(marked, failed);
    assert!(
        html.contains("All 16 samples"),
        "the table says it holds all"
    );
    // Every figure is on the page, as SVG and PNG, and neither is trivial.
    let figures: Vec<&str> = html
        .match_indices("<img src=\"figures/")
        .map(|(i, m)| {
            let rest = &html[i + m.len()..];
            &rest[..rest.find(".svg\"").unwrap()]
        })
        .collect();
    let params = [
        "roll0",
        "pitch0",
        "omega_b0_x",
        "omega_b0_y",
        "m_app",
        "servo_kv",
        "m_body",
    ];
    let mut want = vec![
        "hist_t_fire".to_string(),
        "hist_theta_err_at_fire".into(),
        "hist_gear_hit_angle".into(),
    ];
    for q in ["t_fire", "theta_err_at_fire", "gear_hit_angle"] {
        want.extend(params.iter().map(|p| format!("{q}_vs_plant_{p}")));
    }
    assert_eq!(figures, want);
    for f in &figures {
        let svg = std::fs::read_to_string(out.join(format!("figures/{f}.svg"))).unwrap();
        assert!(svg.len() > 5_000 && svg.starts_with("<svg"), "{f}.svg");
        let png = std::fs::read(out.join(format!("figures/{f}.png"))).unwrap();
        assert!(png.len() > 10_000 && png.starts_with(b"\x89PNG"), "{f}.png");
    }
    // The scatter plots mark the failures, the captions say what is drawn.
    let scatter = std::fs::read_to_string(out.join("figures/t_fire_vs_plant_m_body.svg")).unwrap();
    assert!(scatter.contains("not fired or run failed") && scatter.contains("gear hit"));
    assert!(html.contains("All 16 samples are drawn."));
    // The system file and both provenances.
    assert!(html.contains("m_body") && html.contains("<h2>System file</h2>"));
    assert!(html.contains("id=\"sweep-provenance\"") && html.contains("id=\"provenance\""));
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(json["parameters"][6]["variable"], "plant.m_body");
    assert_eq!(json["parameters"][6]["unit"], "kg");
    assert!(!out.join("t_fire.png").exists() && !out.join("gear_hit_angle.png").exists());
}
