//! After fmi2Fatal or fmi3Fatal, nothing more: such a status says that the computations of
//! every instance of the FMU are beyond repair, and the standard allows no further call of any
//! of its functions for any of them (FMI 2.0 §2.1.3, and fmi3Fatal in FMI 3.0 alike), not even
//! the one that frees an instance.
//!
//! pythonfmu shows why: after a model raised in `do_step` (fmi2Fatal), its fmi2FreeInstance
//! crashes an importer that is not Python (measured: a C host calling fmi2FreeInstance got
//! SIGSEGV, one that did not call it exited cleanly; fmpy survives it only because the
//! interpreter is its own). So the master and `shoal check` stop calling such an FMU and
//! abandon its instances instead of freeing them: their memory stays allocated and their
//! library loaded until the process ends, which is soon (the run has failed).

/// Why a call was not made, in the report of the call that would have followed.
pub const NOT_CALLED: &str = "not called: an instance of this FMU returned a fatal status, \
    after which the standard allows no call of any of its instances (not even the one that \
    frees it)";

/// Leaves an instance of an FMU that returned a fatal status: never freed, its library never
/// closed (rust-fmi's instances free themselves and close their library when dropped).
pub fn abandon<T>(instance: T) {
    std::mem::forget(instance);
}
