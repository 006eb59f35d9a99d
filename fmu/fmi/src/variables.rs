//! The variable table: one entry per FMU variable, the single source for the getters/setters of
//! the shared layer and for the generated `modelDescription.xml`.
//!
//! A model `M` lists its variables as a `static` slice of [`Variable<M>`]. Each entry carries the
//! modelDescription attributes (name, value reference, causality, variability, initial, unit,
//! description) and typed accessors: `get` reads the value from the model (`None` when it is not
//! available yet, e.g. an output before initialization), `set` writes it (`None` for variables
//! the environment may not set). Start values are not repeated in the table: they are what `get`
//! returns on a freshly created model ([`crate::Model::new`]), so the XML's `start` attributes
//! and the instance's start values cannot disagree.

pub use harpoon_fmi2_abi::{Causality, Initial, Variability};

/// The FMI base type of a variable, with its typed accessors.
pub enum Accessor<M> {
    /// `Real`.
    Real {
        /// Reads the value.
        get: fn(&M) -> Option<f64>,
        /// Writes the value (already checked to be finite and within `min`/`max`).
        set: Option<fn(&mut M, f64)>,
        /// `min` attribute.
        min: Option<f64>,
        /// `max` attribute.
        max: Option<f64>,
    },
    /// `Integer`.
    Integer {
        /// Reads the value.
        get: fn(&M) -> Option<i32>,
        /// Writes the value (already checked to be within `min`/`max`).
        set: Option<fn(&mut M, i32)>,
        /// `min` attribute.
        min: Option<i32>,
        /// `max` attribute.
        max: Option<i32>,
    },
    /// `Boolean`.
    Boolean {
        /// Reads the value.
        get: fn(&M) -> Option<bool>,
        /// Writes the value.
        set: Option<fn(&mut M, bool)>,
    },
    /// `String`.
    String {
        /// Reads the value.
        get: fn(&M) -> Option<String>,
        /// Writes the value.
        set: Option<fn(&mut M, &str)>,
    },
}

/// The base type of a variable, without accessors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaseType {
    /// `Real`.
    Real,
    /// `Integer`.
    Integer,
    /// `Boolean`.
    Boolean,
    /// `String`.
    String,
}

impl BaseType {
    /// The element name in the FMI 2.0 modelDescription.xml.
    pub fn as_str(self) -> &'static str {
        match self {
            BaseType::Real => "Real",
            BaseType::Integer => "Integer",
            BaseType::Boolean => "Boolean",
            BaseType::String => "String",
        }
    }

    /// The FMI 3.0 type: `Float64`, `Int32`, `Boolean`, `String` (the element name in its
    /// modelDescription.xml and the `fmi3Get*`/`fmi3Set*` suffix).
    pub fn fmi3_name(self) -> &'static str {
        match self {
            BaseType::Real => "Float64",
            BaseType::Integer => "Int32",
            BaseType::Boolean => "Boolean",
            BaseType::String => "String",
        }
    }
}

impl<M> Accessor<M> {
    /// The base type.
    pub fn base_type(&self) -> BaseType {
        match self {
            Accessor::Real { .. } => BaseType::Real,
            Accessor::Integer { .. } => BaseType::Integer,
            Accessor::Boolean { .. } => BaseType::Boolean,
            Accessor::String { .. } => BaseType::String,
        }
    }

    /// Whether the environment may set the variable at all.
    pub fn settable(&self) -> bool {
        match self {
            Accessor::Real { set, .. } => set.is_some(),
            Accessor::Integer { set, .. } => set.is_some(),
            Accessor::Boolean { set, .. } => set.is_some(),
            Accessor::String { set, .. } => set.is_some(),
        }
    }
}

