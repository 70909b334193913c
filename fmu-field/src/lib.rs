//! The scalar field of the source-seeking problem, and field.fmu.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod field;
pub mod fmu;

pub use field::{Eval, Field, FieldKind, Quadratic, Source};
pub use fmu::{FieldConfig, FieldFmu};

#[cfg(feature = "export")]
fmu_core::export_fmu!(crate::fmu::FieldFmu);
