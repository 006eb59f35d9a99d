//! A lenient reader of FMI 2.0 `modelDescription.xml`: unknown elements and attributes are
//! ignored; every attribute FMI 2.0 defines for the elements below is kept. Bad values of known
//! attributes are errors naming the element, attribute, value and line.

use roxmltree::{Document, Node};

use crate::error::{Error, Result};

/// The root `fmiModelDescription` element.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModelDescription {
    /// `fmiVersion` (always "2.0..." after parsing).
    pub fmi_version: String,
    /// `modelName`.
    pub model_name: String,
    /// `guid`.
    pub guid: String,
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
    /// `numberOfEventIndicators`.
    pub number_of_event_indicators: Option<u32>,
    /// The `CoSimulation` element (None for a Model-Exchange-only FMU).
    pub co_simulation: Option<CoSimulation>,
    /// `modelIdentifier` of the `ModelExchange` element, if any.
    pub model_exchange_identifier: Option<String>,
    /// `UnitDefinitions`.
    pub units: Vec<Unit>,
    /// `TypeDefinitions`.
    pub type_definitions: Vec<SimpleType>,
    /// `LogCategories`.
    pub log_categories: Vec<LogCategory>,
    /// `DefaultExperiment`.
    pub default_experiment: Option<DefaultExperiment>,
    /// `ModelVariables`, in file order (index i+1 in the FMI sense).
    pub model_variables: Vec<ScalarVariable>,
    /// `ModelStructure`.
    pub model_structure: ModelStructure,
}

/// The `CoSimulation` element's capability flags.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CoSimulation {
    /// `modelIdentifier`: the shared library's base name.
    pub model_identifier: String,
    /// `needsExecutionTool`.
    pub needs_execution_tool: bool,
    /// `canHandleVariableCommunicationStepSize`.
    pub can_handle_variable_communication_step_size: bool,
    /// `canInterpolateInputs`.
    pub can_interpolate_inputs: bool,
    /// `maxOutputDerivativeOrder`.
    pub max_output_derivative_order: u32,
    /// `canRunAsynchronuously` (sic).
    pub can_run_asynchronuously: bool,
    /// `canBeInstantiatedOnlyOncePerProcess`.
    pub can_be_instantiated_only_once_per_process: bool,
    /// `canNotUseMemoryManagementFunctions`.
    pub can_not_use_memory_management_functions: bool,
    /// `canGetAndSetFMUstate`.
    pub can_get_and_set_fmu_state: bool,
    /// `canSerializeFMUstate`.
    pub can_serialize_fmu_state: bool,
    /// `providesDirectionalDerivative`.
    pub provides_directional_derivative: bool,
    /// Names of `SourceFiles/File` entries.
    pub source_files: Vec<String>,
}

/// A `Unit` of `UnitDefinitions`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Unit {
    /// `name`.
    pub name: String,
    /// `BaseUnit` exponents and factor/offset.
    pub base_unit: Option<BaseUnit>,
    /// `DisplayUnit`s.
    pub display_units: Vec<DisplayUnit>,
}

/// SI base-unit exponents of a unit: value_SI = factor * value + offset.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BaseUnit {
    /// Exponents of kg, m, s, A, K, mol, cd, rad.
    pub exponents: [i32; 8],
    /// `factor` (1 by default).
    pub factor: f64,
    /// `offset` (0 by default).
    pub offset: f64,
}

/// A `DisplayUnit`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DisplayUnit {
    /// `name`.
    pub name: String,
    /// `factor`.
    pub factor: f64,
    /// `offset`.
    pub offset: f64,
}

/// A `SimpleType` of `TypeDefinitions`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimpleType {
    /// `name`.
    pub name: String,
    /// `description`.
    pub description: Option<String>,
    /// Type element and its attributes.
    pub attributes: TypeAttributes,
}

/// A `Category` of `LogCategories`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LogCategory {
    /// `name`.
    pub name: String,
    /// `description`.
    pub description: Option<String>,
}

