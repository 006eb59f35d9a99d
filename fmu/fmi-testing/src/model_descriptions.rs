//! The FMI 2.0 and FMI 3.0 modelDescriptions of one FMU describe the same variables: read both
//! back (roxmltree) and compare them variable by variable.

use std::collections::BTreeMap;

/// What both standards say about one variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Described {
    /// Value reference.
    pub value_reference: u32,
    /// The FMI 3.0 type name (`Float64`, `Int32`, `Boolean`, `String`).
    pub type_name: String,
    /// `causality`.
    pub causality: String,
    /// `variability`.
    pub variability: String,
    /// `initial`, as written.
    pub initial: Option<String>,
    /// `start`, as written.
    pub start: Option<String>,
    /// `unit`.
    pub unit: Option<String>,
    /// `min`.
    pub min: Option<String>,
    /// `max`.
    pub max: Option<String>,
    /// The inputs an output depends on, by name (`None`: not an output).
    pub dependencies: Option<Vec<String>>,
}

fn attribute(node: roxmltree::Node, name: &str) -> Option<String> {
    node.attribute(name).map(str::to_string)
}

/// The variables of an FMI 2.0 modelDescription by name.
pub fn fmi2_variables(xml: &str) -> Result<BTreeMap<String, Described>, String> {
    let doc = roxmltree::Document::parse(xml).map_err(|e| e.to_string())?;
    let scalars: Vec<roxmltree::Node> = doc
        .descendants()
        .filter(|n| n.has_tag_name("ScalarVariable"))
        .collect();
    let mut out = BTreeMap::new();
    for v in &scalars {
        let typed = v
            .children()
            .find(|c| c.is_element())
            .ok_or("ScalarVariable without type")?;
        let type_name = match typed.tag_name().name() {
            "Real" => "Float64",
            "Integer" => "Int32",
            other => other,
        };
        out.insert(
            attribute(*v, "name").ok_or("no name")?,
            Described {
                value_reference: v
                    .attribute("valueReference")
                    .and_then(|s| s.parse().ok())
                    .ok_or("bad valueReference")?,
                type_name: type_name.to_string(),
                causality: attribute(*v, "causality").unwrap_or_else(|| "local".into()),
                variability: attribute(*v, "variability").unwrap_or_else(|| "continuous".into()),
                initial: attribute(*v, "initial"),
                start: attribute(typed, "start"),
                unit: attribute(typed, "unit"),
                min: attribute(typed, "min"),
                max: attribute(typed, "max"),
                dependencies: None,
            },
        );
    }
    let names: Vec<String> = scalars
        .iter()
        .map(|v| attribute(*v, "name").unwrap_or_default())
        .collect();
    for unknown in doc
        .descendants()
        .filter(|n| n.has_tag_name("Outputs"))
        .flat_map(|o| o.children().filter(|c| c.has_tag_name("Unknown")))
    {
        let index: usize = unknown
            .attribute("index")
            .and_then(|s| s.parse().ok())
            .ok_or("bad index")?;
        let dependencies = unknown
            .attribute("dependencies")
            .unwrap_or("")
            .split_whitespace()
            .map(|d| d.parse::<usize>().map(|i| names[i - 1].clone()))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| e.to_string())?;
        let name = &names[index - 1];
        out.get_mut(name).ok_or("unknown output")?.dependencies = Some(dependencies);
    }
    Ok(out)
}

/// The variables of an FMI 3.0 modelDescription by name (the independent variable included).
pub fn fmi3_variables(xml: &str) -> Result<BTreeMap<String, Described>, String> {
    let doc = roxmltree::Document::parse(xml).map_err(|e| e.to_string())?;
    let list = doc
        .descendants()
        .find(|n| n.has_tag_name("ModelVariables"))
        .ok_or("no ModelVariables")?;
    let mut out = BTreeMap::new();
    let mut by_vr = BTreeMap::new();
    for v in list.children().filter(|c| c.is_element()) {
        let start = match v.tag_name().name() {
            "String" => v
                .children()
                .find(|c| c.has_tag_name("Start"))
                .and_then(|s| attribute(s, "value")),
            _ => attribute(v, "start"),
        };
        let name = attribute(v, "name").ok_or("no name")?;
        let value_reference = v
            .attribute("valueReference")
            .and_then(|s| s.parse().ok())
            .ok_or("bad valueReference")?;
        if let Some(other) = by_vr.insert(value_reference, name.clone()) {
            return Err(format!(
                "{name} and {other} share value reference {value_reference}"
            ));
        }
        out.insert(
            name,
            Described {
                value_reference,
                type_name: v.tag_name().name().to_string(),
                causality: attribute(v, "causality").unwrap_or_else(|| "local".into()),
                variability: attribute(v, "variability").unwrap_or_else(|| "continuous".into()),
                initial: attribute(v, "initial"),
                start,
                unit: attribute(v, "unit"),
                min: attribute(v, "min"),
                max: attribute(v, "max"),
                dependencies: None,
            },
        );
    }
    for output in doc.descendants().filter(|n| n.has_tag_name("Output")) {
        let vr: u32 = output
            .attribute("valueReference")
            .and_then(|s| s.parse().ok())
            .ok_or("bad valueReference")?;
        let dependencies = output
            .attribute("dependencies")
            .unwrap_or("")
            .split_whitespace()
            .map(|d| {
                d.parse::<u32>()
                    .ok()
                    .and_then(|vr| by_vr.get(&vr).cloned())
                    .ok_or(format!("dependency {d} is no variable"))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let name = by_vr.get(&vr).ok_or("unknown output")?.clone();
        out.get_mut(&name).ok_or("unknown output")?.dependencies = Some(dependencies);
    }
    Ok(out)
}

/// Compares the two: every FMI 2.0 variable is in FMI 3.0 with the same value reference,
/// type, causality, variability, start, unit, range and output dependencies (`initial` as
/// written, except that FMI 3.0 leaves inputs' default `exact` implicit), and FMI 3.0 adds only
/// the independent variable `time`. Returns every difference.
pub fn compare(fmi2_xml: &str, fmi3_xml: &str) -> Result<(), Vec<String>> {
    let (two, mut three) = match (fmi2_variables(fmi2_xml), fmi3_variables(fmi3_xml)) {
        (Ok(a), Ok(b)) => (a, b),
        (a, b) => return Err(vec![format!("{:?} {:?}", a.err(), b.err())]),
    };
    let mut problems = Vec::new();
    match three.remove("time") {
        Some(t) if t.causality == "independent" && t.type_name == "Float64" => {}
        other => problems.push(format!("FMI 3.0 independent variable time: {other:?}")),
    }
    for (name, v2) in &two {
        match three.remove(name) {
            Some(v3) if v3 == *v2 => {}
            Some(v3) => problems.push(format!("{name}: FMI 2.0 {v2:?}, FMI 3.0 {v3:?}")),
            None => problems.push(format!("{name}: missing in FMI 3.0")),
        }
    }
    problems.extend(three.keys().map(|n| format!("{n}: only in FMI 3.0")));
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems)
    }
}
