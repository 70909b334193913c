//! The importer's side of the C ABI: the two things shoal's master and `shoal check` need of C
//! that rust-fmi 0.8 (their importer) does without a check, so that a foreign FMU's NULL crashed
//! the whole process. Built only with the `host` feature (shoal's `importer`), never into an
//! FMU binary; it loads nothing and imports nothing itself (that is rust-fmi's, in shoal).
//!
//! * **The FMI 2.0 logger.** rust-fmi gives every FMI 2.0 FMU a C logger that formats the
//!   message and hands it to a Rust function, `callback_log`, which reads the instance name and
//!   the category with `CStr::from_ptr`: a NULL category (pythonfmu passes one when the model
//!   raises) was a SIGSEGV inside the FMU's fmi2DoStep, and a status outside fmi2Status a panic
//!   that aborts. rust-fmi offers no way to give an FMU other callbacks, so shoal's link
//!   replaces that function: `-Wl,--wrap=callback_log` (shoal's build.rs) sends the C half's
//!   call to [`__wrap_callback_log`] here, which takes NULLs and any status and hands the line
//!   to the `log` crate as rust-fmi did (the instance name as the target). A NULL message never
//!   gets this far: the C half's `vsnprintf` measures it as -1 and drops the line.
//! * **The version strings.** rust-fmi reads `fmi2GetVersion`, `fmi2GetTypesPlatform` and
//!   `fmi3GetVersion` with `CStr::from_ptr` too; [`string_function`] calls them on the library
//!   rust-fmi has loaded and says NULL instead.
//!
//! rust-fmi's FMI 3.0 logger cannot be replaced this way: it is a private Rust function whose
//! address rust-fmi passes itself, with no symbol for the linker to redirect.

use std::ffi::{CStr, c_char, c_uint, c_void};
use std::path::Path;

/// The `log` record's `module_path` of an FMI 2.0 line, as rust-fmi's own logger sets it.
pub const FMI2_MODULE_PATH: &str = "logger";

/// The line an FMI 2.0 FMU logged, as a `log` record: the instance name as the target (as
/// rust-fmi's logger does), the level from the status (fmi2Discard as a warning, as rust-fmi
/// does for FMI 3.0), and a status that is no fmi2Status for a message said in the text.
fn fmi2_record(instance: &str, status: c_uint, message: &str) {
    let (level, note) = match status {
        0 => (log::Level::Info, String::new()),
        1 | 2 => (log::Level::Warn, String::new()),
        3 | 4 => (log::Level::Error, String::new()),
        other => (
            log::Level::Error,
            format!("(logged with status {other}, which is no fmi2Status of a message) "),
        ),
    };
    log::logger().log(
        &log::Record::builder()
            .args(format_args!("{note}{message}"))
            .level(level)
            .module_path(Some(FMI2_MODULE_PATH))
            .target(instance)
            .build(),
    );
}

/// A C string the FMU passed, NULL read as empty.
///
/// # Safety
/// `p` is NULL or points to a NUL-terminated string that lives for the call.
unsafe fn c_text<'a>(p: *const c_char) -> std::borrow::Cow<'a, str> {
    if p.is_null() {
        return "".into();
    }
    // SAFETY: not NULL, and NUL-terminated by the caller's contract.
    unsafe { CStr::from_ptr(p) }.to_string_lossy()
}

/// What rust-fmi's FMI 2.0 C logger calls, once it has formatted the message: installed in
/// place of rust-fmi's `callback_log` by the linker (see the module documentation).
///
/// # Safety
/// Called from C with each string NULL or NUL-terminated, as rust-fmi's C half passes them on
/// from the FMU.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn __wrap_callback_log(
    _component_environment: *mut c_void,
    instance_name: *const c_char,
    status: c_uint,
    _category: *const c_char,
    message: *const c_char,
) {
    // SAFETY: the strings come from the FMU through rust-fmi's C half, NULL or NUL-terminated.
    let (instance, message) = unsafe { (c_text(instance_name), c_text(message)) };
    // A panic must not leave a function called from C (it would abort the process).
    let _ = std::panic::catch_unwind(|| fmi2_record(&instance, status, &message));
}

/// A function of the FMI headers that takes nothing and returns a C string.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StringFunction {
    /// `const char* fmi2GetVersion(void)`.
    Fmi2GetVersion,
    /// `const char* fmi2GetTypesPlatform(void)`.
    Fmi2GetTypesPlatform,
    /// `const char* fmi3GetVersion(void)`.
    Fmi3GetVersion,
}