/// `DefaultExperiment`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DefaultExperiment {
    /// `startTime`.
    pub start_time: Option<f64>,
    /// `stopTime`.
    pub stop_time: Option<f64>,
    /// `tolerance`.
    pub tolerance: Option<f64>,
    /// `stepSize`.
    pub step_size: Option<f64>,
}

/// The base type of a variable: the bench's one type vocabulary (FMI 2.0's five and FMI 3.0's,
/// [`crate::unit::VariableType`]); this reader produces only the FMI 2.0 ones.
pub use crate::unit::VariableType;

/// `causality`, `variability`, `initial`: the enums of the ABI crate, shared with the FMUs'
/// export layer (the reader below maps absent attributes to their defaults).
pub use harpoon_fmi2_abi::{Causality, Initial, Variability};

/// An enumeration `Item`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EnumerationItem {
    /// `name`.
    pub name: String,
    /// `value`.
    pub value: i32,
    /// `description`.
    pub description: Option<String>,
}

/// Attributes of the type element (`Real`, `Integer`, ...) of a variable or simple type.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TypeAttributes {
    /// Which type element.
    pub kind: VariableType,
    /// `declaredType`.
    pub declared_type: Option<String>,
    /// `quantity`.
    pub quantity: Option<String>,
    /// `unit`.
    pub unit: Option<String>,
    /// `displayUnit`.
    pub display_unit: Option<String>,
    /// `relativeQuantity`.
    pub relative_quantity: Option<bool>,
    /// `min` (Integer/Enumeration values are exact in f64).
    pub min: Option<f64>,
    /// `max`.
    pub max: Option<f64>,
    /// `nominal`.
    pub nominal: Option<f64>,
    /// `unbounded`.
    pub unbounded: Option<bool>,
    /// `start`, as written.
    pub start: Option<String>,
    /// `derivative` (1-based index of the state).
    pub derivative: Option<u32>,
    /// `reinit`.
    pub reinit: Option<bool>,
    /// Enumeration items (simple types only).
    pub items: Vec<EnumerationItem>,
}

/// A `ScalarVariable`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScalarVariable {
    /// `name`.
    pub name: String,
    /// `valueReference`.
    pub value_reference: u32,
    /// `description`.
    pub description: Option<String>,
    /// `causality`.
    pub causality: Causality,
    /// `variability`.
    pub variability: Variability,
    /// `initial`.
    pub initial: Option<Initial>,
    /// `canHandleMultipleSetPerTimeInstant`.
    pub can_handle_multiple_set_per_time_instant: Option<bool>,
    /// The type element.
    pub attributes: TypeAttributes,
}

impl ScalarVariable {
    /// The variable's base type.
    pub fn kind(&self) -> VariableType {
        self.attributes.kind
    }
}

/// An `Unknown` of `ModelStructure`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StructureUnknown {
    /// 1-based `index` into `ModelVariables`.
    pub index: u32,
    /// `dependencies` (None: depends on all knowns).
    pub dependencies: Option<Vec<u32>>,
    /// `dependenciesKind`.
    pub dependencies_kind: Option<Vec<String>>,
}

/// `ModelStructure`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModelStructure {
    /// `Outputs`.
    pub outputs: Vec<StructureUnknown>,
    /// `Derivatives`.
    pub derivatives: Vec<StructureUnknown>,
    /// `InitialUnknowns`.
    pub initial_unknowns: Vec<StructureUnknown>,
}

