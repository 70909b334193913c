//! The C types of the FMI 2.0 and FMI 3.0 headers, one submodule per standard, below both
//! ABIs and the helpers they share ([`crate::ffi`]); [`crate::abi`] and [`crate::abi3`] hand
//! them on under their own paths.

/// `fmi2TypesPlatform.h` and `fmi2FunctionTypes.h`.
pub mod fmi2 {
    use std::ffi::{c_char, c_int, c_uint, c_void};

    // The C enums fmi2Status, fmi2Type and fmi2StatusKind are `unsigned int` on the GCC/Clang ABI
    // (no negative items), as bindgen reads them from the FMI headers; tests/fmi2_signatures.rs
    // checks every exported function against those header types.
    /// `fmi2Status` (`fmi2OK` = 0 .. `fmi2Pending` = 5).
    pub type Fmi2Status = c_uint;
    /// `fmi2Boolean` (`fmi2False` = 0, `fmi2True` = 1).
    pub type Fmi2Boolean = c_int;
    /// `fmi2Type` (`fmi2ModelExchange` = 0, `fmi2CoSimulation` = 1).
    pub type Fmi2Type = c_uint;
    /// `fmi2StatusKind` of the `fmi2Get*Status` functions.
    pub type Fmi2StatusKind = c_uint;
    /// `fmi2String`: a NUL-terminated C string.
    pub type Fmi2String = *const c_char;
    /// `fmi2Component`: the instance handle (a `Box<Instance<M>>` behind the pointer).
    pub type Fmi2Component = *mut c_void;
    /// `fmi2ComponentEnvironment`: the importer's pointer, handed back to its logger.
    pub type Fmi2ComponentEnvironment = *mut c_void;
    /// `fmi2FMUstate`: a state handle (see [`crate::states`]).
    pub type Fmi2FmuState = *mut c_void;
    /// `fmi2ValueReference`.
    pub type Fmi2ValueReference = c_uint;

    /// `fmi2CallbackLogger` (variadic in C; called here with one `%s` argument).
    pub type Logger = unsafe extern "C" fn(
        Fmi2ComponentEnvironment,
        Fmi2String,
        Fmi2Status,
        Fmi2String,
        Fmi2String,
        ...
    );
    /// `fmi2CallbackAllocateMemory`.
    pub type AllocateMemory = unsafe extern "C" fn(usize, usize) -> *mut c_void;
    /// `fmi2CallbackFreeMemory`.
    pub type FreeMemory = unsafe extern "C" fn(*mut c_void);
    /// `fmi2StepFinished` (asynchronous steps; unused: steps are synchronous).
    pub type StepFinished = unsafe extern "C" fn(Fmi2ComponentEnvironment, Fmi2Status);

    /// `fmi2CallbackFunctions`.
    #[repr(C)]
    #[derive(Clone, Copy)]
    pub struct CallbackFunctions {
        /// Where log lines go (NULL: nowhere).
        pub logger: Option<Logger>,
        /// The importer's allocator (unused: the runtime allocates with Rust's).
        pub allocate_memory: Option<AllocateMemory>,
        /// The importer's deallocator (unused).
        pub free_memory: Option<FreeMemory>,
        /// Asynchronous step callback (unused).
        pub step_finished: Option<StepFinished>,
        /// Passed back as the logger's first argument.
        pub component_environment: Fmi2ComponentEnvironment,
    }
}

/// `fmi3PlatformTypes.h` and `fmi3FunctionTypes.h`.
pub mod fmi3 {
    use std::ffi::{c_char, c_uint, c_void};

    /// `fmi3LogMessageCallback`.
    pub type Fmi3LogMessage =
        unsafe extern "C" fn(*mut c_void, c_uint, *const c_char, *const c_char);

    // The C types of fmi3PlatformTypes.h and fmi3FunctionTypes.h; tests/fmi3_signatures.rs checks
    // every exported function against the headers' types.
    /// `fmi3Status` (`fmi3OK` = 0 .. `fmi3Fatal` = 4), an `unsigned int` enum on GCC/Clang.
    pub type Fmi3Status = c_uint;
    /// `fmi3Instance`: a `Box` of the instance behind the pointer.
    pub type Fmi3Instance = *mut c_void;
    /// `fmi3InstanceEnvironment`: the importer's pointer, handed back to its callbacks.
    pub type Fmi3InstanceEnvironment = *mut c_void;
    /// `fmi3FMUState`: a state handle (see [`crate::states`]).
    pub type Fmi3FmuState = *mut c_void;
    /// `fmi3ValueReference`.
    pub type Fmi3ValueReference = u32;
    /// `fmi3String`.
    pub type Fmi3String = *const c_char;
    /// `fmi3Binary`.
    pub type Fmi3Binary = *const u8;
    /// `fmi3DependencyKind`.
    pub type Fmi3DependencyKind = c_uint;
    /// `fmi3IntervalQualifier`.
    pub type Fmi3IntervalQualifier = c_uint;
    /// `fmi3LogMessageCallback` (NULL: no logging).
    pub type Fmi3LogMessageCallback = Option<Fmi3LogMessage>;
    /// `fmi3IntermediateUpdateCallback` (unused: providesIntermediateUpdate="false").
    pub type Fmi3IntermediateUpdateCallback =
        Option<unsafe extern "C" fn(*mut c_void, f64, bool, bool, bool, bool, *mut bool, *mut f64)>;
    /// `fmi3ClockUpdateCallback` (Scheduled Execution, refused).
    pub type Fmi3ClockUpdateCallback = Option<unsafe extern "C" fn(*mut c_void)>;
    /// `fmi3LockPreemptionCallback` and `fmi3UnlockPreemptionCallback` (Scheduled Execution).
    pub type Fmi3PreemptionCallback = Option<unsafe extern "C" fn()>;
}
