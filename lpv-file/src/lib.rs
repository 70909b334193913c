//! The controller-file contract of shoal, defined once: what `lpv-synth` writes and auv.fmu
//! reads.
//!
//! - [`schema`]: the serde types of a controller file (a gridded continuous-time LPV controller,
//!   the planar unicycle's discrete affine controller, the file that holds them) and the reader,
//!   whose errors name the JSON path and the value (`inner.points[3].A[2][1]: invalid type: ...`).
//! - [`grid`]: rectangular scheduling grids and the one interpolation rule (multilinear, clamped
//!   at the grid edges) that the synthesis' checks and the FMU runtime both apply.
//! - [`ss`]: the plain continuous-time state-space system `(A, B, C, D)`.
//! - [`eig`]: eigenvalues of real non-symmetric matrices and the spectral radius.
//!
//! auv.fmu links this crate, so it stays light: nalgebra, serde and serde_json only.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod eig;
pub mod grid;
pub mod schema;
pub mod ss;

pub use eig::{eigenvalues, spectral_radius};
pub use grid::Grid;
pub use schema::{
    ControllerPoint, GriddedController, GriddedLpv, INTERPOLATION, PlanarController, PlanarLpv,
};
pub use ss::StateSpace;

/// What can be wrong with a controller file or with the systems built from it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// The JSON text does not parse, or a field has the wrong type or value: `path` is the JSON
    /// path (`inner.points[3].A[2][1]`), `message` says what was found there.
    #[error("{path}: {message}")]
    Field {
        /// JSON path of the offending field, rooted at the controller's name or key.
        path: String,
        /// What is wrong, with the value found.
        message: String,
    },
    /// Matrices that do not fit together (a state-space system or an interpolation request).
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    /// An iterative numerical method that did not converge.
    #[error("numerical failure: {0}")]
    Numerical(String),
}

impl Error {
    /// A [`Error::Field`] error at `path`.
    pub fn field(path: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Field {
            path: path.into(),
            message: message.into(),
        }
    }
}
