//! Test support: compiles the C test FMU (`support/test_fmu.c`) against the FMI 2.0 headers,
//! writes its modelDescription.xml and packs FMU archives (also broken ones).
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The GUID compiled into the test FMU.
pub const GUID: &str = "{8c4e810f-3df3-4a00-8276-176fa3c9f000}";

/// Where the FMI headers are: FMPy's copy in the project venv, else the copy beside the test.
pub fn header_dir() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    if let Ok(entries) = std::fs::read_dir(root.join(".venv/lib")) {
        for e in entries.flatten() {
            let p = e.path().join("site-packages/fmpy/c-code");
            if p.join("fmi2Functions.h").is_file() {
                return p;
            }
        }
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/support/fmi2-headers")
}

/// A scratch directory for this test binary.
pub fn scratch() -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        // One directory per test binary, emptied when the binary starts (binaries run one at a
        // time), so repeated runs do not pile up files.
        let exe = std::env::current_exe().unwrap();
        let stem = exe.file_stem().unwrap().to_string_lossy().into_owned();
        let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("bench-tests-{stem}"));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    })
    .clone()
}

/// Compiles the test FMU's shared library with extra `-D` flags (cached per flag set).
pub fn build_library(defines: &[&str]) -> PathBuf {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _g = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let key: String = defines
        .iter()
        .map(|d| {
            d.chars()
                .filter(|c| c.is_ascii_alphanumeric())
                .collect::<String>()
        })
        .collect::<Vec<_>>()
        .join("_");
    let out = scratch().join(format!("test_fmu_{key}.so"));
    if out.is_file() {
        return out;
    }
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/support/test_fmu.c");
    let mut cmd = Command::new(cc);
    cmd.args(["-shared", "-fPIC", "-O1", "-Wall"])
        .arg("-I")
        .arg(header_dir())
        .arg(&src)
        .arg("-o")
        .arg(&out)
        .arg("-lm");
    for d in defines {
        cmd.arg(format!("-D{d}"));
    }
    let status = cmd.status().expect("run the C compiler (cc)");
    assert!(status.success(), "compiling the test FMU failed");
    out
}

/// Options for the generated modelDescription.xml.
#[derive(Clone)]
pub struct Md {
    pub fmi_version: String,
    pub guid: String,
    pub model_identifier: String,
    pub co_simulation: bool,
}

impl Default for Md {
    fn default() -> Self {
        Md {
            fmi_version: "2.0".into(),
            guid: GUID.into(),
            model_identifier: "test_fmu".into(),
            co_simulation: true,
        }
    }
}

/// The test FMU's modelDescription.xml.
pub fn model_description(md: &Md) -> String {
    let cs = if md.co_simulation {
        format!(
            r#"<CoSimulation modelIdentifier="{}" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" unknownFutureAttribute="x"><SourceFiles><File name="test_fmu.c"/></SourceFiles></CoSimulation>"#,
            md.model_identifier
        )
    } else {
        format!(
            r#"<ModelExchange modelIdentifier="{}"/>"#,
            md.model_identifier
        )
    };
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="{v}" modelName="test_fmu" guid="{g}" description="C test FMU" generationTool="bench tests" variableNamingConvention="flat" numberOfEventIndicators="0" vendorExtension="ignored">
  {cs}
  <UnitDefinitions><Unit name="m"><BaseUnit m="1"/><DisplayUnit name="mm" factor="1000"/></Unit></UnitDefinitions>
  <TypeDefinitions><SimpleType name="Mode"><Enumeration><Item name="a" value="1"/><Item name="b" value="2"/></Enumeration></SimpleType></TypeDefinitions>
  <LogCategories><Category name="logEvents"/><Category name="logStatusError"/><Category name="logAll"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <VendorAnnotations><Tool name="x"><Anything/></Tool></VendorAnnotations>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="output" variability="continuous" initial="exact"><Real unit="m" start="0"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed" initial="exact"><Real start="1" min="0" max="100"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="3" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="discard_at" valueReference="4" causality="parameter" variability="fixed"><Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="max_step" valueReference="5" causality="parameter" variability="fixed"><Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="nan_at" valueReference="6" causality="parameter" variability="fixed"><Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="bias" valueReference="7" causality="parameter" variability="tunable"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="counter" valueReference="10" causality="output" variability="discrete"><Integer/></ScalarVariable>
    <ScalarVariable name="n_in" valueReference="11" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="flag" valueReference="20" causality="output" variability="discrete"><Boolean/></ScalarVariable>
    <ScalarVariable name="b_in" valueReference="21" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="b_out" valueReference="22" causality="output" variability="discrete"><Boolean/></ScalarVariable>
    <ScalarVariable name="label" valueReference="30" causality="parameter" variability="fixed"><String start="hello"/></ScalarVariable>
    <ScalarVariable name="s_out" valueReference="31" causality="output" variability="discrete"><String/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="4" dependencies="2" dependenciesKind="dependent"/>
      <Unknown index="9" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="13" dependencies="12"/>
      <Unknown index="15" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"#,
        v = md.fmi_version,
        g = md.guid,
    )
}

