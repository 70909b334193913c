//! Gridded LPV H-infinity output-feedback synthesis by LMIs (clarabel's PSD cone), S/KS loop
//! shaping and explicit controller reconstruction, producing the controller JSON that auv.fmu
//! reads. The FMUs never link this crate (it needs BLAS); controllers travel as JSON.
//!
//! Pipeline (per loop): grid the quasi-LPV plant → augment with W_S, W_KS ([`weights`]) →
//! balance all points in one basis ([`ss`]) → minimise gamma over a common Lyapunov pair, back off
//! and re-solve for a well-conditioned coupling ([`lmi`]) → reconstruct the controller at every
//! point in closed form ([`reconstruct`]) → verify each frozen closed loop with an independent
//! Hamiltonian H-infinity norm ([`synth`]).

pub mod auv;
pub mod eig;
pub mod lmi;
pub mod lpv;
pub mod planar;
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
        solve_time_s: f64,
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

/// The loops shoal synthesises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Loop {
    /// Attitude loop (G_in), 100 rad/s by default.
    Inner,
    /// Position loop (G_out), 1 rad/s by default.
    Outer,
    /// The planar dynamic unicycle's controller (paper §5.3), discrete affine `K0 + rho K1`.
    Planar,
}

impl Loop {
    pub fn name(self) -> &'static str {
        match self {
            Loop::Inner => "inner",
            Loop::Outer => "outer",
            Loop::Planar => "planar",
        }
    }
}

impl std::str::FromStr for Loop {
    type Err = SynthError;
    fn from_str(s: &str) -> Result<Self, SynthError> {
        match s {
            "inner" => Ok(Loop::Inner),
            "outer" => Ok(Loop::Outer),
            "planar" => Ok(Loop::Planar),
            other => Err(SynthError::Config(format!(
                "unknown loop {other:?} (expected inner, outer or planar)"
            ))),
        }
    }
}

/// Synthesis configuration (serde: a JSON/TOML file may override any part; missing parts take
/// the defaults at the paper's bandwidths).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Vehicle parameters (Table 1 by default).
    pub params: fmu_auv::params::HippoParams,
    pub inner: LoopConfig,
    pub outer: LoopConfig,
    /// The outer loop's body-frame model constants (handle distance, drag linearisation floor).
    pub outer_model: fmu_auv::lpv_model::BodyLoopModel,
    /// The planar unicycle's controller (its own plant constants, sample period, weights, grid).
    pub planar: planar::PlanarConfig,
    pub solver: SolverOptions,
}

impl Default for Config {
    fn default() -> Self {
        let params = fmu_auv::params::HippoParams::default();
        Self {
            params,
            inner: auv::default_inner(&params),
            outer: auv::default_body(&params),
            outer_model: Default::default(),
            planar: planar::PlanarConfig::default(),
            solver: SolverOptions::default(),
        }
    }
}

/// Entry point for the CLI: synthesise one loop of the Hippocampus cascade, or the planar
/// controller (whose report's `controller` is the `planar_unicycle` object and `sampled` the
/// sampled-data checks of it).
pub fn synthesize(
    loop_kind: Loop,
    config: &Config,
    progress: &mut dyn FnMut(Progress),
) -> Result<Report, SynthError> {
    let (plant, cfg, default_grid): (Box<dyn LpvPlant>, &LoopConfig, Vec<Vec<f64>>) =
        match loop_kind {
            Loop::Inner => (
                Box::new(auv::InnerLoop {
                    params: config.params,
                }),
                &config.inner,
                auv::inner_grid(),
            ),
            Loop::Outer => (
                Box::new(auv::BodyLoop {
                    params: config.params,
                    model: config.outer_model,
                }),
                &config.outer,
                auv::body_grid(),
            ),
            Loop::Planar => {
                return planar::synthesize(&config.planar, &config.solver, progress)
                    .map(|r| r.report);
            }
        };
    let grid = Grid::new(cfg.grid.clone().unwrap_or(default_grid))?;
    let mut report = synthesize_lpv(
        loop_kind.name(),
        plant.as_ref(),
        &grid,
        cfg,
        &config.solver,
        progress,
    )?;
    if loop_kind == Loop::Outer {
        // auv.fmu's cascade reads these to run the loop in body axes on the handle point.
        if let Some(obj) = report.controller.as_object_mut() {
            obj.insert("frame".into(), "body".into());
            obj.insert("handle".into(), config.outer_model.handle.into());
        }
    }
    Ok(report)
}
