//! What the FMI 2.0 and FMI 3.0 C ABIs share: the instance behind a pointer and its check,
//! [`call`] (`catch_unwind` and the forwarding of the instance's log lines), C arrays and
//! strings, and the functions whose C signatures and meaning the two standards have in common
//! (freeing an instance, debug logging, leaving initialisation, terminate, reset and the six
//! FMU-state functions). [`crate::abi`] and [`crate::abi3`] add what each standard has of its
//! own; the exported C functions of both call straight into this module. The shared pointer
//! types carry their FMI 2.0 names: FMI 3.0's are the same `void *`.

use std::ffi::{CStr, CString, c_uint, c_void};

use crate::c_types::fmi2::{
    CallbackFunctions, Fmi2Component, Fmi2FmuState, Fmi2Status, Fmi2String,
};
use crate::c_types::fmi3::{Fmi3LogMessage, Fmi3ValueReference};
use crate::instance::{CallResult, Instance};
use crate::log::Level;
use crate::model::Model;
use crate::quiet_panic;
use crate::states::Handle;
use crate::status::{Func, Standard, Status};

/// The first word of an instance of model `M` and `standard`: an instance of another shoal FMU
/// loaded in the same process (whose `Slave` has another layout), or an FMI 2.0 instance
/// passed to an fmi3 function (or the other way round), is refused like any foreign pointer.
fn slave_magic<M: Model>(standard: Standard) -> u64 {
    let base: u64 = match standard {
        Standard::Fmi2 => 0x5348_4f41_4c46_4d55, // "SHOALFMU"
        Standard::Fmi3 => 0x5348_4f41_4c46_4d33, // "SHOALFM3"
    };
    crate::hash::fnv1a64(base, M::INFO.identifier.as_bytes())
}

/// Where an instance's log lines go: the callbacks of the standard it was instantiated through.
#[derive(Clone, Copy)]
pub(crate) enum Sink {
    /// `fmi2CallbackFunctions` (its logger is variadic and gets the instance name).
    Fmi2(CallbackFunctions),
    /// `fmi3InstantiateCoSimulation`'s `instanceEnvironment` and `logMessage` (NULL: nowhere).
    Fmi3 {
        environment: *mut c_void,
        log_message: Option<Fmi3LogMessage>,
    },
}

/// What `fmi2Component` and `fmi3Instance` point at.
#[repr(C)]
pub(crate) struct Slave<M: Model> {
    /// First, so a foreign or freed pointer can be recognised before anything else is read.
    magic: u64,
    sink: Sink,
    instance: Instance<M>,
}

impl<M: Model> Slave<M> {
    /// A new instance behind a pointer, to be freed by [`free_instance`].
    pub(crate) fn into_raw(sink: Sink, instance: Instance<M>) -> *mut c_void {
        let magic = slave_magic::<M>(instance.standard());
        Box::into_raw(Box::new(Slave {
            magic,
            sink,
            instance,
        }))
        .cast()
    }
}

pub(crate) fn c_text(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}

/// Sends one line to the importer's logger.
///
/// # Safety
/// The sink's logger, if set, must be a valid `fmi2CallbackLogger` or `fmi3LogMessageCallback`.
pub(crate) unsafe fn emit(sink: &Sink, name: &CStr, level: Level, message: &str) {
    let category = c_text(level.category());
    let text = c_text(message);
    let status = level.status() as c_uint;
    match sink {
        Sink::Fmi2(callbacks) => {
            if let Some(logger) = callbacks.logger {
                // SAFETY: the importer promised a valid logger; all strings live through the call.
                unsafe {
                    logger(
                        callbacks.component_environment,
                        name.as_ptr(),
                        status,
                        category.as_ptr(),
                        c"%s".as_ptr(),
                        text.as_ptr(),
                    )
                };
            }
        }
        Sink::Fmi3 {
            environment,
            log_message: Some(log),
        } => {
            // SAFETY: as above; FMI 3.0's callback is not variadic and has no instance name.
            unsafe { log(*environment, status, category.as_ptr(), text.as_ptr()) };
        }
        Sink::Fmi3 { .. } => {}
    }
}

/// The slave behind a component pointer, if it is one of ours and of `standard`.
///
/// # Safety
/// `c` must be NULL or a pointer returned by `instantiate::<M>` or
/// `abi3::instantiate_co_simulation::<M>` and not yet freed (freed ones are recognised as long
/// as the memory was not reused).
unsafe fn slave<'a, M: Model>(c: *mut c_void, standard: Standard) -> Option<&'a mut Slave<M>> {
    if c.is_null() {
        return None;
    }
    // SAFETY: per the contract above, `c` points at a Slave<M>; magic is read first.
    let s = unsafe { &mut *c.cast::<Slave<M>>() };
    (s.magic == slave_magic::<M>(standard)).then_some(s)
}

