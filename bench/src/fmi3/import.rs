//! Loading an FMI 3.0 Co-Simulation FMU's shared library, and a safe wrapper around its
//! instances: the FMI 2.0 importer's shape ([`crate::fmi2::import`]) on `harpoon-fmi3-abi`.
//!
//! [`ImportedFmu`] owns the extracted directory and the library behind an `Arc`; every
//! [`Instance`] holds a clone, so the library is not unloaded (nor its files deleted) while an
//! instance lives. Every status is checked: anything but `fmi3OK`/`fmi3Warning` (and
//! `fmi3Discard` from `fmi3DoStep`) is an [`Error::FmiCall`] naming the instance, the function,
//! the status and the FMU's last messages. Get/set calls are checked against the model
//! description before the FMU is called (value references known, of the function's type, as
//! many values as their elements): an FMU is never handed a buffer of the wrong size.

use std::ffi::{c_char, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use harpoon_fmi3_abi::{
    Fmi3Binary, Fmi3Boolean, Fmi3FmuState, Fmi3Instance, Fmi3Status, Fmi3StatusRaw, Fmi3String,
    FMI3_FALSE, FMI3_TRUE,
};

use super::logger::{log_message, LogEnv, LogRecord};
use super::model_description::{ModelDescription, VariableType};
use crate::archive::ExtractedFmu;
use crate::error::{Error, Result};
use crate::fmi2::FmuStateHandle;

/// The function table of an imported FMI 3.0 FMU, statuses raw.
pub type Fmi3Functions = harpoon_fmi3_abi::Fmi3Functions<Fmi3StatusRaw>;

/// The platform directory of FMI 3.0 binaries for this host.
pub const PLATFORM: &str = "x86_64-linux";

/// The loaded library; fields drop in order (functions, library, then the directory).
struct LoadedLibrary {
    api: Fmi3Functions,
    _library: libloading::Library,
    resource_path: CString,
    extracted: ExtractedFmu,
}

/// An imported FMI 3.0 Co-Simulation FMU: extracted, parsed and loaded. Cheap to clone.
#[derive(Clone)]
pub struct ImportedFmu {
    loaded: Arc<LoadedLibrary>,
    model_description: Arc<ModelDescription>,
    layout: Arc<Layout>,
    path: PathBuf,
}

/// Each value reference's type and number of values (1 for a scalar). Every get and set looks
/// up each of its value references: those below `4 n + 1024` (for `n` variables; the usual
/// numbering) in a table indexed by value reference, the others (such as FMI 3.0's `time` at
/// a large number) among entries sorted by value reference, searched by halving.
struct Layout {
    dense: Vec<Option<(VariableType, usize)>>,
    sparse: Vec<(u32, (VariableType, usize))>,
}

impl Layout {
    /// The type and number of values of `vr`, if the model description has it.
    #[inline]
    fn get(&self, vr: u32) -> Option<&(VariableType, usize)> {
        match self.dense.get(vr as usize) {
            Some(entry) => entry.as_ref(),
            None => {
                let k = self.sparse.binary_search_by_key(&vr, |&(v, _)| v).ok()?;
                Some(&self.sparse[k].1)
            }
        }
    }
}

impl std::fmt::Debug for ImportedFmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("fmi3::ImportedFmu")
            .field("path", &self.path)
            .field("model_name", &self.model_description.model_name)
            .finish()
    }
}

/// Reads and parses the FMI 3.0 `modelDescription.xml` of an extracted FMU.
pub fn read_model_description(dir: &Path, fmu: &Path) -> Result<ModelDescription> {
    let md_path = dir.join("modelDescription.xml");
    if !md_path.is_file() {
        return Err(Error::MissingModelDescription {
            path: fmu.to_path_buf(),
        });
    }
    let xml = std::fs::read(&md_path).map_err(|e| Error::io(&md_path, e))?;
    let in_fmu = |e: Error| Error::InFmu {
        path: fmu.to_path_buf(),
        source: Box::new(e),
    };
    let xml = String::from_utf8(xml)
        .map_err(|_| in_fmu(Error::ModelDescription("not valid UTF-8".into())))?;
    let md = ModelDescription::parse(&xml).map_err(in_fmu)?;
    if md.co_simulation.is_none() {
        return Err(in_fmu(Error::NotCoSimulation));
    }
    Ok(md)
}

/// The archive path of an FMU's shared library on this platform.
#[must_use]
pub fn library_entry(model_identifier: &str) -> String {
    format!("binaries/{PLATFORM}/{model_identifier}.so")
}

