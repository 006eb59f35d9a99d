//! Figures, report pages and `compare`, end to end on the project's FMUs: a flip run draws every
//! built-in figure (PNG and SVG, titled, with units) from the values it recorded (the fire point
//! on the error figure is the summary's, the reference is the controller's `ref_q_*`), its
//! `report.html` carries summary.json's numbers and every figure, `[[plot]]` may not shadow a
//! built-in figure, and `compare` tabulates exactly the differences of the runs' summaries.
//! (The page in a real browser: `tests/python/test_report_browser.py`.)

mod common;

use std::path::{Path, PathBuf};

use harpoon_bench::figures::flip::{euler_of_quaternion, figures, FlipParameters, FlipRun};
use harpoon_bench::figures::{Marker, BUILT_IN};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `systems/NAME.toml` with its FMU paths pointing at `fmu_dir`, edited by `edit`.
fn system(name: &str, fmu_dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(root().join(format!("systems/{name}.toml")))
        .unwrap()
        .replace(
            "${HARPOON_FMU_DIR:-../target/fmu}",
            &fmu_dir.display().to_string(),
        );
    let dir = common::scratch().join(format!("sys-{name}-{}", rand_suffix()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, edit(text)).unwrap();
    p
}

fn rand_suffix() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    N.fetch_add(1, Ordering::Relaxed)
}

/// (data-key, data-value) of every keyed element of a report page.
fn keyed_values(html: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find("data-key=\"") {
        rest = &rest[i + 10..];
        let key = &rest[..rest.find('"').unwrap()];
        let j = rest.find("data-value=\"").unwrap();
        let v = &rest[j + 12..];
        out.push((key.to_string(), v[..v.find('"').unwrap()].to_string()));
    }
    out
}

fn run_cli(system: &Path, out: &Path, extra: &[&str]) -> (i32, String) {
    let _ = std::fs::remove_dir_all(out);
    let o = std::process::Command::new(common::bench_bin())
        .args([
            "run",
            system.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(extra)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_flip_run_draws_every_figure_and_a_report_of_its_summary() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let out = common::scratch().join("flip180");
    let (code, err) = run_cli(&system("flip180", &fmu_dir, |t| t), &out, &[]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("report.html"),
        "the CLI says where the report is: {err}"
    );
    let s = summary(&out);
    let figs = out.join("figures");
    for name in [
        "attitude", "command", "error", "gear", "momentum", "energy", "joint",
    ] {
        assert!(
            std::fs::metadata(figs.join(format!("{name}.png")))
                .unwrap()
                .len()
                > 10_000,
            "{name}.png"
        );
        let svg = std::fs::read_to_string(figs.join(format!("{name}.svg"))).unwrap();
        let x_label = if name == "gear" { "x (m)" } else { "time (s)" };
        assert!(
            svg.starts_with("<svg") && svg.contains(x_label),
            "{name}.svg"
        );
    }
    let svg = |n: &str| std::fs::read_to_string(figs.join(format!("{n}.svg"))).unwrap();
    assert!(svg("command").contains("joint-rate command (rad/s)"));
    assert!(svg("command").contains("omega_max"));
    assert!(svg("error").contains("log scale") && svg("error").contains("fire threshold 3.0 deg"));
    assert!(svg("gear").contains("ceiling z = 2.00 m") && svg("gear").contains("hit at 0.299 s"));
    assert!(
        svg("joint").contains("plant.theta (deg)"),
        "a [[plot]]'s y label is its unit"
    );
    assert!(!svg("command").contains(">-0<"), "no negative-zero ticks");

    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let keyed = keyed_values(&html);
    for k in [
        "t_fire",
        "theta_err_at_fire",
        "gear_hit",
        "gear_hit_angle",
        "momentum_drift",
        "steps",
        "real_time_factor",
    ] {
        assert!(keyed.iter().any(|(key, _)| key == k), "report lacks {k}");
    }
    for (k, v) in &keyed {
        let want = harpoon_bench::report::lookup(&s, k).unwrap_or(&serde_json::Value::Null);
        assert_eq!(v, &want.to_string(), "report's {k} vs summary.json");
    }
    for name in [
        "attitude", "command", "error", "gear", "momentum", "energy", "joint",
    ] {
        assert!(
            html.contains(&format!("src=\"figures/{name}.svg\"")),
            "report shows {name}"
        );
    }
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "self-contained"
    );
    // Provenance: both FMUs' GUIDs (as the model descriptions give them) and the command.
    for xml in ["harpoon_plant.xml", "harpoon_controller.xml"] {
        let md = std::fs::read_to_string(root().join("modelDescription").join(xml)).unwrap();
        let g = md.split("guid=\"").nth(1).unwrap();
        let guid = &g[..g.find('"').unwrap()];
        assert!(html.contains(guid), "report names {xml}'s GUID {guid}");
    }
    assert!(html.contains("harpoon-bench run"));
    let run_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run_json["flip_parameters"]["fire_angle"], 3f64.to_radians());
}

