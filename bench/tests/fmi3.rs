//! FMI 3.0 import: the C test FMU of every type (`tests/c/fmi3_all_types`) imported, simulated,
//! its values checked against the C formulas, Discard, FMU states, misuse, and a system of an
//! FMI 3.0 and an FMI 2.0 FMU.

mod common;

use harpoon_bench::fmi3::{Fmi3Status, ImportedFmu, Instance};
use harpoon_bench::fmu::Fmu;
use harpoon_bench::run::{simulate_fmu, SimulateOptions};
use harpoon_bench::unit::VariableType;
use harpoon_bench::Error;

/// An instance in step mode at t = 0.
fn ready(fmu: &ImportedFmu, name: &str) -> Instance {
    let mut i = fmu.instantiate(name, false).unwrap();
    i.enter_initialization_mode(None, 0.0, None).unwrap();
    i.exit_initialization_mode().unwrap();
    i
}

/// The CSV as (header, rows of cells); element names `y_mat[1,2]` are quoted fields.
fn read_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().iter().map(str::to_string).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(str::to_string).collect())
        .collect();
    (header, rows)
}

#[test]
fn simulate_records_every_type_exactly() {
    let Some(path) = common::fmi3_fmu() else {
        return;
    };
    let out = common::scratch().join("all_types.csv");
    let opts = SimulateOptions {
        output: Some(out.clone()),
        start_values: vec![
            ("u_u64".into(), "18446744073709551515".into()),
            ("u_f32".into(), "0.1".into()),
            ("u_bin".into(), "deadbeef".into()),
            ("offsets[2]".into(), "-7".into()),
        ],
        ..Default::default()
    };
    let (_, report) = simulate_fmu(&path, &opts).unwrap();
    assert_eq!(report.steps, 100);
    assert!(report.ended_early.is_none());
    let (header, rows) = read_csv(&out);
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
    };
    assert_eq!(rows.len(), 101);
    let last = &rows[100];
    let n = 100i128;
    // Integers of every width, wrapped as C converts: recorded exactly (no f64 rounding).
    assert_eq!(
        last[col("y_u64")],
        (18446744073709551515u64 + 100).to_string()
    );
    assert_eq!(last[col("y_i64")], (i64::MIN as i128 + 8 + n).to_string());
    assert_eq!(
        last[col("y_u32")],
        (4294967200u32.wrapping_add(100)).to_string()
    );
    assert_eq!(last[col("y_i32")], (-2147483600i32 + 100).to_string());
    assert_eq!(last[col("y_u16")], (65530u16.wrapping_add(100)).to_string());
    assert_eq!(last[col("y_i16")], (-32000i16 + 100).to_string());
    assert_eq!(last[col("y_u8")], (250u8.wrapping_add(100)).to_string());
    assert_eq!(last[col("y_i8")], (-100i8 + 100).to_string());
    assert_eq!(last[col("steps")], "100");
    assert_eq!(last[col("y_mode")], "3"); // 2 mod 3 + 1
    assert_eq!(last[col("y_bool")], "1"); // true xor (100 odd)
    assert_eq!(last[col("y_str")], "abc:in:100");
    assert_eq!(last[col("y_bin")], "efbeadde64"); // reversed, then the byte 100
                                                  // x integrates k u + 1 = 2 by explicit Euler over the master's steps (to 1 s).
    let x: f64 = last[col("x")].parse().unwrap();
    assert!((x - 2.0).abs() <= 1e-12, "{x}");
    // Float32: the f32 arithmetic of the C code, recorded as the exact value of the f32.
    let y32: f64 = last[col("y_f32")].parse().unwrap();
    assert_eq!(y32, f64::from(x as f32 * 0.5 + 0.1f32));
    assert_eq!(y32 as f32 as f64, y32);
    // The 2 x 3 array, one column per element, row-major from 1; offsets[2] set to -7.
    let t: f64 = last[0].parse().unwrap();
    let offsets = [1.0, -7.0, 3.0];
    for i in 0..2 {
        for j in 0..3 {
            let v: f64 = last[col(&format!("y_mat[{},{}]", i + 1, j + 1))]
                .parse()
                .unwrap();
            assert_eq!(v, (i + 1) as f64 * (j + 1) as f64 + offsets[j] + t);
        }
    }
}

