//! The FMI 3.0 model description reader: realistic files (the test FMU's, descriptions as the
//! Reference FMUs write them), the FMI 3.0 defaults, errors that name the place, and proptest
//! fuzzing (arbitrary and perturbed XML never panics; generated descriptions round-trip).

use harpoon_bench::fmi3::model_description::{
    Causality, Dimension, Initial, ModelDescription, Variability,
};
use harpoon_bench::unit::VariableType;
use proptest::prelude::*;

fn test_fmu_xml() -> String {
    std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/c/fmi3_all_types/modelDescription.xml"),
    )
    .unwrap()
}

/// As the Reference FMUs (3.0) write StateSpace: structural parameters sizing the arrays,
/// Model Exchange beside Co-Simulation, annotations, derivatives, event indicators, a clock
/// (as in their Clocks model), and attributes and elements this reader does not know.
const REFERENCE_STYLE: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="StateSpace"
  description="A linear state space model with configurable dimensions"
  generationTool="Reference FMUs (v0.0.29)"
  generationDateAndTime="2024-01-01T00:00:00Z"
  instantiationToken="{D773325B-AB94-4630-BF85-643EB24FCB78}"
  futureAttribute="ignored">
  <ModelExchange modelIdentifier="StateSpace" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <CoSimulation modelIdentifier="StateSpace" canGetAndSetFMUState="true" canSerializeFMUState="true"
    canHandleVariableCommunicationStepSize="true" providesIntermediateUpdate="true"
    canReturnEarlyAfterIntermediateUpdate="true" fixedInternalStepSize="1e-2" hasEventMode="true"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/><DisplayUnit name="mm" factor="1000" inverse="false"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <Float64Type name="Position" quantity="Position" unit="m" min="-1e3" max="1e3"/>
    <ClockType name="Trigger" intervalVariability="triggered"/>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Log events"/>
    <Category name="logStatusError" description="Log error messages"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="1e-2"/>
  <Annotations><Annotation type="com.example.tool"><Anything deep="1"/></Annotation></Annotations>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" description="Simulation time"/>
    <UInt64 name="m" valueReference="1" description="Number of inputs" causality="structuralParameter" variability="fixed" start="3"/>
    <UInt64 name="n" valueReference="2" description="Number of states" causality="structuralParameter" variability="fixed" start="2"/>
    <Float64 name="A" valueReference="4" causality="parameter" variability="tunable" start="1 0 0 1">
      <Dimension valueReference="2"/>
      <Dimension valueReference="2"/>
    </Float64>
    <Float64 name="u" valueReference="8" causality="input" start="1 2 3" declaredType="Position">
      <Dimension valueReference="1"/>
      <Annotations><Annotation type="x"/></Annotations>
    </Float64>
    <Float64 name="y" valueReference="9" causality="output" unit="m">
      <Dimension valueReference="2"/>
      <Alias name="y_alias" description="the same"/>
    </Float64>
    <Float64 name="x" valueReference="10" causality="local" variability="continuous" initial="calculated">
      <Dimension valueReference="2"/>
    </Float64>
    <Float64 name="der(x)" valueReference="11" causality="local" variability="continuous" initial="calculated" derivative="10">
      <Dimension valueReference="2"/>
    </Float64>
    <Float64 name="v_min" valueReference="12" variability="constant" start="0.1"/>
    <Clock name="inClock" valueReference="1001" causality="input" declaredType="Trigger"/>
    <Int32 name="counter" valueReference="1002" causality="output" clocks="1001"/>
    <FutureType name="ignored" valueReference="2000"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="9" dependencies="8 10"/>
    <Output valueReference="1002"/>
    <ContinuousStateDerivative valueReference="11"/>
    <InitialUnknown valueReference="10"/>
    <InitialUnknown valueReference="11"/>
    <EventIndicator valueReference="12"/>
    <FutureEntry valueReference="4"/>
  </ModelStructure>
</fmiModelDescription>
"#;

