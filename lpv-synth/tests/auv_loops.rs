//! The Hippocampus loops (fmu-auv's quasi-LPV models) through the library entry point.

use lpv_synth::auv::InnerLoop;
use lpv_synth::weights::augment;
use lpv_synth::{Config, GriddedController, Loop, LpvPlant, Progress, Stage, synthesize};
use rand::{Rng, SeedableRng, rngs::StdRng};

#[test]
fn inner_loop_full_grid_guarantee_and_off_grid() {
    let config = Config::default();
    let mut stages = Vec::new();
    let rep = synthesize(Loop::Inner, &config, &mut |p: Progress| {
        if stages.last() != Some(&p.stage) {
            stages.push(p.stage);
        }
    })
    .unwrap();
    assert_eq!(
        stages,
        [
            Stage::Assembling,
            Stage::Solving,
            Stage::Reconstructing,
            Stage::Verifying
        ]
    );
    assert_eq!(rep.grid_points, 16);
    assert_eq!(rep.controller_order, 12);
    let ctrl: GriddedController = serde_json::from_value(rep.controller.clone()).unwrap();
    // Layout of the reference file.
    assert_eq!(ctrl.scheduling, ["theta", "p", "q", "r"]);
    assert_eq!(ctrl.time, "continuous");
    assert_eq!(ctrl.points[1].index, [0, 0, 0, 1]);
    assert_eq!(ctrl.outputs, ["tau_phi", "tau_theta", "tau_psi"]);

    // Every grid point, re-checked from the JSON alone with the independent norm.
    let plant = InnerLoop::default();
    let grid = ctrl.grid().unwrap();
    for k in 0..grid.len() {
        let rho = grid.point(&grid.index(k));
        let p = augment(&plant.at(&rho).unwrap(), &config.inner.weights).unwrap();
        let cl = p.lft_lower(&ctrl.system(k).unwrap()).unwrap();
        let (nrm, _) = cl.hinf_norm(1e-7).unwrap();
        assert!(
            nrm <= rep.gamma * (1.0 + 1e-3),
            "{rho:?}: {nrm} > {}",
            rep.gamma
        );
    }
    // 200 random off-grid points with the interpolated controller: stable; worst norm reported.
    let mut rng = StdRng::seed_from_u64(2026);
    let mut worst = (0.0, vec![]);
    for _ in 0..200 {
        let rho: Vec<f64> = (0..4).map(|_| rng.random_range(-1.0..=1.0)).collect();
        let p = augment(&plant.at(&rho).unwrap(), &config.inner.weights).unwrap();
        let cl = p.lft_lower(&ctrl.interpolate(&rho).unwrap()).unwrap();
        let (nrm, _) = cl
            .hinf_norm(1e-6)
            .unwrap_or_else(|e| panic!("off-grid {rho:?}: {e}"));
        if nrm > worst.0 {
            worst = (nrm, rho);
        }
    }
    eprintln!(
        "inner: gamma_opt {:.4}, gamma {:.4}, worst grid {:.4} at {:?}, worst of 200 off-grid {:.4} at {:?}, {} iterations, {:.2} s",
        rep.gamma_opt,
        rep.gamma,
        rep.worst_point.norm,
        rep.worst_point.rho,
        worst.0,
        worst.1,
        rep.iterations,
        rep.wall_time_s
    );
}

