//! Ctrl-C (SIGINT) for the whole `shoal` command, from its first line on: the one place of the
//! library that keeps process-wide state and exits the process, because a signal handler has
//! no other way to reach the work. The master itself only polls the [`StopToken`] it is given.
//!
//! * The first SIGINT stops the process's [`token`], which every run of the command is given:
//!   the master stops at its next communication point, an export before its next file. Nothing
//!   ever clears the request, so a SIGINT while the FMUs are still being opened is not lost.
//! * A second SIGINT gives up on what does not return (an FMU call that hangs): it runs the
//!   give-up action the run registered (flush the results, write the summary, remove the
//!   unpacked FMUs), prints why and exits with status 1. Without a registered action it exits
//!   at once (an export cleans up at its next check after the first SIGINT).
//! * The token records which FMU call each instance is in ([`crate::stop::Busy`]), so the
//!   give-up message can name the call that hung.
//! * Work done after the run (the summary's analysis, the plots, flock.gif, an SSP archive)
//!   stops at a SIGINT that arrives while it runs ([`signals`] marks when it began); a file it
//!   writes under a temporary name is a [`Partial`], which a second SIGINT removes before the
//!   process exits, so nothing half-written is left either way.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard, OnceLock};

use crate::stop::StopToken;

static SIGNALS: AtomicUsize = AtomicUsize::new(0);

/// The action of a second SIGINT; it must not return (it ends the process).
type GiveUp = Box<dyn FnOnce(String) + Send>;

static GIVE_UP: Mutex<Option<GiveUp>> = Mutex::new(None);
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
    let hung = token().hung_calls();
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

/// The command's stop token: what the first Ctrl-C stops, and what the command gives every
/// run it starts.
pub fn token() -> &'static StopToken {
    static TOKEN: OnceLock<StopToken> = OnceLock::new();
    TOKEN.get_or_init(StopToken::new)
}

/// Asks the running work to stop at its next safe point (what the first Ctrl-C does).
pub fn request_stop() {
    token().stop();
}

/// Whether a stop was asked for.
pub fn stop_requested() -> bool {
    token().is_stopped()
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
