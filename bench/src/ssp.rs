//! SSP 1.0 (System Structure and Parameterization): a system file as an `.ssp` archive and back.
//!
//! [`export`] writes `SystemStructure.ssd` and every unit's FMU under `resources/`: one
//! `ssd:Component` per unit with the connectors its connections and records use, its start
//! values as an inline parameter set (`ssd:ParameterBindings`), the connections, and the
//! `DefaultExperiment` with two annotations: `com.opensimulationplatform` (the fixed step, which
//! libcosim reads) and [`ANNOTATION`] (the bench's algorithm, unit order, summary, records and
//! plots, so that `harpoon-bench run FILE.ssp` runs what the system file ran). The prefixes are
//! the standard's (`ssd`, `ssc`, `ssv`, and `osp` declared at the root): libcosim's reader
//! matches them literally and takes any attribute of `osp:Algorithm` for an algorithm.
//!
//! [`import`] reads such an archive (or any flat SSP 1.0 system of FMU components: inline or
//! `.ssv` parameter sets, no nested systems, transformations or system-level connectors) into a
//! [`SystemFile`] whose FMU paths point into a private temporary directory.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use tempfile::TempDir;

use crate::error::{Error, Result};
use crate::fmi2::model_description::{Causality, ModelDescription, VariableType};
use crate::master::Algorithm;
use crate::system::{
    import_fmus, parse_connection, split_qualified, PlotSpec, SystemFile, UnitSpec,
};

/// SSP 1.0 namespaces.
const SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
const SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
const SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
/// The bench's annotation type and namespace.
pub const ANNOTATION: &str = "org.harpoon.bench";
const HARPOON_NS: &str = "https://harpoon.invalid/ssp/bench/1";
const OSP_NS: &str = "http://opensimulationplatform.com/SSP/OSPAnnotations";

/// Escapes text for an XML attribute.
fn attr(s: &str) -> String {
    s.chars()
        .fold(String::with_capacity(s.len()), |mut out, c| {
            match c {
                '&' => out.push_str("&amp;"),
                '<' => out.push_str("&lt;"),
                '"' => out.push_str("&quot;"),
                '\n' => out.push_str("&#10;"),
                c => out.push(c),
            }
            out
        })
}

/// The SSP connector kind of an FMU variable, if it can be a connector.
fn connector_kind(causality: Causality) -> Option<&'static str> {
    match causality {
        Causality::Input => Some("input"),
        Causality::Output => Some("output"),
        Causality::Parameter => Some("parameter"),
        Causality::CalculatedParameter => Some("calculatedParameter"),
        _ => None,
    }
}

/// `ssc:Real`, ... (`ssv:Real`, ... with `prefix = "ssv"`).
fn type_element(kind: VariableType, prefix: &str) -> String {
    let name = match kind.access_type() {
        VariableType::Real => "Real",
        VariableType::Integer => "Integer",
        VariableType::Boolean => "Boolean",
        _ => "String",
    };
    format!("{prefix}:{name}")
}

/// A start value as the text of an `ssv:*` `value` attribute, typed by the variable.
fn parameter_value(
    unit: &str,
    md: &ModelDescription,
    name: &str,
    v: &toml::Value,
) -> Result<(VariableType, String)> {
    let var = md
        .model_variables
        .iter()
        .find(|x| x.name == name)
        .ok_or_else(|| Error::UnknownVariable {
            unit: unit.into(),
            variable: name.into(),
            hint: String::new(),
        })?;
    let kind = var.kind().access_type();
    let text = match (kind, v.clone()) {
        (VariableType::Real, toml::Value::Float(x)) => Some(format!("{x:?}")),
        (VariableType::Real, toml::Value::Integer(i)) => Some(format!("{:?}", i as f64)),
        (VariableType::Integer, toml::Value::Integer(i)) if i32::try_from(i).is_ok() => {
            Some(i.to_string())
        }
        (VariableType::Boolean, toml::Value::Boolean(b)) => Some(b.to_string()),
        (VariableType::Boolean, toml::Value::Integer(i @ (0 | 1))) => Some((i == 1).to_string()),
        (VariableType::String, toml::Value::String(s)) => Some(s),
        _ => None,
    };
    let text = text.ok_or_else(|| Error::BadValue {
        unit: unit.into(),
        variable: name.into(),
        value: v.to_string(),
        kind: var.kind().name().into(),
    })?;
    Ok((kind, text))
}

