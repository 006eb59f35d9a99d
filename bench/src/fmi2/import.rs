//! Loading an FMU's shared library and a safe wrapper around its instances.
//!
//! [`ImportedFmu`] owns the extracted directory and the loaded library behind an `Arc`; every
//! [`Instance`] holds a clone of that `Arc`, so the library cannot be unloaded (nor its files
//! deleted) while an instance lives.

use std::ffi::{c_int, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::archive::ExtractedFmu;
use super::ffi::*;
use super::logger::{logger_trampoline, memory_callbacks, LogEnv, LogRecord};
use super::model_description::ModelDescription;
use super::Fmi2Status;
use crate::error::{Error, Result};

/// The names of all functions an FMI 2.0 Co-Simulation FMU must export.
pub const REQUIRED_FUNCTIONS: &[&str] = FUNCTION_NAMES;

/// The loaded library; fields drop in order (functions, library, then the directory).
struct LoadedLibrary {
    api: Fmi2Functions,
    _library: libloading::Library,
    resource_uri: CString,
    extracted: ExtractedFmu,
}

/// An imported FMI 2.0 Co-Simulation FMU: extracted, parsed and loaded. Cheap to clone.
#[derive(Clone)]
pub struct ImportedFmu {
    loaded: Arc<LoadedLibrary>,
    model_description: Arc<ModelDescription>,
    path: PathBuf,
}

impl std::fmt::Debug for ImportedFmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ImportedFmu")
            .field("path", &self.path)
            .field("model_name", &self.model_description.model_name)
            .finish()
    }
}

/// Reads and parses `modelDescription.xml` of an extracted FMU.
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

/// The archive path of an FMU's linux64 shared library.
fn linux64_library(model_identifier: &str) -> String {
    format!("binaries/linux64/{model_identifier}.so")
}

/// What `harpoon-bench info` shows of an FMU without loading its binary.
#[derive(Debug, Clone)]
pub struct FmuListing {
    /// The parsed model description.
    pub model_description: ModelDescription,
    /// The platforms under `binaries/` (`linux64`, `win64`, ...), sorted.
    pub platforms: Vec<String>,
    /// Whether `binaries/linux64/{modelIdentifier}.so` is present (the FMU can run here).
    pub runs_here: bool,
}

