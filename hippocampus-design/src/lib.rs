//! shoal's controller designs for the Hippocampus micro-AUV and the planar dynamic unicycle: the
//! loops of the paper (attitude G_in, position G_out and shoal's body-frame position loop, the
//! unicycle's handle-point loop) as LPV plants for the generic synthesis of `lpv-synth`, their
//! default weights and grids, and the entry point of `shoal synthesize`.
//!
//! The plant physics is fmu-auv's (one source of truth: the FMU runs the same models); the
//! controllers come out in the controller-file layout of `lpv-file`, which auv.fmu reads. This
//! crate links clarabel and OpenBLAS through lpv-synth, so it is not part of any FMU binary.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod loops;
pub mod planar;

use lpv_synth::{
    Grid, LoopConfig, LpvPlant, Progress, Report, SolverOptions, SynthError, synthesize_lpv,
};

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
    /// The loop's name on the command line and in reports (`inner`, `outer`, `planar`).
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
    /// The attitude loop's synthesis settings.
    pub inner: LoopConfig,
    /// shoal's body-frame position loop's synthesis settings.
    pub outer: LoopConfig,
    /// The outer loop's body-frame model constants (handle distance, drag linearisation floor).
    pub outer_model: fmu_auv::lpv_model::BodyLoopModel,
    /// The planar unicycle's controller (its own plant constants, sample period, weights, grid).
    pub planar: planar::PlanarConfig,
    /// Options of the SDP solver, for every loop.
    pub solver: SolverOptions,
}

impl Default for Config {
    fn default() -> Self {
        let params = fmu_auv::params::HippoParams::default();
        Self {
            params,
            inner: loops::default_inner(&params),
            outer: loops::default_body(&params),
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
                Box::new(loops::InnerLoop {
                    params: config.params,
                }),
                &config.inner,
                loops::inner_grid(),
            ),
            Loop::Outer => (
                Box::new(loops::BodyLoop {
                    params: config.params,
                    model: config.outer_model,
                }),
                &config.outer,
                loops::body_grid(),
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
        let mut file: lpv_file::GriddedController = serde_json::from_value(report.controller)?;
        file.frame = Some("body".into());
        file.handle = Some(config.outer_model.handle);
        report.controller = serde_json::to_value(&file)?;
    }
    Ok(report)
}
