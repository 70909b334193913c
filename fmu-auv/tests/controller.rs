//! Gridded LPV controller runtime: interpolation, exactness of the discretisation, refusals.

use fmu_auv::AuvError;
use fmu_auv::controller::{DiscreteLpv, GriddedLpv, LpvInstance, zoh};
use nalgebra::DMatrix;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde_json::{Value, json};
use std::sync::Arc;

/// A 2-axis SISO-state controller whose matrices are arbitrary (non-bilinear) functions of the
/// point, so blends are distinguishable from point values.
fn table(f: impl Fn(f64, f64) -> [f64; 4]) -> Value {
    let (ax, ay) = ([0.0, 1.0, 3.0], [-1.0, 1.0]);
    let mut points = Vec::new();
    for (i, &x) in ax.iter().enumerate() {
        for (j, &y) in ay.iter().enumerate() {
            let [a, b, c, d] = f(x, y);
            points.push(json!({"index": [i, j], "A": [[a]], "B": [[b]], "C": [[c]], "D": [[d]]}));
        }
    }
    json!({"scheduling": ["x", "y"], "grid": [ax, ay], "inputs": ["e"], "outputs": ["y"],
           "time": "continuous", "points": points})
}

fn nonlinear(x: f64, y: f64) -> [f64; 4] {
    [
        -(1.0 + x * x + y.exp()),
        2.0 + x.sin() * y,
        (x + 1.0).ln() - y,
        x * y * y,
    ]
}

fn entries(s: &fmu_auv::controller::StateSpace) -> [f64; 4] {
    [s.a[(0, 0)], s.b[(0, 0)], s.c[(0, 0)], s.d[(0, 0)]]
}

#[test]
fn interpolation_is_exact_at_grid_points() {
    let c = GriddedLpv::from_json("t", &table(nonlinear)).unwrap();
    for (k, p) in c.points.iter().enumerate() {
        let rho = c.grid.coordinates(k);
        let s = c.interpolate(&rho).unwrap();
        assert_eq!(entries(&s), entries(p), "grid point {rho:?}");
        assert_eq!(entries(p), nonlinear(rho[0], rho[1]));
    }
}

#[test]
fn interpolation_is_multilinear_between_points_and_clamped_outside() {
    let c = GriddedLpv::from_json("t", &table(nonlinear)).unwrap();
    let mut rng = StdRng::seed_from_u64(7);
    for _ in 0..500 {
        let (x, y) = (rng.random_range(0.0..3.0), rng.random_range(-1.0..1.0));
        // Independent bilinear blend over the enclosing cell.
        let (x0, x1) = if x < 1.0 { (0.0, 1.0) } else { (1.0, 3.0) };
        let (tx, ty) = ((x - x0) / (x1 - x0), (y + 1.0) / 2.0);
        let f = |a: f64, b: f64| nonlinear(a, b);
        let expect: [f64; 4] = std::array::from_fn(|i| {
            (1.0 - tx) * (1.0 - ty) * f(x0, -1.0)[i]
                + (1.0 - tx) * ty * f(x0, 1.0)[i]
                + tx * (1.0 - ty) * f(x1, -1.0)[i]
                + tx * ty * f(x1, 1.0)[i]
        });
        let got = entries(&c.interpolate(&[x, y]).unwrap());
        for i in 0..4 {
            assert!(
                (got[i] - expect[i]).abs() < 1e-13,
                "({x},{y}) entry {i}: {got:?} vs {expect:?}"
            );
        }
        // Clamped: beyond an edge the value is that at the edge.
        let out = entries(&c.interpolate(&[x + 10.0, y]).unwrap());
        let edge = entries(&c.interpolate(&[3.0, y]).unwrap());
        assert_eq!(out, edge);
        let out = entries(&c.interpolate(&[x, -5.0 - y]).unwrap());
        let edge = entries(&c.interpolate(&[x, -1.0]).unwrap());
        assert_eq!(out, edge);
    }
    // A globally bilinear table is reproduced everywhere (the blend is multilinear, not just
    // "some interpolation").
    let bil = |x: f64, y: f64| [1.0 + 2.0 * x - y + 0.5 * x * y, x, y, x * y];
    let c = GriddedLpv::from_json("t", &table(bil)).unwrap();
    for _ in 0..200 {
        let (x, y) = (rng.random_range(0.0..3.0), rng.random_range(-1.0..1.0));
        let got = entries(&c.interpolate(&[x, y]).unwrap());
        let want = bil(x, y);
        for i in 0..4 {
            assert!((got[i] - want[i]).abs() < 1e-13);
        }
    }
}

