//! An imported FMU of either standard: [`Fmu::open`] reads the archive's `fmiVersion` and
//! imports it with the FMI 2.0 ([`crate::fmi2`]) or FMI 3.0 ([`crate::fmi3`]) importer. What
//! the jobs (`simulate`, `run`, `sweep`, systems) need of an FMU beyond its units is here, so
//! that they do not depend on either standard.

use std::path::Path;

use crate::archive::ExtractedFmu;
use crate::error::{Error, Result};
use crate::fmi2::model_description::{DefaultExperiment, Variability};
use crate::fmi3::model_description::Causality as Causality3;
use crate::unit::{SimulationUnit, VariableType};

/// An imported FMU, FMI 2.0 or 3.0. Cheap to clone.
#[derive(Debug, Clone)]
pub enum Fmu {
    /// An FMI 2.0 Co-Simulation FMU.
    Fmi2(crate::fmi2::ImportedFmu),
    /// An FMI 3.0 Co-Simulation FMU.
    Fmi3(crate::fmi3::ImportedFmu),
}

/// What a variable's model description says, for sweeps and reports.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VariableInfo {
    /// The start value, as written (an array element's own).
    pub start: Option<String>,
    /// The unit of measure.
    pub unit: Option<String>,
    /// The description.
    pub description: Option<String>,
}

/// The `fmiVersion` of an extracted FMU's model description (empty if unreadable: the
/// importer then reports what is wrong).
fn fmi_version(dir: &Path) -> String {
    let Ok(xml) = std::fs::read_to_string(dir.join("modelDescription.xml")) else {
        return String::new();
    };
    roxmltree::Document::parse(&xml)
        .ok()
        .and_then(|d| d.root_element().attribute("fmiVersion").map(str::to_string))
        .unwrap_or_default()
}

/// A name `x[2,3]` split into the variable `x` and its 1-based indices.
fn split_element(name: &str) -> Option<(&str, Vec<u64>)> {
    let (base, rest) = name.split_once('[')?;
    let inner = rest.strip_suffix(']')?;
    let idx = inner
        .split(',')
        .map(|t| t.trim().parse().ok().filter(|&i| i >= 1))
        .collect::<Option<Vec<u64>>>()?;
    Some((base, idx))
}

impl Fmu {
    /// Extracts the FMU and imports it by its `fmiVersion` (2.x: FMI 2.0, 3.x: FMI 3.0; any other
    /// version is refused by the FMI 2.0 reader with what to do).
    pub fn open(path: impl AsRef<Path>) -> Result<Fmu> {
        let path = path.as_ref();
        let extracted = ExtractedFmu::extract(path)?;
        if fmi_version(extracted.path()).starts_with('3') {
            crate::fmi3::ImportedFmu::from_extracted(extracted, path).map(Fmu::Fmi3)
        } else {
            crate::fmi2::ImportedFmu::from_extracted(extracted, path).map(Fmu::Fmi2)
        }
    }

    /// A new instance as a unit called `name`.
    pub fn unit(&self, name: &str, logging: bool) -> Result<Box<dyn SimulationUnit>> {
        Ok(match self {
            Fmu::Fmi2(f) => Box::new(crate::unit::FmuUnit::new(f, name, logging)?),
            Fmu::Fmi3(f) => Box::new(crate::fmi3::FmuUnit::new(f, name, logging)?),
        })
    }

    /// The FMU file.
    #[must_use]
    pub fn path(&self) -> &Path {
        match self {
            Fmu::Fmi2(f) => f.path(),
            Fmu::Fmi3(f) => f.path(),
        }
    }

    /// The FMI 2.0 import, if it is one (SSP export writes FMI 2.0 connectors only).
    #[must_use]
    pub fn fmi2(&self) -> Option<&crate::fmi2::ImportedFmu> {
        match self {
            Fmu::Fmi2(f) => Some(f),
            Fmu::Fmi3(_) => None,
        }
    }

    /// `fmiVersion`.
    #[must_use]
    pub fn fmi_version(&self) -> &str {
        match self {
            Fmu::Fmi2(f) => &f.model_description().fmi_version,
            Fmu::Fmi3(f) => &f.model_description().fmi_version,
        }
    }

    /// `modelName`.
    #[must_use]
    pub fn model_name(&self) -> &str {
        match self {
            Fmu::Fmi2(f) => &f.model_description().model_name,
            Fmu::Fmi3(f) => &f.model_description().model_name,
        }
    }

    /// The build's identity: FMI 2.0's `guid`, FMI 3.0's `instantiationToken`.
    #[must_use]
    pub fn token(&self) -> &str {
        match self {
            Fmu::Fmi2(f) => &f.model_description().guid,
            Fmu::Fmi3(f) => &f.model_description().instantiation_token,
        }
    }

    /// `DefaultExperiment` (empty if none).
    #[must_use]
    pub fn default_experiment(&self) -> DefaultExperiment {
        match self {
            Fmu::Fmi2(f) => f.model_description().default_experiment.clone(),
            Fmu::Fmi3(f) => f.model_description().default_experiment.clone(),
        }
        .unwrap_or_default()
    }

