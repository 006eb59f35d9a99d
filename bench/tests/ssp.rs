//! SSP 1.0: `export-ssp` then `run FILE.ssp` is the system file's run; bad archives are refused
//! with the archive named and what is wrong, exit 4, no temporary files left.

mod common;

use std::path::{Path, PathBuf};

use harpoon_bench::run::run_system;

/// A two-unit system of the C test FMU with every kind of start value, a connection of each
/// type, records and a plot.
fn system(name: &str, algorithm: &str) -> PathBuf {
    let p = common::scratch().join(format!("{name}.toml"));
    let f = common::test_fmu().display().to_string();
    let text = format!(
        "stop_time = 1.0\nstep_size = 0.1\nalgorithm = \"{algorithm}\"\norder = [\"b\", \"a\"]\n\
         rollback = true\n\
         connections = [\"a.x -> b.u\", \"a.counter -> b.n_in\", \"a.flag -> b.b_in\"]\n\
         record = [\"a.x\", \"b.x\", \"b.counter\", \"b.b_out\"]\n\
         [[unit]]\nname = \"a\"\nfmu = \"{f}\"\n[unit.start]\nu = 1.0\nk = 2\nlabel = \"x&<y\"\n\
         [[unit]]\nname = \"b\"\nfmu = \"{f}\"\n[unit.start]\nb_in = true\nbias = 0.25\n\
         [[plot]]\nname = \"states\"\nvariables = [\"a.x\", \"b.x\"]\n"
    );
    std::fs::write(&p, text).unwrap();
    p
}

fn export(system: &Path, name: &str) -> PathBuf {
    let out = common::scratch().join(format!("{name}.ssp"));
    let (rc, _, err, left) = common::run_cli(&[
        "export-ssp",
        system.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(rc, 0, "{err}");
    assert!(left.is_empty(), "temporary files left: {left:?}");
    out
}

#[test]
fn an_exported_ssp_reads_back_to_the_same_system_and_runs_the_same() {
    for algorithm in ["feedthrough", "parallel", "gauss-seidel"] {
        let toml = system(&format!("ssp-{algorithm}"), algorithm);
        let ssp = export(&toml, &format!("ssp-{algorithm}"));
        let imported = harpoon_bench::ssp::import(&ssp).unwrap();
        let original = harpoon_bench::system::SystemFile::read(&toml).unwrap();
        let f = &imported.file;
        assert_eq!(f.algorithm, original.algorithm);
        assert_eq!(f.order, original.order);
        assert_eq!(
            (f.start_time, f.stop_time, f.step_size),
            (original.start_time, original.stop_time, original.step_size)
        );
        assert_eq!(f.connections, original.connections);
        assert_eq!(f.record, original.record);
        assert_eq!(f.plots, original.plots);
        assert_eq!(
            (&f.summary, f.rollback),
            (&original.summary, original.rollback)
        );
        for (a, b) in f.units.iter().zip(&original.units) {
            assert_eq!(a.name, b.name);
            // Integers given for Reals come back as Reals; values are the same.
            let same = a.start.iter().all(|(k, v)| {
                let w = &b.start[k];
                v == w
                    || (v.as_float().is_some() && v.as_float() == w.as_integer().map(|i| i as f64))
            });
            assert!(
                same && a.start.len() == b.start.len(),
                "{:?} vs {:?}",
                a.start,
                b.start
            );
            // One resource for the FMU both units share.
            assert!(a
                .fmu
                .as_deref()
                .unwrap()
                .ends_with("resources/test_fmu.fmu"));
        }
        let a = run_system(&toml, None, &[], false);
        let b = run_system(&ssp, None, &[], false);
        let (a, b) = (a.unwrap(), b.unwrap());
        for name in ["a.x", "b.x", "b.counter"] {
            assert_eq!(
                a.recorder.numeric(name).unwrap(),
                b.recorder.numeric(name).unwrap(),
                "{algorithm}: {name}"
            );
        }
    }
}

#[test]
fn the_flip_runs_from_its_ssp_as_from_its_system_file() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("no Harpoon FMUs; run scripts/build-fmus");
        return;
    };
    std::env::set_var("HARPOON_FMU_DIR", &fmu_dir);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let toml = root.join("systems/flip180.toml");
    let ssp = export(&toml, "flip180");
    let a = run_system(&toml, None, &[], false).unwrap();
    let b = run_system(&ssp, None, &[], false).unwrap();
    let (fa, fb) = (a.flip.unwrap(), b.flip.unwrap());
    assert_eq!(
        (fa.t_fire, fa.theta_err_at_fire),
        (fb.t_fire, fb.theta_err_at_fire)
    );
    assert_eq!(
        a.recorder.numeric("plant.pitch_planar").unwrap(),
        b.recorder.numeric("plant.pitch_planar").unwrap()
    );
}

