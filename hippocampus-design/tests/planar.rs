//! shoal's planar unicycle controller: the synthesis succeeds, every grid point's closed loop is
//! stable with an independent H-infinity norm within gamma, the interpolated controller between
//! the points is stable, and the shipped discrete affine law is what auv.fmu's loader reads and
//! stabilises the sampled-data loop.

// The synthesis checks are lpv-synth's own test helpers (integration-test helpers are not
// exported from a crate, so they are included from there rather than copied).
#[path = "../../lpv-synth/tests/common/mod.rs"]
mod common;

use common::{assert_grid_certified, random_in_grid_box, worst_interpolated};
use fmu_auv::controller::AffineLpv;
use hippocampus_design::planar::{PlanarConfig, ShapedPlanar, sampled_radius};
use hippocampus_design::{Config, Loop, planar, synthesize};
use lpv_synth::{LpvPlant, Lti, SolverOptions};
use nalgebra::DMatrix;

#[test]
fn planar_synthesis_guarantee_on_grid_and_between() {
    let cfg = PlanarConfig::default();
    let rep = planar::synthesize(&cfg, &SolverOptions::default(), &mut |_| {}).unwrap();
    let r = &rep.report;
    assert_eq!(r.grid_points, 2);
    let shaped = ShapedPlanar {
        plant: cfg.plant,
        integral_corner: cfg.integral_corner,
    };
    let w = &cfg.synthesis.weights;
    // Every grid point, re-checked from the design controller alone with the Hamiltonian norm;
    // between the points (not certified by the common X, Y at two points) 200 random off-grid
    // points with the interpolated continuous controller: stable, worst norm reported.
    assert_grid_certified(&shaped, w, &rep.design, r.gamma);
    let (worst, _) = worst_interpolated(
        &shaped,
        w,
        &rep.design,
        &random_in_grid_box(&rep.design, 200, 5),
    );
    eprintln!(
        "planar: gamma_opt {:.4}, gamma {:.4}, worst grid norm {:.4}, worst of 200 off-grid points {:.4}, {} iterations, {:.2} s",
        r.gamma_opt, r.gamma, r.worst_point.norm, worst, r.iterations, r.wall_time_s
    );

    // The shipped object: auv.fmu's loader takes it unchanged, with the design constants.
    let k = AffineLpv::from_json("planar_unicycle", &r.controller).unwrap();
    assert_eq!((k.ts, k.d, k.m, k.iz), (cfg.ts, 0.2, 1.0, 1.0));
    assert_eq!(k.n, r.controller_order);
    // Its sampled-data loop, recomputed here from the loader's matrices, at endpoints and between.
    let to = |m: &DMatrix<f64>| m.clone();
    for rho in [-0.2, -0.13, 0.0, 0.02, 0.13, 0.2] {
        let kd: [DMatrix<f64>; 4] = std::array::from_fn(|i| to(&k.k0[i]) + to(&k.k1[i]) * rho);
        let radius = sampled_radius(&cfg.plant.at(&[rho]).unwrap(), &kd, cfg.ts).unwrap();
        assert!(
            radius < 1.0,
            "rho = {rho}: sampled-data spectral radius {radius}"
        );
    }
    // At an endpoint the affine law is exactly the discretised endpoint controller (ZOH of the
    // shipped continuous controller), to rounding.
    let ka = shaped.shipped(&rep.design.system(0).unwrap()).unwrap();
    let (ad, bd) = ka.zoh(cfg.ts);
    let a_at = &k.k0[0] + &k.k1[0] * -0.2;
    let b_at = &k.k0[1] + &k.k1[1] * -0.2;
    assert!((a_at - ad).amax() <= 1e-12 * 10.0_f64.max(k.k0[0].amax()));
    assert!((b_at - bd).amax() <= 1e-12 * 10.0_f64.max(k.k0[1].amax()));
}

#[test]
fn planar_is_a_loop_of_the_entry_point_and_refuses_a_non_affine_grid() {
    assert_eq!("planar".parse::<Loop>().unwrap(), Loop::Planar);
    let mut config = Config::default();
    config.planar.synthesis.grid = Some(vec![vec![-0.2, 0.0, 0.2]]);
    let err = synthesize(Loop::Planar, &config, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("exactly two points"), "{err}");
}
