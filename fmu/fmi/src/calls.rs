//! The standard-neutral bodies of the FMI functions, shared by [`crate::fmi2::exports`] and
//! [`crate::fmi3::exports`]: the pointer checks, value-reference lookup, the settability rules,
//! reading and writing values through the variable table, the experiment setup, the step, and
//! the FMU-state store with its serialized form.
//!
//! # Safety
//!
//! The `unsafe` functions take the environment's raw pointers: each must be NULL or valid for
//! the documented number of elements (the FMI contract). NULL and misaligned pointers are
//! rejected with a message.

use crate::instance::{describe_kind, CallResult, Failure, Instance, Phase, SavedState};
use crate::model::{Events, Model, StepError};
use crate::state_envelope;
use crate::status::{Standard, Status};
use crate::variables::{
    Accessor, BaseType, Causality, Initial, Slot, SlotTable, Variability, Variable,
};
use std::ffi::{c_char, c_void, CStr};

// ---------------------------------------------------------------------------------------------
// Pointer helpers: the only places that turn environment pointers into references.
// ---------------------------------------------------------------------------------------------

/// Checks a pointer the environment passes for `n` elements of `T`: non-NULL (unless `n` is 0),
/// aligned, and `n` elements fit in memory.
#[inline]
pub fn check_array<T>(ptr: *const T, n: usize, what: &str) -> Result<(), Failure> {
    let size = std::mem::size_of::<T>().max(1);
    if n == 0 || (!ptr.is_null() && ptr.is_aligned() && n <= isize::MAX as usize / size) {
        Ok(())
    } else {
        Err(bad_array(ptr.is_null(), ptr.is_aligned(), n, what))
    }
}

/// Why [`check_array`] refused an array.
#[cold]
#[inline(never)]
fn bad_array(null: bool, aligned: bool, n: usize, what: &str) -> Failure {
    Failure::rejected(if null {
        format!("argument {what} is NULL but {n} element(s) were announced")
    } else if !aligned {
        format!("argument {what} is misaligned")
    } else {
        format!("argument {what}: {n} elements is more than memory can hold")
    })
}

/// An input array from the environment.
///
/// # Safety
/// `ptr` must be NULL or valid for reading `n` elements (FMI contract).
pub unsafe fn input_slice<'a, T>(ptr: *const T, n: usize, what: &str) -> Result<&'a [T], Failure> {
    check_array(ptr, n, what)?;
    if n == 0 {
        return Ok(&[]);
    }
    // SAFETY: non-NULL, aligned, size fits; validity for n elements is the caller's contract.
    Ok(unsafe { std::slice::from_raw_parts(ptr, n) })
}

/// An output array from the environment.
///
/// # Safety
/// `ptr` must be NULL or valid for writing `n` elements (FMI contract).
pub unsafe fn output_slice<'a, T>(
    ptr: *mut T,
    n: usize,
    what: &str,
) -> Result<&'a mut [T], Failure> {
    check_array(ptr as *const T, n, what)?;
    if n == 0 {
        return Ok(&mut []);
    }
    // SAFETY: as `input_slice`, for writing.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
}

/// A single output value from the environment.
///
/// # Safety
/// `ptr` must be NULL or valid for writing one `T`.
pub unsafe fn output_ref<'a, T>(ptr: *mut T, what: &str) -> Result<&'a mut T, Failure> {
    // SAFETY: the caller's contract, for one element.
    let slice = unsafe { output_slice(ptr, 1, what)? };
    Ok(&mut slice[0])
}

/// A C string from the environment.
///
/// # Safety
/// `ptr` must be NULL or point to a NUL-terminated string.
pub unsafe fn input_str<'a>(ptr: *const c_char, what: &str) -> Result<&'a str, Failure> {
    if ptr.is_null() {
        return Err(Failure::rejected(format!("argument {what} is NULL")));
    }
    // SAFETY: non-NULL and NUL-terminated by the FMI contract.
    let s = unsafe { CStr::from_ptr(ptr) };
    s.to_str()
        .map_err(|_| Failure::rejected(format!("argument {what} is not valid UTF-8")))
}

/// `name (vr N)`, for messages.
pub fn describe<M>(v: &Variable<M>) -> String {
    format!("{} (vr {})", v.name, v.value_reference)
}