#[test]
fn discrete_runtime_at_a_grid_point_is_the_exact_zoh_of_that_point() {
    let c = GriddedLpv::from_json("t", &table(nonlinear)).unwrap();
    let h = 0.01;
    let d = Arc::new(DiscreteLpv::new(&c, h).unwrap());
    for k in 0..c.points.len() {
        let rho = c.grid.coordinates(k);
        let [a, b, cc, dd] = nonlinear(rho[0], rho[1]);
        let ad = (a * h).exp();
        let bd = (ad - 1.0) / a * b;
        let mut inst = LpvInstance::new(d.clone());
        let mut x = 0.0;
        for step in 0..50 {
            let e = [(step as f64 * 0.3).sin()];
            let mut y = [0.0];
            inst.step(&rho, &e, &mut y);
            assert!((y[0] - (cc * x + dd * e[0])).abs() < 1e-13);
            x = ad * x + bd * e[0];
            assert!((inst.x[0] - x).abs() < 1e-13, "point {rho:?} step {step}");
        }
    }
}

fn one_point(a: Value, b: Value, c: Value, d: Value, m: usize, p: usize) -> Value {
    json!({"scheduling": ["theta", "p", "q", "r"], "grid": [[0.0], [0.0], [0.0], [0.0]],
           "inputs": vec!["e"; m], "outputs": vec!["y"; p], "time": "continuous",
           "points": [{"index": [0, 0, 0, 0], "A": a, "B": b, "C": c, "D": d}]})
}

#[test]
fn pure_gain_controller_is_exact() {
    let v = one_point(
        json!([]),
        json!([]),
        json!([]),
        json!([[2.0, 0.0, -1.0], [0.5, 3.0, 0.0], [0.0, 0.0, -7.0]]),
        3,
        3,
    );
    let c = GriddedLpv::from_json("gain", &v).unwrap();
    assert_eq!(c.n, 0);
    let mut inst = LpvInstance::new(Arc::new(DiscreteLpv::new(&c, 1e-3).unwrap()));
    for k in 0..100 {
        let t = k as f64 * 1e-3;
        let e = [t.sin(), (3.0 * t).cos(), t * t];
        let mut y = [0.0; 3];
        // Far outside the one-point grid: clamping makes any rho the point itself.
        inst.step(&[5.0, -3.0, 0.1, 9.0], &e, &mut y);
        let want = [2.0 * e[0] - e[2], 0.5 * e[0] + 3.0 * e[1], -7.0 * e[2]];
        for i in 0..3 {
            assert!((y[i] - want[i]).abs() < 1e-12);
        }
    }
}

#[test]
fn first_order_filter_matches_its_analytic_step_response() {
    // K(s) = c b / (s + a) + dd, poles down to -2000 rad/s at 1 ms (forward Euler would sit on
    // the stability edge there; the exact ZOH gives exp(-2) per step).
    for a in [1.0, 50.0, 1800.0, 2000.0] {
        let (b, c, dd) = (3.0, 0.7, 0.25);
        let v = one_point(
            json!([[-a]]),
            json!([[b]]),
            json!([[c]]),
            json!([[dd]]),
            1,
            1,
        );
        let ctrl = GriddedLpv::from_json("lag", &v).unwrap();
        let h = 1e-3;
        let disc = Arc::new(DiscreteLpv::new(&ctrl, h).unwrap());
        assert!((disc.spectral_radius_at_points() - (-a * h).exp()).abs() < 1e-14);
        let mut inst = LpvInstance::new(disc);
        let e = 1.3;
        for k in 0..400 {
            let t = k as f64 * h;
            let mut y = [0.0];
            inst.step(&[0.0; 4], &[e], &mut y);
            // Continuous step response sampled at t_k: y = c b / a (1 - exp(-a t)) e + dd e.
            let want = c * b / a * (1.0 - (-a * t).exp()) * e + dd * e;
            assert!(
                (y[0] - want).abs() < 1e-12,
                "a = {a}, k = {k}: {} vs {want}",
                y[0]
            );
        }
    }
}

