//! How the caller of [`crate::master::run`] stops a run and learns what it is doing: a
//! [`StopToken`], passed in [`crate::master::Options`]. The run polls it at every
//! communication point and ends there with [`crate::master::Status::Interrupted`]; while it
//! runs, the token knows which FMU call each instance is in ([`Busy`]), so that a caller who
//! gives up waiting (shoal's second Ctrl-C) can name the call that does not return. The master
//! itself keeps no process-wide state for this and never exits the process.

use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, Weak};

/// A request to stop, shared by every clone; cheap to poll.
#[derive(Clone, Default)]
pub struct StopToken(Arc<Inner>);

#[derive(Default)]
struct Inner {
    stop: AtomicBool,
    /// The instances of the runs this token was given to (dropped with their units).
    busy: Mutex<Vec<Weak<Busy>>>,
}

impl std::fmt::Debug for StopToken {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StopToken")
            .field("stopped", &self.is_stopped())
            .finish()
    }
}

impl StopToken {
    /// A token nobody has stopped yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks every run holding this token to stop at its next communication point. Nothing
    /// clears the request: a stop asked for while the FMUs are still being opened is not lost.
    pub fn stop(&self) {
        self.0.stop.store(true, Ordering::SeqCst);
    }

    /// Whether [`StopToken::stop`] was called.
    pub fn is_stopped(&self) -> bool {
        self.0.stop.load(Ordering::SeqCst)
    }

    /// "instance in function (from t = ... s)" for every FMU call in progress.
    pub fn hung_calls(&self) -> Vec<String> {
        self.busy()
            .iter()
            .filter_map(|b| b.upgrade()?.in_progress())
            .collect()
    }

    /// A record of the calls of `instance`, listed while the unit holding it lives.
    pub(crate) fn register(&self, instance: &str, fmi3: bool) -> Arc<Busy> {
        let b = Arc::new(Busy {
            instance: instance.to_owned(),
            fmi3,
            call: AtomicU8::new(0),
            time: AtomicU64::new(0),
        });
        let mut list = self.busy();
        list.retain(|w| w.strong_count() > 0);
        list.push(Arc::downgrade(&b));
        b
    }

    fn busy(&self) -> MutexGuard<'_, Vec<Weak<Busy>>> {
        self.0.busy.lock().unwrap_or_else(|p| p.into_inner())
    }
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
    /// "instance in function (from t = ... s)" while a call is in progress.
    fn in_progress(&self) -> Option<String> {
        let c = self.call.load(Ordering::Acquire).checked_sub(1)?;
        let t = f64::from_bits(self.time.load(Ordering::Relaxed));
        let f = Call::ALL.get(usize::from(c))?.name_in(self.fmi3);
        Some(format!("{} in {f} (from t = {t} s)", self.instance))
    }

    /// Runs `f` as the call `call` at time `t` (s).
    pub fn during<T>(&self, call: Call, t: f64, f: impl FnOnce() -> T) -> T {
        self.time.store(t.to_bits(), Ordering::Relaxed);
        self.call.store(call as u8 + 1, Ordering::Release);
        let r = f();
        self.call.store(0, Ordering::Release);
        r
    }
}
