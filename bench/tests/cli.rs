//! The CLI on good and bad input: clear errors, exit codes, no crash, no temp files left.

mod common;

use common::{run_cli, scratch, test_fmu, test_fmu_with, write_zip, Md};

fn assert_fails(args: &[&str], code: i32, needles: &[&str]) {
    let (rc, _out, err, left) = run_cli(args);
    assert_eq!(rc, code, "exit code for {args:?}; stderr: {err}");
    for n in needles {
        assert!(err.contains(n), "stderr for {args:?} lacks '{n}': {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    assert!(left.is_empty(), "temp files left by {args:?}: {left:?}");
}

fn md_bytes(md: &Md) -> Vec<u8> {
    common::model_description(md).into_bytes()
}

fn lib_bytes() -> Vec<u8> {
    std::fs::read(common::build_library(&[])).unwrap()
}

#[test]
fn info_prints_the_model_description() {
    let fmu = test_fmu();
    let (rc, out, err, left) = run_cli(&["info", fmu.to_str().unwrap()]);
    assert_eq!(rc, 0, "{err}");
    assert!(
        out.contains("test_fmu") && out.contains("counter") && out.contains("Integer"),
        "{out}"
    );
    assert!(left.is_empty());
}

#[test]
fn bad_fmu_files_fail_cleanly() {
    let missing = scratch().join("does-not-exist.fmu");
    assert_fails(
        &["info", missing.to_str().unwrap()],
        3,
        &["does-not-exist.fmu", "No such file"],
    );

    let text = scratch().join("not-a-zip.fmu");
    std::fs::write(&text, "hello, I am not a zip").unwrap();
    assert_fails(
        &["info", text.to_str().unwrap()],
        3,
        &["not a valid FMU archive"],
    );

    let bytes = std::fs::read(test_fmu()).unwrap();
    let truncated = scratch().join("truncated.fmu");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    assert_fails(
        &["info", truncated.to_str().unwrap()],
        3,
        &["not a valid FMU archive"],
    );

    let slip = write_zip(
        "slip.fmu",
        &[
            ("modelDescription.xml", md_bytes(&Md::default())),
            ("../../evil.txt", b"x".to_vec()),
        ],
    );
    assert_fails(
        &["info", slip.to_str().unwrap()],
        3,
        &["unsafe entry '../../evil.txt'"],
    );
    assert!(!scratch().join("../evil.txt").exists());
    let abs = write_zip("abs.fmu", &[("/tmp/harpoon-evil.txt", b"x".to_vec())]);
    assert_fails(
        &["info", abs.to_str().unwrap()],
        3,
        &["unsafe entry '/tmp/harpoon-evil.txt'"],
    );

    let no_md = write_zip(
        "no-md.fmu",
        &[("binaries/linux64/test_fmu.so", lib_bytes())],
    );
    assert_fails(
        &["info", no_md.to_str().unwrap()],
        3,
        &["no modelDescription.xml"],
    );

    let bad_md = write_zip(
        "bad-md.fmu",
        &[(
            "modelDescription.xml",
            b"<fmiModelDescription fmiVersion=\"2.0\"".to_vec(),
        )],
    );
    assert_fails(
        &["info", bad_md.to_str().unwrap()],
        3,
        &["bad-md.fmu", "malformed XML"],
    );
    let bad_tag = write_zip(
        "bad-tag.fmu",
        &[(
            "modelDescription.xml",
            b"<fmiModelDescription fmiVersion=\"2.0\">\n  <a></b>\n</fmiModelDescription>".to_vec(),
        )],
    );
    assert_fails(
        &["info", bad_tag.to_str().unwrap()],
        3,
        &["bad-tag.fmu", "malformed XML", "2:"],
    );

    // FMI 3.0 is imported (tests/fmi3.rs): an FMI 2.0-style description labelled 3.0 reaches
    // the FMI 3.0 reader, which names what is missing.
    for (v, hint) in [
        ("1.0", "FMI 1.0"),
        ("3.0", "lacks the required attribute 'instantiationToken'"),
    ] {
        let md = Md {
            fmi_version: v.into(),
            ..Md::default()
        };
        let p = write_zip(
            &format!("fmi{v}.fmu"),
            &[
                ("modelDescription.xml", md_bytes(&md)),
                ("binaries/linux64/test_fmu.so", lib_bytes()),
            ],
        );
        assert_fails(
            &["info", p.to_str().unwrap()],
            3,
            &[
                if v == "1.0" {
                    "fmiVersion=\"1.0\""
                } else {
                    "fmi3.0.fmu"
                },
                hint,
            ],
        );
    }

    // Without a linux64 binary `info` still shows the FMU (and says it cannot run here); a run
    // fails naming the missing binary.
    let no_bin = write_zip(
        "no-bin.fmu",
        &[
            ("modelDescription.xml", md_bytes(&Md::default())),
            ("binaries/win64/test_fmu.dll", b"MZ".to_vec()),
        ],
    );
    let (rc, out, err, left) = run_cli(&["info", no_bin.to_str().unwrap()]);
    assert_eq!(rc, 0, "{err}");
    assert!(
        out.contains("win64") && out.contains("cannot run here") && out.contains("counter"),
        "{out}"
    );
    assert!(left.is_empty(), "{left:?}");
    let csv = scratch().join("no-bin.csv");
    assert_fails(
        &[
            "simulate",
            no_bin.to_str().unwrap(),
            "--output",
            csv.to_str().unwrap(),
        ],
        3,
        &["no binaries/linux64/test_fmu.so"],
    );
    // A directory (an extracted FMU) says so.
    assert_fails(
        &["info", scratch().to_str().unwrap()],
        3,
        &["is a directory", "zip"],
    );

    let me = Md {
        co_simulation: false,
        ..Md::default()
    };
    let me_only = write_zip("me-only.fmu", &[("modelDescription.xml", md_bytes(&me))]);
    assert_fails(
        &["info", me_only.to_str().unwrap()],
        3,
        &["no <CoSimulation>"],
    );

    let no_sym = test_fmu_with("no-symbol.fmu", &Md::default(), &["OMIT_CANCEL_STEP"]);
    let csv = scratch().join("no-symbol.csv");
    assert_fails(
        &[
            "simulate",
            no_sym.to_str().unwrap(),
            "--output",
            csv.to_str().unwrap(),
        ],
        3,
        &["missing FMI 2.0 function 'fmi2CancelStep'"],
    );

    let garbage_so = write_zip(
        "garbage-so.fmu",
        &[
            ("modelDescription.xml", md_bytes(&Md::default())),
            ("binaries/linux64/test_fmu.so", b"\x7fELF nope".to_vec()),
        ],
    );
    // The library is named inside the FMU (the temporary copy is gone), with dlopen's error.
    let (rc, _, err, _) = run_cli(&["info", garbage_so.to_str().unwrap()]);
    assert_eq!(rc, 0, "info does not load the binary: {err}");
    let csv = scratch().join("garbage.csv");
    assert_fails(
        &[
            "simulate",
            garbage_so.to_str().unwrap(),
            "--output",
            csv.to_str().unwrap(),
        ],
        3,
        &[
            "cannot load",
            "garbage-so.fmu/binaries/linux64/test_fmu.so",
            "file too short",
        ],
    );
    let (_, _, err, _) = run_cli(&[
        "simulate",
        garbage_so.to_str().unwrap(),
        "--output",
        csv.to_str().unwrap(),
    ]);
    assert!(
        !err.contains("harpoon-bench-fmu-"),
        "names a deleted temp path: {err}"
    );

    // A malformed modelDescription names the FMU and the line.
    let mut text = common::model_description(&Md::default());
    text = text.replace(
        r#"name="u" valueReference="1""#,
        r#"name="u" valueReference="one""#,
    );
    let line = text
        .lines()
        .position(|l| l.contains("valueReference=\"one\""))
        .unwrap()
        + 1;
    let bad_vr = write_zip("bad-vr.fmu", &[("modelDescription.xml", text.into_bytes())]);
    assert_fails(
        &["info", bad_vr.to_str().unwrap()],
        3,
        &["bad-vr.fmu", &format!("line {line}"), "valueReference"],
    );
}

#[test]
fn guid_mismatch_fails_at_instantiation() {
    let md = Md {
        guid: "{00000000-0000-0000-0000-000000000000}".into(),
        ..Md::default()
    };
    let p = test_fmu_with("guid.fmu", &md, &[]);
    let out = scratch().join("guid.csv");
    assert_fails(
        &[
            "simulate",
            p.to_str().unwrap(),
            "--stop-time",
            "1",
            "--output",
            out.to_str().unwrap(),
        ],
        5,
        &["GUID mismatch", "fmi2Instantiate"],
    );
}

#[test]
fn simulate_writes_fmusim_style_csv_and_stops_at_discard() {
    let out = scratch().join("sim.csv");
    let fmu = test_fmu();
    let input = scratch().join("in.csv");
    std::fs::write(&input, "time,u,n_in,b_in\n0,1,0,0\n0.5,2,1,1\n").unwrap();
    let (rc, _o, err, left) = run_cli(&[
        "simulate",
        fmu.to_str().unwrap(),
        "--stop-time",
        "1",
        "--step-size",
        "0.1",
        "--output",
        out.to_str().unwrap(),
        "--start",
        "k=2",
        "--start",
        "label=abc",
        "--start",
        "discard_at=0.8",
        "--input",
        input.to_str().unwrap(),
    ]);
    assert_eq!(rc, 0, "{err}");
    assert!(left.is_empty());
    assert!(
        err.contains("fmi2Discard") && err.contains("ended early"),
        "{err}"
    );
    let csv = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "time,x,y,counter,flag,b_out,s_out");
    // Sampled at 0, 0.1, ..., 0.8 (the step 0.8 -> 0.9 is discarded).
    assert_eq!(lines.len(), 1 + 9, "{csv}");
    let last: Vec<&str> = lines.last().unwrap().split(',').collect();
    assert_eq!(last[0], "0.8");
    // x = sum k*u(t_i)*h, u linear 1 -> 2 on [0, 0.5], then held at 2 (the last row):
    // 2*0.1*(1 + 1.2 + 1.4 + 1.6 + 1.8 + 2 + 2 + 2) = 2.6
    assert!(
        (last[1].parse::<f64>().unwrap() - 2.6).abs() < 1e-12,
        "{last:?}"
    );
    assert_eq!(last[2], "4"); // y = k*u
    assert_eq!(last[3], "11"); // 5 + 3*2 steps
    assert_eq!(last[5], "1");
    assert_eq!(last[6], "abc:11");
}

fn system(name: &str, body: &str) -> std::path::PathBuf {
    let p = scratch().join(format!("{name}.toml"));
    let fmu = test_fmu();
    let text = format!(
        "stop_time = 1.0\nstep_size = 0.1\n{body}\n[[unit]]\nname = \"a\"\nfmu = \"{f}\"\n[[unit]]\nname = \"b\"\nfmu = \"{f}\"\n",
        f = fmu.display()
    );
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn system_file_errors_are_reported() {
    let out = scratch().join("sys-out");
    let o = out.to_str().unwrap();
    let p = system("unknown-var", "connections = [\"a.x -> b.nope\"]");
    assert_fails(
        &["run", p.to_str().unwrap(), "--out", o],
        4,
        &["unit 'b': no variable named 'nope'"],
    );
    let p = system("type-mismatch", "connections = [\"a.counter -> b.u\"]");
    assert_fails(
        &["run", p.to_str().unwrap(), "--out", o],
        4,
        &["a.counter -> b.u", "type mismatch", "Integer", "Real"],
    );
    let p = system(
        "loop",
        "order = [\"b\", \"a\"]\nconnections = [\"a.y -> b.u\", \"b.y -> a.u\"]",
    );
    assert_fails(
        &["run", p.to_str().unwrap(), "--out", o],
        6,
        &["algebraic loop", "b.y -> a.u -> a.y -> b.u -> b.y"],
    );
    let p = system("nan", "connections = [\"a.y -> b.u\"]\n");
    let (rc, _, err, _) = run_cli(&[
        "run",
        p.to_str().unwrap(),
        "--out",
        o,
        "--set",
        "a.nan_at=0.3",
    ]);
    assert_eq!(rc, 6, "{err}");
    assert!(
        err.contains("non-finite output a.y = NaN at t = 0.3"),
        "{err}"
    );
    let p = system("bad-toml", "connections = [\"a.y b.u\"]");
    assert_fails(
        &["run", p.to_str().unwrap(), "--out", o],
        4,
        &["not of the form"],
    );
    let p = scratch().join("hil.toml");
    std::fs::write(
        &p,
        "stop_time = 1\nstep_size = 0.1\n[[unit]]\nname = \"plant\"\nkind = \"hil\"\n",
    )
    .unwrap();
    assert_fails(
        &["run", p.to_str().unwrap(), "--out", o],
        4,
        &["needs a [unit.hil] table"],
    );
    // A real-robot HIL unit without addresses says which key is missing.
    std::fs::write(
        &p,
        "stop_time = 1\nstep_size = 0.1\n[[unit]]\nname = \"plant\"\nkind = \"hil\"\n\
         [unit.hil]\nrigid_body_id = 1\n",
    )
    .unwrap();
    assert_fails(
        &["run", p.to_str().unwrap(), "--out", o],
        4,
        &["natnet_server = \"HOST:PORT\""],
    );
    let missing = scratch().join("no-such-system.toml");
    assert_fails(
        &["run", missing.to_str().unwrap(), "--out", o],
        4,
        &["no-such-system.toml"],
    );
}

#[test]
fn run_writes_results_summary_and_plots() {
    let out = scratch().join("run-ok");
    let p = system(
        "ok",
        "algorithm = \"gauss-seidel\"\norder = [\"a\", \"b\"]\nconnections = [\"a.x -> b.u\", \"a.flag -> b.b_in\"]\nrecord = [\"a.x\", \"b.x\", \"b.b_out\", \"a.s_out\"]\n\
         [[plot]]\nname = \"x\"\nvariables = [\"a.x\", \"b.x\"]",
    );
    let (rc, stdout, err, left) = run_cli(&[
        "run",
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--set",
        "a.u=1",
    ]);
    assert_eq!(rc, 0, "{err}");
    assert!(left.is_empty());
    assert!(stdout.contains("\"steps\": 10"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(csv.starts_with("time,a.x,b.x,b.b_out,a.s_out\n"), "{csv}");
    assert!(out.join("summary.json").is_file() && out.join("figures/x.png").is_file());
}

/// `run --start-file UNIT=FILE` applies FILE's `[unit.start]` (the model.toml of `fit`) as
/// start values for UNIT, exactly as `--set` would, with `--set` applied after it; a file that
/// is not a start-values file, a variable or unit that does not exist, and a malformed flag
/// are each refused with the file or name.
#[test]
fn start_file_sets_start_values_before_set() {
    let p = system(
        "start-file",
        "algorithm = \"gauss-seidel\"\norder = [\"a\", \"b\"]\nconnections = [\"a.x -> b.u\"]\nrecord = [\"a.x\", \"b.x\"]",
    );
    let ps = p.to_str().unwrap();
    let file = scratch().join("a-start.toml");
    std::fs::write(&file, "# as fit writes it\n[unit.start]\nu = 2.5\n").unwrap();
    let arg = format!("a={}", file.display());
    let results = |dir: &str, extra: &[&str]| {
        let out = scratch().join(dir);
        let mut args = vec!["run", ps, "--out", out.to_str().unwrap(), "--no-plots"];
        args.extend_from_slice(extra);
        let (rc, _, err, _) = run_cli(&args);
        assert_eq!(rc, 0, "{args:?}: {err}");
        std::fs::read_to_string(out.join("results.csv")).unwrap()
    };
    let by_file = results("sf-file", &["--start-file", &arg]);
    let by_set = results("sf-set", &["--set", "a.u=2.5"]);
    let neither = results("sf-none", &[]);
    assert_eq!(by_file, by_set);
    assert_ne!(by_file, neither, "the start value changed nothing");
    // `--set` comes after the file: it wins.
    let both = results("sf-both", &["--start-file", &arg, "--set", "a.u=0"]);
    assert_eq!(both, results("sf-zero", &["--set", "a.u=0"]));

    let o = scratch().join("sf-bad");
    let o = o.to_str().unwrap();
    let bad = |name: &str, text: &str| {
        let f = scratch().join(name);
        std::fs::write(&f, text).unwrap();
        format!("a={}", f.display())
    };
    let cases = [
        (
            bad("sf-novar.toml", "[unit.start]\nnope = 1.0\n"),
            4,
            "unit 'a': no variable named 'nope'",
        ),
        (
            bad("sf-notable.toml", "u = 1.0\n"),
            4,
            "no [unit.start] table",
        ),
        (
            bad("sf-system.toml", "[[unit]]\nname = \"a\"\n"),
            4,
            "a system file",
        ),
        (bad("sf-toml.toml", "[unit.start\n"), 4, "sf-toml.toml"),
        (format!("z={}", file.display()), 4, "no unit named 'z'"),
        (
            "a=/no/such/start.toml".to_string(),
            4,
            "/no/such/start.toml: cannot read",
        ),
        (file.display().to_string(), 2, "use UNIT=FILE"),
    ];
    for (arg, code, want) in cases {
        assert_fails(
            &["run", ps, "--out", o, "--start-file", &arg],
            code,
            &[want],
        );
    }
}

/// The exit codes of the README's table that this file triggers, each by a case below; the
/// others are triggered by the named tests.
const ELSEWHERE: &[(i32, &str)] = &[
    (8, "tests/hil.rs"),
    (9, "tests/hil.rs"),
    (10, "tests/hil.rs"),
    (11, "tests/hil.rs"),
    (130, "tests/signals.rs, tests/hil.rs"),
    (143, "tests/signals.rs, tests/hil.rs"),
];

/// The codes listed in the README's exit-code table.
fn readme_exit_codes() -> Vec<i32> {
    let readme = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md"),
    )
    .unwrap();
    let table = readme
        .split("<!-- exit-codes -->")
        .nth(1)
        .and_then(|t| t.split("<!-- /exit-codes -->").next())
        .expect("README has the exit-code table between markers");
    table
        .lines()
        .filter_map(|l| {
            l.trim()
                .strip_prefix('|')?
                .split('|')
                .next()?
                .trim()
                .parse()
                .ok()
        })
        .collect()
}

#[test]
fn every_exit_code_of_the_readme_table() {
    let fmu = test_fmu();
    let f = fmu.to_str().unwrap();
    let dir = scratch().join("exit-codes");
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("x.csv");
    let c = csv.to_str().unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let sys = system("exit-codes", "record = [\"a.x\"]");
    let s = sys.to_str().unwrap();
    let with_plot = system(
        "plot-typo",
        "[[plot]]\nname = \"p\"\nvariables = [\"a.nope\"]",
    );
    let plot_out = dir.join("plot-out");
    let mass = system("negative-k", "");
    std::fs::write(
        &mass,
        std::fs::read_to_string(&mass).unwrap() + "[unit.start]\nk = -1.0\n",
    )
    .unwrap();
    let cases: Vec<(i32, Vec<&str>, Vec<&str>)> = vec![
        (0, vec!["simulate", f, "--output", c], vec![]),
        (
            2,
            vec!["simulate", f, "--output", c, "--bogus"],
            vec!["--bogus"],
        ),
        (
            2,
            vec!["simulate", f, "--output", c, "--step-size", "-0.005"],
            vec!["--step-size -0.005", "positive"],
        ),
        (
            2,
            vec!["sweep", s, "--samples", "10", "--shard", "3/2", "--out", o],
            vec!["--shard '3/2'", "K/N"],
        ),
        (
            3,
            vec!["info", dir.to_str().unwrap()],
            vec!["is a directory"],
        ),
        (
            4,
            vec!["simulate", f, "--output", c, "--start", "y=1"],
            vec!["y: bad start value", "cannot be given a start value"],
        ),
        (
            4,
            vec!["simulate", f, "--output", c, "--start", "k=-1"],
            vec!["k: bad start value", "-1 is outside", "[0, 100]"],
        ),
        (
            4,
            vec!["run", mass.to_str().unwrap(), "--out", o],
            vec!["b.k: bad start value", "-1 is outside"],
        ),
        (
            4,
            vec![
                "run",
                with_plot.to_str().unwrap(),
                "--out",
                plot_out.to_str().unwrap(),
            ],
            vec!["'p': a.nope is not a recorded numeric variable"],
        ),
        (
            5,
            vec!["simulate", f, "--output", c, "--start", "x=1"],
            vec!["fmi2SetReal", "not settable"],
        ),
        (
            6,
            vec!["simulate", f, "--output", c, "--start", "nan_at=0.3"],
            vec!["non-finite output", "t = 0.3"],
        ),
        (
            7,
            vec!["simulate", f, "--output", "/proc/harpoon-bench/x.csv"],
            vec!["cannot write results", "/proc/harpoon-bench"],
        ),
        (
            7,
            vec!["run", s, "--out", "/proc/harpoon-bench-out"],
            vec!["cannot write results", "/proc/harpoon-bench-out"],
        ),
    ];
    let mut seen = std::collections::BTreeSet::new();
    for (code, args, needles) in &cases {
        if *code == 0 {
            let (rc, _, err, left) = run_cli(args);
            assert_eq!(rc, 0, "{args:?}: {err}");
            assert!(left.is_empty());
        } else {
            assert_fails(args, *code, needles);
        }
        seen.insert(*code);
    }
    // The plot typo is found before the run: no results at all.
    assert!(!plot_out.join("results.csv").exists());
    // The NaN run kept its rows up to the NaN (0, 0.1, 0.2; the row at 0.3 is the NaN).
    let rows = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(rows.lines().count(), 1 + 3, "{rows}");
    for (code, _) in ELSEWHERE {
        seen.insert(*code);
    }
    let table: std::collections::BTreeSet<i32> = readme_exit_codes().into_iter().collect();
    assert_eq!(
        table, seen,
        "the README's exit-code table and the codes the tests trigger differ"
    );
}

#[test]
fn info_into_a_closed_pipe_exits_quietly() {
    use std::process::{Command, Stdio};
    let mut child = Command::new(common::bench_bin())
        .arg("info")
        .arg(test_fmu())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Close the reading end at once (as `| head -0` does) before anything is printed.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn a_negative_mass_is_refused_before_the_plant_is_instantiated() {
    let Some(dir) = common::harpoon_fmu_dir() else {
        common::skip("the Harpoon FMUs are not built (scripts/build-fmus)");
        return;
    };
    let plant = dir.join("harpoon_plant.fmu");
    let csv = scratch().join("negative-mass.csv");
    // The model description bounds the masses (min = 0): the bench refuses the value up front
    // (exit 4, variable and range named), no FMU call is made.
    assert_fails(
        &[
            "simulate",
            plant.to_str().unwrap(),
            "--output",
            csv.to_str().unwrap(),
            "--start",
            "m_body=-0.01",
        ],
        4,
        &["m_body: bad start value", "-0.01 is outside", "[0, -]"],
    );
    assert!(!csv.exists(), "nothing ran");
}