#[test]
fn zoh_matches_an_independent_fine_integration() {
    let mut rng = StdRng::seed_from_u64(11);
    let n = 5;
    let a = DMatrix::from_fn(n, n, |i, j| {
        rng.random_range(-1.0..1.0) * 30.0 - if i == j { 200.0 } else { 0.0 }
    });
    let b = DMatrix::from_fn(n, 2, |_, _| rng.random_range(-1.0..1.0));
    let h = 1e-3;
    let (ad, bd) = zoh(&a, &b, h);
    // RK4 with 1000 sub-steps of x' = A x + B e, for x0 = I (columns) and e = I.
    let steps = 1000;
    let dt = h / steps as f64;
    let f = |x: &DMatrix<f64>, u: &DMatrix<f64>| &a * x + &b * u;
    let run = |mut x: DMatrix<f64>, u: DMatrix<f64>| {
        for _ in 0..steps {
            let k1 = f(&x, &u);
            let k2 = f(&(&x + &k1 * (dt / 2.0)), &u);
            let k3 = f(&(&x + &k2 * (dt / 2.0)), &u);
            let k4 = f(&(&x + &k3 * dt), &u);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        }
        x
    };
    let ad_ref = run(DMatrix::identity(n, n), DMatrix::zeros(2, n));
    let bd_ref = run(DMatrix::zeros(n, 2), DMatrix::identity(2, 2));
    let diff = (&ad - &ad_ref).amax();
    assert!(diff < 1e-12, "{diff}");
    assert!((bd - bd_ref).amax() < 1e-12);
}

fn expect_err(v: &Value) -> AuvError {
    // The way auv.fmu loads a controller (vehicle::ControllerSet): lpv-file's reader.
    AuvError::from(GriddedLpv::from_json("ctrl", v).unwrap_err())
}

#[test]
fn malformed_controllers_are_refused_naming_path_point_and_value() {
    // (lpv-file's tests cover the reader's refusals one by one; here they reach AuvError.)
    // Wrong column count in B at grid point (1, 0).
    let mut v = table(nonlinear);
    v["points"][2]["B"] = json!([[1.0, 2.0]]);
    let msg = expect_err(&v).to_string();
    assert!(
        msg.contains("ctrl.points[2].B[0]") && msg.contains("#2 [1, 0] (x=1, y=-1)"),
        "{msg}"
    );
    assert!(matches!(expect_err(&v), AuvError::File(_)));
    // A non-number entry (JSON has no NaN; exporters write "NaN" or null).
    for bad in [json!("NaN"), json!(null)] {
        let mut v = table(nonlinear);
        v["points"][5]["C"] = json!([[bad]]);
        let msg = expect_err(&v).to_string();
        assert!(msg.contains("ctrl.points[5].C[0][0]: "), "{msg}");
        assert!(msg.contains(&bad.to_string()), "{msg}");
    }
    // Discretisation overflow is caught too, naming the point.
    let v = one_point(
        json!([[1.0e6]]),
        json!([[1.0]]),
        json!([[1.0]]),
        json!([[0.0]]),
        1,
        1,
    );
    let err = DiscreteLpv::new(&GriddedLpv::from_json("hot", &v).unwrap(), 1e-3).unwrap_err();
    assert!(
        err.to_string().contains("Ad") && err.to_string().contains("#0"),
        "{err}"
    );
}

