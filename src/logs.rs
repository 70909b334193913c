//! Capture of the FMUs' log lines.
//!
//! rust-fmi hands every `fmi2CallbackLogger` call to the `log` crate, with the instance name as
//! the record's target and the FMI status mapped to a level. The master installs this logger
//! once per process and keeps the last lines of each instance, so that a failure report can
//! quote what the FMU said just before it failed.
//!
//! rust-fmi's FMI 3.0 logger (`fmi3LogMessageCallback`) passes a NULL instance environment and
//! makes the record's target the log *category*, so the instance is lost there. The master
//! makes every FMI 3.0 call inside [`within`], which names the instance for the calling
//! thread; an FMU logs from inside the call it is in (fmu-core's runtime sends its queued
//! lines before the call returns), so the record belongs to that instance.
//!
//! rust-fmi's FMI 2.0 callback read the instance name and the category with `CStr::from_ptr`
//! (pythonfmu passes a NULL category when the model raises: a SIGSEGV) and panicked on a
//! status outside fmi2Status. shoal's link replaces it with fmu-core's NULL-safe one
//! (`fmu_core::host`, which says how), whose records look as rust-fmi's did: the instance name
//! as the target, module path `logger`, fmi2Discard as a warning.
//!
//! What the master cannot guard: rust-fmi's FMI 3.0 callback has the same two traps, and it is
//! a private function whose address `InstanceCS::new` passes itself, with no symbol the linker
//! could redirect; shoal's FMUs never pass a NULL or a bad status (fmu-core's runtime).

use std::cell::Cell;

use std::collections::{HashMap, VecDeque};
use std::sync::{Mutex, OnceLock};

/// Lines kept per instance.
const KEEP: usize = 20;

struct Capture {
    lines: Mutex<HashMap<String, VecDeque<String>>>,
    /// Echo FMU messages of level `Warn` and above on stderr (the CLI wants them; tests do not).
    echo: std::sync::atomic::AtomicBool,
}

static CAPTURE: OnceLock<&'static Capture> = OnceLock::new();

/// The `module_path` rust-fmi's FMI 3.0 logger gives its records (fmi-0.8.0/src/fmi3/logger.rs).
const FMI3_LOGGER: &str = "fmu";

/// Instance names by [`Caller`] number: looked up only when an FMI 3.0 record arrives, so that
/// marking the caller around every call is a plain store.
static CALLERS: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

thread_local! {
    /// The FMI 3.0 instance whose call this thread is in (`usize::MAX`: none).
    static CALLER: Cell<usize> = const { Cell::new(usize::MAX) };
}

/// An instance name's number for [`within`] (one per distinct name in the process).
#[derive(Debug, Clone, Copy)]
pub struct Caller(usize);

impl Caller {
    /// The number of `instance`.
    pub fn of(instance: &str) -> Caller {
        let mut names = CALLERS.lock().unwrap_or_else(|p| p.into_inner());
        Caller(match names.iter().position(|n| n == instance) {
            Some(i) => i,
            None => {
                names.push(instance.to_owned());
                names.len() - 1
            }
        })
    }
}

/// Runs `f` (an FMI 3.0 call) with its log records filed under `caller`.
pub fn within<T>(caller: Caller, f: impl FnOnce() -> T) -> T {
    let before = CALLER.with(|c| c.replace(caller.0));
    let r = f();
    CALLER.with(|c| c.set(before));
    r
}

/// The instance a record belongs to: its target for FMI 2.0 (rust-fmi puts the instance name
/// there), the current [`within`] caller for FMI 3.0.
fn owner(record: &log::Record) -> String {
    if record.module_path() == Some(FMI3_LOGGER) {
        let id = CALLER.with(Cell::get);
        let names = CALLERS.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(name) = names.get(id) {
            return name.clone();
        }
    }
    record.target().to_owned()
}

impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }

    fn log(&self, record: &log::Record) {
        let line = format!("[{}] {}", record.level(), record.args());
        let owner = owner(record);
        // (is_error below reads this format.)
        if record.level() <= log::Level::Warn
            && self.echo.load(std::sync::atomic::Ordering::Relaxed)
        {
            // Never `eprintln!`: this runs inside the FMU's logger callback, where a panic
            // (stderr full or a closed pipe) aborts the process and loses the results.
            crate::interrupt::say_err(&format!("{owner}: {line}"));
        }
        let mut map = self.lines.lock().unwrap_or_else(|p| p.into_inner());
        let q = map.entry(owner).or_default();
        if q.len() == KEEP {
            q.pop_front();
        }
        q.push_back(line);
    }

    fn flush(&self) {}
}

fn capture() -> &'static Capture {
    CAPTURE.get_or_init(|| {
        let c: &'static Capture = Box::leak(Box::new(Capture {
            lines: Mutex::new(HashMap::new()),
            echo: std::sync::atomic::AtomicBool::new(false),
        }));
        // Another logger may already be installed (by an embedding program); then FMU lines go
        // there and failure reports say that no lines were captured.
        if log::set_logger(c).is_ok() {
            log::set_max_level(log::LevelFilter::Trace);
        }
        c
    })
}

/// Installs the capture (idempotent); `echo` prints FMU warnings and errors on stderr.
pub fn install(echo: bool) {
    capture()
        .echo
        .store(echo, std::sync::atomic::Ordering::Relaxed);
}

/// Forgets what an instance of this name logged before (a new run reuses names).
pub fn clear(instance: &str) {
    let mut map = capture().lines.lock().unwrap_or_else(|p| p.into_inner());
    map.remove(instance);
}

/// Whether a line of [`last_lines`] was logged at level Error (fmi2Error or fmi2Fatal).
pub fn is_error(line: &str) -> bool {
    line.starts_with(&format!("[{}]", log::Level::Error))
}

/// The last lines an instance logged, oldest first.
pub fn last_lines(instance: &str) -> Vec<String> {
    let map = capture().lines.lock().unwrap_or_else(|p| p.into_inner());
    map.get(instance)
        .map(|q| q.iter().cloned().collect())
        .unwrap_or_default()
}
