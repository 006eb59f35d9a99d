//! The fit against the HIL emulator (issue 13's acceptance): the emulated robot perturbed
//! (`J_body_yy` x1.3 with the body's other inertias, as `tests/fit.rs` explains, `m_app` x0.8,
//! `servo_kv` x2), its link 5 ms late (`delay_ms = 5`), its motion capture noisy (0.1 deg per
//! axis) and lossy (10 % of the frames), flown twice per seed through `harpoon-bench run`
//! (`pitch_d` = pi, then 2.0 by `--set`) and fitted from both session logs by
//! `harpoon-bench fit RUN1 RUN2`. Each physical estimate must be within 5 % of the emulator's
//! robot, the delay within 0.5 ms of the link's 5 ms, and over the seeds each 95 % interval
//! must cover the truth at least 85 % of the time (17 of 20).
//!
//! The delay's interval is not counted: on the log's time axis the fitted delay is the link's
//! 5 ms plus the latency with which the motion capture's frames reach the host (a command is
//! timed by the host's clock, put on the motion capture's axis by the poses' typical arrival),
//! about 0.2 ms here and not known to the test; 0.5 ms bounds it with a margin.
//!
//! The system flown is `systems/hil-emulated-perturbed.toml`, with its seed and a stop time of
//! 0.6 s. Each seed flies two flights in real time (about 2 s each) and fits them: the default
//! is 2 seeds; `HARPOON_FIT_SEEDS=20` is the long version.

mod common;

/// The emulated robot: harpoon-v2 with the body's inertia x1.3, the appendage's mass x0.8 and
/// the servo gain x2.
const TRUTH: [(&str, f64); 3] = [
    ("J_body_yy", 1.2285e-5),
    ("m_app", 3.84e-3),
    ("servo_kv", 4e-4),
];

/// The link's extra delay (ms).
const DELAY_MS: f64 = 5.0;

/// The system flown: the shipped one, with the seed and the stop time changed.
const SYSTEM: &str = "hil-emulated-perturbed.toml";

/// The emulator's robot and link as the shipped system file states them: the truth the fit
/// is compared with must be the file's.
#[test]
fn the_truth_is_the_shipped_systems() {
    let file: toml::Value = toml::from_str(&common::system_text(SYSTEM)).unwrap();
    let plant = file["unit"]
        .as_array()
        .unwrap()
        .iter()
        .find(|u| u["name"].as_str() == Some("plant"))
        .expect("a unit named plant");
    let emulator = &plant["hil"]["emulator"];
    assert_eq!(emulator["delay_ms"].as_float(), Some(DELAY_MS), "{SYSTEM}");
    for (name, value) in TRUTH {
        assert_eq!(
            emulator["plant"][name].as_float(),
            Some(value),
            "{SYSTEM}: {name}"
        );
    }
}

fn seeds() -> u64 {
    std::env::var("HARPOON_FIT_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2)
}

/// A parameter of `fit.json`.
fn parameter<'a>(fit: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    fit["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == name)
        .unwrap_or_else(|| panic!("no {name} in fit.json"))
}

#[test]
fn two_emulated_flights_identify_the_perturbed_robot() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let n = seeds();
    let mut covered = [0u64; TRUTH.len()];
    let start = std::time::Instant::now();
    for seed in 0..n {
        let name = format!("fit-emulated-{seed}");
        // The shipped system with this seed, flown for 0.6 s: the flights this test's
        // tolerances and coverage were set on (the file's 0.8 s is a user's longer look).
        // Each edit must find its line once: a changed file fails here instead of flying
        // every seed alike.
        let edit = |text: &str, from: &str, to: &str| {
            assert_eq!(
                text.matches(from).count(),
                1,
                "{SYSTEM}: one '{from}' expected"
            );
            text.replace(from, to)
        };
        let system = common::system_variant(SYSTEM, &name, |b| {
            let b = edit(b, "seed = 1\n", &format!("seed = {seed}\n"));
            edit(&b, "stop_time = 0.8\n", "stop_time = 0.6\n")
        });
        let dir = system.parent().unwrap();
        let (pi, two) = (dir.join("pitch-pi"), dir.join("pitch-2"));
        common::run_ok(&system, &pi, &fmu_dir, &[], |_| {});
        common::run_ok(
            &system,
            &two,
            &fmu_dir,
            &["--set", "controller.pitch_d=2.0"],
            |_| {},
        );
        let fit_dir = dir.join("fit");
        let _ = std::fs::remove_dir_all(&fit_dir);
        let fit = common::fit_ok(&[&pi, &two], &fit_dir, &[], &format!("seed {seed}"));
        println!(
            "seed {seed}: attitude rms {:.3} deg (nominal {:.3}), joint rms {} deg",
            fit["residual_rms_deg"], fit["nominal_rms_deg"], fit["theta_rms_deg"]
        );
        for (i, (name, truth)) in TRUTH.iter().enumerate() {
            let e = parameter(&fit, name);
            let got = e["estimate"].as_f64().unwrap();
            let ci = [
                e["ci95"][0].as_f64().unwrap(),
                e["ci95"][1].as_f64().unwrap(),
            ];
            let hit = ci[0] <= *truth && *truth <= ci[1];
            println!(
                "  {name}: {got:.6e} ({:+.2} %), 95 % [{:.6e}, {:.6e}], truth {truth:e}{}",
                100.0 * (got - truth) / truth,
                ci[0],
                ci[1],
                if hit { "" } else { ", not covered" }
            );
            assert!(
                ((got - truth) / truth).abs() < 0.05,
                "seed {seed}: {name}: {e}"
            );
            covered[i] += u64::from(hit);
        }
        let d = parameter(&fit, "delay_ms");
        let delay = d["estimate"].as_f64().unwrap();
        println!("  delay_ms: {delay:.3}, 95 % {}", d["ci95"]);
        assert!((delay - DELAY_MS).abs() < 0.5, "seed {seed}: delay_ms: {d}");
    }
    println!(
        "covered {covered:?} of {n} ({:?}; {:.0} s)",
        TRUTH.map(|t| t.0),
        start.elapsed().as_secs_f64()
    );
    // 95 % intervals: over N seeds each covers the truth at least 85 % of the time (17 of 20).
    for (c, (name, _)) in covered.iter().zip(&TRUTH) {
        assert!(
            *c as f64 >= (0.85 * n as f64).floor(),
            "{name}: covered {c} of {n}"
        );
    }
}
