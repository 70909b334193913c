//! How well the quasi-LPV models of §3.2 reproduce the nonlinear plant's derivatives over the
//! scheduling grids (issue 3, item 2). The stated bounds live in `lpv_model::*_ERROR_BOUND`.

use fmu_auv::lpv_model::{
    INNER_ERROR_BOUND, INNER_GRID, OUTER_ERROR_BOUND, OUTER_GRID, grid_points, inner_plant,
    outer_plant,
};
use fmu_auv::params::HippoParams;
use fmu_auv::plant::{Hippocampus, state};
use nalgebra::{DVector, Vector3, Vector6};

fn plant() -> Hippocampus {
    Hippocampus::new(HippoParams::default()).unwrap()
}

fn refine(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let n = ((hi - lo) / step).round() as usize;
    (0..=n).map(|i| lo + step * i as f64).collect()
}

/// Max error per unit speed of G_out, over angle boxes max(|theta|,|psi|) <= bound.
fn outer_errors(bounds: &[f64], scale: f64) -> Vec<f64> {
    let p = plant();
    let ang = refine(-2.0, 2.0, 0.25);
    let vel = refine(-1.0, 1.0, 0.5);
    let mut worst = vec![0.0f64; bounds.len()];
    for &th in &ang {
        for &ps in &ang {
            let (th, ps) = (th * scale, ps * scale);
            for &u in &vel {
                for &v in &vel {
                    for &w in &vel {
                        let ss = outer_plant(&[th, ps, u, v, w]);
                        for f in [0.0, 3.0] {
                            let zeta = DVector::from_vec(vec![1.0, -2.0, 0.5, u, v, w]);
                            let tau = DVector::from_vec(vec![f, th, ps]);
                            let lpv = &ss.a * &zeta + &ss.b * &tau;
                            let x =
                                state([1.0, -2.0, 0.5], [0.0, th, ps], [u, v, w, 0.0, 0.0, 0.0]);
                            let tau6 = Vector6::new(f, 0.0, 0.0, 0.0, 0.0, 0.0);
                            let nl = p.derivative(&x, &tau6, &Vector3::zeros());
                            let nl6 = [nl[0], nl[1], nl[2], nl[6], nl[7], nl[8]];
                            let err = (0..6).map(|i| (lpv[i] - nl6[i]).abs()).fold(0.0, f64::max);
                            let speed = u.abs() + v.abs() + w.abs();
                            if speed == 0.0 {
                                assert!(err < 1e-15, "at zero speed the model is exact");
                                continue;
                            }
                            let a = th.abs().max(ps.abs());
                            for (k, &b) in bounds.iter().enumerate() {
                                if a <= b * scale + 1e-12 {
                                    worst[k] = worst[k].max(err / speed);
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    worst
}

/// Max error of G_in over |theta| <= bound, |p|,|q|,|r| <= 1, |phi| <= 0.2: (absolute error of
/// the Euler-rate rows [rad/s], error of the angular-acceleration rows relative to their largest
/// magnitude at that point).
fn inner_errors(bounds: &[f64]) -> Vec<(f64, f64)> {
    let p = plant();
    let th_axis = refine(-1.0, 1.0, 0.125);
    let rate = refine(-1.0, 1.0, 0.5);
    let mut worst = vec![(0.0f64, 0.0f64); bounds.len()];
    for &th in &th_axis {
        for &pr in &rate {
            for &qr in &rate {
                for &rr in &rate {
                    let ss = inner_plant(&[th, pr, qr, rr]);
                    for phi in [-0.2, 0.0, 0.2] {
                        let tau = [0.05, -0.03, 0.02];
                        let zeta = DVector::from_vec(vec![phi, th, 0.4, pr, qr, rr]);
                        let lpv = &ss.a * &zeta + &ss.b * &DVector::from_row_slice(&tau);
                        let x = state([0.0; 3], [phi, th, 0.4], [0.0, 0.0, 0.0, pr, qr, rr]);
                        let tau6 = Vector6::new(0.0, 0.0, 0.0, tau[0], tau[1], tau[2]);
                        let nl = p.derivative(&x, &tau6, &Vector3::zeros());
                        let nl6 = [nl[3], nl[4], nl[5], nl[9], nl[10], nl[11]];
                        let kin = (0..3).map(|i| (lpv[i] - nl6[i]).abs()).fold(0.0, f64::max);
                        let scale = (3..6).map(|i| nl6[i].abs()).fold(0.0, f64::max);
                        let dyn_abs = (3..6).map(|i| (lpv[i] - nl6[i]).abs()).fold(0.0, f64::max);
                        let dyn_rel = dyn_abs / scale;
                        for (k, &b) in bounds.iter().enumerate() {
                            if th.abs() <= b + 1e-12 {
                                worst[k].0 = worst[k].0.max(kin);
                                worst[k].1 = worst[k].1.max(dyn_rel);
                            }
                        }
                    }
                }
            }
        }
    }
    worst
}

#[test]
fn outer_model_error_within_stated_bound() {
    let bounds: Vec<f64> = OUTER_ERROR_BOUND.iter().map(|b| b.0).collect();
    let worst = outer_errors(&bounds, 1.0);
    eprintln!(
        "G_out max error per unit speed: {:?}",
        bounds.iter().zip(&worst).collect::<Vec<_>>()
    );
    for (k, &(b, stated)) in OUTER_ERROR_BOUND.iter().enumerate() {
        assert!(
            worst[k] <= stated,
            "|angles| <= {b}: measured {} > stated {stated}",
            worst[k]
        );
        // The stated figure is the measurement rounded up, not a loose guess.
        assert!(
            worst[k] > 0.5 * stated,
            "|angles| <= {b}: bound {stated} is loose ({})",
            worst[k]
        );
    }
}

#[test]
fn outer_model_error_is_fourth_order_in_the_angles() {
    // Truncating cos after x^2 and sin after x^3 leaves O(x^4): halving the angles divides the
    // error by about 16. This would fail for a model that got a first- or second-order term wrong.
    let e1 = outer_errors(&[2.0], 0.1)[0];
    let e2 = outer_errors(&[2.0], 0.05)[0];
    let ratio = e1 / e2;
    eprintln!("G_out error ratio on halving the angles: {ratio}");
    assert!((13.0..19.0).contains(&ratio), "ratio {ratio}");
}

#[test]
fn inner_model_error_within_stated_bound() {
    let bounds: Vec<f64> = INNER_ERROR_BOUND.iter().map(|b| b.0).collect();
    let worst = inner_errors(&bounds);
    eprintln!(
        "G_in max error (kinematic abs, dynamic rel): {:?}",
        bounds.iter().zip(&worst).collect::<Vec<_>>()
    );
    for (k, &(b, kin, dynr)) in INNER_ERROR_BOUND.iter().enumerate() {
        let (mk, md) = worst[k];
        assert!(
            mk <= kin && md <= dynr,
            "|theta| <= {b}: measured ({mk}, {md}) > stated ({kin}, {dynr})"
        );
        assert!(
            mk > 0.5 * kin && md > 0.5 * dynr,
            "|theta| <= {b}: ({kin}, {dynr}) loose for ({mk}, {md})"
        );
    }
}

#[test]
fn inner_model_matches_the_jacobian_at_the_origin() {
    let p = plant();
    let ss = inner_plant(&[0.0; 4]);
    let idx = [3usize, 4, 5, 9, 10, 11];
    let h = 1e-8;
    for (j, &sj) in idx.iter().enumerate() {
        let mut xp = state([0.0; 3], [0.0; 3], [0.0; 6]);
        let mut xm = xp;
        xp[sj] += h;
        xm[sj] -= h;
        let dp = p.derivative(&xp, &Vector6::zeros(), &Vector3::zeros());
        let dm = p.derivative(&xm, &Vector6::zeros(), &Vector3::zeros());
        for (i, &si) in idx.iter().enumerate() {
            let jac = (dp[si] - dm[si]) / (2.0 * h);
            assert!(
                (jac - ss.a[(i, j)]).abs() < 1e-6,
                "A[{i},{j}] = {} vs Jacobian {jac}",
                ss.a[(i, j)]
            );
        }
    }
}

#[test]
fn grids_are_those_of_the_reference_file() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../controllers/reference/hippocampus-lpvtools-controllers.json"
    ))
    .unwrap();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    for (key, axes) in [("inner", &INNER_GRID[..]), ("outer", &OUTER_GRID[..])] {
        let grid: Vec<Vec<f64>> = serde_json::from_value(doc[key]["grid"].clone()).unwrap();
        let ours: Vec<Vec<f64>> = axes.iter().map(|a| a.to_vec()).collect();
        assert_eq!(grid, ours, "{key} grid");
        assert_eq!(
            grid_points(axes).len(),
            doc[key]["points"].as_array().unwrap().len()
        );
    }
    // Row-major, last axis fastest.
    let pts = grid_points(&[&[0.0, 1.0], &[10.0, 20.0, 30.0]]);
    assert_eq!(pts[1], vec![0.0, 20.0]);
    assert_eq!(pts[3], vec![1.0, 10.0]);
}
