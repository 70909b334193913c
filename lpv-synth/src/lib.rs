//! Gridded LPV H-infinity output-feedback synthesis by LMIs (clarabel's PSD cone), S/KS loop
//! shaping and explicit controller reconstruction, producing the controller JSON that auv.fmu
//! reads. The FMUs never link this crate (it needs BLAS); controllers travel as JSON.
//!
//! Pipeline (per loop): grid the quasi-LPV plant → augment with W_S, W_KS ([`weights`]) →
//! balance all points in one basis ([`ss`]) → minimise gamma over a common Lyapunov pair, back off
//! and re-solve for a well-conditioned coupling ([`lmi`]) → reconstruct the controller at every
//! point in closed form ([`reconstruct`]) → verify each frozen closed loop with an independent
//! Hamiltonian H-infinity norm ([`synth`]).

pub mod lmi;
pub mod lpv;
pub mod reconstruct;
pub mod ss;
pub mod synth;
pub mod weights;

pub use lmi::SolverOptions;
pub use lpv::{Grid, GriddedController, LpvPlant};
pub use ss::StateSpace;
pub use synth::{LoopConfig, Report, WorstPoint, synthesize_lpv};
pub use weights::{ControlWeight, LoopWeights, SensitivityWeight};

/// The one error type of the crate.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    #[error("configuration: {0}")]
    Config(String),
    #[error("numerical failure: {0}")]
    Numerical(String),
    #[error("system is unstable (spectral abscissa {0:.3e}): its H-infinity norm is unbounded")]
    Unstable(f64),
    #[error(
        "SDP solver stopped with status {status} after {iterations} iterations; likely cause: {cause}"
    )]
    Solver {
        status: String,
        iterations: u32,
        cause: String,
    },
    #[error("controller reconstruction at grid point {index:?}: {detail}")]
    Reconstruction { index: Vec<usize>, detail: String },
    #[error("plant model: {0}")]
    Plant(String),
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
}

/// Pipeline stage reported through the progress callback.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Assembling,
    Solving,
    Reconstructing,
    Verifying,
}

/// Progress of a synthesis: `done` of `total` grid points in `stage`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Progress {
    pub stage: Stage,
    pub done: usize,
    pub total: usize,
}