/// One FMU variable.
pub struct Variable<M> {
    /// Unique name (`variableNamingConvention = "flat"`).
    pub name: &'static str,
    /// Unique value reference.
    pub value_reference: u32,
    /// One-line description.
    pub description: &'static str,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// `initial`, or `None` where the attribute is not allowed (inputs).
    pub initial: Option<Initial>,
    /// Unit name (Real only), defined in the model's [`UnitDefinition`]s.
    pub unit: Option<&'static str>,
    /// Base type and accessors.
    pub accessor: Accessor<M>,
}

impl<M> Variable<M> {
    /// Whether modelDescription.xml gives this variable a start value (FMI 2.0: initial exact or
    /// approx, or causality input).
    pub fn has_start(&self) -> bool {
        self.causality == Causality::Input
            || matches!(self.initial, Some(Initial::Exact) | Some(Initial::Approx))
    }
}

/// A unit in `UnitDefinitions`: its name and the SI base-unit exponents
/// `(kg, m, s, A, K, mol, cd, rad)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitDefinition {
    /// Unit name as used by variables.
    pub name: &'static str,
    /// Exponents of kg, m, s, A, K, mol, cd, rad.
    pub exponents: [i32; 8],
}

impl UnitDefinition {
    /// Names of the base-unit attributes in exponent order.
    pub const BASE_UNITS: [&'static str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];

    /// A unit from its exponents of kg, m, s and rad (the only ones this project needs).
    pub const fn new(name: &'static str, kg: i32, m: i32, s: i32, rad: i32) -> Self {
        UnitDefinition {
            name,
            exponents: [kg, m, s, 0, 0, 0, 0, rad],
        }
    }
}

/// `DefaultExperiment`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DefaultExperiment {
    /// `startTime` (s).
    pub start_time: f64,
    /// `stopTime` (s).
    pub stop_time: f64,
    /// `stepSize` (s): the suggested communication step.
    pub step_size: f64,
}

/// Direct dependencies of outputs on inputs (`ModelStructure/Outputs`, FMI 2.0 section 2.2.8):
/// each of `outputs` may depend directly on each of `inputs` at the same communication point.
/// An output in no group depends on no input (it changes only through `fmi2DoStep`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedthrough {
    /// Output names.
    pub outputs: &'static [&'static str],
    /// Input names they depend on.
    pub inputs: &'static [&'static str],
}

/// Value reference -> position in the variable table: a direct table when the references are
/// dense (the usual numbering from 0), else a sorted list searched by bisection. Every
/// `fmi2Get*`/`fmi2Set*` value goes through it, so it must cost a few instructions, not a hash.
#[derive(Debug, Clone)]
pub enum VrIndex {
    /// `table[vr]` is the position, or `u32::MAX`.
    Dense(Vec<u32>),
    /// `(vr, position)` sorted by `vr`.
    Sorted(Vec<(u32, u32)>),
}

impl VrIndex {
    /// The index of the references in table order (the first of duplicates wins).
    pub fn new(vrs: impl Iterator<Item = u32> + Clone) -> Self {
        let count = vrs.clone().count();
        let max = vrs.clone().max().unwrap_or(0) as usize;
        if max < 4 * count + 1024 {
            let mut table = vec![u32::MAX; max + 1];
            for (i, vr) in vrs.enumerate() {
                let slot = &mut table[vr as usize];
                if *slot == u32::MAX {
                    *slot = i as u32;
                }
            }
            VrIndex::Dense(table)
        } else {
            let mut pairs: Vec<(u32, u32)> =
                vrs.enumerate().map(|(i, vr)| (vr, i as u32)).collect();
            // Stable: among equal references the first position stays first.
            pairs.sort_by_key(|&(vr, _)| vr);
            pairs.dedup_by_key(|&mut (vr, _)| vr);
            VrIndex::Sorted(pairs)
        }
    }

