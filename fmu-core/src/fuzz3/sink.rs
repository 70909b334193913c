//! The importer's side of the fuzz: a `fmi3LogMessageCallback` that records what the FMU sends
//! and checks every argument, and a watchdog that turns a call which never returns into a
//! failure naming the call.

use std::ffi::{CStr, c_char, c_uint, c_void};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use crate::log::Level;
use crate::status::Fmi3Func;

/// One instance's log, behind the `instanceEnvironment` pointer the fuzz passes at instantiation.
#[derive(Default)]
pub struct Recorder {
    /// (status, category, message) of every line, cleared before each call.
    pub lines: Vec<(c_uint, String, String)>,
    /// What was wrong with a callback's arguments; the callback is `extern "C"` and must not
    /// panic, so the driver reports these after the call.
    pub faults: Vec<String>,
    /// Whether a call on this instance is under way: a line arriving at any other time (from
    /// another instance's call, or from no call at all) is a fault.
    pub in_call: bool,
}

impl Recorder {
    /// A new recorder, owned through the raw pointer (freed by [`Recorder::free`]).
    pub fn into_raw() -> *mut Recorder {
        Box::into_raw(Box::default())
    }

    /// Frees a recorder of [`Recorder::into_raw`].
    ///
    /// # Safety
    /// `r` came from `into_raw`, is freed once, and no FMU instance still logs to it.
    pub unsafe fn free(r: *mut Recorder) {
        // SAFETY: per contract.
        drop(unsafe { Box::from_raw(r) });
    }
}

/// The `fmi3LogMessageCallback` of every fuzzed instance: `environment` is its [`Recorder`].
///
/// # Safety
/// `environment` is a live `Recorder` that nothing else accesses during the call.
pub unsafe extern "C" fn record(
    environment: *mut c_void,
    status: c_uint,
    category: *const c_char,
    message: *const c_char,
) {
    if environment.is_null() {
        // The fuzz passes a NULL environment only without a callback: nothing to record into.
        return;
    }
    // SAFETY: per contract; the FMU hands back the pointer it was given.
    let r = unsafe { &mut *environment.cast::<Recorder>() };
    if !r.in_call {
        r.faults
            .push("logMessage was called for an instance outside a call on it".into());
    }
    // SAFETY: a non-NULL string must be NUL-terminated (checked as far as reading it goes).
    let read = |p: *const c_char| (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_str());
    let (category, message) = match (read(category), read(message)) {
        (Some(Ok(c)), Some(Ok(m))) => (c.to_owned(), m.to_owned()),
        (c, m) => {
            r.faults.push(format!(
                "logMessage got a NULL or non-UTF-8 category ({}) or message ({})",
                describe(&c),
                describe(&m)
            ));
            return;
        }
    };
    let levels = [Level::Info, Level::Warning, Level::Error, Level::Fatal];
    match levels.iter().find(|l| l.category() == category) {
        Some(l) if l.status() as c_uint == status => {}
        Some(l) => r.faults.push(format!(
            "logMessage got category {category} with status {status}, where that category's lines are status {} (message: {message})",
            l.status() as c_uint
        )),
        None => r.faults.push(format!(
            "logMessage got category {category:?}, which is none of the FMU's LogCategories (message: {message})"
        )),
    }
    if message.trim().is_empty() {
        r.faults.push(format!(
            "logMessage got an empty message (category {category})"
        ));
    }
    r.lines.push((status, category, message));
}

fn describe(s: &Option<Result<&str, std::str::Utf8Error>>) -> &'static str {
    match s {
        None => "NULL",
        Some(Err(_)) => "not UTF-8",
        Some(Ok(_)) => "valid",
    }
}

/// How long one FMU call may take before the fuzz calls it a hang. A release step takes
/// milliseconds; the fuzz's step sizes keep every model under its bound of 1e7 sub-steps per
/// step or make it refuse the step, so two minutes is a hang even in a debug build.
const HANG: Duration = Duration::from_secs(120);

/// The call under way: its index in [`Fmi3Func::ALL`] (`usize::MAX`: none), and since when
/// (milliseconds after [`epoch`]).
static CALL: AtomicUsize = AtomicUsize::new(usize::MAX);
static SINCE: AtomicU64 = AtomicU64::new(0);

fn epoch() -> Instant {
    static EPOCH: OnceLock<Instant> = OnceLock::new();
    *EPOCH.get_or_init(Instant::now)
}

fn millis() -> u64 {
    epoch().elapsed().as_millis() as u64
}

/// Marks the start of a call of `f` (and starts the watchdog thread on first use).
pub fn begin(f: Fmi3Func) {
    static WATCHDOG: OnceLock<()> = OnceLock::new();
    WATCHDOG.get_or_init(|| {
        epoch();
        std::thread::spawn(watch);
    });
    SINCE.store(millis(), Ordering::SeqCst);
    let index = Fmi3Func::ALL.iter().position(|&g| g == f).unwrap_or(0);
    CALL.store(index, Ordering::SeqCst);
}

/// Marks the end of the call under way.
pub fn end() {
    CALL.store(usize::MAX, Ordering::SeqCst);
}

/// Aborts the process, naming the call, when one has been under way for longer than [`HANG`]:
/// a hung call never returns to the test, which could then only time out without a word.
fn watch() {
    loop {
        std::thread::sleep(Duration::from_secs(1));
        let call = CALL.load(Ordering::SeqCst);
        let took = millis().saturating_sub(SINCE.load(Ordering::SeqCst));
        if call != usize::MAX && took > HANG.as_millis() as u64 {
            eprintln!(
                "fmu_core::fuzz3: {} has not returned after {} s: the FMU hangs",
                Fmi3Func::ALL[call].c_name(),
                took / 1000
            );
            std::process::abort();
        }
    }
}