/// The `SystemStructure.ssd` of a system whose units' FMUs are `fmus` (file order), each
/// stored as `resources/{names[i]}`.
pub fn system_structure(
    name: &str,
    file: &SystemFile,
    fmus: &[&ModelDescription],
    names: &[String],
) -> Result<String> {
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<ssd:SystemStructureDescription xmlns:ssd="{SSD}" xmlns:ssc="{SSC}" xmlns:ssv="{SSV}" xmlns:osp="{OSP_NS}" version="1.0" name="{}" generationTool="harpoon-bench {}">"#,
        attr(name),
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(x, r#"  <ssd:System name="{}">"#, attr(name));
    let _ = writeln!(x, "    <ssd:Elements>");
    let connections: Vec<_> = file
        .connections
        .iter()
        .filter_map(|c| parse_connection(c))
        .collect();
    for (i, (spec, md)) in file.units.iter().zip(fmus).enumerate() {
        let _ = writeln!(
            x,
            r#"      <ssd:Component name="{}" type="application/x-fmu-sharedlibrary" source="resources/{}">"#,
            attr(&spec.name),
            attr(&names[i])
        );
        // Connectors: the variables connections and records use, in model-description order.
        let used = |v: &str| {
            connections.iter().any(|c| {
                c.from == (spec.name.clone(), v.into()) || c.to == (spec.name.clone(), v.into())
            }) || file.record.iter().any(|r| {
                split_qualified(r).is_some_and(|(u, n)| u == spec.name && (n == v || n == "*"))
            })
        };
        let connectors: Vec<_> = md
            .model_variables
            .iter()
            .filter(|v| used(&v.name))
            .filter_map(|v| connector_kind(v.causality).map(|k| (v, k)))
            .collect();
        if !connectors.is_empty() {
            let _ = writeln!(x, "        <ssd:Connectors>");
            for (v, kind) in connectors {
                let _ = writeln!(
                    x,
                    r#"          <ssd:Connector name="{}" kind="{kind}"><{}/></ssd:Connector>"#,
                    attr(&v.name),
                    type_element(v.kind(), "ssc")
                );
            }
            let _ = writeln!(x, "        </ssd:Connectors>");
        }
        if !spec.start.is_empty() {
            let _ = writeln!(x, "        <ssd:ParameterBindings>");
            let _ = writeln!(x, "          <ssd:ParameterBinding>");
            let _ = writeln!(x, "            <ssd:ParameterValues>");
            let _ = writeln!(
                x,
                r#"              <ssv:ParameterSet version="1.0" name="start">"#
            );
            let _ = writeln!(x, "                <ssv:Parameters>");
            for (name, v) in &spec.start {
                let (kind, text) = parameter_value(&spec.name, md, name, v)?;
                let _ = writeln!(
                    x,
                    r#"                  <ssv:Parameter name="{}"><{} value="{}"/></ssv:Parameter>"#,
                    attr(name),
                    type_element(kind, "ssv"),
                    attr(&text)
                );
            }
            let _ = writeln!(x, "                </ssv:Parameters>");
            let _ = writeln!(x, "              </ssv:ParameterSet>");
            let _ = writeln!(x, "            </ssd:ParameterValues>");
            let _ = writeln!(x, "          </ssd:ParameterBinding>");
            let _ = writeln!(x, "        </ssd:ParameterBindings>");
        }
        let _ = writeln!(x, "      </ssd:Component>");
    }
    let _ = writeln!(x, "    </ssd:Elements>");
    if !connections.is_empty() {
        let _ = writeln!(x, "    <ssd:Connections>");
        for c in &connections {
            let _ = writeln!(
                x,
                r#"      <ssd:Connection startElement="{}" startConnector="{}" endElement="{}" endConnector="{}"/>"#,
                attr(&c.from.0),
                attr(&c.from.1),
                attr(&c.to.0),
                attr(&c.to.1)
            );
        }
        let _ = writeln!(x, "    </ssd:Connections>");
    }
    let _ = writeln!(x, "  </ssd:System>");
    let _ = writeln!(
        x,
        r#"  <ssd:DefaultExperiment startTime="{:?}" stopTime="{:?}">"#,
        file.start_time, file.stop_time
    );
    let _ = writeln!(x, "    <ssd:Annotations>");
    let _ = writeln!(
        x,
        r#"      <ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{:?}"/></osp:Algorithm></ssc:Annotation>"#,
        file.step_size
    );
    let _ = writeln!(x, r#"      <ssc:Annotation type="{ANNOTATION}">"#);
    let order = if file.order.is_empty() {
        file.units.iter().map(|u| u.name.clone()).collect()
    } else {
        file.order.clone()
    };
    let _ = writeln!(
        x,
        r#"        <bench:Experiment xmlns:bench="{HARPOON_NS}" stepSize="{:?}" algorithm="{}" order="{}" rollback="{}"{}>"#,
        file.step_size,
        file.algorithm.name(),
        attr(&order.join(" ")),
        file.rollback,
        file.summary
            .as_ref()
            .map(|s| format!(
                r#" summary="{}" flipPlant="{}" flipController="{}""#,
                attr(s),
                attr(&file.flip.plant),
                attr(&file.flip.controller)
            ))
            .unwrap_or_default()
    );
    for r in &file.record {
        let _ = writeln!(x, r#"          <bench:Record variable="{}"/>"#, attr(r));
    }
    for p in &file.plots {
        let _ = writeln!(
            x,
            r#"          <bench:Plot name="{}" degrees="{}" unwrap="{}">"#,
            attr(&p.name),
            p.degrees,
            p.unwrap
        );
        for v in &p.variables {
            let _ = writeln!(x, r#"            <bench:Variable name="{}"/>"#, attr(v));
        }
        let _ = writeln!(x, "          </bench:Plot>");
    }
    let _ = writeln!(x, "        </bench:Experiment>");
    let _ = writeln!(x, "      </ssc:Annotation>");
    let _ = writeln!(x, "    </ssd:Annotations>");
    let _ = writeln!(x, "  </ssd:DefaultExperiment>");
    let _ = writeln!(x, "</ssd:SystemStructureDescription>");
    Ok(x)
}

/// Writes the system file at `path` as the SSP archive `out` (written to a temporary file
/// beside it, then renamed: no partial archive is left on failure).
pub fn export(path: &Path, out: &Path) -> Result<()> {
    let file = SystemFile::read(path)?;
    if let Some(u) = file.units.iter().find(|u| u.kind.as_deref() == Some("hil")) {
        return Err(Error::SystemFile {
            path: path.to_path_buf(),
            detail: format!(
                "unit '{}' is kind = \"hil\": an SSP holds FMUs; export a system whose units \
                 are all FMUs",
                u.name
            ),
        });
    }
    let fmus = import_fmus(path, &file)?;
    // One resource per distinct FMU file; a name taken twice gets the unit's name in front.
    let mut names: Vec<String> = Vec::new();
    for (spec, fmu) in file.units.iter().zip(&fmus) {
        let base = fmu
            .path()
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| format!("{}.fmu", spec.name));
        let same_file = fmus
            .iter()
            .zip(&names)
            .find(|(other, _)| other.path() == fmu.path())
            .map(|(_, n)| n.clone());
        names.push(match same_file {
            Some(n) => n,
            None if names.contains(&base) => format!("{}-{base}", spec.name),
            None => base,
        });
    }
    let mds: Vec<&ModelDescription> = fmus
        .iter()
        .zip(&file.units)
        .map(|(f, spec)| {
            f.fmi2().map(|f| f.model_description()).ok_or_else(|| Error::UnitUnavailable {
                unit: spec.name.clone(),
                detail: format!(
                    "{} is an FMI 3.0 FMU; SSP export writes systems of FMI 2.0 FMUs only (run the system file itself)",
                    f.path().display()
                ),
            })
        })
        .collect::<Result<_>>()?;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "system".into());
    let ssd = system_structure(&stem, &file, &mds, &names)?;
    let dir = out.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(d) = dir {
        std::fs::create_dir_all(d).map_err(|e| Error::output(d, e))?;
    }
    let tmp = tempfile::NamedTempFile::new_in(dir.unwrap_or(Path::new(".")))
        .map_err(|e| Error::output(out, e))?;
    {
        let mut zip = zip::ZipWriter::new(tmp.as_file());
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        let io = |e: std::io::Error| Error::output(out, e);
        let zerr = |e: zip::result::ZipError| Error::output(out, std::io::Error::other(e));
        zip.start_file("SystemStructure.ssd", options)
            .map_err(zerr)?;
        zip.write_all(ssd.as_bytes()).map_err(io)?;
        let mut written = std::collections::HashSet::new();
        for (fmu, name) in fmus.iter().zip(&names) {
            if !written.insert(name.clone()) {
                continue;
            }
            let bytes = std::fs::read(fmu.path()).map_err(|e| Error::io(fmu.path(), e))?;
            // FMUs are zip archives already: store them.
            let stored = zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Stored);
            zip.start_file(format!("resources/{name}"), stored)
                .map_err(zerr)?;
            zip.write_all(&bytes).map_err(io)?;
        }
        zip.finish().map_err(zerr)?;
    }
    tmp.persist(out).map_err(|e| Error::output(out, e.error))?;
    Ok(())
}

/// An SSP archive read back: the system and the directory its FMUs were unpacked into (deleted
/// on drop; keep it while the system runs).
#[derive(Debug)]
pub struct ImportedSsp {
    /// The system, FMU paths absolute into `dir`.
    pub file: SystemFile,
    /// The SSD's path inside `dir`.
    pub ssd: PathBuf,
    dir: TempDir,
}

impl ImportedSsp {
    /// The directory the archive was unpacked into.
    pub fn dir(&self) -> &Path {
        self.dir.path()
    }
}

/// Reads an `.ssp` archive (module docs: what is supported).
pub fn import(ssp: &Path) -> Result<ImportedSsp> {
    let dir = crate::fmi2::archive::extract_archive(ssp, "harpoon-bench-ssp-")?;
    let ssd = dir.path().join("SystemStructure.ssd");
    let bad = |detail: String| Error::SystemFile {
        path: ssp.to_path_buf(),
        detail,
    };
    let text = std::fs::read_to_string(&ssd).map_err(|e| {
        bad(format!(
            "no readable SystemStructure.ssd at the archive's root ({e}); is this an SSP \
             archive?"
        ))
    })?;
    let file = parse_ssd(&text, dir.path(), &bad)?;
    Ok(ImportedSsp { file, ssd, dir })
}

fn is(node: &roxmltree::Node, ns: &str, name: &str) -> bool {
    node.is_element() && node.tag_name().name() == name && node.tag_name().namespace() == Some(ns)
}

fn child<'a, 'i>(
    node: &roxmltree::Node<'a, 'i>,
    ns: &str,
    name: &str,
) -> Option<roxmltree::Node<'a, 'i>> {
    node.children().find(|c| is(c, ns, name))
}

fn children<'a, 'i: 'a>(
    node: roxmltree::Node<'a, 'i>,
    ns: &'a str,
    name: &'a str,
) -> impl Iterator<Item = roxmltree::Node<'a, 'i>> + 'a {
    node.children().filter(move |c| is(c, ns, name))
}