#[test]
fn the_test_fmus_description_with_every_type() {
    let md = ModelDescription::parse(&test_fmu_xml()).unwrap();
    assert_eq!(md.fmi_version, "3.0");
    assert_eq!(
        md.instantiation_token,
        "{a6e1f3c0-3b7d-4e0a-9d51-fmi3alltypes}"
    );
    let cs = md.co_simulation.as_ref().unwrap();
    assert_eq!(cs.model_identifier, "fmi3_all_types");
    assert!(cs.can_get_and_set_fmu_state && cs.can_serialize_fmu_state);
    assert_eq!(cs.fixed_internal_step_size, Some(0.001));
    assert!(!cs.has_event_mode);
    let kinds: Vec<VariableType> = md.model_variables.iter().map(|v| v.kind).collect();
    for k in [
        VariableType::Float32,
        VariableType::Float64,
        VariableType::Int8,
        VariableType::UInt8,
        VariableType::Int16,
        VariableType::UInt16,
        VariableType::Int32,
        VariableType::UInt32,
        VariableType::Int64,
        VariableType::UInt64,
        VariableType::Boolean,
        VariableType::String,
        VariableType::Binary,
        VariableType::Enumeration,
    ] {
        assert!(kinds.contains(&k), "{k:?}");
    }
    let v = |n: &str| md.variable(n).unwrap();
    // FMI 3.0 defaults: Float* continuous, others discrete; initial by causality.
    assert_eq!(v("u_f64").variability, Variability::Continuous);
    assert_eq!(v("u_i8").variability, Variability::Discrete);
    assert_eq!(v("k").effective_initial(), Some(Initial::Exact));
    assert_eq!(v("x").effective_initial(), Some(Initial::Calculated));
    assert_eq!(v("u_f64").effective_initial(), None);
    assert_eq!(v("time").causality, Causality::Independent);
    // Arrays and their start values; String and Binary starts from <Start value=..>.
    assert_eq!(v("offsets").dimensions, [Dimension::Fixed(3)]);
    assert_eq!(v("offsets").start, ["1", "-2", "3"]);
    assert_eq!(md.shape(v("y_mat")), Some(vec![2, 3]));
    assert_eq!(v("label").start, ["abc"]);
    assert_eq!(v("u_bin").start, ["0a0b0c"]);
    assert_eq!(v("u_bin").max_size, Some(32));
    assert_eq!(v("u_u64").start, ["18446744073709551500"]);
    // Units: declared on the variable, or through its declared type.
    assert_eq!(md.unit_of(v("x")).as_deref(), Some("m"));
    assert_eq!(md.unit_of(v("u_f64")).as_deref(), Some("m/s"));
    assert_eq!(md.units[1].display_units[0].factor, 3.6);
    let mode = &md.type_definitions[1];
    assert_eq!(
        mode.items,
        [("off".into(), 1), ("slow".into(), 2), ("fast".into(), 3)]
    );
    // ModelStructure with value references as dependencies.
    let y_f32 = md
        .model_structure
        .outputs
        .iter()
        .find(|o| o.value_reference == 31);
    assert_eq!(y_f32.unwrap().dependencies.as_deref(), Some(&[11u32][..]));
    assert_eq!(
        md.model_structure.outputs[0].dependencies.as_deref(),
        Some(&[][..])
    );
}

#[test]
fn descriptions_as_real_tools_write_them_are_read() {
    let md = ModelDescription::parse(REFERENCE_STYLE).unwrap();
    assert_eq!(md.model_exchange_identifier.as_deref(), Some("StateSpace"));
    let cs = md.co_simulation.as_ref().unwrap();
    assert!(cs.has_event_mode && cs.provides_intermediate_update);
    assert!(cs.can_return_early_after_intermediate_update);
    let v = |n: &str| md.variable(n).unwrap();
    assert_eq!(v("m").causality, Causality::StructuralParameter);
    assert_eq!(
        v("A").dimensions,
        [Dimension::Variable(2), Dimension::Variable(2)]
    );
    assert_eq!(md.shape(v("A")), Some(vec![2, 2]));
    assert_eq!(md.element_count(v("u")), Some(3));
    assert_eq!(v("y").aliases, ["y_alias"]);
    assert_eq!(v("der(x)").derivative, Some(10));
    assert_eq!(v("v_min").effective_initial(), Some(Initial::Exact));
    assert_eq!(v("inClock").kind, VariableType::Clock);
    assert_eq!(v("counter").clocks, [1001]);
    assert_eq!(md.range_of(v("u")), (Some(-1e3), Some(1e3)));
    assert_eq!(md.unit_of(v("u")).as_deref(), Some("m"));
    assert!(md.variable("ignored").is_none());
    assert_eq!(md.model_structure.event_indicators.len(), 1);
    assert_eq!(md.model_structure.initial_unknowns.len(), 2);
    assert_eq!(md.type_definitions.len(), 2);
}

