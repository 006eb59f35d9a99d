//! An FMI 3.0 instance as a [`SimulationUnit`]: every variable a column the master can connect
//! and record, arrays one per element (`name[i]`, `name[i,j]`: 1-based, row-major), values through
//! the four carriers of [`VariableType::access_type`] without loss (a value a variable's type
//! cannot hold is refused with [`Error::BadValue`], never rounded or wrapped).
//!
//! The unit's value references are its own: the index of the element in
//! [`SimulationUnit::variables`]; the unit maps them to the FMU's value reference and element.
//! FMI 3.0 sets arrays whole, so the unit keeps each array input's or parameter's last values
//! (first its start values) and writes the whole array when an element changes.

use std::collections::HashMap;

use super::import::{ImportedFmu, Instance};
use super::model_description::{Causality as Causality3, ModelDescription, Variable};
use crate::error::{Error, Result};
use crate::fmi2::model_description::Causality;
use crate::fmi2::{FmuStateHandle, StepStatus};
use crate::unit::{SimulationUnit, UnitVariable, VariableType};

/// One value of any FMI 3.0 type, exact: floats (Float32 is exact in f64), integers (every
/// Int8 ... UInt64 in i128), Booleans, Strings, Binaries.
#[derive(Debug, Clone, PartialEq)]
enum Scalar {
    F(f64),
    I(i128),
    B(bool),
    S(String),
    Bin(Vec<u8>),
}

/// An element of a variable as the unit exposes it.
#[derive(Debug, Clone)]
struct Element {
    /// The FMU's value reference.
    vr: u32,
    /// Exchange type (FMI 3.0 enumerations as Int64).
    kind: VariableType,
    /// Index in the variable's values (row-major).
    offset: usize,
    /// The variable's number of values.
    size: usize,
}

/// Lower-case hex of bytes (how Binary values are carried as text).
#[must_use]
pub fn hex_encode(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Bytes of hex text (pairs of hex digits, either case; empty text is no bytes).
#[must_use]
pub fn hex_decode(text: &str) -> Option<Vec<u8>> {
    let t = text.trim();
    if !t.len().is_multiple_of(2) || !t.is_ascii() {
        return None;
    }
    (0..t.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&t[i..i + 2], 16).ok())
        .collect()
}

/// The FMI 2.0-style causality the master knows (a structural parameter is a parameter).
fn causality(c: Causality3) -> Causality {
    match c {
        Causality3::Parameter | Causality3::StructuralParameter => Causality::Parameter,
        Causality3::CalculatedParameter => Causality::CalculatedParameter,
        Causality3::Input => Causality::Input,
        Causality3::Output => Causality::Output,
        Causality3::Local => Causality::Local,
        Causality3::Independent => Causality::Independent,
    }
}

/// The exchange type of a variable (FMI 3.0 enumerations are Int64 values).
fn exchange_kind(v: &Variable) -> VariableType {
    match v.kind {
        VariableType::Enumeration => VariableType::Int64,
        k => k,
    }
}

/// The element names of a variable of this shape: `name` for a scalar, else `name[i,j,..]`.
fn element_names(name: &str, shape: &[u64]) -> Vec<String> {
    if shape.is_empty() {
        return vec![name.to_string()];
    }
    let total: u64 = shape.iter().product();
    (0..total)
        .map(|mut k| {
            let mut index = vec![0u64; shape.len()];
            for (d, &n) in shape.iter().enumerate().rev() {
                index[d] = k % n + 1;
                k /= n;
            }
            let parts: Vec<String> = index.iter().map(u64::to_string).collect();
            format!("{name}[{}]", parts.join(","))
        })
        .collect()
}

/// At most this many values per unit (every array element is a column).
pub const MAX_ELEMENTS: u64 = 1_000_000;

