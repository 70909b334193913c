//! The short run of `shoal check`, through rust-fmi like the master: load the binary,
//! instantiate, set up, initialise, 10 steps, read the Real outputs, terminate, free.

use std::path::PathBuf;
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::fmi2::{Fmi2Error, Fmi2Res};
use fmi::traits::FmiImport;
use fmu_core::host::StringFunction;
use model_description::section::{
    FMI2_DISTRIBUTION, FMI2_DO_STEP, FMI2_INSTANTIATE, FMI2_SCHEMA, FMI2_STATUS,
    FMI2_TYPES_PLATFORM, FMI2_VERSION,
};
use model_description::{Causality, ModelDescription, VariableKind};

use super::Report;
use super::progress::Progress;
use crate::archive::Unpacked;
use crate::{fatal, logs};

/// The step of the short run without a DefaultExperiment stepSize (s), for both standards.
pub const DEFAULT_STEP: f64 = 0.01;

/// The instance name, which is also the target of its log records (see [`logs`]).
pub const INSTANCE: &str = "check";

/// Runs the FMU on a worker thread; after `timeout` the check reports the call under way and
/// gives up on the thread, which ends with the process.
pub fn short_run(unpacked: Unpacked, md: &ModelDescription, timeout: Duration, r: &mut Report) {
    let md = md.clone();
    on_worker(unpacked, timeout, r, move |unpacked, at, r| {
        call_fmu(unpacked, &md, at, r)
    });
}

/// How often the check looks whether the FMU's code has begun to run, while rust-fmi reads
/// modelDescription.xml.
const POLL: Duration = Duration::from_millis(100);

/// Runs `work` (rust-fmi's reading of the description, then every call of the FMU's code,
/// either standard) on a worker thread that owns the unpacked folder. `work` names the call
/// under way in its [`Progress`] (first [`super::progress::READING`]), for the report of a panic in
/// the importer or of a call that has not returned `timeout` after the FMU's code began to
/// run; then the check gives up on the thread, which ends with the process.
pub fn on_worker(
    unpacked: Unpacked,
    timeout: Duration,
    r: &mut Report,
    work: impl FnOnce(Unpacked, &Progress, &mut Report) + Send + 'static,
) {
    let call = Arc::new(Progress::new());
    let (tx, rx) = mpsc::channel();
    // The worker owns the unpacked folder (rust-fmi's import keeps it) and removes it when it
    // ends; for a worker that never ends, this thread removes it (the mapped code stays valid
    // after unlinking on Linux).
    let dir: PathBuf = unpacked.dir.path().to_owned();
    let at = Arc::clone(&call);
    std::thread::spawn(move || {
        let mut r = Report::default();
        let worked =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(unpacked, &at, &mut r)));
        if let Err(panic) = worked {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            r.problems
                .push(format!("the importer failed during {}: {what}", at.call()));
        }
        let _ = tx.send(r);
    });
    let finished = loop {
        let wait = match call.fmu_since() {
            Some(t0) => (t0 + timeout).saturating_duration_since(Instant::now()),
            None => POLL,
        };
        match rx.recv_timeout(wait) {
            Ok(fmu_report) => break Some(fmu_report),
            Err(mpsc::RecvTimeoutError::Timeout)
                if call.fmu_since().is_none_or(|t0| t0.elapsed() < timeout) => {}
            Err(_) => break None,
        }
    };
    match finished {
        Some(fmu_report) => {
            r.notes.extend(fmu_report.notes);
            r.warnings.extend(fmu_report.warnings);
            r.problems.extend(fmu_report.problems);
        }
        None => {
            r.problems.push(format!(
                "{} did not return within {} s (--timeout) of the FMU's code: the check gave up \
                 on the FMU; the run so far: {}",
                call.call(),
                timeout.as_secs_f64(),
                call.cost()
            ));
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

/// The error and its causes, outermost first: the loader's own message (dlerror) is the
/// innermost one.
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let more = s.to_string();
        if !text.contains(&more) {
            text = format!("{text}: {more}");
        }
        source = s.source();
    }
    text
}

/// `name` is the FMU's call under way from now (see [`Progress`]).
pub fn enter(call: &Progress, name: String) {
    call.enter(name);
}

/// The FMU's own log lines at level Error, as problems (the others are chatter of a good run).
pub fn logged_errors(r: &mut Report) {
    for line in logs::last_lines(INSTANCE) {
        if logs::is_error(&line) {
            r.problems.push(format!("  FMU log: {line}"));
        }
    }
}

