//! The Hippocampus micro-AUV of the paper (Fossen 6-DOF plant, paper §3.1 and Table 1), its
//! quasi-LPV subsystem models (§3.2), the gridded LPV controller runtime, the cascaded tracking
//! loops of Fig. 2, and the planar dynamic unicycle of §5.3.
//!
//! Layers, from the bottom up:
//! - [`params`]: Table 1 plus the facts of docs/design.md §4 (positive inertias, z_g, rotor geometry).
//! - [`plant`]: the nonlinear 6-DOF model with ocean current, rotor allocation and RK4.
//! - [`plant_lanes`]: the same plant for four vehicles at once, one per SIMD lane, with the
//!   scalar plant's bits.
//! - [`lpv_model`]: the quasi-LPV models G_out and G_in that the synthesis crate consumes.
//! - [`controller`]: gridded continuous-time LPV controllers (JSON), exact ZOH discretisation,
//!   multilinear interpolation; the planar discrete LPV controller K0 + rho K1.
//! - [`cascade`]: outer (position) and inner (attitude) loops at their own rates.
//! - [`unicycle`]: the planar dynamic unicycle and its loop.
//! - [`vehicle`]: one vehicle = model + control mode + loops, stepped over communication steps
//!   with sub-steps that end exactly on the communication point. This is what the FMU wraps.
//! - [`fleet`]: N vehicles of one configuration stepped together (auv.fmu is a fleet of one).
//! - [`fmu`]: auv.fmu on fmu-core (docs/design.md §3 interface, `resources/controller.json`).
//! - [`shipped`] and [`still_scan`]: shoal's committed controllers and the station-keeping
//!   matrix, shared by the CLI, the tests, the examples and the benchmarks.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod anti_windup;
mod blend;
pub mod body_limits;
pub mod cascade;
pub mod controller;
pub mod curve;
pub mod fleet;
pub mod fmu;

/// This crate's name, for shoal's registry of models (which builds and finds its FMU binary by it).
pub const CRATE: &str = env!("CARGO_PKG_NAME");
pub mod guide;
pub mod lpv_model;
pub mod params;
pub mod plant;
pub mod plant_lanes;
pub mod shipped;
pub mod station;
pub mod still_scan;
pub mod unicycle;
pub mod vehicle;

mod error;
pub use error::{AuvError, FmuError};

#[cfg(feature = "export")]
fmu_core::export_fmu!(crate::fmu::AuvFmu);
