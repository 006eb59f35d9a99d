//! A lenient reader of FMI 3.0 `modelDescription.xml`, the 2.0 reader's counterpart: unknown
//! elements and attributes are ignored; the attributes FMI 3.0 defines for the elements the
//! bench uses are kept. Every variable type (Float32 ... UInt64, Boolean, String, Binary,
//! Enumeration, Clock), arrays (`<Dimension start=..>` or `valueReference=..` of a structural
//! parameter) with their start values, causality, variability and initial with the FMI 3.0
//! defaults, the `<CoSimulation>` capabilities, units and type definitions as far as the units of
//! variables go, and `ModelStructure` with dependencies. A bad value of a known attribute is an
//! error naming the line, element, variable, attribute and value.

use std::collections::HashMap;

use roxmltree::{Document, Node};

use crate::error::{Error, Result};
pub use crate::fmi2::model_description::{DefaultExperiment, LogCategory, Unit};
pub use crate::unit::VariableType;
pub use harpoon_fmi3_abi::{Causality, Initial, Variability};

/// The root `fmiModelDescription` element of an FMI 3.0 model description.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModelDescription {
    /// `fmiVersion` ("3.0..." after parsing).
    pub fmi_version: String,
    /// `modelName`.
    pub model_name: String,
    /// `instantiationToken` (FMI 2.0's GUID).
    pub instantiation_token: String,
    /// `description`.
    pub description: Option<String>,
    /// `author`.
    pub author: Option<String>,
    /// `version`.
    pub version: Option<String>,
    /// `copyright`.
    pub copyright: Option<String>,
    /// `license`.
    pub license: Option<String>,
    /// `generationTool`.
    pub generation_tool: Option<String>,
    /// `generationDateAndTime`.
    pub generation_date_and_time: Option<String>,
    /// `variableNamingConvention` ("flat" by default).
    pub variable_naming_convention: String,
    /// The `CoSimulation` element (None: no Co-Simulation interface).
    pub co_simulation: Option<CoSimulation>,
    /// `modelIdentifier` of `ModelExchange`, if any.
    pub model_exchange_identifier: Option<String>,
    /// `modelIdentifier` of `ScheduledExecution`, if any.
    pub scheduled_execution_identifier: Option<String>,
    /// `UnitDefinitions`.
    pub units: Vec<Unit>,
    /// `TypeDefinitions` (`Float64Type`, `EnumerationType`, ...).
    pub type_definitions: Vec<TypeDefinition>,
    /// `LogCategories`.
    pub log_categories: Vec<LogCategory>,
    /// `DefaultExperiment`.
    pub default_experiment: Option<DefaultExperiment>,
    /// `ModelVariables`, in file order.
    pub model_variables: Vec<Variable>,
    /// `ModelStructure`.
    pub model_structure: ModelStructure,
}

/// The `CoSimulation` element.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CoSimulation {
    /// `modelIdentifier`: the shared library's base name.
    pub model_identifier: String,
    /// `needsExecutionTool`.
    pub needs_execution_tool: bool,
    /// `canBeInstantiatedOnlyOncePerProcess`.
    pub can_be_instantiated_only_once_per_process: bool,
    /// `canGetAndSetFMUState`.
    pub can_get_and_set_fmu_state: bool,
    /// `canSerializeFMUState`.
    pub can_serialize_fmu_state: bool,
    /// `providesDirectionalDerivatives`.
    pub provides_directional_derivatives: bool,
    /// `providesAdjointDerivatives`.
    pub provides_adjoint_derivatives: bool,
    /// `providesPerElementDependencies`.
    pub provides_per_element_dependencies: bool,
    /// `canHandleVariableCommunicationStepSize`.
    pub can_handle_variable_communication_step_size: bool,
    /// `fixedInternalStepSize`.
    pub fixed_internal_step_size: Option<f64>,
    /// `maxOutputDerivativeOrder`.
    pub max_output_derivative_order: u32,
    /// `recommendedIntermediateInputSmoothness`.
    pub recommended_intermediate_input_smoothness: i32,
    /// `providesIntermediateUpdate`.
    pub provides_intermediate_update: bool,
    /// `mightReturnEarlyFromDoStep`.
    pub might_return_early_from_do_step: bool,
    /// `canReturnEarlyAfterIntermediateUpdate`.
    pub can_return_early_after_intermediate_update: bool,
    /// `hasEventMode`.
    pub has_event_mode: bool,
    /// `providesEvaluateDiscreteStates`.
    pub provides_evaluate_discrete_states: bool,
}

