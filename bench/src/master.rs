//! The fixed-step co-simulation master.
//!
//! Algorithms ([`Algorithm`]), each with its call order at a macro step from `t` to `t + h`:
//! - **`feedthrough`** (the old name `jacobi` still works, with a deprecation note): at `t` every
//!   connection is exchanged in an order that resolves direct feedthrough: a unit whose outputs
//!   depend on its inputs gets its inputs before anyone reads those outputs; then every unit
//!   steps. The loop of a hand-written FMPy script that sets the attitude, reads the command,
//!   then steps. A cycle of direct-feedthrough connections (an algebraic loop) is refused.
//! - **`parallel`** (Jacobi): every unit steps from `t`; at `t + h` every connected output is
//!   read, then every input set. No unit sees an output of the same communication point before
//!   it steps: one step of delay on every connection, as libcosim and FMU containers in
//!   parallel mode do.
//! - **`gauss-seidel`**: units step one after another in `order`; each pulls its inputs just
//!   before its step, so it sees outputs of earlier units at `t + h` and of later ones at `t`.
//!
//! A discarded step either ends the run (the unit's terminated flag or no rollback) or, with
//! rollback enabled and every unit able to save its state, is retried from the saved state in
//! two halves (up to [`MAX_HALVINGS`] times). The master writes nothing itself: [`Observer`]s
//! sample the units at every communication point, after its exchange.
//!
//! Paced runs: when a unit reports a [`SimulationUnit::paced_time`] (the HIL unit: the motion
//! capture's time of the pose it holds), the communication points are its times, not multiples
//! of the step. Each macro step from `t` steps that unit first (with the nominal step size; it
//! waits for the next pose), takes its paced time as `t + h`, then steps every other unit from
//! `t` by that `h`, in the algorithm's order (under Gauss-Seidel the pacing unit must be first in
//! `order`). Units are given no stop time (the last pose may fall just after it), and the run
//! ends at the first paced time at or after the stop time. Runs without such a unit are
//! unchanged.

use crate::error::{Error, Result};
use crate::fmi2::model_description::Causality;
use crate::fmi2::StepStatus;
use crate::unit::SimulationUnit;
use crate::unit::VariableType;

/// How many times a discarded macro step is halved before giving up.
pub const MAX_HALVINGS: u32 = 6;

/// The master algorithm (module docs: the call order of each).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// Exchange at `t` in an order that resolves direct feedthrough, then step all units.
    #[default]
    #[serde(alias = "jacobi")]
    Feedthrough,
    /// Jacobi: step all units, then read every output and set every input.
    Parallel,
    /// Step units in order, each with the freshest inputs.
    GaussSeidel,
}

impl Algorithm {
    /// The name in system files.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Feedthrough => "feedthrough",
            Algorithm::Parallel => "parallel",
            Algorithm::GaussSeidel => "gauss-seidel",
        }
    }
}

/// A connection from an output to an input, by unit and variable index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Connection {
    /// Source (unit index, variable index).
    pub from: (usize, usize),
    /// Destination (unit index, variable index).
    pub to: (usize, usize),
}

/// Something that samples the units at communication points (CSV recorder, summaries).
pub trait Observer {
    /// Called at the start time (after initialization and the first exchange) and after every
    /// macro step.
    fn observe(&mut self, t: f64, units: &mut [Box<dyn SimulationUnit>]) -> Result<()>;
}

/// Something that sets unit inputs from outside before each step (input files, scenarios).
pub trait Manipulator {
    /// Called at each communication point t before the exchange.
    fn apply(&mut self, t: f64, units: &mut [Box<dyn SimulationUnit>]) -> Result<()>;
}

/// Experiment settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    /// Start time (s).
    pub start_time: f64,
    /// Stop time (s).
    pub stop_time: f64,
    /// Communication step (s).
    pub step_size: f64,
    /// Algorithm.
    pub algorithm: Algorithm,
    /// Unit order for Gauss-Seidel (indices); all units, each once.
    pub order: Vec<usize>,
    /// Save states every step and retry discarded steps.
    pub rollback: bool,
}

