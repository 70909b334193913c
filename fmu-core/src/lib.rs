//! The FMI 2.0 and FMI 3.0 Co-Simulation slave runtime shared by shoal's FMUs, and its
//! export-time descriptions.
//!
//! A model crate implements the safe [`Model`] trait over a declarative [`Table`] of its
//! variables and invokes [`export_fmu!`]; this crate provides the rest: the 34 FMI 2.0 and 75
//! FMI 3.0 C functions, the state machines of FMI 2.0 section 4.2.4 and FMI 3.0 section 2.3, pointer and argument checks, logging, FMU state
//! snapshots and their byte format, the GUID, and the modelDescription.xml and documentation
//! generated from the table. It is the only crate of shoal with hand-written `unsafe` code or
//! `extern "C"`.

#![warn(missing_docs)]

pub mod abi;
pub mod abi3;
pub mod c_types;
pub mod config;
pub mod declare;
pub mod dependencies;
pub mod describe;
pub mod describe3;
pub mod docs;
mod export;
mod export3;
pub mod ffi;
pub mod fmi3;
#[cfg(feature = "fuzz")]
pub mod fuzz;
#[cfg(feature = "fuzz")]
pub mod fuzz3;
pub mod guid;
mod hash;
#[cfg(feature = "host")]
pub mod host;
pub mod instance;
pub mod log;
pub mod model;
mod model_structure;
pub mod names;
mod quiet_panic;
pub mod resources;
pub mod seeded;
pub mod snapshot;
mod state_format;
pub mod states;
pub mod status;
pub mod table;
pub mod units;

pub use config::ExportConfig;
pub use describe::{describe, model_description};
pub use describe3::{describe3, model_description3};
pub use instance::Instance;
pub use log::Level;
pub use model::{
    Context, MAX_SUBSTEPS_PER_STEP, Model, ModelInfo, ResourceError, Resources, TooMuchWork,
    check_step_work,
};
/// The typed modelDescription crate, for models and tests that inspect the XML.
pub use model_description as md;
pub use quiet_panic::{Panic, catch as catch_panic};
pub use status::{Fmi3Func, Func, Lifecycle, Standard, Status};
pub use table::{Decl, Declaration, Enum, Item, Table, Values, Var};
