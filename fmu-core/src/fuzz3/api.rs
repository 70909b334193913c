//! The 75 `fmi3*` functions of one model as C function pointers, of the types of
//! `fmi3FunctionTypes.h`: what [`crate::fuzz3_entry_points!`] hands the fuzz driver.
//!
//! The fields are typed from [`crate::abi3`]'s C types, so a field whose type differs from the
//! function `export_fmi3!` emits does not compile (and tests/fmi3_signatures.rs checks those
//! functions against the headers).

use std::ffi::c_char;
use std::marker::PhantomData;

use crate::abi3::{
    Fmi3Binary, Fmi3ClockUpdateCallback, Fmi3DependencyKind, Fmi3FmuState, Fmi3Instance,
    Fmi3InstanceEnvironment, Fmi3IntermediateUpdateCallback, Fmi3IntervalQualifier,
    Fmi3LogMessageCallback, Fmi3PreemptionCallback, Fmi3Status, Fmi3String, Fmi3ValueReference,
};

type I = Fmi3Instance;
type S = Fmi3Status;
type Vr = Fmi3ValueReference;

/// A function of the instance alone (`fmi3ExitInitializationMode`, `fmi3EnterEventMode`, ...).
pub type Mode = unsafe extern "C" fn(I) -> S;
/// `fmi3Get<Type>` of a fixed-size type.
pub type Getter<T> = unsafe extern "C" fn(I, *const Vr, usize, *mut T, usize) -> S;
/// `fmi3Set<Type>` of a fixed-size type.
pub type Setter<T> = unsafe extern "C" fn(I, *const Vr, usize, *const T, usize) -> S;
/// The Model Exchange vector getters (`fmi3GetContinuousStates`, ...).
pub type Vector = unsafe extern "C" fn(I, *mut f64, usize) -> S;
/// `fmi3GetNumberOfEventIndicators` and `fmi3GetNumberOfContinuousStates`.
pub type Count = unsafe extern "C" fn(I, *mut usize) -> S;
/// `fmi3GetDirectionalDerivative` and `fmi3GetAdjointDerivative`.
pub type Derivative = unsafe extern "C" fn(
    I,
    *const Vr,
    usize,
    *const Vr,
    usize,
    *const f64,
    usize,
    *mut f64,
    usize,
) -> S;
/// `fmi3GetIntervalFraction`.
pub type IntervalFraction =
    unsafe extern "C" fn(I, *const Vr, usize, *mut u64, *mut u64, *mut Fmi3IntervalQualifier) -> S;

