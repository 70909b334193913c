//! The FMI 3.0 C ABI over [`Instance`]: what FMI 3.0 changes from FMI 2.0 ([`crate::abi`]).
//! The instance pointer check, `call` with `catch_unwind` and the log forwarding, slices,
//! strings and the functions the standards share are in [`crate::ffi`].
//!
//! - Instantiation takes a native `resourcePath` and a non-variadic `fmi3LogMessageCallback`.
//! - A value reference names a whole variable (a table block, by its `first_vr`), and every
//!   getter and setter carries `nValues`, the number of elements of the variables it names.
//! - Co-Simulation only, without Event Mode, clocks or structural parameters: every other
//!   function exists and answers fmi3Error with a log line saying why.

use std::ffi::{c_char, c_void};

use crate::ffi::{
    self, Sink, c_text, call, null_argument, null_values, references, slice, slice_mut, text,
};
use crate::fmi3::Fmi3Type;
use crate::instance::Instance;
use crate::log::Level;
use crate::model::Model;
use crate::quiet_panic;
use crate::status::{Fmi3Func as F3, Func, Standard, Status};
use crate::table::{self, Block, Scalar, Table};

pub use crate::c_types::fmi3::*;

/// `fmi3GetVersion`: "3.0".
pub fn version() -> *const c_char {
    c"3.0".as_ptr()
}

/// Logs an instantiation failure through the callback given to the instantiating function.
///
/// # Safety
/// `log_message` NULL or a valid `fmi3LogMessageCallback`.
unsafe fn refuse_instance(
    func: F3,
    environment: *mut c_void,
    log_message: Fmi3LogMessageCallback,
    message: &str,
) -> Fmi3Instance {
    let sink = Sink::Fmi3 {
        environment,
        log_message,
    };
    let line = format!("{}: {message}", func.c_name());
    // SAFETY: the callback comes from the importer.
    unsafe { ffi::emit(&sink, c"?", Level::Error, &line) };
    std::ptr::null_mut()
}

/// `fmi3InstantiateCoSimulation`. `resourcePath` may be NULL (the default configuration is
/// used, as with a NULL `fmuResourceLocation` in FMI 2.0); `eventModeUsed` must be false
/// (`hasEventMode="false"`: "otherwise the FMU must raise an error", FMI 3.0 section 2.3.1);
/// `earlyReturnAllowed` is accepted (the FMU never returns early); no variable has
/// `intermediateUpdate="true"`, so `requiredIntermediateVariables` must be empty; the
/// intermediate-update callback may be NULL and is never called.
///
/// # Safety
/// Strings NULL or NUL-terminated; callbacks NULL or valid.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_co_simulation<M: Model>(
    name: Fmi3String,
    token: Fmi3String,
    resource_path: Fmi3String,
    _visible: bool,
    logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate_variables: *const Fmi3ValueReference,
    n_required_intermediate_variables: usize,
    environment: Fmi3InstanceEnvironment,
    log_message: Fmi3LogMessageCallback,
    _intermediate_update: Fmi3IntermediateUpdateCallback,
) -> Fmi3Instance {
    let f = F3::InstantiateCoSimulation;
    // SAFETY: the callback comes from the importer.
    let fail = |message: String| unsafe { refuse_instance(f, environment, log_message, &message) };
    // SAFETY: per contract.
    let instance_name = match unsafe { text(name) } {
        Some(Ok(n)) => n.to_owned(),
        Some(Err(_)) => return fail("instanceName is not UTF-8".into()),
        None => return fail("instanceName is NULL".into()),
    };
    if event_mode_used {
        return fail(format!(
            "instance \"{instance_name}\": eventModeUsed = true, but this FMU has hasEventMode=\"false\" (FMI 3.0 section 2.3.1: eventModeUsed may only be true if hasEventMode is)"
        ));
    }
    if n_required_intermediate_variables > 0 {
        return fail(format!(
            "instance \"{instance_name}\": nRequiredIntermediateVariables = {n_required_intermediate_variables}, but no variable of this FMU has intermediateUpdate=\"true\" (providesIntermediateUpdate=\"false\")"
        ));
    }
    // SAFETY: per contract.
    let token = match unsafe { text(token) } {
        Some(Ok(t)) => t.to_owned(),
        Some(Err(_)) => return fail("instantiationToken is not UTF-8".into()),
        None => return fail("instantiationToken is NULL".into()),
    };
    // SAFETY: per contract.
    let path = match unsafe { text(resource_path) } {
        Some(Ok(p)) => Some(p.to_owned()),
        Some(Err(_)) => return fail("resourcePath is not UTF-8".into()),
        None => None,
    };
    let built = quiet_panic::catch(|| {
        Instance::<M>::new_fmi3(&instance_name, &token, path.as_deref(), logging_on)
    });
    let sink = Sink::Fmi3 {
        environment,
        log_message,
    };
    match built {
        Ok(Ok(instance)) => ffi::Slave::into_raw(sink, instance),
        Ok(Err(message)) => fail(format!("instance \"{instance_name}\": {message}")),
        Err(message) => fail(format!(
            "instance \"{instance_name}\": the model panicked: {message}"
        )),
    }
}