/// The platforms under `binaries/` of an extracted FMU, sorted.
pub(crate) fn platforms(dir: &Path) -> Vec<String> {
    let mut platforms: Vec<String> = std::fs::read_dir(dir.join("binaries"))
        .map(|d| {
            d.filter_map(|e| e.ok())
                .filter(|e| e.path().is_dir())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    platforms.sort();
    platforms
}

impl ImportedFmu {
    /// Extracts, parses and loads an FMI 3.0 FMU.
    pub fn open(fmu: impl AsRef<Path>) -> Result<ImportedFmu> {
        let fmu = fmu.as_ref();
        ImportedFmu::from_extracted(ExtractedFmu::extract(fmu)?, fmu)
    }

    /// Parses and loads an FMU already extracted from the archive `fmu` (removed on error).
    pub fn from_extracted(extracted: ExtractedFmu, fmu: &Path) -> Result<ImportedFmu> {
        let md = read_model_description(extracted.path(), fmu)?;
        let cs = md.co_simulation.as_ref().ok_or(Error::NotCoSimulation)?;
        let entry = library_entry(&cs.model_identifier);
        let lib_path = extracted.path().join(&entry);
        let shown = fmu.join(&entry);
        if !lib_path.is_file() {
            let found = platforms(extracted.path());
            return Err(Error::MissingBinary3 {
                path: fmu.to_path_buf(),
                entry,
                platforms: if found.is_empty() {
                    "none".into()
                } else {
                    found.join(", ")
                },
            });
        }
        let temp = lib_path.display().to_string();
        let library = crate::fmi2::import::open_library(&lib_path).map_err(|d| {
            let shown_text = shown.display().to_string();
            let d = d.replace(&temp, &shown_text);
            Error::LoadLibrary {
                library: shown.clone(),
                detail: d
                    .strip_prefix(&format!("{shown_text}: "))
                    .map_or(d.clone(), str::to_string),
            }
        })?;
        let api = resolve(&library, &shown)?;
        // SAFETY: fmi3GetVersion takes no arguments and returns a static string (checked
        // non-null below).
        let p = unsafe { (api.get_version)() };
        let got = if p.is_null() {
            "NULL".to_string()
        } else {
            // SAFETY: non-null, NUL-terminated static string per FMI 3.0.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        };
        if !got.starts_with("3.") {
            return Err(Error::BinaryMismatch {
                library: shown,
                function: "fmi3GetVersion",
                got,
                want: "3.0",
            });
        }
        // FMI 3.0: an absolute path of the resources directory, with a trailing separator.
        let resource_path = CString::new(format!("{}/resources/", extracted.path().display()))
            .map_err(|_| Error::Usage("temporary directory path contains NUL".into()))?;
        let layout = layout(&md);
        Ok(ImportedFmu {
            loaded: Arc::new(LoadedLibrary {
                api,
                _library: library,
                resource_path,
                extracted,
            }),
            model_description: Arc::new(md),
            layout: Arc::new(layout),
            path: fmu.to_path_buf(),
        })
    }

    /// The parsed model description.
    #[must_use]
    pub fn model_description(&self) -> &ModelDescription {
        &self.model_description
    }

    /// The FMU file it was imported from.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where the archive was extracted (removed when the last handle and instance drop).
    #[must_use]
    pub fn extracted_dir(&self) -> &Path {
        self.loaded.extracted.path()
    }

    /// `fmi3InstantiateCoSimulation` with the model description's instantiation token (no event
    /// mode, no early return, no intermediate updates).
    pub fn instantiate(&self, instance_name: &str, logging_on: bool) -> Result<Instance> {
        let token = self.model_description.instantiation_token.clone();
        self.instantiate_with_token(instance_name, &token, logging_on)
    }

    /// Instantiates with an explicit instantiation token (tests of the FMU's check use this).
    pub fn instantiate_with_token(
        &self,
        instance_name: &str,
        token: &str,
        logging_on: bool,
    ) -> Result<Instance> {
        let bad = |what: &str| Error::Usage(format!("{what} contains a NUL character"));
        let c_name = CString::new(instance_name).map_err(|_| bad("instance name"))?;
        let c_token = CString::new(token).map_err(|_| bad("instantiation token"))?;
        let log = LogEnv::new(
            instance_name,
            logging_on || log::log_enabled!(target: "fmu", log::Level::Info),
        );
        let flag = |b: bool| if b { FMI3_TRUE } else { FMI3_FALSE };
        // SAFETY: valid NUL-terminated strings for the call; the environment is a live boxed
        // LogEnv that the returned Instance keeps alive for the instance's whole life; no
        // required intermediate variables (NULL, 0).
        let instance = unsafe {
            (self.loaded.api.instantiate_co_simulation)(
                c_name.as_ptr(),
                c_token.as_ptr(),
                self.loaded.resource_path.as_ptr(),
                FMI3_FALSE,
                flag(logging_on),
                FMI3_FALSE,
                FMI3_FALSE,
                std::ptr::null(),
                0,
                &*log as *const LogEnv as *mut std::ffi::c_void,
                Some(log_message),
                None,
            )
        };
        if instance.is_null() {
            return Err(Error::Instantiate3Failed {
                instance: instance_name.into(),
                token: token.into(),
                log: format_log(&log.take()).unwrap_or_else(|| "(nothing)".into()),
            });
        }
        Ok(Instance {
            loaded: self.loaded.clone(),
            model_description: self.model_description.clone(),
            layout: self.layout.clone(),
            instance,
            log,
            name: instance_name.into(),
            states: Vec::new(),
            fatal: false,
            booleans: Vec::new(),
        })
    }
}

/// Each variable's value reference with its type (enumerations as Int64) and element count.
fn layout(md: &ModelDescription) -> Layout {
    let mut entries: Vec<(u32, (VariableType, usize))> = md
        .model_variables
        .iter()
        .filter_map(|v| {
            let n = usize::try_from(md.element_count(v)?).ok()?;
            let kind = match v.kind {
                VariableType::Enumeration => VariableType::Int64,
                k => k,
            };
            Some((v.value_reference, (kind, n)))
        })
        .collect();
    // Value references are unique in a valid description; the last of a repeated one wins, as
    // it did when this was a map.
    entries.reverse();
    entries.sort_by_key(|&(vr, _)| vr);
    entries.dedup_by_key(|&mut (vr, _)| vr);
    let limit = 4 * entries.len() + 1024;
    let split = entries.partition_point(|&(vr, _)| (vr as usize) < limit);
    let sparse = entries.split_off(split);
    let top = entries.last().map_or(0, |&(vr, _)| vr as usize + 1);
    let mut dense = vec![None; top];
    for (vr, entry) in entries {
        dense[vr as usize] = Some(entry);
    }
    Layout { dense, sparse }
}

/// Every function of the list, looked up by its C name in order (the first missing one named).
fn resolve(library: &libloading::Library, path: &Path) -> Result<Fmi3Functions> {
    let missing = |symbol: &'static str| Error::MissingSymbol3 {
        library: path.to_path_buf(),
        symbol,
    };
    let lookup = |name: &'static str| {
        // SAFETY: the symbol is read as a plain address (what dlsym returns); it is typed only
        // by `Fmi3Functions::resolve`.
        unsafe { library.get::<*const std::ffi::c_void>(name.as_bytes()) }
            .map(|s| *s)
            .map_err(|_| missing(name))
    };
    // SAFETY: an FMI 3.0 FMU's symbol of each name is the function the header declares for it
    // (statuses as raw `int`s); the table is used only while the library stays loaded
    // (`LoadedLibrary` owns both).
    unsafe { Fmi3Functions::resolve(lookup, missing) }
}

fn format_log(records: &[LogRecord]) -> Option<String> {
    if records.is_empty() {
        return None;
    }
    Some(
        records
            .iter()
            .map(|r| format!("[{} {}] {}", r.category, r.status.name(), r.message))
            .collect::<Vec<_>>()
            .join("; "),
    )
}

/// What `fmi3DoStep` reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DoStepResult {
    /// `fmi3OK`, `fmi3Warning` or `fmi3Discard`.
    pub status: Fmi3Status,
    /// `eventHandlingNeeded` (the bench instantiates without event mode: the FMU handles its
    /// events itself; reported, nothing to do).
    pub event_handling_needed: bool,
    /// `terminateSimulation`: the FMU asks to end the run.
    pub terminate_simulation: bool,
    /// `earlyReturn`: the FMU stopped before the end of the step.
    pub early_return: bool,
    /// `lastSuccessfulTime`: the time the FMU reached.
    pub last_successful_time: f64,
}

