//! Checks of a synthesised controller from its JSON alone (the same checks as lpv-synth's own
//! tests/common, which this crate cannot reach: integration-test helpers are not exported).
#![allow(dead_code)]

use lpv_synth::weights::augment;
use lpv_synth::{GriddedController, LoopWeights, LpvPlant, Lti};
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
