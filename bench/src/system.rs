//! System files (TOML): units, start values, connections, experiment, recorded variables.
//!
//! ```toml
//! start_time = 0.0
//! stop_time = 0.6
//! step_size = 0.005
//! algorithm = "feedthrough"     # or "parallel" (Jacobi), "gauss-seidel"; see crate::master
//! order = ["controller", "plant"]   # unit order (default: the order of [[unit]])
//! rollback = false
//! summary = "flip"              # optional: flip summary, figures (units named by [flip])
//! record = ["plant.pitch_planar", "controller.*"]   # default: all outputs
//! connections = ["controller.omega_cmd_y -> plant.omega_cmd_y"]
//!
//! [[unit]]
//! name = "plant"
//! fmu = "${HARPOON_FMU_DIR:-../target/fmu}/harpoon_plant.fmu"   # relative to this file
//! [unit.start]
//! h_max = 0.001
//!
//! [flip]                        # optional: which units fly the flip (these are the defaults)
//! plant = "plant"
//! controller = "controller"
//!
//! [[plot]]
//! name = "pitch"
//! variables = ["plant.pitch_planar"]
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::fmu::Fmu;
use crate::master::{Algorithm, CoSimMaster, Connection, Experiment};
use crate::unit::{SimulationUnit, Value};

/// A parsed system file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemFile {
    /// Start time (s); default 0.
    #[serde(default)]
    pub start_time: f64,
    /// Stop time (s).
    pub stop_time: f64,
    /// Communication step (s).
    pub step_size: f64,
    /// Master algorithm; default `feedthrough` (the old name `jacobi` is accepted).
    #[serde(default)]
    pub algorithm: Algorithm,
    /// Gauss-Seidel order by unit name (default: file order).
    #[serde(default)]
    pub order: Vec<String>,
    /// Retry discarded steps from saved FMU states.
    #[serde(default)]
    pub rollback: bool,
    /// Summary kind: "flip" or none.
    #[serde(default)]
    pub summary: Option<String>,
    /// The units in the flip's roles (`[flip]`), for the flip summary and figures.
    #[serde(default)]
    pub flip: FlipUnits,
    /// Recorded variables, `unit.variable` or `unit.*`; default all outputs.
    #[serde(default)]
    pub record: Vec<String>,
    /// Connections `a.y -> b.u`.
    #[serde(default)]
    pub connections: Vec<String>,
    /// The units.
    #[serde(rename = "unit")]
    pub units: Vec<UnitSpec>,
    /// Plots to draw.
    #[serde(default, rename = "plot")]
    pub plots: Vec<PlotSpec>,
    /// Monte Carlo spreads for `harpoon-bench sweep`.
    #[serde(default)]
    pub sweep: Option<SweepSpec>,
}

/// The `[sweep]` table: base seed and spreads.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Base seed; sample i uses a seed derived from (seed, i) only.
    #[serde(default)]
    pub seed: u64,
    /// The spreads.
    #[serde(default, rename = "spread")]
    pub spreads: Vec<SpreadSpec>,
}

/// One `[[sweep.spread]]`: the variable is set to nominal + U(low, high), or with
/// `relative = true` to nominal * (1 + U(low, high)). The nominal value is the system's start
/// value, else the model description's.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpreadSpec {
    /// `unit.variable` (a Real).
    pub variable: String,
    /// Lower bound of the offset.
    pub low: f64,
    /// Upper bound of the offset.
    pub high: f64,
    /// Relative (multiplicative) spread.
    #[serde(default)]
    pub relative: bool,
}

/// One `[[unit]]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnitSpec {
    /// Unit name (used in `unit.variable`).
    pub name: String,
    /// FMU path (relative to the system file; `${VAR}` and `${VAR:-default}` expanded).
    #[serde(default)]
    pub fmu: Option<String>,
    /// `"hil"` for the hardware-in-the-loop unit (configured by `[unit.hil]`), `"fmu"` (default).
    #[serde(default)]
    pub kind: Option<String>,
    /// The HIL unit's configuration (`kind = "hil"`).
    #[serde(default)]
    pub hil: Option<crate::hil::HilSpec>,
    /// Start values by variable name.
    #[serde(default)]
    pub start: BTreeMap<String, toml::Value>,
    /// Ask the FMU to log (fmi2SetDebugLogging / loggingOn).
    #[serde(default)]
    pub logging: bool,
}

