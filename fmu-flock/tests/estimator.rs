//! The estimator of `sensing = estimated` against the exact derivatives of the shipped fields
//! (fmu-field): exact on a quadratic field without noise, errors that shrink with the spread
//! as a quadratic model's must on a Gaussian field, noise reaching the estimate as 1/spread
//! (gradient) and 1/spread^2 (Hessian), and what an agent without neighbours gets.

use fmu_field::field::{Field, Quadratic};
use fmu_flock::estimator::{Fit, Sample, estimate};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn normal(rng: &mut StdRng) -> f64 {
    let (u, v): (f64, f64) = (rng.random::<f64>().max(f64::MIN_POSITIVE), rng.random());
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

fn direction(rng: &mut StdRng, planar: bool) -> [f64; 3] {
    loop {
        let v = [
            normal(rng),
            normal(rng),
            if planar { 0.0 } else { normal(rng) },
        ];
        let n = v.iter().map(|c| c * c).sum::<f64>().sqrt();
        if n > 1e-6 {
            return v.map(|c| c / n);
        }
    }
}

/// An agent at `x` with 12 neighbours at 0.8-1.2 `spread` in random directions and its own
/// last 10 samples along a straight path of 0.3 m; each value gets `noise` times a normal draw.
fn samples(
    field: &Field,
    x: [f64; 3],
    spread: f64,
    noise: f64,
    planar: bool,
    rng: &mut StdRng,
) -> Vec<Sample> {
    let heading = direction(rng, planar);
    let mut at: Vec<[f64; 3]> = (0..10)
        .map(|k| [0, 1, 2].map(|c| x[c] - 0.03 * k as f64 * heading[c]))
        .collect();
    for _ in 0..12 {
        let (d, r) = (
            direction(rng, planar),
            spread * (0.8 + 0.4 * rng.random::<f64>()),
        );
        at.push([0, 1, 2].map(|c| x[c] + r * d[c]));
    }
    at.into_iter()
        .map(|at| Sample {
            at,
            value: field.eval(at, 0.0).f + noise * normal(rng),
            weight: 1.0,
        })
        .collect()
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|c| c * c).sum::<f64>().sqrt()
}

/// The Frobenius norm of a Hessian given as xx, xy, xz, yy, yz, zz.
fn hess_norm(h: &[f64; 6]) -> f64 {
    let sq = |k: usize| h[k] * h[k];
    (sq(0) + sq(3) + sq(5) + 2.0 * (sq(1) + sq(2) + sq(4))).sqrt()
}