/// The name of a base type in `standard`'s terms (`Real` / `Float64`).
pub fn type_name(base: BaseType, standard: Standard) -> &'static str {
    match standard {
        Standard::Fmi2 => base.as_str(),
        Standard::Fmi3 => base.fmi3_name(),
    }
}

/// Looks up `vr` as a variable of `base` type (types named in `standard`'s terms).
#[inline]
pub fn variable_of<M: Model>(
    vr: u32,
    base: BaseType,
    standard: Standard,
) -> Result<&'static Variable<M>, Failure> {
    slot_of::<M>(vr, base, standard).map(|s| s.variable)
}

/// The [`Slot`] of `vr`, a variable of `base` type: the hot path is one table load and one
/// compare; the messages are built only on failure.
#[inline]
pub fn slot_of<M: Model>(
    vr: u32,
    base: BaseType,
    standard: Standard,
) -> Result<&'static Slot<M>, Failure> {
    slot_in(M::info().slots(), vr, base, standard)
}

/// [`slot_of`] in `table` (`M::info().slots()`, fetched once per call).
#[inline]
fn slot_in<M: Model>(
    table: &'static SlotTable<M>,
    vr: u32,
    base: BaseType,
    standard: Standard,
) -> Result<&'static Slot<M>, Failure> {
    match table.get(vr) {
        Some(slot) if slot.base == base => Ok(slot),
        found => Err(wrong_variable::<M>(vr, found, base, standard)),
    }
}

/// Why `vr` is not a variable of type `base`: unknown, or of another type.
#[cold]
#[inline(never)]
fn wrong_variable<M: Model>(
    vr: u32,
    found: Option<&Slot<M>>,
    base: BaseType,
    standard: Standard,
) -> Failure {
    match found {
        None => Failure::rejected(format!(
            "unknown value reference {vr} ({} has no such variable)",
            M::info().model_identifier
        )),
        Some(slot) => Failure::rejected(format!(
            "{} is of type {}, not {}",
            describe(slot.variable),
            type_name(slot.base, standard),
            type_name(base, standard)
        )),
    }
}

/// Whether `v` (which has a setter) may be set in `phase` by its causality, variability and
/// initial (FMI 2.0 section 4.2.4; the same in FMI 3.0 for the variables these FMUs have). Each
/// variable's phases are computed from this once, into its [`Slot`].
pub fn settable_in<M>(v: &Variable<M>, phase: Phase) -> bool {
    match phase {
        Phase::Instantiated => {
            v.causality == Causality::Input
                || matches!(v.initial, Some(Initial::Exact) | Some(Initial::Approx))
        }
        Phase::InitializationMode => {
            v.causality == Causality::Input || v.initial == Some(Initial::Exact)
        }
        Phase::StepComplete => {
            v.causality == Causality::Input
                || (v.causality == Causality::Parameter && v.variability == Variability::Tunable)
        }
        _ => false,
    }
}

/// Whether `v` may be set in `phase` (FMI 2.0 section 4.2.4; the same in FMI 3.0 for the
/// variables these FMUs have).
pub fn check_settable<M: Model>(
    v: &Variable<M>,
    phase: Phase,
    standard: Standard,
) -> Result<(), Failure> {
    if v.accessor.settable() && settable_in(v, phase) {
        Ok(())
    } else {
        Err(not_settable(v, phase, standard))
    }
}

/// [`check_settable`] through the slot's precomputed phases.
#[inline]
fn check_slot_settable<M: Model>(
    slot: &Slot<M>,
    phase: Phase,
    standard: Standard,
) -> Result<(), Failure> {
    if slot.settable_in & phase.bit() != 0 {
        Ok(())
    } else {
        Err(not_settable(slot.variable, phase, standard))
    }
}

/// Why `v` cannot be set in `phase`.
#[cold]
#[inline(never)]
fn not_settable<M>(v: &Variable<M>, phase: Phase, standard: Standard) -> Failure {
    if !v.accessor.settable() {
        return Failure::rejected(format!(
            "{} has causality {} and cannot be set",
            describe(v),
            v.causality.as_str()
        ));
    }
    Failure::rejected(format!(
        "{} ({} {}) cannot be set in state {}: fixed parameters are set before \
         {}ExitInitializationMode",
        describe(v),
        v.variability.as_str(),
        v.causality.as_str(),
        phase.name(standard),
        prefix(standard)
    ))
}