/// Everything that runs the FMU's code; `call` names the function under way, for the timeout
/// report.
fn call_fmu(unpacked: Unpacked, md: &ModelDescription, call: &Progress, r: &mut Report) {
    logs::install(false);
    logs::clear(INSTANCE);
    let import = match Fmi2Import::new(unpacked.dir, &unpacked.xml) {
        Ok(i) => i,
        // rust-fmi's reader is stricter than the schema (it refuses some attributes the
        // standard allows): what it refuses is the importer's limit, judged above by the rules.
        Err(e) => {
            r.warnings.push(format!(
                "warning: the short run was skipped: rust-fmi, shoal's importer, cannot read \
                 modelDescription.xml: {}; shoal simulate cannot load this FMU either \
                 ({FMI2_SCHEMA})",
                chain(&e)
            ));
            return;
        }
    };
    enter(call, "loading the binary and fmi2Instantiate".into());
    let so = md
        .co_simulation
        .as_ref()
        .map(|cs| format!("binaries/linux64/{}.so", cs.model_identifier))
        .unwrap_or_default();
    let mut inst = match import.instantiate_cs(INSTANCE, false, true) {
        Ok(i) => i,
        Err(fmi::Error::LibLoading { source }) => {
            r.problems.push(format!(
                "cannot load {so}: {} ({FMI2_DISTRIBUTION})",
                chain(&source)
            ));
            return;
        }
        Err(fmi::Error::Instantiation) => {
            r.problems.push(format!(
                "fmi2Instantiate returned NULL (no instance) ({FMI2_INSTANTIATE})"
            ));
            logged_errors(r);
            return;
        }
        Err(e) => {
            r.problems.push(format!("fmi2Instantiate: {}", chain(&e)));
            logged_errors(r);
            return;
        }
    };
    let id = md
        .co_simulation
        .as_ref()
        .map_or("", |cs| &cs.model_identifier);
    let f = StringFunction::Fmi2GetVersion;
    enter(call, f.name().into());
    if let Some(p) = unexpected_string(&import, id, f, "2.0").problem() {
        r.problems.push(format!("{p} ({FMI2_VERSION})"));
    }
    // "default" is what the standard recommends for binaries; another is a legal choice, but
    // NULL is no string at all.
    let f = StringFunction::Fmi2GetTypesPlatform;
    enter(call, f.name().into());
    match unexpected_string(&import, id, f, "default") {
        Returned::Expected => {}
        Returned::Other { name, got, .. } => r.warnings.push(format!(
            "warning: {name} returned {got:?}, not the recommended \"default\" \
             ({FMI2_TYPES_PLATFORM})"
        )),
        other => r.problems.extend(
            other
                .problem()
                .map(|p| format!("{p} ({FMI2_TYPES_PLATFORM})")),
        ),
    }
    if run(&mut inst, md, call, r) {
        fatal::abandon(inst);
    } else {
        enter(call, "fmi2FreeInstance".into());
        drop(inst);
    }
    logged_errors(r);
}

/// The calls of a short run in order, with their outcomes, up to the first fatal status: after
/// it, no call is made ([`fatal`]), for either standard.
pub struct Calls<T, E> {
    /// The calls made: the function's name and what it returned.
    pub made: Vec<(&'static str, Result<T, E>)>,
    /// The call that returned the fatal status.
    pub fatal: Option<&'static str>,
    is_fatal: fn(&E) -> bool,
}

impl<T, E> Calls<T, E> {
    /// No call yet; `is_fatal` tells fmi2Fatal (fmi3Fatal) from the other errors.
    pub fn new(is_fatal: fn(&E) -> bool) -> Self {
        Calls {
            made: Vec::new(),
            fatal: None,
            is_fatal,
        }
    }

    /// Makes the call `name` unless one before returned a fatal status.
    pub fn call(&mut self, name: &'static str, f: impl FnOnce() -> Result<T, E>) {
        if self.fatal.is_some() {
            return;
        }
        let outcome = f();
        if outcome.as_ref().is_err_and(self.is_fatal) {
            self.fatal = Some(name);
        }
        self.made.push((name, outcome));
    }

    /// Whether `name` was called and did not return an error.
    pub fn succeeded(&self, name: &str) -> bool {
        self.made.iter().any(|(n, o)| *n == name && o.is_ok())
    }