    /// The position of `vr` in the table, if it is there.
    pub fn get(&self, vr: u32) -> Option<usize> {
        match self {
            VrIndex::Dense(table) => table
                .get(vr as usize)
                .filter(|&&i| i != u32::MAX)
                .map(|&i| i as usize),
            VrIndex::Sorted(pairs) => pairs
                .binary_search_by_key(&vr, |&(v, _)| v)
                .ok()
                .map(|k| pairs[k].1 as usize),
        }
    }
}

/// A variable as every `fmi*Get*`/`fmi*Set*` value needs it, resolved once per model: the
/// table entry and what the calls would otherwise derive from it per value (its base type,
/// the phases it may be set in, whether reading it needs the model).
pub struct Slot<M: 'static> {
    /// The table entry.
    pub variable: &'static Variable<M>,
    /// Its base type.
    pub base: BaseType,
    /// The phases ([`crate::instance::Phase::bit`]) in which the environment may set it
    /// (0 for variables without a setter; see [`crate::calls::settable_in`]).
    pub settable_in: u8,
    /// Reading it needs the model (neither a parameter nor an input).
    pub calculated: bool,
}

impl<M> Clone for Slot<M> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<M> Copy for Slot<M> {}

impl<M> Slot<M> {
    fn new(variable: &'static Variable<M>) -> Self {
        let settable_in = if variable.accessor.settable() {
            crate::instance::Phase::ALL
                .iter()
                .filter(|p| crate::calls::settable_in(variable, **p))
                .fold(0, |bits, p| bits | p.bit())
        } else {
            0
        };
        Slot {
            variable,
            base: variable.accessor.base_type(),
            settable_in,
            calculated: !matches!(variable.causality, Causality::Parameter | Causality::Input),
        }
    }
}

/// Value reference -> [`Slot`], laid out as the [`VrIndex`] of the table: a direct table of
/// slots (an absent reference is `None`), or the sorted pairs. Built once per model
/// ([`ModelInfo::slots`]); a call looks up all its values in the one table.
pub struct SlotTable<M: 'static>(Slots<M>);

enum Slots<M: 'static> {
    Dense(Box<[Option<Slot<M>>]>),
    Sorted(Box<[(u32, Slot<M>)]>),
}

impl<M> SlotTable<M> {
    fn new(variables: &'static [Variable<M>]) -> Self {
        SlotTable(
            match VrIndex::new(variables.iter().map(|v| v.value_reference)) {
                VrIndex::Dense(table) => Slots::Dense(
                    table
                        .iter()
                        .map(|&i| (i != u32::MAX).then(|| Slot::new(&variables[i as usize])))
                        .collect(),
                ),
                VrIndex::Sorted(pairs) => Slots::Sorted(
                    pairs
                        .iter()
                        .map(|&(vr, i)| (vr, Slot::new(&variables[i as usize])))
                        .collect(),
                ),
            },
        )
    }

    /// The slot of `vr`, if a variable has that value reference (the first one).
    #[inline]
    pub fn get(&self, vr: u32) -> Option<&Slot<M>> {
        match &self.0 {
            Slots::Dense(table) => table.get(vr as usize).and_then(Option::as_ref),
            Slots::Sorted(pairs) => pairs
                .binary_search_by_key(&vr, |&(v, _)| v)
                .ok()
                .map(|k| &pairs[k].1),
        }
    }
}

/// Everything static about a model: identity, capabilities are fixed by the layer.
pub struct ModelInfo<M: 'static> {
    /// `modelName` and `modelIdentifier` (the shared library's name).
    pub model_identifier: &'static str,
    /// Model description.
    pub description: &'static str,
    /// `version` of the model.
    pub version: &'static str,
    /// Units used by the variables.
    pub units: &'static [UnitDefinition],
    /// `DefaultExperiment`.
    pub default_experiment: DefaultExperiment,
    /// The variables, in modelDescription order.
    pub variables: &'static [Variable<M>],
    /// Which outputs depend directly on which inputs (computed from the inputs as set, without a
    /// step: a sampled controller); empty for a model whose inputs act only through
    /// `fmi2DoStep` (a plant).
    pub feedthrough: &'static [Feedthrough],
    /// Extra sections of `documentation/index.html` (an HTML fragment; empty for none).
    pub documentation: &'static str,
    /// Value reference -> slot of `variables`, built on first use.
    slots: std::sync::OnceLock<SlotTable<M>>,
    /// FMI 2.0 GUID, derived from the generated XML on first use.
    pub guid: std::sync::OnceLock<String>,
    /// FMI 3.0 instantiation token, derived from the generated XML on first use.
    pub token: std::sync::OnceLock<String>,
}