/// Before reading calculated variables: in initialization mode (re)build the model, then let it
/// bring its calculated values up to date with the inputs.
#[inline(always)]
pub fn prepare_get<M: Model>(
    instance: &mut Instance<M>,
    function: &str,
    vrs: &[u32],
) -> Result<(), Failure> {
    let table = M::info().slots();
    let needs_model = vrs
        .iter()
        .any(|vr| table.get(*vr).is_some_and(|s| s.calculated));
    if !needs_model {
        return Ok(());
    }
    if instance.phase == Phase::InitializationMode {
        instance.ensure_initialized(function)?;
    }
    if !instance.dirty && !instance.calculated {
        let time = instance.time;
        instance
            .model
            .calculate(time)
            .map_err(|e| Failure::rejected(format!("outputs cannot be computed: {e}")))?;
        instance.calculated = true;
    }
    Ok(())
}

/// Reads `vrs` into `out` through the table.
#[inline]
pub fn get_values<M: Model, T>(
    instance: &mut Instance<M>,
    function: &str,
    vrs: &[u32],
    out: &mut [T],
    base: BaseType,
    read: impl Fn(&Accessor<M>, &M) -> Option<T>,
) -> CallResult {
    get_values_with(instance, function, vrs, out, base, read, |_, _| None)
}

/// [`get_values`] where a value reference that is no table variable may still be answered by
/// `other` (FMI 3.0's independent variable `time`); `None` refuses it as unknown.
pub fn get_values_with<M: Model, T>(
    instance: &mut Instance<M>,
    function: &str,
    vrs: &[u32],
    out: &mut [T],
    base: BaseType,
    read: impl Fn(&Accessor<M>, &M) -> Option<T>,
    other: impl Fn(u32, &Instance<M>) -> Option<T>,
) -> CallResult {
    prepare_get(instance, function, vrs)?;
    let standard = instance.logger.standard();
    let table = M::info().slots();
    for (&vr, slot) in vrs.iter().zip(out.iter_mut()) {
        match table.get(vr) {
            Some(found) if found.base == base => {
                match read(&found.variable.accessor, &instance.model) {
                    Some(x) => *slot = x,
                    None => return Err(not_available(found.variable)),
                }
            }
            found => *slot = not_in_table(vr, found, base, standard, instance, &other)?,
        }
    }
    Ok(Status::Ok)
}

/// A value of [`get_values_with`] that is not a table variable of type `base`: `other`'s, or
/// the refusal.
#[cold]
#[inline(never)]
fn not_in_table<M: Model, T>(
    vr: u32,
    found: Option<&Slot<M>>,
    base: BaseType,
    standard: Standard,
    instance: &Instance<M>,
    other: &impl Fn(u32, &Instance<M>) -> Option<T>,
) -> Result<T, Failure> {
    if found.is_none() {
        if let Some(x) = other(vr, instance) {
            return Ok(x);
        }
    }
    Err(wrong_variable::<M>(vr, found, base, standard))
}

/// A value read before the model has it.
#[cold]
#[inline(never)]
fn not_available<M>(v: &Variable<M>) -> Failure {
    Failure::rejected(format!(
        "{} is not available before the model is initialized",
        describe(v)
    ))
}

/// The most values a set call checks into a buffer of their slots on the stack (one lookup per
/// value); longer calls look each value up again for writing.
const SET_BATCH: usize = 16;