impl Experiment {
    /// Communication steps of a fixed-step run: as many as fit, with less than 1e-9 of a step
    /// left over (the last step may be shorter).
    pub fn steps(&self) -> u64 {
        ((self.stop_time - self.start_time) / self.step_size - 1e-9)
            .ceil()
            .max(0.0) as u64
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RunReport {
    /// Completed macro steps.
    pub steps: u64,
    /// Final time reached.
    pub end_time: f64,
    /// Set when a unit ended the run early (Discard / terminated), with the reason.
    pub ended_early: Option<String>,
    /// Number of rolled-back (retried) steps.
    pub rollbacks: u64,
    /// The signal that stopped the run, if one did ([`crate::stop`]).
    pub stopped: Option<crate::stop::Signal>,
}

/// One batch of values moved from one source unit to one destination unit.
#[derive(Debug, Clone, Default)]
struct Transfer {
    src: usize,
    src_var: Vec<usize>,
    real: (Vec<u32>, Vec<u32>, Vec<f64>),
    integer: (Vec<u32>, Vec<u32>, Vec<i32>),
    boolean: (Vec<u32>, Vec<u32>, Vec<bool>),
    string: (Vec<u32>, Vec<u32>),
    /// The string values read, until they are set.
    strings: Vec<String>,
}

/// The fixed-step master over a system of units.
pub struct CoSimMaster {
    units: Vec<Box<dyn SimulationUnit>>,
    experiment: Experiment,
    /// Transfers into each unit.
    inputs: Vec<Vec<Transfer>>,
    /// Order of the exchange for Jacobi.
    exchange_order: Vec<usize>,
    /// Unit-level cycle without an algebraic loop: exchange twice.
    exchange_twice: bool,
    /// The unit that paces the run, if one does ([`SimulationUnit::paced_time`]).
    pacer: Option<usize>,
}

fn qualified(units: &[Box<dyn SimulationUnit>], (u, v): (usize, usize)) -> String {
    format!("{}.{}", units[u].name(), units[u].variables()[v].name)
}

/// Whether SIGINT / SIGTERM asked to stop; if so, notes it (signal, time, steps) in the report.
fn stopped_by_signal(report: &mut RunReport, t: f64) -> bool {
    let Some(signal) = crate::stop::requested() else {
        return false;
    };
    report.stopped = Some(signal);
    report.ended_early = Some(format!(
        "stopped by {} at t = {t} s after {} steps; the results hold what was computed",
        signal.name(),
        report.steps
    ));
    true
}

impl CoSimMaster {
    /// Checks the connections (causality, types, algebraic loops) and builds the master.
    pub fn new(
        units: Vec<Box<dyn SimulationUnit>>,
        connections: &[Connection],
        experiment: Experiment,
    ) -> Result<CoSimMaster> {
        let n = units.len();
        let mut order_seen = vec![false; n];
        for &u in &experiment.order {
            if u >= n || order_seen[u] {
                return Err(Error::Usage(format!(
                    "unit order must name every unit exactly once (index {u})"
                )));
            }
            order_seen[u] = true;
        }
        if order_seen.iter().any(|s| !s) {
            return Err(Error::Usage(
                "unit order must name every unit exactly once".into(),
            ));
        }
        if !(experiment.step_size > 0.0 && experiment.step_size.is_finite()) {
            return Err(Error::Usage(format!(
                "step size must be positive and finite, got {}",
                experiment.step_size
            )));
        }
        if experiment.stop_time.partial_cmp(&experiment.start_time)
            == Some(std::cmp::Ordering::Less)
            || experiment.stop_time.is_nan()
            || experiment.start_time.is_nan()
        {
            return Err(Error::Usage(format!(
                "stop time {} is before start time {}",
                experiment.stop_time, experiment.start_time
            )));
        }
        let mut driven = std::collections::HashMap::new();
        for c in connections {
            let (from, to) = (qualified(&units, c.from), qualified(&units, c.to));
            let fv = &units[c.from.0].variables()[c.from.1];
            let tv = &units[c.to.0].variables()[c.to.1];
            let bad = |detail: String| Error::BadConnection {
                from: from.clone(),
                to: to.clone(),
                detail,
            };
            let fk = units[c.from.0].variable_type(c.from.1);
            let tk = units[c.to.0].variable_type(c.to.1);
            if !tk.accepts(fk) {
                return Err(bad(format!(
                    "type mismatch: {from} is {} but {to} is {}; connect variables of the same type{}",
                    fk.name(),
                    tk.name(),
                    if fk.is_fmi2() && tk.is_fmi2() {
                        ""
                    } else {
                        " (or, FMI 3.0, into a type that holds every value: Float32/UInt32 into Float64 or Real, a narrower integer into a wider one)"
                    }
                )));
            }
            if !matches!(
                fv.causality,
                Causality::Output
                    | Causality::CalculatedParameter
                    | Causality::Local
                    | Causality::Parameter
            ) {
                return Err(bad(format!(
                    "{from} has causality {:?}; the source must be an output",
                    fv.causality
                )));
            }
            if tv.causality != Causality::Input {
                return Err(bad(format!(
                    "{to} has causality {:?}; the destination must be an input",
                    tv.causality
                )));
            }
            if let Some(prev) = driven.insert(c.to, c.from) {
                return Err(bad(format!(
                    "{to} is already driven by {}; an input takes one connection",
                    qualified(&units, prev)
                )));
            }
        }
        let pacers: Vec<usize> = (0..n)
            .filter(|&u| units[u].paced_time().is_some())
            .collect();
        if pacers.len() > 1 {
            let names: Vec<&str> = pacers.iter().map(|&u| units[u].name()).collect();
            return Err(Error::UnitUnavailable {
                unit: units[pacers[1]].name().into(),
                detail: format!(
                    "units {} all pace the run (HIL); a system can have one",
                    names.join(", ")
                ),
            });
        }
        let pacer = pacers.first().copied();
        if let Some(p) = pacer {
            if experiment.algorithm == Algorithm::GaussSeidel
                && experiment.order.first() != Some(&p)
            {
                return Err(Error::UnitUnavailable {
                    unit: units[p].name().into(),
                    detail: "paces the run (HIL: its time is the motion capture's) and must step \
                             first under gauss-seidel: put it first in `order`"
                        .into(),
                });
            }
        }
        if experiment.algorithm == Algorithm::Feedthrough {
            // Parallel and Gauss-Seidel never read an output computed from an input set at the
            // same point before it: a feedthrough cycle is no loop for them.
            check_algebraic_loops(&units, connections, &experiment.order)?;
        }

        let mut inputs: Vec<Vec<Transfer>> = vec![Vec::new(); n];
        for c in connections {
            let list = &mut inputs[c.to.0];
            let idx = match list.iter().position(|t| t.src == c.from.0) {
                Some(i) => i,
                None => {
                    list.push(Transfer {
                        src: c.from.0,
                        ..Default::default()
                    });
                    list.len() - 1
                }
            };
            let t = &mut list[idx];
            let fv = &units[c.from.0].variables()[c.from.1];
            let tv = &units[c.to.0].variables()[c.to.1];
            match fv.kind.access_type() {
                VariableType::Real => {
                    t.src_var.push(c.from.1);
                    t.real.0.push(fv.vr);
                    t.real.1.push(tv.vr);
                    t.real.2.push(0.0);
                }
                VariableType::Integer | VariableType::Enumeration => {
                    t.integer.0.push(fv.vr);
                    t.integer.1.push(tv.vr);
                    t.integer.2.push(0);
                }
                VariableType::Boolean => {
                    t.boolean.0.push(fv.vr);
                    t.boolean.1.push(tv.vr);
                    t.boolean.2.push(false);
                }
                _ => {
                    t.string.0.push(fv.vr);
                    t.string.1.push(tv.vr);
                }
            }
        }
        let (exchange_order, exchange_twice) =
            exchange_order(&units, connections, &experiment.order);
        Ok(CoSimMaster {
            units,
            experiment,
            inputs,
            exchange_order,
            exchange_twice,
            pacer,
        })
    }

    /// The units.
    pub fn units(&self) -> &[Box<dyn SimulationUnit>] {
        &self.units
    }

    /// The units, mutably (to set start values before [`CoSimMaster::initialize`]).
    pub fn units_mut(&mut self) -> &mut [Box<dyn SimulationUnit>] {
        &mut self.units
    }

    /// The experiment.
    pub fn experiment(&self) -> &Experiment {
        &self.experiment
    }

    /// Gives the units back (after a run).
    pub fn into_units(self) -> Vec<Box<dyn SimulationUnit>> {
        self.units
    }

    /// Set-up of every unit (call before setting start values). In a paced run no unit is
    /// given a stop time (module docs).
    pub fn setup(&mut self) -> Result<()> {
        let (t0, t1) = (self.experiment.start_time, self.experiment.stop_time);
        let stop = if self.pacer.is_some() { None } else { Some(t1) };
        for u in &mut self.units {
            u.setup(t0, stop)?;
        }
        Ok(())
    }

    /// Enter and exit initialization of every unit. Units that pace the run exit last: a HIL
    /// unit's exit releases the robot, whose watchdog then needs the first step to come
    /// without waiting for other units' initialization.
    pub fn initialize(&mut self) -> Result<()> {
        for u in &mut self.units {
            u.enter_initialization()?;
        }
        for paced in [false, true] {
            for u in &mut self.units {
                if u.paced_time().is_some() == paced {
                    u.exit_initialization()?;
                }
            }
        }
        Ok(())
    }

    /// Gets the outputs connected to `dst`'s inputs and sets them.
    fn transfer_into(&mut self, dst: usize, t: f64) -> Result<()> {
        self.transfer(dst, t, true, true)
    }

    /// Gets the outputs connected to `dst`'s inputs into the transfer buffers (`read`) and/or
    /// sets the buffered values into `dst` (`write`).
    fn transfer(&mut self, dst: usize, t: f64, read: bool, write: bool) -> Result<()> {
        let mut transfers = std::mem::take(&mut self.inputs[dst]);
        let result = (|| {
            for tr in &mut transfers {
                if read {
                    Self::read_sources(&mut self.units, tr, t)?;
                }
                if write {
                    Self::write_destination(self.units[dst].as_mut(), tr)?;
                }
            }
            Ok(())
        })();
        self.inputs[dst] = transfers;
        result
    }

    /// Reads one transfer's source values into its buffers, refusing non-finite reals.
    fn read_sources(
        units: &mut [Box<dyn SimulationUnit>],
        tr: &mut Transfer,
        t: f64,
    ) -> Result<()> {
        let src = &mut units[tr.src];
        if !tr.real.0.is_empty() {
            src.get_real(&tr.real.0, &mut tr.real.2)?;
            for (k, x) in tr.real.2.iter().enumerate() {
                if !x.is_finite() {
                    return Err(Error::NonFinite {
                        unit: src.name().into(),
                        variable: src.variables()[tr.src_var[k]].name.clone(),
                        value: *x,
                        time: t,
                    });
                }
            }
        }
        if !tr.integer.0.is_empty() {
            src.get_integer(&tr.integer.0, &mut tr.integer.2)?;
        }
        if !tr.boolean.0.is_empty() {
            src.get_boolean(&tr.boolean.0, &mut tr.boolean.2)?;
        }
        if !tr.string.0.is_empty() {
            tr.strings = src.get_string(&tr.string.0)?;
        }
        Ok(())
    }

    /// Sets one transfer's buffered values into its destination.
    fn write_destination(dst_unit: &mut dyn SimulationUnit, tr: &Transfer) -> Result<()> {
        if !tr.real.1.is_empty() {
            dst_unit.set_real(&tr.real.1, &tr.real.2)?;
        }
        if !tr.integer.1.is_empty() {
            dst_unit.set_integer(&tr.integer.1, &tr.integer.2)?;
        }
        if !tr.boolean.1.is_empty() {
            dst_unit.set_boolean(&tr.boolean.1, &tr.boolean.2)?;
        }
        if !tr.strings.is_empty() {
            let refs: Vec<&str> = tr.strings.iter().map(String::as_str).collect();
            dst_unit.set_string(&tr.string.1, &refs)?;
        }
        Ok(())
    }

    /// Exchanges all connections at time t as the algorithm does there: in feedthrough order
    /// (`feedthrough`), or every output read before any input is set (`parallel`). Gauss-Seidel
    /// exchanges nothing at a communication point: each unit pulls its inputs before its step.
    pub fn exchange(&mut self, t: f64) -> Result<()> {
        match self.experiment.algorithm {
            Algorithm::Feedthrough => {
                let rounds = if self.exchange_twice { 2 } else { 1 };
                for _ in 0..rounds {
                    for k in 0..self.exchange_order.len() {
                        let u = self.exchange_order[k];
                        self.transfer_into(u, t)?;
                    }
                }
            }
            Algorithm::Parallel => {
                for u in 0..self.units.len() {
                    self.transfer(u, t, true, false)?;
                }
                for u in 0..self.units.len() {
                    self.transfer(u, t, false, true)?;
                }
            }
            Algorithm::GaussSeidel => {}
        }
        Ok(())
    }

    /// One macro step from t to t + h; returns the discarding unit and its status, if any.
    fn step_once(&mut self, t: f64, h: f64) -> Result<Option<(usize, StepStatus)>> {
        match self.experiment.algorithm {
            Algorithm::Feedthrough | Algorithm::Parallel => {
                // Inputs were exchanged at t by the caller.
                for u in 0..self.units.len() {
                    let s = self.units[u].do_step(t, h)?;
                    if s != StepStatus::Completed {
                        return Ok(Some((u, s)));
                    }
                }
            }
            Algorithm::GaussSeidel => {
                for k in 0..self.experiment.order.len() {
                    let u = self.experiment.order[k];
                    self.transfer_into(u, t)?;
                    let s = self.units[u].do_step(t, h)?;
                    if s != StepStatus::Completed {
                        return Ok(Some((u, s)));
                    }
                }
            }
        }
        Ok(None)
    }

    /// One paced macro step from `t`: the pacing unit first (nominal step `h`), then every
    /// other unit to its paced time. Returns the discarding unit and its status, if any, and
    /// the step's end.
    fn step_paced(
        &mut self,
        pacer: usize,
        t: f64,
        h: f64,
    ) -> Result<(Option<(usize, StepStatus)>, f64)> {
        let gauss_seidel = self.experiment.algorithm == Algorithm::GaussSeidel;
        if gauss_seidel {
            self.transfer_into(pacer, t)?;
        }
        let s = self.units[pacer].do_step(t, h)?;
        if s != StepStatus::Completed {
            return Ok((Some((pacer, s)), t));
        }
        let t_next = self.units[pacer].paced_time().unwrap_or(t + h);
        if !(t_next.is_finite() && t_next > t) {
            return Err(Error::UnitUnavailable {
                unit: self.units[pacer].name().into(),
                detail: format!(
                    "paced the step from t = {t} s to t = {t_next} s; a paced time must be \
                     finite and after the step's start"
                ),
            });
        }
        let h = t_next - t;
        let order: Vec<usize> = if gauss_seidel {
            self.experiment.order.clone()
        } else {
            (0..self.units.len()).collect()
        };
        for u in order.into_iter().filter(|&u| u != pacer) {
            if gauss_seidel {
                self.transfer_into(u, t)?;
            }
            let s = self.units[u].do_step(t, h)?;
            if s != StepStatus::Completed {
                return Ok((Some((u, s)), t_next));
            }
        }
        Ok((None, t_next))
    }

    /// The work at each communication point `t`: inputs from the manipulators, the exchange
    /// along the connections, then the observers' sample.
    fn communication_point(
        &mut self,
        t: f64,
        observers: &mut [&mut dyn Observer],
        manipulators: &mut [&mut dyn Manipulator],
    ) -> Result<()> {
        for m in manipulators.iter_mut() {
            m.apply(t, &mut self.units)?;
        }
        self.exchange(t)?;
        for o in observers.iter_mut() {
            o.observe(t, &mut self.units)?;
        }
        Ok(())
    }

    /// The start point of a run ([`CoSimMaster::communication_point`]); the empty report.
    fn first_point(
        &mut self,
        start_time: f64,
        observers: &mut [&mut dyn Observer],
        manipulators: &mut [&mut dyn Manipulator],
    ) -> Result<RunReport> {
        self.communication_point(start_time, observers, manipulators)?;
        Ok(RunReport {
            steps: 0,
            end_time: start_time,
            ended_early: None,
            rollbacks: 0,
            stopped: None,
        })
    }

    /// [`CoSimMaster::run`] for a paced run (module docs).
    fn run_paced(
        &mut self,
        pacer: usize,
        observers: &mut [&mut dyn Observer],
        manipulators: &mut [&mut dyn Manipulator],
    ) -> Result<RunReport> {
        let Experiment {
            start_time,
            stop_time,
            step_size,
            ..
        } = self.experiment.clone();
        let mut report = self.first_point(start_time, observers, manipulators)?;
        let mut t = start_time;
        // As the fixed-step loop: a step is taken while more than 1e-9 of a step is left.
        while (stop_time - t) / step_size > 1e-9 {
            if stopped_by_signal(&mut report, t) {
                break;
            }
            let (discard, t_next) = self.step_paced(pacer, t, step_size)?;
            if let Some((
                u,
                StepStatus::Discarded {
                    terminated,
                    last_successful_time,
                },
            )) = discard
            {
                self.end_by_discard(u, t, terminated, last_successful_time, &mut report)?;
                break;
            }
            report.steps += 1;
            report.end_time = t_next;
            self.communication_point(t_next, observers, manipulators)?;
            t = t_next;
        }
        for u in &mut self.units {
            u.terminate()?;
        }
        Ok(report)
    }

    fn can_roll_back(&self) -> bool {
        self.experiment.rollback
            && self
                .units
                .iter()
                .all(|u| u.can_save_state() && u.can_vary_step())
    }

    /// A discard at `t` by unit `u` ends the run: an error when it could have been retried
    /// (not terminated, rollback on), else the report's end time and reason (the unit's own,
    /// e.g. a HIL abort, or the FMI one). Returns the end time.
    fn end_by_discard(
        &self,
        u: usize,
        t: f64,
        terminated: bool,
        last_successful_time: Option<f64>,
        report: &mut RunReport,
    ) -> Result<f64> {
        let unit = &self.units[u];
        if !terminated && self.experiment.rollback {
            return Err(Error::Discarded {
                unit: unit.name().into(),
                time: t,
            });
        }
        let end = last_successful_time.unwrap_or(t);
        report.end_time = end;
        report.ended_early = Some(unit.failure().map(|e| e.to_string()).unwrap_or_else(|| {
            format!(
                "{} returned {} at t = {t} s ({}; last successful time {end} s): run \
                 ended early",
                unit.name(),
                unit.discard_status(),
                if terminated {
                    "terminated"
                } else {
                    "not terminated, no rollback"
                }
            )
        }));
        Ok(end)
    }

    /// Steps from t to t + h, retrying in halves after a discard when rollback is possible.
    /// Returns a discard that could not be retried.
    fn step_with_rollback(
        &mut self,
        t: f64,
        h: f64,
        depth: u32,
        report: &mut RunReport,
    ) -> Result<Option<(usize, StepStatus)>> {
        let roll = self.can_roll_back();
        if roll {
            for u in &mut self.units {
                u.save_state()?;
            }
        }
        match self.step_once(t, h)? {
            None => Ok(None),
            Some((u, StepStatus::Discarded { terminated, .. }))
                if roll && !terminated && depth < MAX_HALVINGS =>
            {
                log::info!(
                    "{} discarded the step at t = {t} s; rolling back and retrying with h = {} s",
                    self.units[u].name(),
                    h / 2.0
                );
                for unit in &mut self.units {
                    unit.restore_state()?;
                }
                report.rollbacks += 1;
                self.exchange(t)?;
                let half = h / 2.0;
                if let Some(d) = self.step_with_rollback(t, half, depth + 1, report)? {
                    return Ok(Some(d));
                }
                self.exchange(t + half)?;
                self.step_with_rollback(t + half, half, depth + 1, report)
            }
            Some(d) => Ok(Some(d)),
        }
    }

    /// Runs from the start to the stop time (after [`CoSimMaster::setup`], start values and
    /// [`CoSimMaster::initialize`]), sampling with the observers, then terminates the units.
    pub fn run(
        &mut self,
        observers: &mut [&mut dyn Observer],
        manipulators: &mut [&mut dyn Manipulator],
    ) -> Result<RunReport> {
        if let Some(pacer) = self.pacer {
            return self.run_paced(pacer, observers, manipulators);
        }
        let Experiment {
            start_time,
            stop_time,
            step_size,
            ..
        } = self.experiment.clone();
        let n_steps = self.experiment.steps();
        let mut report = self.first_point(start_time, observers, manipulators)?;
        for k in 0..n_steps {
            let t = start_time + k as f64 * step_size;
            if stopped_by_signal(&mut report, t) {
                break;
            }
            let t_next = (start_time + (k + 1) as f64 * step_size).min(stop_time);
            let h = t_next - t;
            let discard = self.step_with_rollback(t, h, 0, &mut report)?;
            if let Some((
                u,
                StepStatus::Discarded {
                    terminated,
                    last_successful_time,
                },
            )) = discard
            {
                let end =
                    self.end_by_discard(u, t, terminated, last_successful_time, &mut report)?;
                if end > t {
                    self.exchange(end).ok();
                    for o in observers.iter_mut() {
                        o.observe(end, &mut self.units)?;
                    }
                }
                break;
            }
            report.steps += 1;
            report.end_time = t_next;
            self.communication_point(t_next, observers, manipulators)?;
        }
        for u in &mut self.units {
            u.terminate()?;
        }
        Ok(report)
    }
}

/// Finds a cycle of direct-feedthrough connections and reports it starting at the unit that is
/// first in the Gauss-Seidel order.
fn check_algebraic_loops(
    units: &[Box<dyn SimulationUnit>],
    connections: &[Connection],
    order: &[usize],
) -> Result<()> {
    // Nodes: (unit, variable). Edges: connection src -> dst, and within a unit input -> output
    // for every output that depends directly on that input.
    use std::collections::HashMap;
    let mut edges: HashMap<(usize, usize), Vec<(usize, usize)>> = HashMap::new();
    for c in connections {
        edges.entry(c.from).or_default().push(c.to);
    }
    for (u, unit) in units.iter().enumerate() {
        for (o, var) in unit.variables().iter().enumerate() {
            for &i in &var.feedthrough {
                edges.entry((u, i)).or_default().push((u, o));
            }
        }
    }
    let rank: HashMap<usize, usize> = order.iter().enumerate().map(|(r, &u)| (u, r)).collect();
    let mut starts: Vec<(usize, usize)> = connections.iter().map(|c| c.from).collect();
    starts.sort_by_key(|&(u, v)| (rank.get(&u).copied().unwrap_or(usize::MAX), v));
    starts.dedup();
    // Iterative DFS with colours.
    let mut colour: HashMap<(usize, usize), u8> = HashMap::new();
    for &s in &starts {
        if colour.get(&s).copied().unwrap_or(0) != 0 {
            continue;
        }
        let mut stack: Vec<((usize, usize), usize)> = vec![(s, 0)];
        colour.insert(s, 1);
        while let Some(&mut (node, ref mut next)) = stack.last_mut() {
            let succ = edges.get(&node).map(Vec::as_slice).unwrap_or(&[]);
            if *next < succ.len() {
                let m = succ[*next];
                *next += 1;
                match colour.get(&m).copied().unwrap_or(0) {
                    0 => {
                        colour.insert(m, 1);
                        stack.push((m, 0));
                    }
                    1 => {
                        let pos = stack.iter().position(|(n, _)| *n == m).unwrap_or(0);
                        let mut cycle: Vec<(usize, usize)> =
                            stack[pos..].iter().map(|(n, _)| *n).collect();
                        // Rotate to start at the output of the unit first in GS order.
                        let best = (0..cycle.len())
                            .filter(|&i| {
                                units[cycle[i].0].variables()[cycle[i].1].causality
                                    != Causality::Input
                            })
                            .min_by_key(|&i| rank.get(&cycle[i].0).copied().unwrap_or(usize::MAX))
                            .unwrap_or(0);
                        cycle.rotate_left(best);
                        cycle.push(cycle[0]);
                        let text: Vec<String> =
                            cycle.iter().map(|&n| qualified(units, n)).collect();
                        return Err(Error::AlgebraicLoop {
                            cycle: text.join(" -> "),
                        });
                    }
                    _ => {}
                }
            } else {
                colour.insert(node, 2);
                stack.pop();
            }
        }
    }
    Ok(())
}

/// Order of the Jacobi exchange: a unit whose outputs feed through from its inputs gets its
/// inputs before units that read those outputs (topological sort, ties by the stated order).
/// Returns the order and whether a unit-level cycle needs a second exchange round.
fn exchange_order(
    units: &[Box<dyn SimulationUnit>],
    connections: &[Connection],
    order: &[usize],
) -> (Vec<usize>, bool) {
    let n = units.len();
    let mut after = vec![Vec::new(); n];
    let mut indeg = vec![0usize; n];
    for c in connections {
        let src_var = &units[c.from.0].variables()[c.from.1];
        if !src_var.feedthrough.is_empty()
            && c.from.0 != c.to.0
            && !after[c.from.0].contains(&c.to.0)
        {
            after[c.from.0].push(c.to.0);
            indeg[c.to.0] += 1;
        }
    }
    let mut out = Vec::with_capacity(n);
    let mut done = vec![false; n];
    while out.len() < n {
        let next = order.iter().copied().find(|&u| !done[u] && indeg[u] == 0);
        match next {
            Some(u) => {
                done[u] = true;
                out.push(u);
                for &v in &after[u] {
                    indeg[v] -= 1;
                }
            }
            None => {
                let rest: Vec<usize> = order.iter().copied().filter(|&u| !done[u]).collect();
                out.extend(rest);
                return (out, true);
            }
        }
    }
    (out, false)
}