#[test]
fn errors_name_the_line_element_attribute_and_value() {
    let xml = test_fmu_xml();
    for (from, to, want) in [
        (
            r#"<UInt8 name="u_u8" valueReference="13" causality="input" start="250"/>"#,
            r#"<UInt8 name="u_u8" valueReference="13" causality="input" start="250" min="-1"/>"#,
            r#"<UInt8 name="u_u8"> min="-1" is not a UInt8 value"#,
        ),
        (
            r#"fixedInternalStepSize="0.001""#,
            r#"fixedInternalStepSize="fast""#,
            r#"<CoSimulation> fixedInternalStepSize="fast" is not a number"#,
        ),
        (
            r#"name="u_bool" valueReference="20" causality="input" start="true""#,
            r#"name="u_bool" valueReference="20" causality="input" start="yes""#,
            r#"variable 'u_bool': start value "yes" is not a Boolean value"#,
        ),
        (
            r#"start="1 -2 3""#,
            r#"start="1 -2""#,
            "variable 'offsets': 2 start values for 3 elements",
        ),
        (
            r#"<Float32 name="u_f32" valueReference="11""#,
            r#"<Float32 name="u_f32""#,
            "variable 'u_f32' lacks valueReference",
        ),
        (
            r#"instantiationToken="{a6e1f3c0-3b7d-4e0a-9d51-fmi3alltypes}""#,
            "",
            "<fmiModelDescription> lacks the required attribute 'instantiationToken'",
        ),
        (
            r#"fmiVersion="3.0""#,
            r#"fmiVersion="2.0""#,
            "fmiVersion=\"2.0\"",
        ),
    ] {
        assert!(xml.contains(from), "{from}");
        let e = ModelDescription::parse(&xml.replacen(from, to, 1))
            .unwrap_err()
            .to_string();
        assert!(e.contains(want), "{want}:\n{e}");
        if want.starts_with('<') || want.starts_with("variable") {
            assert!(e.contains("modelDescription.xml: line "), "{e}");
        }
    }
    // A dimension naming no integer variable.
    let e = ModelDescription::parse(&REFERENCE_STYLE.replacen(
        r#"<Dimension valueReference="1"/>"#,
        r#"<Dimension valueReference="4"/>"#,
        1,
    ))
    .unwrap_err()
    .to_string();
    assert!(
        e.contains(
            "variable 'u': <Dimension valueReference=\"4\"> names no scalar integer variable"
        ),
        "{e}"
    );
}

/// A variable for the round trip: (type, causality, dims, start values).
#[derive(Debug, Clone)]
struct GenVar {
    kind: VariableType,
    causality: Causality,
    dims: Vec<u64>,
    start: Vec<String>,
}

const KINDS: [VariableType; 13] = [
    VariableType::Float32,
    VariableType::Float64,
    VariableType::Int8,
    VariableType::UInt8,
    VariableType::Int16,
    VariableType::UInt16,
    VariableType::Int32,
    VariableType::UInt32,
    VariableType::Int64,
    VariableType::UInt64,
    VariableType::Boolean,
    VariableType::String,
    VariableType::Binary,
];

fn value_of(kind: VariableType) -> BoxedStrategy<String> {
    match kind {
        VariableType::Float32 => any::<f32>()
            .prop_filter("finite", |x| x.is_finite())
            .prop_map(|x| x.to_string())
            .boxed(),
        VariableType::Float64 => any::<f64>()
            .prop_filter("finite", |x| x.is_finite())
            .prop_map(|x| format!("{x:e}"))
            .boxed(),
        VariableType::Boolean => any::<bool>().prop_map(|b| b.to_string()).boxed(),
        VariableType::String => "[a-zA-Z0-9 _.:-]{0,12}"
            .prop_map(|s| s.trim().to_string())
            .boxed(),
        VariableType::Binary => proptest::collection::vec(any::<u8>(), 0..6)
            .prop_map(|b| b.iter().map(|x| format!("{x:02x}")).collect())
            .boxed(),
        k => {
            let (lo, hi) = k.integer_range().unwrap();
            (lo..=hi).prop_map(|i| i.to_string()).boxed()
        }
    }
}

