//! The unit interface: anything the master can step. An imported FMU ([`FmuUnit`]) and the
//! hardware-in-the-loop unit ([`crate::hil::HilUnit`]) implement it.
//!
//! Call sequence (as libcosim's `slave`): [`SimulationUnit::setup`], start values via `set_*`,
//! [`SimulationUnit::enter_initialization`], [`SimulationUnit::exit_initialization`], then any
//! number of `set_*` / [`SimulationUnit::do_step`] / `get_*`, and finally
//! [`SimulationUnit::terminate`]. State save/restore is optional
//! ([`SimulationUnit::can_save_state`]).

use crate::error::{Error, Result};
use crate::fmi2::model_description::{Causality, ModelDescription, VariableType};
use crate::fmi2::{FmuStateHandle, ImportedFmu, Instance, StepStatus};

/// A variable of a unit, as the master sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitVariable {
    /// Name (as in the model description).
    pub name: String,
    /// Value reference.
    pub vr: u32,
    /// Exchange type (Enumeration is exchanged as Integer).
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
    pub fn parse(kind: VariableType, text: &str) -> Option<Value> {
        let t = text.trim();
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
    /// Whether the output `name` is measured (default: all are). A HIL unit against a real
    /// robot cannot measure the gear's ceiling contact or the angular momentum: summaries
    /// report those as null.
    fn measures(&self, name: &str) -> bool {
        let _ = name;
        true
    }

    /// The index of a variable by name, with a hint on near names.
    fn variable_index(&self, name: &str) -> Result<usize> {
        let vars = self.variables();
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
                unit: self.name().into(),
                variable: name.into(),
                hint: if near.is_empty() {
                    " (see `harpoon-bench info FMU` for the variable list)".into()
                } else {
                    format!(" (did you mean: {}?)", near.join(", "))
                },
            }
        })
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