/// The unit variables and elements of an FMI 3.0 model description (clocks left out: they are
/// not exchanged), with direct feedthrough from `ModelStructure` (an output without
/// `dependencies` depends on every input).
fn unit_layout(md: &ModelDescription) -> Result<(Vec<UnitVariable>, Vec<Element>)> {
    let mut total = 0u64;
    for v in md
        .model_variables
        .iter()
        .filter(|v| v.kind != VariableType::Clock)
    {
        let n = md.element_count(v).ok_or_else(|| {
            Error::ModelDescription(format!(
                "variable '{}': the size of a <Dimension> is unknown (a structural parameter without a start value?)",
                v.name
            ))
        })?;
        total = total.saturating_add(n);
        if total > MAX_ELEMENTS {
            return Err(Error::ModelDescription(format!(
                "variable '{}' brings the FMU to more than {MAX_ELEMENTS} values; the bench exchanges each as a column and takes at most that many",
                v.name
            )));
        }
    }
    let mut vars = Vec::new();
    let mut elements = Vec::new();
    let mut of_vr: HashMap<u32, Vec<usize>> = HashMap::new();
    for v in &md.model_variables {
        if v.kind == VariableType::Clock {
            continue;
        }
        let Some(shape) = md.shape(v) else { continue };
        let names = element_names(&v.name, &shape);
        let size = names.len();
        for (offset, name) in names.into_iter().enumerate() {
            of_vr.entry(v.value_reference).or_default().push(vars.len());
            vars.push(UnitVariable {
                name,
                vr: vars.len() as u32,
                // The recorder keeps String-carried values as text (exact); others as numbers.
                kind: match exchange_kind(v).access_type() {
                    VariableType::String => VariableType::String,
                    _ => exchange_kind(v),
                },
                causality: causality(v.causality),
                feedthrough: Vec::new(),
                unit: md.unit_of(v),
            });
            elements.push(Element {
                vr: v.value_reference,
                kind: exchange_kind(v),
                offset,
                size,
            });
        }
    }
    let inputs: Vec<usize> = (0..vars.len())
        .filter(|&i| vars[i].causality == Causality::Input)
        .collect();
    for i in 0..vars.len() {
        if vars[i].causality != Causality::Output {
            continue;
        }
        let entry = md
            .model_structure
            .outputs
            .iter()
            .find(|o| o.value_reference == elements[i].vr);
        vars[i].feedthrough = match entry.and_then(|o| o.dependencies.as_ref()) {
            Some(deps) => deps
                .iter()
                .flat_map(|d| of_vr.get(d).cloned().unwrap_or_default())
                .filter(|d| inputs.binary_search(d).is_ok())
                .collect(),
            None => inputs.clone(),
        };
    }
    Ok((vars, elements))
}

/// An FMI 3.0 Co-Simulation instance as a unit.
pub struct FmuUnit {
    name: String,
    instance: Instance,
    variables: Vec<UnitVariable>,
    elements: Vec<Element>,
    /// Names of clock variables (not exchanged; named in errors).
    clocks: Vec<String>,
    /// Whole values of the arrays written so far (FMI 3.0 sets an array whole).
    arrays: HashMap<u32, Vec<Scalar>>,
    start_time: f64,
    stop_time: Option<f64>,
    can_save: bool,
    can_vary: bool,
    rollback: Option<FmuStateHandle>,
    /// Steps that reported `eventHandlingNeeded` (reported in the log; no event mode here).
    events: u64,
    /// How the last discarded step was reported (`fmi3Discard`, ...).
    discard: &'static str,
    /// The FMU value references of a call that goes straight to the FMU
    /// ([`FmuUnit::direct`]).
    direct_vrs: Vec<u32>,
}

impl FmuUnit {
    /// Instantiates `fmu` as a unit called `name`.
    pub fn new(fmu: &ImportedFmu, name: &str, logging_on: bool) -> Result<FmuUnit> {
        let md = fmu.model_description();
        let cs = md.co_simulation.as_ref().ok_or(Error::NotCoSimulation)?;
        let (variables, elements) = unit_layout(md).map_err(|e| Error::InFmu {
            path: fmu.path().to_path_buf(),
            source: Box::new(e),
        })?;
        let instance = fmu.instantiate(name, logging_on)?;
        Ok(FmuUnit {
            name: name.into(),
            clocks: md
                .model_variables
                .iter()
                .filter(|v| v.kind == VariableType::Clock)
                .map(|v| v.name.clone())
                .collect(),
            variables,
            elements,
            arrays: HashMap::new(),
            start_time: 0.0,
            stop_time: None,
            can_save: cs.can_get_and_set_fmu_state,
            can_vary: cs.can_handle_variable_communication_step_size,
            instance,
            rollback: None,
            events: 0,
            discard: "fmi3Discard",
            direct_vrs: Vec::new(),
        })
    }

