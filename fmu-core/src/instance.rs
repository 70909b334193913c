//! One FMU instance in safe Rust: the FMI 2.0 and FMI 3.0 state machines, value-reference
//! dispatch (scalars for FMI 2.0, whole blocks for FMI 3.0), steps and snapshots. The C ABI
//! layers ([`crate::abi`], [`crate::abi3`]) only convert pointers and forward the log lines
//! collected here to the importer's logger.

use std::ffi::CString;
use std::path::PathBuf;

use model_description::{Causality, Variability};

use crate::config::ExportConfig;
use crate::fmi3::{self, Fmi3Type};
use crate::log::{Filter, Level};
use crate::model::ResourceError;
use crate::model::{Context, Model, Resources};
use crate::snapshot::{Core, Snapshot};
use crate::state_format::StateError;
use crate::states::{Handle, Registry};
use crate::status::{Func, Lifecycle, Standard, Status};
use crate::table::{
    Block, Scalar, Storage, Table, TableError, ValueError, Values, check_integer, check_real,
};

/// Why `fmi2Instantiate` or `fmi3InstantiateCoSimulation` refuses: the resource location, the
/// configuration file, or a GUID of another export, with the values compared.
#[derive(Debug, thiserror::Error)]
pub enum InstanceError {
    /// The resource location or a resource file.
    #[error(transparent)]
    Resource(#[from] ResourceError),
    /// `resources/config.json` is not a configuration of this model.
    #[error("resources/{}: {source}", crate::resources::CONFIG_FILE)]
    Config {
        /// The parser's reason, with the line and column.
        source: serde_json::Error,
    },
    /// A start value of `resources/config.json` the table refuses.
    #[error("resources/{}: {source}", crate::resources::CONFIG_FILE)]
    Declare {
        /// The start value's variable and why.
        #[from]
        source: TableError,
    },
    /// No resource location, and a GUID that is not the default configuration's.
    #[error(
        "{guid_name} mismatch: {location_arg} is NULL, so this binary assumed its default configuration {config} ({guid_name} {expected}), but the importer passed {passed}: pass the FMU's resources location"
    )]
    DefaultGuid {
        /// `GUID` or `instantiationToken`.
        guid_name: &'static str,
        /// `fmuResourceLocation` or `resourcePath`.
        location_arg: &'static str,
        /// The default configuration, as JSON.
        config: String,
        /// Its GUID.
        expected: String,
        /// The importer's.
        passed: String,
    },
    /// A GUID that is not the configuration's.
    #[error(
        "{guid_name} mismatch: the importer passed {passed}, but this binary with configuration {config} expects {expected} (is modelDescription.xml from another export?)"
    )]
    Guid {
        /// `GUID` or `instantiationToken`.
        guid_name: &'static str,
        /// The configuration, as JSON.
        config: String,
        /// Its GUID.
        expected: String,
        /// The importer's.
        passed: String,
    },
    /// The model could not load its resources.
    #[error("{message}")]
    Load {
        /// The model's message.
        message: String,
    },
}

/// What an FMI 3.0 value reference names.
#[derive(Debug, Clone, Copy)]
enum Fmi3Variable {
    /// A table block (its index).
    Block(usize),
    /// The independent variable `time`.
    Time,
}

/// Results of a call: `Err` carries the status to return (the log line is already queued).
pub type CallResult<T> = Result<T, Status>;

/// One instance.
pub struct Instance<M: Model> {
    /// `instanceName`, prefixed to log lines.
    pub name: CString,
    guid: String,
    table: Table,
    core: Core<M>,
    /// The state right after instantiation, for `fmi2Reset`.
    initial: Core<M>,
    filter: Filter,
    /// Log lines not yet forwarded to the importer.
    pending: Vec<(Level, String)>,
    /// Keeps the strings `fmi2GetString` returned alive until the next call.
    pub string_cache: Vec<CString>,
    /// Unique in the process: the owner recorded in this instance's states.
    id: u64,
    /// The FMU states handed out and not yet freed.
    states: Registry<M>,
    /// The standard it was instantiated through: names its functions in log lines.
    standard: Standard,
}

/// A getter or setter may name a variable more than once, but a call with more values than this
/// many per variable of the FMU is a corrupted `nvr`.
const MAX_VALUES_PER_VARIABLE: usize = 16;

/// Relative tolerance when comparing a master's communication point with the instance's time.
const TIME_TOLERANCE: f64 = 1e-9;

impl<M: Model> Instance<M> {
    /// `fmi2Instantiate`: reads the configuration from `resources/config.json` (the defaults when
    /// the location is NULL), checks the GUID, loads the model's resources.
    pub fn new(
        name: &str,
        guid: &str,
        resource_location: Option<&str>,
        logging_on: bool,
    ) -> Result<Self, InstanceError> {
        let dir = match resource_location {
            Some(uri) => Some(crate::resources::uri_to_path(uri)?),
            None => None,
        };
        Self::open(name, guid, dir, logging_on, Standard::Fmi2)
    }

