//! Gridded LPV H-infinity output-feedback synthesis by LMIs (clarabel's PSD cone), S/KS loop
//! shaping and explicit controller reconstruction, producing controllers in the controller-file
//! layout of `lpv-file`. A generic library: the plants are any [`LpvPlant`]; shoal's Hippocampus
//! and unicycle loops live with the vehicle, in `hippocampus-design`. The FMUs never link this
//! crate (it needs BLAS); controllers travel as JSON.
//!
//! Pipeline (per loop): grid the quasi-LPV plant → augment with W_S, W_KS ([`weights`]) →
//! balance all points in one basis ([`ss`]) → minimise gamma over a common Lyapunov pair, back off
//! and re-solve for a well-conditioned coupling ([`lmi`]) → reconstruct the controller at every
//! point in closed form ([`reconstruct`]) → verify each frozen closed loop with an independent
//! Hamiltonian H-infinity norm ([`synth`]).
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod lmi;
pub mod lpv;
pub mod reconstruct;
pub mod ss;
pub mod synth;
pub mod weights;

pub use lmi::SolverOptions;
pub use lpv::{Grid, GriddedController, LpvPlant};
pub use ss::{Lti, StateSpace};
pub use synth::{LoopConfig, Report, WorstPoint, synthesize_lpv};
pub use weights::{ControlWeight, LoopWeights, SensitivityWeight};

/// The one error type of the crate.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// Matrices or scheduling vectors whose sizes do not fit together.
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    /// A configuration (grid, weights, options) that cannot be used.
    #[error("configuration: {0}")]
    Config(String),
    /// A numerical method that failed (no convergence, a singular matrix).
    #[error("numerical failure: {0}")]
    Numerical(String),
    /// A norm asked of an unstable system; the value is its spectral abscissa [1/s].
    #[error("system is unstable (spectral abscissa {0:.3e}): its H-infinity norm is unbounded")]
    Unstable(f64),
    /// The SDP solver did not reach a solution.
    #[error(
        "SDP solver stopped with status {status} after {iterations} iterations; likely cause: {cause}"
    )]
    Solver {
        /// clarabel's status.
        status: String,
        /// Interior-point iterations done.
        iterations: u32,
        /// Solver time [s].
        solve_time_s: f64,
        /// The likely cause, in words.
        cause: String,
    },
    /// The closed-form controller at one grid point failed its bounded-real check.
    #[error("controller reconstruction at grid point {index:?}: {detail}")]
    Reconstruction {
        /// Multi-index of the grid point.
        index: Vec<usize>,
        /// What failed.
        detail: String,
    },
    /// A plant model that cannot be frozen at a scheduling point.
    #[error("plant model: {0}")]
    Plant(String),
    /// A controller or report that does not (de)serialise.
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
}

impl From<lpv_file::Error> for SynthError {
    fn from(e: lpv_file::Error) -> Self {
        match e {
            lpv_file::Error::Dimension(m) => SynthError::Dimension(m),
            lpv_file::Error::Numerical(m) => SynthError::Numerical(m),
            field @ lpv_file::Error::Field { .. } => SynthError::Config(field.to_string()),
        }
    }
}

/// Pipeline stage reported through the progress callback.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Freezing, augmenting and balancing the plant at the grid points.
    Assembling,
    /// Solving the LMIs.
    Solving,
    /// Reconstructing the controller at each grid point.
    Reconstructing,
    /// Checking each frozen closed loop with the independent H-infinity norm.
    Verifying,
}

/// Progress of a synthesis: `done` of `total` grid points in `stage`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Progress {
    /// The stage under way.
    pub stage: Stage,
    /// Grid points done in this stage.
    pub done: usize,
    /// Grid points in all.
    pub total: usize,
}
