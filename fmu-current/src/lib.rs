//! The ocean current around the vehicles, and current.fmu.
//!
//! current.fmu's outputs `agent[i].current[1..3]` are meant to be connected to auv.fmu's input
//! `current[1..3]` (the water's velocity in NED, on which added mass and damping act), its
//! inputs `agent[i].x[1..3]` to the vehicles' positions.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod current;
pub mod fmu;

/// This crate's name, for shoal's registry of models (which builds and finds its FMU binary by it).
pub const CRATE: &str = env!("CARGO_PKG_NAME");

pub use current::{Current, CurrentError, CurrentKind, Tide};
pub use fmu::{CurrentConfig, CurrentFmu};

#[cfg(feature = "export")]
fmu_core::export_fmu!(crate::fmu::CurrentFmu);