/// Extracts an FMU and reads its model description and binary platforms, without loading any
/// binary (works for an FMU built for another platform).
pub fn inspect(fmu: &Path) -> Result<FmuListing> {
    let extracted = ExtractedFmu::extract(fmu)?;
    let md = read_model_description(extracted.path(), fmu)?;
    let mut platforms: Vec<String> = std::fs::read_dir(extracted.path().join("binaries"))
        .map(|dir| {
            dir.filter_map(|e| e.ok())
                .filter(|e| e.path().is_dir())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    platforms.sort();
    let runs_here = md.co_simulation.as_ref().is_some_and(|cs| {
        extracted
            .path()
            .join(linux64_library(&cs.model_identifier))
            .is_file()
    });
    Ok(FmuListing {
        model_description: md,
        platforms,
        runs_here,
    })
}

impl ImportedFmu {
    /// Extracts, parses and loads an FMU. The temporary directory is removed on any error.
    pub fn open(fmu: impl AsRef<Path>) -> Result<ImportedFmu> {
        let fmu = fmu.as_ref();
        ImportedFmu::from_extracted(ExtractedFmu::extract(fmu)?, fmu)
    }

    /// Parses and loads an FMU already extracted from the archive `fmu` (removed on error).
    pub fn from_extracted(extracted: ExtractedFmu, fmu: &Path) -> Result<ImportedFmu> {
        let md = read_model_description(extracted.path(), fmu)?;
        let cs = md.co_simulation.as_ref().ok_or(Error::NotCoSimulation)?;
        let entry = linux64_library(&cs.model_identifier);
        let lib_path = extracted.path().join(&entry);
        // Errors name the library inside the FMU, not the temporary copy (gone by then).
        let shown = fmu.join(&entry);
        let temp = lib_path.display().to_string();
        let open_library = |p: &Path| {
            open_library(p).map_err(|d| {
                let shown = shown.display().to_string();
                let d = d.replace(&temp, &shown);
                d.strip_prefix(&format!("{shown}: "))
                    .map_or(d.clone(), str::to_string)
            })
        };
        if !lib_path.is_file() {
            return Err(Error::MissingBinary {
                path: fmu.to_path_buf(),
                model_identifier: cs.model_identifier.clone(),
            });
        }
        let library = match open_library(&lib_path) {
            Ok(l) => l,
            Err(detail) if needs_libpython(&detail) => match preload_libpython() {
                Ok(py) => open_library(&lib_path).map_err(|detail| Error::LoadLibrary {
                    library: shown.clone(),
                    detail: format!("{detail} (even after preloading {})", py.display()),
                })?,
                Err(why) => {
                    return Err(Error::LoadLibrary {
                        library: shown.clone(),
                        detail: format!(
                        "{detail}; the FMU needs libpython's symbols (a pythonfmu FMU) and {why}; \
                             set HARPOON_BENCH_LIBPYTHON=/path/to/libpython3.X.so"
                    ),
                    })
                }
            },
            Err(detail) => {
                return Err(Error::LoadLibrary {
                    library: shown.clone(),
                    detail,
                })
            }
        };
        let api = resolve(&library, &shown)?;
        for (function, f, want) in [
            ("fmi2GetVersion", api.get_version, "2.0"),
            ("fmi2GetTypesPlatform", api.get_types_platform, "default"),
        ] {
            // SAFETY: both functions take no arguments and return static strings (checked
            // non-null below).
            let p = unsafe { f() };
            let got = if p.is_null() {
                "NULL".to_string()
            } else {
                // SAFETY: non-null, NUL-terminated static string per FMI 2.0.
                unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
            };
            if got != want {
                return Err(Error::BinaryMismatch {
                    library: shown,
                    function,
                    got,
                    want,
                });
            }
        }
        let resource_uri = CString::new(format!("file://{}/resources", extracted.path().display()))
            .map_err(|_| Error::Usage("temporary directory path contains NUL".into()))?;
        Ok(ImportedFmu {
            loaded: Arc::new(LoadedLibrary {
                api,
                _library: library,
                resource_uri,
                extracted,
            }),
            model_description: Arc::new(md),
            path: fmu.to_path_buf(),
        })
    }

    /// The parsed model description.
    pub fn model_description(&self) -> &ModelDescription {
        &self.model_description
    }

    /// A shared handle to the model description.
    pub fn model_description_arc(&self) -> Arc<ModelDescription> {
        self.model_description.clone()
    }

    /// The FMU file it was imported from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where the archive was extracted (removed when the last handle and instance drop).
    pub fn extracted_dir(&self) -> &Path {
        self.loaded.extracted.path()
    }

    /// Instantiates the FMU for Co-Simulation with the model description's GUID.
    pub fn instantiate(&self, instance_name: &str, logging_on: bool) -> Result<Instance> {
        let guid = self.model_description.guid.clone();
        self.instantiate_with_guid(instance_name, &guid, logging_on)
    }

    /// Instantiates with an explicit GUID (tests of the FMU's GUID check use this).
    pub fn instantiate_with_guid(
        &self,
        instance_name: &str,
        guid: &str,
        logging_on: bool,
    ) -> Result<Instance> {
        let bad = |what: &str| Error::Usage(format!("{what} contains a NUL character"));
        let c_name = CString::new(instance_name).map_err(|_| bad("instance name"))?;
        let c_guid = CString::new(guid).map_err(|_| bad("GUID"))?;
        let log = LogEnv::new(logging_on || log::log_enabled!(target: "fmu", log::Level::Info));
        let (allocate, free) = memory_callbacks();
        let callbacks = Box::new(Fmi2CallbackFunctions {
            logger: logger_trampoline(),
            allocate_memory: allocate,
            free_memory: free,
            step_finished: None,
            component_environment: &*log as *const LogEnv as *mut std::ffi::c_void,
        });
        // SAFETY: all pointers are valid NUL-terminated strings or live boxed structs that the
        // returned Instance keeps alive for the component's whole life.
        let component = unsafe {
            (self.loaded.api.instantiate)(
                c_name.as_ptr(),
                FMI2_CO_SIMULATION,
                c_guid.as_ptr(),
                self.loaded.resource_uri.as_ptr(),
                &*callbacks,
                FMI2_FALSE,
                if logging_on { FMI2_TRUE } else { FMI2_FALSE },
            )
        };
        if component.is_null() {
            return Err(Error::InstantiateFailed {
                instance: instance_name.into(),
                guid: guid.into(),
                log: format_log(&log.take()).unwrap_or_else(|| "(nothing)".into()),
            });
        }
        Ok(Instance {
            loaded: self.loaded.clone(),
            model_description: self.model_description.clone(),
            component,
            _callbacks: callbacks,
            log,
            name: instance_name.into(),
            states: Vec::new(),
            scratch: Vec::new(),
            fatal: false,
        })
    }
}

/// dlopen with RTLD_NOW | RTLD_LOCAL (both importers); the error as text.
pub(crate) fn open_library(path: &Path) -> std::result::Result<libloading::Library, String> {
    // SAFETY: loading a library runs its initialisers; an FMU is trusted native code by
    // definition. RTLD_NOW makes unresolved dependencies fail here, not mid-run.
    unsafe {
        libloading::os::unix::Library::open(
            Some(path),
            libloading::os::unix::RTLD_NOW | libloading::os::unix::RTLD_LOCAL,
        )
    }
    .map(Into::into)
    .map_err(|e| e.to_string())
}

/// Whether a dlopen error is an unresolved Python C-API symbol.
fn needs_libpython(detail: &str) -> bool {
    detail
        .split("undefined symbol: ")
        .nth(1)
        .is_some_and(|s| s.starts_with("Py") || s.starts_with("_Py"))
}

/// Loads libpython with RTLD_GLOBAL (once per process, never unloaded: an embedded
/// interpreter cannot be unloaded safely) so that FMUs built by pythonfmu resolve against it.
/// The library is `$HARPOON_BENCH_LIBPYTHON`, else the newest `libpython3.*.so.1.0` found in the
/// usual library directories.
fn preload_libpython() -> std::result::Result<PathBuf, String> {
    static LOADED: std::sync::OnceLock<std::result::Result<PathBuf, String>> =
        std::sync::OnceLock::new();
    LOADED
        .get_or_init(|| {
            let candidate = match std::env::var_os("HARPOON_BENCH_LIBPYTHON") {
                Some(p) => PathBuf::from(p),
                None => {
                    let mut found: Vec<PathBuf> = [
                        "/usr/lib/x86_64-linux-gnu",
                        "/usr/lib64",
                        "/usr/lib",
                        "/usr/local/lib",
                    ]
                    .iter()
                    .filter_map(|d| std::fs::read_dir(d).ok())
                    .flat_map(|rd| rd.flatten().map(|e| e.path()))
                    .filter(|p| {
                        p.file_name()
                            .and_then(|n| n.to_str())
                            .is_some_and(|n| n.starts_with("libpython3.") && n.ends_with(".so.1.0"))
                    })
                    .collect();
                    found.sort();
                    found
                        .pop()
                        .ok_or_else(|| "no libpython3.*.so.1.0 was found".to_string())?
                }
            };
            // SAFETY: libpython's initialisers are benign; the handle is leaked on purpose so the
            // symbols stay available for the process's lifetime.
            let lib = unsafe {
                libloading::os::unix::Library::open(
                    Some(&candidate),
                    libloading::os::unix::RTLD_NOW | libloading::os::unix::RTLD_GLOBAL,
                )
            }
            .map_err(|e| format!("loading {} failed: {e}", candidate.display()))?;
            std::mem::forget(lib);
            log::info!("preloaded {} for a Python-based FMU", candidate.display());
            Ok(candidate)
        })
        .clone()
}

/// Every required function, each looked up by its C name in the order of [`FUNCTION_NAMES`]
/// (the first missing one is named in the error) into the field whose header type it has.
fn resolve(library: &libloading::Library, path: &Path) -> Result<Fmi2Functions> {
    let missing = |symbol: &'static str| Error::MissingSymbol {
        library: path.to_path_buf(),
        symbol,
    };
    let lookup = |name: &'static str| {
        // SAFETY: the symbol is read as a plain address (what dlsym returns); it is typed only
        // by `Fmi2Functions::resolve`.
        unsafe { library.get::<*const std::ffi::c_void>(name.as_bytes()) }
            .map(|s| *s)
            .map_err(|_| missing(name))
    };
    // SAFETY: an FMI 2.0 FMU's symbol of each name is the function the header declares for it
    // (statuses as raw `int`s); the table is only used while the library stays loaded
    // (`LoadedLibrary` owns both).
    unsafe { Fmi2Functions::resolve(lookup, missing) }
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

/// The outcome of `fmi2DoStep` that the master must act on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepStatus {
    /// The step completed (fmi2OK or fmi2Warning).
    Completed,
    /// fmi2Discard: the FMU stopped early. `terminated` is `fmi2GetBooleanStatus(fmi2Terminated)`,
    /// `last_successful_time` is `fmi2GetRealStatus(fmi2LastSuccessfulTime)` (if available).
    Discarded {
        /// The FMU wants the simulation to end.
        terminated: bool,
        /// The time the FMU reached.
        last_successful_time: Option<f64>,
    },
}