    /// The underlying instance.
    pub fn instance(&mut self) -> &mut Instance {
        &mut self.instance
    }

    /// How many steps reported `eventHandlingNeeded`.
    #[must_use]
    pub fn event_steps(&self) -> u64 {
        self.events
    }

    fn element(
        &self,
        function: &'static str,
        handle: u32,
        carrier: VariableType,
    ) -> Result<&Element> {
        let e = self
            .elements
            .get(handle as usize)
            .ok_or_else(|| Error::BadAccess {
                instance: self.name.clone(),
                function,
                detail: format!("no variable {handle} in this unit"),
            })?;
        if e.kind.access_type() != carrier {
            return Err(Error::BadAccess {
                instance: self.name.clone(),
                function,
                detail: format!(
                    "'{}' is {}, carried as {}, not {}",
                    self.variables[handle as usize].name,
                    e.kind.name(),
                    e.kind.access_type().name(),
                    carrier.name()
                ),
            });
        }
        Ok(e)
    }

    /// Whether a call on `handles` can go straight to the FMU, each handle a whole scalar of
    /// the FMU type `kind` (and, for a write, `unique`, none repeated): then their FMU value
    /// references are in `direct_vrs` and the values pass through unconverted, as the general
    /// path ([`FmuUnit::read`], [`FmuUnit::write`]) would pass them, without its grouping per
    /// type, its array bookkeeping and its conversions through [`Scalar`].
    fn direct(&mut self, handles: &[u32], kind: VariableType, unique: bool) -> bool {
        self.direct_vrs.clear();
        for &h in handles {
            match self.elements.get(h as usize) {
                Some(e) if e.kind == kind && e.size == 1 => self.direct_vrs.push(e.vr),
                _ => return false,
            }
        }
        // A repeated scalar is written once, with its last value, by the general path.
        const MAX_DIRECT_WRITE: usize = 64;
        let vrs = &self.direct_vrs;
        !unique
            || (vrs.len() <= MAX_DIRECT_WRITE
                && (1..vrs.len()).all(|i| !vrs[..i].contains(&vrs[i])))
    }

    /// Reads the values of `handles` (each FMU variable read once, in one call per type).
    fn read(
        &mut self,
        function: &'static str,
        handles: &[u32],
        carrier: VariableType,
    ) -> Result<Vec<Scalar>> {
        let mut per_kind: Vec<(VariableType, Vec<u32>)> = Vec::new();
        for &h in handles {
            let e = self.element(function, h, carrier)?;
            match per_kind.iter_mut().find(|(k, _)| *k == e.kind) {
                Some((_, vrs)) => {
                    if !vrs.contains(&e.vr) {
                        vrs.push(e.vr);
                    }
                }
                None => per_kind.push((e.kind, vec![e.vr])),
            }
        }
        let mut fetched: HashMap<u32, Vec<Scalar>> = HashMap::new();
        for (kind, vrs) in per_kind {
            let sizes: Vec<usize> = vrs
                .iter()
                .map(|vr| self.instance.element_count(*vr).unwrap_or(1))
                .collect();
            let values = get_kind(&mut self.instance, kind, &vrs, sizes.iter().sum())?;
            let mut at = 0;
            for (vr, n) in vrs.into_iter().zip(sizes) {
                fetched.insert(vr, values[at..at + n].to_vec());
                at += n;
            }
        }
        Ok(handles
            .iter()
            .map(|&h| {
                let e = &self.elements[h as usize];
                fetched[&e.vr][e.offset].clone()
            })
            .collect())
    }

