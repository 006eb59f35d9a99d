//! The unit interface: anything the master can step. An imported FMU ([`FmuUnit`]) and the
//! hardware-in-the-loop unit ([`crate::hil::HilUnit`]) implement it.
//!
//! Call sequence (as libcosim's `slave`): [`SimulationUnit::setup`], start values via `set_*`,
//! [`SimulationUnit::enter_initialization`], [`SimulationUnit::exit_initialization`], then any
//! number of `set_*` / [`SimulationUnit::do_step`] / `get_*`, and finally
//! [`SimulationUnit::terminate`]. State save/restore is optional
//! ([`SimulationUnit::can_save_state`]).

use crate::error::{Error, Result};
use crate::fmi2::model_description::{Causality, ModelDescription};
use crate::fmi2::{FmuStateHandle, ImportedFmu, Instance, StepStatus};

/// The type of a variable, for either standard: FMI 2.0's `Real`, `Integer`, `Boolean`,
/// `String`, `Enumeration` and FMI 3.0's `Float32` ... `UInt64`, `Binary`, `Clock` (an FMI 3.0
/// `Boolean` or `String` is [`VariableType::Boolean`], [`VariableType::String`]).
///
/// Values cross the [`SimulationUnit`] interface through four carriers, the FMI 2.0 types
/// ([`VariableType::access_type`]), each chosen so that it holds every value of the type
/// exactly: `Real` (f64) carries Float32, Float64 and UInt32; `Integer` (i32) carries Int8 ...
/// Int32 and UInt8, UInt16; `String` carries Int64 and UInt64 (decimal text) and Binary
/// (lower-case hex). A unit converts between a carrier and its variable's type and refuses a
/// value the type cannot hold, so nothing is rounded or wrapped on the way.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub enum VariableType {
    /// FMI 2.0 `Real` (f64).
    #[default]
    Real,
    /// FMI 2.0 `Integer` (i32).
    Integer,
    /// `Boolean` (both standards).
    Boolean,
    /// `String` (both standards).
    String,
    /// FMI 2.0 `Enumeration` (accessed as Integer). An FMI 3.0 enumeration is exchanged as
    /// [`VariableType::Int64`].
    Enumeration,
    /// FMI 3.0 `Float32`.
    Float32,
    /// FMI 3.0 `Float64` (the values of FMI 2.0 `Real`).
    Float64,
    /// FMI 3.0 `Int8`.
    Int8,
    /// FMI 3.0 `UInt8`.
    UInt8,
    /// FMI 3.0 `Int16`.
    Int16,
    /// FMI 3.0 `UInt16`.
    UInt16,
    /// FMI 3.0 `Int32` (the values of FMI 2.0 `Integer`).
    Int32,
    /// FMI 3.0 `UInt32`.
    UInt32,
    /// FMI 3.0 `Int64`.
    Int64,
    /// FMI 3.0 `UInt64`.
    UInt64,
    /// FMI 3.0 `Binary` (bytes; carried as hex text).
    Binary,
    /// FMI 3.0 `Clock`: read from model descriptions, not exchanged (the bench has no event
    /// mode).
    Clock,
}

impl VariableType {
    /// The carrier through which values are exchanged (type docs): one of `Real`, `Integer`,
    /// `Boolean`, `String`.
    #[must_use]
    pub fn access_type(self) -> VariableType {
        use VariableType as T;
        match self {
            T::Real | T::Float32 | T::Float64 | T::UInt32 => T::Real,
            T::Integer | T::Enumeration | T::Int8 | T::UInt8 | T::Int16 | T::UInt16 | T::Int32 => {
                T::Integer
            }
            T::Boolean | T::Clock => T::Boolean,
            T::String | T::Int64 | T::UInt64 | T::Binary => T::String,
        }
    }