/// `fmi3InstantiateModelExchange` and `fmi3InstantiateScheduledExecution`: NULL, with a log
/// line through the callback they were given.
///
/// # Safety
/// `log_message` NULL or valid.
pub unsafe fn refuse_instantiation(
    func: F3,
    environment: Fmi3InstanceEnvironment,
    log_message: Fmi3LogMessageCallback,
) -> Fmi3Instance {
    let what = match func {
        F3::InstantiateModelExchange => "Model Exchange",
        _ => "Scheduled Execution",
    };
    let message = format!(
        "this FMU implements Co-Simulation only (modelDescription.xml has no {what} element): use fmi3InstantiateCoSimulation"
    );
    // SAFETY: forwarded contract.
    unsafe { refuse_instance(func, environment, log_message, &message) }
}

/// `fmi3FreeInstance`.
///
/// # Safety
/// NULL or an instance of this FMU.
pub unsafe fn free_instance<M: Model>(c: Fmi3Instance) {
    // SAFETY: forwarded contract.
    unsafe { ffi::free_instance::<M>(c, Standard::Fmi3) }
}

/// `fmi3EnterInitializationMode`: FMI 2.0's experiment setup and the mode change in one call.
///
/// # Safety
/// NULL or an instance of this FMU.
pub unsafe fn enter_initialization_mode<M: Model>(
    c: Fmi3Instance,
    tolerance_defined: bool,
    tolerance: f64,
    start: f64,
    stop_defined: bool,
    stop: f64,
) -> Fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, Func::Fmi3(F3::EnterInitializationMode), |i| {
            i.enter_initialization_mode_at(
                start,
                stop_defined.then_some(stop),
                tolerance_defined.then_some(tolerance),
            )
        })
    }
}

/// A getter whose C type is the storage type (Float64, Int32): values are copied straight into
/// the importer's array.
///
/// # Safety
/// `vr` NULL or `nvr` valid elements, `values` NULL or `n_values` writable ones.
#[allow(clippy::too_many_arguments)]
pub unsafe fn get_direct<M: Model, T: Scalar>(
    c: Fmi3Instance,
    func: F3,
    ty: Fmi3Type,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *mut T,
    n_values: usize,
) -> Fmi3Status {
    let f = Func::Fmi3(func);
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = references(i, f, vr, nvr, values.cast_const(), n_values)?;
            match slice_mut(values, n_values) {
                Some(out) => i.get_arrays(f, ty, vrs, out),
                None => Err(null_values(i, f)),
            }
        })
    }
}

/// A getter that converts from the storage type (`Int64` enumerations, C `bool`).
///
/// # Safety
/// As for [`get_direct`].
#[allow(clippy::too_many_arguments)]
pub unsafe fn get_converted<M: Model, T: Scalar + Default, C>(
    c: Fmi3Instance,
    func: F3,
    ty: Fmi3Type,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *mut C,
    n_values: usize,
    convert: fn(T) -> C,
) -> Fmi3Status {
    let f = Func::Fmi3(func);
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = references(i, f, vr, nvr, values.cast_const(), n_values)?;
            let Some(out) = slice_mut(values, n_values) else {
                return Err(null_values(i, f));
            };
            let mut tmp = vec![T::default(); n_values];
            let status = i.get_arrays(f, ty, vrs, &mut tmp)?;
            for (o, v) in out.iter_mut().zip(tmp) {
                *o = convert(v);
            }
            Ok(status)
        })
    }
}

/// `fmi3GetString`: the strings stay valid until the next call on the instance.
///
/// # Safety
/// As for [`get_direct`].
pub unsafe fn get_string<M: Model>(
    c: Fmi3Instance,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *mut Fmi3String,
    n_values: usize,
) -> Fmi3Status {
    let f = Func::Fmi3(F3::GetString);
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = references(i, f, vr, nvr, values.cast_const(), n_values)?;
            let Some(out) = slice_mut(values, n_values) else {
                return Err(null_values(i, f));
            };
            let mut tmp = vec![String::new(); n_values];
            let status = i.get_arrays(f, Fmi3Type::String, vrs, &mut tmp)?;
            i.string_cache = tmp.iter().map(|s| c_text(s)).collect();
            for (o, s) in out.iter_mut().zip(&i.string_cache) {
                *o = s.as_ptr();
            }
            Ok(status)
        })
    }
}