#[test]
fn start_values_out_of_a_types_range_are_refused_with_the_type() {
    let Some(path) = common::fmi3_fmu() else {
        return;
    };
    for (name, value) in [
        ("u_u8", "256"),
        ("u_i8", "-129"),
        ("u_u64", "-1"),
        ("u_i64", "9223372036854775808"),
        ("u_u32", "1.5"),
        ("u_bin", "abc"),
    ] {
        let opts = SimulateOptions {
            start_values: vec![(name.into(), value.into())],
            ..Default::default()
        };
        let e = simulate_fmu(&path, &opts).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains(value), "{name}={value}: {e}");
    }
}

#[test]
fn discard_ends_the_run_at_the_last_successful_time() {
    let Some(path) = common::fmi3_fmu() else {
        return;
    };
    let out = common::scratch().join("discard.csv");
    let opts = SimulateOptions {
        output: Some(out.clone()),
        start_values: vec![("discard_at".into(), "0.505".into())],
        ..Default::default()
    };
    let (_, report) = simulate_fmu(&path, &opts).unwrap();
    assert_eq!(report.steps, 50);
    assert_eq!(report.end_time, 0.505);
    let why = report.ended_early.unwrap();
    assert!(
        why.contains("returned fmi3Discard at t = 0.5") && why.contains("0.505"),
        "{why}"
    );
    // Rows at 0, ..., 0.5 and at the last successful time, as for an FMI 2.0 Discard.
    let (_, rows) = read_csv(&out);
    assert_eq!(rows.len(), 52);
    assert_eq!(rows[51][0], "0.505");
}

#[test]
fn typed_access_checks_types_sizes_and_arrays() {
    let Some(path) = common::fmi3_fmu() else {
        return;
    };
    let fmu = ImportedFmu::open(&path).unwrap();
    let mut i = ready(&fmu, "typed");
    let mut v = [0.0; 9];
    i.get_float64(&[23, 43], &mut v).unwrap();
    assert_eq!(v, [1.0, 2.0, 3.0, 2.0, 0.0, 6.0, 3.0, 2.0, 9.0]);
    i.set_float64(&[23], &[10.0, 20.0, 30.0]).unwrap();
    let mut m = [0.0; 6];
    i.get_float64(&[43], &mut m).unwrap();
    assert_eq!(m, [11.0, 18.0, 33.0, 21.0, 38.0, 63.0]);
    i.set_binary(&[22], &[&[1, 2, 3, 4]]).unwrap();
    assert_eq!(
        i.get_binary(&[22, 42], 2).unwrap(),
        [vec![1, 2, 3, 4], vec![4, 3, 2, 1, 0]]
    );
    i.set_string(&[21], &["zz"]).unwrap();
    assert_eq!(i.get_string(&[41], 1).unwrap(), ["abc:zz:0"]);
    let mut o = [0i16; 3];
    i.get_int16(&[4], &mut o).unwrap();
    assert_eq!(o, [1, -2, 3]);
    // Refused before the FMU is called, naming what is wrong.
    let e = i.get_float64(&[23], &mut [0.0; 2]).unwrap_err();
    assert!(matches!(e, Error::BadAccess { .. }), "{e}");
    assert!(
        e.to_string().contains("have 3 values, but 2 were given"),
        "{e}"
    );
    let e = i.get_float64(&[16], &mut [0.0]).unwrap_err().to_string();
    assert!(e.contains("'u_i32') is Int32, not Float64"), "{e}");
    let e = i.get_int32(&[999], &mut [0]).unwrap_err().to_string();
    assert!(
        e.contains("valueReference 999 is not in the model description"),
        "{e}"
    );
    // An error of the FMU's own: the function, the instance, the status and its message.
    let e = i.set_float64(&[1], &[3.0]).unwrap_err().to_string();
    assert!(
        e.contains("typed: fmi3SetFloat64 returned fmi3Error")
            && e.contains("not allowed for value reference 1"),
        "{e}"
    );
}