/// A type definition (`Float64Type`, `Int32Type`, `EnumerationType`, ...).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TypeDefinition {
    /// `name`.
    pub name: String,
    /// The type (element name without `Type`).
    pub kind: VariableType,
    /// `description`.
    pub description: Option<String>,
    /// `quantity`.
    pub quantity: Option<String>,
    /// `unit`.
    pub unit: Option<String>,
    /// `displayUnit`.
    pub display_unit: Option<String>,
    /// `min`, as written.
    pub min: Option<String>,
    /// `max`, as written.
    pub max: Option<String>,
    /// Enumeration items `(name, value)`.
    pub items: Vec<(String, i64)>,
}

/// A `<Dimension>` of an array variable: a fixed `start` size or the value reference of a
/// structural parameter (or constant) holding it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dimension {
    /// `start="N"`.
    Fixed(u64),
    /// `valueReference="VR"`.
    Variable(u32),
}

/// A model variable (`<Float64>`, `<Int8>`, `<Binary>`, ...).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Variable {
    /// `name`.
    pub name: String,
    /// The element: its type.
    pub kind: VariableType,
    /// `valueReference`.
    pub value_reference: u32,
    /// `description`.
    pub description: Option<String>,
    /// `causality` (default `local`).
    pub causality: Causality,
    /// `variability` (default `continuous` for Float32/Float64, `discrete` otherwise).
    pub variability: Variability,
    /// `initial`, as written (see [`Variable::effective_initial`]).
    pub initial: Option<Initial>,
    /// `canHandleMultipleSetPerTimeInstant`.
    pub can_handle_multiple_set_per_time_instant: Option<bool>,
    /// `intermediateUpdate`.
    pub intermediate_update: bool,
    /// `previous`.
    pub previous: Option<u32>,
    /// `clocks` (value references).
    pub clocks: Vec<u32>,
    /// `declaredType`.
    pub declared_type: Option<String>,
    /// `quantity`.
    pub quantity: Option<String>,
    /// `unit`.
    pub unit: Option<String>,
    /// `displayUnit`.
    pub display_unit: Option<String>,
    /// `min`, as written (checked to be a value of the type).
    pub min: Option<String>,
    /// `max`, as written.
    pub max: Option<String>,
    /// `nominal`.
    pub nominal: Option<String>,
    /// `derivative` (value reference of the state).
    pub derivative: Option<u32>,
    /// `reinit`.
    pub reinit: bool,
    /// `maxSize` (Binary).
    pub max_size: Option<u64>,
    /// `mimeType` (Binary; `application/octet-stream` by default).
    pub mime_type: Option<String>,
    /// The start value(s): one per element for arrays, in row-major order (numbers and
    /// Booleans as written, Strings from `<Start value=..>`, Binaries as hex).
    pub start: Vec<String>,
    /// The dimensions (empty for a scalar).
    pub dimensions: Vec<Dimension>,
    /// Names of the `<Alias>` children.
    pub aliases: Vec<String>,
    /// The line of the element in the file (for messages).
    pub line: u32,
}

impl Variable {
    /// `initial`, or the FMI 3.0 default for the causality and variability (`None`: not
    /// defined, as for inputs and the independent variable).
    #[must_use]
    pub fn effective_initial(&self) -> Option<Initial> {
        self.initial.or(match (self.causality, self.variability) {
            (_, Variability::Constant) => Some(Initial::Exact),
            (Causality::Parameter | Causality::StructuralParameter, _) => Some(Initial::Exact),
            (Causality::Input | Causality::Independent, _) => None,
            _ => Some(Initial::Calculated),
        })
    }

    /// Whether this variable is an array.
    #[must_use]
    pub fn is_array(&self) -> bool {
        !self.dimensions.is_empty()
    }
}

/// An entry of `ModelStructure` (`<Output>`, `<InitialUnknown>`, ...).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StructureUnknown {
    /// `valueReference` of the unknown.
    pub value_reference: u32,
    /// `dependencies` (value references; None: depends on all knowns).
    pub dependencies: Option<Vec<u32>>,
    /// `dependenciesKind`.
    pub dependencies_kind: Option<Vec<String>>,
}