/// One FMI 3.0 instance. Holds its library alive; `Send` (an instance may move between threads
/// as long as it is not called concurrently, which `&mut self` guarantees) but not `Sync`.
pub struct Instance {
    loaded: Arc<LoadedLibrary>,
    model_description: Arc<ModelDescription>,
    layout: Arc<Layout>,
    instance: Fmi3Instance,
    log: Box<LogEnv>,
    name: String,
    states: Vec<Fmi3FmuState>,
    fatal: bool,
    /// The bytes of the last `fmi3GetBoolean` / `fmi3SetBoolean` (reused: no allocation per
    /// call).
    booleans: Vec<Fmi3Boolean>,
}

// SAFETY: the instance pointer is used only through &mut self (no concurrent calls); the log
// environment is behind a Mutex; FMI 3.0 does not tie an instance to its creating thread.
unsafe impl Send for Instance {}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("fmi3::Instance")
            .field("name", &self.name)
            .finish()
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if self.fatal {
            // After fmi3Fatal no function may be called, not even fmi3FreeInstance.
            log::warn!(
                "{}: not freed after fmi3Fatal (FMI 3.0 forbids further calls)",
                self.name
            );
            return;
        }
        let api = &self.loaded.api;
        for state in &mut self.states {
            if !state.is_null() {
                // SAFETY: the state was created by this instance and is not yet freed.
                let s = unsafe { (api.free_fmu_state)(self.instance, state) };
                if s != Fmi3Status::Ok {
                    log::warn!("{}: fmi3FreeFMUState returned {}", self.name, s.name());
                }
            }
        }
        // SAFETY: the instance is live and freed exactly once; its environment outlives it.
        unsafe { (api.free_instance)(self.instance) };
    }
}

