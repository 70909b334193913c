//! Small textbook LPV plants (our own copies, independent of fmu-auv) for the synthesis tests.
#![allow(dead_code)]

use lpv_synth::weights::augment;
use lpv_synth::{
    ControlWeight, GriddedController, LoopConfig, LoopWeights, LpvPlant, Lti, SensitivityWeight,
    StateSpace, SynthError,
};
use nalgebra::DMatrix;
use rand::{Rng, SeedableRng, rngs::StdRng};

/// Re-checks a synthesised controller from its JSON alone at every grid point: the frozen closed
/// loop (plant augmented with `w`) is stable and its independent H-infinity norm is within
/// gamma (1 + 1e-3), the tolerance issue 4 demands.
pub fn assert_grid_certified(
    plant: &dyn LpvPlant,
    w: &LoopWeights,
    ctrl: &GriddedController,
    gamma: f64,
) {
    let grid = ctrl.grid().unwrap();
    for k in 0..grid.len() {
        let rho = grid.point(&grid.multi_index(k));
        let p = augment(&plant.at(&rho).unwrap(), w).unwrap();
        let cl = p.lft_lower(&ctrl.system(k).unwrap()).unwrap();
        assert!(cl.is_stable(), "grid point {rho:?}: closed loop unstable");
        let (nrm, _) = cl.hinf_norm(1e-7).unwrap();
        assert!(
            nrm <= gamma * (1.0 + 1e-3),
            "grid point {rho:?}: ||T|| = {nrm} > gamma = {gamma}"
        );
    }
}

/// `n` points drawn uniformly (from `seed`) in the box of the controller's grid.
pub fn random_in_grid_box(ctrl: &GriddedController, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let grid = ctrl.grid().unwrap();
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            grid.axes
                .iter()
                .map(|a| rng.random_range(a[0]..=a[a.len() - 1]))
                .collect()
        })
        .collect()
}

/// The frozen closed loops at `points` with the interpolated (edge-clamped) controller: each must
/// be stable (a panic names the point); returns the worst norm and where.
pub fn worst_interpolated(
    plant: &dyn LpvPlant,
    w: &LoopWeights,
    ctrl: &GriddedController,
    points: &[Vec<f64>],
) -> (f64, Vec<f64>) {
    let mut worst = (0.0, vec![]);
    for rho in points {
        let p = augment(&plant.at(rho).unwrap(), w).unwrap();
        let cl = p.lft_lower(&ctrl.interpolate(rho).unwrap()).unwrap();
        let (nrm, _) = cl
            .hinf_norm(1e-6)
            .unwrap_or_else(|e| panic!("off-grid point {rho:?}: {e}"));
        if nrm > worst.0 {
            worst = (nrm, rho.clone());
        }
    }
    worst
}

/// Two masses coupled by a spring whose stiffness is scheduled, each driven by its own force:
/// m x1'' = -k0 x1 - c x1' + k(rho)(x2 - x1) + u1, same for x2; outputs x1, x2.
/// rho in [-1, 1], k(rho) = 1 + 0.8 rho.
pub struct TwoCarts;

impl LpvPlant for TwoCarts {
    fn scheduling(&self) -> Vec<String> {
        vec!["rho".into()]
    }
    fn error_names(&self) -> Vec<String> {
        vec!["x1_ref - x1".into(), "x2_ref - x2".into()]
    }
    fn input_names(&self) -> Vec<String> {
        vec!["u1".into(), "u2".into()]
    }
    fn at(&self, rho: &[f64]) -> Result<StateSpace, SynthError> {
        let k = 1.0 + 0.8 * rho[0];
        let (k0, c) = (0.5, 0.4);
        #[rustfmt::skip]
        let a = DMatrix::from_row_slice(4, 4, &[
            0.0, 0.0, 1.0, 0.0,
            0.0, 0.0, 0.0, 1.0,
            -k0 - k, k, -c, 0.0,
            k, -k0 - k, 0.0, -c,
        ]);
        let mut b = DMatrix::zeros(4, 2);
        b[(2, 0)] = 1.0;
        b[(3, 1)] = 1.0;
        let mut cm = DMatrix::zeros(2, 4);
        cm[(0, 0)] = 1.0;
        cm[(1, 1)] = 1.0;
        Ok(StateSpace::new(a, b, cm, DMatrix::zeros(2, 2))?)
    }
}

/// A scheduled "yaw-like" plant with a pure integrator: psi' = r, r' = -d(rho) r + u / J,
/// d(rho) = 2 + rho, rho in [-1, 1]. The shape of the AUV's heading channel.
pub struct Integrator;

impl LpvPlant for Integrator {
    fn scheduling(&self) -> Vec<String> {
        vec!["rho".into()]
    }
    fn error_names(&self) -> Vec<String> {
        vec!["psi_ref - psi".into()]
    }
    fn input_names(&self) -> Vec<String> {
        vec!["tau".into()]
    }
    fn at(&self, rho: &[f64]) -> Result<StateSpace, SynthError> {
        let d = 2.0 + rho[0];
        let j = 0.02;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, -d]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0 / j]);
        let c = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        Ok(StateSpace::new(a, b, c, DMatrix::zeros(1, 1))?)
    }
}

pub fn weights(omega_b: f64, u_max: Vec<f64>) -> LoopWeights {
    LoopWeights {
        sensitivity: SensitivityWeight {
            omega_b,
            peak: 2.0,
            eps: 1e-3,
            order: 1,
        },
        control: ControlWeight {
            u_max,
            omega_u: 10.0 * omega_b,
            low: 100.0,
            eps_u: 0.1,
        },
    }
}

pub fn loop_config(omega_b: f64, u_max: Vec<f64>) -> LoopConfig {
    LoopConfig {
        weights: weights(omega_b, u_max),
        grid: None,
        pole_shift: 0.0,
        chordal_decomposition: None,
        lyap_bound: None,
    }
}
