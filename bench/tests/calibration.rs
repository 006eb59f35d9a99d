//! The calibration workflow of the README through the CLI: fly a robot unlike the nominal one,
//! `harpoon-bench fit --tune` its flight, and fly it again with `run --start-file
//! controller=FIT/model.toml`. Here in simulation (the flip system with the plant perturbed as
//! issue 13 perturbs it and the attitude and applied command recorded); the emulated version,
//! with delay, noise and lost frames, is in `tests/fit_emulated.rs`.

mod common;

use std::path::{Path, PathBuf};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Issue 13's robot as plant start values: every body inertia x1.3, `m_app` x0.8, `servo_kv` x2.
const PERTURBED: [&str; 5] = [
    "plant.J_body_xx=9.96177e-6",
    "plant.J_body_yy=1.2285e-5",
    "plant.J_body_zz=2.59077e-6",
    "plant.m_app=3.84e-3",
    "plant.servo_kv=4e-4",
];

/// `systems/flip180.toml` recording what `fit` needs (the plant's `R_ij` and applied command).
fn recorded_flip(dir: &Path, fmu_dir: &Path) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let text = std::fs::read_to_string(root.join("systems/flip180.toml")).unwrap();
    let extra: Vec<String> = (1..=3)
        .flat_map(|i| (1..=3).map(move |j| format!("\"plant.R_{i}{j}\"")))
        .chain("xyz".chars().map(|a| format!("\"plant.cmd_applied_{a}\"")))
        .collect();
    let edited = text
        .replace(
            "record = [\n",
            &format!("record = [\n    {},\n", extra.join(", ")),
        )
        .replace(
            "${HARPOON_FMU_DIR:-../target/fmu}",
            &fmu_dir.display().to_string(),
        );
    assert_ne!(edited, text);
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("flip180-recorded.toml");
    std::fs::write(&path, edited).unwrap();
    path
}

/// `harpoon-bench ARGS`; must exit 0. Returns stderr.
fn bench_ok(args: &[&str]) -> String {
    let (rc, _, err, _) = common::run_cli(args);
    assert_eq!(rc, 0, "harpoon-bench {args:?}: {err}");
    err
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_fitted_and_tuned_model_flies_the_robot_again() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let dir = common::scratch().join("calibration-sim");
    let _ = std::fs::remove_dir_all(&dir);
    let system = recorded_flip(&dir, &fmu_dir);
    let system = system.to_str().unwrap();
    let with_plant = |out: &Path, extra: &[&str]| {
        let mut args = vec!["run", system, "--out", out.to_str().unwrap(), "--no-plots"];
        for s in PERTURBED {
            args.extend(["--set", s]);
        }
        args.extend_from_slice(extra);
        bench_ok(&args);
        summary(out)
    };
    let first = dir.join("flight1");
    let before = with_plant(&first, &[]);
    let fit = dir.join("fit");
    let fit_json = common::fit_ok(&[&first], &fit, &["--tune"], "fit --tune");
    for f in [
        "fit.json",
        "model.toml",
        "report.html",
        "figures/fit_flight1.svg",
    ] {
        assert!(fit.join(f).is_file(), "{f} not written");
    }
    // model.toml is one [unit.start] table for the controller: the fitted model and the gains.
    let model = std::fs::read_to_string(fit.join("model.toml")).unwrap();
    let doc: toml::Table = toml::from_str(&model).unwrap();
    let start = doc["unit"]["start"].as_table().unwrap();
    let fitted = |k: &str| start[k].as_float().unwrap();
    for (k, truth) in [
        ("model_J_body_yy", 1.2285e-5),
        ("model_m_app", 3.84e-3),
        ("model_servo_kv", 4e-4),
    ] {
        assert!(
            ((fitted(k) - truth) / truth).abs() < 1e-3,
            "{k} = {} (truth {truth}): a noise-free flight fits it closely",
            fitted(k)
        );
    }
    for k in ["rho", "K_R_y", "K_omega", "gov_theta_max"] {
        assert!(
            start.contains_key(k),
            "model.toml has no tuned {k}: {model}"
        );
    }
    assert!(start["loop_delay"].as_integer().is_some(), "{model}");
    assert!(
        fit_json["tuning"]["tuned"]["failures"] == 0,
        "{}",
        fit_json["tuning"]
    );

    let model_arg = format!("controller={}", fit.join("model.toml").display());
    let again = with_plant(&dir.join("flight2"), &["--start-file", &model_arg]);
    let t = |s: &serde_json::Value| s["t_fire"].as_f64().unwrap_or(f64::INFINITY);
    let e = |s: &serde_json::Value| s["theta_err_at_fire"].as_f64().unwrap_or(f64::NAN);
    println!(
        "defaults: fired at {:.3} s, {:.2} deg; fitted and tuned: {:.3} s, {:.2} deg \
         (tuner's simulation: worst {} s, median {} s)",
        t(&before),
        e(&before) / DEG,
        t(&again),
        e(&again) / DEG,
        fit_json["tuning"]["tuned"]["worst_t_fire"],
        fit_json["tuning"]["tuned"]["median_t_fire"]
    );
    assert_eq!(again["fired"], true, "{again}");
    assert!(e(&again) <= 3.0 * DEG, "{again}");
    assert_eq!(again["gear_hit"], true, "{again}");
}