/// `ModelStructure`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModelStructure {
    /// `Output`s.
    pub outputs: Vec<StructureUnknown>,
    /// `ContinuousStateDerivative`s.
    pub continuous_state_derivatives: Vec<StructureUnknown>,
    /// `ClockedState`s.
    pub clocked_states: Vec<StructureUnknown>,
    /// `InitialUnknown`s.
    pub initial_unknowns: Vec<StructureUnknown>,
    /// `EventIndicator`s.
    pub event_indicators: Vec<StructureUnknown>,
}

/// The FMI 3.0 variable elements and their types.
const VARIABLE_ELEMENTS: [(&str, VariableType); 15] = [
    ("Float32", VariableType::Float32),
    ("Float64", VariableType::Float64),
    ("Int8", VariableType::Int8),
    ("UInt8", VariableType::UInt8),
    ("Int16", VariableType::Int16),
    ("UInt16", VariableType::UInt16),
    ("Int32", VariableType::Int32),
    ("UInt32", VariableType::UInt32),
    ("Int64", VariableType::Int64),
    ("UInt64", VariableType::UInt64),
    ("Boolean", VariableType::Boolean),
    ("String", VariableType::String),
    ("Binary", VariableType::Binary),
    ("Enumeration", VariableType::Enumeration),
    ("Clock", VariableType::Clock),
];

fn element_kind(name: &str) -> Option<VariableType> {
    VARIABLE_ELEMENTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, k)| *k)
}

impl ModelDescription {
    /// Parses `modelDescription.xml` text of an FMI 3.0 FMU.
    pub fn parse(xml: &str) -> Result<ModelDescription> {
        let doc = Document::parse(xml)
            .map_err(|e| Error::ModelDescription(format!("malformed XML: {e}")))?;
        let root = doc.root_element();
        if root.tag_name().name() != "fmiModelDescription" {
            return Err(Error::ModelDescription(format!(
                "root element is <{}>, expected <fmiModelDescription>",
                root.tag_name().name()
            )));
        }
        let version = required(root, "fmiVersion")?.to_string();
        if !version.starts_with("3.") && version != "3" {
            return Err(Error::UnsupportedFmiVersion {
                version,
                hint: " (this reader is FMI 3.0's)",
            });
        }
        let mut md = ModelDescription {
            fmi_version: version,
            model_name: required(root, "modelName")?.to_string(),
            instantiation_token: required(root, "instantiationToken")?.to_string(),
            description: opt(root, "description"),
            author: opt(root, "author"),
            version: opt(root, "version"),
            copyright: opt(root, "copyright"),
            license: opt(root, "license"),
            generation_tool: opt(root, "generationTool"),
            generation_date_and_time: opt(root, "generationDateAndTime"),
            variable_naming_convention: opt(root, "variableNamingConvention")
                .unwrap_or_else(|| "flat".into()),
            ..Default::default()
        };
        for child in root.children().filter(Node::is_element) {
            match child.tag_name().name() {
                "CoSimulation" => md.co_simulation = Some(co_simulation(child)?),
                "ModelExchange" => md.model_exchange_identifier = opt(child, "modelIdentifier"),
                "ScheduledExecution" => {
                    md.scheduled_execution_identifier = opt(child, "modelIdentifier")
                }
                "UnitDefinitions" => {
                    for u in elements(child, "Unit") {
                        md.units.push(crate::fmi2::model_description::unit(u)?);
                    }
                }
                "TypeDefinitions" => {
                    for t in child.children().filter(Node::is_element) {
                        if let Some(d) = type_definition(t)? {
                            md.type_definitions.push(d);
                        }
                    }
                }
                "LogCategories" => {
                    for c in elements(child, "Category") {
                        md.log_categories.push(LogCategory {
                            name: required(c, "name")?.to_string(),
                            description: opt(c, "description"),
                        });
                    }
                }
                "DefaultExperiment" => {
                    md.default_experiment = Some(DefaultExperiment {
                        start_time: parse_opt(child, "startTime")?,
                        stop_time: parse_opt(child, "stopTime")?,
                        tolerance: parse_opt(child, "tolerance")?,
                        step_size: parse_opt(child, "stepSize")?,
                    })
                }
                "ModelVariables" => {
                    for v in child.children().filter(Node::is_element) {
                        if let Some(kind) = element_kind(v.tag_name().name()) {
                            md.model_variables.push(variable(v, kind)?);
                        }
                    }
                }
                "ModelStructure" => md.model_structure = model_structure(child)?,
                _ => {}
            }
        }
        md.check_references()?;
        Ok(md)
    }