impl ModelDescription {
    /// Parses `modelDescription.xml` text.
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
        if !version.starts_with("2.") && version != "2" {
            let hint = if version.starts_with('1') {
                " (FMI 1.0: re-export the model as FMI 2.0)"
            } else if version.starts_with('3') {
                " (FMI 3.0: read by the FMI 3.0 importer, `harpoon_bench::fmu::Fmu::open` picks the right one)"
            } else {
                ""
            };
            return Err(Error::UnsupportedFmiVersion { version, hint });
        }
        let mut md = ModelDescription {
            fmi_version: version,
            model_name: required(root, "modelName")?.to_string(),
            guid: required(root, "guid")?.to_string(),
            description: opt(root, "description"),
            author: opt(root, "author"),
            version: opt(root, "version"),
            copyright: opt(root, "copyright"),
            license: opt(root, "license"),
            generation_tool: opt(root, "generationTool"),
            generation_date_and_time: opt(root, "generationDateAndTime"),
            variable_naming_convention: opt(root, "variableNamingConvention")
                .unwrap_or_else(|| "flat".into()),
            number_of_event_indicators: parse_opt(root, "numberOfEventIndicators")?,
            ..Default::default()
        };
        for child in root.children().filter(Node::is_element) {
            match child.tag_name().name() {
                "CoSimulation" => md.co_simulation = Some(co_simulation(child)?),
                "ModelExchange" => md.model_exchange_identifier = opt(child, "modelIdentifier"),
                "UnitDefinitions" => {
                    for u in elements(child, "Unit") {
                        md.units.push(unit(u)?);
                    }
                }
                "TypeDefinitions" => {
                    for t in elements(child, "SimpleType") {
                        let element = t.children().find(|c| type_kind(c).is_some());
                        let attributes = match element {
                            Some(e) => type_attributes(e)?,
                            None => return Err(at(
                                t,
                                "SimpleType has no Real/Integer/Boolean/String/Enumeration element",
                            )),
                        };
                        md.type_definitions.push(SimpleType {
                            name: required(t, "name")?.to_string(),
                            description: opt(t, "description"),
                            attributes,
                        });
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
                    for v in elements(child, "ScalarVariable") {
                        md.model_variables.push(scalar_variable(v)?);
                    }
                }
                "ModelStructure" => md.model_structure = model_structure(child)?,
                _ => {}
            }
        }
        let n = md.model_variables.len() as u32;
        let all = md
            .model_structure
            .outputs
            .iter()
            .chain(&md.model_structure.derivatives)
            .chain(&md.model_structure.initial_unknowns);
        for u in all {
            let bad = u.index == 0
                || u.index > n
                || u.dependencies.iter().flatten().any(|&d| d == 0 || d > n);
            if bad {
                return Err(Error::ModelDescription(format!(
                    "ModelStructure: Unknown index={} or its dependencies refer outside ModelVariables (1..={n})",
                    u.index
                )));
            }
        }
        Ok(md)
    }

    /// The variable with this name.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.model_variables.iter().find(|v| v.name == name)
    }

    /// The unit definition with this name.
    pub fn unit(&self, name: &str) -> Option<&Unit> {
        self.units.iter().find(|u| u.name == name)
    }
}

fn at(node: Node, what: &str) -> Error {
    let pos = node.document().text_pos_at(node.range().start);
    Error::ModelDescription(format!("line {}: {what}", pos.row))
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
                "<{}> lacks the required attribute '{attr}'",
                node.tag_name().name()
            ),
        )
    })
}

/// Values of FMI attributes that can be parsed from text.
trait AttrValue: Sized {
    const EXPECTED: &'static str;
    fn parse_attr(s: &str) -> Option<Self>;
}

impl AttrValue for f64 {
    const EXPECTED: &'static str = "a real number";
    fn parse_attr(s: &str) -> Option<f64> {
        s.trim().parse().ok()
    }
}
impl AttrValue for u32 {
    const EXPECTED: &'static str = "a non-negative integer";
    fn parse_attr(s: &str) -> Option<u32> {
        s.trim().parse().ok()
    }
}
impl AttrValue for i32 {
    const EXPECTED: &'static str = "an integer";
    fn parse_attr(s: &str) -> Option<i32> {
        s.trim().parse().ok()
    }
}
impl AttrValue for bool {
    const EXPECTED: &'static str = "true or false";
    fn parse_attr(s: &str) -> Option<bool> {
        match s.trim() {
            "true" | "1" => Some(true),
            "false" | "0" => Some(false),
            _ => None,
        }
    }
}

