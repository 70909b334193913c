//! The FMI 2.0 Co-Simulation C ABI over [`Instance`]: what FMI 2.0 has of its own
//! (instantiation from a resource URI, `fmi2SetupExperiment`, the scalar getters and setters,
//! `fmi2DoStep`, the status queries). Every pointer is checked, every call runs inside
//! `catch_unwind` through [`crate::ffi::call`], and queued log lines go out through the
//! importer's logger with `"%s"` as the format (so a `%` in a message is never interpreted).
//!
//! This module, [`crate::ffi`] (what both standards share) and [`crate::abi3`] (FMI 3.0) hold
//! all of shoal's `unsafe` code. The functions are generic over the model;
//! [`crate::export_fmu!`] instantiates them under the C names.

use std::ffi::{CStr, c_int};

pub use crate::c_types::fmi2::*;
use crate::ffi::{Sink, Slave, c_text, call, emit, null_argument, slice, slice_mut, text};
use crate::instance::{CallResult, Instance};
use crate::log::Level;
use crate::model::Model;
use crate::quiet_panic;
use crate::status::{Func, Status};
use crate::table::{self, Storage};

const FMI2_CO_SIMULATION: Fmi2Type = 1;

/// The value references of a getter or setter, after the checks that come before anything is
/// allocated or a value read: the state, `nvr`, NULL arrays, then every reference and its type.
///
/// # Safety
/// A non-NULL `vr` must point at `nvr` valid elements.
unsafe fn checked_references<'a, M: Model, T>(
    i: &mut Instance<M>,
    func: Func,
    storage: Storage,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const T,
) -> CallResult<&'a [Fmi2ValueReference]> {
    i.check_count(func, nvr)?;
    // SAFETY: per contract; nvr is bounded now, so the slice fits the address space.
    let (Some(vrs), false) = (unsafe { slice(vr, nvr) }, nvr > 0 && value.is_null()) else {
        return Err(null_argument(i, func, "vr or value (with nvr > 0)"));
    };
    i.check_references(func, storage, vrs)?;
    Ok(vrs)
}

/// `fmi2GetTypesPlatform`: the string of the headers this binary was built for.
pub fn types_platform() -> Fmi2String {
    c"default".as_ptr()
}

/// `fmi2GetVersion`: "2.0".
pub fn version() -> Fmi2String {
    c"2.0".as_ptr()
}

/// `fmi2Instantiate`.
///
/// # Safety
/// Strings NULL or NUL-terminated; `functions` NULL or a valid `fmi2CallbackFunctions`.
pub unsafe fn instantiate<M: Model>(
    name: Fmi2String,
    fmu_type: Fmi2Type,
    guid: Fmi2String,
    resource_location: Fmi2String,
    functions: *const CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    // SAFETY: non-NULL, and the importer passes a valid struct; copied so it need not outlive us.
    let callbacks = unsafe { *functions };
    let fail = |name: &CStr, message: String| {
        // SAFETY: the logger comes from the importer.
        unsafe {
            emit(
                &Sink::Fmi2(callbacks),
                name,
                Level::Error,
                &format!("fmi2Instantiate: {message}"),
            )
        };
        std::ptr::null_mut()
    };
    // SAFETY: per contract.
    let instance_name = match unsafe { text(name) } {
        Some(Ok(n)) => n.to_owned(),
        Some(Err(_)) => return fail(c"?", "instanceName is not UTF-8".into()),
        None => return fail(c"?", "instanceName is NULL".into()),
    };
    let cname = c_text(&instance_name);
    if fmu_type != FMI2_CO_SIMULATION {
        return fail(
            &cname,
            format!(
                "fmuType {fmu_type} requested, but this FMU is Co-Simulation only (fmi2CoSimulation = 1)"
            ),
        );
    }
    // SAFETY: per contract.
    let guid = match unsafe { text(guid) } {
        Some(Ok(g)) => g.to_owned(),
        Some(Err(_)) => return fail(&cname, "fmuGUID is not UTF-8".into()),
        None => return fail(&cname, "fmuGUID is NULL".into()),
    };
    // SAFETY: per contract.
    let location = match unsafe { text(resource_location) } {
        Some(Ok(l)) => Some(l.to_owned()),
        Some(Err(_)) => return fail(&cname, "fmuResourceLocation is not UTF-8".into()),
        None => None,
    };
    let built = quiet_panic::catch(|| {
        Instance::<M>::new(&instance_name, &guid, location.as_deref(), logging_on != 0)
    });
    match built {
        Ok(Ok(instance)) => Slave::into_raw(Sink::Fmi2(callbacks), instance),
        Ok(Err(e)) => fail(&cname, e.to_string()),
        Err(message) => fail(&cname, format!("the model panicked: {message}")),
    }
}

