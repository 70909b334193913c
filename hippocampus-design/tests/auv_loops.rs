//! The Hippocampus loops (fmu-auv's quasi-LPV models) through the library entry point.

// The synthesis checks are lpv-synth's own test helpers (integration-test helpers are not
// exported from a crate, so they are included from there rather than copied).
#[path = "../../lpv-synth/tests/common/mod.rs"]
mod common;

use common::{assert_grid_certified, random_in_grid_box, worst_interpolated};
use hippocampus_design::loops::InnerLoop;
use hippocampus_design::{Config, Loop, synthesize};
use lpv_synth::{GriddedController, Progress, Stage};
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
    assert_eq!(ctrl.points[1].index, Some(vec![0, 0, 0, 1]));
    assert_eq!(ctrl.outputs, ["tau_phi", "tau_theta", "tau_psi"]);

    // Every grid point, re-checked from the JSON alone with the independent norm; 200 random
    // off-grid points with the interpolated controller: stable, worst norm reported.
    let plant = InnerLoop::default();
    let w = &config.inner.weights;
    assert_grid_certified(&plant, w, &ctrl, rep.gamma);
    let worst = worst_interpolated(&plant, w, &ctrl, &random_in_grid_box(&ctrl, 200, 2026));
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
    let plant = hippocampus_design::loops::BodyLoop {
        params: config.params,
        model: config.outer_model,
    };
    let w = &config.outer.weights;
    assert_grid_certified(&plant, w, &ctrl, rep.gamma);
    let mut rng = StdRng::seed_from_u64(11);
    let speeds: Vec<Vec<f64>> = (0..200)
        .map(|_| vec![rng.random_range(0.0..=1.2)])
        .collect();
    let worst = worst_interpolated(&plant, w, &ctrl, &speeds);
    eprintln!(
        "outer (body): gamma_opt {:.4}, gamma {:.4}, worst of 200 speeds in [0, 1.2] m/s {:.4} at u = {:.3} m/s, {:.2} s",
        rep.gamma_opt, rep.gamma, worst.0, worst.1[0], rep.wall_time_s
    );
}

#[test]
fn paper_outer_loop_coarse_grid_guarantee_and_off_grid() {
    // The paper's world-frame G_out (not shipped: see hippocampus_design::loops::body_grid), on a coarse
    // version of its envelope (2 points per axis) to keep test time small.
    let params = fmu_auv::params::HippoParams::default();
    let mut config = Config {
        outer: hippocampus_design::loops::default_outer(&params),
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
        &hippocampus_design::loops::OuterLoop::default(),
        &lpv_synth::Grid::new(config.outer.grid.clone().unwrap()).unwrap(),
        &config.outer,
        &config.solver,
        &mut |_| {},
    )
    .unwrap();
    let ctrl: GriddedController = serde_json::from_value(rep.controller.clone()).unwrap();
    assert_eq!(ctrl.inputs, ["N_ref - N", "E_ref - E", "D_ref - D"]);
    let plant = hippocampus_design::loops::OuterLoop::default();
    let w = &config.outer.weights;
    assert_grid_certified(&plant, w, &ctrl, rep.gamma);
    let (worst, _) = worst_interpolated(&plant, w, &ctrl, &random_in_grid_box(&ctrl, 200, 7));
    eprintln!(
        "outer (coarse): gamma_opt {:.4}, gamma {:.4}, worst grid {:.4}, worst of 200 off-grid {worst:.4}, {:.2} s",
        rep.gamma_opt, rep.gamma, rep.worst_point.norm, rep.wall_time_s
    );
}
