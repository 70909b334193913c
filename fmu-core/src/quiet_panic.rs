//! Runs model code so that a panic becomes a message for the FMU log and nothing else: no
//! message or backtrace on the importer's stderr, whatever `RUST_BACKTRACE` says.
//!
//! A panic hook is process-wide (per copy of std), so it is installed once, wrapping the hook
//! that was there before, and stays silent only on a thread that is inside [`catch`] at that
//! moment. Every other panic goes to the previous hook unchanged: a Rust host that links the
//! model crates directly keeps its own panic output, and an FMU binary (with its own std) keeps
//! the default output for panics outside FMU calls. A panic on a worker thread the model may
//! spawn is not inside `catch` on that thread and is reported as before. Hooks set later by the
//! host replace this one (the standard library keeps a single hook); then a panic in a call
//! still becomes fmi2Fatal, only the host's hook decides what reaches stderr.

use std::any::Any;
use std::cell::{Cell, RefCell};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Once;

thread_local! {
    /// Whether this thread is inside [`catch`].
    static INSIDE: Cell<bool> = const { Cell::new(false) };
    /// Where the last silenced panic happened (file:line), for the log line.
    static LOCATION: RefCell<Option<String>> = const { RefCell::new(None) };
}

fn install() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if INSIDE.try_with(Cell::get).unwrap_or(false) {
                let at = info
                    .location()
                    .map(|l| format!("{}:{}", l.file(), l.line()));
                let _ = LOCATION.try_with(|c| *c.borrow_mut() = at);
            } else {
                previous(info);
            }
        }));
    });
}

/// The panic message of a payload.
pub fn text(payload: &(dyn Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic payload".to_owned())
}

/// A panic [`catch`] caught: its message and where it happened.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}{}", at.as_ref().map(|at| format!(" (at {at})")).unwrap_or_default())]
pub struct Panic {
    /// The panic message.
    pub message: String,
    /// `file:line:column`, when the hook saw it.
    pub at: Option<String>,
}

/// Runs `f`; a panic is returned as its message (with where it happened), printed nowhere.
pub fn catch<R>(f: impl FnOnce() -> R) -> Result<R, Panic> {
    install();
    let outer = INSIDE.replace(true);
    let result = catch_unwind(AssertUnwindSafe(f));
    INSIDE.set(outer);
    result.map_err(|payload| Panic {
        message: text(payload.as_ref()),
        at: LOCATION.with(|c| c.borrow_mut().take()),
    })
}