/// Checks every value first, then writes them all: a rejected call changes nothing.
pub fn set_values<M: Model, T: Copy>(
    instance: &mut Instance<M>,
    vrs: &[u32],
    values: &[T],
    base: BaseType,
    check: impl Fn(&Variable<M>, T) -> Result<(), String>,
    write: impl Fn(&Accessor<M>, &mut M, T),
) -> CallResult {
    let standard = instance.logger.standard();
    let phase = instance.phase;
    let table = M::info().slots();
    // Two passes without allocating (this runs for every set call of every step): all checks,
    // then all writes, through the slots the checks found (or, for long calls, looked up again:
    // the second lookup cannot fail after the first succeeded).
    let mut slots: [Option<&'static Slot<M>>; SET_BATCH] = [None; SET_BATCH];
    for (i, (&vr, &value)) in vrs.iter().zip(values).enumerate() {
        let slot = slot_in(table, vr, base, standard)?;
        check_slot_settable(slot, phase, standard)?;
        check(slot.variable, value).map_err(Failure::rejected)?;
        if let Some(keep) = slots.get_mut(i) {
            *keep = Some(slot);
        }
    }
    let mut input = false;
    for (i, (&vr, &value)) in vrs.iter().zip(values).enumerate() {
        let v = match slots.get(i) {
            Some(Some(slot)) => slot.variable,
            _ => slot_in(table, vr, base, standard)?.variable,
        };
        write(&v.accessor, &mut instance.model, value);
        if v.causality == Causality::Parameter && phase != Phase::StepComplete {
            instance.dirty = true;
        }
        input |= v.causality == Causality::Input;
    }
    if input {
        instance.model.inputs_set();
    }
    Ok(Status::Ok)
}

/// `min <= x <= max`, else a message naming the variable (`name` is only called on failure:
/// this runs for every value set).
pub fn check_range<T: PartialOrd + std::fmt::Display + Copy>(
    name: impl FnOnce() -> String,
    x: T,
    min: Option<T>,
    max: Option<T>,
) -> Result<(), String> {
    if let Some(lo) = min {
        if x < lo {
            return Err(format!("{} = {x} is below its min = {lo}", name()));
        }
    }
    if let Some(hi) = max {
        if x > hi {
            return Err(format!("{} = {x} is above its max = {hi}", name()));
        }
    }
    Ok(())
}
// ---------------------------------------------------------------------------------------------
// FMU state
// ---------------------------------------------------------------------------------------------

/// Finds a saved state of this instance.
pub fn saved_state<M: Model>(
    instance: &Instance<M>,
    state: *mut c_void,
) -> Result<&SavedState<M::Snapshot>, Failure> {
    if state.is_null() {
        return Err(Failure::rejected("argument FMUstate is NULL"));
    }
    instance
        .states
        .get(&(state as usize))
        .map(|b| b.as_ref())
        .ok_or_else(|| {
            Failure::rejected(format!(
                "FMUstate {state:p} is not a live state of this instance (freed, or from \
                 another instance?)"
            ))
        })
}

/// Stores `saved` in `*slot`: into the state it already points to, or a new one.
pub fn store_state<M: Model>(
    instance: &mut Instance<M>,
    slot: &mut *mut c_void,
    saved: SavedState<M::Snapshot>,
) -> Result<(), Failure> {
    if slot.is_null() {
        let boxed = Box::new(saved);
        let key = &*boxed as *const SavedState<M::Snapshot> as usize;
        instance.states.insert(key, boxed);
        *slot = key as *mut c_void;
        return Ok(());
    }
    match instance.states.get_mut(&(*slot as usize)) {
        Some(existing) => {
            **existing = saved;
            Ok(())
        }
        None => Err(Failure::rejected(format!(
            "*FMUstate = {:p} is neither NULL nor a live state of this instance",
            *slot
        ))),
    }
}

/// The serialized form of a saved state: a [`state_envelope`] (GUID, kind, CRC-32) around the
/// JSON of the state (f64 round-trips exactly).
/// Its GUID field is the FMU's GUID (FMI 2.0) or instantiation token (FMI 3.0).
pub fn serialize<M: Model>(
    saved: &SavedState<M::Snapshot>,
    standard: Standard,
) -> Result<Vec<u8>, Failure> {
    let payload = serde_json::to_vec(saved)
        .map_err(|e| Failure::model(format!("the FMU state cannot be serialized: {e}")))?;
    state_envelope::encode(
        crate::xml::token::<M>(standard),
        &M::snapshot_kind(&saved.model),
        &payload,
    )
    .map_err(|e| Failure::model(format!("the FMU state cannot be serialized: {e}")))
}

/// Reads a serialized state for `instance`, checking in order: the envelope (magic, version,
/// checksum, lengths), the GUID, the kind against the instance's, the payload, the payload's
/// own kind against the envelope's, the layer's part, and the model's (by restoring it into a
/// scratch model, which validates every value; then it must be initialized if the phase says
/// so, and every parameter and input within what the setters accept). Nothing of `instance`
/// changes.
pub fn deserialize<M: Model>(
    instance: &Instance<M>,
    bytes: &[u8],
) -> Result<SavedState<M::Snapshot>, Failure> {
    let envelope = state_envelope::decode(bytes).map_err(|e| Failure::rejected(e.to_string()))?;
    let standard = instance.logger.standard();
    let guid = crate::xml::token::<M>(standard);
    if envelope.guid != guid {
        let what = match standard {
            Standard::Fmi2 => "GUID",
            Standard::Fmi3 => "instantiationToken",
        };
        return Err(Failure::rejected(format!(
            "serialized state is for {what} {}, this FMU is {guid}",
            envelope.guid
        )));
    }
    instance.check_kind(envelope.kind)?;
    let saved: SavedState<M::Snapshot> = serde_json::from_slice(envelope.payload)
        .map_err(|e| Failure::rejected(format!("the serialized state is not valid: {e}")))?;
    let payload_kind = M::snapshot_kind(&saved.model);
    if payload_kind != envelope.kind {
        return Err(Failure::rejected(format!(
            "the serialized state's payload is for {} but its envelope says {}",
            describe_kind(&payload_kind),
            describe_kind(envelope.kind)
        )));
    }
    saved.check().map_err(Failure::rejected)?;
    let mut scratch = M::new();
    scratch
        .restore(saved.model.clone())
        .map_err(|e| Failure::rejected(format!("the serialized state cannot be restored: {e}")))?;
    let stepping = matches!(
        saved.phase,
        Phase::StepComplete | Phase::StepFailed | Phase::Terminated
    );
    if stepping && !scratch.is_initialized() {
        return Err(Failure::rejected(format!(
            "the serialized state is in phase {:?} but its model is not initialized",
            saved.phase
        )));
    }
    check_settable_values(&scratch).map_err(|e| {
        Failure::rejected(format!(
            "the serialized state holds a value {}Set* refuses: {e}",
            prefix(standard)
        ))
    })?;
    Ok(saved)
}

/// Every parameter and input of `model` holds a value the setters would accept: finite, within
/// its `min`/`max`.
pub fn check_settable_values<M: Model>(model: &M) -> Result<(), String> {
    for v in M::info().variables.iter().filter(|v| v.accessor.settable()) {
        match v.accessor {
            Accessor::Real { get, min, max, .. } => {
                if let Some(x) = get(model) {
                    if !x.is_finite() {
                        return Err(format!("{} = {x} is not finite", describe(v)));
                    }
                    check_range(|| describe(v), x, min, max)?;
                }
            }
            Accessor::Integer { get, min, max, .. } => {
                if let Some(x) = get(model) {
                    check_range(|| describe(v), x, min, max)?;
                }
            }
            Accessor::Boolean { .. } | Accessor::String { .. } => {}
        }
    }
    Ok(())
}

/// The function-name prefix of a standard, for messages.
pub fn prefix(standard: Standard) -> &'static str {
    match standard {
        Standard::Fmi2 => "fmi2",
        Standard::Fmi3 => "fmi3",
    }
}

