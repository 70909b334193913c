//! The synthesis pipeline for one loop: grid the plant, augment with the S/KS weights, balance,
//! solve the LMIs, reconstruct the controllers, verify each grid point independently.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::lmi::{self, Blocks, Partition, SolverOptions};
use crate::lpv::{Grid, GriddedController, LpvPlant};
use crate::reconstruct::{self, CommonBasis};
use crate::ss::{Lti, StateSpace, balancing_scaling};
use crate::weights::{LoopWeights, augment};
use crate::{Progress, Stage, SynthError};

/// Relative accuracy of the independent closed-loop H-infinity norms.
pub const NORM_TOL: f64 = 1e-6;

/// Per-loop synthesis settings.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LoopConfig {
    /// The S/KS loop-shaping weights.
    pub weights: LoopWeights,
    /// Scheduling grid; `None` = the model's own grid.
    #[serde(default)]
    pub grid: Option<Vec<Vec<f64>>>,
    /// Move every plant pole left by this amount (rad/s) before augmentation; 0 = plant as is.
    /// Pure integrators violate the imaginary-axis assumptions of Riccati-based tools
    /// (python-control's hinfsyn); the LMIs do not need it.
    #[serde(default)]
    pub pole_shift: f64,
    /// Per-loop overrides of the solver options (`None`: the solver options' value).
    #[serde(default)]
    pub chordal_decomposition: Option<bool>,
    /// Per-loop override of [`SolverOptions::lyap_bound`].
    #[serde(default)]
    pub lyap_bound: Option<f64>,
}

impl LoopConfig {
    /// The solver options for this loop: `opts` with this loop's overrides.
    pub fn solver(&self, opts: &SolverOptions) -> SolverOptions {
        let mut o = opts.clone();
        if let Some(c) = self.chordal_decomposition {
            o.chordal_decomposition = c;
        }
        if let Some(b) = self.lyap_bound {
            o.lyap_bound = b;
        }
        o
    }
}

/// The closed loop's worst grid point (largest independently computed H-infinity norm).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct WorstPoint {
    /// Multi-index of the grid point.
    pub index: Vec<usize>,
    /// Its scheduling values.
    pub rho: Vec<f64>,
    /// The closed-loop H-infinity norm there.
    pub norm: f64,
}

/// Everything a caller (the CLI, tests) wants to know about one synthesis.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Report {
    /// The name the caller gave the loop.
    pub loop_name: String,
    /// Minimised gamma (stage 1).
    pub gamma_opt: f64,
    /// The backed-off gamma the reconstructed controllers are certified for.
    pub gamma: f64,
    /// clarabel's status of the last solve.
    pub solver_status: String,
    /// Interior-point iterations of both stages.
    pub iterations: u32,
    /// Solver time of both stages [s].
    pub solve_time_s: f64,
    /// Wall time of the whole synthesis [s].
    pub wall_time_s: f64,
    /// Number of grid points.
    pub grid_points: usize,
    /// Number of controller states.
    pub controller_order: usize,
    /// Smallest eigenvalue of [R I; I S] (in balanced coordinates).
    pub coupling_min_eig: f64,
    /// Independent closed-loop H-infinity norm per grid point (row-major).
    pub grid_norms: Vec<f64>,
    /// Where the closed-loop norm is largest.
    pub worst_point: WorstPoint,
    /// The controller in the shared JSON layout.
    pub controller: serde_json::Value,
    /// Sampled-data checks of a discrete law built from the grid-point designs (the planar
    /// loop's `K0 + rho K1`); empty for the gridded loops, which auv.fmu discretises itself.
    #[serde(default)]
    pub sampled: Vec<SampledCheck>,
}

/// Spectral radius of a sampled-data closed loop at one frozen scheduling value `rho`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SampledCheck {
    /// The frozen scheduling value.
    pub rho: f64,
    /// Spectral radius of the discrete closed loop (< 1: stable).
    pub radius: f64,
}

/// Generalised plants at every grid point, in one common balanced state basis.
pub struct GriddedProblem {
    /// The scheduling grid.
    pub grid: Grid,
    /// Unbalanced generalised plants (the ones the closed-loop checks use).
    pub plants: Vec<StateSpace>,
    /// Balanced copies (the ones the SDP sees).
    pub balanced: Vec<StateSpace>,
    /// The input/output partition of every generalised plant.
    pub part: Partition,
}