    /// The XML element name.
    #[must_use]
    pub fn name(self) -> &'static str {
        use VariableType as T;
        match self {
            T::Real => "Real",
            T::Integer => "Integer",
            T::Boolean => "Boolean",
            T::String => "String",
            T::Enumeration => "Enumeration",
            T::Float32 => "Float32",
            T::Float64 => "Float64",
            T::Int8 => "Int8",
            T::UInt8 => "UInt8",
            T::Int16 => "Int16",
            T::UInt16 => "UInt16",
            T::Int32 => "Int32",
            T::UInt32 => "UInt32",
            T::Int64 => "Int64",
            T::UInt64 => "UInt64",
            T::Binary => "Binary",
            T::Clock => "Clock",
        }
    }

    /// The range of an integer type (Integer, Enumeration and Int8 ... UInt64).
    #[must_use]
    pub fn integer_range(self) -> Option<(i128, i128)> {
        use VariableType as T;
        Some(match self {
            T::Integer | T::Enumeration | T::Int32 => (i32::MIN.into(), i32::MAX.into()),
            T::Int8 => (i8::MIN.into(), i8::MAX.into()),
            T::UInt8 => (0, u8::MAX.into()),
            T::Int16 => (i16::MIN.into(), i16::MAX.into()),
            T::UInt16 => (0, u16::MAX.into()),
            T::UInt32 => (0, u32::MAX.into()),
            T::Int64 => (i64::MIN.into(), i64::MAX.into()),
            T::UInt64 => (0, u64::MAX.into()),
            _ => return None,
        })
    }

    /// Whether a connection from a `source` of that type into a variable of this type passes
    /// every value exactly: the same type (FMI 2.0 `Real` is FMI 3.0 `Float64`, `Integer` is
    /// `Int32`), or a wider one of the same carrier (Float32 or UInt32 into Float64, Int8 into
    /// Int16, ...). Two FMI 2.0 types connect only when equal (as before FMI 3.0). Clocks never.
    #[must_use]
    pub fn accepts(self, source: VariableType) -> bool {
        use VariableType as T;
        let canonical = |t: T| match t {
            T::Real => T::Float64,
            T::Integer => T::Int32,
            t => t,
        };
        let (to, from) = (canonical(self), canonical(source));
        if self == T::Clock || source == T::Clock {
            return false;
        }
        if to == from {
            return true;
        }
        if self.access_type() != source.access_type() || self.is_fmi2() && source.is_fmi2() {
            return false;
        }
        match (to, from) {
            (T::Float64, T::Float32 | T::UInt32) => true,
            (T::Enumeration, _) | (_, T::Enumeration) => false,
            _ => match (to.integer_range(), from.integer_range()) {
                (Some((lo, hi)), Some((l, h))) => lo <= l && h <= hi,
                _ => false,
            },
        }
    }

    /// Whether this is one of FMI 2.0's five types.
    #[must_use]
    pub fn is_fmi2(self) -> bool {
        use VariableType as T;
        matches!(
            self,
            T::Real | T::Integer | T::Boolean | T::String | T::Enumeration
        )
    }
}

/// A variable of a unit, as the master sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitVariable {
    /// Name (as in the model description).
    pub name: String,
    /// Value reference.
    pub vr: u32,
    /// Exchange type (an FMI 2.0 Enumeration is exchanged as Integer; an FMI 3.0 Int64, UInt64
    /// or Binary as String text, the carrier that holds its values exactly; the variable's own
    /// type is [`SimulationUnit::variable_type`]).
    pub kind: VariableType,
    /// Causality.
    pub causality: Causality,
    /// Indices (into the unit's variables) of the inputs this output directly depends on
    /// (empty for non-outputs and outputs without direct feedthrough).
    pub feedthrough: Vec<usize>,
    /// Unit of measure, if declared.
    pub unit: Option<String>,
}

/// A value of any FMI 2.0 type.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// Real.
    Real(f64),
    /// Integer (and Enumeration).
    Integer(i32),
    /// Boolean.
    Boolean(bool),
    /// String.
    String(String),
}

impl Value {
    /// As a number (Booleans 0/1); None for strings.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Real(x) => Some(*x),
            Value::Integer(i) => Some(*i as f64),
            Value::Boolean(b) => Some(*b as i32 as f64),
            Value::String(_) => None,
        }
    }

    /// Parses text (a CLI `NAME=VALUE`) as a value of the given type.
    /// The text must hold a value of `kind` itself (an Int8 within -128..=127, a UInt64 in
    /// decimal, a Binary in hex); the value is of its carrier ([`VariableType::access_type`]).
    pub fn parse(kind: VariableType, text: &str) -> Option<Value> {
        let t = text.trim();
        if let (Some((lo, hi)), false) = (kind.integer_range(), kind.is_fmi2()) {
            let i: i128 = t.parse().ok().filter(|i| (lo..=hi).contains(i))?;
            return Some(match kind.access_type() {
                VariableType::Real => Value::Real(i as f64),
                VariableType::Integer => Value::Integer(i32::try_from(i).ok()?),
                _ => Value::String(i.to_string()),
            });
        }
        if kind == VariableType::Binary {
            return crate::fmi3::unit::hex_decode(t).map(|_| Value::String(t.to_string()));
        }
        Some(match kind.access_type() {
            VariableType::Real => Value::Real(t.parse().ok()?),
            VariableType::Integer => Value::Integer(t.parse().ok()?),
            VariableType::Boolean => Value::Boolean(match t {
                "true" | "1" => true,
                "false" | "0" => false,
                _ => return None,
            }),
            _ => Value::String(text.to_string()),
        })
    }
}

