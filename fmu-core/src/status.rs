//! `fmi2Status` and the lifecycle states of an instance (FMI 2.0 section 4.2.4).

/// `fmi2Status`, with the numeric values of `fmi2FunctionTypes.h`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(i32)]
pub enum Status {
    /// `fmi2OK`.
    Ok = 0,
    /// `fmi2Warning`.
    Warning = 1,
    /// `fmi2Discard`.
    Discard = 2,
    /// `fmi2Error`.
    Error = 3,
    /// `fmi2Fatal`.
    Fatal = 4,
    /// `fmi2Pending`.
    Pending = 5,
}

/// Where an instance is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Lifecycle {
    /// After `fmi2Instantiate` or `fmi2Reset`.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode,
    /// Ready for `fmi2DoStep`.
    StepComplete,
    /// After `fmi2Terminate`.
    Terminated,
    /// After a call returned fmi2Error: only SetFMUstate, Reset and FreeInstance lead out.
    Error,
    /// After a panic: only FreeInstance.
    Fatal,
}

macro_rules! functions {
    ($($name:ident),* $(,)?) => {
        /// The 34 functions of the FMI 2.0 CS API (for the state table and log lines).
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum Func {
            $(
                #[doc = concat!("`fmi2", stringify!($name), "`.")]
                $name
            ),*
        }

        impl Func {
            /// Every function, for tests and the importer's symbol check.
            pub const ALL: [Func; 34] = [$(Func::$name),*];
        }
    };
}

functions!(
    GetTypesPlatform,
    GetVersion,
    SetDebugLogging,
    Instantiate,
    FreeInstance,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFMUstate,
    SetFMUstate,
    FreeFMUstate,
    SerializedFMUstateSize,
    SerializeFMUstate,
    DeSerializeFMUstate,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
);

impl Func {
    /// The C name, e.g. `fmi2DoStep`.
    pub fn c_name(self) -> String {
        format!("fmi2{self:?}")
    }

    /// Whether the function may be called in `state` (FMI 2.0 CS state table, with the error
    /// state as strict as section 2.1.3 asks: only SetFMUstate, Reset and FreeInstance leave
    /// it; FreeFMUstate, DeSerializeFMUstate and SetDebugLogging are harmless there).
    pub fn allowed_in(self, state: Lifecycle) -> bool {
        use Func::*;
        use Lifecycle as L;
        let live = matches!(
            state,
            L::Instantiated | L::InitializationMode | L::StepComplete | L::Terminated
        );
        match self {
            GetTypesPlatform | GetVersion | FreeInstance => true,
            Instantiate => false,
            SetDebugLogging | Reset => state != L::Fatal,
            SetupExperiment | EnterInitializationMode => state == L::Instantiated,
            ExitInitializationMode => state == L::InitializationMode,
            Terminate | DoStep => state == L::StepComplete,
            GetReal | GetInteger | GetBoolean | GetString => {
                matches!(
                    state,
                    L::InitializationMode | L::StepComplete | L::Terminated
                )
            }
            SetReal | SetInteger | SetBoolean | SetString => matches!(
                state,
                L::Instantiated | L::InitializationMode | L::StepComplete
            ),
            GetFMUstate | SerializedFMUstateSize | SerializeFMUstate => live,
            SetFMUstate | FreeFMUstate | DeSerializeFMUstate => live || state == L::Error,
            GetStatus | GetRealStatus | GetIntegerStatus | GetBooleanStatus | GetStringStatus => {
                matches!(state, L::StepComplete | L::Terminated)
            }
            // Not supported by shoal (capability flags say so): always an error.
            GetDirectionalDerivative
            | SetRealInputDerivatives
            | GetRealOutputDerivatives
            | CancelStep => false,
        }
    }
}