    /// Value references unique; dimensions, ModelStructure and `derivative` refer to variables
    /// that exist; array start values complete.
    fn check_references(&self) -> Result<()> {
        let mut by_vr: HashMap<u32, &Variable> = HashMap::new();
        for v in &self.model_variables {
            if let Some(other) = by_vr.insert(v.value_reference, v) {
                return Err(Error::ModelDescription(format!(
                    "line {}: variables '{}' and '{}' have the same valueReference=\"{}\"; each variable needs its own",
                    v.line, other.name, v.name, v.value_reference
                )));
            }
        }
        let ms = &self.model_structure;
        let all = ms
            .outputs
            .iter()
            .chain(&ms.continuous_state_derivatives)
            .chain(&ms.clocked_states)
            .chain(&ms.initial_unknowns)
            .chain(&ms.event_indicators);
        for u in all {
            let missing = std::iter::once(&u.value_reference)
                .chain(u.dependencies.iter().flatten())
                .find(|vr| !by_vr.contains_key(vr));
            if let Some(vr) = missing {
                return Err(Error::ModelDescription(format!(
                    "ModelStructure: the entry for valueReference=\"{}\" refers to valueReference {vr}, which no variable has",
                    u.value_reference
                )));
            }
        }
        for v in &self.model_variables {
            for d in &v.dimensions {
                if let Dimension::Variable(vr) = d {
                    let ok = by_vr
                        .get(vr)
                        .is_some_and(|s| s.kind.integer_range().is_some() && !s.is_array());
                    if !ok {
                        return Err(Error::ModelDescription(format!(
                            "line {}: variable '{}': <Dimension valueReference=\"{vr}\"> names no scalar integer variable",
                            v.line, v.name
                        )));
                    }
                }
            }
            if v.is_array() && !v.start.is_empty() {
                if let Some(n) = self.element_count(v) {
                    if v.start.len() as u64 != n && v.start.len() != 1 {
                        return Err(Error::ModelDescription(format!(
                            "line {}: variable '{}': {} start values for {n} elements; give one per element (row-major) or none",
                            v.line,
                            v.name,
                            v.start.len()
                        )));
                    }
                }
            }
        }
        Ok(())
    }

    /// The variable with this name.
    #[must_use]
    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.model_variables.iter().find(|v| v.name == name)
    }

    /// The variable with this value reference.
    #[must_use]
    pub fn by_value_reference(&self, vr: u32) -> Option<&Variable> {
        self.model_variables
            .iter()
            .find(|v| v.value_reference == vr)
    }

    /// The sizes of a variable's dimensions (a structural parameter's size is its start value);
    /// None if one cannot be determined.
    #[must_use]
    pub fn shape(&self, v: &Variable) -> Option<Vec<u64>> {
        v.dimensions
            .iter()
            .map(|d| match d {
                Dimension::Fixed(n) => Some(*n),
                Dimension::Variable(vr) => self
                    .by_value_reference(*vr)?
                    .start
                    .first()?
                    .trim()
                    .parse()
                    .ok(),
            })
            .collect()
    }

    /// How many values the variable has (1 for a scalar).
    #[must_use]
    pub fn element_count(&self, v: &Variable) -> Option<u64> {
        self.shape(v)?
            .iter()
            .try_fold(1u64, |n, &d| n.checked_mul(d))
    }

    /// The variable's unit of measure: its own or its declared type's.
    #[must_use]
    pub fn unit_of(&self, v: &Variable) -> Option<String> {
        v.unit.clone().or_else(|| {
            let t = v.declared_type.as_ref()?;
            self.type_definitions
                .iter()
                .find(|d| &d.name == t)?
                .unit
                .clone()
        })
    }

    /// The variable's `min` and `max` as numbers: its own, else its declared type's.
    #[must_use]
    pub fn range_of(&self, v: &Variable) -> (Option<f64>, Option<f64>) {
        let declared = v
            .declared_type
            .as_ref()
            .and_then(|t| self.type_definitions.iter().find(|d| &d.name == t));
        let num = |s: &Option<String>| s.as_deref().and_then(|s| s.trim().parse::<f64>().ok());
        (
            num(&v.min).or_else(|| declared.and_then(|d| num(&d.min))),
            num(&v.max).or_else(|| declared.and_then(|d| num(&d.max))),
        )
    }
}