/// Anything the master can step: an imported FMU, the HIL adapter, a test double.
pub trait SimulationUnit: Send {
    /// The unit's name in the system.
    fn name(&self) -> &str;
    /// Its variables.
    fn variables(&self) -> &[UnitVariable];
    /// `fmi2SetupExperiment`-like: the run's start and stop time.
    fn setup(&mut self, start_time: f64, stop_time: Option<f64>) -> Result<()>;
    /// Enters initialization mode (start values are set before this).
    fn enter_initialization(&mut self) -> Result<()>;
    /// Leaves initialization mode; the unit is then at the start time.
    fn exit_initialization(&mut self) -> Result<()>;
    /// Advances from `t` to `t + dt`.
    fn do_step(&mut self, t: f64, dt: f64) -> Result<StepStatus>;
    /// Reads Real variables.
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()>;
    /// Writes Real variables.
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()>;
    /// Reads Integer variables.
    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<()>;
    /// Writes Integer variables.
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<()>;
    /// Reads Boolean variables.
    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<()>;
    /// Writes Boolean variables.
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<()>;
    /// Reads String variables.
    fn get_string(&mut self, vrs: &[u32]) -> Result<Vec<String>>;
    /// Writes String variables.
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<()>;
    /// Ends the run.
    fn terminate(&mut self) -> Result<()>;
    /// Whether [`SimulationUnit::save_state`]/[`SimulationUnit::restore_state`] work.
    fn can_save_state(&self) -> bool {
        false
    }
    /// Saves the current state into the unit's rollback slot.
    fn save_state(&mut self) -> Result<()> {
        Err(Error::UnitUnavailable {
            unit: self.name().into(),
            detail: "cannot save its state".into(),
        })
    }
    /// Restores the state saved last.
    fn restore_state(&mut self) -> Result<()> {
        Err(Error::UnitUnavailable {
            unit: self.name().into(),
            detail: "cannot restore a state".into(),
        })
    }
    /// Whether steps of varying size are allowed (needed for rollback with step halving).
    fn can_vary_step(&self) -> bool {
        false
    }
    /// A report of the unit's own for `summary.json` after the run (the HIL session's timing
    /// and counts); none by default.
    fn run_report(&self) -> Option<serde_json::Value> {
        None
    }
    /// For a unit that sets the pace of the run (a HIL session: the time of the pose it holds,
    /// on the motion capture's clock), the time it has reached; the master steps it first and
    /// ends every other unit's step there. `None` (default): the master's fixed step.
    fn paced_time(&self) -> Option<f64> {
        None
    }
    /// How the unit failed, when it ended the run by a terminating discard (a HIL abort): the
    /// master reports it as the run's `ended_early`, the CLI exits with its code after writing
    /// the results. `None` (default): no failure of its own.
    fn failure(&self) -> Option<Error> {
        None
    }
    /// How the unit's last discarded step was reported, for the run's `ended_early`
    /// (`fmi2Discard` by default; an FMI 3.0 unit names its own).
    fn discard_status(&self) -> &str {
        "fmi2Discard"
    }
    /// Whether the output `name` is measured (default: all are). A HIL unit against a real
    /// robot cannot measure the gear's ceiling contact or the angular momentum: summaries
    /// report those as null.
    fn measures(&self, name: &str) -> bool {
        let _ = name;
        true
    }

    /// The type of variable `index` itself (an FMI 3.0 unit's Int64, where
    /// [`UnitVariable::kind`] says String); the master connects by it. Default: `kind`.
    fn variable_type(&self, index: usize) -> VariableType {
        self.variables()[index].kind
    }

    /// The index of a variable by name, with a hint on near names.
    fn variable_index(&self, name: &str) -> Result<usize> {
        find_variable(self.name(), self.variables(), name)
    }

