//! modelDescription.xml and documentation/index.html, generated from a model's variable table.
//!
//! The GUID is derived from the content: the SHA-256 of the XML written with an empty GUID,
//! formatted as a UUID. Any change of the table (a name, a start value, a unit, ...) changes the
//! GUID, so an FMU's XML and binary cannot silently disagree (`fmi2Instantiate` checks it).

use crate::logger::LOG_CATEGORIES;
use crate::model::Model;
use crate::variables::{Accessor, Causality, Initial, ModelInfo, UnitDefinition};
use sha2::{Digest, Sha256};
use std::fmt::Write;

/// Escapes text for an XML attribute or element.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            c => out.push(c),
        }
    }
    out
}

/// Formats a Real so that it parses back to the same `f64` (shortest round-trip form;
/// exponent notation for very small or large magnitudes).
pub fn real(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || (1e-4..1e6).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// The model's GUID (computed once).
pub fn guid<M: Model>() -> &'static str {
    let info = M::info();
    info.guid.get_or_init(|| {
        let digest = Sha256::digest(write_model_description(M::new(), info, "").as_bytes());
        let h: String = digest.iter().take(16).map(|b| format!("{b:02x}")).collect();
        format!(
            "{{{}-{}-{}-{}-{}}}",
            &h[0..8],
            &h[8..12],
            &h[12..16],
            &h[16..20],
            &h[20..32]
        )
    })
}

/// The complete modelDescription.xml of `M`.
pub fn model_description<M: Model>() -> String {
    write_model_description(M::new(), M::info(), guid::<M>())
}

/// The start attribute of a variable, read from a freshly created model.
fn start_attribute<M>(accessor: &Accessor<M>, model: &M, name: &str) -> String {
    let missing = format!("variable {name} needs a start value but its getter returned None");
    match accessor {
        Accessor::Real { get, .. } => real(get(model).expect(&missing)),
        Accessor::Integer { get, .. } => get(model).expect(&missing).to_string(),
        Accessor::Boolean { get, .. } => get(model).expect(&missing).to_string(),
        Accessor::String { get, .. } => escape(&get(model).expect(&missing)),
    }
}

fn unit_element(out: &mut String, unit: &UnitDefinition) {
    let _ = write!(out, "    <Unit name=\"{}\">", escape(unit.name));
    let mut base = String::new();
    for (name, e) in UnitDefinition::BASE_UNITS.iter().zip(unit.exponents) {
        if e != 0 {
            let _ = write!(base, " {name}=\"{e}\"");
        }
    }
    let _ = writeln!(out, "<BaseUnit{base}/></Unit>");
}