#[test]
fn body_outer_loop_guarantee_and_every_speed() {
    // shoal's outer loop (body axes, handle point): the design point's certificate, and the
    // frozen closed loop at 200 random surge speeds from rest to 1.2 m/s (beyond the fastest
    // the scenarios fly) with the controller the runtime uses there (clamped interpolation).
    let config = Config::default();
    let rep = synthesize(Loop::Outer, &config, &mut |_| {}).unwrap();
    assert_eq!(rep.controller["frame"], "body");
    assert_eq!(rep.controller["handle"], config.outer_model.handle);
    let ctrl: GriddedController = serde_json::from_value(rep.controller.clone()).unwrap();
    assert_eq!(ctrl.scheduling, ["u"]);
    assert_eq!(ctrl.outputs, ["f", "q_ref", "r_ref"]);
    let plant = lpv_synth::auv::BodyLoop {
        params: config.params,
        model: config.outer_model,
    };
    let grid = ctrl.grid().unwrap();
    for k in 0..grid.len() {
        let rho = grid.point(&grid.index(k));
        let p = augment(&plant.at(&rho).unwrap(), &config.outer.weights).unwrap();
        let cl = p.lft_lower(&ctrl.system(k).unwrap()).unwrap();
        let (nrm, _) = cl.hinf_norm(1e-7).unwrap();
        assert!(
            nrm <= rep.gamma * (1.0 + 1e-3),
            "{rho:?}: {nrm} > {}",
            rep.gamma
        );
    }
    let mut rng = StdRng::seed_from_u64(11);
    let mut worst = (0.0, 0.0);
    for _ in 0..200 {
        let u = rng.random_range(0.0..=1.2);
        let p = augment(&plant.at(&[u]).unwrap(), &config.outer.weights).unwrap();
        let cl = p.lft_lower(&ctrl.interpolate(&[u]).unwrap()).unwrap();
        let (nrm, _) = cl
            .hinf_norm(1e-6)
            .unwrap_or_else(|e| panic!("surge speed {u} m/s: {e}"));
        if nrm > worst.0 {
            worst = (nrm, u);
        }
    }
    eprintln!(
        "outer (body): gamma_opt {:.4}, gamma {:.4}, worst of 200 speeds in [0, 1.2] m/s {:.4} at u = {:.3} m/s, {:.2} s",
        rep.gamma_opt, rep.gamma, worst.0, worst.1, rep.wall_time_s
    );
}

#[test]
fn paper_outer_loop_coarse_grid_guarantee_and_off_grid() {
    // The paper's world-frame G_out (not shipped: see lpv-synth::auv::body_grid), on a coarse
    // version of its envelope (2 points per axis) to keep test time small.
    let params = fmu_auv::params::HippoParams::default();
    let mut config = Config {
        outer: lpv_synth::auv::default_outer(&params),
        ..Default::default()
    };
    config.outer.grid = Some(vec![
        vec![-0.3, 0.3],
        vec![-0.5, 0.5],
        vec![0.2, 1.0],
        vec![-0.2, 0.2],
        vec![-0.2, 0.2],
    ]);
    let rep = lpv_synth::synthesize_lpv(
        "outer",
        &lpv_synth::auv::OuterLoop::default(),
        &lpv_synth::Grid::new(config.outer.grid.clone().unwrap()).unwrap(),
        &config.outer,
        &config.solver,
        &mut |_| {},
    )
    .unwrap();
    let ctrl: GriddedController = serde_json::from_value(rep.controller.clone()).unwrap();
    assert_eq!(ctrl.inputs, ["N_ref - N", "E_ref - E", "D_ref - D"]);
    let plant = lpv_synth::auv::OuterLoop::default();
    let grid = ctrl.grid().unwrap();
    for k in 0..grid.len() {
        let rho = grid.point(&grid.index(k));
        let p = augment(&plant.at(&rho).unwrap(), &config.outer.weights).unwrap();
        let cl = p.lft_lower(&ctrl.system(k).unwrap()).unwrap();
        let (nrm, _) = cl.hinf_norm(1e-7).unwrap();
        assert!(
            nrm <= rep.gamma * (1.0 + 1e-3),
            "{rho:?}: {nrm} > {}",
            rep.gamma
        );
    }
    let mut rng = StdRng::seed_from_u64(7);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let rho: Vec<f64> = grid
            .axes
            .iter()
            .map(|a| rng.random_range(a[0]..=a[a.len() - 1]))
            .collect();
        let p = augment(&plant.at(&rho).unwrap(), &config.outer.weights).unwrap();
        let cl = p.lft_lower(&ctrl.interpolate(&rho).unwrap()).unwrap();
        let (nrm, _) = cl
            .hinf_norm(1e-6)
            .unwrap_or_else(|e| panic!("off-grid {rho:?}: {e}"));
        worst = worst.max(nrm);
    }
    eprintln!(
        "outer (coarse): gamma_opt {:.4}, gamma {:.4}, worst grid {:.4}, worst of 200 off-grid {worst:.4}, {:.2} s",
        rep.gamma_opt, rep.gamma, rep.worst_point.norm, rep.wall_time_s
    );
}
