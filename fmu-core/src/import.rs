//! A minimal FMI 2.0 CS importer: enough for `shoal check` to load any FMU's shared library,
//! find its symbols and run it through a short simulation. (The co-simulation master uses the
//! `fmi` crate; this importer exists so that checking needs no libclang.)

use std::cell::RefCell;
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::Path;

use crate::abi::{
    CallbackFunctions, Fmi2Boolean, Fmi2Component, Fmi2ComponentEnvironment, Fmi2Status,
    Fmi2String, Fmi2Type, Fmi2ValueReference,
};
use crate::status::{Func, Status};

type Instantiate = unsafe extern "C" fn(
    Fmi2String,
    Fmi2Type,
    Fmi2String,
    Fmi2String,
    *const CallbackFunctions,
    Fmi2Boolean,
    Fmi2Boolean,
) -> Fmi2Component;
type FreeInstance = unsafe extern "C" fn(Fmi2Component);
type SetupExperiment =
    unsafe extern "C" fn(Fmi2Component, Fmi2Boolean, f64, f64, Fmi2Boolean, f64) -> Fmi2Status;
type Simple = unsafe extern "C" fn(Fmi2Component) -> Fmi2Status;
type GetReal =
    unsafe extern "C" fn(Fmi2Component, *const Fmi2ValueReference, usize, *mut f64) -> Fmi2Status;
type SetReal =
    unsafe extern "C" fn(Fmi2Component, *const Fmi2ValueReference, usize, *const f64) -> Fmi2Status;
type DoStep = unsafe extern "C" fn(Fmi2Component, f64, f64, Fmi2Boolean) -> Fmi2Status;
type GetString = unsafe extern "C" fn() -> Fmi2String;

/// One line an FMU logged.
#[derive(Debug, Clone, PartialEq)]
pub struct LogLine {
    pub status: i32,
    pub category: String,
    pub message: String,
}

/// An FMU's shared library, opened.
pub struct Library {
    lib: libloading::Library,
}

fn status_of(code: Fmi2Status) -> Result<Status, i32> {
    Ok(match code {
        0 => Status::Ok,
        1 => Status::Warning,
        2 => Status::Discard,
        3 => Status::Error,
        4 => Status::Fatal,
        5 => Status::Pending,
        other => return Err(other),
    })
}

impl Library {
    /// Opens the library (`dlopen`), naming the file in the error.
    pub fn open(path: &Path) -> Result<Self, String> {
        // SAFETY: loading runs the library's initialisers; an FMU's are expected to be benign,
        // which is the premise of loading any FMU.
        let lib = unsafe { libloading::Library::new(path) }
            .map_err(|e| format!("cannot load {}: {e}", path.display()))?;
        Ok(Library { lib })
    }

    fn has(&self, name: &str) -> bool {
        // SAFETY: only the symbol's presence is checked; it is not called.
        unsafe { self.lib.get::<*const c_void>(name.as_bytes()) }.is_ok()
    }

    /// The FMI 2.0 CS functions the library does not export.
    pub fn missing_symbols(&self) -> Vec<String> {
        Func::ALL
            .iter()
            .map(|f| f.c_name())
            .filter(|n| !self.has(n))
            .collect()
    }

    fn get<T: Copy>(&self, name: &str) -> Result<T, String> {
        // SAFETY: T is the FMI 2.0 signature of `name`; the FMU promises to implement it.
        unsafe { self.lib.get::<T>(name.as_bytes()) }
            .map(|s| *s)
            .map_err(|_| format!("symbol {name} is missing"))
    }

    /// `fmi2GetVersion` and `fmi2GetTypesPlatform`.
    pub fn version_and_platform(&self) -> Result<(String, String), String> {
        let read = |name: &str| -> Result<String, String> {
            let f: GetString = self.get(name)?;
            // SAFETY: the function takes no arguments and returns a static string or NULL.
            let p = unsafe { f() };
            if p.is_null() {
                return Err(format!("{name} returned NULL"));
            }
            // SAFETY: non-NULL, NUL-terminated per the standard.
            Ok(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
        };
        Ok((read("fmi2GetVersion")?, read("fmi2GetTypesPlatform")?))
    }

    /// `fmi2Instantiate` as Co-Simulation, collecting log lines.
    pub fn instantiate(
        &self,
        name: &str,
        guid: &str,
        resource_uri: Option<&str>,
    ) -> Result<Slave<'_>, (String, Vec<LogLine>)> {
        let log = Box::new(RefCell::new(Vec::new()));
        let callbacks = Box::new(CallbackFunctions {
            // SAFETY: see `logger`: a non-variadic definition is called as variadic.
            logger: Some(unsafe {
                std::mem::transmute::<
                    unsafe extern "C" fn(
                        Fmi2ComponentEnvironment,
                        Fmi2String,
                        Fmi2Status,
                        Fmi2String,
                        Fmi2String,
                        *const c_char,
                    ),
                    crate::abi::Logger,
                >(logger)
            }),
            allocate_memory: Some(allocate),
            free_memory: Some(free),
            step_finished: None,
            component_environment: (&*log as *const RefCell<Vec<LogLine>>).cast_mut().cast(),
        });
        let fail = |m: String, log: &RefCell<Vec<LogLine>>| (m, log.borrow().clone());
        let instantiate: Instantiate = self.get("fmi2Instantiate").map_err(|m| fail(m, &log))?;
        let cname = CString::new(name).map_err(|_| fail("name contains NUL".into(), &log))?;
        let cguid = CString::new(guid).map_err(|_| fail("GUID contains NUL".into(), &log))?;
        let curi = resource_uri
            .map(CString::new)
            .transpose()
            .map_err(|_| fail("URI contains NUL".into(), &log))?;
        // SAFETY: all pointers are valid for the call; callbacks and log outlive the slave.
        let c = unsafe {
            instantiate(
                cname.as_ptr(),
                1,
                cguid.as_ptr(),
                curi.as_ref().map_or(std::ptr::null(), |u| u.as_ptr()),
                &*callbacks,
                0,
                1,
            )
        };
        if c.is_null() {
            return Err(fail("fmi2Instantiate returned NULL".into(), &log));
        }
        Ok(Slave {
            lib: self,
            component: c,
            _callbacks: callbacks,
            log,
        })
    }
}