#[test]
fn reference_controllers_load_with_their_layout() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../controllers/reference/hippocampus-lpvtools-controllers.json"
    ))
    .unwrap();
    let inner = GriddedLpv::from_json_str(&text, Some("inner")).unwrap();
    let outer = GriddedLpv::from_json_str(&text, Some("outer")).unwrap();
    assert_eq!(
        (inner.n, inner.m, inner.p, inner.points.len()),
        (12, 3, 3, 16)
    );
    assert_eq!(
        (outer.n, outer.m, outer.p, outer.points.len()),
        (12, 3, 3, 675)
    );
    let di = DiscreteLpv::new(&inner, 1e-3).unwrap();
    let dout = DiscreteLpv::new(&outer, 0.033).unwrap();
    // Fastest inner pole: about -1600 rad/s; every point's exact ZOH is Schur stable, and so is
    // the blend at the cell centre.
    let mut schur_failures = 0;
    let mut fastest: f64 = 0.0;
    for p in &inner.points {
        match nalgebra::linalg::Schur::try_new(p.a.clone(), 1e-14, 20_000) {
            Some(s) => {
                fastest = s
                    .complex_eigenvalues()
                    .iter()
                    .map(|z| z.re)
                    .fold(fastest, f64::min)
            }
            None => schur_failures += 1,
        }
    }
    eprintln!("inner: Schur did not converge at {schur_failures} of 16 points");
    eprintln!(
        "inner: fastest pole {fastest:.1} rad/s, rho(Ad) points {:.6} centres {:.6}; outer: points {:.6} centres {:.6}",
        di.spectral_radius_at_points(),
        di.spectral_radius_at_cell_centres(),
        dout.spectral_radius_at_points(),
        dout.spectral_radius_at_cell_centres()
    );
    assert!(fastest < -1000.0 && fastest > -2000.0);
    assert!(di.spectral_radius_at_points() <= 1.0 + 1e-9);
}

#[test]
fn anti_windup_gain_solves_the_filter_riccati_equation_and_stabilises_the_observer() {
    // Independent check of the doubling algorithm: the returned L must come from a P that
    // satisfies the Riccati equation (residual, computed here), and Ad - L C must be stable
    // although Ad itself is not (shoal's outer controller has slow unstable pairs).
    use fmu_auv::anti_windup::observer_gain;
    use fmu_auv::controller::{GriddedLpv, spectral_radius, zoh};
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../controllers/outer.json"
    ))
    .unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let c = GriddedLpv::from_json("outer", &v).unwrap();
    let pt = &c.points[0];
    let (ad, _) = zoh(&pt.a, &pt.b, 0.033);
    assert!(
        spectral_radius(&ad) > 1.0,
        "the test needs an unstable controller"
    );
    let l = observer_gain(&ad, &pt.c).unwrap();
    let closed = &ad - &l * &pt.c;
    let radius = spectral_radius(&closed);
    assert!(radius < 1.0, "{radius}");
    // The steady error covariance of the observer with this gain, from the Lyapunov equation
    // P = (Ad - L C) P (Ad - L C)' + I + L L' (Smith's doubling, not the Riccati code): for the
    // Kalman gain, and only for it, L = Ad P C' (C P C' + I)^-1 again.
    let n = ad.nrows();
    let (mut p, mut a) = (
        nalgebra::DMatrix::<f64>::identity(n, n) + &l * l.transpose(),
        closed.clone(),
    );
    for _ in 0..64 {
        p = &p + &a * &p * a.transpose();
        a = &a * &a;
    }
    // The Kalman gain is the one for which this P reproduces L.
    let s = &pt.c * &p * pt.c.transpose() + nalgebra::DMatrix::identity(pt.c.nrows(), pt.c.nrows());
    let l_again = &ad * &p * pt.c.transpose() * s.try_inverse().unwrap();
    let rel = (&l_again - &l).abs().max() / l.abs().max();
    eprintln!(
        "anti-windup: spectral radius {:.6} -> {radius:.6}, gain residual {rel:.1e}, |L| {:.6}",
        spectral_radius(&ad),
        l.norm()
    );
    // (The mode unobservable from y, at |z| = 0.9999, makes P ill-conditioned: about 1e4.)
    assert!(rel < 1e-4, "{rel}");
}
