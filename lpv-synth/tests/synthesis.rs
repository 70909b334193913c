//! Gridded synthesis on small textbook LPV plants: the guarantee at every grid point checked
//! with the independent H-infinity norm, off-grid behaviour of the interpolated controller, and
//! failure reporting.

mod common;

use common::{
    Integrator, TwoCarts, assert_grid_certified, loop_config, random_in_grid_box,
    worst_interpolated,
};
use lpv_synth::{
    Grid, GriddedController, LoopConfig, LpvPlant, Lti, SolverOptions, StateSpace, SynthError,
    synthesize_lpv,
};
use nalgebra::DMatrix;

/// Every grid point certified, and the worst norm over `n_random` random off-grid points.
fn check_guarantee(
    plant: &dyn LpvPlant,
    cfg: &LoopConfig,
    ctrl: &GriddedController,
    gamma: f64,
    n_random: usize,
) -> f64 {
    assert_grid_certified(plant, &cfg.weights, ctrl, gamma);
    let points = random_in_grid_box(ctrl, n_random, 42);
    worst_interpolated(plant, &cfg.weights, ctrl, &points).0
}

fn run(
    plant: &dyn LpvPlant,
    grid: Vec<Vec<f64>>,
    cfg: &LoopConfig,
) -> (lpv_synth::Report, GriddedController) {
    let grid = Grid::new(grid).unwrap();
    let mut seen = 0;
    let rep = synthesize_lpv(
        "test",
        plant,
        &grid,
        cfg,
        &SolverOptions::default(),
        &mut |_| seen += 1,
    )
    .unwrap();
    assert!(seen > grid.len(), "progress reported per grid point");
    let ctrl: GriddedController = serde_json::from_value(rep.controller.clone()).unwrap();
    (rep, ctrl)
}

#[test]
fn two_carts_guarantee_on_and_off_grid() {
    let cfg = loop_config(1.0, vec![1.0, 1.0]);
    let (rep, ctrl) = run(&TwoCarts, vec![vec![-1.0, 0.0, 1.0]], &cfg);
    assert!(rep.gamma > rep.gamma_opt * 1.04 && rep.gamma < rep.gamma_opt * 1.16);
    assert_eq!(ctrl.points.len(), 3);
    assert_eq!(rep.controller_order, 4 + 2 + 2);
    // The report's own verification must agree with the JSON re-check.
    assert!(rep.worst_point.norm <= rep.gamma * (1.0 + 1e-3));
    let worst = check_guarantee(&TwoCarts, &cfg, &ctrl, rep.gamma, 200);
    eprintln!(
        "two carts: gamma_opt {:.4}, gamma {:.4}, worst grid {:.4} at {:?}, worst of 200 off-grid {worst:.4}",
        rep.gamma_opt, rep.gamma, rep.worst_point.norm, rep.worst_point.rho
    );
}

#[test]
fn integrator_plant_guarantee() {
    // A pure integrator in the plant (the AUV's heading channel): fine for the LMIs.
    let cfg = loop_config(10.0, vec![0.5]);
    let (rep, ctrl) = run(&Integrator, vec![vec![-1.0, 0.0, 1.0]], &cfg);
    let worst = check_guarantee(&Integrator, &cfg, &ctrl, rep.gamma, 200);
    eprintln!(
        "integrator: gamma_opt {:.4}, gamma {:.4}, off-grid worst {worst:.4}",
        rep.gamma_opt, rep.gamma
    );
    // Integral action: near-zero steady-state error, |S(j0)| <= eps-ish at every grid point.
    for k in 0..ctrl.points.len() {
        let rho = ctrl
            .grid()
            .unwrap()
            .point(&ctrl.grid().unwrap().multi_index(k));
        let g = Integrator.at(&rho).unwrap();
        let kk = ctrl.system(k).unwrap();
        // S = (I + G K)^-1: unit forward path with the loop L = G K in the feedback path.
        let l = kk.series(&g).unwrap();
        let sens = StateSpace::gain(DMatrix::identity(1, 1))
            .feedback(&l)
            .unwrap();
        let s0 = sens.sigma_max(1e-4).unwrap();
        assert!(s0 < 0.05, "sensitivity at low frequency {s0}");
    }
}

/// A plant with an unstable mode no input reaches: no controller can stabilise it, and the
/// solver failure must say so.
struct Unstabilisable;

impl LpvPlant for Unstabilisable {
    fn scheduling(&self) -> Vec<String> {
        vec!["rho".into()]
    }
    fn error_names(&self) -> Vec<String> {
        vec!["e".into()]
    }
    fn input_names(&self) -> Vec<String> {
        vec!["u".into()]
    }
    fn at(&self, _rho: &[f64]) -> Result<StateSpace, SynthError> {
        Ok(StateSpace::new(
            DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]),
            DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
            DMatrix::from_row_slice(1, 2, &[1.0, 1.0]),
            DMatrix::zeros(1, 1),
        )?)
    }
}

#[test]
fn unstabilisable_grid_point_is_named() {
    let cfg = loop_config(1.0, vec![1.0]);
    let grid = Grid::new(vec![vec![0.0, 1.0]]).unwrap();
    let err = synthesize_lpv(
        "bad",
        &Unstabilisable,
        &grid,
        &cfg,
        &SolverOptions::default(),
        &mut |_| {},
    )
    .unwrap_err();
    match &err {
        SynthError::Plant(msg) => {
            assert!(
                msg.contains("[0]") && msg.contains("not stabilisable"),
                "{msg}"
            );
        }
        other => panic!("expected a plant error, got {other}"),
    }
}

#[test]
fn solver_failure_reports_status_and_cause() {
    // Two interior-point iterations cannot solve anything: the error must carry the status, the
    // iteration count and a likely cause.
    let cfg = loop_config(1.0, vec![1.0, 1.0]);
    let grid = Grid::new(vec![vec![-1.0, 1.0]]).unwrap();
    let opts = SolverOptions {
        max_iter: 2,
        ..SolverOptions::default()
    };
    let err = synthesize_lpv("carts", &TwoCarts, &grid, &cfg, &opts, &mut |_| {}).unwrap_err();
    match &err {
        SynthError::Solver {
            status,
            iterations,
            cause,
            ..
        } => {
            assert_eq!(status, "MaxIterations");
            assert_eq!(*iterations, 2);
            assert!(cause.contains("iterations"), "cause {cause}");
        }
        other => panic!("expected a solver error, got {other}"),
    }
    assert!(err.to_string().contains("likely cause"));
}