/// An `ssv:ParameterSet`'s values, as TOML start values.
fn parameter_set(
    set: &roxmltree::Node,
    bad: &dyn Fn(String) -> Error,
) -> Result<Vec<(String, toml::Value)>> {
    let mut out = Vec::new();
    let Some(params) = child(set, SSV, "Parameters") else {
        return Ok(out);
    };
    for p in children(params, SSV, "Parameter") {
        let name = p
            .attribute("name")
            .ok_or_else(|| bad("an ssv:Parameter has no name".into()))?;
        let typed = p
            .children()
            .find(|c| c.is_element())
            .ok_or_else(|| bad(format!("parameter '{name}' has no value element")))?;
        let value = typed.attribute("value");
        let parsed = match (typed.tag_name().name(), value) {
            ("Real", Some(v)) => v.trim().parse::<f64>().ok().map(toml::Value::Float),
            ("Integer", Some(v)) => v.trim().parse::<i64>().ok().map(toml::Value::Integer),
            ("Boolean", Some(v)) => match v.trim() {
                "true" | "1" => Some(toml::Value::Boolean(true)),
                "false" | "0" => Some(toml::Value::Boolean(false)),
                _ => None,
            },
            ("String", Some(v)) => Some(toml::Value::String(v.to_string())),
            (other, _) => {
                return Err(bad(format!(
                    "parameter '{name}': ssv:{other} values are not supported (Real, Integer, \
                     Boolean, String)"
                )))
            }
        };
        let parsed = parsed.ok_or_else(|| {
            bad(format!(
                "parameter '{name}': value '{}' is not a valid {}",
                value.unwrap_or(""),
                typed.tag_name().name()
            ))
        })?;
        out.push((name.to_string(), parsed));
    }
    Ok(out)
}