/// A setter whose C type is the storage type (Float64, Int32), with the FMI 2.0 value checks
/// (`check`: NaN, infinities, min/max, ranges).
///
/// # Safety
/// `vr` NULL or `nvr` valid elements, `values` NULL or `n_values` valid ones.
#[allow(clippy::too_many_arguments)]
pub unsafe fn set_direct<M: Model, T: Scalar>(
    c: Fmi3Instance,
    func: F3,
    ty: Fmi3Type,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *const T,
    n_values: usize,
    check: fn(&Block, &Table, &T) -> Result<(), table::ValueError>,
) -> Fmi3Status {
    let f = Func::Fmi3(func);
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = references(i, f, vr, nvr, values, n_values)?;
            match slice(values, n_values) {
                Some(vals) => i.set_arrays(f, ty, vrs, vals, check),
                None => Err(null_values(i, f)),
            }
        })
    }
}

/// `fmi3SetInt64` (enumerations): the item numbers, which must fit the Int32 they are stored in
/// before they are checked against the enumeration's items.
///
/// # Safety
/// As for [`set_direct`].
pub unsafe fn set_int64<M: Model>(
    c: Fmi3Instance,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *const i64,
    n_values: usize,
) -> Fmi3Status {
    let f = Func::Fmi3(F3::SetInt64);
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = references(i, f, vr, nvr, values, n_values)?;
            let Some(vals) = slice(values, n_values) else {
                return Err(null_values(i, f));
            };
            i.check_arrays(f, Fmi3Type::Int64, vrs, n_values)?;
            let mut items = Vec::with_capacity(n_values);
            for (k, &v) in vals.iter().enumerate() {
                match i32::try_from(v) {
                    Ok(item) => items.push(item),
                    Err(_) => {
                        return Err(i.fail(
                            f,
                            format!(
                                "values[{k}] = {v} is no enumeration item number (they are Int32)"
                            ),
                        ));
                    }
                }
            }
            i.set_arrays(f, Fmi3Type::Int64, vrs, &items, table::check_integer)
        })
    }
}

/// `fmi3SetBoolean`: read as bytes, any non-zero byte true (a C `bool` holding 2 would be
/// undefined behaviour if read as a Rust `bool`).
///
/// # Safety
/// As for [`set_direct`].
pub unsafe fn set_boolean<M: Model>(
    c: Fmi3Instance,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *const bool,
    n_values: usize,
) -> Fmi3Status {
    let f = Func::Fmi3(F3::SetBoolean);
    // SAFETY: per contract; `bool` and `u8` have the same size and alignment.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = references(i, f, vr, nvr, values, n_values)?;
            let Some(bytes) = slice(values.cast::<u8>(), n_values) else {
                return Err(null_values(i, f));
            };
            let vals: Vec<bool> = bytes.iter().map(|&b| b != 0).collect();
            i.set_arrays(f, Fmi3Type::Boolean, vrs, &vals, table::check_nothing)
        })
    }
}

/// `fmi3SetString`.
///
/// # Safety
/// As for [`set_direct`], each string NULL or NUL-terminated.
pub unsafe fn set_string<M: Model>(
    c: Fmi3Instance,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *const Fmi3String,
    n_values: usize,
) -> Fmi3Status {
    let f = Func::Fmi3(F3::SetString);
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            let vrs = references(i, f, vr, nvr, values, n_values)?;
            let Some(ptrs) = slice(values, n_values) else {
                return Err(null_values(i, f));
            };
            i.check_arrays(f, Fmi3Type::String, vrs, n_values)?;
            let mut vals = Vec::with_capacity(n_values);
            for &p in ptrs {
                match text(p) {
                    Some(Ok(s)) => vals.push(s.to_owned()),
                    Some(Err(_)) => return Err(i.fail(f, "a value is not UTF-8")),
                    None => return Err(null_argument(i, f, "a string value")),
                }
            }
            i.set_arrays(f, Fmi3Type::String, vrs, &vals, table::check_nothing)
        })
    }
}