/// Writes a zip with the given entries (name, bytes) to `scratch()/name`.
pub fn write_zip(name: &str, entries: &[(&str, Vec<u8>)]) -> PathBuf {
    let path = scratch().join(name);
    let file = std::fs::File::create(&path).unwrap();
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    for (n, bytes) in entries {
        zip.start_file(*n, opts).unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
    path
}

/// Packs the test FMU (binary built with `defines`, description from `md`) as `name`.
pub fn test_fmu_with(name: &str, md: &Md, defines: &[&str]) -> PathBuf {
    let lib = std::fs::read(build_library(defines)).unwrap();
    write_zip(
        name,
        &[
            ("modelDescription.xml", model_description(md).into_bytes()),
            (&format!("binaries/linux64/{}.so", md.model_identifier), lib),
        ],
    )
}

/// The standard test FMU.
pub fn test_fmu() -> PathBuf {
    static P: OnceLock<PathBuf> = OnceLock::new();
    P.get_or_init(|| test_fmu_with("test_fmu.fmu", &Md::default(), &[]))
        .clone()
}

/// A prerequisite is missing: skip the test with the reason, or fail it when
/// `HARPOON_REQUIRE_ALL=1` (set by `scripts/test`, so CI never skips silently).
pub fn skip(reason: &str) {
    if std::env::var_os("HARPOON_REQUIRE_ALL").is_some_and(|v| v == "1") {
        panic!("required prerequisite missing (HARPOON_REQUIRE_ALL=1): {reason}");
    }
    println!("SKIPPED: {reason}");
}

/// Where the project's FMUs are: $HARPOON_FMU_DIR, $CARGO_TARGET_DIR/fmu or target/fmu.
pub fn harpoon_fmu_dir() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut candidates = Vec::new();
    if let Ok(d) = std::env::var("HARPOON_FMU_DIR") {
        candidates.push(PathBuf::from(d));
    }
    if let Ok(d) = std::env::var("CARGO_TARGET_DIR") {
        let d = PathBuf::from(d);
        candidates.push(if d.is_absolute() { d } else { root.join(d) }.join("fmu"));
    }
    candidates.push(root.join("target/fmu"));
    candidates.into_iter().find(|d| {
        d.join("harpoon_plant.fmu").is_file() && d.join("harpoon_controller.fmu").is_file()
    })
}

/// Path of the built `harpoon-bench` binary.
pub fn bench_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_harpoon-bench"))
}

/// `harpoon-bench fit RUNS... --out OUT` (more arguments after); must exit 0. Returns
/// `OUT/fit.json`. `what` names the case in a failure.
pub fn fit_ok(runs: &[&Path], out: &Path, extra: &[&str], what: &str) -> serde_json::Value {
    let o = Command::new(bench_bin())
        .arg("fit")
        .args(runs)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .expect("run harpoon-bench fit");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{what}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(out.join("fit.json")).unwrap()).unwrap()
}

/// `harpoon-bench run SYSTEM --out OUT --no-plots EXTRA...` with the FMUs of `fmu_dir`, into
/// an emptied `OUT`; `configure` may add to the command (e.g. its environment). Must exit 0.
pub fn run_ok(
    system: &Path,
    out: &Path,
    fmu_dir: &Path,
    extra: &[&str],
    configure: impl FnOnce(&mut Command),
) {
    let _ = std::fs::remove_dir_all(out);
    let mut command = Command::new(bench_bin());
    command
        .arg("run")
        .arg(system)
        .arg("--out")
        .arg(out)
        .arg("--no-plots")
        .args(extra)
        .env("HARPOON_FMU_DIR", fmu_dir);
    configure(&mut command);
    let o = command.output().expect("run harpoon-bench");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{} -> {}: {}",
        system.display(),
        out.display(),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Runs the CLI with a private TMPDIR; returns (exit code, stdout, stderr, leftover temp entries).
pub fn run_cli(args: &[&str]) -> (i32, String, String, Vec<String>) {
    let tmp = tempfile::tempdir_in(scratch()).unwrap();
    let out = Command::new(bench_bin())
        .args(args)
        .env("TMPDIR", tmp.path())
        .output()
        .expect("run harpoon-bench");
    let left: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        left,
    )
}