    /// Reads one variable by index.
    fn get_value(&mut self, index: usize) -> Result<Value> {
        let v = &self.variables()[index];
        let (vr, kind) = (v.vr, v.kind);
        Ok(match kind.access_type() {
            VariableType::Real => {
                let mut x = [0.0];
                self.get_real(&[vr], &mut x)?;
                Value::Real(x[0])
            }
            VariableType::Integer => {
                let mut x = [0];
                self.get_integer(&[vr], &mut x)?;
                Value::Integer(x[0])
            }
            VariableType::Boolean => {
                let mut x = [false];
                self.get_boolean(&[vr], &mut x)?;
                Value::Boolean(x[0])
            }
            _ => Value::String(self.get_string(&[vr])?.pop().unwrap_or_default()),
        })
    }

    /// Writes one variable by index, checking the value's type.
    fn set_value(&mut self, index: usize, value: &Value) -> Result<()> {
        let v = &self.variables()[index];
        let (vr, kind) = (v.vr, v.kind.access_type());
        match (kind, value) {
            (VariableType::Real, Value::Real(x)) => self.set_real(&[vr], &[*x]),
            (VariableType::Real, Value::Integer(i)) => self.set_real(&[vr], &[*i as f64]),
            (VariableType::Integer, Value::Integer(i)) => self.set_integer(&[vr], &[*i]),
            (VariableType::Boolean, Value::Boolean(b)) => self.set_boolean(&[vr], &[*b]),
            (VariableType::Boolean, Value::Integer(i @ (0 | 1))) => {
                self.set_boolean(&[vr], &[*i == 1])
            }
            (VariableType::String, Value::String(s)) => self.set_string(&[vr], &[s.as_str()]),
            _ => Err(Error::BadValue {
                unit: self.name().into(),
                variable: self.variables()[index].name.clone(),
                value: format!("{value:?}"),
                kind: kind.name().into(),
            }),
        }
    }
}

/// The index of the variable `name` among `vars` of `unit`, or [`Error::UnknownVariable`] with a
/// hint on near names.
pub fn find_variable(unit: &str, vars: &[UnitVariable], name: &str) -> Result<usize> {
    vars.iter().position(|v| v.name == name).ok_or_else(|| {
        let lower = name.to_lowercase();
        let near: Vec<&str> = vars
            .iter()
            .filter(|v| {
                let n = v.name.to_lowercase();
                n.contains(&lower) || lower.contains(&n)
            })
            .take(5)
            .map(|v| v.name.as_str())
            .collect();
        Error::UnknownVariable {
            unit: unit.into(),
            variable: name.into(),
            hint: if near.is_empty() {
                " (see `harpoon-bench info FMU` for the variable list)".into()
            } else {
                format!(" (did you mean: {}?)", near.join(", "))
            },
        }
    })
}

/// Checks a start value against the model description before the FMU is instantiated: the
/// variable exists, may be set before initialization (FMI 2.0: not constant, and an input or
/// `initial` exact/approx, explicit or by the default of its causality and variability), and a
/// number lies within its `min`/`max` (its own or its declared type's). Unknown names pass (the
/// unit reports them with hints when the value is set).
pub fn check_start_value(
    md: &ModelDescription,
    unit: &str,
    name: &str,
    number: Option<f64>,
) -> Result<()> {
    use crate::fmi2::model_description::{Initial, Variability};
    let Some(v) = md.model_variables.iter().find(|v| v.name == name) else {
        return Ok(());
    };
    let bad = |detail: String| Error::BadStart {
        unit: unit.into(),
        variable: name.into(),
        detail,
    };
    let initial = v.initial.or(match (v.causality, v.variability) {
        (Causality::Parameter, _) | (_, Variability::Constant) => Some(Initial::Exact),
        (Causality::Input | Causality::Independent, _) => None,
        _ => Some(Initial::Calculated),
    });
    let settable = v.variability != Variability::Constant
        && (v.causality == Causality::Input
            || matches!(initial, Some(Initial::Exact | Initial::Approx)));
    if !settable {
        return Err(bad(format!(
            "a {:?} {:?} variable (initial {:?}) cannot be given a start value; set a parameter or an input (see `harpoon-bench info`)",
            v.causality, v.variability, initial
        )
        .to_lowercase()));
    }
    let declared = v
        .attributes
        .declared_type
        .as_ref()
        .and_then(|t| md.type_definitions.iter().find(|d| &d.name == t));
    let min = v.attributes.min.or(declared.and_then(|d| d.attributes.min));
    let max = v.attributes.max.or(declared.and_then(|d| d.attributes.max));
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

/// The unit variables of a model description, with direct feedthrough from `ModelStructure`
/// (an output without a `dependencies` attribute depends on all inputs, as FMI 2.0 says).
pub fn unit_variables(md: &ModelDescription) -> Vec<UnitVariable> {
    let inputs: Vec<usize> = md
        .model_variables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Input)
        .map(|(i, _)| i)
        .collect();
    let mut vars: Vec<UnitVariable> = md
        .model_variables
        .iter()
        .map(|v| UnitVariable {
            name: v.name.clone(),
            vr: v.value_reference,
            kind: v.kind().access_type(),
            causality: v.causality,
            feedthrough: Vec::new(),
            unit: v.attributes.unit.clone().or_else(|| {
                v.attributes.declared_type.as_ref().and_then(|t| {
                    md.type_definitions
                        .iter()
                        .find(|d| &d.name == t)
                        .and_then(|d| d.attributes.unit.clone())
                })
            }),
        })
        .collect();
    for (i, var) in vars.iter_mut().enumerate() {
        if var.causality != Causality::Output {
            continue;
        }
        let entry = md
            .model_structure
            .outputs
            .iter()
            .find(|u| u.index as usize - 1 == i);
        var.feedthrough = match entry.and_then(|u| u.dependencies.as_ref()) {
            Some(deps) => deps
                .iter()
                .map(|&d| d as usize - 1)
                .filter(|d| inputs.contains(d))
                .collect(),
            None => inputs.clone(),
        };
    }
    vars
}

