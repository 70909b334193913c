//! The crate's error types: [`AuvError`] (configuring a vehicle) and [`FmuError`] (what a call
//! of auv.fmu fails with).

use std::path::PathBuf;

use fmu_core::TooMuchWork;
use thiserror::Error;

use crate::fmu::{CONTROLLER_FILE, STATE_BOUND};

/// Everything that can go wrong when configuring a vehicle. Stepping never fails: all checks
/// happen when a model or controller is built, so that an FMU refuses at instantiation, with a
/// message that names the offending field, rather than misbehaving later.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum AuvError {
    /// The controller JSON (or a stored FMU state) does not have the expected layout.
    #[error("controller JSON `{context}`: {message}")]
    Json {
        /// Where: the key or path in the document.
        context: String,
        /// What is wrong.
        message: String,
    },

    /// A controller file that lpv-file's reader refuses (the JSON path and the value).
    #[error("controller file: {0}")]
    File(#[from] lpv_file::Error),

    /// A controller matrix with a non-finite entry.
    #[error(
        "controller `{controller}`, matrix {matrix} at grid point {point}: entry ({row},{col}) is not finite ({value})"
    )]
    NonFinite {
        /// The controller's key.
        controller: String,
        /// The matrix.
        matrix: &'static str,
        /// The grid point.
        point: String,
        /// Row of the entry (0-based).
        row: usize,
        /// Column of the entry (0-based).
        col: usize,
        /// The entry.
        value: f64,
    },

    /// A controller's scheduling grid is malformed.
    #[error("controller `{controller}`: grid {message}")]
    Grid {
        /// The controller's key.
        controller: String,
        /// What is wrong with the grid.
        message: String,
    },

    /// A parameter out of its admissible range.
    #[error("parameter `{name}` = {value}: {message}")]
    Parameter {
        /// The parameter's FMI name.
        name: String,
        /// Its value.
        value: f64,
        /// Why it is refused.
        message: String,
    },
}

/// What a call of auv.fmu can fail with; the text is the log line.
#[derive(Debug, Error)]
pub enum FmuError {
    /// The controller resource exists but cannot be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The controller resource is malformed.
    #[error("resources/{file}: {0}", file = CONTROLLER_FILE)]
    Controller(AuvError),
    /// The vehicle cannot be built, and there is no controller file because the importer gave
    /// no resources location.
    #[error("{0} (no resources location was given, so there is no {file})", file = CONTROLLER_FILE)]
    NoResources(AuvError),
    /// The vehicle cannot be built from the parameters, or a stored state not restored.
    #[error(transparent)]
    Vehicle(#[from] AuvError),
    /// A stored vehicle state holds a value no vehicle reaches.
    #[error(
        "the FMU state's vehicle state holds {0:?}, beyond the {bound:e} (in m, rad, s and their rates) any vehicle reaches",
        bound = STATE_BOUND
    )]
    StateBound(f64),
    /// A stored vehicle state's clocks are out of order.
    #[error(
        "the FMU state's vehicle times are out of order: start {t0} s, reference {t_ref} s, now {t} s"
    )]
    TimesOutOfOrder {
        /// Start time (s).
        t0: f64,
        /// Time of the reference sample (s).
        t_ref: f64,
        /// Current time (s).
        t: f64,
    },
    /// A stored controller update counter far from its clock.
    #[error(
        "the FMU state's update counter of {name} = {period} s is {k}, but {due:.0} updates are due by t = {t} s"
    )]
    Counter {
        /// The loop's period variable.
        name: &'static str,
        /// Its period (s).
        period: f64,
        /// The stored counter.
        k: u64,
        /// Updates due by `t`.
        due: f64,
        /// Current time (s).
        t: f64,
    },
    /// A non-finite input.
    #[error("input {i} (q_ref, p_ref, current, tau_cmd, f_cmd order) is {x}")]
    Input {
        /// Index in the order q_ref, p_ref, current, tau_cmd, f_cmd.
        i: usize,
        /// Its value.
        x: f64,
    },
    /// A step of unbounded work.
    #[error(transparent)]
    Work(#[from] TooMuchWork),
    /// The plant overflowed within a step (the state of the communication point is kept).
    #[error(
        "the vehicle state stopped being finite within the step at t = {t} s ({panic}); the state of t = {t} s is kept"
    )]
    Diverged {
        /// Time of the communication point (s).
        t: f64,
        /// The panic's message.
        panic: fmu_core::Panic,
    },
    /// A stored FMU state of another number of vehicles (swarm.fmu).
    #[error("the FMU state holds {state} vehicles, this FMU {fmu}")]
    StateVehicles {
        /// Vehicles in the state.
        state: usize,
        /// Vehicles in this FMU.
        fmu: usize,
    },
    /// What failed for one vehicle of swarm.fmu.
    #[error("vehicle {index}: {source}")]
    InVehicle {
        /// The vehicle's 1-based index.
        index: usize,
        /// What failed.
        source: Box<FmuError>,
    },
    /// The vehicle state is no longer finite after a step.
    #[error("the vehicle state is no longer finite at t = {t} s (a diverging controller?)")]
    NotFinite {
        /// Time after the step (s).
        t: f64,
    },
}