/// Builds the augmented plants over the grid.
pub fn grid_problem(
    plant: &dyn LpvPlant,
    grid: &Grid,
    cfg: &LoopConfig,
) -> Result<GriddedProblem, SynthError> {
    let mut plants = Vec::with_capacity(grid.len());
    let mut part = None;
    for k in 0..grid.len() {
        let rho = grid.point(&grid.multi_index(k));
        let mut g = plant.at(&rho)?;
        if cfg.pole_shift != 0.0 {
            for i in 0..g.nx() {
                g.a[(i, i)] -= cfg.pole_shift;
            }
        }
        let p = augment(&g, &cfg.weights)?;
        part = Some(Partition {
            nw: g.ny(),
            nu: g.nu(),
            nz: g.ny() + g.nu(),
            ny: g.ny(),
        });
        plants.push(p);
    }
    let part = part.ok_or_else(|| SynthError::Config("empty grid".into()))?;
    // One diagonal scaling for all points: a common Lyapunov pair needs a common basis.
    let t = balancing_scaling(
        &plants.iter().map(|p| p.a.abs()).collect::<Vec<_>>(),
        &plants.iter().map(|p| p.b.abs()).collect::<Vec<_>>(),
        &plants.iter().map(|p| p.c.abs()).collect::<Vec<_>>(),
    );
    let balanced = plants.iter().map(|p| p.scale_states(&t)).collect();
    Ok(GriddedProblem {
        grid: grid.clone(),
        plants,
        balanced,
        part,
    })
}

/// Synthesises a gridded LPV controller for `plant` and verifies it at every grid point.
pub fn synthesize_lpv(
    loop_name: &str,
    plant: &dyn LpvPlant,
    grid: &Grid,
    cfg: &LoopConfig,
    opts: &SolverOptions,
    progress: &mut dyn FnMut(Progress),
) -> Result<Report, SynthError> {
    let opts = &cfg.solver(opts);
    let t0 = Instant::now();
    let total = grid.len();
    progress(Progress {
        stage: Stage::Assembling,
        done: 0,
        total,
    });
    let prob = grid_problem(plant, grid, cfg)?;
    let blocks = prob
        .balanced
        .iter()
        .map(|p| Blocks::split(p, prob.part))
        .collect::<Result<Vec<_>, _>>()?;
    // Fail early, and say where, if a grid point cannot be stabilised at all: the SDP would only
    // report a numerical failure or an absurd gamma.
    for (k, b) in blocks.iter().enumerate() {
        if let Some(detail) = pbh_defect(b)? {
            let idx = grid.multi_index(k);
            return Err(SynthError::Plant(format!(
                "grid point {idx:?} (rho = {:?}): {detail}; no controller exists there, \
                 choose a grid that avoids it",
                grid.point(&idx)
            )));
        }
    }
    progress(Progress {
        stage: Stage::Solving,
        done: 0,
        total,
    });
    let sol = lmi::solve(&blocks, prob.part, opts)?;
    progress(Progress {
        stage: Stage::Reconstructing,
        done: 0,
        total,
    });
    let basis = CommonBasis::new(&sol.r, &sol.s, sol.gamma)?;
    let mut ks = Vec::with_capacity(total);
    for (k, b) in blocks.iter().enumerate() {
        let (kk, worst) = reconstruct::controller(b, &basis)?;
        if worst >= 0.0 {
            return Err(SynthError::Reconstruction {
                index: grid.multi_index(k),
                detail: format!("bounded-real LMI not negative (max eigenvalue {worst:.3e})"),
            });
        }
        ks.push(kk);
        progress(Progress {
            stage: Stage::Reconstructing,
            done: k + 1,
            total,
        });
    }
    // A common diagonal balancing of the controller family (its I/O maps are unchanged and the
    // basis stays shared, so interpolation remains valid).
    let tk = balancing_scaling(
        &ks.iter().map(|k| k.a.abs()).collect::<Vec<_>>(),
        &ks.iter().map(|k| k.b.abs()).collect::<Vec<_>>(),
        &ks.iter().map(|k| k.c.abs()).collect::<Vec<_>>(),
    );
    let ks: Vec<StateSpace> = ks.iter().map(|k| k.scale_states(&tk)).collect();
    // Independent verification: frozen plant + controller, Hamiltonian H-infinity norm.
    let mut norms = Vec::with_capacity(total);
    let mut worst = WorstPoint {
        index: vec![],
        rho: vec![],
        norm: f64::NEG_INFINITY,
    };
    for (k, (p, kk)) in prob.plants.iter().zip(&ks).enumerate() {
        let cl = p.lft_lower(kk)?;
        let idx = grid.multi_index(k);
        let (nrm, _) = cl
            .hinf_norm(NORM_TOL)
            .map_err(|e| SynthError::Reconstruction {
                index: idx.clone(),
                detail: format!("closed loop check failed: {e}"),
            })?;
        if nrm > worst.norm {
            worst = WorstPoint {
                index: idx.clone(),
                rho: grid.point(&idx),
                norm: nrm,
            };
        }
        norms.push(nrm);
        progress(Progress {
            stage: Stage::Verifying,
            done: k + 1,
            total,
        });
    }
    let ctrl = GriddedController::from_systems(
        plant.scheduling(),
        grid,
        plant.error_names(),
        plant.input_names(),
        &ks,
    );
    let stage2 = sol.stage2.clone();
    Ok(Report {
        loop_name: loop_name.into(),
        gamma_opt: sol.gamma_opt,
        gamma: sol.gamma,
        solver_status: stage2
            .as_ref()
            .map_or(sol.stage1.status.clone(), |s| s.status.clone()),
        iterations: sol.stage1.iterations + stage2.as_ref().map_or(0, |s| s.iterations),
        solve_time_s: sol.stage1.solve_time_s + stage2.as_ref().map_or(0.0, |s| s.solve_time_s),
        wall_time_s: t0.elapsed().as_secs_f64(),
        grid_points: total,
        controller_order: ks.first().map_or(0, StateSpace::nx),
        coupling_min_eig: sol.coupling_min_eig,
        grid_norms: norms,
        worst_point: worst,
        controller: serde_json::to_value(&ctrl)?,
        sampled: Vec::new(),
    })
}

