//! FMI 3.0 modelDescription.xml and documentation/index.html, generated from the same variable
//! table as FMI 2.0's (same names and value references; `Real` is `Float64`, `Integer` is
//! `Int32`), plus the independent variable `time` FMI 3.0 requires ([`TIME_VALUE_REFERENCE`]).
//!
//! The instantiation token is derived from the content as the FMI 2.0 GUID is: the SHA-256 of
//! the XML written with an empty token, formatted as a UUID in braces
//! (`fmi3InstantiateCoSimulation` checks it, serialized states carry it).

use crate::logger::FMI3_LOG_CATEGORIES;
use crate::model::Model;
use crate::variables::{Accessor, BaseType, Causality, Initial, ModelInfo, Variable};
use crate::xml::{digest_uuid, documentation_page, escape, real, start_attribute, unit_element};
use std::fmt::Write;

/// The value reference of the independent variable `time` (FMI 3.0 requires exactly one
/// independent variable; the FMI 2.0 tables do not list it). `fmi3GetFloat64` reads the
/// communication time from it.
pub const TIME_VALUE_REFERENCE: u32 = 999_999;

/// The model's instantiation token (computed once).
pub fn instantiation_token<M: Model>() -> &'static str {
    let info = M::info();
    info.token
        .get_or_init(|| digest_uuid(&write_model_description(M::new(), info, "")))
}

/// The complete FMI 3.0 modelDescription.xml of `M`.
pub fn model_description<M: Model>() -> String {
    write_model_description(M::new(), M::info(), instantiation_token::<M>())
}

fn variable_element<M>(x: &mut String, v: &Variable<M>, model: &M) {
    let element = v.accessor.base_type().fmi3_name();
    let _ = write!(
        x,
        "    <{element} name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{}\" \
         variability=\"{}\"",
        escape(v.name),
        v.value_reference,
        escape(v.description),
        v.causality.as_str(),
        v.variability.as_str()
    );
    // Inputs carry no `initial`: FMI 3.0's default for them is `exact`, the only value allowed.
    if let Some(initial) = v.initial.filter(|_| v.causality != Causality::Input) {
        let _ = write!(x, " initial=\"{}\"", initial.as_str());
    }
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
    // FMI 3.0's rule is FMI 2.0's: a start value for initial exact or approx, and for inputs.
    let start = v
        .has_start()
        .then(|| start_attribute(&v.accessor, model, v.name));
    match (v.accessor.base_type(), start) {
        // A String's start value is a child element in FMI 3.0.
        (BaseType::String, Some(start)) => {
            let _ = writeln!(x, ">\n      <Start value=\"{start}\"/>\n    </{element}>");
        }
        (_, Some(start)) => {
            let _ = writeln!(x, " start=\"{start}\"/>");
        }
        (_, None) => {
            let _ = writeln!(x, "/>");
        }
    }
}

fn write_model_description<M: Model>(model: M, info: &ModelInfo<M>, token: &str) -> String {
    let mut x = String::new();
    let id = escape(info.model_identifier);
    let _ = writeln!(x, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(
        x,
        "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"{id}\" instantiationToken=\"{}\" \
         description=\"{}\" version=\"{}\" generationTool=\"harpoon-fmi {}\" \
         variableNamingConvention=\"flat\">",
        escape(token),
        escape(info.description),
        escape(info.version),
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        x,
        "  <CoSimulation modelIdentifier=\"{id}\" needsExecutionTool=\"false\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUState=\"true\" \
         canSerializeFMUState=\"true\" providesDirectionalDerivatives=\"false\" \
         providesAdjointDerivatives=\"false\" providesPerElementDependencies=\"false\" \
         canHandleVariableCommunicationStepSize=\"true\" maxOutputDerivativeOrder=\"0\" \
         providesIntermediateUpdate=\"false\" mightReturnEarlyFromDoStep=\"false\" \
         canReturnEarlyAfterIntermediateUpdate=\"false\" hasEventMode=\"false\" \
         providesEvaluateDiscreteStates=\"false\"/>"
    );
    if !info.units.is_empty() {
        let _ = writeln!(x, "  <UnitDefinitions>");
        for u in info.units {
            unit_element(&mut x, u);
        }
        let _ = writeln!(x, "  </UnitDefinitions>");
    }
    let _ = writeln!(x, "  <LogCategories>");
    for c in FMI3_LOG_CATEGORIES {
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
    let time_unit = if info.units.iter().any(|u| u.name == "s") {
        " unit=\"s\""
    } else {
        ""
    };
    let _ = writeln!(
        x,
        "    <Float64 name=\"time\" valueReference=\"{TIME_VALUE_REFERENCE}\" \
         description=\"Simulation time\" causality=\"independent\" \
         variability=\"continuous\"{time_unit}/>"
    );
    for v in info.variables {
        variable_element(&mut x, v, &model);
    }
    let _ = writeln!(x, "  </ModelVariables>");
    let _ = writeln!(x, "  <ModelStructure>");
    // Exactly the inputs each output depends on directly (none: through fmi3DoStep only).
    for v in info
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Output)
    {
        let inputs = info.dependencies(v.name);
        let dependencies = info
            .variables
            .iter()
            .filter(|u| inputs.contains(&u.name))
            .map(|u| u.value_reference.to_string())
            .collect::<Vec<_>>()
            .join(" ");
        let _ = writeln!(
            x,
            "    <Output valueReference=\"{}\" dependencies=\"{dependencies}\"/>",
            v.value_reference
        );
    }
    // Dependencies omitted: each may depend on every parameter and input (FMI 3.0 section
    // 2.4.8).
    for v in info.variables.iter().filter(|v| {
        (v.causality == Causality::Output
            && matches!(v.initial, Some(Initial::Calculated | Initial::Approx)))
            || v.causality == Causality::CalculatedParameter
    }) {
        let _ = writeln!(
            x,
            "    <InitialUnknown valueReference=\"{}\"/>",
            v.value_reference
        );
    }
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}

/// documentation/index.html of the FMI 3.0 FMU: as FMI 2.0's, with the FMI 3.0 types and the
/// instantiation token.
pub fn documentation<M: Model>() -> String {
    let intro = format!(
        "<p>FMI 3.0 Co-Simulation, instantiation token <code>{}</code>, version {}. Variable \
         step size, FMU state get/set and serialization supported; any number of instances per \
         process; no event mode, no early return, no intermediate update. A serialized state \
         carries a format version, this token, its structural parameters and a CRC-32: bytes \
         changed or of another FMU are refused, and a state restores only into an instance with \
         the same structural parameters (set them first). Where the text below names FMI 2.0 \
         functions, the FMI 3.0 ones behave the same: <code>fmi3DoStep</code> for \
         <code>fmi2DoStep</code>, <code>fmi3GetFloat64</code>/<code>fmi3SetFloat64</code> for \
         <code>fmi2GetReal</code>/<code>fmi2SetReal</code>, \
         <code>fmi3EnterInitializationMode</code> for <code>fmi2SetupExperiment</code> with \
         <code>fmi2EnterInitializationMode</code>.</p>",
        escape(instantiation_token::<M>()),
        escape(M::info().version)
    );
    documentation_page::<M>(&intro, BaseType::fmi3_name)
}