/// The units that play the perching flip's two roles (`[flip]`; default `plant` and
/// `controller`): the flip summary and the flip figures read the plant's and the controller's
/// variables (their names in the Harpoon FMUs' variable tables) from these units.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct FlipUnits {
    /// The unit in the plant's role (the plant FMU or the HIL unit).
    #[serde(default = "FlipUnits::default_plant")]
    pub plant: String,
    /// The unit in the controller's role.
    #[serde(default = "FlipUnits::default_controller")]
    pub controller: String,
}

impl FlipUnits {
    fn default_plant() -> String {
        "plant".into()
    }
    fn default_controller() -> String {
        "controller".into()
    }

    /// The unit that plays `role` (`"plant"` or `"controller"`), if it is one of the two.
    pub fn unit_of(&self, role: &str) -> Option<&str> {
        match role {
            "plant" => Some(&self.plant),
            "controller" => Some(&self.controller),
            _ => None,
        }
    }

    /// `role.variable` as this system names it: `unit.variable`.
    pub fn qualify(&self, role_variable: &str) -> Option<String> {
        let (role, var) = role_variable.split_once('.')?;
        Some(format!("{}.{var}", self.unit_of(role)?))
    }

    /// `unit.variable` in a role's terms (`plant.variable`), if the unit plays one.
    pub fn role_of(&self, unit_variable: &str) -> Option<String> {
        let (unit, var) = unit_variable.split_once('.')?;
        let role = if unit == self.plant {
            "plant"
        } else if unit == self.controller {
            "controller"
        } else {
            return None;
        };
        Some(format!("{role}.{var}"))
    }
}

impl Default for FlipUnits {
    fn default() -> Self {
        FlipUnits {
            plant: Self::default_plant(),
            controller: Self::default_controller(),
        }
    }
}

/// One `[[plot]]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlotSpec {
    /// PNG name (without extension).
    pub name: String,
    /// Variables on the plot, `unit.variable`.
    pub variables: Vec<String>,
    /// Plot in degrees (values * 180/pi).
    #[serde(default)]
    pub degrees: bool,
    /// Unwrap angles: remove the 2 pi jumps of a wrapped angle such as `pitch_planar`.
    #[serde(default)]
    pub unwrap: bool,
}

/// A parsed connection.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConnectionSpec {
    /// Source unit and variable.
    pub from: (String, String),
    /// Destination unit and variable.
    pub to: (String, String),
}

/// Splits `unit.variable` (the variable may itself contain dots).
pub fn split_qualified(s: &str) -> Option<(String, String)> {
    let s = s.trim();
    let (u, v) = s.split_once('.')?;
    if u.is_empty() || v.is_empty() || u.contains(char::is_whitespace) {
        return None;
    }
    Some((u.to_string(), v.to_string()))
}

/// Start values for `unit` read from a start-values file: a TOML file whose `[unit.start]`
/// table holds `name = value` pairs (the `model.toml` that `harpoon-bench fit` writes), as
/// overrides `(unit, name, value)` in the file's order (`run --start-file UNIT=FILE`).
pub fn start_file_overrides(unit: &str, path: &Path) -> Result<Vec<(String, String, toml::Value)>> {
    let bad = |detail: String| Error::SystemFile {
        path: path.to_path_buf(),
        detail,
    };
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad(format!("cannot read the start-values file: {e}")))?;
    let doc: toml::Table = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let start = match doc.get("unit") {
        Some(toml::Value::Table(u)) => u.get("start"),
        Some(toml::Value::Array(_)) => {
            return Err(bad(
                "a system file (it has [[unit]] tables), not a start-values file: give a file \
                 with one [unit.start] table, as the model.toml of `harpoon-bench fit`"
                    .into(),
            ))
        }
        _ => None,
    };
    let Some(toml::Value::Table(start)) = start else {
        return Err(bad(format!(
            "no [unit.start] table: a start-values file holds the start values for unit \
             '{unit}' under [unit.start], as the model.toml of `harpoon-bench fit`"
        )));
    };
    if let Some(other) = doc.keys().find(|k| *k != "unit") {
        return Err(bad(format!(
            "unexpected `{other}`: a start-values file holds only a [unit.start] table"
        )));
    }
    Ok(start
        .iter()
        .map(|(name, v)| (unit.to_string(), name.clone(), v.clone()))
        .collect())
}