/// Runs `f` on the instance behind `c` inside `catch_unwind`, then forwards its log lines.
/// The instance must be of `func`'s standard.
///
/// # Safety
/// As for [`slave`]: `c` NULL or an instance this binary handed out.
pub(crate) unsafe fn call<M: Model>(
    c: *mut c_void,
    func: Func,
    f: impl FnOnce(&mut Instance<M>) -> CallResult<Status>,
) -> Fmi2Status {
    // SAFETY: forwarded contract.
    let Some(s) = (unsafe { slave::<M>(c, func.standard()) }) else {
        // No instance, so no logger to tell: the status is all an importer gets.
        return Status::Error as Fmi2Status;
    };
    let status = match quiet_panic::catch(|| f(&mut s.instance)) {
        Ok(Ok(status) | Err(status)) => status,
        Err(panic) => s.instance.fatal(func, &panic.to_string()),
    };
    for (level, message) in s.instance.drain_log() {
        // SAFETY: callbacks were checked at instantiation.
        unsafe { emit(&s.sink, &s.instance.name, level, &message) };
    }
    status as Fmi2Status
}

/// A slice from a C array, or an error when it is NULL with a non-zero length.
///
/// # Safety
/// A non-NULL `p` must point at `n` valid elements.
pub(crate) unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: per contract.
        Some(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// # Safety
/// A non-NULL `p` must point at `n` writable elements.
pub(crate) unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: per contract.
        Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

pub(crate) fn null_argument<M: Model>(i: &mut Instance<M>, func: Func, what: &str) -> Status {
    i.fail(func, format!("{what} is NULL"))
}

/// # Safety
/// `s` must be NULL or a NUL-terminated string.
pub(crate) unsafe fn text<'a>(s: Fmi2String) -> Option<Result<&'a str, std::str::Utf8Error>> {
    // SAFETY: per contract.
    (!s.is_null()).then(|| unsafe { CStr::from_ptr(s) }.to_str())
}

/// `fmi2FreeInstance` and `fmi3FreeInstance`.
///
/// # Safety
/// As for [`slave`]: `c` NULL or an instance this binary handed out.
pub unsafe fn free_instance<M: Model>(c: Fmi2Component, standard: Standard) {
    // SAFETY: per contract.
    if let Some(s) = unsafe { slave::<M>(c, standard) } {
        s.magic = 0;
        // SAFETY: `c` came from Box::into_raw in `instantiate` and is freed once (magic cleared).
        let boxed = unsafe { Box::from_raw(c.cast::<Slave<M>>()) };
        let _ = quiet_panic::catch(move || drop(boxed));
    }
}

/// `fmi2SetDebugLogging`.
///
/// # Safety
/// `categories` NULL or `n` valid strings.
pub unsafe fn set_debug_logging<M: Model>(
    c: Fmi2Component,
    f: Func,
    on: bool,
    n: usize,
    categories: *const Fmi2String,
) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let Some(list) = slice(categories, n) else {
                return Err(null_argument(i, f, "categories"));
            };
            let mut names = Vec::with_capacity(n);
            for &p in list {
                match text(p) {
                    Some(Ok(s)) => names.push(s),
                    _ => return Err(i.fail(f, "a category is NULL or not UTF-8")),
                }
            }
            i.set_debug_logging(on, &names)
        })
    }
}

/// `fmi2ExitInitializationMode` and `fmi3ExitInitializationMode` (`f` names which).
///
/// # Safety
/// As for [`slave`]: `c` NULL or an instance this binary handed out.
pub unsafe fn exit_initialization_mode<M: Model>(c: Fmi2Component, f: Func) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe { call::<M>(c, f, Instance::exit_initialization_mode) }
}

/// `fmi2Terminate` and `fmi3Terminate`.
///
/// # Safety
/// As for [`slave`]: `c` NULL or an instance this binary handed out.
pub unsafe fn terminate<M: Model>(c: Fmi2Component, f: Func) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe { call::<M>(c, f, Instance::terminate) }
}

/// `fmi2Reset` and `fmi3Reset`.
///
/// # Safety
/// As for [`slave`]: `c` NULL or an instance this binary handed out.
pub unsafe fn reset<M: Model>(c: Fmi2Component, f: Func) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe { call::<M>(c, f, Instance::reset) }
}

/// What the standard of `f` calls the FMU-state argument.
fn state_arg(f: Func) -> &'static str {
    match f.standard() {
        Standard::Fmi2 => "FMUstate",
        Standard::Fmi3 => "FMUState",
    }
}