/// An imported FMU instance as a unit.
pub struct FmuUnit {
    name: String,
    instance: Instance,
    variables: Vec<UnitVariable>,
    can_save: bool,
    can_vary: bool,
    rollback: Option<FmuStateHandle>,
}

impl FmuUnit {
    /// Instantiates `fmu` as a unit called `name`.
    pub fn new(fmu: &ImportedFmu, name: &str, logging_on: bool) -> Result<FmuUnit> {
        let instance = fmu.instantiate(name, logging_on)?;
        let md = fmu.model_description();
        let cs = md.co_simulation.as_ref().ok_or(Error::NotCoSimulation)?;
        Ok(FmuUnit {
            name: name.into(),
            variables: unit_variables(md),
            can_save: cs.can_get_and_set_fmu_state,
            can_vary: cs.can_handle_variable_communication_step_size,
            instance,
            rollback: None,
        })
    }

    /// The underlying instance.
    pub fn instance(&mut self) -> &mut Instance {
        &mut self.instance
    }
}

impl SimulationUnit for FmuUnit {
    fn name(&self) -> &str {
        &self.name
    }
    fn variables(&self) -> &[UnitVariable] {
        &self.variables
    }
    fn setup(&mut self, start_time: f64, stop_time: Option<f64>) -> Result<()> {
        self.instance.setup_experiment(None, start_time, stop_time)
    }
    fn enter_initialization(&mut self) -> Result<()> {
        self.instance.enter_initialization_mode()
    }
    fn exit_initialization(&mut self) -> Result<()> {
        self.instance.exit_initialization_mode()
    }
    /// `noSetFMUStatePriorToCurrentPoint` is true unless the master saved a state to roll back
    /// to (rollback on), as FMPy passes it: some FMUs keep history, or do not move, otherwise.
    fn do_step(&mut self, t: f64, dt: f64) -> Result<StepStatus> {
        self.instance.do_step(t, dt, self.rollback.is_none())
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        self.instance.get_real(vrs, values)
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        self.instance.set_real(vrs, values)
    }
    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<()> {
        self.instance.get_integer(vrs, values)
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<()> {
        self.instance.set_integer(vrs, values)
    }
    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<()> {
        self.instance.get_boolean(vrs, values)
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        self.instance.set_boolean(vrs, values)
    }
    fn get_string(&mut self, vrs: &[u32]) -> Result<Vec<String>> {
        self.instance.get_string(vrs)
    }
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<()> {
        self.instance.set_string(vrs, values)
    }
    fn terminate(&mut self) -> Result<()> {
        self.instance.terminate()
    }
    fn can_save_state(&self) -> bool {
        self.can_save
    }
    fn save_state(&mut self) -> Result<()> {
        match &self.rollback {
            Some(h) => self.instance.update_state(h),
            None => {
                self.rollback = Some(self.instance.get_state()?);
                Ok(())
            }
        }
    }
    fn restore_state(&mut self) -> Result<()> {
        match &self.rollback {
            Some(h) => self.instance.set_state(h),
            None => Err(Error::UnitUnavailable {
                unit: self.name.clone(),
                detail: "restore_state before any save_state".into(),
            }),
        }
    }
    fn can_vary_step(&self) -> bool {
        self.can_vary
    }
}