fn line_of(node: Node) -> u32 {
    node.document().text_pos_at(node.range().start).row
}

fn at(node: Node, what: &str) -> Error {
    Error::ModelDescription(format!("line {}: {what}", line_of(node)))
}

/// `<Element name="..">` for messages.
fn element_label(node: Node) -> String {
    match node.attribute("name") {
        Some(n) => format!("<{} name=\"{n}\">", node.tag_name().name()),
        None => format!("<{}>", node.tag_name().name()),
    }
}

fn elements<'a, 'i>(node: Node<'a, 'i>, name: &'static str) -> impl Iterator<Item = Node<'a, 'i>> {
    node.children()
        .filter(move |c| c.is_element() && c.tag_name().name() == name)
}

fn opt(node: Node, attr: &str) -> Option<String> {
    node.attribute(attr).map(str::to_string)
}

fn required<'a>(node: Node<'a, '_>, attr: &str) -> Result<&'a str> {
    node.attribute(attr).ok_or_else(|| {
        at(
            node,
            &format!(
                "{} lacks the required attribute '{attr}'",
                element_label(node)
            ),
        )
    })
}

fn bad_attr(node: Node, attr: &str, value: &str, expected: &str) -> Error {
    at(
        node,
        &format!(
            "{} {attr}=\"{value}\" is not {expected}",
            element_label(node)
        ),
    )
}

fn parse_opt<T: std::str::FromStr>(node: Node, attr: &str) -> Result<Option<T>> {
    match node.attribute(attr) {
        None => Ok(None),
        Some(s) => s.trim().parse().map(Some).map_err(|_| {
            let expected = match std::any::type_name::<T>() {
                "f64" => "a number",
                "u32" | "u64" => "a non-negative integer",
                _ => "an integer",
            };
            bad_attr(node, attr, s, expected)
        }),
    }
}

fn flag(node: Node, attr: &str) -> Result<bool> {
    match node.attribute(attr) {
        None => Ok(false),
        Some(s) => parse_bool(s).ok_or_else(|| bad_attr(node, attr, s, "true or false")),
    }
}

fn parse_bool(s: &str) -> Option<bool> {
    match s.trim() {
        "true" | "1" => Some(true),
        "false" | "0" => Some(false),
        _ => None,
    }
}

fn co_simulation(node: Node) -> Result<CoSimulation> {
    Ok(CoSimulation {
        model_identifier: required(node, "modelIdentifier")?.to_string(),
        needs_execution_tool: flag(node, "needsExecutionTool")?,
        can_be_instantiated_only_once_per_process: flag(
            node,
            "canBeInstantiatedOnlyOncePerProcess",
        )?,
        can_get_and_set_fmu_state: flag(node, "canGetAndSetFMUState")?,
        can_serialize_fmu_state: flag(node, "canSerializeFMUState")?,
        provides_directional_derivatives: flag(node, "providesDirectionalDerivatives")?,
        provides_adjoint_derivatives: flag(node, "providesAdjointDerivatives")?,
        provides_per_element_dependencies: flag(node, "providesPerElementDependencies")?,
        can_handle_variable_communication_step_size: flag(
            node,
            "canHandleVariableCommunicationStepSize",
        )?,
        fixed_internal_step_size: parse_opt(node, "fixedInternalStepSize")?,
        max_output_derivative_order: parse_opt(node, "maxOutputDerivativeOrder")?.unwrap_or(0),
        recommended_intermediate_input_smoothness: parse_opt(
            node,
            "recommendedIntermediateInputSmoothness",
        )?
        .unwrap_or(0),
        provides_intermediate_update: flag(node, "providesIntermediateUpdate")?,
        might_return_early_from_do_step: flag(node, "mightReturnEarlyFromDoStep")?,
        can_return_early_after_intermediate_update: flag(
            node,
            "canReturnEarlyAfterIntermediateUpdate",
        )?,
        has_event_mode: flag(node, "hasEventMode")?,
        provides_evaluate_discrete_states: flag(node, "providesEvaluateDiscreteStates")?,
    })
}