/// A saved FMU state owned by the [`Instance`] that made it (freed with it, or by
/// [`Instance::free_state`]). Using it with another instance is refused.
#[derive(Debug, PartialEq, Eq)]
pub struct FmuStateHandle {
    pub(crate) slot: usize,
    pub(crate) owner: usize,
}

/// One FMU instance. Holds its library alive; `Send` (FMI 2.0 allows an instance to move between
/// threads as long as it is not called concurrently, which `&mut self` guarantees) but not `Sync`.
pub struct Instance {
    loaded: Arc<LoadedLibrary>,
    model_description: Arc<ModelDescription>,
    component: Fmi2Component,
    _callbacks: Box<Fmi2CallbackFunctions>,
    log: Box<LogEnv>,
    name: String,
    states: Vec<Fmi2FmuState>,
    scratch: Vec<c_int>,
    fatal: bool,
}

// SAFETY: the component pointer is used only through &mut self (no concurrent calls); the log
// environment is behind a Mutex; FMI 2.0 does not tie an instance to its creating thread.
unsafe impl Send for Instance {}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance")
            .field("name", &self.name)
            .finish()
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if self.fatal {
            // FMI 2.0: after fmi2Fatal no function may be called, not even fmi2FreeInstance;
            // the instance's memory is leaked on purpose.
            log::warn!(
                "{}: not freed after fmi2Fatal (FMI 2.0 forbids further calls)",
                self.name
            );
            return;
        }
        let api = &self.loaded.api;
        for state in &mut self.states {
            if !state.is_null() {
                // SAFETY: the state was created by this component and is not yet freed.
                let s = unsafe { (api.free_fmu_state)(self.component, state) };
                if s != Fmi2Status::Ok {
                    log::warn!("{}: fmi2FreeFMUstate returned {}", self.name, s.name());
                }
            }
        }
        // SAFETY: the component is live and freed exactly once; callbacks and log outlive it.
        unsafe { (api.free_instance)(self.component) };
    }
}