/// # Safety
/// As for [`crate::ffi::call`]: `c` NULL or an instance this binary handed out.
pub unsafe fn setup_experiment<M: Model>(
    c: Fmi2Component,
    tolerance_defined: Fmi2Boolean,
    tolerance: f64,
    start: f64,
    stop_defined: Fmi2Boolean,
    stop: f64,
) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, Func::SetupExperiment, |i| {
            i.setup_experiment(
                start,
                (stop_defined != 0).then_some(stop),
                (tolerance_defined != 0).then_some(tolerance),
            )
        })
    }
}

/// # Safety
/// As for [`crate::ffi::call`]: `c` NULL or an instance this binary handed out.
pub unsafe fn enter_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe {
        call::<M>(
            c,
            Func::EnterInitializationMode,
            Instance::enter_initialization_mode,
        )
    }
}

/// `fmi2GetReal`.
///
/// # Safety
/// `vr` and `value` NULL or `nvr` valid elements.
pub unsafe fn get_real<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut f64,
) -> Fmi2Status {
    let f = Func::GetReal;
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = checked_references(i, f, Storage::Real, vr, nvr, value)?;
            match slice_mut(value, nvr) {
                Some(out) => i.get(f, Storage::Real, vrs, out),
                None => Err(null_argument(i, f, "vr or value (with nvr > 0)")),
            }
        })
    }
}

/// `fmi2GetInteger` (also Enumerations).
///
/// # Safety
/// `vr` and `value` NULL or `nvr` valid elements.
pub unsafe fn get_integer<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut c_int,
) -> Fmi2Status {
    let f = Func::GetInteger;
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = checked_references(i, f, Storage::Integer, vr, nvr, value)?;
            match slice_mut(value, nvr) {
                Some(out) => i.get(f, Storage::Integer, vrs, out),
                None => Err(null_argument(i, f, "vr or value (with nvr > 0)")),
            }
        })
    }
}

/// `fmi2GetBoolean`.
///
/// # Safety
/// `vr` and `value` NULL or `nvr` valid elements.
pub unsafe fn get_boolean<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    let f = Func::GetBoolean;
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = checked_references(i, f, Storage::Boolean, vr, nvr, value)?;
            match slice_mut(value, nvr) {
                Some(out) => {
                    let mut tmp = vec![false; nvr];
                    let status = i.get(f, Storage::Boolean, vrs, &mut tmp)?;
                    for (o, b) in out.iter_mut().zip(tmp) {
                        *o = Fmi2Boolean::from(b);
                    }
                    Ok(status)
                }
                None => Err(null_argument(i, f, "vr or value (with nvr > 0)")),
            }
        })
    }
}

/// `fmi2GetString`: the strings stay valid until the next call on the instance.
///
/// # Safety
/// `vr` and `value` NULL or `nvr` valid elements.
pub unsafe fn get_string<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2String,
) -> Fmi2Status {
    let f = Func::GetString;
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = checked_references(i, f, Storage::String, vr, nvr, value)?;
            match slice_mut(value, nvr) {
                Some(out) => {
                    let mut tmp = vec![String::new(); nvr];
                    let status = i.get(f, Storage::String, vrs, &mut tmp)?;
                    i.string_cache = tmp.iter().map(|s| c_text(s)).collect();
                    for (o, s) in out.iter_mut().zip(&i.string_cache) {
                        *o = s.as_ptr();
                    }
                    Ok(status)
                }
                None => Err(null_argument(i, f, "vr or value (with nvr > 0)")),
            }
        })
    }
}

/// `fmi2SetReal`: NaN, infinities and values outside min/max are refused, naming the variable.
///
/// # Safety
/// `vr` and `value` NULL or `nvr` valid elements.
pub unsafe fn set_real<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const f64,
) -> Fmi2Status {
    let f = Func::SetReal;
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = checked_references(i, f, Storage::Real, vr, nvr, value)?;
            match slice(value, nvr) {
                Some(vals) => i.set(f, Storage::Real, vrs, vals, table::check_real),
                None => Err(null_argument(i, f, "vr or value (with nvr > 0)")),
            }
        })
    }
}

/// `fmi2SetInteger` (also Enumerations, checked against their items).
///
/// # Safety
/// `vr` and `value` NULL or `nvr` valid elements.
pub unsafe fn set_integer<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const c_int,
) -> Fmi2Status {
    let f = Func::SetInteger;
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = checked_references(i, f, Storage::Integer, vr, nvr, value)?;
            match slice(value, nvr) {
                Some(vals) => i.set(f, Storage::Integer, vrs, vals, table::check_integer),
                None => Err(null_argument(i, f, "vr or value (with nvr > 0)")),
            }
        })
    }
}