/// The getters and setters of the types shoal has no variables of (Float32, the 8-, 16- and
/// unsigned integers, UInt64, Int64 outside enumerations is Int64 itself, Binary, Clock): after
/// the state and argument checks, the first value reference is refused, naming what it is.
///
/// # Safety
/// `vr` NULL or `nvr` valid elements.
pub unsafe fn refuse_values<M: Model>(
    c: Fmi3Instance,
    func: F3,
    wanted: &str,
    vr: *const Fmi3ValueReference,
    nvr: usize,
) -> Fmi3Status {
    let f = Func::Fmi3(func);
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            i.check_count_of(f, "nValueReferences", nvr)?;
            let Some(vrs) = slice(vr, nvr) else {
                return Err(null_argument(
                    i,
                    f,
                    "valueReferences (with nValueReferences > 0)",
                ));
            };
            match vrs.first() {
                Some(&vr) => Err(i.refuse_type(f, vr, wanted)),
                None => Ok(Status::Ok),
            }
        })
    }
}

/// `fmi3DoStep`: a synchronous step, never returning early; the out arguments must not be
/// NULL. `eventHandlingNeeded`, `terminateSimulation` and `earlyReturn` are false (no Event
/// Mode; the FMU never asks to stop), `lastSuccessfulTime` is the instance's time after the call.
///
/// # Safety
/// NULL or an instance of this FMU; the out pointers NULL or writable.
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: Model>(
    c: Fmi3Instance,
    t: f64,
    h: f64,
    _no_set_fmu_state_prior: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Fmi3Status {
    let f = Func::Fmi3(F3::DoStep);
    // SAFETY: per contract.
    unsafe {
        call::<M>(c, f, |i| {
            i.enter(f)?;
            if event_handling_needed.is_null()
                || terminate_simulation.is_null()
                || early_return.is_null()
                || last_successful_time.is_null()
            {
                return Err(null_argument(
                    i,
                    f,
                    "eventHandlingNeeded, terminateSimulation, earlyReturn or lastSuccessfulTime",
                ));
            }
            let result = i.do_step(t, h);
            *event_handling_needed = false;
            *terminate_simulation = false;
            *early_return = false;
            *last_successful_time = i.time();
            result
        })
    }
}

/// Why a function the FMU exports but does not support is refused (the log line's text).
pub fn refusal(func: F3) -> &'static str {
    match func {
        F3::EnterEventMode | F3::EvaluateDiscreteStates | F3::UpdateDiscreteStates => {
            "Event Mode is not available: this FMU has hasEventMode=\"false\" and is instantiated with eventModeUsed = false"
        }
        F3::EnterStepMode => {
            "Step Mode is entered from Event Mode, which this FMU does not have (hasEventMode=\"false\"): fmi3ExitInitializationMode enters Step Mode directly"
        }
        F3::EnterConfigurationMode | F3::ExitConfigurationMode => {
            "this FMU has no structural parameters (the agent count is fixed at export), so Configuration Mode is refused"
        }
        F3::GetIntervalDecimal
        | F3::GetIntervalFraction
        | F3::GetShiftDecimal
        | F3::GetShiftFraction
        | F3::SetIntervalDecimal
        | F3::SetIntervalFraction
        | F3::SetShiftDecimal
        | F3::SetShiftFraction => "this FMU has no clocks",
        F3::GetNumberOfVariableDependencies | F3::GetVariableDependencies => {
            "not supported (providesPerElementDependencies=\"false\"): the dependencies are in modelDescription.xml's ModelStructure"
        }
        F3::GetDirectionalDerivative => "not supported (providesDirectionalDerivatives=\"false\")",
        F3::GetAdjointDerivative => "not supported (providesAdjointDerivatives=\"false\")",
        F3::GetOutputDerivatives => "not supported (maxOutputDerivativeOrder=\"0\")",
        F3::ActivateModelPartition => {
            "a Scheduled Execution function, and this FMU is Co-Simulation only"
        }
        F3::EnterContinuousTimeMode
        | F3::CompletedIntegratorStep
        | F3::SetTime
        | F3::SetContinuousStates
        | F3::GetContinuousStateDerivatives
        | F3::GetEventIndicators
        | F3::GetContinuousStates
        | F3::GetNominalsOfContinuousStates
        | F3::GetNumberOfEventIndicators
        | F3::GetNumberOfContinuousStates => {
            "a Model Exchange function, and this FMU is Co-Simulation only"
        }
        _ => "not supported by this FMU",
    }
}

/// A function the FMU exports but does not support: fmi3Error with the reason.
///
/// # Safety
/// NULL or an instance of this FMU.
pub unsafe fn refuse<M: Model>(c: Fmi3Instance, func: F3) -> Fmi3Status {
    let f = Func::Fmi3(func);
    // SAFETY: forwarded contract.
    unsafe { call::<M>(c, f, |i| Err(i.fail(f, refusal(func)))) }
}