fn type_definition(node: Node) -> Result<Option<TypeDefinition>> {
    let Some(kind) = node
        .tag_name()
        .name()
        .strip_suffix("Type")
        .and_then(element_kind)
    else {
        return Ok(None);
    };
    let mut items = Vec::new();
    for item in elements(node, "Item") {
        let value: i64 = parse_opt(item, "value")?
            .ok_or_else(|| at(item, "<Item> lacks the required attribute 'value'"))?;
        items.push((required(item, "name")?.to_string(), value));
    }
    let d = TypeDefinition {
        name: required(node, "name")?.to_string(),
        kind,
        description: opt(node, "description"),
        quantity: opt(node, "quantity"),
        unit: opt(node, "unit"),
        display_unit: opt(node, "displayUnit"),
        min: checked_value(node, kind, "min")?,
        max: checked_value(node, kind, "max")?,
        items,
    };
    Ok(Some(d))
}

/// Whether `text` is one value of a variable of type `kind` (Binary: hex digits in pairs).
#[must_use]
pub fn is_value_of(kind: VariableType, text: &str) -> bool {
    let t = text.trim();
    match kind {
        VariableType::Float32 | VariableType::Float64 | VariableType::Real => {
            matches!(t, "INF" | "-INF" | "NaN") || t.parse::<f64>().is_ok()
        }
        VariableType::Boolean => parse_bool(t).is_some(),
        VariableType::String => true,
        VariableType::Binary => crate::fmi3::unit::hex_decode(t).is_some(),
        VariableType::Clock => parse_bool(t).is_some(),
        VariableType::Enumeration => t.parse::<i64>().is_ok(),
        k => match (k.integer_range(), t.parse::<i128>()) {
            (Some((lo, hi)), Ok(i)) => (lo..=hi).contains(&i),
            _ => false,
        },
    }
}

/// An attribute holding one value of the type, checked.
fn checked_value(node: Node, kind: VariableType, attr: &str) -> Result<Option<String>> {
    match node.attribute(attr) {
        Some(s) if !is_value_of(kind, s) => {
            Err(bad_attr(node, attr, s, &format!("a {} value", kind.name())))
        }
        s => Ok(s.map(str::to_string)),
    }
}

fn causality_of(node: Node, name: &str) -> Result<Causality> {
    match node.attribute("causality") {
        None => Ok(Causality::Local),
        Some(text) => Causality::from_attribute(text).ok_or_else(|| {
            at(
                node,
                &format!("variable '{name}': unknown causality=\"{text}\" (FMI 3.0: parameter, calculatedParameter, structuralParameter, input, output, local, independent)"),
            )
        }),
    }
}