    /// `fmi3InstantiateCoSimulation`: as [`Instance::new`], with the instantiation token (the
    /// same GUID) and `resourcePath`, a native directory path where FMI 2.0 has a URI.
    pub fn new_fmi3(
        name: &str,
        instantiation_token: &str,
        resource_path: Option<&str>,
        logging_on: bool,
    ) -> Result<Self, InstanceError> {
        let dir = resource_path.map(PathBuf::from);
        Self::open(name, instantiation_token, dir, logging_on, Standard::Fmi3)
    }

    fn open(
        name: &str,
        guid: &str,
        dir: Option<PathBuf>,
        logging_on: bool,
        standard: Standard,
    ) -> Result<Self, InstanceError> {
        let (location_arg, guid_name) = match standard {
            Standard::Fmi2 => ("fmuResourceLocation", "GUID"),
            Standard::Fmi3 => ("resourcePath", "instantiationToken"),
        };
        let resources = Resources { dir };
        let config: ExportConfig<M> = match resources.dir() {
            Some(_) => {
                let bytes = resources.read(crate::resources::CONFIG_FILE)?;
                serde_json::from_slice(&bytes).map_err(|source| InstanceError::Config { source })?
            }
            None => ExportConfig::default(),
        };
        let (table, mut model) = config.declare()?;
        let expected = crate::guid::guid::<M>(&config, &table);
        if guid != expected && resources.dir().is_none() {
            return Err(InstanceError::DefaultGuid {
                guid_name,
                location_arg,
                config: serde_json::to_string(&config).unwrap_or_default(),
                expected,
                passed: guid.to_owned(),
            });
        }
        if guid != expected {
            return Err(InstanceError::Guid {
                guid_name,
                config: serde_json::to_string(&config).unwrap_or_default(),
                expected,
                passed: guid.to_owned(),
            });
        }
        model.load(&resources).map_err(|e| InstanceError::Load {
            message: e.to_string(),
        })?;
        let core = Core {
            lifecycle: Lifecycle::Instantiated,
            time: 0.0,
            stop_time: None,
            values: table.start_values(),
            dirty: true,
            model,
        };
        Ok(Instance {
            name: CString::new(name.replace('\0', " ")).unwrap_or_default(),
            guid: expected,
            table,
            initial: core.clone(),
            core,
            filter: Filter::new(logging_on),
            pending: Vec::new(),
            string_cache: Vec::new(),
            id: crate::states::next_instance_id(),
            states: Registry::default(),
            standard,
        })
    }

    /// The standard the instance was instantiated through.
    pub fn standard(&self) -> Standard {
        self.standard
    }

    /// `func` as this instance's standard names it (see [`Func::in_standard`]).
    fn func(&self, func: Func) -> Func {
        func.in_standard(self.standard)
    }

    /// Where the instance is in the FMI 2.0 state machine.
    pub fn lifecycle(&self) -> Lifecycle {
        self.core.lifecycle
    }

    /// The current communication point (s).
    pub fn time(&self) -> f64 {
        self.core.time
    }

    /// The variable table of this instance's configuration.
    pub fn table(&self) -> &Table {
        &self.table
    }

    /// The current values of all variables.
    pub fn values(&self) -> &Values {
        &self.core.values
    }

    /// The model (its internal state).
    pub fn model(&self) -> &M {
        &self.core.model
    }

    /// Queues a log line if the filter lets it through.
    pub fn log(&mut self, level: Level, message: String) {
        if self.filter.passes(level) {
            self.pending.push((level, message));
        }
    }

    /// The queued log lines, oldest first, removing them.
    pub fn drain_log(&mut self) -> Vec<(Level, String)> {
        std::mem::take(&mut self.pending)
    }

    /// Fails a call: logs one line naming the function, moves to the error state.
    pub fn fail(&mut self, func: Func, message: impl AsRef<str>) -> Status {
        let name = self.func(func).c_name();
        self.log(Level::Error, format!("{name}: {}", message.as_ref()));
        if self.core.lifecycle != Lifecycle::Fatal {
            self.core.lifecycle = Lifecycle::Error;
        }
        Status::Error
    }

    /// A panic inside a call: the instance is unusable from now on.
    pub fn fatal(&mut self, func: Func, panic_message: &str) -> Status {
        self.core.lifecycle = Lifecycle::Fatal;
        let (name, free) = (
            self.func(func).c_name(),
            self.func(Func::FreeInstance).c_name(),
        );
        self.log(
            Level::Fatal,
            format!(
                "{name}: the model panicked: {panic_message}; the instance is unusable, only {free} is possible"
            ),
        );
        Status::Fatal
    }

