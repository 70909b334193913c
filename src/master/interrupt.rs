//! Ctrl-C (SIGINT) for the whole command, from its first line on.
//!
//! * The first SIGINT asks the work to stop at its next safe point: the master at the next
//!   communication point, an export before its next file. Nothing ever clears the request, so
//!   a SIGINT while the FMUs are still being opened is not lost.
//! * A second SIGINT gives up on what does not return (an FMU call that hangs): it runs the
//!   give-up action the run registered (flush the results, write the summary, remove the
//!   unpacked FMUs), prints why and exits with status 1. Without a registered action it exits
//!   at once (an export cleans up at its next check after the first SIGINT).
//! * [`Busy`] records which FMU call each instance is in, so the give-up message can name the
//!   call that hung.
//! * Work done after the run (the summary's analysis, the plots, flock.gif, an SSP archive)
//!   stops at a SIGINT that arrives while it runs ([`signals`] marks when it began); a file it
//!   writes under a temporary name is a [`Partial`], which a second SIGINT removes before the
//!   process exits, so nothing half-written is left either way.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

static STOP: AtomicBool = AtomicBool::new(false);
static SIGNALS: AtomicUsize = AtomicUsize::new(0);

/// The action of a second SIGINT; it must not return (it ends the process).
type GiveUp = Box<dyn FnOnce(String) + Send>;

static GIVE_UP: Mutex<Option<GiveUp>> = Mutex::new(None);
static BUSY: Mutex<Vec<Arc<Busy>>> = Mutex::new(Vec::new());
static PARTIAL: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Writes a line to stderr; a stderr that is full or closed is not a reason to stop.
pub fn say_err(line: &str) {
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// Installs the SIGINT handler (once per process); call it first thing.
pub fn install() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // Without the handler (another one exists) Ctrl-C kills the process as usual; the
        // results are on disk up to the last flush (at least once a simulated second).
        let _ = ctrlc::set_handler(on_sigint);
    });
}

fn on_sigint() {
    if SIGNALS.fetch_add(1, Ordering::SeqCst) == 0 {
        request_stop();
        say_err(
            "shoal: interrupted; stopping at the next safe point (Ctrl-C again to give up waiting)",
        );
        return;
    }
    // Before the action, which does not return: the files being written are not complete.
    remove_partials();
    let hung = hung_calls();
    let why = if hung.is_empty() {
        "gave up after a second Ctrl-C".to_owned()
    } else {
        format!(
            "gave up after a second Ctrl-C: no return from {}",
            hung.join(", ")
        )
    };
    // Held while the action runs, so that the run's own ending (which takes the action away
    // first, see [`disarm`]) waits for the exit instead of writing the same files at once.
    let mut slot = lock(&GIVE_UP);
    if let Some(action) = slot.take() {
        action(why.clone());
    }
    say_err(&format!("shoal: {why}"));
    std::process::exit(1);
}

/// Asks the running work to stop at its next safe point (what the first Ctrl-C does).
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Whether a stop was asked for.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// The number of SIGINTs so far: work that begins after a run has ended (whose own SIGINT, if
/// any, is counted already) stops when the count grows past its mark.
pub fn signals() -> usize {
    SIGNALS.load(Ordering::SeqCst)
}

/// A file being written under a temporary name until it is complete. Its ordinary ways out
/// remove it themselves (a dropped `tempfile`); a second SIGINT, which ends the process at once,
/// removes every file registered here first. Dropping the record unregisters the file.
pub struct Partial(PathBuf);

impl Partial {
    /// Registers `path` until the record is dropped.
    pub fn new(path: &Path) -> Partial {
        lock(&PARTIAL).push(path.to_owned());
        Partial(path.to_owned())
    }
}

impl Drop for Partial {
    fn drop(&mut self) {
        let mut files = lock(&PARTIAL);
        if let Some(i) = files.iter().position(|p| *p == self.0) {
            files.swap_remove(i);
        }
    }
}

fn remove_partials() {
    for p in lock(&PARTIAL).drain(..) {
        let _ = std::fs::remove_file(p);
    }
}

/// Registers what a second SIGINT does before the process exits (replacing any earlier one).
/// The action gets the reason and must not return.
pub fn on_give_up(action: impl FnOnce(String) + Send + 'static) {
    *lock(&GIVE_UP) = Some(Box::new(action));
}

/// Takes the give-up action away: the run ends by itself from here on. If a second SIGINT is
/// already running it, this waits for the process to exit.
pub fn disarm() {
    lock(&GIVE_UP).take();
}

/// The FMI functions whose calls [`Busy`] records.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Call {
    /// fmi2Instantiate.
    Instantiate,
    /// fmi2SetupExperiment.
    SetupExperiment,
    /// fmi2SetReal.
    SetReal,
    /// fmi2SetInteger.
    SetInteger,
    /// fmi2SetBoolean.
    SetBoolean,
    /// fmi2SetString.
    SetString,
    /// fmi2EnterInitializationMode.
    EnterInitializationMode,
    /// fmi2GetReal.
    GetReal,
    /// fmi2GetInteger.
    GetInteger,
    /// fmi2ExitInitializationMode.
    ExitInitializationMode,
    /// fmi2DoStep.
    DoStep,
    /// fmi2Terminate.
    Terminate,
    /// fmi3SetInt64 (FMI 3.0 Enumerations; FMI 2.0 has none).
    SetInt64,
    /// fmi3GetInt64.
    GetInt64,
}