// ---------------------------------------------------------------------------------------------
// Values by base type: what a getter reads and a setter checks and writes, for both standards.
// ---------------------------------------------------------------------------------------------

/// Reads a `Real` / `Float64`.
pub fn read_real<M>(a: &Accessor<M>, m: &M) -> Option<f64> {
    match a {
        Accessor::Real { get, .. } => get(m),
        _ => None,
    }
}

/// A `Real` value to set: finite, within `min`/`max`.
#[inline]
pub fn check_real<M>(v: &Variable<M>, x: f64) -> Result<(), String> {
    if let Accessor::Real { min, max, .. } = v.accessor {
        if x.is_finite() && min.is_none_or(|lo| x >= lo) && max.is_none_or(|hi| x <= hi) {
            return Ok(());
        }
    }
    refuse_real(v, x)
}

/// [`check_real`]'s verdict with its message, off the hot path.
#[cold]
#[inline(never)]
fn refuse_real<M>(v: &Variable<M>, x: f64) -> Result<(), String> {
    if !x.is_finite() {
        return Err(format!(
            "{} = {x} rejected: not a finite number",
            describe(v)
        ));
    }
    match v.accessor {
        Accessor::Real { min, max, .. } => check_range(|| describe(v), x, min, max),
        _ => Ok(()),
    }
}