#[test]
fn flip_figures_draw_the_recorded_values() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let out = common::scratch().join("flip180-lib");
    let o =
        harpoon_bench::run::run_system(&system("flip180", &fmu_dir, |t| t), Some(&out), &[], false)
            .unwrap();
    let params = serde_json::from_str::<serde_json::Value>(
        &std::fs::read_to_string(out.join("run.json")).unwrap(),
    )
    .unwrap()["flip_parameters"]
        .clone();
    let params: FlipParameters = serde_json::from_value(params).unwrap();
    assert_eq!(params.pitch_d, Some(std::f64::consts::PI));
    assert_eq!(params.omega_max, Some(150.0));
    assert_eq!(params.ceiling_height, Some(2.0));
    let run = FlipRun::from_recorder(
        "run",
        &o.recorder,
        &harpoon_bench::system::FlipUnits::default(),
        params,
        o.summary_json.clone(),
    );
    let figs = figures(std::slice::from_ref(&run));
    let find = |n: &str| figs.iter().find(|f| f.name == n).unwrap();
    // The fire point is the summary's.
    let (t, e) = find("error")
        .markers
        .iter()
        .find_map(|m| match m {
            Marker::Point { at, .. } => Some(*at),
            _ => None,
        })
        .unwrap();
    assert_eq!(t, o.summary_json["t_fire"].as_f64().unwrap());
    assert_eq!(
        e,
        o.summary_json["theta_err_at_fire"]
            .as_f64()
            .unwrap()
            .to_degrees()
    );
    // The dashed reference is the planar pitch of the controller's ref_q, unwrapped.
    let att = find("attitude");
    let reference = att
        .series
        .iter()
        .find(|s| s.label == "pitch reference")
        .unwrap();
    let q: Vec<&[f64]> = ["w", "x", "y", "z"]
        .iter()
        .map(|c| {
            o.recorder
                .numeric(&format!("controller.ref_q_{c}"))
                .unwrap()
        })
        .collect();
    let k = 100;
    let want = euler_of_quaternion([q[0][k], q[1][k], q[2][k], q[3][k]])[3].to_degrees();
    let got = reference.points[k].1;
    let turns = (got - want) / 360.0;
    assert!(
        (turns - turns.round()).abs() < 1e-12,
        "reference {got} vs ref_q {want}"
    );
    // The measured pitch ends at the goal (unwrapped: 180, not -180).
    let pitch = att.series.iter().find(|s| s.label == "pitch").unwrap();
    assert!((pitch.points.last().unwrap().1 - 180.0).abs() < 0.5);
    // The command stays within the drawn limit.
    let cmd = find("command");
    assert!(cmd
        .series
        .iter()
        .all(|s| s.points.iter().all(|p| p.1.abs() <= 150.0)));
}

#[test]
fn a_plot_may_not_take_a_built_in_figures_name() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let p = system("flip180", &fmu_dir, |t| {
        t.replace("name = \"joint\"", "name = \"error\"")
    });
    let (code, err) = run_cli(&p, &common::scratch().join("shadow"), &[]);
    assert_eq!(code, 4, "{err}");
    assert!(
        err.contains("[[plot]] 'error'") && err.contains("another name"),
        "{err}"
    );
    assert!(BUILT_IN.contains(&"error"));
}

