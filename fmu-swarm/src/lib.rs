//! swarm.fmu: N Hippocampus vehicles in one FMU.
//!
//! The model is fmu-auv's [`fmu_auv::fmu::SwarmFmu`], the same code as auv.fmu with its
//! per-vehicle variables repeated over `vehicle[i]` and its vehicles stepped together
//! ([`fmu_auv::fleet::Fleet`]). This crate exists because an FMU binary is one library named
//! after its model identifier: it only exports that model's C functions.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub use fmu_auv::fmu::{SwarmConfig, SwarmFmu};

/// This crate's name, for shoal's registry of models (which builds and finds its FMU binary by it).
pub const CRATE: &str = env!("CARGO_PKG_NAME");

#[cfg(feature = "export")]
fmu_core::export_fmu!(fmu_auv::fmu::SwarmFmu);