    /// Writes `values` to `handles` (scalars directly, arrays whole with their other elements
    /// as last written, first their start values).
    fn write(
        &mut self,
        function: &'static str,
        handles: &[u32],
        values: Vec<Scalar>,
        carrier: VariableType,
    ) -> Result<()> {
        if handles.len() != values.len() {
            return Err(Error::LengthMismatch {
                function,
                vrs: handles.len(),
                values: values.len(),
            });
        }
        let mut per_kind: Vec<(VariableType, Vec<u32>)> = Vec::new();
        let mut whole: HashMap<u32, Vec<Scalar>> = HashMap::new();
        for (&h, value) in handles.iter().zip(values) {
            let e = self.element(function, h, carrier)?.clone();
            let value = self.fit(h, e.kind, value)?;
            let current = match whole.entry(e.vr) {
                std::collections::hash_map::Entry::Occupied(o) => o.into_mut(),
                std::collections::hash_map::Entry::Vacant(v) => {
                    v.insert(match self.arrays.get(&e.vr) {
                        Some(a) => a.clone(),
                        None if e.size == 1 => vec![value.clone()],
                        None => self.start_array(e.vr, e.kind, e.size),
                    })
                }
            };
            current[e.offset] = value;
            match per_kind.iter_mut().find(|(k, _)| *k == e.kind) {
                Some((_, vrs)) => {
                    if !vrs.contains(&e.vr) {
                        vrs.push(e.vr);
                    }
                }
                None => per_kind.push((e.kind, vec![e.vr])),
            }
        }
        for (kind, vrs) in per_kind {
            let flat: Vec<Scalar> = vrs.iter().flat_map(|vr| whole[vr].clone()).collect();
            set_kind(&mut self.instance, kind, &vrs, &flat)?;
        }
        for (vr, values) in whole {
            if values.len() > 1 {
                self.arrays.insert(vr, values);
            }
        }
        Ok(())
    }

    /// An array's start values from the model description (one value repeated if one is given,
    /// the type's zero if none).
    fn start_array(&self, vr: u32, kind: VariableType, size: usize) -> Vec<Scalar> {
        let md = self.instance.model_description();
        let start = md
            .by_value_reference(vr)
            .map(|v| v.start.clone())
            .unwrap_or_default();
        (0..size)
            .map(|i| {
                let text = start.get(i).or(start.first());
                text.and_then(|t| parse_scalar(kind, t))
                    .unwrap_or(match kind {
                        VariableType::Float32 | VariableType::Float64 => Scalar::F(0.0),
                        VariableType::Boolean => Scalar::B(false),
                        VariableType::String => Scalar::S(String::new()),
                        VariableType::Binary => Scalar::Bin(Vec::new()),
                        _ => Scalar::I(0),
                    })
            })
            .collect()
    }

    /// Checks that `value` is one of `kind`'s values (an integral, in-range integer; a string
    /// of digits for Int64/UInt64; hex for Binary) and returns it in its exact form.
    fn fit(&self, handle: u32, kind: VariableType, value: Scalar) -> Result<Scalar> {
        let bad = |shown: String| Error::BadValue {
            unit: self.name.clone(),
            variable: self.variables[handle as usize].name.clone(),
            value: shown,
            kind: kind.name().into(),
        };
        match (kind, value) {
            (VariableType::Float32 | VariableType::Float64, Scalar::F(x)) => Ok(Scalar::F(x)),
            (VariableType::Boolean, Scalar::B(b)) => Ok(Scalar::B(b)),
            (VariableType::String, Scalar::S(s)) => Ok(Scalar::S(s)),
            (VariableType::Binary, Scalar::S(s)) => hex_decode(&s)
                .map(Scalar::Bin)
                .ok_or_else(|| bad(format!("{s} (not hex)"))),
            (k, value) => {
                let (lo, hi) = k.integer_range().ok_or_else(|| bad(format!("{value:?}")))?;
                let i = match &value {
                    Scalar::I(i) => Some(*i),
                    Scalar::F(x) if x.fract() == 0.0 && x.abs() < 2f64.powi(64) => Some(*x as i128),
                    Scalar::S(s) => s.trim().parse().ok(),
                    _ => None,
                };
                match i {
                    Some(i) if (lo..=hi).contains(&i) => Ok(Scalar::I(i)),
                    _ => Err(bad(match value {
                        Scalar::F(x) => x.to_string(),
                        Scalar::I(i) => i.to_string(),
                        Scalar::S(s) => s,
                        v => format!("{v:?}"),
                    })),
                }
            }
        }
    }
}

