//! FMI 2.0 modelDescription.xml and documentation/index.html, generated from a model's variable
//! table.
//!
//! The GUID is derived from the content: the SHA-256 of the XML written with an empty GUID,
//! formatted as a UUID. Any change of the table (a name, a start value, a unit, ...) changes the
//! GUID, so an FMU's XML and binary cannot silently disagree (`fmi2Instantiate` checks it).

use crate::logger::LOG_CATEGORIES;
use crate::model::Model;
use crate::variables::BaseType;
use crate::variables::{Accessor, Causality, Initial, ModelInfo};
use crate::xml::{digest_uuid, documentation_page, escape, real, start_attribute, unit_element};
use std::fmt::Write;

/// The model's GUID (computed once).
pub fn guid<M: Model>() -> &'static str {
    let info = M::info();
    info.guid
        .get_or_init(|| digest_uuid(&write_model_description(M::new(), info, "")))
}

/// The complete modelDescription.xml of `M`.
pub fn model_description<M: Model>() -> String {
    write_model_description(M::new(), M::info(), guid::<M>())
}

fn write_model_description<M: Model>(model: M, info: &ModelInfo<M>, guid: &str) -> String {
    let mut x = String::new();
    let id = escape(info.model_identifier);
    let _ = writeln!(x, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(
        x,
        // "harpoon-fmi2", the exporter's name before it served FMI 3.0 too: the text is hashed
        // into the GUID, which stays as it was.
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

/// documentation/index.html: the model's description and its variable table (FMI 2.0 types).
pub fn documentation<M: Model>() -> String {
    let intro = format!(
        "<p>FMI 2.0 Co-Simulation, GUID <code>{}</code>, version {}. Variable step size, FMU \
         state get/set and serialization supported; any number of instances per process. A \
         serialized state carries a format version, this GUID, its structural parameters and a \
         CRC-32: bytes changed or of another FMU are refused, and a state restores only into an \
         instance with the same structural parameters (set them first).</p>",
        escape(guid::<M>()),
        escape(M::info().version)
    );
    documentation_page::<M>(&intro, BaseType::as_str)
}