/// A path inside the archive from an SSD `source` attribute (relative; `./` allowed).
fn resource(dir: &Path, source: &str, bad: &dyn Fn(String) -> Error) -> Result<PathBuf> {
    let rel = source.strip_prefix("./").unwrap_or(source);
    if rel.contains("://") || rel.starts_with("file:") {
        return Err(bad(format!(
            "source '{source}': only paths inside the archive are supported"
        )));
    }
    let safe = crate::fmi2::archive::safe_relative_path(rel)
        .ok_or_else(|| bad(format!("source '{source}' leaves the archive")))?;
    let p = dir.join(safe);
    if !p.is_file() {
        return Err(bad(format!("source '{source}' is not in the archive")));
    }
    Ok(p)
}

/// Parses an SSD into a system file whose FMU sources are resolved inside `dir`.
fn parse_ssd(text: &str, dir: &Path, bad: &dyn Fn(String) -> Error) -> Result<SystemFile> {
    let doc = roxmltree::Document::parse(text)
        .map_err(|e| bad(format!("SystemStructure.ssd is not well-formed XML: {e}")))?;
    let root = doc.root_element();
    if !is(&root, SSD, "SystemStructureDescription") {
        return Err(bad(format!(
            "the root element is {:?}, not ssd:SystemStructureDescription (SSP 1.0)",
            root.tag_name().name()
        )));
    }
    let system = child(&root, SSD, "System").ok_or_else(|| bad("ssd:System is missing".into()))?;
    if child(&system, SSD, "Connectors").is_some() {
        log::warn!("the SSP system's own connectors are ignored (a flat system is run)");
    }
    let mut units = Vec::new();
    if let Some(elements) = child(&system, SSD, "Elements") {
        for e in elements.children().filter(|c| c.is_element()) {
            if !is(&e, SSD, "Component") {
                return Err(bad(format!(
                    "element ssd:{} is not supported: a flat system of FMU components is",
                    e.tag_name().name()
                )));
            }
            let name = e
                .attribute("name")
                .ok_or_else(|| bad("a component has no name".into()))?;
            if let Some(t) = e.attribute("type") {
                if t != "application/x-fmu-sharedlibrary" {
                    return Err(bad(format!(
                        "component '{name}': type '{t}' is not supported (FMUs only)"
                    )));
                }
            }
            let source = e
                .attribute("source")
                .ok_or_else(|| bad(format!("component '{name}' has no source")))?;
            let fmu = resource(dir, source, bad)?;
            let mut start = std::collections::BTreeMap::new();
            if let Some(bindings) = child(&e, SSD, "ParameterBindings") {
                for b in children(bindings, SSD, "ParameterBinding") {
                    if b.attribute("prefix").is_some_and(|p| !p.is_empty()) {
                        return Err(bad(format!(
                            "component '{name}': parameter binding prefixes are not supported"
                        )));
                    }
                    if child(&b, SSD, "ParameterMapping").is_some() {
                        return Err(bad(format!(
                            "component '{name}': parameter mappings are not supported"
                        )));
                    }
                    let values = if let Some(src) = b.attribute("source") {
                        let path = resource(dir, src, bad)?;
                        let ssv = std::fs::read_to_string(&path)
                            .map_err(|e| bad(format!("{src}: {e}")))?;
                        let d = roxmltree::Document::parse(&ssv)
                            .map_err(|e| bad(format!("{src} is not well-formed XML: {e}")))?;
                        let set = d.root_element();
                        if !is(&set, SSV, "ParameterSet") {
                            return Err(bad(format!("{src}: the root is not ssv:ParameterSet")));
                        }
                        parameter_set(&set, bad)?
                    } else {
                        let mut all = Vec::new();
                        if let Some(values) = child(&b, SSD, "ParameterValues") {
                            for set in children(values, SSV, "ParameterSet") {
                                all.extend(parameter_set(&set, bad)?);
                            }
                        }
                        all
                    };
                    start.extend(values);
                }
            }
            units.push(UnitSpec {
                name: name.to_string(),
                fmu: Some(fmu.to_string_lossy().into_owned()),
                kind: None,
                hil: None,
                start,
                logging: false,
            });
        }
    }
    let mut connections = Vec::new();
    if let Some(cs) = child(&system, SSD, "Connections") {
        for c in children(cs, SSD, "Connection") {
            let get = |a: &str| c.attribute(a);
            let (Some(se), Some(sc), Some(ee), Some(ec)) = (
                get("startElement"),
                get("startConnector"),
                get("endElement"),
                get("endConnector"),
            ) else {
                return Err(bad(format!(
                    "a connection to or from the system's own connectors ({} -> {}) is not \
                     supported: connect components",
                    get("startConnector").unwrap_or("?"),
                    get("endConnector").unwrap_or("?")
                )));
            };
            if c.children()
                .any(|t| t.is_element() && t.tag_name().name().ends_with("Transformation"))
            {
                return Err(bad(format!(
                    "connection {se}.{sc} -> {ee}.{ec}: transformations are not supported"
                )));
            }
            connections.push(format!("{se}.{sc} -> {ee}.{ec}"));
        }
    }
    let experiment = child(&root, SSD, "DefaultExperiment");
    let time = |a: &str| -> Result<Option<f64>> {
        experiment
            .and_then(|e| e.attribute(a))
            .map(|v| {
                v.trim()
                    .parse::<f64>()
                    .map_err(|_| bad(format!("DefaultExperiment {a} = '{v}' is not a number")))
            })
            .transpose()
    };
    let start_time = time("startTime")?.unwrap_or(0.0);
    let stop_time = time("stopTime")?.ok_or_else(|| {
        bad("DefaultExperiment has no stopTime: the bench needs one to run the system".into())
    })?;
    let annotations: Vec<roxmltree::Node> = experiment
        .and_then(|e| child(&e, SSD, "Annotations"))
        .map(|a| children(a, SSC, "Annotation").collect())
        .unwrap_or_default();
    let ours = annotations
        .iter()
        .find(|a| a.attribute("type") == Some(ANNOTATION))
        .and_then(|a| {
            a.children()
                .find(|c| c.is_element() && c.tag_name().name() == "Experiment")
        });
    let osp_step = annotations
        .iter()
        .filter(|a| a.attribute("type") == Some("com.opensimulationplatform"))
        .flat_map(|a| a.descendants())
        .find(|n| n.is_element() && n.tag_name().name() == "FixedStepAlgorithm")
        .and_then(|n| n.attribute("baseStepSize"))
        .and_then(|v| v.trim().parse::<f64>().ok());
    let step_size = ours
        .and_then(|e| e.attribute("stepSize"))
        .and_then(|v| v.trim().parse::<f64>().ok())
        .or(osp_step)
        .ok_or_else(|| {
            bad(format!(
                "no step size: the DefaultExperiment carries neither the {ANNOTATION} nor the \
                 com.opensimulationplatform annotation (osp:FixedStepAlgorithm baseStepSize)"
            ))
        })?;
    let algorithm = match ours.and_then(|e| e.attribute("algorithm")) {
        None => Algorithm::default(),
        Some(name) => toml::Value::String(name.into())
            .try_into::<Algorithm>()
            .map_err(|_| {
                bad(format!(
                    "{ANNOTATION} algorithm '{name}' is unknown (feedthrough, parallel, \
                     gauss-seidel)"
                ))
            })?,
    };
    let order = ours
        .and_then(|e| e.attribute("order"))
        .map(|o| o.split_whitespace().map(str::to_string).collect())
        .unwrap_or_default();
    let flag = |a: &str| ours.and_then(|e| e.attribute(a)) == Some("true");
    let record = ours
        .map(|e| {
            e.children()
                .filter(|c| c.is_element() && c.tag_name().name() == "Record")
                .filter_map(|c| c.attribute("variable").map(str::to_string))
                .collect()
        })
        .unwrap_or_default();
    let plots = ours
        .map(|e| {
            e.children()
                .filter(|c| c.is_element() && c.tag_name().name() == "Plot")
                .map(|p| PlotSpec {
                    name: p.attribute("name").unwrap_or("plot").to_string(),
                    degrees: p.attribute("degrees") == Some("true"),
                    unwrap: p.attribute("unwrap") == Some("true"),
                    variables: p
                        .children()
                        .filter(|c| c.is_element() && c.tag_name().name() == "Variable")
                        .filter_map(|c| c.attribute("name").map(str::to_string))
                        .collect(),
                })
                .collect()
        })
        .unwrap_or_default();
    let file = SystemFile {
        start_time,
        stop_time,
        step_size,
        algorithm,
        order,
        rollback: flag("rollback"),
        summary: ours
            .and_then(|e| e.attribute("summary"))
            .map(str::to_string),
        flip: {
            let d = crate::system::FlipUnits::default();
            let a = |k: &str| ours.and_then(|e| e.attribute(k)).map(str::to_string);
            crate::system::FlipUnits {
                plant: a("flipPlant").unwrap_or(d.plant),
                controller: a("flipController").unwrap_or(d.controller),
            }
        },
        record,
        connections,
        units,
        plots,
        sweep: None,
    };
    file.check(&dir.join("SystemStructure.ssd"))?;
    Ok(file)
}