/// Writes a checked `Real`.
pub fn write_real<M>(a: &Accessor<M>, m: &mut M, x: f64) {
    if let Accessor::Real { set: Some(set), .. } = a {
        set(m, x)
    }
}

/// Reads an `Integer` / `Int32`.
pub fn read_integer<M>(a: &Accessor<M>, m: &M) -> Option<i32> {
    match a {
        Accessor::Integer { get, .. } => get(m),
        _ => None,
    }
}

/// An `Integer` value to set: within `min`/`max`.
pub fn check_integer<M>(v: &Variable<M>, x: i32) -> Result<(), String> {
    match v.accessor {
        Accessor::Integer { min, max, .. } => check_range(|| describe(v), x, min, max),
        _ => Ok(()),
    }
}

/// Writes a checked `Integer`.
pub fn write_integer<M>(a: &Accessor<M>, m: &mut M, x: i32) {
    if let Accessor::Integer { set: Some(set), .. } = a {
        set(m, x)
    }
}

/// Reads a `Boolean`.
pub fn read_boolean<M>(a: &Accessor<M>, m: &M) -> Option<bool> {
    match a {
        Accessor::Boolean { get, .. } => get(m),
        _ => None,
    }
}

/// Writes a `Boolean`.
pub fn write_boolean<M>(a: &Accessor<M>, m: &mut M, x: bool) {
    if let Accessor::Boolean { set: Some(set), .. } = a {
        set(m, x)
    }
}

/// Reads a `String`.
pub fn read_string<M>(a: &Accessor<M>, m: &M) -> Option<String> {
    match a {
        Accessor::String { get, .. } => get(m),
        _ => None,
    }
}

/// Writes a `String`.
pub fn write_string<M>(a: &Accessor<M>, m: &mut M, x: &str) {
    if let Accessor::String { set: Some(set), .. } = a {
        set(m, x)
    }
}

/// Reads the Strings `vrs` into `out`; the C strings stay valid in `instance.strings` until the
/// next string read of the instance.
pub fn get_strings<M: Model>(
    instance: &mut Instance<M>,
    function: &str,
    vrs: &[u32],
    out: &mut [*const c_char],
) -> CallResult {
    let mut strings = vec![String::new(); vrs.len()];
    get_values(
        instance,
        function,
        vrs,
        &mut strings,
        BaseType::String,
        read_string,
    )?;
    instance.strings = strings
        .into_iter()
        .map(|s| std::ffi::CString::new(s.replace('\0', "")).unwrap_or_default())
        .collect();
    for (slot, s) in out.iter_mut().zip(&instance.strings) {
        *slot = s.as_ptr();
    }
    Ok(Status::Ok)
}

/// Checks, then writes the C strings `values` to the Strings `vrs`.
///
/// # Safety
/// Each value must be NULL or NUL-terminated.
pub unsafe fn set_strings<M: Model>(
    instance: &mut Instance<M>,
    vrs: &[u32],
    values: &[*const c_char],
) -> CallResult {
    let mut strings = Vec::with_capacity(values.len());
    for (i, p) in values.iter().enumerate() {
        // SAFETY: each string NULL or NUL-terminated, the caller's contract.
        strings.push(unsafe { input_str(*p, &format!("value[{i}]"))? });
    }
    set_values(
        instance,
        vrs,
        &strings,
        BaseType::String,
        |_, _| Ok(()),
        write_string,
    )
}

// ---------------------------------------------------------------------------------------------
// Experiment, step, reset
// ---------------------------------------------------------------------------------------------

/// Checks and stores the experiment (`fmi2SetupExperiment`, the arguments of
/// `fmi3EnterInitializationMode`).
pub fn set_up_experiment<M: Model>(
    instance: &mut Instance<M>,
    tolerance: Option<f64>,
    start_time: f64,
    stop_time: Option<f64>,
) -> CallResult {
    if !start_time.is_finite() {
        return Err(Failure::rejected(format!(
            "startTime = {start_time} is not finite"
        )));
    }
    if let Some(tolerance) = tolerance.filter(|t| !(t.is_finite() && *t > 0.0)) {
        return Err(Failure::rejected(format!(
            "tolerance = {tolerance} must be finite and positive"
        )));
    }
    if let Some(stop_time) = stop_time.filter(|t| !(t.is_finite() && *t >= start_time)) {
        return Err(Failure::rejected(format!(
            "stopTime = {stop_time} must be finite and >= startTime = {start_time}"
        )));
    }
    instance.start_time = start_time;
    instance.time = start_time;
    instance.stop_time = stop_time;
    instance.dirty = true;
    Ok(Status::Ok)
}