impl Call {
    const ALL: [Call; 14] = [
        Call::Instantiate,
        Call::SetupExperiment,
        Call::SetReal,
        Call::SetInteger,
        Call::SetBoolean,
        Call::SetString,
        Call::EnterInitializationMode,
        Call::GetReal,
        Call::GetInteger,
        Call::ExitInitializationMode,
        Call::DoStep,
        Call::Terminate,
        Call::SetInt64,
        Call::GetInt64,
    ];

    /// The FMI function's name, e.g. `fmi2DoStep`.
    pub fn name(self) -> &'static str {
        match self {
            Call::Instantiate => "fmi2Instantiate",
            Call::SetupExperiment => "fmi2SetupExperiment",
            Call::SetReal => "fmi2SetReal",
            Call::SetInteger => "fmi2SetInteger",
            Call::SetBoolean => "fmi2SetBoolean",
            Call::SetString => "fmi2SetString",
            Call::EnterInitializationMode => "fmi2EnterInitializationMode",
            Call::GetReal => "fmi2GetReal",
            Call::GetInteger => "fmi2GetInteger",
            Call::ExitInitializationMode => "fmi2ExitInitializationMode",
            Call::DoStep => "fmi2DoStep",
            Call::Terminate => "fmi2Terminate",
            Call::SetInt64 => "fmi2SetInteger",
            Call::GetInt64 => "fmi2GetInteger",
        }
    }

    /// The FMI 3.0 function's name, e.g. `fmi3DoStep` (the start time and stop time that FMI
    /// 2.0 sets up in fmi2SetupExperiment travel with fmi3EnterInitializationMode).
    pub fn name3(self) -> &'static str {
        match self {
            Call::Instantiate => "fmi3InstantiateCoSimulation",
            Call::SetupExperiment | Call::EnterInitializationMode => "fmi3EnterInitializationMode",
            Call::SetReal => "fmi3SetFloat64",
            Call::SetInteger => "fmi3SetInt32",
            Call::SetInt64 => "fmi3SetInt64",
            Call::SetBoolean => "fmi3SetBoolean",
            Call::SetString => "fmi3SetString",
            Call::GetReal => "fmi3GetFloat64",
            Call::GetInteger => "fmi3GetInt32",
            Call::GetInt64 => "fmi3GetInt64",
            Call::ExitInitializationMode => "fmi3ExitInitializationMode",
            Call::DoStep => "fmi3DoStep",
            Call::Terminate => "fmi3Terminate",
        }
    }

    /// The function's name in FMI 3.0 (`fmi3`) or 2.0.
    pub fn name_in(self, fmi3: bool) -> &'static str {
        if fmi3 { self.name3() } else { self.name() }
    }
}

/// The FMU call an instance is in, if any. Atomics, not a lock: it is written around every
/// FMI call, several per vehicle and step.
pub struct Busy {
    instance: String,
    /// An FMI 3.0 instance (its calls are named `fmi3...`).
    fmi3: bool,
    /// 0: no call; else 1 + the [`Call`].
    call: AtomicU8,
    /// The instance's time when the call started (f64 bits).
    time: AtomicU64,
}

impl Busy {
    /// A registered record for `instance`, listed until [`Busy::release`].
    pub fn register(instance: &str, fmi3: bool) -> Arc<Busy> {
        let b = Arc::new(Busy {
            instance: instance.to_owned(),
            fmi3,
            call: AtomicU8::new(0),
            time: AtomicU64::new(0),
        });
        lock(&BUSY).push(b.clone());
        b
    }

    /// Runs `f` as the call `call` at time `t` (s).
    pub fn during<T>(&self, call: Call, t: f64, f: impl FnOnce() -> T) -> T {
        self.time.store(t.to_bits(), Ordering::Relaxed);
        self.call.store(call as u8 + 1, Ordering::Release);
        let r = f();
        self.call.store(0, Ordering::Release);
        r
    }

    /// Marks the call as returned.
    pub fn release(this: &Arc<Busy>) {
        lock(&BUSY).retain(|b| !Arc::ptr_eq(b, this));
    }
}

/// "instance in function (from t = ... s)" for every call in progress.
pub fn hung_calls() -> Vec<String> {
    lock(&BUSY)
        .iter()
        .filter_map(|b| {
            let c = b.call.load(Ordering::Acquire).checked_sub(1)?;
            let t = f64::from_bits(b.time.load(Ordering::Relaxed));
            let f = Call::ALL.get(usize::from(c))?.name_in(b.fmi3);
            Some(format!("{} in {f} (from t = {t} s)", b.instance))
        })
        .collect()
}