/// One start value as a scalar of `kind`.
fn parse_scalar(kind: VariableType, text: &str) -> Option<Scalar> {
    let t = text.trim();
    Some(match kind {
        VariableType::Float32 | VariableType::Float64 => Scalar::F(match t {
            "INF" => f64::INFINITY,
            "-INF" => f64::NEG_INFINITY,
            "NaN" => f64::NAN,
            _ => t.parse().ok()?,
        }),
        VariableType::Boolean => Scalar::B(matches!(t, "true" | "1")),
        VariableType::String => Scalar::S(text.to_string()),
        VariableType::Binary => Scalar::Bin(hex_decode(t)?),
        _ => Scalar::I(t.parse().ok()?),
    })
}

/// One typed get of `n` values.
fn get_kind(inst: &mut Instance, kind: VariableType, vrs: &[u32], n: usize) -> Result<Vec<Scalar>> {
    macro_rules! ints {
        ($get:ident, $t:ty) => {{
            let mut v: Vec<$t> = vec![0; n];
            inst.$get(vrs, &mut v)?;
            v.into_iter().map(|x| Scalar::I(x.into())).collect()
        }};
    }
    Ok(match kind {
        VariableType::Float32 => {
            let mut v = vec![0f32; n];
            inst.get_float32(vrs, &mut v)?;
            v.into_iter().map(|x| Scalar::F(x.into())).collect()
        }
        VariableType::Float64 => {
            let mut v = vec![0f64; n];
            inst.get_float64(vrs, &mut v)?;
            v.into_iter().map(Scalar::F).collect()
        }
        VariableType::Int8 => ints!(get_int8, i8),
        VariableType::UInt8 => ints!(get_uint8, u8),
        VariableType::Int16 => ints!(get_int16, i16),
        VariableType::UInt16 => ints!(get_uint16, u16),
        VariableType::Int32 => ints!(get_int32, i32),
        VariableType::UInt32 => ints!(get_uint32, u32),
        VariableType::Int64 => ints!(get_int64, i64),
        VariableType::UInt64 => ints!(get_uint64, u64),
        VariableType::Boolean => {
            let mut v = vec![false; n];
            inst.get_boolean(vrs, &mut v)?;
            v.into_iter().map(Scalar::B).collect()
        }
        VariableType::String => inst
            .get_string(vrs, n)?
            .into_iter()
            .map(Scalar::S)
            .collect(),
        VariableType::Binary => inst
            .get_binary(vrs, n)?
            .into_iter()
            .map(Scalar::Bin)
            .collect(),
        other => {
            return Err(Error::Usage(format!(
                "{}: {} values cannot be read",
                inst.name(),
                other.name()
            )))
        }
    })
}

/// One typed set; the values were checked by [`FmuUnit::fit`].
fn set_kind(inst: &mut Instance, kind: VariableType, vrs: &[u32], values: &[Scalar]) -> Result<()> {
    macro_rules! ints {
        ($set:ident, $t:ty) => {{
            let v: Vec<$t> = values
                .iter()
                .map(|s| match s {
                    // In range: checked by `fit`, or a start value of the model description
                    // (checked by the reader).
                    Scalar::I(i) => <$t>::try_from(*i).unwrap_or_default(),
                    _ => 0,
                })
                .collect();
            inst.$set(vrs, &v)
        }};
    }
    let floats = || {
        values.iter().map(|s| match s {
            Scalar::F(x) => *x,
            _ => 0.0,
        })
    };
    match kind {
        // A Float32 receives the nearest f32 of the value (exact for a Float32 source).
        VariableType::Float32 => {
            inst.set_float32(vrs, &floats().map(|x| x as f32).collect::<Vec<_>>())
        }
        VariableType::Float64 => inst.set_float64(vrs, &floats().collect::<Vec<_>>()),
        VariableType::Int8 => ints!(set_int8, i8),
        VariableType::UInt8 => ints!(set_uint8, u8),
        VariableType::Int16 => ints!(set_int16, i16),
        VariableType::UInt16 => ints!(set_uint16, u16),
        VariableType::Int32 => ints!(set_int32, i32),
        VariableType::UInt32 => ints!(set_uint32, u32),
        VariableType::Int64 => ints!(set_int64, i64),
        VariableType::UInt64 => ints!(set_uint64, u64),
        VariableType::Boolean => {
            let v: Vec<bool> = values
                .iter()
                .map(|s| matches!(s, Scalar::B(true)))
                .collect();
            inst.set_boolean(vrs, &v)
        }
        VariableType::String => {
            let v: Vec<&str> = values
                .iter()
                .map(|s| match s {
                    Scalar::S(s) => s.as_str(),
                    _ => "",
                })
                .collect();
            inst.set_string(vrs, &v)
        }
        VariableType::Binary => {
            let v: Vec<&[u8]> = values
                .iter()
                .map(|s| match s {
                    Scalar::Bin(b) => b.as_slice(),
                    _ => &[],
                })
                .collect();
            inst.set_binary(vrs, &v)
        }
        other => Err(Error::Usage(format!(
            "{}: {} values cannot be written",
            inst.name(),
            other.name()
        ))),
    }
}