fn variable(node: Node, kind: VariableType) -> Result<Variable> {
    let name = required(node, "name")?.to_string();
    let value_reference = parse_opt(node, "valueReference")?
        .ok_or_else(|| at(node, &format!("variable '{name}' lacks valueReference")))?;
    let causality = causality_of(node, &name)?;
    let variability = match node.attribute("variability") {
        None if matches!(kind, VariableType::Float32 | VariableType::Float64) => {
            Variability::Continuous
        }
        None => Variability::Discrete,
        Some(text) => Variability::from_attribute(text).ok_or_else(|| {
            at(
                node,
                &format!("variable '{name}': unknown variability=\"{text}\""),
            )
        })?,
    };
    let initial = match node.attribute("initial") {
        None => None,
        Some(text) => Some(Initial::from_attribute(text).ok_or_else(|| {
            at(
                node,
                &format!("variable '{name}': unknown initial=\"{text}\""),
            )
        })?),
    };
    let mut dimensions = Vec::new();
    for d in elements(node, "Dimension") {
        dimensions.push(match (parse_opt(d, "start")?, parse_opt(d, "valueReference")?) {
            (Some(n), None) => Dimension::Fixed(n),
            (None, Some(vr)) => Dimension::Variable(vr),
            _ => {
                return Err(at(
                    d,
                    &format!("variable '{name}': a <Dimension> needs exactly one of start or valueReference"),
                ))
            }
        });
    }
    let start = start_values(node, kind, &name)?;
    if dimensions.is_empty() && start.len() > 1 {
        return Err(at(
            node,
            &format!(
                "variable '{name}': {} start values for a scalar; give one (or declare <Dimension>s)",
                start.len()
            ),
        ));
    }
    let list = |attr: &str| -> Result<Vec<u32>> {
        node.attribute(attr)
            .unwrap_or("")
            .split_whitespace()
            .map(|t| {
                t.parse().map_err(|_| {
                    bad_attr(
                        node,
                        attr,
                        node.attribute(attr).unwrap_or(""),
                        "a list of value references",
                    )
                })
            })
            .collect()
    };
    Ok(Variable {
        kind,
        value_reference,
        description: opt(node, "description"),
        causality,
        variability,
        initial,
        can_handle_multiple_set_per_time_instant: match node
            .attribute("canHandleMultipleSetPerTimeInstant")
        {
            None => None,
            Some(_) => Some(flag(node, "canHandleMultipleSetPerTimeInstant")?),
        },
        intermediate_update: flag(node, "intermediateUpdate")?,
        previous: parse_opt(node, "previous")?,
        clocks: list("clocks")?,
        declared_type: opt(node, "declaredType"),
        quantity: opt(node, "quantity"),
        unit: opt(node, "unit"),
        display_unit: opt(node, "displayUnit"),
        min: checked_value(node, kind, "min")?,
        max: checked_value(node, kind, "max")?,
        nominal: checked_value(node, kind, "nominal")?,
        derivative: parse_opt(node, "derivative")?,
        reinit: flag(node, "reinit")?,
        max_size: parse_opt(node, "maxSize")?,
        mime_type: opt(node, "mimeType"),
        start,
        dimensions,
        aliases: elements(node, "Alias")
            .filter_map(|a| opt(a, "name"))
            .collect(),
        line: line_of(node),
        name,
    })
}

/// The start values: the `start` attribute split at white space (numbers, Booleans, Binary
/// hex), or for Strings (and Binaries written so) the `<Start value=..>` children.
fn start_values(node: Node, kind: VariableType, name: &str) -> Result<Vec<String>> {
    let children: Vec<String> = elements(node, "Start")
        .map(|s| s.attribute("value").unwrap_or("").to_string())
        .collect();
    let values: Vec<String> = match (kind, node.attribute("start")) {
        (VariableType::String, Some(s)) => vec![s.to_string()],
        (_, Some(s)) => s.split_whitespace().map(str::to_string).collect(),
        (_, None) => children,
    };
    if let Some(bad) = values.iter().find(|v| !is_value_of(kind, v)) {
        return Err(at(
            node,
            &format!(
                "variable '{name}': start value \"{bad}\" is not a {} value",
                kind.name()
            ),
        ));
    }
    Ok(values)
}

fn model_structure(node: Node) -> Result<ModelStructure> {
    let mut ms = ModelStructure::default();
    for part in node.children().filter(Node::is_element) {
        let list = match part.tag_name().name() {
            "Output" => &mut ms.outputs,
            "ContinuousStateDerivative" => &mut ms.continuous_state_derivatives,
            "ClockedState" => &mut ms.clocked_states,
            "InitialUnknown" => &mut ms.initial_unknowns,
            "EventIndicator" => &mut ms.event_indicators,
            _ => continue,
        };
        let dependencies = match part.attribute("dependencies") {
            None => None,
            Some(s) => Some(
                s.split_whitespace()
                    .map(|t| {
                        t.parse().map_err(|_| {
                            bad_attr(part, "dependencies", s, "a list of value references")
                        })
                    })
                    .collect::<Result<Vec<u32>>>()?,
            ),
        };
        list.push(StructureUnknown {
            value_reference: parse_opt(part, "valueReference")?.ok_or_else(|| {
                at(
                    part,
                    &format!(
                        "<{}> lacks the required attribute 'valueReference'",
                        part.tag_name().name()
                    ),
                )
            })?,
            dependencies,
            dependencies_kind: part
                .attribute("dependenciesKind")
                .map(|s| s.split_whitespace().map(str::to_string).collect()),
        });
    }
    Ok(ms)
}