    /// Checks that `func` may be called now.
    pub fn enter(&mut self, func: Func) -> CallResult<()> {
        let state = self.core.lifecycle;
        if self.func(func).allowed_in(state) {
            Ok(())
        } else {
            let state = state.name(self.standard);
            Err(self.fail(func, format!("not allowed in state {state}")))
        }
    }

    /// Forwards a model's messages; `Warning` if any was a warning.
    fn absorb(&mut self, ctx: Context) -> Status {
        let mut status = Status::Ok;
        for (level, message) in ctx.messages {
            if level == Level::Warning {
                status = Status::Warning;
            }
            self.log(level, message);
        }
        status
    }

    /// Runs a model callback with a context, turning its error into a failed call.
    fn with_model(
        &mut self,
        func: Func,
        f: impl FnOnce(&mut M, &mut Values, &mut Context) -> Result<(), M::Error>,
    ) -> CallResult<Status> {
        let mut ctx = Context::new(self.core.time);
        let result = f(&mut self.core.model, &mut self.core.values, &mut ctx);
        let status = self.absorb(ctx);
        match result {
            Ok(()) => Ok(status),
            Err(e) => Err(self.fail(func, e.to_string())),
        }
    }

    /// Brings outputs up to date before values are read.
    fn refresh(&mut self, func: Func) -> CallResult<Status> {
        if !self.core.dirty {
            return Ok(Status::Ok);
        }
        let init = self.core.lifecycle == Lifecycle::InitializationMode;
        let status = self.with_model(func, |m, v, ctx| {
            if init {
                m.initialize(v, ctx)?;
            }
            m.outputs(v, ctx)
        })?;
        if init {
            self.reachable(func, || "initialisation".to_owned())?;
        }
        if let Some(e) = self.non_finite_output() {
            return Err(self.fail(func, e));
        }
        self.core.dirty = false;
        Ok(status)
    }

    /// Refuses a model state that [`Model::check_state`] would refuse in a stored state: the call
    /// that reached it (initialisation, a step) fails instead, so that every state
    /// GetFMUState hands out can be restored (by this instance, or by another after
    /// DeserializeFMUState).
    fn reachable(&mut self, func: Func, what: impl FnOnce() -> String) -> CallResult<()> {
        match self.core.model.check_state(&self.core.values) {
            Ok(()) => Ok(()),
            Err(e) => {
                let message = format!("{} left a state this FMU cannot continue from: {e}", what());
                Err(self.fail(func, message))
            }
        }
    }

    /// The first Real output that overflowed (NaN or infinite where the model did not declare
    /// infinity meaningful), named: the importer gets fmi2Error instead of an inf with fmi2OK.
    fn non_finite_output(&self) -> Option<String> {
        let real = &self.core.values.real;
        self.table
            .blocks
            .iter()
            .filter(|b| b.causality == Causality::Output && b.kind.storage() == Storage::Real)
            .find_map(|b| {
                let values = &real[b.slot..b.slot + b.len()];
                let j = values
                    .iter()
                    .position(|x| !(x.is_finite() || b.may_be_infinite && x.is_infinite()))?;
                Some(format!(
                    "output \"{}\" is {} at t = {} s: an overflow (inputs or parameters too large?)",
                    b.name(j),
                    values[j],
                    self.core.time
                ))
            })
    }