/// The handle of a state pointer (its address: looked up, never dereferenced).
fn handle(p: Fmi2FmuState) -> Handle {
    p as Handle
}

/// `fmi2GetFMUstate`: a new state, or the given one overwritten.
///
/// # Safety
/// `state` NULL or a valid pointer.
pub unsafe fn get_fmu_state<M: Model>(
    c: Fmi2Component,
    f: Func,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            if state.is_null() {
                return Err(null_argument(i, f, state_arg(f)));
            }
            let into = (!(*state).is_null()).then(|| handle(*state));
            let h = i.get_state(into)?;
            *state = h as Fmi2FmuState;
            Ok(Status::Ok)
        })
    }
}

/// # Safety
/// As for [`slave`]: `c` NULL or an instance this binary handed out; `state` is any value (only looked up).
pub unsafe fn set_fmu_state<M: Model>(
    c: Fmi2Component,
    f: Func,
    state: Fmi2FmuState,
) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            if state.is_null() {
                return Err(null_argument(i, f, state_arg(f)));
            }
            i.set_state(handle(state))
        })
    }
}

/// # Safety
/// `state` NULL or a valid pointer; `*state` is any value (only looked up).
pub unsafe fn free_fmu_state<M: Model>(
    c: Fmi2Component,
    f: Func,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            i.enter(f)?;
            if state.is_null() {
                return Err(null_argument(i, f, state_arg(f)));
            }
            if (*state).is_null() {
                return Ok(Status::Ok);
            }
            let status = i.free_state(handle(*state))?;
            *state = std::ptr::null_mut();
            Ok(status)
        })
    }
}

/// # Safety
/// `state` is any value (only looked up); `size` NULL or writable.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: Fmi2Component,
    f: Func,
    state: Fmi2FmuState,
    size: *mut usize,
) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            i.enter(f)?;
            if state.is_null() || size.is_null() {
                return Err(null_argument(i, f, &format!("{} or size", state_arg(f))));
            }
            let bytes = i.serialize_state(f, handle(state))?;
            *size = bytes.len();
            Ok(Status::Ok)
        })
    }
}

/// # Safety
/// `state` is any value (only looked up); `out` NULL or `size` writable bytes.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: Fmi2Component,
    f: Func,
    state: Fmi2FmuState,
    out: *mut u8,
    size: usize,
) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            i.enter(f)?;
            if state.is_null() {
                return Err(null_argument(i, f, state_arg(f)));
            }
            let bytes = i.serialize_state(f, handle(state))?;
            if bytes.len() > size {
                return Err(i.fail(
                    f,
                    format!(
                        "the buffer has {size} bytes, the state needs {}",
                        bytes.len()
                    ),
                ));
            }
            let Some(dst) = slice_mut(out, bytes.len()) else {
                return Err(null_argument(i, f, "serializedState"));
            };
            dst.copy_from_slice(&bytes);
            Ok(Status::Ok)
        })
    }
}

/// # Safety
/// `bytes` NULL or `size` readable bytes; `state` NULL or writable (`*state` is any value: it
/// is output only, unless it is one of this instance's states, which is then overwritten).
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: Fmi2Component,
    f: Func,
    bytes: *const u8,
    size: usize,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let (Some(buf), false) = (slice(bytes, size), state.is_null()) else {
                return Err(null_argument(
                    i,
                    f,
                    &format!("serializedState or {}", state_arg(f)),
                ));
            };
            let h = i.deserialize_state(buf, handle(*state))?;
            *state = h as Fmi2FmuState;
            Ok(Status::Ok)
        })
    }
}

/// The value references of an FMI 3.0 getter or setter (here beside [`call`], which runs the
/// function they serve, so that an array passes through one room), after the checks that come before
/// anything is allocated or a value read: the state, bounded counts, NULL arrays.
///
/// # Safety
/// A non-NULL `vr` must point at `nvr` valid elements.
pub(crate) unsafe fn references<'a, M: Model, T>(
    i: &mut Instance<M>,
    f: Func,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *const T,
    n_values: usize,
) -> CallResult<&'a [Fmi3ValueReference]> {
    i.check_count_of(f, "nValueReferences", nvr)?;
    i.check_count_of(f, "nValues", n_values)?;
    // SAFETY: per contract; nvr is bounded now, so the slice fits the address space.
    let (Some(vrs), false) = (unsafe { slice(vr, nvr) }, n_values > 0 && values.is_null()) else {
        return Err(null_argument(
            i,
            f,
            "valueReferences or values (with nValueReferences or nValues > 0)",
        ));
    };
    Ok(vrs)
}

pub(crate) fn null_values<M: Model>(i: &mut Instance<M>, f: Func) -> Status {
    null_argument(i, f, "values (with nValues > 0)")
}