fn gen_var() -> impl Strategy<Value = GenVar> {
    (
        0..KINDS.len(),
        prop_oneof![
            Just(Causality::Parameter),
            Just(Causality::Input),
            Just(Causality::Output),
            Just(Causality::Local)
        ],
        proptest::collection::vec(1u64..4, 0..3),
    )
        .prop_flat_map(|(k, causality, dims)| {
            let kind = KINDS[k];
            let n: u64 = dims.iter().product();
            let with_start = matches!(causality, Causality::Parameter | Causality::Input);
            let count = if with_start { n as usize } else { 0 };
            proptest::collection::vec(value_of(kind), count).prop_map(move |start| GenVar {
                kind,
                causality,
                dims: dims.clone(),
                start,
            })
        })
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
}

/// The XML of generated variables (Strings and Binaries start as <Start> children).
fn write_xml(vars: &[GenVar]) -> String {
    let mut body = String::new();
    for (i, v) in vars.iter().enumerate() {
        let children_start = matches!(v.kind, VariableType::String | VariableType::Binary);
        let mut attrs = format!(
            r#"name="v{i}" valueReference="{}" causality="{}""#,
            i + 1,
            v.causality.as_str()
        );
        if v.causality == Causality::Parameter {
            attrs.push_str(r#" variability="fixed""#);
        }
        if !v.start.is_empty() && !children_start {
            attrs.push_str(&format!(r#" start="{}""#, escape(&v.start.join(" "))));
        }
        let mut inner: String = v
            .dims
            .iter()
            .map(|d| format!(r#"<Dimension start="{d}"/>"#))
            .collect();
        if children_start {
            for s in &v.start {
                inner.push_str(&format!(r#"<Start value="{}"/>"#, escape(s)));
            }
        }
        body.push_str(&format!("<{k} {attrs}>{inner}</{k}>\n", k = v.kind.name()));
    }
    format!(
        r#"<fmiModelDescription fmiVersion="3.0" modelName="gen" instantiationToken="t"><CoSimulation modelIdentifier="gen"/><ModelVariables>
{body}</ModelVariables></fmiModelDescription>"#
    )
}

/// 256 cases per property, or `HARPOON_FUZZ_CASES` for a long run (as `fuzz.rs`).
fn config() -> ProptestConfig {
    let cases = std::env::var("HARPOON_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256);
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn arbitrary_text_never_panics(s in "\\PC{0,300}") {
        let _ = ModelDescription::parse(&s);
        let _ = ModelDescription::parse(&format!("<fmiModelDescription fmiVersion=\"3.0\">{s}</fmiModelDescription>"));
    }

    #[test]
    fn perturbed_descriptions_never_panic(
        edits in proptest::collection::vec((any::<prop::sample::Index>(), 0u8..3, any::<char>()), 1..6)
    ) {
        let mut xml: Vec<char> = REFERENCE_STYLE.chars().collect();
        for (at, op, c) in edits {
            let i = at.index(xml.len());
            match op {
                0 => { xml.remove(i); }
                1 => xml.insert(i, c),
                _ => xml[i] = c,
            }
        }
        let text: String = xml.into_iter().collect();
        if let Ok(md) = ModelDescription::parse(&text) {
            for v in &md.model_variables {
                let _ = md.shape(v);
                let _ = md.element_count(v);
                let _ = md.range_of(v);
            }
        }
    }

    #[test]
    fn generated_descriptions_round_trip(vars in proptest::collection::vec(gen_var(), 0..12)) {
        let md = ModelDescription::parse(&write_xml(&vars)).unwrap();
        prop_assert_eq!(md.model_variables.len(), vars.len());
        for (i, (got, want)) in md.model_variables.iter().zip(&vars).enumerate() {
            prop_assert_eq!(&got.name, &format!("v{i}"));
            prop_assert_eq!(got.value_reference, i as u32 + 1);
            prop_assert_eq!(got.kind, want.kind);
            prop_assert_eq!(got.causality, want.causality);
            let dims: Vec<Dimension> = want.dims.iter().map(|&d| Dimension::Fixed(d)).collect();
            prop_assert_eq!(&got.dimensions, &dims);
            prop_assert_eq!(md.element_count(got), Some(want.dims.iter().product::<u64>()));
            prop_assert_eq!(&got.start, &want.start);
        }
    }
}