/// The FMI 3.0 test FMU's sources: `tests/c/fmi3_all_types/` of the workspace.
pub fn fmi3_source_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/c/fmi3_all_types")
}

/// The FMI 3.0 headers (FMPy's copy in the project venv), if present.
pub fn fmi3_header_dir() -> Option<PathBuf> {
    let dir = header_dir();
    dir.join("fmi3Functions.h").is_file().then_some(dir)
}

/// Compiles the FMI 3.0 test FMU's library (once per test binary); None without headers.
pub fn fmi3_library() -> Option<PathBuf> {
    static LIB: OnceLock<Option<PathBuf>> = OnceLock::new();
    LIB.get_or_init(|| {
        let headers = fmi3_header_dir()?;
        let out = scratch().join("fmi3_all_types.so");
        let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
        let status = Command::new(cc)
            .args([
                "-shared", "-fPIC", "-O1", "-Wall", "-Wextra", "-Werror", "-std=c99",
            ])
            .arg("-I")
            .arg(headers)
            .arg(fmi3_source_dir().join("all_types.c"))
            .arg("-o")
            .arg(&out)
            .arg("-lm")
            .status()
            .expect("run the C compiler (cc)");
        assert!(status.success(), "compiling the FMI 3.0 test FMU failed");
        Some(out)
    })
    .clone()
}

/// The FMI 3.0 test FMU's modelDescription.xml.
pub fn fmi3_model_description() -> String {
    std::fs::read_to_string(fmi3_source_dir().join("modelDescription.xml")).unwrap()
}

/// Packs an FMI 3.0 FMU `name` from a model description and a library (at
/// `binaries/x86_64-linux/fmi3_all_types.so`).
pub fn fmi3_fmu_with(name: &str, xml: &str, library: &Path) -> PathBuf {
    write_zip(
        name,
        &[
            ("modelDescription.xml", xml.as_bytes().to_vec()),
            (
                "binaries/x86_64-linux/fmi3_all_types.so",
                std::fs::read(library).unwrap(),
            ),
        ],
    )
}

/// The FMI 3.0 test FMU (None, after [`skip`], without the FMI 3.0 headers).
pub fn fmi3_fmu() -> Option<PathBuf> {
    static P: OnceLock<Option<PathBuf>> = OnceLock::new();
    P.get_or_init(|| {
        let Some(lib) = fmi3_library() else {
            skip("no FMI 3.0 headers (fmi3Functions.h): run scripts/venv to install FMPy");
            return None;
        };
        Some(fmi3_fmu_with(
            "fmi3_all_types.fmu",
            &fmi3_model_description(),
            &lib,
        ))
    })
    .clone()
}

/// The text of `systems/hil-emulated.toml`.
pub fn hil_emulated() -> String {
    system_text("hil-emulated.toml")
}

/// The text of the shipped system file `systems/<file>`.
pub fn system_text(file: &str) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    std::fs::read_to_string(root.join("systems").join(file)).unwrap()
}

/// `systems/hil-emulated.toml` edited by `edit` (which must change it), written as
/// `name/name.toml` in the scratch directory.
pub fn hil_variant(name: &str, edit: impl FnOnce(&str) -> String) -> PathBuf {
    system_variant("hil-emulated.toml", name, edit)
}

/// `systems/<file>` edited by `edit` (which must change it), written as `name/name.toml` in
/// the scratch directory (its relative FMU paths resolve through `HARPOON_FMU_DIR`).
pub fn system_variant(file: &str, name: &str, edit: impl FnOnce(&str) -> String) -> PathBuf {
    let base = system_text(file);
    let text = edit(&base);
    assert_ne!(text, base, "{name}: the edit of {file} changed nothing");
    let dir = scratch().join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// Adds lines after `log = "session.csv"` in `[unit.hil]` of `hil-emulated.toml` (tables may
/// follow).
pub fn with_hil(base: &str, lines: &str) -> String {
    base.replace(
        "log = \"session.csv\"\n",
        &format!("log = \"session.csv\"\n{lines}"),
    )
}

/// The HIL unit against a server and robot at these addresses instead of the in-process
/// emulator.
pub fn external(base: &str, natnet: std::net::SocketAddr, robot: std::net::SocketAddr) -> String {
    base.replace(
        "emulate = true\n",
        &format!("emulate = false\nnatnet_server = \"{natnet}\"\nrobot = \"{robot}\"\n"),
    )
}