impl SimulationUnit for FmuUnit {
    fn name(&self) -> &str {
        &self.name
    }
    fn variables(&self) -> &[UnitVariable] {
        &self.variables
    }
    /// FMI 3.0 has no `SetupExperiment`: the times go to `fmi3EnterInitializationMode`.
    fn setup(&mut self, start_time: f64, stop_time: Option<f64>) -> Result<()> {
        self.start_time = start_time;
        self.stop_time = stop_time;
        Ok(())
    }
    fn enter_initialization(&mut self) -> Result<()> {
        self.instance
            .enter_initialization_mode(None, self.start_time, self.stop_time)
    }
    fn exit_initialization(&mut self) -> Result<()> {
        self.instance.exit_initialization_mode()
    }
    /// `fmi3DoStep`; a Discard, a requested termination or an early return are a discarded
    /// step with the FMU's `lastSuccessfulTime` (as FMI 2.0 Discards are); `eventHandlingNeeded`
    /// is logged (no event mode: the FMU handles its events in the step).
    fn do_step(&mut self, t: f64, dt: f64) -> Result<StepStatus> {
        let r = self.instance.do_step(t, dt, self.rollback.is_none())?;
        if r.event_handling_needed {
            self.events += 1;
            log::info!(
                "{}: fmi3DoStep at t = {t} reported eventHandlingNeeded (no event mode: ignored)",
                self.name
            );
        }
        let discarded = r.status == harpoon_fmi3_abi::Fmi3Status::Discard;
        if discarded || r.terminate_simulation || r.early_return {
            self.discard = match (discarded, r.terminate_simulation) {
                (true, _) => "fmi3Discard",
                (false, true) => "fmi3DoStep terminateSimulation",
                (false, false) => "fmi3DoStep earlyReturn",
            };
            return Ok(StepStatus::Discarded {
                terminated: r.terminate_simulation,
                last_successful_time: Some(r.last_successful_time),
            });
        }
        Ok(StepStatus::Completed)
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        check_len("get_real", vrs.len(), values.len())?;
        if self.direct(vrs, VariableType::Float64, false) {
            return self.instance.get_float64(&self.direct_vrs, values);
        }
        let read = self.read("get_real", vrs, VariableType::Real)?;
        for (v, s) in values.iter_mut().zip(read) {
            *v = match s {
                Scalar::F(x) => x,
                Scalar::I(i) => i as f64,
                _ => f64::NAN,
            };
        }
        Ok(())
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        check_len("set_real", vrs.len(), values.len())?;
        if self.direct(vrs, VariableType::Float64, true) {
            return self.instance.set_float64(&self.direct_vrs, values);
        }
        let values = values.iter().map(|&x| Scalar::F(x)).collect();
        self.write("set_real", vrs, values, VariableType::Real)
    }
    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<()> {
        check_len("get_integer", vrs.len(), values.len())?;
        if self.direct(vrs, VariableType::Int32, false) {
            return self.instance.get_int32(&self.direct_vrs, values);
        }
        let read = self.read("get_integer", vrs, VariableType::Integer)?;
        for (v, s) in values.iter_mut().zip(read) {
            // Int8 ... Int32, UInt8, UInt16: every value is an i32.
            *v = match s {
                Scalar::I(i) => i32::try_from(i).unwrap_or_default(),
                _ => 0,
            };
        }
        Ok(())
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<()> {
        check_len("set_integer", vrs.len(), values.len())?;
        if self.direct(vrs, VariableType::Int32, true) {
            return self.instance.set_int32(&self.direct_vrs, values);
        }
        let values = values.iter().map(|&i| Scalar::I(i.into())).collect();
        self.write("set_integer", vrs, values, VariableType::Integer)
    }
    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<()> {
        check_len("get_boolean", vrs.len(), values.len())?;
        if self.direct(vrs, VariableType::Boolean, false) {
            return self.instance.get_boolean(&self.direct_vrs, values);
        }
        let read = self.read("get_boolean", vrs, VariableType::Boolean)?;
        for (v, s) in values.iter_mut().zip(read) {
            *v = s == Scalar::B(true);
        }
        Ok(())
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        check_len("set_boolean", vrs.len(), values.len())?;
        if self.direct(vrs, VariableType::Boolean, true) {
            return self.instance.set_boolean(&self.direct_vrs, values);
        }
        let values = values.iter().map(|&b| Scalar::B(b)).collect();
        self.write("set_boolean", vrs, values, VariableType::Boolean)
    }
    fn get_string(&mut self, vrs: &[u32]) -> Result<Vec<String>> {
        Ok(self
            .read("get_string", vrs, VariableType::String)?
            .into_iter()
            .map(|s| match s {
                Scalar::S(s) => s,
                Scalar::I(i) => i.to_string(),
                Scalar::Bin(b) => hex_encode(&b),
                Scalar::F(x) => x.to_string(),
                Scalar::B(b) => b.to_string(),
            })
            .collect())
    }
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<()> {
        let values = values.iter().map(|s| Scalar::S((*s).to_string())).collect();
        self.write("set_string", vrs, values, VariableType::String)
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
    fn discard_status(&self) -> &str {
        self.discard
    }
    fn variable_type(&self, index: usize) -> VariableType {
        self.elements[index].kind
    }
    /// As the default, and a clock named says that clocks are not exchanged.
    fn variable_index(&self, name: &str) -> Result<usize> {
        if let Some(i) = self.variables.iter().position(|v| v.name == name) {
            return Ok(i);
        }
        if self.clocks.iter().any(|c| c == name) {
            return Err(Error::UnknownVariable {
                unit: self.name.clone(),
                variable: name.into(),
                hint: " (it is an FMI 3.0 Clock: the bench co-simulates without event mode and \
                       exchanges no clocks; connect or record the variables the clock ticks \
                       instead)"
                    .into(),
            });
        }
        let arrays: Vec<&str> = self
            .variables
            .iter()
            .filter(|v| v.name.starts_with(name) && v.name[name.len()..].starts_with('['))
            .map(|v| v.name.as_str())
            .take(4)
            .collect();
        if !arrays.is_empty() {
            return Err(Error::UnknownVariable {
                unit: self.name.clone(),
                variable: name.into(),
                hint: format!(" (an array: name its elements, e.g. {})", arrays.join(", ")),
            });
        }
        crate::unit::find_variable(&self.name, &self.variables, name)
    }
}

fn check_len(function: &'static str, vrs: usize, values: usize) -> Result<()> {
    if vrs != values {
        return Err(Error::LengthMismatch {
            function,
            vrs,
            values,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_elements_are_named_row_major_from_one() {
        assert_eq!(element_names("x", &[]), ["x"]);
        assert_eq!(element_names("v", &[3]), ["v[1]", "v[2]", "v[3]"]);
        assert_eq!(
            element_names("R", &[2, 3]),
            ["R[1,1]", "R[1,2]", "R[1,3]", "R[2,1]", "R[2,2]", "R[2,3]"]
        );
        assert!(element_names("e", &[0]).is_empty());
    }

    #[test]
    fn hex_round_trips_and_refuses_odd_or_foreign_text() {
        let bytes = [0u8, 1, 0x7f, 0x80, 0xff];
        assert_eq!(hex_encode(&bytes), "00017f80ff");
        assert_eq!(hex_decode("00017F80ff").unwrap(), bytes);
        assert_eq!(hex_decode("").unwrap(), Vec::<u8>::new());
        assert!(hex_decode("abc").is_none());
        assert!(hex_decode("zz").is_none());
        assert!(hex_decode("éé").is_none());
    }
}