#[test]
fn fmu_state_round_trips_in_memory_and_serialized() {
    let Some(path) = common::fmi3_fmu() else {
        return;
    };
    let fmu = ImportedFmu::open(&path).unwrap();
    let mut i = ready(&fmu, "state");
    let read = |i: &mut Instance| {
        let mut x = [0.0];
        i.get_float64(&[30], &mut x).unwrap();
        let mut n = [0];
        i.get_int32(&[45], &mut n).unwrap();
        (x[0], n[0], i.get_string(&[41], 1).unwrap())
    };
    for k in 0..3 {
        i.do_step(k as f64 * 0.1, 0.1, false).unwrap();
    }
    let saved = i.get_state().unwrap();
    let bytes = i.serialize_state(&saved).unwrap();
    let at_save = read(&mut i);
    let r = i.do_step(0.3, 0.1, false).unwrap();
    assert_eq!(r.status, Fmi3Status::Ok);
    assert_eq!(r.last_successful_time, 0.4);
    let after = read(&mut i);
    assert_ne!(after, at_save);
    i.set_state(&saved).unwrap();
    assert_eq!(read(&mut i), at_save);
    i.do_step(0.3, 0.1, false).unwrap();
    assert_eq!(read(&mut i), after);
    // A serialized state restores in another instance.
    let mut j = ready(&fmu, "other");
    let h = j.deserialize_state(&bytes).unwrap();
    j.set_state(&h).unwrap();
    assert_eq!(read(&mut j), at_save);
    assert!(j.set_state(&saved).is_err(), "another instance's handle");
    j.free_state(h).unwrap();
    let e = j.deserialize_state(&bytes[..4]).unwrap_err().to_string();
    assert!(
        e.contains("fmi3DeserializeFMUState returned fmi3Error"),
        "{e}"
    );
}