/// Leaves initialization mode: builds the model from the parameters (validating them); steps
/// follow.
pub fn exit_initialization_mode<M: Model>(
    instance: &mut Instance<M>,
    function: &str,
) -> CallResult {
    instance
        .ensure_initialized(function)
        .map_err(|f| Failure::model(f.message))?;
    instance.time = instance.start_time;
    instance.phase = Phase::StepComplete;
    instance.model.start_stepping();
    Ok(Status::Ok)
}

/// Back to the start values, as after instantiation.
pub fn reset<M: Model>(instance: &mut Instance<M>) -> CallResult {
    instance.model = M::new();
    instance.phase = Phase::Instantiated;
    instance.time = 0.0;
    instance.start_time = 0.0;
    instance.stop_time = None;
    instance.dirty = true;
    instance.strings.clear();
    Ok(Status::Ok)
}

/// Largest mismatch between `currentCommunicationPoint` and the instance's time accepted as
/// rounding (relative to max(1, |t|)).
const TIME_TOLERANCE: f64 = 1e-9;

/// One communication step from `t` by `h`: the arguments are checked against the instance's
/// time and stop time, then the model steps. A discarded step leaves the instance at its last
/// successful time in [`Phase::StepFailed`] (`fmi2Discard` / `fmi3Discard`).
pub fn do_step<M: Model>(instance: &mut Instance<M>, t: f64, h: f64) -> CallResult {
    if !t.is_finite() {
        return Err(Failure::rejected(format!(
            "currentCommunicationPoint = {t} is not finite"
        )));
    }
    if !(h.is_finite() && h > 0.0) {
        return Err(Failure::rejected(format!(
            "communicationStepSize = {h} must be finite and positive"
        )));
    }
    let tolerance = TIME_TOLERANCE * instance.time.abs().max(1.0);
    if (t - instance.time).abs() > tolerance {
        return Err(Failure::rejected(format!(
            "currentCommunicationPoint = {t} but the FMU is at t = {}",
            instance.time
        )));
    }
    if let Some(stop) = instance.stop_time {
        if t + h > stop + TIME_TOLERANCE * stop.abs().max(1.0) {
            return Err(Failure::rejected(format!(
                "the step to {} passes stopTime = {stop}",
                t + h
            )));
        }
    }
    let mut events = Events::new();
    let result = instance.model.do_step(t, h, &mut events);
    instance.log_events(&events);
    match result {
        Ok(()) => {
            instance.time = t + h;
            Ok(Status::Ok)
        }
        Err(StepError::Discard {
            message,
            last_successful_time,
        }) => {
            instance.time = last_successful_time;
            instance.phase = Phase::StepFailed;
            Err(Failure::discard(format!(
                "step from t = {t} by {h} stopped at t = {last_successful_time}: {message}"
            )))
        }
        Err(StepError::Error(message)) => Err(Failure::model(format!(
            "step from t = {t} by {h} failed: {message}"
        ))),
    }
}

// ---------------------------------------------------------------------------------------------
// FMU state bodies (the handles are `fmi2FMUstate` / `fmi3FMUState`, both `void *`)
// ---------------------------------------------------------------------------------------------

/// Get FMU state: a new state, or the given one overwritten when `*FMUstate` is non-NULL.
///
/// # Safety
/// `fmu_state` must be NULL or valid for reading and writing one pointer.
pub unsafe fn get_fmu_state<M: Model>(
    instance: &mut Instance<M>,
    fmu_state: *mut *mut c_void,
) -> CallResult {
    // SAFETY: FMI contract on `fmu_state`.
    let slot = unsafe { output_ref(fmu_state, "FMUstate")? };
    let saved = instance.save();
    store_state(instance, slot, saved)?;
    Ok(Status::Ok)
}