/// Zip entries: name and bytes.
type Entries<'a> = Vec<(&'a str, Vec<u8>)>;

/// An SSP archive with this SSD and the test FMU as `resources/m.fmu`.
fn archive(name: &str, ssd: &str) -> PathBuf {
    let fmu = std::fs::read(common::test_fmu()).unwrap();
    common::write_zip(
        name,
        &[
            ("SystemStructure.ssd", ssd.as_bytes().to_vec()),
            ("resources/m.fmu", fmu),
        ],
    )
}

const HEAD: &str = r#"<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="s">"#;
const EXPERIMENT: &str = r#"<ssd:DefaultExperiment stopTime="0.5"><ssd:Annotations><ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"><osp:FixedStepAlgorithm baseStepSize="0.1"/></osp:Algorithm></ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment></ssd:SystemStructureDescription>"#;

fn component(extra: &str) -> String {
    format!(
        r#"<ssd:Component name="a" source="resources/m.fmu"><ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="u"><ssv:Real value="2.5"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings></ssd:Component>{extra}"#
    )
}

#[test]
fn a_foreign_ssp_with_the_osp_step_runs() {
    let ssd = format!(
        "{HEAD}<ssd:System name=\"s\"><ssd:Elements>{}</ssd:Elements></ssd:System>{EXPERIMENT}",
        component("")
    );
    let p = archive("foreign.ssp", &ssd);
    let out = run_system(&p, None, &[], false).unwrap();
    assert_eq!(out.report.steps, 5);
    // x' = k u with the bound u = 2.5 over 0.5 s.
    let x = *out.recorder.numeric("a.x").unwrap().last().unwrap();
    assert!((x - 1.25).abs() < 1e-12, "{x}");
}