/// A typed getter and setter pair over a plain C value type.
macro_rules! typed_access {
    ($(#[$doc:meta] $get:ident, $set:ident, $t:ty, $kind:ident, $cget:literal, $cset:literal;)*) => {
        $(
            #[$doc]
            ///
            /// `values` holds the values of all `vrs` in order, every array's elements in
            /// row-major order (its length is the sum of their sizes).
            pub fn $get(&mut self, vrs: &[u32], values: &mut [$t]) -> Result<()> {
                self.check_access($cget, VariableType::$kind, vrs, values.len())?;
                // SAFETY: `vrs` and `values` are live for the call and `values` holds exactly
                // the elements of `vrs` (checked above against the model description).
                let s = unsafe {
                    (self.loaded.api.$get)(
                        self.instance,
                        vrs.as_ptr(),
                        vrs.len(),
                        values.as_mut_ptr(),
                        values.len(),
                    )
                };
                self.check($cget, s).map(drop)
            }

            #[doc = concat!("`", $cset, "`; `values` as for the getter.")]
            pub fn $set(&mut self, vrs: &[u32], values: &[$t]) -> Result<()> {
                self.check_access($cset, VariableType::$kind, vrs, values.len())?;
                // SAFETY: as for the getter; the FMU only reads `values`.
                let s = unsafe {
                    (self.loaded.api.$set)(
                        self.instance,
                        vrs.as_ptr(),
                        vrs.len(),
                        values.as_ptr(),
                        values.len(),
                    )
                };
                self.check($cset, s).map(drop)
            }
        )*
    };
}

impl Instance {
    /// The instance name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The model description of its FMU.
    #[must_use]
    pub fn model_description(&self) -> &ModelDescription {
        &self.model_description
    }

    /// Messages logged so far (kept, not taken).
    #[must_use]
    pub fn log_records(&self) -> Vec<LogRecord> {
        self.log.snapshot()
    }

    /// Takes the messages logged so far.
    pub fn take_log_records(&self) -> Vec<LogRecord> {
        self.log.take()
    }

    /// The number of values of `vr` (1 for a scalar), if the model description has it.
    #[must_use]
    pub fn element_count(&self, vr: u32) -> Option<usize> {
        self.layout.get(vr).map(|&(_, n)| n)
    }

    /// A call's status as a result: `fmi3OK` and `fmi3Warning` pass, and `fmi3Discard` of
    /// `fmi3DoStep`; anything else is an error with the FMU's last messages (after
    /// `fmi3Fatal` or an unknown status the instance is not called again).
    #[inline]
    fn check(&mut self, function: &'static str, raw: Fmi3StatusRaw) -> Result<Fmi3Status> {
        match raw.known() {
            Some(status @ (Fmi3Status::Ok | Fmi3Status::Warning)) => Ok(status),
            _ => self.check_other(function, raw),
        }
    }

    /// [`Instance::check`] for a status other than `fmi3OK` and `fmi3Warning`, off the hot
    /// path.
    #[cold]
    #[inline(never)]
    fn check_other(&mut self, function: &'static str, raw: Fmi3StatusRaw) -> Result<Fmi3Status> {
        match raw.known() {
            Some(status @ (Fmi3Status::Ok | Fmi3Status::Warning)) => Ok(status),
            Some(Fmi3Status::Discard) if function == "fmi3DoStep" => Ok(Fmi3Status::Discard),
            status => {
                if matches!(status, Some(Fmi3Status::Fatal) | None) {
                    self.fatal = true;
                }
                let recent = self.log.snapshot();
                let recent = &recent[recent.len().saturating_sub(5)..];
                Err(Error::FmiCall {
                    instance: self.name.clone(),
                    function,
                    status: raw.name(),
                    log: format_log(recent)
                        .map(|l| format!("; the FMU said: {l}"))
                        .unwrap_or_default(),
                })
            }
        }
    }

    fn usable(&self, function: &'static str) -> Result<()> {
        if self.fatal {
            return Err(Error::FmiCall {
                instance: self.name.clone(),
                function,
                status: "not called: the instance returned fmi3Fatal earlier".into(),
                log: String::new(),
            });
        }
        Ok(())
    }

    /// Checks a get/set before the call: usable, every value reference known and of `kind`,
    /// `n_values` the sum of their element counts.
    fn check_access(
        &self,
        function: &'static str,
        kind: VariableType,
        vrs: &[u32],
        n_values: usize,
    ) -> Result<()> {
        self.usable(function)?;
        let bad = |detail: String| Error::BadAccess {
            instance: self.name.clone(),
            function,
            detail,
        };
        let mut expected = 0usize;
        for vr in vrs {
            let &(k, n) = self.layout.get(*vr).ok_or_else(|| {
                bad(format!(
                    "valueReference {vr} is not in the model description (or its array size is unknown)"
                ))
            })?;
            if k != kind {
                let name = self
                    .model_description
                    .by_value_reference(*vr)
                    .map_or("?", |v| v.name.as_str());
                return Err(bad(format!(
                    "valueReference {vr} ('{name}') is {}, not {}",
                    k.name(),
                    kind.name()
                )));
            }
            expected = expected.saturating_add(n);
        }
        if expected != n_values {
            return Err(bad(format!(
                "{} value references have {expected} values, but {n_values} were given",
                vrs.len()
            )));
        }
        Ok(())
    }

    typed_access! {
        /// `fmi3GetFloat32`.
        get_float32, set_float32, f32, Float32, "fmi3GetFloat32", "fmi3SetFloat32";
        /// `fmi3GetFloat64`.
        get_float64, set_float64, f64, Float64, "fmi3GetFloat64", "fmi3SetFloat64";
        /// `fmi3GetInt8`.
        get_int8, set_int8, i8, Int8, "fmi3GetInt8", "fmi3SetInt8";
        /// `fmi3GetUInt8`.
        get_uint8, set_uint8, u8, UInt8, "fmi3GetUInt8", "fmi3SetUInt8";
        /// `fmi3GetInt16`.
        get_int16, set_int16, i16, Int16, "fmi3GetInt16", "fmi3SetInt16";
        /// `fmi3GetUInt16`.
        get_uint16, set_uint16, u16, UInt16, "fmi3GetUInt16", "fmi3SetUInt16";
        /// `fmi3GetInt32`.
        get_int32, set_int32, i32, Int32, "fmi3GetInt32", "fmi3SetInt32";
        /// `fmi3GetUInt32`.
        get_uint32, set_uint32, u32, UInt32, "fmi3GetUInt32", "fmi3SetUInt32";
        /// `fmi3GetInt64` (also enumerations).
        get_int64, set_int64, i64, Int64, "fmi3GetInt64", "fmi3SetInt64";
        /// `fmi3GetUInt64`.
        get_uint64, set_uint64, u64, UInt64, "fmi3GetUInt64", "fmi3SetUInt64";
    }

    /// `fmi3GetBoolean` (a byte other than 0 is true).
    pub fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<()> {
        self.check_access("fmi3GetBoolean", VariableType::Boolean, vrs, values.len())?;
        let mut bytes = std::mem::take(&mut self.booleans);
        bytes.clear();
        bytes.resize(values.len(), 0);
        // SAFETY: `bytes` holds exactly the elements of `vrs` (checked).
        let s = unsafe {
            (self.loaded.api.get_boolean)(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                bytes.as_mut_ptr(),
                bytes.len(),
            )
        };
        let checked = self.check("fmi3GetBoolean", s);
        if checked.is_ok() {
            for (v, &b) in values.iter_mut().zip(&bytes) {
                *v = b != 0;
            }
        }
        self.booleans = bytes;
        checked.map(drop)
    }

    /// `fmi3SetBoolean`.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        self.check_access("fmi3SetBoolean", VariableType::Boolean, vrs, values.len())?;
        let mut bytes = std::mem::take(&mut self.booleans);
        bytes.clear();
        bytes.extend(values.iter().map(|&b| b as Fmi3Boolean));
        // SAFETY: `bytes` holds exactly the elements of `vrs` (checked).
        let s = unsafe {
            (self.loaded.api.set_boolean)(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                bytes.as_ptr(),
                bytes.len(),
            )
        };
        self.booleans = bytes;
        self.check("fmi3SetBoolean", s).map(drop)
    }

    /// `fmi3GetString`: `n` values (the sum of the element counts), copied before any other
    /// call.
    pub fn get_string(&mut self, vrs: &[u32], n: usize) -> Result<Vec<String>> {
        self.check_access("fmi3GetString", VariableType::String, vrs, n)?;
        let mut ptrs: Vec<Fmi3String> = vec![std::ptr::null(); n];
        // SAFETY: `ptrs` holds exactly the elements of `vrs` (checked).
        let s = unsafe {
            (self.loaded.api.get_string)(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                ptrs.as_mut_ptr(),
                n,
            )
        };
        self.check("fmi3GetString", s)?;
        Ok(ptrs
            .into_iter()
            .map(|p| {
                if p.is_null() {
                    String::new()
                } else {
                    // SAFETY: the FMU returns NUL-terminated strings valid until its next call.
                    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
                }
            })
            .collect())
    }

    /// `fmi3SetString`.
    pub fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<()> {
        self.check_access("fmi3SetString", VariableType::String, vrs, values.len())?;
        let owned: Vec<CString> = values
            .iter()
            .map(|v| {
                CString::new(*v)
                    .map_err(|_| Error::Usage(format!("string value {v:?} contains NUL")))
            })
            .collect::<Result<_>>()?;
        let ptrs: Vec<*const c_char> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: `ptrs` holds exactly the elements of `vrs`, strings live until it returns.
        let s = unsafe {
            (self.loaded.api.set_string)(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                ptrs.as_ptr(),
                ptrs.len(),
            )
        };
        self.check("fmi3SetString", s).map(drop)
    }

    /// `fmi3GetBinary`: `n` values (the sum of the element counts), each copied.
    pub fn get_binary(&mut self, vrs: &[u32], n: usize) -> Result<Vec<Vec<u8>>> {
        self.check_access("fmi3GetBinary", VariableType::Binary, vrs, n)?;
        let mut sizes: Vec<usize> = vec![0; n];
        let mut ptrs: Vec<Fmi3Binary> = vec![std::ptr::null(); n];
        // SAFETY: `sizes` and `ptrs` hold exactly the elements of `vrs` (checked).
        let s = unsafe {
            (self.loaded.api.get_binary)(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                sizes.as_mut_ptr(),
                ptrs.as_mut_ptr(),
                n,
            )
        };
        self.check("fmi3GetBinary", s)?;
        Ok(ptrs
            .into_iter()
            .zip(sizes)
            .map(|(p, size)| {
                if p.is_null() || size == 0 {
                    Vec::new()
                } else {
                    // SAFETY: the FMU returns `size` readable bytes at `p`, valid until its
                    // next call.
                    unsafe { std::slice::from_raw_parts(p, size) }.to_vec()
                }
            })
            .collect())
    }

    /// `fmi3SetBinary` (`valueSizes` from the slices).
    pub fn set_binary(&mut self, vrs: &[u32], values: &[&[u8]]) -> Result<()> {
        self.check_access("fmi3SetBinary", VariableType::Binary, vrs, values.len())?;
        let sizes: Vec<usize> = values.iter().map(|v| v.len()).collect();
        let ptrs: Vec<Fmi3Binary> = values.iter().map(|v| v.as_ptr()).collect();
        // SAFETY: `sizes` and `ptrs` hold exactly the elements of `vrs`; each pointer has its
        // size of readable bytes until the call returns.
        let s = unsafe {
            (self.loaded.api.set_binary)(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                sizes.as_ptr(),
                ptrs.as_ptr(),
                ptrs.len(),
            )
        };
        self.check("fmi3SetBinary", s).map(drop)
    }

    /// `fmi3SetDebugLogging` for the given categories (empty: all).
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<()> {
        self.usable("fmi3SetDebugLogging")?;
        let owned: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c).map_err(|_| Error::Usage("category contains NUL".into())))
            .collect::<Result<_>>()?;
        let ptrs: Vec<Fmi3String> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: ptrs holds ptrs.len() valid strings for the duration of the call.
        let s = unsafe {
            (self.loaded.api.set_debug_logging)(
                self.instance,
                if on { FMI3_TRUE } else { FMI3_FALSE },
                ptrs.len(),
                ptrs.as_ptr(),
            )
        };
        self.check("fmi3SetDebugLogging", s).map(drop)
    }

    /// `fmi3EnterInitializationMode` (FMI 3.0 takes the experiment here).
    pub fn enter_initialization_mode(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<()> {
        self.usable("fmi3EnterInitializationMode")?;
        // SAFETY: plain values.
        let s = unsafe {
            (self.loaded.api.enter_initialization_mode)(
                self.instance,
                tolerance.is_some() as Fmi3Boolean,
                tolerance.unwrap_or(0.0),
                start_time,
                stop_time.is_some() as Fmi3Boolean,
                stop_time.unwrap_or(0.0),
            )
        };
        self.check("fmi3EnterInitializationMode", s).map(drop)
    }

    fn instance_call(
        &mut self,
        function: &'static str,
        f: unsafe extern "C" fn(Fmi3Instance) -> Fmi3StatusRaw,
    ) -> Result<()> {
        self.usable(function)?;
        // SAFETY: the instance is live.
        let s = unsafe { f(self.instance) };
        self.check(function, s).map(drop)
    }

    /// `fmi3ExitInitializationMode`.
    pub fn exit_initialization_mode(&mut self) -> Result<()> {
        self.instance_call(
            "fmi3ExitInitializationMode",
            self.loaded.api.exit_initialization_mode,
        )
    }

    /// `fmi3Terminate`.
    pub fn terminate(&mut self) -> Result<()> {
        self.instance_call("fmi3Terminate", self.loaded.api.terminate)
    }

    /// `fmi3Reset`.
    pub fn reset(&mut self) -> Result<()> {
        self.instance_call("fmi3Reset", self.loaded.api.reset)
    }

    /// `fmi3DoStep`, with everything it reports.
    pub fn do_step(&mut self, t: f64, dt: f64, no_set_prior: bool) -> Result<DoStepResult> {
        self.usable("fmi3DoStep")?;
        let (mut event, mut terminate, mut early) = (0u8, 0u8, 0u8);
        let mut last = t;
        // SAFETY: plain values and out-pointers to live locals.
        let s = unsafe {
            (self.loaded.api.do_step)(
                self.instance,
                t,
                dt,
                no_set_prior as Fmi3Boolean,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        let status = self.check("fmi3DoStep", s)?;
        Ok(DoStepResult {
            status,
            event_handling_needed: event != 0,
            terminate_simulation: terminate != 0,
            early_return: early != 0,
            last_successful_time: last,
        })
    }

    fn owner_id(&self) -> usize {
        self.instance as usize
    }

    fn slot(&self, handle: &FmuStateHandle) -> Result<usize> {
        if handle.owner != self.owner_id()
            || handle.slot >= self.states.len()
            || self.states[handle.slot].is_null()
        {
            return Err(Error::Usage(format!(
                "{}: FMU state handle does not belong to this instance or was freed",
                self.name
            )));
        }
        Ok(handle.slot)
    }

    fn push_state(
        &mut self,
        state: Fmi3FmuState,
        function: &'static str,
    ) -> Result<FmuStateHandle> {
        if state.is_null() {
            return Err(Error::FmiCall {
                instance: self.name.clone(),
                function,
                status: "fmi3OK but a NULL state".into(),
                log: String::new(),
            });
        }
        let slot = match self.states.iter().position(|s| s.is_null()) {
            Some(i) => {
                self.states[i] = state;
                i
            }
            None => {
                self.states.push(state);
                self.states.len() - 1
            }
        };
        Ok(FmuStateHandle {
            slot,
            owner: self.owner_id(),
        })
    }

    /// `fmi3GetFMUState` into a new handle.
    pub fn get_state(&mut self) -> Result<FmuStateHandle> {
        self.usable("fmi3GetFMUState")?;
        let mut state: Fmi3FmuState = std::ptr::null_mut();
        // SAFETY: out-pointer to a live local; NULL asks for a new state.
        let s = unsafe { (self.loaded.api.get_fmu_state)(self.instance, &mut state) };
        self.check("fmi3GetFMUState", s)?;
        self.push_state(state, "fmi3GetFMUState")
    }

    /// `fmi3GetFMUState` overwriting an existing handle.
    pub fn update_state(&mut self, handle: &FmuStateHandle) -> Result<()> {
        let slot = self.slot(handle)?;
        self.usable("fmi3GetFMUState")?;
        let mut state = self.states[slot];
        // SAFETY: a non-NULL state of this instance asks the FMU to update it in place.
        let s = unsafe { (self.loaded.api.get_fmu_state)(self.instance, &mut state) };
        if !state.is_null() {
            self.states[slot] = state;
        }
        self.check("fmi3GetFMUState", s).map(drop)
    }

    /// `fmi3SetFMUState`.
    pub fn set_state(&mut self, handle: &FmuStateHandle) -> Result<()> {
        let slot = self.slot(handle)?;
        self.usable("fmi3SetFMUState")?;
        // SAFETY: a live state of this instance.
        let s = unsafe { (self.loaded.api.set_fmu_state)(self.instance, self.states[slot]) };
        self.check("fmi3SetFMUState", s).map(drop)
    }

    /// `fmi3FreeFMUState`.
    pub fn free_state(&mut self, handle: FmuStateHandle) -> Result<()> {
        let slot = self.slot(&handle)?;
        let mut state = self.states[slot];
        self.states[slot] = std::ptr::null_mut();
        // SAFETY: a live state of this instance, freed once (the slot is cleared first).
        let s = unsafe { (self.loaded.api.free_fmu_state)(self.instance, &mut state) };
        self.check("fmi3FreeFMUState", s).map(drop)
    }

    /// `fmi3SerializedFMUStateSize` + `fmi3SerializeFMUState`.
    pub fn serialize_state(&mut self, handle: &FmuStateHandle) -> Result<Vec<u8>> {
        let slot = self.slot(handle)?;
        self.usable("fmi3SerializeFMUState")?;
        let mut size = 0usize;
        // SAFETY: out-pointer to a live local.
        let s = unsafe {
            (self.loaded.api.serialized_fmu_state_size)(self.instance, self.states[slot], &mut size)
        };
        self.check("fmi3SerializedFMUStateSize", s)?;
        let mut bytes = vec![0u8; size];
        // SAFETY: the buffer holds `size` bytes as the FMU asked.
        let s = unsafe {
            (self.loaded.api.serialize_fmu_state)(
                self.instance,
                self.states[slot],
                bytes.as_mut_ptr(),
                size,
            )
        };
        self.check("fmi3SerializeFMUState", s)?;
        Ok(bytes)
    }

    /// `fmi3DeserializeFMUState` into a new handle.
    pub fn deserialize_state(&mut self, bytes: &[u8]) -> Result<FmuStateHandle> {
        self.usable("fmi3DeserializeFMUState")?;
        let mut state: Fmi3FmuState = std::ptr::null_mut();
        // SAFETY: the buffer holds bytes.len() bytes; out-pointer to a live local.
        let s = unsafe {
            (self.loaded.api.deserialize_fmu_state)(
                self.instance,
                bytes.as_ptr(),
                bytes.len(),
                &mut state,
            )
        };
        self.check("fmi3DeserializeFMUState", s)?;
        self.push_state(state, "fmi3DeserializeFMUState")
    }
}

/// What `harpoon-bench info` shows of an FMI 3.0 FMU without loading its binary.
#[derive(Debug, Clone)]
pub struct FmuListing {
    /// The parsed model description.
    pub model_description: ModelDescription,
    /// The platforms under `binaries/` (`x86_64-linux`, `x86_64-windows`, ...), sorted.
    pub platforms: Vec<String>,
    /// Whether `binaries/x86_64-linux/{modelIdentifier}.so` is present (the FMU can run here).
    pub runs_here: bool,
}

/// Reads an extracted FMI 3.0 FMU's model description and binary platforms, without loading
/// any binary.
pub fn inspect_extracted(extracted: &ExtractedFmu, fmu: &Path) -> Result<FmuListing> {
    let md = read_model_description(extracted.path(), fmu)?;
    let runs_here = md.co_simulation.as_ref().is_some_and(|cs| {
        extracted
            .path()
            .join(library_entry(&cs.model_identifier))
            .is_file()
    });
    Ok(FmuListing {
        platforms: platforms(extracted.path()),
        model_description: md,
        runs_here,
    })
}