#[test]
fn misuse_gives_clear_errors() {
    let Some(lib) = common::fmi3_library() else {
        return common::skip("no FMI 3.0 headers");
    };
    let md = common::fmi3_model_description();
    // The wrong instantiation token: NULL from the FMU, its message in the error.
    let fmu = ImportedFmu::open(common::fmi3_fmu().unwrap()).unwrap();
    let e = fmu
        .instantiate_with_token("t", "{wrong}", false)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("fmi3InstantiateCoSimulation of 't' (instantiationToken {wrong}) returned NULL")
            && e.contains("does not match"),
        "{e}"
    );
    // Calls out of order: the FMU's error, checked.
    let mut i = fmu.instantiate("early", false).unwrap();
    let e = i.do_step(0.0, 0.1, true).unwrap_err().to_string();
    assert!(
        e.contains("early: fmi3DoStep returned fmi3Error") && e.contains("not in Step Mode"),
        "{e}"
    );
    // A library without the FMI 3.0 functions (the FMI 2.0 test FMU's).
    let v2 = common::build_library(&[]);
    let p = common::fmi3_fmu_with("no_fmi3_symbols.fmu", &md, &v2);
    let e = ImportedFmu::open(&p).unwrap_err().to_string();
    assert!(
        e.contains("missing FMI 3.0 function 'fmi3GetVersion'"),
        "{e}"
    );
    let (code, _, err, left) =
        common::run_cli(&["simulate", p.to_str().unwrap(), "--output", "/dev/null"]);
    assert_eq!(code, 3, "{err}");
    assert!(left.is_empty(), "temporary files left: {left:?}");
    // A description whose token the binary refuses: exit 5 (an FMU call failed).
    let p = common::fmi3_fmu_with("token3.fmu", &md.replace("fmi3alltypes}", "other}"), &lib);
    let (code, _, err, _) =
        common::run_cli(&["simulate", p.to_str().unwrap(), "--output", "/dev/null"]);
    assert_eq!(code, 5, "{err}");
    assert!(
        err.contains("instantiationToken") && err.contains("does not match"),
        "{err}"
    );
    // No binary for this platform.
    let p = common::write_zip(
        "no_binary3.fmu",
        &[
            ("modelDescription.xml", md.clone().into_bytes()),
            ("binaries/x86_64-windows/fmi3_all_types.dll", vec![0]),
        ],
    );
    let e = Fmu::open(&p).unwrap_err().to_string();
    assert!(
        e.contains("no binaries/x86_64-linux/fmi3_all_types.so") && e.contains("x86_64-windows"),
        "{e}"
    );
    // A clock is read, listed by `info`, but not exchanged: naming one says so.
    let with_clock = md.replacen(
        "</ModelVariables>",
        r#"<Clock name="tick" valueReference="99" causality="output" intervalVariability="constant" intervalDecimal="0.1"/></ModelVariables>"#,
        1,
    );
    let p = common::fmi3_fmu_with("clock3.fmu", &with_clock, &lib);
    let opts = SimulateOptions {
        record: vec!["tick".into()],
        ..Default::default()
    };
    let e = simulate_fmu(&p, &opts).unwrap_err().to_string();
    assert!(
        e.contains("no variable named 'tick'") && e.contains("it is an FMI 3.0 Clock"),
        "{e}"
    );
    let (_, report) = simulate_fmu(&p, &SimulateOptions::default()).unwrap();
    assert_eq!(
        report.steps, 100,
        "a clock among the outputs does not stop the default recording"
    );
    // Bad XML: the file, the line, the element, the attribute and the value.
    for (from, to, want) in [
        (
            r#"start="250""#,
            r#"start="256""#,
            r#"start value "256" is not a UInt8 value"#,
        ),
        (
            r#"<Dimension start="2"/>"#,
            r#"<Dimension start="two"/>"#,
            r#"<Dimension> start="two" is not a non-negative integer"#,
        ),
        (
            r#"causality="input" start="-100""#,
            r#"causality="inputs" start="-100""#,
            r#"unknown causality="inputs""#,
        ),
        (
            "<Float64 name=\"k\" valueReference=\"1\"",
            "<Float64 name=\"k\" valueReference=\"10\"",
            "the same valueReference=\"10\"",
        ),
        (
            r#"<Output valueReference="31" dependencies="11"/>"#,
            r#"<Output valueReference="31" dependencies="77"/>"#,
            "refers to valueReference 77",
        ),
        ("</ModelVariables>", "</ModelVariable>", "malformed XML"),
    ] {
        assert!(md.contains(from), "{from}");
        let p = common::fmi3_fmu_with("bad_md3.fmu", &md.replacen(from, to, 1), &lib);
        let e = Fmu::open(&p).unwrap_err().to_string();
        assert!(e.contains("bad_md3.fmu") && e.contains(want), "{want}: {e}");
    }
}