#[test]
fn bad_archives_are_refused_with_what_is_wrong() {
    let system = |inner: &str, experiment: &str| {
        format!("{HEAD}<ssd:System name=\"s\">{inner}</ssd:System>{experiment}")
    };
    let elements = format!("<ssd:Elements>{}</ssd:Elements>", component(""));
    let cases: Vec<(&str, Entries, &str)> = vec![
        ("no-ssd.ssp", vec![("readme.txt", b"hi".to_vec())], "no readable SystemStructure.ssd"),
        ("not-xml.ssp", vec![("SystemStructure.ssd", b"<ssd:".to_vec())], "not well-formed XML"),
        (
            "wrong-root.ssp",
            vec![("SystemStructure.ssd", b"<fmiModelDescription/>".to_vec())],
            "not ssd:SystemStructureDescription",
        ),
        (
            "nested.ssp",
            vec![(
                "SystemStructure.ssd",
                system(
                    "<ssd:Elements><ssd:System name=\"inner\"/></ssd:Elements>",
                    EXPERIMENT,
                )
                .into_bytes(),
            )],
            "element ssd:System is not supported",
        ),
        (
            "no-source.ssp",
            vec![(
                "SystemStructure.ssd",
                system(
                    "<ssd:Elements><ssd:Component name=\"a\" source=\"resources/gone.fmu\"/></ssd:Elements>",
                    EXPERIMENT,
                )
                .into_bytes(),
            )],
            "source 'resources/gone.fmu' is not in the archive",
        ),
        (
            "escape.ssp",
            vec![(
                "SystemStructure.ssd",
                system(
                    "<ssd:Elements><ssd:Component name=\"a\" source=\"../m.fmu\"/></ssd:Elements>",
                    EXPERIMENT,
                )
                .into_bytes(),
            )],
            "leaves the archive",
        ),
        (
            "no-step.ssp",
            vec![(
                "SystemStructure.ssd",
                system(&elements, "<ssd:DefaultExperiment stopTime=\"1\"/></ssd:SystemStructureDescription>")
                    .into_bytes(),
            )],
            "no step size",
        ),
        (
            "no-stop.ssp",
            vec![(
                "SystemStructure.ssd",
                system(&elements, "</ssd:SystemStructureDescription>").into_bytes(),
            )],
            "no stopTime",
        ),
        (
            "transform.ssp",
            vec![(
                "SystemStructure.ssd",
                system(
                    &format!(
                        "{elements}<ssd:Connections><ssd:Connection startElement=\"a\" startConnector=\"x\" endElement=\"a\" endConnector=\"u\"><ssc:LinearTransformation factor=\"2\"/></ssd:Connection></ssd:Connections>"
                    ),
                    EXPERIMENT,
                )
                .into_bytes(),
            )],
            "transformations are not supported",
        ),
        (
            "system-connector.ssp",
            vec![(
                "SystemStructure.ssd",
                system(
                    &format!(
                        "{elements}<ssd:Connections><ssd:Connection startConnector=\"in\" endElement=\"a\" endConnector=\"u\"/></ssd:Connections>"
                    ),
                    EXPERIMENT,
                )
                .into_bytes(),
            )],
            "system's own connectors",
        ),
    ];
    let out = common::scratch().join("bad-ssp-out");
    for (name, entries, want) in cases {
        let fmu = std::fs::read(common::test_fmu()).unwrap();
        let mut entries = entries;
        entries.push(("resources/m.fmu", fmu));
        let p = common::write_zip(name, &entries);
        let (rc, _, err, left) =
            common::run_cli(&["run", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(rc, 4, "{name}: {err}");
        assert!(err.contains(name) && err.contains(want), "{name}: {err}");
        assert!(left.is_empty(), "{name}: temporary files left: {left:?}");
    }
    // Not a zip at all: the archive error of the importer.
    let p = common::scratch().join("plain.ssp");
    std::fs::write(&p, "not a zip").unwrap();
    let (rc, _, err, _) =
        common::run_cli(&["run", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(rc, 3, "{err}");
    assert!(err.contains("plain.ssp"), "{err}");
    // export-ssp wants a .ssp name and a system of FMUs.
    let toml = system_file_for_export();
    let (rc, _, err, _) = common::run_cli(&[
        "export-ssp",
        toml.to_str().unwrap(),
        "--out",
        common::scratch().join("x.zip").to_str().unwrap(),
    ]);
    assert_eq!(rc, 2, "a bad argument: {err}");
    assert!(err.contains("ends in .ssp"), "{err}");
}

fn system_file_for_export() -> PathBuf {
    system("ssp-export-name", "feedthrough")
}

#[test]
fn a_hil_system_is_not_exported() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let (rc, _, err, _) = common::run_cli(&[
        "export-ssp",
        root.join("systems/hil-emulated.toml").to_str().unwrap(),
        "--out",
        common::scratch().join("hil.ssp").to_str().unwrap(),
    ]);
    assert_eq!(rc, 4, "{err}");
    assert!(err.contains("kind = \"hil\""), "{err}");
}