/// Set FMU state: the instance continues from the saved state (which stays valid); a state of
/// another kind is refused and nothing changes.
pub fn set_fmu_state<M: Model>(instance: &mut Instance<M>, fmu_state: *mut c_void) -> CallResult {
    let saved = saved_state(instance, fmu_state)?.clone();
    instance.load(&saved)?;
    instance.logger.event(&format!(
        "FMU state restored (t = {}, state {})",
        instance.time,
        instance.phase.name(instance.logger.standard())
    ));
    Ok(Status::Ok)
}

/// Free FMU state: frees `*FMUstate` and sets it to NULL; a NULL `*FMUstate` is ignored.
///
/// # Safety
/// `fmu_state` must be NULL or valid for reading and writing one pointer.
pub unsafe fn free_fmu_state<M: Model>(
    instance: &mut Instance<M>,
    fmu_state: *mut *mut c_void,
) -> CallResult {
    // SAFETY: FMI contract on `fmu_state`.
    let slot = unsafe { output_ref(fmu_state, "FMUstate")? };
    if slot.is_null() {
        return Ok(Status::Ok);
    }
    match instance.states.remove(&(*slot as usize)) {
        Some(_) => {
            *slot = std::ptr::null_mut();
            Ok(Status::Ok)
        }
        None => Err(Failure::rejected(format!(
            "*FMUstate = {:p} is not a live state of this instance",
            *slot
        ))),
    }
}

/// Serialized FMU state size.
///
/// # Safety
/// `size` must be NULL or valid for writing one `size_t`.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    instance: &mut Instance<M>,
    fmu_state: *mut c_void,
    size: *mut usize,
) -> CallResult {
    // SAFETY: FMI contract on `size`.
    let out = unsafe { output_ref(size, "size")? };
    let bytes = serialize::<M>(
        saved_state(instance, fmu_state)?,
        instance.logger.standard(),
    )?;
    *out = bytes.len();
    Ok(Status::Ok)
}

/// Serialize FMU state: `size` must be what the size function reported.
///
/// # Safety
/// `serialized_state` must be NULL or valid for writing `size` bytes.
pub unsafe fn serialize_fmu_state<M: Model>(
    instance: &mut Instance<M>,
    fmu_state: *mut c_void,
    serialized_state: *mut u8,
    size: usize,
) -> CallResult {
    let standard = instance.logger.standard();
    let bytes = serialize::<M>(saved_state(instance, fmu_state)?, standard)?;
    if size != bytes.len() {
        return Err(Failure::rejected(format!(
            "size = {size} but the serialized state has {} bytes (see \
             {}SerializedFMU{}Size)",
            bytes.len(),
            prefix(standard),
            match standard {
                Standard::Fmi2 => "state",
                Standard::Fmi3 => "State",
            }
        )));
    }
    // SAFETY: FMI contract on `serialized_state` for `size` bytes.
    let out = unsafe { output_slice(serialized_state, size, "serializedState")? };
    if size == 0 {
        return Err(Failure::rejected("argument serializedState is empty"));
    }
    out.copy_from_slice(&bytes);
    Ok(Status::Ok)
}

/// Deserialize FMU state: a new state of this instance (or `*FMUstate` overwritten). Bytes that
/// are not a state this instance wrote or could have written (another FMU, another kind, a
/// changed byte, an inconsistent value) are refused, and nothing changes.
///
/// # Safety
/// `serialized_state` must be NULL or valid for reading `size` bytes; `fmu_state` NULL or valid
/// for reading and writing one pointer.
pub unsafe fn deserialize_fmu_state<M: Model>(
    instance: &mut Instance<M>,
    serialized_state: *const u8,
    size: usize,
    fmu_state: *mut *mut c_void,
) -> CallResult {
    if size == 0 {
        return Err(Failure::rejected("size = 0: no serialized state given"));
    }
    // SAFETY: FMI contract on `serialized_state` for `size` bytes.
    let bytes = unsafe { input_slice(serialized_state, size, "serializedState")? };
    // SAFETY: FMI contract on `fmu_state`.
    let slot = unsafe { output_ref(fmu_state, "FMUstate")? };
    let saved = deserialize(instance, bytes)?;
    store_state(instance, slot, saved)?;
    Ok(Status::Ok)
}