/// The median relative errors of gradient and Hessian over `agents` random agents in the box.
fn median_errors(
    field: &Field,
    planar: bool,
    low: [f64; 3],
    high: [f64; 3],
    spread: f64,
    noise: f64,
) -> (f64, f64) {
    let mut rng = StdRng::seed_from_u64(7);
    let (mut eg, mut eh) = (Vec::new(), Vec::new());
    for _ in 0..300 {
        let x = [0, 1, 2].map(|k| low[k] + (high[k] - low[k]) * rng.random::<f64>());
        let e = estimate(
            x,
            &samples(field, x, spread, noise, planar, &mut rng),
            planar,
        );
        let truth = field.eval(x, 0.0);
        let mut th = truth.hess;
        if planar {
            for k in [2, 4, 5] {
                th[k] = 0.0;
            }
        }
        let dg: Vec<f64> = (0..3).map(|k| e.grad[k] - truth.grad[k]).collect();
        let dh: [f64; 6] = std::array::from_fn(|k| e.hess[k] - th[k]);
        eg.push(norm(&dg) / norm(&truth.grad));
        eh.push(hess_norm(&dh) / hess_norm(&th));
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    (median(eg), median(eh))
}

#[test]
fn a_quadratic_field_is_recovered_exactly_without_noise() {
    let coupled = Field {
        quadratic: Quadratic::new([-2.0, 3.0, 1.0], [1.5, 0.7, 2.0], [0.3, -0.2, 0.4]),
        ..Field::paper_3d()
    };
    let mut rng = StdRng::seed_from_u64(1);
    for field in [Field::paper_3d(), coupled] {
        for _ in 0..100 {
            let x = [0, 1, 2].map(|_| 30.0 * rng.random::<f64>() - 10.0);
            let spread = 0.5 + 10.0 * rng.random::<f64>();
            let e = estimate(x, &samples(&field, x, spread, 0.0, false, &mut rng), false);
            let truth = field.eval(x, 0.0);
            assert_eq!(e.fit, Fit::Quadratic);
            let dg: Vec<f64> = (0..3).map(|k| e.grad[k] - truth.grad[k]).collect();
            let dh: [f64; 6] = std::array::from_fn(|k| e.hess[k] - truth.hess[k]);
            assert!(
                norm(&dg) <= 1e-9 * norm(&truth.grad).max(1.0),
                "{e:?} {truth:?}"
            );
            assert!(
                hess_norm(&dh) <= 1e-9 * hess_norm(&truth.hess),
                "{e:?} {truth:?}"
            );
        }
    }
}

#[test]
fn on_a_gaussian_field_the_error_shrinks_with_the_spread_as_a_quadratic_models_does() {
    // Fitting a quadratic to a smooth field leaves the third derivatives: gradient error of
    // order spread^2, Hessian error of order spread (factors 4 and 2 per halving).
    let (low, high) = ([-15.0, -5.0, 0.0], [25.0, 25.0, 0.0]);
    let field = Field::paper_planar();
    let at = |s| median_errors(&field, true, low, high, s, 0.0);
    let (g4, h4) = at(4.0);
    let (g2, h2) = at(2.0);
    let (g1, h1) = at(1.0);
    for (wide, narrow) in [(g4, g2), (g2, g1)] {
        assert!(wide / narrow > 3.0, "gradient: {g4} {g2} {g1}");
    }
    for (wide, narrow) in [(h4, h2), (h2, h1)] {
        assert!(wide / narrow > 1.6, "Hessian: {h4} {h2} {h1}");
    }
    assert!(g1 < 0.02 && h1 < 0.05, "at 1 m: {g1} {h1}");
}

#[test]
fn noise_reaches_the_gradient_as_one_over_the_spread_and_the_hessian_as_its_square() {
    // On a quadratic field the whole error is noise, which the fit divides by the spread once
    // (slopes) and twice (curvatures): halving the spread doubles and quadruples it.
    let (low, high) = ([-20.0, -15.0, -10.0], [20.0, 25.0, 15.0]);
    let field = Field::paper_3d();
    let (g7, h7) = median_errors(&field, false, low, high, 7.0, 1.0);
    let (g35, h35) = median_errors(&field, false, low, high, 3.5, 1.0);
    assert!((g35 / g7 - 2.0).abs() < 0.3, "{g7} {g35}");
    assert!((h35 / h7 - 4.0).abs() < 0.6, "{h7} {h35}");
    // And it grows with the noise in proportion.
    let (g7_more, _) = median_errors(&field, false, low, high, 7.0, 4.0);
    assert!((g7_more / g7 - 4.0).abs() < 0.4, "{g7} {g7_more}");
}

#[test]
fn an_agent_without_neighbours_gets_what_its_own_samples_determine() {
    let field = Field::paper_3d();
    let x = [4.0, 2.0, -1.0];
    let one = |at: [f64; 3]| Sample {
        at,
        value: field.eval(at, 0.0).f,
        weight: 1.0,
    };
    // No sample, or only the current one: no gradient, no Hessian.
    for samples in [vec![], vec![one(x)]] {
        let e = estimate(x, &samples, false);
        assert_eq!((e.fit, e.grad, e.hess), (Fit::None, [0.0; 3], [0.0; 6]));
    }
    // Its own path, a line along x: the slope along it, nothing across, no curvature.
    let path: Vec<Sample> = (0..10)
        .map(|k| one([x[0] - 0.03 * k as f64, x[1], x[2]]))
        .collect();
    let e = estimate(x, &path, false);
    let truth = field.eval(x, 0.0);
    assert_eq!(e.fit, Fit::Linear);
    assert!(
        (e.grad[0] - truth.grad[0]).abs() < 0.05 * truth.grad[0].abs(),
        "{e:?}"
    );
    assert_eq!((e.grad[1], e.grad[2], e.hess), (0.0, 0.0, [0.0; 6]));
    // Neighbours all in one horizontal plane: no z slope or curvature can be known, so the
    // quadratic model is refused and the linear one gives the in-plane slopes only.
    let mut flat = path.clone();
    for k in 0..8 {
        let a = k as f64 * std::f64::consts::FRAC_PI_4;
        flat.push(one([x[0] + 7.0 * a.cos(), x[1] + 7.0 * a.sin(), x[2]]));
    }
    let e = estimate(x, &flat, false);
    assert_eq!(e.fit, Fit::Linear);
    assert!(e.grad[2].abs() < 1e-9, "{e:?}");
    // Samples that cannot be used (not finite, weight 0) are left out, not propagated.
    let mut spoiled = flat.clone();
    spoiled.push(Sample {
        value: f64::NAN,
        ..one([0.0; 3])
    });
    spoiled.push(Sample {
        weight: 0.0,
        ..one([1e3; 3])
    });
    assert_eq!(estimate(x, &spoiled, false), e);
}
