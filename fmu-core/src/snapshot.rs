//! What an instance's state is: the [`Core`] that changes while it runs, and the [`Snapshot`]
//! of it that an FMU state holds. Below the runtime ([`crate::instance`]), the state registry
//! ([`crate::states`]) and the byte format ([`crate::state_format`]), which all three share.

use serde::{Deserialize, Serialize};

use crate::model::Model;
use crate::status::Lifecycle;
use crate::table::Values;

/// Everything that changes while an instance runs: what `fmi2GetFMUstate` captures.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(bound = "M: Model")]
pub struct Core<M: Model> {
    /// Where the instance is in the FMI 2.0 state machine.
    pub lifecycle: Lifecycle,
    /// The current communication point (s).
    pub time: f64,
    /// `stopTime` of `fmi2SetupExperiment`, if defined.
    pub stop_time: Option<f64>,
    /// The current values of all variables.
    pub values: Values,
    /// Outputs must be recomputed before the next read.
    pub dirty: bool,
    /// The model (its internal state).
    pub model: M,
}

/// A stored FMU state (`fmi2FMUstate` is the handle of one of these, see [`crate::states`]).
#[derive(Debug, Clone)]
pub struct Snapshot<M: Model> {
    /// [`crate::states::magic`] of the model it belongs to.
    pub magic: u64,
    /// The GUID of the instance it came from: a snapshot only fits the same interface.
    pub guid: String,
    /// The instance that handed it out ([`crate::instance::Instance::id`]).
    pub instance: u64,
    /// The live state.
    pub core: Core<M>,
}