    /// The problem that says the run stopped at a fatal status, if it did.
    pub fn stopped(&self, status: &str, free: &str) -> Option<String> {
        self.fatal.map(|call| {
            format!(
                "after {call}'s {status} the check called nothing more, not even {free}: the \
                 standard allows no call of an FMU after a fatal status"
            )
        })
    }
}

/// What one of the FMU's string functions returned, against what was expected.
pub enum Returned {
    /// The expected string.
    Expected,
    /// Another string.
    Other {
        /// The function.
        name: &'static str,
        /// What it returned.
        got: String,
        /// What it should have returned.
        expected: String,
    },
    /// NULL (which rust-fmi would read as a C string, a crash).
    Null {
        /// The function.
        name: &'static str,
        /// What it should have returned.
        expected: String,
    },
    /// No function to call: why.
    Uncallable(String),
}

impl Returned {
    /// The problem to report, if any; `Other` as a string that is not the expected one.
    pub fn problem(&self) -> Option<String> {
        match self {
            Returned::Expected => None,
            Returned::Other {
                name,
                got,
                expected,
            } => Some(format!("{name} returned {got:?}, expected {expected:?}")),
            Returned::Null { name, expected } => Some(format!(
                "{name} returned NULL, expected {expected:?} (a C string)"
            )),
            Returned::Uncallable(why) => Some(why.clone()),
        }
    }
}

/// What the FMU's `f` returns, against `expected`. The call is fmu-core's
/// ([`fmu_core::host`]), on the library rust-fmi loaded for `import`.
pub fn unexpected_string(
    import: &impl FmiImport,
    model_identifier: &str,
    f: StringFunction,
    expected: &str,
) -> Returned {
    let name = f.name();
    let lib = match import.shared_lib_path(model_identifier) {
        Ok(rel) => import.archive_path().join(rel),
        Err(e) => return Returned::Uncallable(format!("cannot call {name}: {e}")),
    };
    match fmu_core::host::string_function(&lib, f) {
        Ok(Some(s)) if s == expected => Returned::Expected,
        Ok(Some(got)) => Returned::Other {
            name,
            got,
            expected: expected.to_owned(),
        },
        Ok(None) => Returned::Null {
            name,
            expected: expected.to_owned(),
        },
        Err(e) => Returned::Uncallable(format!("cannot call {name}: {e}")),
    }
}

fn status_name(e: &Fmi2Error) -> String {
    match e {
        Fmi2Error::Discard => "fmi2Discard".into(),
        Fmi2Error::Error => "fmi2Error".into(),
        Fmi2Error::Fatal => "fmi2Fatal".into(),
        other => other.to_string(),
    }
}

/// Set up, initialise, 10 steps, read the Real outputs (all finite), terminate; whether a call
/// returned fmi2Fatal (then the run stopped there).
fn run(inst: &mut InstanceCS, md: &ModelDescription, call: &Progress, r: &mut Report) -> bool {
    let de = md.default_experiment.clone().unwrap_or_default();
    let start = de.start_time.unwrap_or(0.0);
    let h = de.step_size.unwrap_or(DEFAULT_STEP);
    let outputs: Vec<u32> = md
        .model_variables
        .variables
        .iter()
        .filter(|v| v.causality() == Causality::Output && matches!(v.kind, VariableKind::Real(_)))
        .map(|v| v.value_reference)
        .collect();
    enter(
        call,
        "fmi2SetupExperiment / fmi2EnterInitializationMode / fmi2ExitInitializationMode".into(),
    );
    let mut t = start;
    let mut calls = Calls::new(|e| matches!(e, Fmi2Error::Fatal));
    calls.call("fmi2SetupExperiment", || {
        Common::setup_experiment(inst, None, start, None)
    });
    calls.call("fmi2EnterInitializationMode", || {
        Common::enter_initialization_mode(inst)
    });
    calls.call("fmi2ExitInitializationMode", || {
        Common::exit_initialization_mode(inst)
    });
    for i in 0..10 {
        enter(
            call,
            format!("fmi2DoStep (step {} of 10, t = {t} s, h = {h} s)", i + 1),
        );
        calls.call("fmi2DoStep", || CoSimulation::do_step(inst, t, h, true));
        t += h;
    }
    enter(call, "fmi2GetReal / fmi2Terminate".into());
    let mut values = vec![0.0; outputs.len()];
    calls.call("fmi2GetReal", || {
        Common::get_real(inst, &outputs, &mut values)
    });
    if !calls.succeeded("fmi2GetReal") {
        values.clear();
    }
    calls.call("fmi2Terminate", || Common::terminate(inst));
    let mut ok = true;
    for (name, outcome) in &calls.made {
        match outcome {
            Ok(Fmi2Res::OK | Fmi2Res::Warning) => {}
            Ok(Fmi2Res::Pending) => {
                ok = false;
                r.problems.push(format!(
                    "{name} returned fmi2Pending, which only an FMU with canRunAsynchronuously \
                     may ({FMI2_DO_STEP})"
                ));
            }
            Err(e) => {
                ok = false;
                r.problems.push(format!(
                    "{name} returned {} ({FMI2_STATUS})",
                    status_name(e)
                ));
            }
        }
    }
    r.problems
        .extend(calls.stopped("fmi2Fatal", "fmi2FreeInstance"));
    let bad: Vec<u32> = outputs
        .iter()
        .zip(&values)
        .filter(|(_, v)| !v.is_finite())
        .map(|(vr, _)| *vr)
        .collect();
    if !bad.is_empty() {
        r.warnings.push(format!(
            "warning: outputs with value references {bad:?} are not finite after 10 steps: no \
             rule forbids it, but a master passes them on to every input they feed \
             ({FMI2_TYPES_PLATFORM})"
        ));
    }
    if ok {
        r.notes.push(format!(
            "ran Instantiate, SetupExperiment, Enter/ExitInitializationMode, 10 DoSteps of {h} s, Terminate, FreeInstance; {} Real outputs finite",
            outputs.len()
        ));
    }
    calls.fatal.is_some()
}