    /// The model description's start, unit and description of a variable (an FMI 3.0 array
    /// element `x[i,j]`: its own start value).
    #[must_use]
    pub fn variable_info(&self, name: &str) -> Option<VariableInfo> {
        match self {
            Fmu::Fmi2(f) => {
                let v = f.model_description().variable(name)?;
                Some(VariableInfo {
                    start: v.attributes.start.clone(),
                    unit: v.attributes.unit.clone(),
                    description: v.description.clone(),
                })
            }
            Fmu::Fmi3(f) => {
                let md = f.model_description();
                let (v, element) = match md.variable(name) {
                    Some(v) => (v, 0),
                    None => {
                        let (base, idx) = split_element(name)?;
                        let v = md.variable(base)?;
                        let shape = md.shape(v)?;
                        if shape.len() != idx.len() || idx.iter().zip(&shape).any(|(i, n)| i > n) {
                            return None;
                        }
                        let flat = idx
                            .iter()
                            .zip(&shape)
                            .fold(0u64, |acc, (i, n)| acc * n + (i - 1));
                        (v, usize::try_from(flat).ok()?)
                    }
                };
                Some(VariableInfo {
                    start: v.start.get(element).or(v.start.first()).cloned(),
                    unit: md.unit_of(v),
                    description: v.description.clone(),
                })
            }
        }
    }

    /// Whether the input `name` is a continuous float (a CSV input of it is interpolated
    /// linearly when asked; others are held).
    #[must_use]
    pub fn is_continuous_float(&self, name: &str) -> bool {
        match self {
            Fmu::Fmi2(f) => f.model_description().variable(name).is_some_and(|v| {
                v.kind() == VariableType::Real && v.variability == Variability::Continuous
            }),
            Fmu::Fmi3(f) => {
                let md = f.model_description();
                let base = split_element(name).map_or(name, |(b, _)| b);
                md.variable(name).or(md.variable(base)).is_some_and(|v| {
                    matches!(v.kind, VariableType::Float32 | VariableType::Float64)
                        && v.variability == Variability::Continuous
                })
            }
        }
    }

    /// Checks a start value against the model description before instantiation (as
    /// [`crate::unit::check_start_value`] does for FMI 2.0; FMI 3.0 with its own defaults of
    /// `initial` and a structural parameter settable as a parameter).
    pub fn check_start_value(&self, unit: &str, name: &str, number: Option<f64>) -> Result<()> {
        let f = match self {
            Fmu::Fmi2(f) => {
                return crate::unit::check_start_value(f.model_description(), unit, name, number)
            }
            Fmu::Fmi3(f) => f,
        };
        let md = f.model_description();
        let base = split_element(name).map_or(name, |(b, _)| b);
        let Some(v) = md.variable(name).or(md.variable(base)) else {
            return Ok(());
        };
        let bad = |detail: String| Error::BadStart {
            unit: unit.into(),
            variable: name.into(),
            detail,
        };
        if v.kind == VariableType::Clock {
            return Err(bad(
                "an FMI 3.0 Clock cannot be given a start value (the bench exchanges no clocks)"
                    .into(),
            ));
        }
        let initial = v.effective_initial();
        let settable = v.variability != Variability::Constant
            && (v.causality == Causality3::Input
                || matches!(
                    initial,
                    Some(harpoon_fmi3_abi::Initial::Exact | harpoon_fmi3_abi::Initial::Approx)
                ));
        if !settable {
            return Err(bad(format!(
                "a {} {} variable (initial {}) cannot be given a start value; set a parameter or an input (see `harpoon-bench info`)",
                v.causality.as_str(),
                v.variability.as_str(),
                initial.map_or("none", |i| i.as_str())
            )));
        }
        let (min, max) = md.range_of(v);
        if let Some(x) = number {
            if min.is_some_and(|m| x < m) || max.is_some_and(|m| x > m) {
                let show = |b: Option<f64>| b.map_or("-".to_string(), |b| b.to_string());
                return Err(bad(format!(
                    "{x} is outside the model description's range [{}, {}]",
                    show(min),
                    show(max)
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn element_names_split_into_variable_and_indices() {
        assert_eq!(split_element("R[2,3]"), Some(("R", vec![2, 3])));
        assert_eq!(split_element("v[1]"), Some(("v", vec![1])));
        assert_eq!(split_element("v[0]"), None);
        assert_eq!(split_element("v[a]"), None);
        assert_eq!(split_element("v"), None);
    }
}

/// What `harpoon-bench info` shows of an FMU of either standard.
#[derive(Debug, Clone)]
pub enum Listing {
    /// An FMI 2.0 FMU.
    Fmi2(crate::fmi2::import::FmuListing),
    /// An FMI 3.0 FMU.
    Fmi3(crate::fmi3::import::FmuListing),
}

/// Reads an FMU's model description and platforms without loading its binary (works for an
/// FMU built for another platform), by its `fmiVersion`.
pub fn inspect(path: &Path) -> Result<Listing> {
    let extracted = ExtractedFmu::extract(path)?;
    if fmi_version(extracted.path()).starts_with('3') {
        crate::fmi3::import::inspect_extracted(&extracted, path).map(Listing::Fmi3)
    } else {
        drop(extracted);
        crate::fmi2::import::inspect(path).map(Listing::Fmi2)
    }
}