macro_rules! check_len {
    ($f:literal, $a:expr, $b:expr) => {
        if $a.len() != $b.len() {
            return Err(Error::LengthMismatch {
                function: $f,
                vrs: $a.len(),
                values: $b.len(),
            });
        }
    };
}

impl Instance {
    /// The instance name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The model description of its FMU.
    pub fn model_description(&self) -> &ModelDescription {
        &self.model_description
    }

    /// Messages logged so far (kept, not taken).
    pub fn log_records(&self) -> Vec<LogRecord> {
        self.log.snapshot()
    }

    /// Takes the messages logged so far.
    pub fn take_log_records(&self) -> Vec<LogRecord> {
        self.log.take()
    }

    /// A call's status as a result: `fmi2OK` and `fmi2Warning` pass, and `fmi2Discard` of
    /// `fmi2DoStep`; anything else is an error with the FMU's last messages (after
    /// `fmi2Fatal` or an unknown status the instance is not called again).
    #[inline]
    fn check(&mut self, function: &'static str, raw: Fmi2StatusRaw) -> Result<Fmi2Status> {
        match raw.known() {
            Some(status @ (Fmi2Status::Ok | Fmi2Status::Warning)) => Ok(status),
            _ => self.check_other(function, raw),
        }
    }

    /// [`Instance::check`] for a status other than `fmi2OK` and `fmi2Warning`, off the hot
    /// path.
    #[cold]
    #[inline(never)]
    fn check_other(&mut self, function: &'static str, raw: Fmi2StatusRaw) -> Result<Fmi2Status> {
        match raw.known() {
            Some(status @ (Fmi2Status::Ok | Fmi2Status::Warning)) => Ok(status),
            Some(Fmi2Status::Discard) if function == "fmi2DoStep" => Ok(Fmi2Status::Discard),
            status => {
                if matches!(status, Some(Fmi2Status::Fatal) | None) {
                    self.fatal = true;
                }
                let recent: Vec<LogRecord> = self
                    .log
                    .snapshot()
                    .into_iter()
                    .rev()
                    .take(5)
                    .rev()
                    .collect();
                Err(Error::FmiCall {
                    instance: self.name.clone(),
                    function,
                    status: raw.name(),
                    log: format_log(&recent)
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
                status: "not called: the instance returned fmi2Fatal earlier".into(),
                log: String::new(),
            });
        }
        Ok(())
    }

    /// `fmi2SetDebugLogging` for the given categories (empty: all).
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<()> {
        self.usable("fmi2SetDebugLogging")?;
        let owned: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c).map_err(|_| Error::Usage("category contains NUL".into())))
            .collect::<Result<_>>()?;
        let ptrs: Vec<Fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: ptrs holds ptrs.len() valid strings for the duration of the call.
        let s = unsafe {
            (self.loaded.api.set_debug_logging)(
                self.component,
                if on { FMI2_TRUE } else { FMI2_FALSE },
                ptrs.len(),
                ptrs.as_ptr(),
            )
        };
        self.check("fmi2SetDebugLogging", s).map(drop)
    }

    /// `fmi2SetupExperiment`.
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<()> {
        self.usable("fmi2SetupExperiment")?;
        // SAFETY: plain values.
        let s = unsafe {
            (self.loaded.api.setup_experiment)(
                self.component,
                tolerance.is_some() as c_int,
                tolerance.unwrap_or(0.0),
                start_time,
                stop_time.is_some() as c_int,
                stop_time.unwrap_or(0.0),
            )
        };
        self.check("fmi2SetupExperiment", s).map(drop)
    }

    fn component_call(&mut self, function: &'static str, f: ComponentFn) -> Result<()> {
        self.usable(function)?;
        // SAFETY: the component is live.
        let s = unsafe { f(self.component) };
        self.check(function, s).map(drop)
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Result<()> {
        self.component_call(
            "fmi2EnterInitializationMode",
            self.loaded.api.enter_initialization_mode,
        )
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&mut self) -> Result<()> {
        self.component_call(
            "fmi2ExitInitializationMode",
            self.loaded.api.exit_initialization_mode,
        )
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Result<()> {
        self.component_call("fmi2Terminate", self.loaded.api.terminate)
    }

    /// `fmi2Reset`.
    pub fn reset(&mut self) -> Result<()> {
        self.component_call("fmi2Reset", self.loaded.api.reset)
    }

    /// `fmi2CancelStep`.
    pub fn cancel_step(&mut self) -> Result<()> {
        self.component_call("fmi2CancelStep", self.loaded.api.cancel_step)
    }

    /// `fmi2DoStep`; on fmi2Discard it queries the terminated flag and last successful time.
    pub fn do_step(&mut self, t: f64, dt: f64, no_set_prior: bool) -> Result<StepStatus> {
        self.usable("fmi2DoStep")?;
        // SAFETY: plain values.
        let s = unsafe { (self.loaded.api.do_step)(self.component, t, dt, no_set_prior as c_int) };
        match self.check("fmi2DoStep", s)? {
            Fmi2Status::Discard => {
                let mut terminated: c_int = 0;
                // SAFETY: out-pointer to a live local.
                let st = unsafe {
                    (self.loaded.api.get_boolean_status)(
                        self.component,
                        FMI2_TERMINATED,
                        &mut terminated,
                    )
                };
                let terminated = st == Fmi2Status::Ok && terminated != 0;
                let mut last = 0.0;
                // SAFETY: out-pointer to a live local.
                let st = unsafe {
                    (self.loaded.api.get_real_status)(
                        self.component,
                        FMI2_LAST_SUCCESSFUL_TIME,
                        &mut last,
                    )
                };
                let last_successful_time = (st == Fmi2Status::Ok).then_some(last);
                Ok(StepStatus::Discarded {
                    terminated,
                    last_successful_time,
                })
            }
            _ => Ok(StepStatus::Completed),
        }
    }

    /// `fmi2GetReal`; `values.len()` must equal `vrs.len()`.
    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        check_len!("fmi2GetReal", vrs, values);
        self.usable("fmi2GetReal")?;
        // SAFETY: both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.loaded.api.get_real)(self.component, vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
        };
        self.check("fmi2GetReal", s).map(drop)
    }

    /// `fmi2SetReal`.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        check_len!("fmi2SetReal", vrs, values);
        self.usable("fmi2SetReal")?;
        // SAFETY: both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.loaded.api.set_real)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check("fmi2SetReal", s).map(drop)
    }

    /// `fmi2GetInteger`.
    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<()> {
        check_len!("fmi2GetInteger", vrs, values);
        self.usable("fmi2GetInteger")?;
        // SAFETY: both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.loaded.api.get_integer)(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                values.as_mut_ptr(),
            )
        };
        self.check("fmi2GetInteger", s).map(drop)
    }

    /// `fmi2SetInteger`.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<()> {
        check_len!("fmi2SetInteger", vrs, values);
        self.usable("fmi2SetInteger")?;
        // SAFETY: both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.loaded.api.set_integer)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check("fmi2SetInteger", s).map(drop)
    }

    /// `fmi2GetBoolean`.
    pub fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<()> {
        check_len!("fmi2GetBoolean", vrs, values);
        self.usable("fmi2GetBoolean")?;
        self.scratch.clear();
        self.scratch.resize(vrs.len(), 0);
        // SAFETY: both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.loaded.api.get_boolean)(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                self.scratch.as_mut_ptr(),
            )
        };
        self.check("fmi2GetBoolean", s)?;
        for (v, &b) in values.iter_mut().zip(&self.scratch) {
            *v = b != 0;
        }
        Ok(())
    }

    /// `fmi2SetBoolean`.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        check_len!("fmi2SetBoolean", vrs, values);
        self.usable("fmi2SetBoolean")?;
        self.scratch.clear();
        self.scratch.extend(values.iter().map(|&b| b as c_int));
        // SAFETY: both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.loaded.api.set_boolean)(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                self.scratch.as_ptr(),
            )
        };
        self.check("fmi2SetBoolean", s).map(drop)
    }

    /// `fmi2GetString`; the strings are copied before any other call.
    pub fn get_string(&mut self, vrs: &[u32]) -> Result<Vec<String>> {
        self.usable("fmi2GetString")?;
        let mut ptrs: Vec<Fmi2String> = vec![std::ptr::null(); vrs.len()];
        // SAFETY: both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.loaded.api.get_string)(self.component, vrs.as_ptr(), vrs.len(), ptrs.as_mut_ptr())
        };
        self.check("fmi2GetString", s)?;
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

    /// `fmi2SetString`.
    pub fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<()> {
        check_len!("fmi2SetString", vrs, values);
        self.usable("fmi2SetString")?;
        let owned: Vec<CString> = values
            .iter()
            .map(|v| {
                CString::new(*v)
                    .map_err(|_| Error::Usage(format!("string value {v:?} contains NUL")))
            })
            .collect::<Result<_>>()?;
        let ptrs: Vec<Fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: both arrays hold vrs.len() elements, strings live until the call returns.
        let s = unsafe {
            (self.loaded.api.set_string)(self.component, vrs.as_ptr(), vrs.len(), ptrs.as_ptr())
        };
        self.check("fmi2SetString", s).map(drop)
    }

    fn owner_id(&self) -> usize {
        self.component as usize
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

    /// `fmi2GetFMUstate` into a new handle.
    pub fn get_state(&mut self) -> Result<FmuStateHandle> {
        self.usable("fmi2GetFMUstate")?;
        let mut state: Fmi2FmuState = std::ptr::null_mut();
        // SAFETY: out-pointer to a live local, NULL asks for a new state.
        let s = unsafe { (self.loaded.api.get_fmu_state)(self.component, &mut state) };
        self.check("fmi2GetFMUstate", s)?;
        self.push_state(state, "fmi2GetFMUstate")
    }

    fn push_state(
        &mut self,
        state: Fmi2FmuState,
        function: &'static str,
    ) -> Result<FmuStateHandle> {
        if state.is_null() {
            return Err(Error::FmiCall {
                instance: self.name.clone(),
                function,
                status: "fmi2OK but a NULL state".into(),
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

    /// `fmi2GetFMUstate` overwriting an existing handle (no allocation in the FMU).
    pub fn update_state(&mut self, handle: &FmuStateHandle) -> Result<()> {
        let slot = self.slot(handle)?;
        self.usable("fmi2GetFMUstate")?;
        let mut state = self.states[slot];
        // SAFETY: a non-NULL state of this component asks the FMU to update it in place.
        let s = unsafe { (self.loaded.api.get_fmu_state)(self.component, &mut state) };
        if !state.is_null() {
            self.states[slot] = state;
        }
        self.check("fmi2GetFMUstate", s).map(drop)
    }

    /// `fmi2SetFMUstate`.
    pub fn set_state(&mut self, handle: &FmuStateHandle) -> Result<()> {
        let slot = self.slot(handle)?;
        self.usable("fmi2SetFMUstate")?;
        // SAFETY: a live state of this component.
        let s = unsafe { (self.loaded.api.set_fmu_state)(self.component, self.states[slot]) };
        self.check("fmi2SetFMUstate", s).map(drop)
    }

    /// `fmi2FreeFMUstate`.
    pub fn free_state(&mut self, handle: FmuStateHandle) -> Result<()> {
        let slot = self.slot(&handle)?;
        let mut state = self.states[slot];
        self.states[slot] = std::ptr::null_mut();
        // SAFETY: a live state of this component, freed once (the slot is cleared first).
        let s = unsafe { (self.loaded.api.free_fmu_state)(self.component, &mut state) };
        self.check("fmi2FreeFMUstate", s).map(drop)
    }

    /// `fmi2SerializedFMUstateSize` + `fmi2SerializeFMUstate`.
    pub fn serialize_state(&mut self, handle: &FmuStateHandle) -> Result<Vec<u8>> {
        let slot = self.slot(handle)?;
        self.usable("fmi2SerializeFMUstate")?;
        let mut size = 0usize;
        // SAFETY: out-pointer to a live local.
        let s = unsafe {
            (self.loaded.api.serialized_fmu_state_size)(
                self.component,
                self.states[slot],
                &mut size,
            )
        };
        self.check("fmi2SerializedFMUstateSize", s)?;
        let mut bytes = vec![0u8; size];
        // SAFETY: the buffer holds `size` bytes as the FMU asked.
        let s = unsafe {
            (self.loaded.api.serialize_fmu_state)(
                self.component,
                self.states[slot],
                bytes.as_mut_ptr().cast(),
                size,
            )
        };
        self.check("fmi2SerializeFMUstate", s)?;
        Ok(bytes)
    }

    /// `fmi2DeSerializeFMUstate` into a new handle.
    pub fn deserialize_state(&mut self, bytes: &[u8]) -> Result<FmuStateHandle> {
        self.usable("fmi2DeSerializeFMUstate")?;
        let mut state: Fmi2FmuState = std::ptr::null_mut();
        // SAFETY: the buffer holds bytes.len() bytes; out-pointer to a live local.
        let s = unsafe {
            (self.loaded.api.de_serialize_fmu_state)(
                self.component,
                bytes.as_ptr().cast(),
                bytes.len(),
                &mut state,
            )
        };
        self.check("fmi2DeSerializeFMUstate", s)?;
        self.push_state(state, "fmi2DeSerializeFMUstate")
    }
}