/// Minimal gamma of the LTI problem at one frozen point (stage 1 only), for cross-checks
/// against Riccati-based tools on exactly the same augmented plant.
pub fn frozen_gamma(
    plant: &dyn LpvPlant,
    rho: &[f64],
    cfg: &LoopConfig,
    opts: &SolverOptions,
) -> Result<(f64, StateSpace, Partition), SynthError> {
    let grid = Grid::new(rho.iter().map(|&r| vec![r]).collect())?;
    let prob = grid_problem(plant, &grid, cfg)?;
    let b = Blocks::split(&prob.balanced[0], prob.part)?;
    let (_, _, g, _) = lmi::min_gamma(&[b], prob.part, &cfg.solver(opts))?;
    Ok((g, prob.plants[0].clone(), prob.part))
}

/// The augmented plant at one frozen point (unbalanced) and its partition.
pub fn frozen_plant(
    plant: &dyn LpvPlant,
    rho: &[f64],
    cfg: &LoopConfig,
) -> Result<(StateSpace, Partition), SynthError> {
    let grid = Grid::new(rho.iter().map(|&r| vec![r]).collect())?;
    let prob = grid_problem(plant, &grid, cfg)?;
    Ok((prob.plants[0].clone(), prob.part))
}

/// PBH test of the augmented plant: a mode with Re >= 0 that `u` cannot reach or `y` cannot see.
fn pbh_defect(b: &Blocks) -> Result<Option<String>, SynthError> {
    use nalgebra::{Complex, DMatrix};
    let n = b.a.nrows();
    let scale = b.a.abs().max().max(1.0);
    for l in crate::ss::eigenvalues(&b.a)? {
        if l.re < -1e-9 * scale {
            continue;
        }
        let shifted = |extra: &DMatrix<f64>, right: bool| -> f64 {
            let (r, c) = if right {
                (n, n + extra.ncols())
            } else {
                (n + extra.nrows(), n)
            };
            let m = DMatrix::<Complex<f64>>::from_fn(r, c, |i, j| {
                if i < n && j < n {
                    Complex::new(b.a[(i, j)], 0.0) - if i == j { l } else { Complex::new(0.0, 0.0) }
                } else if right {
                    Complex::new(extra[(i, j - n)], 0.0)
                } else {
                    Complex::new(extra[(i - n, j)], 0.0)
                }
            });
            m.svd(false, false).singular_values.min()
        };
        let tol = 1e-9 * scale;
        if shifted(&b.b2, true) <= tol {
            return Ok(Some(format!(
                "mode {l:.3e} is not stabilisable from the control inputs"
            )));
        }
        if shifted(&b.c2, false) <= tol {
            return Ok(Some(format!(
                "mode {l:.3e} is not detectable from the measurements"
            )));
        }
    }
    Ok(None)
}
