//! The scalar field of the source-seeking problem, and field.fmu.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod field;
pub mod fmu;

/// This crate's name, for shoal's registry of models (which builds and finds its FMU binary by it).
pub const CRATE: &str = env!("CARGO_PKG_NAME");

pub use field::{Eval, Field, FieldKind, Quadratic, Source};
pub use fmu::{FieldConfig, FieldFmu};

#[cfg(feature = "export")]
fmu_core::export_fmu!(crate::fmu::FieldFmu);