/// # Safety
/// `vr` and `value` NULL or `nvr` valid elements.
pub unsafe fn set_boolean<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2Boolean,
) -> Fmi2Status {
    let f = Func::SetBoolean;
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = checked_references(i, f, Storage::Boolean, vr, nvr, value)?;
            match slice(value, nvr) {
                Some(vals) => {
                    let vals: Vec<bool> = vals.iter().map(|&b| b != 0).collect();
                    i.set(f, Storage::Boolean, vrs, &vals, table::check_nothing)
                }
                None => Err(null_argument(i, f, "vr or value (with nvr > 0)")),
            }
        })
    }
}

/// # Safety
/// `vr` and `value` NULL or `nvr` valid elements, each string NULL or NUL-terminated.
pub unsafe fn set_string<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2String,
) -> Fmi2Status {
    let f = Func::SetString;
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = checked_references(i, f, Storage::String, vr, nvr, value)?;
            match slice(value, nvr) {
                Some(ptrs) => {
                    let mut vals = Vec::with_capacity(nvr);
                    for &p in ptrs {
                        match text(p) {
                            Some(Ok(s)) => vals.push(s.to_owned()),
                            Some(Err(_)) => return Err(i.fail(f, "a value is not UTF-8")),
                            None => return Err(null_argument(i, f, "a string value")),
                        }
                    }
                    i.set(f, Storage::String, vrs, &vals, table::check_nothing)
                }
                None => Err(null_argument(i, f, "vr or value (with nvr > 0)")),
            }
        })
    }
}

/// `fmi2DoStep`.
///
/// # Safety
/// As for [`crate::ffi::call`]: `c` NULL or an instance this binary handed out.
pub unsafe fn do_step<M: Model>(
    c: Fmi2Component,
    t: f64,
    h: f64,
    _no_set_fmu_state_prior: Fmi2Boolean,
) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe { call::<M>(c, Func::DoStep, |i| i.do_step(t, h)) }
}

/// `fmi2CancelStep`, `fmi2GetDirectionalDerivative`, `fmi2SetRealInputDerivatives`,
/// `fmi2GetRealOutputDerivatives`: not provided (the capability flags say so).
///
/// # Safety
/// As for [`crate::ffi::call`]: `c` NULL or an instance this binary handed out.
pub unsafe fn unsupported<M: Model>(c: Fmi2Component, func: Func) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe { call::<M>(c, func, |i| Err(i.unsupported(func))) }
}

const DO_STEP_STATUS: Fmi2StatusKind = 0;
const PENDING_STATUS: Fmi2StatusKind = 1;
const LAST_SUCCESSFUL_TIME: Fmi2StatusKind = 2;
const TERMINATED: Fmi2StatusKind = 3;

fn kind_name(kind: Fmi2StatusKind) -> Option<&'static str> {
    match kind {
        DO_STEP_STATUS => Some("fmi2DoStepStatus"),
        PENDING_STATUS => Some("fmi2PendingStatus"),
        LAST_SUCCESSFUL_TIME => Some("fmi2LastSuccessfulTime"),
        TERMINATED => Some("fmi2Terminated"),
        _ => None,
    }
}

/// The `fmi2Get*Status` family: `fmi2LastSuccessfulTime` (Real) and `fmi2Terminated`
/// (Boolean) are answered, the rest is `fmi2Discard` (not available for a synchronous slave).
///
/// # Safety
/// `value` NULL or a writable `T`.
pub unsafe fn get_status<M: Model, T>(
    c: Fmi2Component,
    func: Func,
    kind: Fmi2StatusKind,
    value: *mut T,
    answer: impl FnOnce(&mut Instance<M>, Fmi2StatusKind) -> Option<CallResult<T>>,
) -> Fmi2Status {
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, func, |i| {
            i.enter(func)?;
            let Some(name) = kind_name(kind) else {
                return Err(i.fail(func, format!("unknown fmi2StatusKind {kind}")));
            };
            if value.is_null() {
                return Err(null_argument(i, func, "value"));
            }
            match answer(i, kind) {
                Some(v) => {
                    *value = v?;
                    Ok(Status::Ok)
                }
                None => Ok(i.status_unavailable(func, name)),
            }
        })
    }
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` only.
pub fn real_status<M: Model>(i: &mut Instance<M>, kind: Fmi2StatusKind) -> Option<CallResult<f64>> {
    (kind == LAST_SUCCESSFUL_TIME).then(|| i.last_successful_time(Func::GetRealStatus))
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` only (always false).
pub fn boolean_status<M: Model>(
    i: &mut Instance<M>,
    kind: Fmi2StatusKind,
) -> Option<CallResult<Fmi2Boolean>> {
    (kind == TERMINATED).then(|| i.terminated(Func::GetBooleanStatus).map(Fmi2Boolean::from))
}

/// The status kinds without a value for this type (`fmi2Discard`).
pub fn no_status<M: Model, T>(_: &mut Instance<M>, _: Fmi2StatusKind) -> Option<CallResult<T>> {
    None
}