/// The importer's logger. FMI's logger is variadic; stable Rust cannot define one, so this is
/// defined with the format and exactly one string argument. On the x86-64 System V ABI a
/// variadic call passes these in the same registers, so a `"%s", message` call (what shoal's
/// FMUs and most others do) is read correctly; any other format is reported as the format text
/// itself, without reading the argument.
unsafe extern "C" fn logger(
    env: Fmi2ComponentEnvironment,
    _name: Fmi2String,
    status: Fmi2Status,
    category: Fmi2String,
    format: Fmi2String,
    arg: *const c_char,
) {
    if env.is_null() {
        return;
    }
    // SAFETY: env is the RefCell the importer registered; strings are NUL-terminated.
    unsafe {
        let text = |p: *const c_char| {
            if p.is_null() {
                String::new()
            } else {
                CStr::from_ptr(p).to_string_lossy().into_owned()
            }
        };
        let fmt = text(format);
        let message = if fmt == "%s" { text(arg) } else { fmt };
        let log = &*env.cast::<RefCell<Vec<LogLine>>>();
        log.borrow_mut().push(LogLine {
            status,
            category: text(category),
            message,
        });
    }
}

unsafe extern "C" fn allocate(n: usize, size: usize) -> *mut c_void {
    // SAFETY: calloc is the allocator FMI 2.0 specifies for this callback.
    unsafe { calloc(n, size) }
}

unsafe extern "C" fn free(p: *mut c_void) {
    // SAFETY: `p` came from `allocate`.
    unsafe { libc_free(p) }
}

unsafe extern "C" {
    fn calloc(n: usize, size: usize) -> *mut c_void;
    #[link_name = "free"]
    fn libc_free(p: *mut c_void);
}

/// One instance of an imported FMU; freed on drop.
pub struct Slave<'lib> {
    lib: &'lib Library,
    component: Fmi2Component,
    _callbacks: Box<CallbackFunctions>,
    log: Box<RefCell<Vec<LogLine>>>,
}

/// The outcome of a call: the status (or a number outside the enum) and the lines it logged.
pub type Outcome = Result<Status, i32>;

impl Slave<'_> {
    /// Log lines so far, removing them.
    pub fn take_log(&self) -> Vec<LogLine> {
        std::mem::take(&mut *self.log.borrow_mut())
    }

    fn simple(&self, name: &str) -> Result<Outcome, String> {
        let f: Simple = self.lib.get(name)?;
        // SAFETY: a live component.
        Ok(status_of(unsafe { f(self.component) }))
    }

    pub fn setup_experiment(&self, start: f64, stop: Option<f64>) -> Result<Outcome, String> {
        let f: SetupExperiment = self.lib.get("fmi2SetupExperiment")?;
        // SAFETY: a live component.
        Ok(status_of(unsafe {
            f(
                self.component,
                0,
                0.0,
                start,
                c_int::from(stop.is_some()),
                stop.unwrap_or(0.0),
            )
        }))
    }

    pub fn enter_initialization_mode(&self) -> Result<Outcome, String> {
        self.simple("fmi2EnterInitializationMode")
    }

    pub fn exit_initialization_mode(&self) -> Result<Outcome, String> {
        self.simple("fmi2ExitInitializationMode")
    }

    pub fn terminate(&self) -> Result<Outcome, String> {
        self.simple("fmi2Terminate")
    }

    pub fn do_step(&self, t: f64, h: f64) -> Result<Outcome, String> {
        let f: DoStep = self.lib.get("fmi2DoStep")?;
        // SAFETY: a live component.
        Ok(status_of(unsafe { f(self.component, t, h, 1) }))
    }

    pub fn get_real(&self, vrs: &[u32]) -> Result<(Outcome, Vec<f64>), String> {
        let f: GetReal = self.lib.get("fmi2GetReal")?;
        let mut out = vec![0.0; vrs.len()];
        // SAFETY: both arrays have vrs.len() elements.
        let s = unsafe { f(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        Ok((status_of(s), out))
    }

    pub fn set_real(&self, vrs: &[u32], values: &[f64]) -> Result<Outcome, String> {
        let f: SetReal = self.lib.get("fmi2SetReal")?;
        let n = vrs.len().min(values.len());
        // SAFETY: both arrays have at least n elements.
        Ok(status_of(unsafe {
            f(self.component, vrs.as_ptr(), n, values.as_ptr())
        }))
    }
}

impl Drop for Slave<'_> {
    fn drop(&mut self) {
        if let Ok(f) = self.lib.get::<FreeInstance>("fmi2FreeInstance") {
            // SAFETY: the component is live and freed once.
            unsafe { f(self.component) };
        }
    }
}
