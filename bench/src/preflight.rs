//! `harpoon-bench preflight SYSTEM`: the pre-flight check ([`harpoon_hil::preflight`]) of
//! every HIL unit of a system, alone, before a release: the emulator starts if the unit has
//! one, the session connects, listens and pings for the window, and closes; the robot is never
//! armed. `run` does the same check on the session it then flies ([`crate::hil::HilUnit`]).

use crate::error::{Error, Result};
use crate::hil::HilUnit;
use crate::system::SystemFile;
use harpoon_hil::preflight::PreflightReport;
use std::path::Path;

/// The report file written to the output directory.
pub const JSON_FILE: &str = "preflight.json";
/// The check's session log in the output directory.
pub const LOG_FILE: &str = "preflight-session.csv";

/// One HIL unit's check.
#[derive(Debug)]
pub struct UnitPreflight {
    /// The unit's name.
    pub unit: String,
    /// Its checks.
    pub report: PreflightReport,
    /// The first failure as the CLI reports it (none: passed).
    pub error: Option<Error>,
}

/// Checks every HIL unit of the system file at `path`; with `out`, writes [`JSON_FILE`] and the
/// session log there. A system without a HIL unit is an error.
pub fn preflight_system(path: &Path, out: Option<&Path>) -> Result<Vec<UnitPreflight>> {
    let file = SystemFile::read(path)?;
    let hil: Vec<_> = file
        .units
        .iter()
        .filter(|u| u.kind.as_deref() == Some("hil"))
        .collect();
    if hil.is_empty() {
        return Err(Error::SystemFile {
            path: path.to_path_buf(),
            detail: "has no HIL unit (kind = \"hil\"): the pre-flight check is for a system \
                     flown against the robot or its emulator"
                .into(),
        });
    }
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).map_err(|e| Error::output(dir, e))?;
    }
    let mut checked = Vec::new();
    for spec in hil {
        let hil_spec = spec.hil.clone().ok_or_else(|| Error::SystemFile {
            path: path.to_path_buf(),
            detail: format!("unit '{}' needs a [unit.hil] table", spec.name),
        })?;
        let out_dir = out.unwrap_or(Path::new("."));
        let mut unit = HilUnit::new(&spec.name, hil_spec, out_dir)?;
        let log = out.map(|d| {
            if checked.is_empty() {
                d.join(LOG_FILE)
            } else {
                d.join(format!("preflight-session-{}.csv", spec.name))
            }
        });
        let report = unit.preflight(log)?;
        let error = unit.preflight_error(&report);
        checked.push(UnitPreflight {
            unit: spec.name.clone(),
            report,
            error,
        });
    }
    if let Some(dir) = out {
        let json = serde_json::json!({
            "system": path.display().to_string(),
            "passed": checked.iter().all(|c| c.report.passed()),
            "units": checked.iter().map(|c| serde_json::json!({
                "unit": c.unit,
                "passed": c.report.passed(),
                "report": c.report,
            })).collect::<Vec<_>>(),
        });
        let p = dir.join(JSON_FILE);
        let text = serde_json::to_string_pretty(&json).unwrap_or_default();
        std::fs::write(&p, text + "\n").map_err(|e| Error::output(&p, e))?;
    }
    Ok(checked)
}