/// The `fmi3*` functions of model `M`, one field per function, named as the function in snake
/// case (`do_step` is `fmi3DoStep`). Built by [`crate::fuzz3_entry_points!`].
#[allow(missing_docs)]
pub struct Api<M> {
    pub get_version: unsafe extern "C" fn() -> *const c_char,
    pub set_debug_logging: unsafe extern "C" fn(I, bool, usize, *const Fmi3String) -> S,
    pub instantiate_model_exchange: unsafe extern "C" fn(
        Fmi3String,
        Fmi3String,
        Fmi3String,
        bool,
        bool,
        Fmi3InstanceEnvironment,
        Fmi3LogMessageCallback,
    ) -> I,
    pub instantiate_co_simulation: unsafe extern "C" fn(
        Fmi3String,
        Fmi3String,
        Fmi3String,
        bool,
        bool,
        bool,
        bool,
        *const Vr,
        usize,
        Fmi3InstanceEnvironment,
        Fmi3LogMessageCallback,
        Fmi3IntermediateUpdateCallback,
    ) -> I,
    pub instantiate_scheduled_execution: unsafe extern "C" fn(
        Fmi3String,
        Fmi3String,
        Fmi3String,
        bool,
        bool,
        Fmi3InstanceEnvironment,
        Fmi3LogMessageCallback,
        Fmi3ClockUpdateCallback,
        Fmi3PreemptionCallback,
        Fmi3PreemptionCallback,
    ) -> I,
    pub free_instance: unsafe extern "C" fn(I),
    pub enter_initialization_mode: unsafe extern "C" fn(I, bool, f64, f64, bool, f64) -> S,
    pub exit_initialization_mode: Mode,
    pub enter_event_mode: Mode,
    pub terminate: Mode,
    pub reset: Mode,
    pub get_float32: Getter<f32>,
    pub get_float64: Getter<f64>,
    pub get_int8: Getter<i8>,
    pub get_uint8: Getter<u8>,
    pub get_int16: Getter<i16>,
    pub get_uint16: Getter<u16>,
    pub get_int32: Getter<i32>,
    pub get_uint32: Getter<u32>,
    pub get_int64: Getter<i64>,
    pub get_uint64: Getter<u64>,
    pub get_boolean: Getter<bool>,
    pub get_string: Getter<Fmi3String>,
    pub get_binary:
        unsafe extern "C" fn(I, *const Vr, usize, *mut usize, *mut Fmi3Binary, usize) -> S,
    pub get_clock: unsafe extern "C" fn(I, *const Vr, usize, *mut bool) -> S,
    pub set_float32: Setter<f32>,
    pub set_float64: Setter<f64>,
    pub set_int8: Setter<i8>,
    pub set_uint8: Setter<u8>,
    pub set_int16: Setter<i16>,
    pub set_uint16: Setter<u16>,
    pub set_int32: Setter<i32>,
    pub set_uint32: Setter<u32>,
    pub set_int64: Setter<i64>,
    pub set_uint64: Setter<u64>,
    pub set_boolean: Setter<bool>,
    pub set_string: Setter<Fmi3String>,
    pub set_binary:
        unsafe extern "C" fn(I, *const Vr, usize, *const usize, *const Fmi3Binary, usize) -> S,
    pub set_clock: unsafe extern "C" fn(I, *const Vr, usize, *const bool) -> S,
    pub get_number_of_variable_dependencies: unsafe extern "C" fn(I, Vr, *mut usize) -> S,
    pub get_variable_dependencies: unsafe extern "C" fn(
        I,
        Vr,
        *mut usize,
        *mut Vr,
        *mut usize,
        *mut Fmi3DependencyKind,
        usize,
    ) -> S,
    pub get_fmu_state: unsafe extern "C" fn(I, *mut Fmi3FmuState) -> S,
    pub set_fmu_state: unsafe extern "C" fn(I, Fmi3FmuState) -> S,
    pub free_fmu_state: unsafe extern "C" fn(I, *mut Fmi3FmuState) -> S,
    pub serialized_fmu_state_size: unsafe extern "C" fn(I, Fmi3FmuState, *mut usize) -> S,
    pub serialize_fmu_state: unsafe extern "C" fn(I, Fmi3FmuState, *mut u8, usize) -> S,
    pub deserialize_fmu_state: unsafe extern "C" fn(I, *const u8, usize, *mut Fmi3FmuState) -> S,
    pub get_directional_derivative: Derivative,
    pub get_adjoint_derivative: Derivative,
    pub enter_configuration_mode: Mode,
    pub exit_configuration_mode: Mode,
    pub get_interval_decimal:
        unsafe extern "C" fn(I, *const Vr, usize, *mut f64, *mut Fmi3IntervalQualifier) -> S,
    pub get_interval_fraction: IntervalFraction,
    pub get_shift_decimal: unsafe extern "C" fn(I, *const Vr, usize, *mut f64) -> S,
    pub get_shift_fraction: unsafe extern "C" fn(I, *const Vr, usize, *mut u64, *mut u64) -> S,
    pub set_interval_decimal: unsafe extern "C" fn(I, *const Vr, usize, *const f64) -> S,
    pub set_interval_fraction:
        unsafe extern "C" fn(I, *const Vr, usize, *const u64, *const u64) -> S,
    pub set_shift_decimal: unsafe extern "C" fn(I, *const Vr, usize, *const f64) -> S,
    pub set_shift_fraction: unsafe extern "C" fn(I, *const Vr, usize, *const u64, *const u64) -> S,
    pub evaluate_discrete_states: Mode,
    pub update_discrete_states: unsafe extern "C" fn(
        I,
        *mut bool,
        *mut bool,
        *mut bool,
        *mut bool,
        *mut bool,
        *mut f64,
    ) -> S,
    pub enter_continuous_time_mode: Mode,
    pub completed_integrator_step: unsafe extern "C" fn(I, bool, *mut bool, *mut bool) -> S,
    pub set_time: unsafe extern "C" fn(I, f64) -> S,
    pub set_continuous_states: unsafe extern "C" fn(I, *const f64, usize) -> S,
    pub get_continuous_state_derivatives: Vector,
    pub get_event_indicators: Vector,
    pub get_continuous_states: Vector,
    pub get_nominals_of_continuous_states: Vector,
    pub get_number_of_event_indicators: Count,
    pub get_number_of_continuous_states: Count,
    pub enter_step_mode: Mode,
    pub get_output_derivatives:
        unsafe extern "C" fn(I, *const Vr, usize, *const i32, *mut f64, usize) -> S,
    pub do_step:
        unsafe extern "C" fn(I, f64, f64, bool, *mut bool, *mut bool, *mut bool, *mut f64) -> S,
    pub activate_model_partition: unsafe extern "C" fn(I, Vr, f64) -> S,
    /// The model the functions were emitted for.
    pub model: PhantomData<fn() -> M>,
}