#[test]
fn info_shows_the_fmi3_specifics() {
    let Some(path) = common::fmi3_fmu() else {
        return;
    };
    let (code, out, err, _) = common::run_cli(&["info", path.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    for want in [
        "FMI version:  3.0",
        "instantiationToken: {a6e1f3c0-3b7d-4e0a-9d51-fmi3alltypes}",
        "runs here: x86_64-linux",
        "event mode false",
        "fixed internal step 0.001",
        "Float64[2,3]",
        "Enumeration",
        "parameter/fixed/exact",
        "18446744073709551500",
    ] {
        assert!(out.contains(want), "{want}:\n{out}");
    }
}

/// An FMI 3.0 unit and an FMI 2.0 unit in one system: values cross both ways, types that hold
/// every value connect (Float32 into Real, Int16 into Integer), others are refused.
#[test]
fn a_mixed_fmi2_fmi3_system_runs() {
    let Some(v3) = common::fmi3_fmu() else { return };
    let v2 = common::test_fmu();
    let dir = common::scratch().join("mixed");
    std::fs::create_dir_all(&dir).unwrap();
    let system = |connections: &str| {
        let text = format!(
            r#"start_time = 0.0
stop_time = 0.5
step_size = 0.01
algorithm = "gauss-seidel"
order = ["a3", "b2"]
connections = [{connections}]
record = ["a3.x", "a3.y_f32", "a3.y_i16", "a3.y_u64", "b2.x", "b2.y", "b2.counter", "b2.b_out"]
[[unit]]
name = "a3"
fmu = "{v3}"
[unit.start]
k = 3.0
[[unit]]
name = "b2"
fmu = "{v2}"
"#,
            v3 = v3.display(),
            v2 = v2.display()
        );
        let p = dir.join("mixed.toml");
        std::fs::write(&p, text).unwrap();
        p
    };
    let p = system(
        r#""a3.x -> b2.u", "a3.y_i16 -> b2.n_in", "a3.y_bool -> b2.b_in", "b2.y -> a3.u_f64", "b2.counter -> a3.u_i32""#,
    );
    let out = dir.join("out");
    let outcome = harpoon_bench::run::run_system(&p, Some(&out), &[], false).unwrap();
    assert_eq!(outcome.report.steps, 50);
    let (header, rows) = read_csv(&out.join("results.csv"));
    let col = |n: &str| header.iter().position(|h| h == n).unwrap();
    // Gauss-Seidel, a3 first: a3's u_f64 is b2.y = k_b2 * u_b2 = a3.x of the step before.
    let (mut x3, mut x2) = (0.0f64, 0.0f64);
    let mut y2 = 0.0f64;
    for _ in 0..50 {
        x3 += 0.01 * (3.0 * y2 + 1.0);
        let u2 = x3;
        x2 += 0.01 * u2;
        y2 = u2;
    }
    let last = rows.last().unwrap();
    let rec = |n: &str| last[col(n)].parse::<f64>().unwrap();
    assert!(
        (rec("a3.x") - x3).abs() <= 1e-12 * x3.abs(),
        "{} vs {x3}",
        rec("a3.x")
    );
    assert!((rec("b2.x") - x2).abs() <= 1e-9, "{} vs {x2}", rec("b2.x"));
    assert_eq!(
        last[col("a3.y_u64")],
        (18446744073709551500u64 + 50).to_string()
    );
    // b2.counter adds 1 + n_in each step, n_in = a3.y_i16 = -32000 + n after a3's step n.
    let counter: i64 = (1..=50).map(|n| 1 - 32000 + n).sum::<i64>();
    assert_eq!(last[col("b2.counter")], counter.to_string());
    // A UInt32 into an FMI 2.0 Integer cannot hold every value: refused with the rule.
    let p = system(r#""a3.y_u32 -> b2.n_in""#);
    let e = harpoon_bench::run::run_system(&p, None, &[], false)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("a3.y_u32 is UInt32 but b2.n_in is Integer") && e.contains("holds every value"),
        "{e}"
    );
    // An array is connected element by element.
    let p = system(r#""a3.y_mat -> b2.u""#);
    let e = harpoon_bench::run::run_system(&p, None, &[], false)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("an array: name its elements, e.g. y_mat[1,1]"),
        "{e}"
    );
    let p = system(r#""a3.y_mat[2,3] -> b2.u", "a3.y_f32 -> a3.u_f64""#);
    harpoon_bench::run::run_system(&p, None, &[], false).unwrap();
}

#[test]
fn every_type_accepts_exactly_the_sources_it_holds() {
    use VariableType as T;
    assert!(T::Real.accepts(T::Float64) && T::Float64.accepts(T::Real));
    assert!(T::Int32.accepts(T::Integer) && T::Integer.accepts(T::Int16));
    assert!(T::Float64.accepts(T::Float32) && T::Real.accepts(T::UInt32));
    assert!(!T::Float32.accepts(T::Float64));
    assert!(!T::Integer.accepts(T::UInt32) && !T::Int8.accepts(T::UInt8));
    assert!(T::Int16.accepts(T::UInt8) && !T::UInt16.accepts(T::Int8));
    // Across carriers nothing connects (the master moves values through one carrier).
    assert!(!T::Int64.accepts(T::Int32) && !T::Float64.accepts(T::Int8));
    // Two FMI 2.0 types connect only when equal, as before.
    assert!(!T::Integer.accepts(T::Enumeration) && !T::Real.accepts(T::Integer));
    assert!(!T::Clock.accepts(T::Clock));
}

/// Two instances on two threads step independently (each its own parameters and log).
#[test]
fn two_instances_on_two_threads() {
    let Some(path) = common::fmi3_fmu() else {
        return;
    };
    let fmu = ImportedFmu::open(&path).unwrap();
    let run = |k: f64| {
        let fmu = fmu.clone();
        std::thread::spawn(move || {
            let mut i = fmu.instantiate(&format!("k{k}"), false).unwrap();
            i.set_float64(&[1], &[k]).unwrap();
            i.enter_initialization_mode(None, 0.0, None).unwrap();
            i.exit_initialization_mode().unwrap();
            for n in 0..1000 {
                i.do_step(n as f64 * 1e-3, 1e-3, true).unwrap();
            }
            let mut x = [0.0];
            i.get_float64(&[30], &mut x).unwrap();
            x[0]
        })
    };
    let (a, b) = (run(2.0), run(4.0));
    let (a, b) = (a.join().unwrap(), b.join().unwrap());
    // x' = k u + 1 with u = 0.5 for 1 s.
    assert!(
        (a - 2.0).abs() < 1e-12 && (b - 3.0).abs() < 1e-12,
        "{a} {b}"
    );
}

/// 10,000 instantiate/free cycles (with a state each) leave the resident set flat.
#[test]
fn ten_thousand_instances_do_not_leak() {
    let Some(path) = common::fmi3_fmu() else {
        return;
    };
    let fmu = ImportedFmu::open(&path).unwrap();
    let rss_kib = || {
        let status = std::fs::read_to_string("/proc/self/status").unwrap();
        let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
        line.split_whitespace()
            .nth(1)
            .unwrap()
            .parse::<u64>()
            .unwrap()
    };
    let cycle = |n: usize| {
        for _ in 0..n {
            let mut i = ready(&fmu, "cycle");
            i.do_step(0.0, 0.01, false).unwrap();
            let _state = i.get_state().unwrap();
            let _ = i.get_string(&[41], 1).unwrap();
        }
    };
    cycle(1000);
    let before = rss_kib();
    cycle(10_000);
    let grown = rss_kib().saturating_sub(before);
    println!("RSS growth over 10,000 FMI 3.0 instance cycles: {grown} KiB");
    assert!(grown < 1024, "RSS grew by {grown} KiB");
}

/// A discarded step that is not terminated is retried from the FMU state in halves (rollback),
/// the FMI 3.0 unit saving and restoring its state through the master as an FMI 2.0 one does.
#[test]
fn rollback_retries_fmi3_discards_in_halves() {
    let Some(v3) = common::fmi3_fmu() else { return };
    let dir = common::scratch().join("rollback3");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("rollback.toml");
    std::fs::write(
        &p,
        format!(
            "start_time = 0.0\nstop_time = 0.2\nstep_size = 0.01\nrollback = true\n\
             record = [\"a.x\", \"a.steps\"]\n[[unit]]\nname = \"a\"\nfmu = \"{}\"\n\
             [unit.start]\nmax_step = 0.004\n",
            v3.display()
        ),
    )
    .unwrap();
    let out_dir = dir.join("out");
    let out = harpoon_bench::run::run_system(&p, Some(&out_dir), &[], false).unwrap();
    // Each 0.01 step is discarded, then its halves of 0.005 are, then four of 0.0025 pass:
    // three rollbacks per macro step.
    assert_eq!(out.report.steps, 20);
    assert!(out.report.ended_early.is_none(), "{:?}", out.report);
    assert_eq!(out.report.rollbacks, 60, "{:?}", out.report);
    let (header, rows) = read_csv(&out_dir.join("results.csv"));
    let last = rows.last().unwrap();
    let col = |n: &str| header.iter().position(|h| h == n).unwrap();
    assert_eq!(last[col("a.steps")], "80");
    let x: f64 = last[col("a.x")].parse().unwrap();
    assert!((x - 0.4).abs() < 1e-12, "{x}");
}

/// The unit's calls on whole scalars of one type go straight to the FMU; a call with an array
/// element, a Float32, an Int16 or a repeated handle takes the general path. Both give the
/// same values, and a repeated handle is written once with its last value.
#[test]
fn direct_and_general_calls_agree() {
    use harpoon_bench::unit::SimulationUnit;
    let Some(path) = common::fmi3_fmu() else {
        return;
    };
    let fmu = ImportedFmu::open(path).unwrap();
    let mut unit = harpoon_bench::fmi3::FmuUnit::new(&fmu, "u", false).unwrap();
    unit.setup(0.0, None).unwrap();
    unit.enter_initialization().unwrap();
    unit.exit_initialization().unwrap();
    let h = |unit: &harpoon_bench::fmi3::FmuUnit, name: &str| -> u32 {
        unit.variable_index(name).unwrap() as u32
    };
    let (x, u_f64, u_f32) = (h(&unit, "x"), h(&unit, "u_f64"), h(&unit, "u_f32"));
    let (u_vec2, y_i32, u_i16) = (h(&unit, "u_vec[2]"), h(&unit, "y_i32"), h(&unit, "u_i16"));
    let (u_bool, y_bool) = (h(&unit, "u_bool"), h(&unit, "y_bool"));
    // Reals: direct (Float64 scalars), then general (with an array element and a Float32).
    unit.set_real(&[u_f64], &[1.5]).unwrap();
    unit.set_real(&[u_vec2, u_f32], &[7.0, 0.75]).unwrap();
    unit.do_step(0.0, 0.1).unwrap();
    let mut direct = [0.0; 2];
    unit.get_real(&[x, u_f64], &mut direct).unwrap();
    let mut general = [0.0; 4];
    unit.get_real(&[x, u_f64, u_vec2, u_f32], &mut general)
        .unwrap();
    assert_eq!(direct, general[..2], "the same values either way");
    assert_eq!(general[1..], [1.5, 7.0, 0.75]);
    // A repeated handle: written once, the last value.
    unit.set_real(&[u_f64, u_f64], &[2.0, 3.0]).unwrap();
    let mut one = [0.0];
    unit.get_real(&[u_f64], &mut one).unwrap();
    assert_eq!(one, [3.0]);
    // Integers: Int32 direct, with an Int16 general.
    let mut i_direct = [0];
    unit.get_integer(&[y_i32], &mut i_direct).unwrap();
    let mut i_general = [0; 2];
    unit.get_integer(&[y_i32, u_i16], &mut i_general).unwrap();
    assert_eq!(i_direct[0], i_general[0]);
    assert_eq!(i_general[1], -32000);
    // Booleans: direct both ways, and a repeated handle.
    unit.set_boolean(&[u_bool], &[false]).unwrap();
    let mut b = [true; 2];
    unit.get_boolean(&[u_bool, u_bool], &mut b).unwrap();
    assert_eq!(b, [false, false]);
    unit.set_boolean(&[u_bool, u_bool], &[false, true]).unwrap();
    unit.get_boolean(&[u_bool], &mut b[..1]).unwrap();
    assert!(b[0]);
    // Wrong lengths and kinds are refused on either path.
    assert!(unit.set_real(&[u_f64], &[1.0, 2.0]).is_err());
    assert!(unit.get_real(&[y_bool], &mut one).is_err());
}