fn parse_opt<T: AttrValue>(node: Node, attr: &str) -> Result<Option<T>> {
    match node.attribute(attr) {
        None => Ok(None),
        Some(s) => T::parse_attr(s).map(Some).ok_or_else(|| {
            at(
                node,
                &format!(
                    "<{}> {attr}=\"{s}\" is not {}",
                    node.tag_name().name(),
                    T::EXPECTED
                ),
            )
        }),
    }
}

fn flag(node: Node, attr: &str) -> Result<bool> {
    Ok(parse_opt(node, attr)?.unwrap_or(false))
}

fn co_simulation(node: Node) -> Result<CoSimulation> {
    Ok(CoSimulation {
        model_identifier: required(node, "modelIdentifier")?.to_string(),
        needs_execution_tool: flag(node, "needsExecutionTool")?,
        can_handle_variable_communication_step_size: flag(
            node,
            "canHandleVariableCommunicationStepSize",
        )?,
        can_interpolate_inputs: flag(node, "canInterpolateInputs")?,
        max_output_derivative_order: parse_opt(node, "maxOutputDerivativeOrder")?.unwrap_or(0),
        can_run_asynchronuously: flag(node, "canRunAsynchronuously")?,
        can_be_instantiated_only_once_per_process: flag(
            node,
            "canBeInstantiatedOnlyOncePerProcess",
        )?,
        can_not_use_memory_management_functions: flag(node, "canNotUseMemoryManagementFunctions")?,
        can_get_and_set_fmu_state: flag(node, "canGetAndSetFMUstate")?,
        can_serialize_fmu_state: flag(node, "canSerializeFMUstate")?,
        provides_directional_derivative: flag(node, "providesDirectionalDerivative")?,
        source_files: node
            .children()
            .filter(|c| c.has_tag_name("SourceFiles"))
            .flat_map(|s| {
                elements(s, "File")
                    .filter_map(|f| opt(f, "name"))
                    .collect::<Vec<_>>()
            })
            .collect(),
    })
}

/// A `<Unit>` (the same element in FMI 2.0 and 3.0; the 3.0 reader uses this too).
pub(crate) fn unit(node: Node) -> Result<Unit> {
    let mut u = Unit {
        name: required(node, "name")?.to_string(),
        ..Default::default()
    };
    if let Some(b) = node.children().find(|c| c.has_tag_name("BaseUnit")) {
        let mut exponents = [0; 8];
        for (i, a) in ["kg", "m", "s", "A", "K", "mol", "cd", "rad"]
            .iter()
            .enumerate()
        {
            exponents[i] = parse_opt(b, a)?.unwrap_or(0);
        }
        u.base_unit = Some(BaseUnit {
            exponents,
            factor: parse_opt(b, "factor")?.unwrap_or(1.0),
            offset: parse_opt(b, "offset")?.unwrap_or(0.0),
        });
    }
    for d in elements(node, "DisplayUnit") {
        u.display_units.push(DisplayUnit {
            name: required(d, "name")?.to_string(),
            factor: parse_opt(d, "factor")?.unwrap_or(1.0),
            offset: parse_opt(d, "offset")?.unwrap_or(0.0),
        });
    }
    Ok(u)
}

fn type_kind(node: &Node) -> Option<VariableType> {
    if !node.is_element() {
        return None;
    }
    Some(match node.tag_name().name() {
        "Real" => VariableType::Real,
        "Integer" => VariableType::Integer,
        "Boolean" => VariableType::Boolean,
        "String" => VariableType::String,
        "Enumeration" => VariableType::Enumeration,
        _ => return None,
    })
}