impl StringFunction {
    /// The function's name, as the library exports it.
    pub fn name(self) -> &'static str {
        match self {
            StringFunction::Fmi2GetVersion => "fmi2GetVersion",
            StringFunction::Fmi2GetTypesPlatform => "fmi2GetTypesPlatform",
            StringFunction::Fmi3GetVersion => "fmi3GetVersion",
        }
    }
}

/// Why [`string_function`] could not call a library's function.
#[derive(Debug, thiserror::Error)]
pub enum HostError {
    /// The library is not loaded in this process.
    #[error("{} is not loaded: {source}", library.display())]
    NotLoaded {
        /// The library's path.
        library: std::path::PathBuf,
        /// The loader's reason.
        source: libloading::Error,
    },
    /// The library exports no such function.
    #[error("{function}: {source}")]
    NoFunction {
        /// The function's name.
        function: &'static str,
        /// The loader's reason.
        source: libloading::Error,
    },
}

/// What `f` of the FMU library at `library` returns, copied (`None`: NULL; not UTF-8: lossy).
/// The library must be loaded already (by rust-fmi, with this very path): it is not loaded a
/// second time, so none of its initialisers runs again.
pub fn string_function(library: &Path, f: StringFunction) -> Result<Option<String>, HostError> {
    use libloading::os::unix::{Library, Symbol};
    // SAFETY: RTLD_NOLOAD only looks the loaded library up: no code of it runs.
    let lib = unsafe { Library::open(Some(library), libc::RTLD_LAZY | libc::RTLD_NOLOAD) }
        .map_err(|source| HostError::NotLoaded {
            library: library.to_owned(),
            source,
        })?;
    let name = format!("{}\0", f.name());
    // SAFETY: the FMI headers declare these functions `const char* f(void)`; an FMU that
    // exports the name with another type breaks the standard the whole import relies on.
    let func: Symbol<unsafe extern "C" fn() -> *const c_char> = unsafe { lib.get(name.as_bytes()) }
        .map_err(|source| HostError::NoFunction {
            function: f.name(),
            source,
        })?;
    // SAFETY: as above; what it returns is NULL or a string that lives with the library,
    // which `lib` keeps loaded until the copy is made.
    let text = unsafe {
        let p = func();
        (!p.is_null()).then(|| CStr::from_ptr(p).to_string_lossy().into_owned())
    };
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// The records this test binary's logger received: (target, level, text).
    static SEEN: Mutex<Vec<(String, log::Level, String)>> = Mutex::new(Vec::new());

    struct Keep;
    impl log::Log for Keep {
        fn enabled(&self, _: &log::Metadata) -> bool {
            true
        }
        fn log(&self, r: &log::Record) {
            assert_eq!(r.module_path(), Some(FMI2_MODULE_PATH));
            let line = (r.target().to_owned(), r.level(), r.args().to_string());
            SEEN.lock().unwrap().push(line);
        }
        fn flush(&self) {}
    }

    #[test]
    fn the_fmi2_logger_takes_nulls_and_any_status() {
        let _ = log::set_logger(&Keep);
        log::set_max_level(log::LevelFilter::Trace);
        let null = std::ptr::null();
        // SAFETY: C strings or NULL, as the contract says.
        unsafe {
            __wrap_callback_log(
                std::ptr::null_mut(),
                c"auv".as_ptr(),
                3,
                null,
                c"diverged".as_ptr(),
            );
            __wrap_callback_log(std::ptr::null_mut(), null, 2, c"cat".as_ptr(), null);
            __wrap_callback_log(
                std::ptr::null_mut(),
                c"b".as_ptr(),
                7,
                null,
                c"odd".as_ptr(),
            );
        }
        let seen = SEEN.lock().unwrap().clone();
        assert_eq!(
            seen,
            [
                ("auv".into(), log::Level::Error, "diverged".into()),
                (String::new(), log::Level::Warn, String::new()),
                (
                    "b".into(),
                    log::Level::Error,
                    "(logged with status 7, which is no fmi2Status of a message) odd".into()
                ),
            ]
        );
    }

    #[test]
    fn a_library_that_is_not_loaded_is_not_loaded_now() {
        let e = string_function(
            Path::new("/nonexistent/grid.so"),
            StringFunction::Fmi3GetVersion,
        )
        .unwrap_err();
        assert!(
            matches!(&e, HostError::NotLoaded { library, .. } if library == Path::new("/nonexistent/grid.so"))
        );
        assert!(
            e.to_string()
                .starts_with("/nonexistent/grid.so is not loaded"),
            "{e}"
        );
    }
}