#[test]
fn compare_tabulates_the_differences_of_the_summaries() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let sys = system("flip180", &fmu_dir, |t| t);
    let a = common::scratch().join("cmp/a/nominal");
    let b = common::scratch().join("cmp/b/nominal");
    assert_eq!(run_cli(&sys, &a, &["--no-plots"]).0, 0);
    // A tighter fire threshold: a later fire.
    assert_eq!(
        run_cli(
            &sys,
            &b,
            &["--no-plots", "--set", "controller.fire_angle=0.03"]
        )
        .0,
        0
    );
    let out = common::scratch().join("cmp/out");
    let o = std::process::Command::new(common::bench_bin())
        .args([
            "compare",
            a.to_str().unwrap(),
            b.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (sa, sb) = (summary(&a), summary(&b));
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("compare.json")).unwrap()).unwrap();
    for key in ["t_fire", "theta_err_at_fire", "gear_hit_angle", "steps"] {
        let d = c["fields"][key]["differences"][1].as_f64().unwrap();
        let want = sb[key].as_f64().unwrap() - sa[key].as_f64().unwrap();
        assert_eq!(d, want, "{key}");
        assert_eq!(c["fields"][key]["values"][0], sa[key]);
    }
    assert!(
        sb["t_fire"].as_f64() > sa["t_fire"].as_f64(),
        "the tighter threshold fires later"
    );
    assert!(
        stdout.contains("a/nominal") && stdout.contains("b/nominal"),
        "labels made unique: {stdout}"
    );
    for name in ["attitude", "command", "error", "gear"] {
        let svg = std::fs::read_to_string(out.join(format!("figures/{name}.svg"))).unwrap();
        assert!(
            svg.contains("a/nominal") && svg.contains("b/nominal"),
            "{name} overlays both runs"
        );
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<table id=\"differences\">") && html.contains("fire time (s)"));

    // Not a run directory: exit 4, naming the file it needs.
    let o = std::process::Command::new(common::bench_bin())
        .args([
            "compare",
            a.to_str().unwrap(),
            out.join("figures").to_str().unwrap(),
            "--out",
        ])
        .arg(common::scratch().join("cmp/bad"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(4), "{err}");
    assert!(
        err.contains("summary.json") && err.contains("harpoon-bench run"),
        "{err}"
    );
    // One directory: a usage error.
    let o = std::process::Command::new(common::bench_bin())
        .args(["compare", a.to_str().unwrap(), "--out", "x"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

/// flip180.toml with its units renamed `robot` and `pilot`, named in `[flip]`.
fn renamed(text: String) -> String {
    let t = text
        .replace("\"plant.", "\"robot.")
        .replace("\"controller.", "\"pilot.")
        .replace("-> plant.", "-> robot.")
        .replace("-> controller.", "-> pilot.")
        .replace("name = \"plant\"", "name = \"robot\"")
        .replace("name = \"controller\"", "name = \"pilot\"")
        .replace(
            "order = [\"controller\", \"plant\"]",
            "order = [\"pilot\", \"robot\"]",
        );
    // Top-level keys first: [flip] goes before the first table.
    t.replacen(
        "[[unit]]",
        "[flip]\nplant = \"robot\"\ncontroller = \"pilot\"\n\n[[unit]]",
        1,
    )
}

#[test]
fn the_flip_units_are_named_by_the_system_file() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let nominal = common::scratch().join("roles/nominal");
    let named = common::scratch().join("roles/named");
    assert_eq!(
        run_cli(
            &system("flip180", &fmu_dir, |t| t),
            &nominal,
            &["--no-plots"]
        )
        .0,
        0
    );
    let sys = system("flip180", &fmu_dir, renamed);
    assert!(std::fs::read_to_string(&sys)
        .unwrap()
        .contains("\"pilot.omega_cmd_y -> robot.omega_cmd_y\""));
    let (code, err) = run_cli(&sys, &named, &[]);
    assert_eq!(code, 0, "{err}");
    let (a, b) = (summary(&nominal), summary(&named));
    for k in [
        "fired",
        "t_fire",
        "theta_err_at_fire",
        "gear_hit",
        "gear_hit_angle",
        "max_abs_omega_cmd",
        "steps",
    ] {
        assert_eq!(
            a[k], b[k],
            "{k}: the same flip whatever the units are called"
        );
    }
    for name in ["attitude", "command", "error", "gear", "momentum", "energy"] {
        assert!(
            named.join(format!("figures/{name}.svg")).is_file(),
            "{name}"
        );
    }
    // compare reads the roles back from run.json.
    let out = common::scratch().join("roles/cmp");
    let o = std::process::Command::new(common::bench_bin())
        .args([
            "compare",
            nominal.to_str().unwrap(),
            named.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let svg = std::fs::read_to_string(out.join("figures/error.svg")).unwrap();
    assert!(
        svg.contains("nominal: error") && svg.contains("named: error"),
        "both runs drawn"
    );

    // A role without its unit: exit 4, naming the unit and the table.
    let bad = system("flip180", &fmu_dir, |t| {
        renamed(t).replace("plant = \"robot\"", "plant = \"rover\"")
    });
    let (code, err) = run_cli(&bad, &common::scratch().join("roles/bad"), &[]);
    assert_eq!(code, 4, "{err}");
    assert!(
        err.contains("no unit 'rover' for the plant") && err.contains("[flip] plant"),
        "{err}"
    );
}
