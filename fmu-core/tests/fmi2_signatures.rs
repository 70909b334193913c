//! Every function fmu-core exports under an FMI 2.0 C name has exactly the type the FMI 2.0
//! headers give it, and the callback struct it reads is the headers' `fmi2CallbackFunctions`.
//!
//! The header types come from fmi-sys (rust-fmi's bindgen output of the standard's
//! fmi2FunctionTypes.h). Each exported function is coerced to its `fmi2...TYPE`: a different
//! argument or return type anywhere (an `int` where the header has an enum, a missing
//! `const`) fails to compile, so this file is the check and its test only confirms that the
//! list covers the 34 functions.

use fmi_sys::fmi2 as h;
use fmu_core::{Context, Func, Model, ModelInfo, Table, Values};
use serde::{Deserialize, Serialize};

/// A model with no variables: only the exported functions' types matter here.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Nothing;

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct NoConfig;

impl Model for Nothing {
    type Config = NoConfig;
    type Error = std::convert::Infallible;
    const INFO: ModelInfo = ModelInfo {
        name: "test.nothing",
        identifier: "nothing",
        description: "no variables",
        default_experiment: (0.0, 1.0, 0.1),
    };

    fn declare(_: &NoConfig, _: &mut Table) -> Self {
        Nothing
    }

    fn initialize(&mut self, _: &mut Values, _: &mut Context) -> Result<(), Self::Error> {
        Ok(())
    }

    fn outputs(&mut self, _: &mut Values, _: &mut Context) -> Result<(), Self::Error> {
        Ok(())
    }

    fn step(&mut self, _: &mut Values, _: f64, _: &mut Context) -> Result<(), Self::Error> {
        Ok(())
    }
}

fmu_core::export_fmu!(Nothing);

use h::*;

/// `fmi2InstantiateTYPE` with fmu-core's own struct behind the callbacks pointer (a Rust type
/// of its own, so the pointers differ in name only): every other argument is the header's
/// type, and [`the_callback_struct_is_the_headers_one`] checks the struct field by field.
#[allow(non_camel_case_types)]
type InstantiateTYPE = Option<
    unsafe extern "C" fn(
        fmi2String,
        fmi2Type,
        fmi2String,
        fmi2String,
        *const fmu_core::abi::CallbackFunctions,
        fmi2Boolean,
        fmi2Boolean,
    ) -> fmi2Component,
>;

/// `name => TYPE`: coerces `fmi2_exports::name` to `h::TYPE` and lists the name.
macro_rules! header_typed {
    ($($name:ident => $ty:ident,)*) => {
        [$({
            let f: $ty = Some(fmi2_exports::$name);
            assert!(f.is_some());
            stringify!($name)
        }),*]
    };
}

#[test]
fn every_exported_function_has_the_header_type() {
    let checked = header_typed! {
        fmi2GetTypesPlatform => fmi2GetTypesPlatformTYPE,
        fmi2GetVersion => fmi2GetVersionTYPE,
        fmi2SetDebugLogging => fmi2SetDebugLoggingTYPE,
        fmi2Instantiate => InstantiateTYPE,
        fmi2FreeInstance => fmi2FreeInstanceTYPE,
        fmi2SetupExperiment => fmi2SetupExperimentTYPE,
        fmi2EnterInitializationMode => fmi2EnterInitializationModeTYPE,
        fmi2ExitInitializationMode => fmi2ExitInitializationModeTYPE,
        fmi2Terminate => fmi2TerminateTYPE,
        fmi2Reset => fmi2ResetTYPE,
        fmi2GetReal => fmi2GetRealTYPE,
        fmi2GetInteger => fmi2GetIntegerTYPE,
        fmi2GetBoolean => fmi2GetBooleanTYPE,
        fmi2GetString => fmi2GetStringTYPE,
        fmi2SetReal => fmi2SetRealTYPE,
        fmi2SetInteger => fmi2SetIntegerTYPE,
        fmi2SetBoolean => fmi2SetBooleanTYPE,
        fmi2SetString => fmi2SetStringTYPE,
        fmi2GetFMUstate => fmi2GetFMUstateTYPE,
        fmi2SetFMUstate => fmi2SetFMUstateTYPE,
        fmi2FreeFMUstate => fmi2FreeFMUstateTYPE,
        fmi2SerializedFMUstateSize => fmi2SerializedFMUstateSizeTYPE,
        fmi2SerializeFMUstate => fmi2SerializeFMUstateTYPE,
        fmi2DeSerializeFMUstate => fmi2DeSerializeFMUstateTYPE,
        fmi2GetDirectionalDerivative => fmi2GetDirectionalDerivativeTYPE,
        fmi2SetRealInputDerivatives => fmi2SetRealInputDerivativesTYPE,
        fmi2GetRealOutputDerivatives => fmi2GetRealOutputDerivativesTYPE,
        fmi2DoStep => fmi2DoStepTYPE,
        fmi2CancelStep => fmi2CancelStepTYPE,
        fmi2GetStatus => fmi2GetStatusTYPE,
        fmi2GetRealStatus => fmi2GetRealStatusTYPE,
        fmi2GetIntegerStatus => fmi2GetIntegerStatusTYPE,
        fmi2GetBooleanStatus => fmi2GetBooleanStatusTYPE,
        fmi2GetStringStatus => fmi2GetStringStatusTYPE,
    };
    let exported: Vec<String> = Func::ALL.iter().map(|f| f.c_name()).collect();
    assert_eq!(checked.len(), 34);
    assert_eq!(
        checked.to_vec(),
        exported,
        "the list follows Func::ALL, the 34 functions"
    );
}

/// fmu-core's `CallbackFunctions` has the headers' fields, in their order, of their types.
#[test]
fn the_callback_struct_is_the_headers_one() {
    fn as_header(c: fmu_core::abi::CallbackFunctions) -> h::fmi2CallbackFunctions {
        h::fmi2CallbackFunctions {
            logger: c.logger,
            allocateMemory: c.allocate_memory,
            freeMemory: c.free_memory,
            stepFinished: c.step_finished,
            componentEnvironment: c.component_environment,
        }
    }
    let _ = as_header;
    use std::mem::{align_of, offset_of, size_of};
    type Ours = fmu_core::abi::CallbackFunctions;
    type Theirs = h::fmi2CallbackFunctions;
    assert_eq!(size_of::<Ours>(), size_of::<Theirs>());
    assert_eq!(align_of::<Ours>(), align_of::<Theirs>());
    assert_eq!(offset_of!(Ours, logger), offset_of!(Theirs, logger));
    assert_eq!(
        offset_of!(Ours, allocate_memory),
        offset_of!(Theirs, allocateMemory)
    );
    assert_eq!(
        offset_of!(Ours, free_memory),
        offset_of!(Theirs, freeMemory)
    );
    assert_eq!(
        offset_of!(Ours, step_finished),
        offset_of!(Theirs, stepFinished)
    );
    assert_eq!(
        offset_of!(Ours, component_environment),
        offset_of!(Theirs, componentEnvironment)
    );
}