fn type_attributes(node: Node) -> Result<TypeAttributes> {
    let kind = type_kind(&node).unwrap_or_default();
    let mut a = TypeAttributes {
        kind,
        declared_type: opt(node, "declaredType"),
        quantity: opt(node, "quantity"),
        unit: opt(node, "unit"),
        display_unit: opt(node, "displayUnit"),
        relative_quantity: parse_opt(node, "relativeQuantity")?,
        min: parse_opt(node, "min")?,
        max: parse_opt(node, "max")?,
        nominal: parse_opt(node, "nominal")?,
        unbounded: parse_opt(node, "unbounded")?,
        start: opt(node, "start"),
        derivative: parse_opt(node, "derivative")?,
        reinit: parse_opt(node, "reinit")?,
        items: Vec::new(),
    };
    if let Some(s) = &a.start {
        let ok = match kind {
            VariableType::Real => f64::parse_attr(s).is_some(),
            VariableType::Integer | VariableType::Enumeration => i32::parse_attr(s).is_some(),
            VariableType::Boolean => bool::parse_attr(s).is_some(),
            _ => true,
        };
        if !ok {
            return Err(at(
                node,
                &format!("start=\"{s}\" is not a valid {} value", kind.name()),
            ));
        }
    }
    for item in elements(node, "Item") {
        a.items.push(EnumerationItem {
            name: required(item, "name")?.to_string(),
            value: parse_opt(item, "value")?
                .ok_or_else(|| at(item, "<Item> lacks the required attribute 'value'"))?,
            description: opt(item, "description"),
        });
    }
    Ok(a)
}

fn scalar_variable(node: Node) -> Result<ScalarVariable> {
    let name = required(node, "name")?.to_string();
    let value_reference = parse_opt(node, "valueReference")?
        .ok_or_else(|| at(node, &format!("variable '{name}' lacks valueReference")))?;
    let causality = match node.attribute("causality") {
        None => Causality::Local,
        Some(text) => Causality::from_attribute(text).ok_or_else(|| {
            at(
                node,
                &format!("variable '{name}': unknown causality=\"{text}\""),
            )
        })?,
    };
    let variability = match node.attribute("variability") {
        None => Variability::Continuous,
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
    let element = node
        .children()
        .find(|c| type_kind(c).is_some())
        .ok_or_else(|| {
            at(
                node,
                &format!(
                    "variable '{name}' has no Real/Integer/Boolean/String/Enumeration element"
                ),
            )
        })?;
    Ok(ScalarVariable {
        value_reference,
        description: opt(node, "description"),
        causality,
        variability,
        initial,
        can_handle_multiple_set_per_time_instant: parse_opt(
            node,
            "canHandleMultipleSetPerTimeInstant",
        )?,
        attributes: type_attributes(element)?,
        name,
    })
}

fn index_list(node: Node, attr: &str) -> Result<Option<Vec<u32>>> {
    match node.attribute(attr) {
        None => Ok(None),
        Some(s) => s
            .split_whitespace()
            .map(|t| {
                t.parse()
                    .map_err(|_| at(node, &format!("{attr}=\"{s}\": '{t}' is not an index")))
            })
            .collect::<Result<Vec<u32>>>()
            .map(Some),
    }
}

fn model_structure(node: Node) -> Result<ModelStructure> {
    let mut ms = ModelStructure::default();
    for part in node.children().filter(Node::is_element) {
        let list = match part.tag_name().name() {
            "Outputs" => &mut ms.outputs,
            "Derivatives" => &mut ms.derivatives,
            "InitialUnknowns" => &mut ms.initial_unknowns,
            _ => continue,
        };
        for u in elements(part, "Unknown") {
            list.push(StructureUnknown {
                index: parse_opt(u, "index")?
                    .ok_or_else(|| at(u, "<Unknown> lacks the required attribute 'index'"))?,
                dependencies: index_list(u, "dependencies")?,
                dependencies_kind: u
                    .attribute("dependenciesKind")
                    .map(|s| s.split_whitespace().map(str::to_string).collect()),
            });
        }
    }
    Ok(ms)
}