    /// `fmi2SetDebugLogging`.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> CallResult<Status> {
        self.enter(Func::SetDebugLogging)?;
        match self.filter.set(on, categories) {
            Ok(()) => Ok(Status::Ok),
            Err(e) => Err(self.fail(Func::SetDebugLogging, e.to_string())),
        }
    }

    /// `fmi2SetupExperiment`.
    pub fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> CallResult<Status> {
        let f = Func::SetupExperiment;
        self.enter(f)?;
        self.experiment(f, start, stop, tolerance)
    }

    /// `fmi3EnterInitializationMode`: FMI 2.0's `fmi2SetupExperiment` and
    /// `fmi2EnterInitializationMode` in one call, with the same checks.
    pub fn enter_initialization_mode_at(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> CallResult<Status> {
        let f = Func::EnterInitializationMode;
        self.enter(f)?;
        self.experiment(f, start, stop, tolerance)?;
        self.enter_initialization_mode()
    }

    /// The experiment's times, checked before any is stored.
    fn experiment(
        &mut self,
        f: Func,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> CallResult<Status> {
        if !start.is_finite() {
            return Err(self.fail(f, format!("startTime {start} is not finite")));
        }
        if let Some(stop) = stop
            && !(stop.is_finite() && stop >= start)
        {
            return Err(self.fail(
                f,
                format!("stopTime {stop} is not a finite time at or after startTime {start}"),
            ));
        }
        if let Some(tol) = tolerance
            && !(tol.is_finite() && tol > 0.0)
        {
            return Err(self.fail(f, format!("tolerance {tol} is not positive")));
        }
        self.core.time = start;
        self.core.stop_time = stop;
        Ok(Status::Ok)
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> CallResult<Status> {
        self.enter(Func::EnterInitializationMode)?;
        self.core.lifecycle = Lifecycle::InitializationMode;
        self.core.dirty = true;
        Ok(Status::Ok)
    }

    /// `fmi2ExitInitializationMode`: initialises the model and computes the outputs.
    pub fn exit_initialization_mode(&mut self) -> CallResult<Status> {
        let f = Func::ExitInitializationMode;
        self.enter(f)?;
        // Parameters are final now: initialise from them whatever was read before.
        self.core.dirty = true;
        let status = self.refresh(f)?;
        self.core.lifecycle = Lifecycle::StepComplete;
        Ok(status)
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> CallResult<Status> {
        self.enter(Func::Terminate)?;
        self.core.lifecycle = Lifecycle::Terminated;
        Ok(Status::Ok)
    }

    /// `fmi2Reset`: back to the state right after instantiation.
    pub fn reset(&mut self) -> CallResult<Status> {
        self.enter(Func::Reset)?;
        self.core = self.initial.clone();
        self.string_cache.clear();
        Ok(Status::Ok)
    }

    /// Finds the variable of `vr` and checks that `func` reads or writes its storage.
    fn variable(&mut self, func: Func, vr: u32, storage: Storage) -> CallResult<(usize, usize)> {
        let Some((index, j)) = self.table.lookup(vr) else {
            let n = self.table.variable_count();
            return Err(self.fail(
                func,
                format!(
                    "unknown value reference {vr} (this FMU has 0..={})",
                    n.saturating_sub(1)
                ),
            ));
        };
        let block = &self.table.blocks[index];
        if block.kind.storage() != storage {
            let msg = format!(
                "value reference {vr} is {} variable \"{}\", not {storage:?}",
                block.kind.type_name(),
                block.name(j)
            );
            return Err(self.fail(func, msg));
        }
        Ok((index, j))
    }

    /// The first argument check of every getter and setter, before a value reference is read or
    /// anything allocated: the state, and a sane number of values. A garbage `nvr` (say 2^40) is
    /// an fmi2Error with a log line, never an allocation failure or a slice past the address space.
    pub fn check_count(&mut self, func: Func, nvr: usize) -> CallResult<()> {
        self.check_count_of(func, "nvr", nvr)
    }

    /// [`Instance::check_count`] for a count the log line calls `what` (FMI 3.0's
    /// `nValueReferences` and `nValues`).
    pub fn check_count_of(&mut self, func: Func, what: &str, n: usize) -> CallResult<()> {
        self.enter(func)?;
        let variables = self.table.variable_count() as usize;
        if n > MAX_VALUES_PER_VARIABLE.saturating_mul(variables.max(1)) {
            return Err(self.fail(
                func,
                format!(
                    "{what} = {n}, but this FMU has {variables} variables: more than {MAX_VALUES_PER_VARIABLE} values per variable in one call is refused as a corrupted {what}"
                ),
            ));
        }
        Ok(())
    }

    /// The second check: every value reference exists and has the function's type (so the
    /// buffers allocated afterwards are for a call that can succeed).
    pub fn check_references(
        &mut self,
        func: Func,
        storage: Storage,
        vrs: &[u32],
    ) -> CallResult<()> {
        for &vr in vrs {
            self.variable(func, vr, storage)?;
        }
        Ok(())
    }

    /// `fmi2GetReal` and friends.
    pub fn get<T: Scalar>(
        &mut self,
        func: Func,
        storage: Storage,
        vrs: &[u32],
        out: &mut [T],
    ) -> CallResult<Status> {
        self.enter(func)?;
        let status = self.fresh(func)?;
        for (k, &vr) in vrs.iter().enumerate() {
            let (b, j) = self.variable(func, vr, storage)?;
            out[k] = T::storage(&self.core.values)[self.table.blocks[b].slot + j].clone();
        }
        Ok(status)
    }

    /// `fmi2SetReal` and friends: checks causality, the state and the value. Every value is
    /// checked before any is written, so a refused call changes nothing.
    pub fn set<T: Scalar>(
        &mut self,
        func: Func,
        storage: Storage,
        vrs: &[u32],
        values: &[T],
        check: impl Fn(&Block, &Table, &T) -> Result<(), ValueError>,
    ) -> CallResult<Status> {
        self.enter(func)?;
        for (&vr, value) in vrs.iter().zip(values) {
            let (b, j) = self.variable(func, vr, storage)?;
            self.admissible(func, b, j, value, &check)?;
        }
        for (&vr, value) in vrs.iter().zip(values) {
            let (b, j) = self.table.lookup(vr).expect("checked above");
            self.store(b, j, value);
        }
        self.core.dirty = true;
        Ok(Status::Ok)
    }

    /// The checks of a setter for element `j` of block `b`: causality and state, then `check`
    /// (range, NaN, enumeration items).
    fn admissible<T: Scalar>(
        &mut self,
        func: Func,
        b: usize,
        j: usize,
        value: &T,
        check: &impl Fn(&Block, &Table, &T) -> Result<(), ValueError>,
    ) -> CallResult<()> {
        let state = self.core.lifecycle;
        let block = &self.table.blocks[b];
        // Named only on failure: formatting a name costs more than setting the value (a
        // flock.fmu of 20 agents has 320 inputs to set every step).
        let name = || block.name(j);
        let settable = match (block.causality, block.variability) {
            (Causality::Input, _) => Ok(()),
            (Causality::Parameter, Variability::Tunable) => Ok(()),
            (Causality::Parameter, _) if state != Lifecycle::StepComplete => Ok(()),
            (Causality::Parameter, _) => Err(format!(
                "\"{}\" is a fixed parameter: it cannot change after initialization",
                name()
            )),
            (c, _) => Err(format!(
                "\"{}\" has causality {c}: only parameters and inputs can be set",
                name()
            )),
        };
        let checked = settable.and_then(|()| {
            check(block, &self.table, value).map_err(|e| format!("\"{}\": {e}", name()))
        });
        checked.map_err(|e| self.fail(func, e))
    }

    /// Writes element `j` of block `b` (after [`Instance::admissible`]).
    fn store<T: Scalar>(&mut self, b: usize, j: usize, value: &T) {
        let slot = self.table.blocks[b].slot + j;
        T::storage_mut(&mut self.core.values)[slot] = value.clone();
    }

    /// Outputs up to date for a read, except in Instantiated, where FMI 3.0 getters return the
    /// start values (or what was set) and the model must not run before initialisation.
    fn fresh(&mut self, func: Func) -> CallResult<Status> {
        if self.core.lifecycle == Lifecycle::Instantiated {
            return Ok(Status::Ok);
        }
        self.refresh(func)
    }

    /// The variable an FMI 3.0 value reference names, checked to be of type `ty`: a block's
    /// `first_vr` (the others address elements, which FMI 3.0 cannot), or the independent
    /// variable `time` that FMI 3.0 adds after the table's references.
    fn array(&mut self, func: Func, vr: u32, ty: Fmi3Type) -> CallResult<Fmi3Variable> {
        if vr == fmi3::time_value_reference(&self.table) {
            if ty != Fmi3Type::Float64 {
                let msg = format!(
                    "value reference {vr} is Float64 variable \"{}\" (the independent variable), not {}",
                    fmi3::TIME,
                    ty.name()
                );
                return Err(self.fail(func, msg));
            }
            return Ok(Fmi3Variable::Time);
        }
        let Some((b, j)) = self.table.lookup(vr) else {
            let n = self.table.variable_count();
            return Err(self.fail(
                func,
                format!(
                    "unknown value reference {vr} (this FMU's value references go up to {n}, that of \"{}\")",
                    fmi3::TIME
                ),
            ));
        };
        let block = &self.table.blocks[b];
        if j != 0 {
            let msg = format!(
                "unknown value reference {vr}: it is inside array variable \"{}\" (value reference {}, {} elements), and FMI 3.0 reads and writes a variable whole, by its own value reference",
                fmi3::variable_name(block),
                block.first_vr,
                block.len()
            );
            return Err(self.fail(func, msg));
        }
        if Fmi3Type::of(&block.kind) != ty {
            let msg = format!(
                "value reference {vr} is {} variable \"{}\", not {}",
                fmi3::type_description(block),
                fmi3::variable_name(block),
                ty.name()
            );
            return Err(self.fail(func, msg));
        }
        Ok(Fmi3Variable::Block(b))
    }

    /// The number of values of an FMI 3.0 variable.
    fn count(&self, v: Fmi3Variable) -> usize {
        match v {
            Fmi3Variable::Block(b) => self.table.blocks[b].len(),
            Fmi3Variable::Time => 1,
        }
    }

    /// The FMI 3.0 checks of a getter or setter before any value moves: every value reference
    /// names a whole variable of type `ty`, and `n_values` is the number of their elements.
    pub fn check_arrays(
        &mut self,
        func: Func,
        ty: Fmi3Type,
        vrs: &[u32],
        n_values: usize,
    ) -> CallResult<()> {
        let mut total = 0usize;
        for &vr in vrs {
            let v = self.array(func, vr, ty)?;
            total += self.count(v);
        }
        if total != n_values {
            return Err(self.fail(
                func,
                format!(
                    "nValues = {n_values}, but the {} value references name variables of {total} values in all (an array counts every element)",
                    vrs.len()
                ),
            ));
        }
        Ok(())
    }

    /// An FMI 3.0 value reference of a type shoal has no variable of (Float32, Int8, Binary,
    /// Clock, ...): refused, naming what the reference is.
    pub fn refuse_type(&mut self, func: Func, vr: u32, wanted: &str) -> Status {
        let msg = match self.table.lookup(vr) {
            _ if vr == fmi3::time_value_reference(&self.table) => format!(
                "value reference {vr} is Float64 variable \"{}\" (the independent variable), not {wanted} (this FMU has no {wanted} variables)",
                fmi3::TIME
            ),
            Some((b, 0)) => {
                let block = &self.table.blocks[b];
                format!(
                    "value reference {vr} is {} variable \"{}\", not {wanted} (this FMU has no {wanted} variables)",
                    fmi3::type_description(block),
                    fmi3::variable_name(block)
                )
            }
            _ => format!("unknown value reference {vr} (this FMU has no {wanted} variables)"),
        };
        self.fail(func, msg)
    }

    /// `fmi3GetFloat64` and friends: `vrs` name whole variables, `out` receives their elements
    /// one variable after the other, each in row-major order.
    pub fn get_arrays<T: Scalar>(
        &mut self,
        func: Func,
        ty: Fmi3Type,
        vrs: &[u32],
        out: &mut [T],
    ) -> CallResult<Status> {
        self.enter(func)?;
        self.check_arrays(func, ty, vrs, out.len())?;
        let status = self.fresh(func)?;
        let time_vr = fmi3::time_value_reference(&self.table);
        let mut k = 0;
        for &vr in vrs {
            if vr == time_vr {
                // check_arrays let `time` through for Float64 only, so T is f64 here.
                if let Some(x) = (&mut out[k] as &mut dyn std::any::Any).downcast_mut::<f64>() {
                    *x = self.core.time;
                }
                k += 1;
                continue;
            }
            let (b, _) = self.table.lookup(vr).expect("checked by check_arrays");
            let block = &self.table.blocks[b];
            let n = block.len();
            out[k..k + n].clone_from_slice(&T::storage(&self.core.values)[block.slot..][..n]);
            k += n;
        }
        Ok(status)
    }

    /// `fmi3SetFloat64` and friends: the checks of [`Instance::set`] for every element.
    pub fn set_arrays<T: Scalar>(
        &mut self,
        func: Func,
        ty: Fmi3Type,
        vrs: &[u32],
        values: &[T],
        check: impl Fn(&Block, &Table, &T) -> Result<(), ValueError>,
    ) -> CallResult<Status> {
        self.enter(func)?;
        self.check_arrays(func, ty, vrs, values.len())?;
        if vrs.contains(&fmi3::time_value_reference(&self.table)) {
            let msg = format!(
                "\"{}\" is the independent variable: FMI 3.0 forbids setting it (its value comes from fmi3EnterInitializationMode and fmi3DoStep)",
                fmi3::TIME
            );
            return Err(self.fail(func, msg));
        }
        // Every value is checked before any is written: a refused call changes nothing.
        let table = &self.table;
        let elements: Vec<(usize, usize)> = vrs
            .iter()
            .flat_map(|&vr| {
                let (b, _) = table.lookup(vr).expect("checked by check_arrays");
                (0..table.blocks[b].len()).map(move |j| (b, j))
            })
            .collect();
        for (&(b, j), value) in elements.iter().zip(values) {
            self.admissible(func, b, j, value, &check)?;
        }
        for (&(b, j), value) in elements.iter().zip(values) {
            self.store(b, j, value);
        }
        self.core.dirty = true;
        Ok(Status::Ok)
    }

    /// `fmi2DoStep` from `t` by `h` seconds.
    pub fn do_step(&mut self, t: f64, h: f64) -> CallResult<Status> {
        let f = Func::DoStep;
        self.enter(f)?;
        if !(h.is_finite() && h > 0.0) {
            return Err(self.fail(
                f,
                format!("communicationStepSize {h} must be positive and finite"),
            ));
        }
        let now = self.core.time;
        if !t.is_finite() || (t - now).abs() > TIME_TOLERANCE * (1.0 + now.abs()) {
            return Err(self.fail(
                f,
                format!("currentCommunicationPoint {t} does not match the instance's time {now}"),
            ));
        }
        // Far from 0 a double cannot hold t + h: at t = 1e20 s, t + 0.01 is t. The models keep
        // their own time relative to the start (so a start at 1e9 s computes what a start at 0
        // does), but the communication points must still advance by about h.
        let advanced = (t + h) - t;
        if (advanced - h).abs() > 0.5 * h {
            let spacing = f64::from_bits(t.abs().to_bits() + 1) - t.abs();
            return Err(self.fail(
                f,
                format!(
                    "communicationStepSize {h} s cannot be resolved at t = {t} s (doubles there are {spacing} s apart, the step would advance the time by {advanced} s): start the experiment nearer t = 0 s or take longer steps"
                ),
            ));
        }
        if let Some(stop) = self.core.stop_time
            && t + h - stop > TIME_TOLERANCE * (1.0 + stop.abs())
        {
            return Err(self.fail(
                f,
                format!("a step from {t} by {h} s would pass the stopTime {stop}"),
            ));
        }
        // No refresh of the outputs first: a step never reads what Model::outputs writes
        // (Model::step), and the step makes any outputs computed now stale.
        // Computing them here would double the output cost of every importer that sets
        // inputs, steps and then reads (flock.fmu's lambda2 alone is ~47 ms at 1000 agents):
        // the next read computes the step's outputs once, whatever was set before the step.
        let mut ctx = Context::new(t);
        let result = self.core.model.step(&mut self.core.values, h, &mut ctx);
        let status = self.absorb(ctx);
        if let Err(e) = result {
            return Err(self.fail(f, format!("step from t = {t} s by {h} s failed: {e}")));
        }
        self.reachable(f, || format!("the step from t = {t} s by {h} s"))?;
        self.core.time = t + h;
        self.core.dirty = true;
        Ok(status)
    }

    /// `fmi2GetFMUstate`: a copy of the whole state.
    pub fn snapshot(&mut self, func: Func) -> CallResult<Snapshot<M>> {
        self.enter(func)?;
        Ok(Snapshot {
            magic: crate::states::magic::<M>(),
            guid: self.guid.clone(),
            instance: self.id,
            core: self.core.clone(),
        })
    }

    /// `fmi2SetFMUstate`: restores a state this instance handed out.
    pub fn restore(&mut self, snapshot: &Snapshot<M>) -> CallResult<Status> {
        let f = Func::SetFMUstate;
        self.enter(f)?;
        if snapshot.magic != crate::states::magic::<M>() || snapshot.guid != self.guid {
            return Err(self.fail(
                f,
                "the FMU state was not taken from an instance of this FMU",
            ));
        }
        let mut core = snapshot.core.clone();
        core.model.rebind(&self.core.model);
        self.core = core;
        Ok(Status::Ok)
    }

    /// `fmi2SerializeFMUstate`: the state's bytes (see `state_format`).
    pub fn serialize(&mut self, func: Func, snapshot: &Snapshot<M>) -> CallResult<Vec<u8>> {
        self.enter(func)?;
        if snapshot.magic != crate::states::magic::<M>() {
            return Err(self.fail(
                func,
                "the FMU state pointer is not an FMU state of this FMU",
            ));
        }
        match crate::state_format::encode(&snapshot.guid, &snapshot.core) {
            Ok(bytes) => Ok(bytes),
            Err(e) => Err(self.fail(func, e.to_string())),
        }
    }

    /// Decodes a serialised state and checks it as parameters and inputs are checked when set,
    /// so that a crafted state (say, with its checksum recomputed) cannot carry what `fmi2SetReal`
    /// refuses, such as a period of 1e-300 s that would make the next step run for ever.
    pub fn deserialize(&mut self, bytes: &[u8]) -> CallResult<Snapshot<M>> {
        let f = Func::DeSerializeFMUstate;
        self.enter(f)?;
        let admitted =
            crate::state_format::decode::<M>(&self.guid, bytes).and_then(|core| self.admit(core));
        match admitted {
            Ok(core) => Ok(Snapshot {
                magic: crate::states::magic::<M>(),
                guid: self.guid.clone(),
                instance: self.id,
                core,
            }),
            Err(e) => Err(self.fail(f, e.to_string())),
        }
    }

    /// A decoded state's core, with this instance's handles, if everything in it is in range.
    fn admit(&self, mut core: Core<M>) -> Result<Core<M>, StateError> {
        // Only a state this standard's GetFMUState could have taken: never one in Fatal (where
        // nothing but FreeInstance works, not even Reset), nor for FMI 2.0 one in Error.
        let get = self.func(Func::GetFMUstate);
        if !get.allowed_in(core.lifecycle) {
            return Err(StateError::Lifecycle {
                state: core.lifecycle.name(self.standard),
                get: get.c_name(),
            });
        }
        core.model.rebind(&self.core.model);
        let (have, want) = (&core.values, &self.initial.values);
        let lengths = |v: &Values| {
            [
                v.real.len(),
                v.integer.len(),
                v.boolean.len(),
                v.string.len(),
            ]
        };
        if lengths(have) != lengths(want) {
            return Err(StateError::Counts {
                theirs: lengths(have),
                ours: lengths(want),
            });
        }
        if !core.time.is_finite() || core.stop_time.is_some_and(|t| !t.is_finite()) {
            return Err(StateError::Time {
                time: core.time,
                stop_time: core.stop_time,
            });
        }
        for block in &self.table.blocks {
            if !matches!(block.causality, Causality::Parameter | Causality::Input) {
                continue;
            }
            for j in 0..block.len() {
                let slot = block.slot + j;
                let checked = match block.kind.storage() {
                    Storage::Real => check_real(block, &self.table, &have.real[slot]),
                    Storage::Integer => check_integer(block, &self.table, &have.integer[slot]),
                    Storage::Boolean | Storage::String => Ok(()),
                };
                checked.map_err(|source| StateError::Value {
                    variable: block.name(j),
                    source,
                })?;
            }
        }
        core.model
            .check_state(&core.values)
            .map_err(|e| StateError::Model {
                message: e.to_string(),
            })?;
        Ok(core)
    }

    /// Refuses a state handle this instance did not hand out (never dereferencing it).
    fn state_mut(&mut self, func: Func, handle: Handle) -> CallResult<&mut Snapshot<M>> {
        if let Err(why) = self.states.check(handle, &self.guid, self.id) {
            return Err(self.fail(func, why.message(handle)));
        }
        Ok(self
            .states
            .get_mut(handle, &self.guid, self.id)
            .expect("checked just above"))
    }

    /// `fmi2GetFMUstate`: a new state (`into` = None), or `into` overwritten.
    pub fn get_state(&mut self, into: Option<Handle>) -> CallResult<Handle> {
        let f = Func::GetFMUstate;
        self.enter(f)?;
        let Some(handle) = into else {
            let snap = self.snapshot(f)?;
            return Ok(self.states.hand_out(snap));
        };
        let core = self.core.clone();
        self.state_mut(f, handle)?.core = core;
        Ok(handle)
    }

    /// `fmi2SetFMUstate`.
    pub fn set_state(&mut self, handle: Handle) -> CallResult<Status> {
        let f = Func::SetFMUstate;
        self.enter(f)?;
        let snap = self.state_mut(f, handle)?.clone();
        self.restore(&snap)
    }

    /// `fmi2FreeFMUstate`.
    pub fn free_state(&mut self, handle: Handle) -> CallResult<Status> {
        let f = Func::FreeFMUstate;
        self.enter(f)?;
        match self.states.free(handle, &self.guid, self.id) {
            Ok(()) => Ok(Status::Ok),
            Err(why) => Err(self.fail(f, why.message(handle))),
        }
    }

    /// `fmi2SerializedFMUstateSize` and `fmi2SerializeFMUstate`: the bytes of a state.
    pub fn serialize_state(&mut self, func: Func, handle: Handle) -> CallResult<Vec<u8>> {
        self.enter(func)?;
        let snap = self.state_mut(func, handle)?.clone();
        self.serialize(func, &snap)
    }

    /// `fmi2DeSerializeFMUstate`: overwrites `into` when it is one of this instance's states,
    /// otherwise hands out a new one (the argument is output only: whatever else it holds, as an
    /// uninitialised C variable would, is ignored, never dereferenced).
    pub fn deserialize_state(&mut self, bytes: &[u8], into: Handle) -> CallResult<Handle> {
        let snap = self.deserialize(bytes)?;
        if self.states.contains(into) {
            self.state_mut(Func::DeSerializeFMUstate, into)?.core = snap.core;
            Ok(into)
        } else {
            Ok(self.states.hand_out(snap))
        }
    }

    /// `fmi2GetRealStatus(fmi2LastSuccessfulTime)`.
    pub fn last_successful_time(&mut self, func: Func) -> CallResult<f64> {
        self.enter(func)?;
        Ok(self.core.time)
    }

    /// `fmi2GetBooleanStatus(fmi2Terminated)`: true once the stop time is reached.
    pub fn terminated(&mut self, func: Func) -> CallResult<bool> {
        self.enter(func)?;
        Ok(self.core.lifecycle == Lifecycle::Terminated
            || self
                .core
                .stop_time
                .is_some_and(|stop| self.core.time >= stop))
    }

    /// A status query shoal has no answer for: `fmi2Discard` (the standard's "not available").
    pub fn status_unavailable(&mut self, func: Func, what: &str) -> Status {
        if let Err(status) = self.enter(func) {
            return status;
        }
        let name = self.func(func).c_name();
        self.log(
            Level::Warning,
            format!("{name}: {what} is not available (shoal steps synchronously)"),
        );
        Status::Discard
    }

    /// An optional function shoal does not provide.
    pub fn unsupported(&mut self, func: Func) -> Status {
        self.fail(
            func,
            "not supported by this FMU (see the capability flags in modelDescription.xml)",
        )
    }
}