fn write_model_description<M: Model>(model: M, info: &ModelInfo<M>, guid: &str) -> String {
    let mut x = String::new();
    let id = escape(info.model_identifier);
    let _ = writeln!(x, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(
        x,
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"{id}\" guid=\"{}\" \
         description=\"{}\" version=\"{}\" generationTool=\"harpoon-fmi2 {}\" \
         variableNamingConvention=\"flat\" numberOfEventIndicators=\"0\">",
        escape(guid),
        escape(info.description),
        escape(info.version),
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        x,
        "  <CoSimulation modelIdentifier=\"{id}\" needsExecutionTool=\"false\" \
         canHandleVariableCommunicationStepSize=\"true\" canInterpolateInputs=\"false\" \
         maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"true\" \
         canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" \
         providesDirectionalDerivative=\"false\"/>"
    );
    if !info.units.is_empty() {
        let _ = writeln!(x, "  <UnitDefinitions>");
        for u in info.units {
            unit_element(&mut x, u);
        }
        let _ = writeln!(x, "  </UnitDefinitions>");
    }
    let _ = writeln!(x, "  <LogCategories>");
    for c in LOG_CATEGORIES {
        let _ = writeln!(
            x,
            "    <Category name=\"{}\" description=\"{}\"/>",
            c.name,
            escape(c.description)
        );
    }
    let _ = writeln!(x, "  </LogCategories>");
    let e = info.default_experiment;
    let _ = writeln!(
        x,
        "  <DefaultExperiment startTime=\"{}\" stopTime=\"{}\" stepSize=\"{}\"/>",
        real(e.start_time),
        real(e.stop_time),
        real(e.step_size)
    );
    let _ = writeln!(x, "  <ModelVariables>");
    for (i, v) in info.variables.iter().enumerate() {
        let _ = writeln!(x, "    <!-- index {} -->", i + 1);
        let _ = write!(
            x,
            "    <ScalarVariable name=\"{}\" valueReference=\"{}\" description=\"{}\" \
             causality=\"{}\" variability=\"{}\"",
            escape(v.name),
            v.value_reference,
            escape(v.description),
            v.causality.as_str(),
            v.variability.as_str()
        );
        if let Some(initial) = v.initial {
            let _ = write!(x, " initial=\"{}\"", initial.as_str());
        }
        let _ = write!(x, ">\n      <{}", v.accessor.base_type().as_str());
        if let Some(unit) = v.unit {
            let _ = write!(x, " unit=\"{}\"", escape(unit));
        }
        match v.accessor {
            Accessor::Real { min, max, .. } => {
                if let Some(m) = min {
                    let _ = write!(x, " min=\"{}\"", real(m));
                }
                if let Some(m) = max {
                    let _ = write!(x, " max=\"{}\"", real(m));
                }
            }
            Accessor::Integer { min, max, .. } => {
                if let Some(m) = min {
                    let _ = write!(x, " min=\"{m}\"");
                }
                if let Some(m) = max {
                    let _ = write!(x, " max=\"{m}\"");
                }
            }
            _ => {}
        }
        if v.has_start() {
            let _ = write!(
                x,
                " start=\"{}\"",
                start_attribute(&v.accessor, &model, v.name)
            );
        }
        let _ = writeln!(x, "/>\n    </ScalarVariable>");
    }
    let _ = writeln!(x, "  </ModelVariables>");
    let _ = writeln!(x, "  <ModelStructure>");
    let outputs: Vec<usize> = (0..info.variables.len())
        .filter(|&i| info.variables[i].causality == Causality::Output)
        .collect();
    if !outputs.is_empty() {
        let _ = writeln!(x, "    <Outputs>");
        // Exactly the inputs each output depends on directly (none: through fmi2DoStep only).
        for &i in &outputs {
            let inputs = info.dependencies(info.variables[i].name);
            let dependencies = (0..info.variables.len())
                .filter(|&j| inputs.contains(&info.variables[j].name))
                .map(|j| (j + 1).to_string())
                .collect::<Vec<_>>()
                .join(" ");
            let _ = writeln!(
                x,
                "      <Unknown index=\"{}\" dependencies=\"{dependencies}\"/>",
                i + 1
            );
        }
        let _ = writeln!(x, "    </Outputs>");
    }
    let initial_unknowns: Vec<usize> = (0..info.variables.len())
        .filter(|&i| {
            let v = &info.variables[i];
            (v.causality == Causality::Output
                && matches!(v.initial, Some(Initial::Calculated | Initial::Approx)))
                || v.causality == Causality::CalculatedParameter
        })
        .collect();
    if !initial_unknowns.is_empty() {
        // Dependencies omitted: each may depend on every parameter (FMI 2.0 section 2.2.8).
        let _ = writeln!(x, "    <InitialUnknowns>");
        for i in &initial_unknowns {
            let _ = writeln!(x, "      <Unknown index=\"{}\"/>", i + 1);
        }
        let _ = writeln!(x, "    </InitialUnknowns>");
    }
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}

/// documentation/index.html: the model's description and its variable table.
pub fn documentation<M: Model>() -> String {
    let info = M::info();
    let model = M::new();
    let mut h = String::new();
    let id = escape(info.model_identifier);
    let _ = writeln!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\"><title>{id}</title>\n\
         <style>body{{font-family:sans-serif;max-width:70em;margin:2em auto}}\
         table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:2px 6px;\
         text-align:left}}</style></head>\n<body>\n<h1>{id}</h1>\n<p>{}</p>",
        escape(info.description)
    );
    let _ = writeln!(
        h,
        "<p>FMI 2.0 Co-Simulation, GUID <code>{}</code>, version {}. Variable step size, FMU \
         state get/set and serialization supported; any number of instances per process. A \
         serialized state carries a format version, this GUID, its structural parameters and a \
         CRC-32: bytes changed or of another FMU are refused, and a state restores only into an \
         instance with the same structural parameters (set them first).</p>",
        escape(guid::<M>()),
        escape(info.version)
    );
    h.push_str(info.documentation);
    let _ = writeln!(
        h,
        "<table>\n<tr><th>name</th><th>vr</th><th>type</th><th>causality</th>\
         <th>variability</th><th>start</th><th>unit</th><th>description</th></tr>"
    );
    for v in info.variables {
        let start = if v.has_start() {
            start_attribute(&v.accessor, &model, v.name)
        } else {
            String::new()
        };
        let _ = writeln!(
            h,
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(v.name),
            v.value_reference,
            v.accessor.base_type().as_str(),
            v.causality.as_str(),
            v.variability.as_str(),
            start,
            escape(v.unit.unwrap_or("")),
            escape(v.description)
        );
    }
    let _ = writeln!(h, "</table>\n</body>\n</html>");
    h
}

/// Compares `path` with the generated `expected` text; with `HARPOON_BLESS=1` (re)writes it.
/// Returns a message describing the drift and how to regenerate.
pub fn check_or_bless(path: &std::path::Path, expected: &str) -> Result<(), String> {
    let bless = std::env::var("HARPOON_BLESS").is_ok_and(|v| v == "1");
    let current = std::fs::read_to_string(path).ok();
    if current.as_deref() == Some(expected) {
        return Ok(());
    }
    if bless {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        std::fs::write(path, expected).map_err(|e| format!("{}: {e}", path.display()))?;
        return Ok(());
    }
    Err(format!(
        "{} is {} the variable table. Regenerate it with\n    HARPOON_BLESS=1 cargo test -p \
         harpoon-plant -p harpoon-controller model_description\nand commit the result.",
        path.display(),
        if current.is_some() {
            "out of date with"
        } else {
            "missing; it is generated from"
        }
    ))
}