impl<M: 'static> ModelInfo<M> {
    /// A model's info (`feedthrough`: see [`Feedthrough`]; `documentation`: extra sections of
    /// `documentation/index.html`, HTML); the value-reference slots and `guid` are computed lazily.
    // A const constructor of a static table: each argument is one named static of the model
    // crate, and a builder cannot be const (the lazy cells cannot be dropped at compile time).
    #[allow(clippy::too_many_arguments)]
    pub const fn new(
        model_identifier: &'static str,
        description: &'static str,
        version: &'static str,
        units: &'static [UnitDefinition],
        default_experiment: DefaultExperiment,
        variables: &'static [Variable<M>],
        feedthrough: &'static [Feedthrough],
        documentation: &'static str,
    ) -> Self {
        ModelInfo {
            model_identifier,
            description,
            version,
            units,
            default_experiment,
            variables,
            feedthrough,
            documentation,
            slots: std::sync::OnceLock::new(),
            guid: std::sync::OnceLock::new(),
            token: std::sync::OnceLock::new(),
        }
    }

    /// The inputs output `name` depends on directly, in table order.
    pub fn dependencies(&self, name: &str) -> Vec<&'static str> {
        self.variables
            .iter()
            .filter(|v| v.causality == Causality::Input)
            .map(|v| v.name)
            .filter(|input| {
                self.feedthrough
                    .iter()
                    .any(|f| f.outputs.contains(&name) && f.inputs.contains(input))
            })
            .collect()
    }

    /// The variable with value reference `vr`, if any (the first one of that reference).
    #[inline]
    pub fn variable(&self, vr: u32) -> Option<&'static Variable<M>> {
        self.slot(vr).map(|s| s.variable)
    }

    /// The [`Slot`] of value reference `vr`, if any (the first variable of that reference): a
    /// few instructions, for every value of every `fmi*Get*`/`fmi*Set*` call.
    #[inline]
    pub fn slot(&self, vr: u32) -> Option<&Slot<M>> {
        self.slots().get(vr)
    }

    /// The value-reference table of the variables, built on first use.
    #[inline]
    pub fn slots(&self) -> &SlotTable<M> {
        self.slots.get_or_init(|| SlotTable::new(self.variables))
    }

    /// The variable named `name`, if any.
    pub fn variable_by_name(&self, name: &str) -> Option<&Variable<M>> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The FMU variables behind a model parameter called `field`, for error messages: the
    /// variable of that name, else `{prefix}{field}` for the first prefix that names one, else
    /// every `{field}_*` (or `{prefix}{field}_*`) component, e.g. `J_body (J_body_xx, J_body_yy,
    /// J_body_zz)`; the field itself when nothing matches.
    pub fn parameter_names(&self, field: &str, prefixes: &[&str]) -> String {
        let candidates: Vec<String> = std::iter::once(field.to_string())
            .chain(prefixes.iter().map(|p| format!("{p}{field}")))
            .collect();
        for c in &candidates {
            if self.variable_by_name(c).is_some() {
                return c.clone();
            }
        }
        for c in &candidates {
            let stem = format!("{c}_");
            let parts: Vec<&str> = self
                .variables
                .iter()
                .map(|v| v.name)
                .filter(|n| n.starts_with(&stem))
                .collect();
            if !parts.is_empty() {
                return format!("{c} ({})", parts.join(", "));
            }
        }
        field.to_string()
    }

    /// Checks the table's internal consistency: unique names and value references, units
    /// defined, legal causality/variability/initial combinations, Real-only continuity, setters
    /// where the causality needs them. Returns every problem found.
    pub fn check(&self) -> Vec<String> {
        let mut problems = Vec::new();
        let mut names = std::collections::HashSet::new();
        let mut vrs = std::collections::HashSet::new();
        for v in self.variables {
            if !names.insert(v.name) {
                problems.push(format!("duplicate variable name {}", v.name));
            }
            if !vrs.insert(v.value_reference) {
                problems.push(format!(
                    "duplicate value reference {} ({})",
                    v.value_reference, v.name
                ));
            }
            if let Some(u) = v.unit {
                if !self.units.iter().any(|d| d.name == u) {
                    problems.push(format!("{}: unit {u} not in the unit definitions", v.name));
                }
                if v.accessor.base_type() != BaseType::Real {
                    problems.push(format!("{}: only Real variables have units", v.name));
                }
            }
            if v.variability == Variability::Continuous && v.accessor.base_type() != BaseType::Real
            {
                problems.push(format!("{}: only Real variables can be continuous", v.name));
            }
            let legal = matches!(
                (v.causality, v.variability, v.initial),
                (
                    Causality::Parameter,
                    Variability::Fixed | Variability::Tunable,
                    Some(Initial::Exact)
                ) | (
                    Causality::CalculatedParameter,
                    Variability::Fixed | Variability::Tunable,
                    Some(Initial::Calculated | Initial::Approx)
                ) | (
                    Causality::Input,
                    Variability::Discrete | Variability::Continuous,
                    None
                ) | (
                    Causality::Output,
                    Variability::Discrete | Variability::Continuous,
                    Some(Initial::Calculated | Initial::Exact | Initial::Approx)
                ) | (Causality::Local, _, Some(_))
            );
            if !legal {
                problems.push(format!(
                    "{}: illegal combination causality {:?}, variability {:?}, initial {:?}",
                    v.name, v.causality, v.variability, v.initial
                ));
            }
            let wants_setter = matches!(v.causality, Causality::Parameter | Causality::Input);
            if wants_setter != v.accessor.settable() {
                problems.push(format!(
                    "{}: a setter is needed exactly for parameters and inputs",
                    v.name
                ));
            }
        }
        for f in self.feedthrough {
            for (names, causality) in [(f.outputs, Causality::Output), (f.inputs, Causality::Input)]
            {
                for n in names {
                    if !self
                        .variable_by_name(n)
                        .is_some_and(|v| v.causality == causality)
                    {
                        problems.push(format!(
                            "feedthrough names {n}, which is not an {}",
                            causality.as_str()
                        ));
                    }
                }
            }
        }
        problems
    }
}

#[cfg(test)]
mod tests {
    use super::VrIndex;

    #[test]
    fn value_reference_index_finds_the_first_of_each_reference_in_both_layouts() {
        let dense = [0u32, 1, 2, 5, 1, 7];
        let sparse = [10u32, 4_000_000_000, 7, 10, 123_456];
        for vrs in [&dense[..], &sparse[..]] {
            let index = VrIndex::new(vrs.iter().copied());
            assert_eq!(
                matches!(index, VrIndex::Dense(_)),
                vrs == &dense[..],
                "layout for {vrs:?}"
            );
            for (i, &vr) in vrs.iter().enumerate() {
                let first = vrs.iter().position(|&v| v == vr).unwrap();
                assert_eq!(index.get(vr), Some(first), "vr {vr} (position {i})");
            }
            for absent in [3u32, 6, 8, 11, 999_999, u32::MAX] {
                assert_eq!(index.get(absent), None, "vr {absent}");
            }
        }
        assert_eq!(VrIndex::new(std::iter::empty()).get(0), None);
    }
}
