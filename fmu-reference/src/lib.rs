//! Reference trajectories of one vehicle, and reference.fmu.
//!
//! reference.fmu's outputs `q_ref[1..3]` and `p_ref[1..3]` are meant to be connected to
//! auv.fmu's inputs of the same names: the trajectory the vehicle's tracking loops follow,
//! as a component of the system (which SSP 1.0 can express) instead of a signal inside the
//! master.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod fmu;

/// This crate's name, for shoal's registry of models (which builds and finds its FMU binary by it).
pub const CRATE: &str = env!("CARGO_PKG_NAME");
pub mod trajectory;

pub use fmu::{ReferenceConfig, ReferenceFmu};
pub use trajectory::{Helix, ReferenceError, ReferenceKind};

#[cfg(feature = "export")]
fmu_core::export_fmu!(crate::fmu::ReferenceFmu);