/// Emits the 75 `fmi3*` functions of `$model` (as [`crate::export_fmu!`] does in an FMU binary)
/// in the calling crate, and `fn fmi3_entry_points() -> fmu_core::fuzz3::Api<$model>` with
/// pointers to them, for [`crate::fuzz3::fuzz_abi`]. For a model crate's integration test,
/// which must not be built with the crate's `export` feature (that feature emits the same
/// symbols in the library).
#[macro_export]
macro_rules! fuzz3_entry_points {
    ($model:ty) => {
        $crate::export_fmi3!($model);

        /// The `fmi3*` functions just emitted, for `fmu_core::fuzz3`.
        fn fmi3_entry_points() -> $crate::fuzz3::Api<$model> {
            use fmi3_exports::*;
            $crate::fuzz3::Api {
                get_version: fmi3GetVersion,
                set_debug_logging: fmi3SetDebugLogging,
                instantiate_model_exchange: fmi3InstantiateModelExchange,
                instantiate_co_simulation: fmi3InstantiateCoSimulation,
                instantiate_scheduled_execution: fmi3InstantiateScheduledExecution,
                free_instance: fmi3FreeInstance,
                enter_initialization_mode: fmi3EnterInitializationMode,
                exit_initialization_mode: fmi3ExitInitializationMode,
                enter_event_mode: fmi3EnterEventMode,
                terminate: fmi3Terminate,
                reset: fmi3Reset,
                get_float32: fmi3GetFloat32,
                get_float64: fmi3GetFloat64,
                get_int8: fmi3GetInt8,
                get_uint8: fmi3GetUInt8,
                get_int16: fmi3GetInt16,
                get_uint16: fmi3GetUInt16,
                get_int32: fmi3GetInt32,
                get_uint32: fmi3GetUInt32,
                get_int64: fmi3GetInt64,
                get_uint64: fmi3GetUInt64,
                get_boolean: fmi3GetBoolean,
                get_string: fmi3GetString,
                get_binary: fmi3GetBinary,
                get_clock: fmi3GetClock,
                set_float32: fmi3SetFloat32,
                set_float64: fmi3SetFloat64,
                set_int8: fmi3SetInt8,
                set_uint8: fmi3SetUInt8,
                set_int16: fmi3SetInt16,
                set_uint16: fmi3SetUInt16,
                set_int32: fmi3SetInt32,
                set_uint32: fmi3SetUInt32,
                set_int64: fmi3SetInt64,
                set_uint64: fmi3SetUInt64,
                set_boolean: fmi3SetBoolean,
                set_string: fmi3SetString,
                set_binary: fmi3SetBinary,
                set_clock: fmi3SetClock,
                get_number_of_variable_dependencies: fmi3GetNumberOfVariableDependencies,
                get_variable_dependencies: fmi3GetVariableDependencies,
                get_fmu_state: fmi3GetFMUState,
                set_fmu_state: fmi3SetFMUState,
                free_fmu_state: fmi3FreeFMUState,
                serialized_fmu_state_size: fmi3SerializedFMUStateSize,
                serialize_fmu_state: fmi3SerializeFMUState,
                deserialize_fmu_state: fmi3DeserializeFMUState,
                get_directional_derivative: fmi3GetDirectionalDerivative,
                get_adjoint_derivative: fmi3GetAdjointDerivative,
                enter_configuration_mode: fmi3EnterConfigurationMode,
                exit_configuration_mode: fmi3ExitConfigurationMode,
                get_interval_decimal: fmi3GetIntervalDecimal,
                get_interval_fraction: fmi3GetIntervalFraction,
                get_shift_decimal: fmi3GetShiftDecimal,
                get_shift_fraction: fmi3GetShiftFraction,
                set_interval_decimal: fmi3SetIntervalDecimal,
                set_interval_fraction: fmi3SetIntervalFraction,
                set_shift_decimal: fmi3SetShiftDecimal,
                set_shift_fraction: fmi3SetShiftFraction,
                evaluate_discrete_states: fmi3EvaluateDiscreteStates,
                update_discrete_states: fmi3UpdateDiscreteStates,
                enter_continuous_time_mode: fmi3EnterContinuousTimeMode,
                completed_integrator_step: fmi3CompletedIntegratorStep,
                set_time: fmi3SetTime,
                set_continuous_states: fmi3SetContinuousStates,
                get_continuous_state_derivatives: fmi3GetContinuousStateDerivatives,
                get_event_indicators: fmi3GetEventIndicators,
                get_continuous_states: fmi3GetContinuousStates,
                get_nominals_of_continuous_states: fmi3GetNominalsOfContinuousStates,
                get_number_of_event_indicators: fmi3GetNumberOfEventIndicators,
                get_number_of_continuous_states: fmi3GetNumberOfContinuousStates,
                enter_step_mode: fmi3EnterStepMode,
                get_output_derivatives: fmi3GetOutputDerivatives,
                do_step: fmi3DoStep,
                activate_model_partition: fmi3ActivateModelPartition,
                model: ::std::marker::PhantomData,
            }
        }
    };
}