/// Parses `a.y -> b.u`.
pub fn parse_connection(s: &str) -> Option<ConnectionSpec> {
    let (a, b) = s.split_once("->")?;
    Some(ConnectionSpec {
        from: split_qualified(a)?,
        to: split_qualified(b)?,
    })
}

/// Expands `${VAR}` and `${VAR:-default}`.
pub fn expand_env(s: &str) -> std::result::Result<String, String> {
    let mut out = String::new();
    let mut rest = s;
    while let Some(i) = rest.find("${") {
        out.push_str(&rest[..i]);
        let tail = &rest[i + 2..];
        let end = tail
            .find('}')
            .ok_or_else(|| format!("unterminated '${{' in '{s}'"))?;
        let expr = &tail[..end];
        let (name, default) = match expr.split_once(":-") {
            Some((n, d)) => (n, Some(d)),
            None => (expr, None),
        };
        match std::env::var(name) {
            Ok(v) if !v.is_empty() => out.push_str(&v),
            _ => match default {
                Some(d) => out.push_str(d),
                None => {
                    return Err(format!(
                        "environment variable {name} is not set (used in '{s}')"
                    ))
                }
            },
        }
        rest = &tail[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

impl SystemFile {
    /// The `[sweep]` spreads (none without a `[sweep]` table).
    pub fn spreads(&self) -> &[SpreadSpec] {
        self.sweep
            .as_ref()
            .map(|s| s.spreads.as_slice())
            .unwrap_or(&[])
    }

    /// Parses TOML text; `path` is used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<SystemFile> {
        let sys: SystemFile = toml::from_str(text).map_err(|e| Error::SystemFile {
            path: path.to_path_buf(),
            detail: e.to_string().trim_end().to_string(),
        })?;
        sys.check(path)?;
        if let Some(note) = deprecated_algorithm_name(text) {
            log::warn!("{}: {note}", path.display());
        }
        Ok(sys)
    }

    /// Reads and parses a system file.
    pub fn read(path: &Path) -> Result<SystemFile> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        SystemFile::parse(&text, path)
    }

    /// Checks the file's consistency (units, order, connections, records, spreads, summary);
    /// errors name `path`.
    pub fn check(&self, path: &Path) -> Result<()> {
        let err = |detail: String| Error::SystemFile {
            path: path.to_path_buf(),
            detail,
        };
        if self.units.is_empty() {
            return Err(err("no [[unit]]: a system needs at least one unit".into()));
        }
        if !(self.step_size > 0.0 && self.step_size.is_finite()) {
            return Err(err(format!(
                "step_size = {} must be positive",
                self.step_size
            )));
        }
        if !(self.stop_time.is_finite()
            && self.start_time.is_finite()
            && self.stop_time >= self.start_time)
        {
            return Err(err(format!(
                "stop_time = {} must be finite and not before start_time = {}",
                self.stop_time, self.start_time
            )));
        }
        let mut names = std::collections::HashSet::new();
        for u in &self.units {
            if u.name.is_empty() || u.name.contains('.') || !names.insert(u.name.as_str()) {
                return Err(err(format!(
                    "unit name '{}' is empty, contains '.', or is used twice",
                    u.name
                )));
            }
            if let Some(hil) = &u.hil {
                hil.validate()
                    .map_err(|e| err(format!("unit '{}': {e}", u.name)))?;
            }
            match (u.kind.as_deref(), &u.fmu) {
                (None | Some("fmu"), Some(_)) => {}
                (Some("hil"), _) if u.hil.is_some() => {}
                (Some("hil"), _) => {
                    return Err(err(format!(
                        "unit '{}' (kind = \"hil\") needs a [unit.hil] table: natnet_server, \
                         robot and rigid_body_id, or emulate = true",
                        u.name
                    )))
                }
                (None | Some("fmu"), None) => {
                    return Err(err(format!(
                        "unit '{}' needs fmu = \"PATH\" (or kind = \"hil\")",
                        u.name
                    )))
                }
                (Some(other), _) => {
                    return Err(err(format!(
                        "unit '{}': unknown kind '{other}' (use \"fmu\" or \"hil\")",
                        u.name
                    )))
                }
            }
        }
        for name in &self.order {
            if !names.contains(name.as_str()) {
                return Err(err(format!("order names unknown unit '{name}'")));
            }
        }
        if !self.order.is_empty() && self.order.len() != self.units.len() {
            return Err(err("order must list every unit exactly once".into()));
        }
        for c in &self.connections {
            let spec = parse_connection(c).ok_or_else(|| {
                err(format!(
                    "connection '{c}' is not of the form 'unit.output -> unit.input'"
                ))
            })?;
            for (u, _) in [&spec.from, &spec.to] {
                if !names.contains(u.as_str()) {
                    return Err(err(format!("connection '{c}' names unknown unit '{u}'")));
                }
            }
        }
        for r in self
            .record
            .iter()
            .chain(self.plots.iter().flat_map(|p| &p.variables))
        {
            let (u, _) = split_qualified(r).ok_or_else(|| {
                err(format!(
                    "recorded variable '{r}' is not of the form 'unit.variable'"
                ))
            })?;
            if !names.contains(u.as_str()) {
                return Err(err(format!(
                    "recorded variable '{r}' names unknown unit '{u}'"
                )));
            }
        }
        for sp in self.spreads() {
            let (u, _) = split_qualified(&sp.variable).ok_or_else(|| {
                err(format!(
                    "sweep spread '{}' is not 'unit.variable'",
                    sp.variable
                ))
            })?;
            if !names.contains(u.as_str()) {
                return Err(err(format!(
                    "sweep spread '{}' names unknown unit '{u}'",
                    sp.variable
                )));
            }
            if !(sp.low.is_finite() && sp.high.is_finite() && sp.low <= sp.high) {
                return Err(err(format!(
                    "sweep spread '{}': need finite low <= high, got {} .. {}",
                    sp.variable, sp.low, sp.high
                )));
            }
        }
        if let Some(s) = &self.summary {
            if s != "flip" {
                return Err(err(format!("summary = '{s}' is unknown (only \"flip\")")));
            }
            for (role, unit) in [
                ("plant", &self.flip.plant),
                ("controller", &self.flip.controller),
            ] {
                if !self.units.iter().any(|u| &u.name == unit) {
                    let names: Vec<&str> = self.units.iter().map(|u| u.name.as_str()).collect();
                    return Err(err(format!(
                        "summary = \"flip\": no unit '{unit}' for the {role} (units: {}); name it \
                         in [flip] {role} = \"...\"",
                        names.join(", ")
                    )));
                }
            }
            if self.flip.plant == self.flip.controller {
                return Err(err(format!(
                    "[flip]: plant and controller are both '{}'; they must be two units",
                    self.flip.plant
                )));
            }
        }
        Ok(())
    }

    /// The unit index by name.
    pub fn unit_index(&self, name: &str) -> Option<usize> {
        self.units.iter().position(|u| u.name == name)
    }
}

/// The deprecation note for `algorithm = "jacobi"`, the old name of `feedthrough`.
pub fn deprecated_algorithm_name(text: &str) -> Option<String> {
    let value: toml::Value = toml::from_str(text).ok()?;
    (value.get("algorithm")?.as_str()? == "jacobi").then(|| {
        "algorithm = \"jacobi\" is the old name of \"feedthrough\" (exchange in an order that \
         resolves direct feedthrough, then step); write \"feedthrough\", or \"parallel\" for a \
         true Jacobi (every unit steps, then values are exchanged)"
            .to_string()
    })
}

/// A system ready to run: the master with its units set up, start values set and initialized.
pub struct LoadedSystem {
    /// The master.
    pub master: CoSimMaster,
    /// The parsed file.
    pub file: SystemFile,
    /// The imported FMUs (kept alive with the units).
    pub fmus: Vec<Fmu>,
}

/// Imports the FMU of every unit of a system file (paths relative to the file, `${VAR}` expanded).
pub fn import_fmus(path: &Path, file: &SystemFile) -> Result<Vec<Fmu>> {
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut fmus = Vec::new();
    for spec in &file.units {
        if spec.kind.as_deref() == Some("hil") {
            return Err(Error::UnitUnavailable {
                unit: spec.name.clone(),
                detail: "kind = \"hil\": sweeps run systems of FMUs only (a HIL session is one \
                         real flight); use `harpoon-bench run`"
                    .into(),
            });
        }
        let raw = spec.fmu.as_deref().unwrap_or_default();
        let expanded = expand_env(raw).map_err(|detail| Error::SystemFile {
            path: path.to_path_buf(),
            detail: format!("unit '{}': {detail}", spec.name),
        })?;
        let p = PathBuf::from(&expanded);
        let p = if p.is_absolute() { p } else { base.join(p) };
        fmus.push(Fmu::open(&p)?);
    }
    Ok(fmus)
}

/// Converts a TOML start value for a unit variable.
pub fn start_value(
    unit: &dyn SimulationUnit,
    name: &str,
    v: &toml::Value,
) -> Result<(usize, Value)> {
    let idx = unit.variable_index(name)?;
    use crate::unit::VariableType as T;
    let kind = unit.variable_type(idx);
    let value = match (kind.access_type(), v) {
        // FMI 3.0 integers of every width (Value::parse checks the type's range).
        (_, toml::Value::Integer(i)) if !kind.is_fmi2() && kind.integer_range().is_some() => {
            Value::parse(kind, &i.to_string())
        }
        (T::Real, toml::Value::Float(x)) => Some(Value::Real(*x)),
        (T::Real, toml::Value::Integer(i)) => Some(Value::Real(*i as f64)),
        (T::Integer, toml::Value::Integer(i)) => i32::try_from(*i).ok().map(Value::Integer),
        (T::Boolean, toml::Value::Boolean(b)) => Some(Value::Boolean(*b)),
        (T::Boolean, toml::Value::Integer(i @ (0 | 1))) => Some(Value::Boolean(*i == 1)),
        (T::String, toml::Value::String(s)) => Some(Value::String(s.clone())),
        _ => None,
    };
    let value = value.ok_or_else(|| Error::BadValue {
        unit: unit.name().into(),
        variable: name.into(),
        value: v.to_string(),
        kind: kind.name().into(),
    })?;
    Ok((idx, value))
}

/// Checks a unit's start values (the file's, then the overrides for it) against its FMU's model
/// description, before it is instantiated ([`crate::unit::check_start_value`]).
fn check_starts(
    spec: &UnitSpec,
    fmu: &Fmu,
    overrides: &[(String, String, toml::Value)],
) -> Result<()> {
    let extra = overrides
        .iter()
        .filter(|(u, _, _)| *u == spec.name)
        .map(|(_, n, v)| (n, v));
    for (name, v) in spec.start.iter().chain(extra) {
        let number = match v {
            toml::Value::Float(x) => Some(*x),
            toml::Value::Integer(i) => Some(*i as f64),
            _ => None,
        };
        fmu.check_start_value(&spec.name, name, number)?;
    }
    Ok(())
}

/// Resolves `unit.variable` to indices.
pub fn resolve_variable(
    units: &[Box<dyn SimulationUnit>],
    unit: &str,
    variable: &str,
) -> Result<(usize, usize)> {
    let u = units
        .iter()
        .position(|x| x.name() == unit)
        .ok_or_else(|| Error::UnknownUnit {
            unit: unit.into(),
            known: units
                .iter()
                .map(|x| x.name())
                .collect::<Vec<_>>()
                .join(", "),
        })?;
    Ok((u, units[u].variable_index(variable)?))
}

impl LoadedSystem {
    /// Imports the FMUs, builds the master, sets start values and initializes.
    /// `overrides` are extra start values `unit.variable = value` applied after the file's.
    pub fn load(
        path: &Path,
        file: SystemFile,
        overrides: &[(String, String, toml::Value)],
    ) -> Result<LoadedSystem> {
        let fmus = import_fmus(path, &file)?;
        LoadedSystem::build(path, file, fmus, overrides)
    }

    /// Like [`LoadedSystem::load`], also for systems with a HIL unit (`kind = "hil"`), whose
    /// session log goes to `out_dir`.
    pub fn load_with_hil(
        path: &Path,
        file: SystemFile,
        overrides: &[(String, String, toml::Value)],
        out_dir: &Path,
    ) -> Result<LoadedSystem> {
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut units: Vec<Box<dyn SimulationUnit>> = Vec::new();
        let mut fmus = Vec::new();
        for spec in &file.units {
            if spec.kind.as_deref() == Some("hil") {
                let hil = spec.hil.clone().ok_or_else(|| Error::SystemFile {
                    path: path.to_path_buf(),
                    detail: format!("unit '{}' needs a [unit.hil] table", spec.name),
                })?;
                units.push(Box::new(crate::hil::HilUnit::new(
                    &spec.name, hil, out_dir,
                )?));
                continue;
            }
            let raw = spec.fmu.as_deref().unwrap_or_default();
            let expanded = expand_env(raw).map_err(|detail| Error::SystemFile {
                path: path.to_path_buf(),
                detail: format!("unit '{}': {detail}", spec.name),
            })?;
            let p = PathBuf::from(&expanded);
            let fmu = Fmu::open(&if p.is_absolute() { p } else { base.join(p) })?;
            check_starts(spec, &fmu, overrides)?;
            units.push(fmu.unit(&spec.name, spec.logging)?);
            fmus.push(fmu);
        }
        LoadedSystem::assemble(path, file, units, fmus, overrides)
    }

    /// Like [`LoadedSystem::load`] with FMUs already imported (one per unit, in file order):
    /// sweeps import once and instantiate per sample.
    pub fn build(
        path: &Path,
        file: SystemFile,
        fmus: Vec<Fmu>,
        overrides: &[(String, String, toml::Value)],
    ) -> Result<LoadedSystem> {
        let mut units: Vec<Box<dyn SimulationUnit>> = Vec::new();
        for (spec, fmu) in file.units.iter().zip(&fmus) {
            check_starts(spec, fmu, overrides)?;
            units.push(fmu.unit(&spec.name, spec.logging)?);
        }
        LoadedSystem::assemble(path, file, units, fmus, overrides)
    }

    /// Connects the units, sets start values and initializes.
    fn assemble(
        path: &Path,
        file: SystemFile,
        units: Vec<Box<dyn SimulationUnit>>,
        fmus: Vec<Fmu>,
        overrides: &[(String, String, toml::Value)],
    ) -> Result<LoadedSystem> {
        let order: Vec<usize> = if file.order.is_empty() {
            (0..units.len()).collect()
        } else {
            file.order
                .iter()
                .filter_map(|n| file.unit_index(n))
                .collect()
        };
        let mut connections = Vec::new();
        for c in &file.connections {
            let spec = parse_connection(c).ok_or_else(|| Error::SystemFile {
                path: path.to_path_buf(),
                detail: format!("bad connection '{c}'"),
            })?;
            connections.push(Connection {
                from: resolve_variable(&units, &spec.from.0, &spec.from.1)?,
                to: resolve_variable(&units, &spec.to.0, &spec.to.1)?,
            });
        }
        let experiment = Experiment {
            start_time: file.start_time,
            stop_time: file.stop_time,
            step_size: file.step_size,
            algorithm: file.algorithm,
            order,
            rollback: file.rollback,
        };
        let mut master = CoSimMaster::new(units, &connections, experiment)?;
        master.setup()?;
        let mut starts = Vec::new();
        for (u, spec) in file.units.iter().enumerate() {
            for (name, v) in &spec.start {
                starts.push((u, name.clone(), v.clone()));
            }
        }
        for (unit, name, v) in overrides {
            let u = file.unit_index(unit).ok_or_else(|| Error::UnknownUnit {
                unit: unit.clone(),
                known: file
                    .units
                    .iter()
                    .map(|u| u.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
            starts.push((u, name.clone(), v.clone()));
        }
        for (u, name, v) in starts {
            let unit = &mut master.units_mut()[u];
            let (idx, value) = start_value(unit.as_ref(), &name, &v)?;
            unit.set_value(idx, &value)?;
        }
        master.initialize()?;
        Ok(LoadedSystem { master, file, fmus })
    }
}
