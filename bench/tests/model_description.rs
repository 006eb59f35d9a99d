//! The lenient modelDescription reader: what it keeps, what it refuses, and how it says so.

use harpoon_bench::fmi2::model_description::{Causality, Initial, Variability, VariableType};
use harpoon_bench::fmi2::ModelDescription;
use harpoon_bench::unit::unit_variables;

fn md(vars: &str, structure: &str) -> String {
    format!(
        r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{{g}}" author="a" futureAttr="1">
  <CoSimulation modelIdentifier="m" canGetAndSetFMUstate="1"/>
  <Future><Element/></Future>
  <ModelVariables>{vars}</ModelVariables>
  <ModelStructure>{structure}</ModelStructure>
</fmiModelDescription>"#
    )
}

#[test]
fn keeps_attributes_and_defaults() {
    let text = md(
        r#"<ScalarVariable name="u" valueReference="1" causality="input"><Real start="2.5" min="-1" max="3" nominal="2" unit="m"/></ScalarVariable>
           <ScalarVariable name="y" valueReference="2" causality="output" variability="discrete" initial="calculated" canHandleMultipleSetPerTimeInstant="false"><Enumeration declaredType="Mode"/></ScalarVariable>
           <ScalarVariable name="z" valueReference="3" causality="output"><Real derivative="1" reinit="true"/></ScalarVariable>
           <ScalarVariable name="l" valueReference="4"><String/></ScalarVariable>"#,
        r#"<Outputs><Unknown index="2" dependencies="1" dependenciesKind="discrete"/><Unknown index="3"/></Outputs>"#,
    );
    let m = ModelDescription::parse(&text).unwrap();
    assert_eq!(m.author.as_deref(), Some("a"));
    assert!(m.co_simulation.as_ref().unwrap().can_get_and_set_fmu_state);
    let u = &m.model_variables[0];
    assert_eq!(
        (u.causality, u.variability),
        (Causality::Input, Variability::Continuous)
    );
    assert_eq!(
        (u.attributes.min, u.attributes.max, u.attributes.nominal),
        (Some(-1.0), Some(3.0), Some(2.0))
    );
    let y = &m.model_variables[1];
    assert_eq!(y.kind(), VariableType::Enumeration);
    assert_eq!(y.initial, Some(Initial::Calculated));
    assert_eq!(y.can_handle_multiple_set_per_time_instant, Some(false));
    assert_eq!(m.model_variables[2].attributes.derivative, Some(1));
    assert_eq!(m.model_variables[3].causality, Causality::Local);
    assert_eq!(
        m.model_structure.outputs[0].dependencies_kind.as_deref(),
        Some(&["discrete".to_string()][..])
    );
    // Feedthrough: y depends on u (declared); z has no dependencies attribute: all inputs.
    let vars = unit_variables(&m);
    assert_eq!(vars[1].feedthrough, vec![0]);
    assert_eq!(vars[2].feedthrough, vec![0]);
    assert_eq!(vars[1].kind, VariableType::Integer);
}

#[test]
fn refuses_bad_values_with_line_and_name() {
    let cases = [
        (
            r#"<ScalarVariable name="a" valueReference="x"><Real/></ScalarVariable>"#,
            "valueReference=\"x\" is not a non-negative integer",
        ),
        (
            r#"<ScalarVariable name="a" valueReference="1" causality="sideways"><Real/></ScalarVariable>"#,
            "variable 'a': unknown causality=\"sideways\"",
        ),
        (
            r#"<ScalarVariable name="a" valueReference="1"><Real start="fast"/></ScalarVariable>"#,
            "start=\"fast\" is not a valid Real value",
        ),
        (
            r#"<ScalarVariable name="a" valueReference="1"/>"#,
            "variable 'a' has no Real/Integer/Boolean/String/Enumeration element",
        ),
        (
            r#"<ScalarVariable valueReference="1"><Real/></ScalarVariable>"#,
            "lacks the required attribute 'name'",
        ),
    ];
    for (vars, needle) in cases {
        let err = ModelDescription::parse(&md(vars, ""))
            .unwrap_err()
            .to_string();
        assert!(err.contains(needle) && err.contains("line"), "{err}");
    }
    let err = ModelDescription::parse(&md("", r#"<Outputs><Unknown index="7"/></Outputs>"#))
        .unwrap_err()
        .to_string();
    assert!(err.contains("outside ModelVariables"), "{err}");
    let err = ModelDescription::parse("<other/>").unwrap_err().to_string();
    assert!(err.contains("expected <fmiModelDescription>"), "{err}");
}
