//! The item-1 toolkit against independent computations: H-infinity norm vs a dense frequency
//! sweep, interconnections vs direct frequency-response algebra.

use lpv_synth::ss::{Lti, StateSpace, eigenvalues, sweep_peak};
use nalgebra::{Complex, DMatrix};
use rand::{Rng, SeedableRng, rngs::StdRng};

/// A random stable system: random A shifted so its spectral abscissa is `-margin`.
fn random_stable(rng: &mut StdRng, n: usize, m: usize, p: usize, margin: f64) -> StateSpace {
    let mut a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-3.0..3.0));
    let abscissa = eigenvalues(&a)
        .unwrap()
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max);
    for i in 0..n {
        a[(i, i)] -= abscissa + margin;
    }
    let b = DMatrix::from_fn(n, m, |_, _| rng.random_range(-1.0..1.0));
    let c = DMatrix::from_fn(p, n, |_, _| rng.random_range(-1.0..1.0));
    let d = DMatrix::from_fn(p, m, |_, _| rng.random_range(-0.5..0.5));
    StateSpace::new(a, b, c, d).unwrap()
}

#[test]
fn hinf_norm_matches_dense_sweep() {
    let mut rng = StdRng::seed_from_u64(7);
    for case in 0..40 {
        let n = 1 + case % 8;
        // Small margins give sharp resonance peaks: the hard case for a sweep and for the
        // imaginary-axis eigenvalue test.
        let margin = [0.01, 0.1, 1.0][case % 3];
        let sys = random_stable(&mut rng, n, 1 + case % 3, 1 + case % 2, margin);
        let (norm, wpk) = sys.hinf_norm(1e-8).unwrap();
        let sweep = sweep_peak(&sys, 1e-3, 1e3, 20_000).unwrap();
        // The sweep is a lower bound; the norm may exceed it only by what the grid misses.
        assert!(
            norm >= sweep * (1.0 - 1e-7),
            "case {case}: norm {norm} < sweep {sweep}"
        );
        // Around the reported peak a fine local sweep must reach the norm.
        let local = if wpk.is_finite() && wpk > 0.0 {
            sweep_peak(&sys, wpk * 0.999, wpk * 1.001, 2001).unwrap()
        } else {
            sys.sigma_max(if wpk.is_finite() { wpk } else { 1e9 })
                .unwrap()
        };
        let best = local.max(sweep);
        assert!(
            (norm - best).abs() <= 1e-5 * norm,
            "case {case}: norm {norm}, best sampled {best} at {wpk}"
        );
    }
}

#[test]
fn hinf_norm_of_textbook_second_order() {
    // 1/(s^2 + 2 z w s + w^2): peak 1/(2 z sqrt(1 - z^2) w^2) for z < 1/sqrt(2).
    for &(z, w) in &[(0.05, 2.0), (0.3, 10.0), (0.01, 0.5)] {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w * w, -2.0 * z * w]);
        let sys = StateSpace::new(
            a,
            DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
            DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
            DMatrix::zeros(1, 1),
        )
        .unwrap();
        let exact = 1.0 / (2.0 * z * (1.0 - z * z).sqrt() * w * w);
        let (norm, wpk) = sys.hinf_norm(1e-9).unwrap();
        assert!((norm - exact).abs() < 1e-7 * exact, "{norm} vs {exact}");
        let wr = w * (1.0 - 2.0 * z * z).sqrt();
        assert!((wpk - wr).abs() < 1e-3 * wr, "peak at {wpk}, expected {wr}");
    }
}

#[test]
fn unstable_system_has_no_finite_norm() {
    let sys = StateSpace::new(
        DMatrix::from_row_slice(1, 1, &[0.5]),
        DMatrix::from_row_slice(1, 1, &[1.0]),
        DMatrix::from_row_slice(1, 1, &[1.0]),
        DMatrix::zeros(1, 1),
    )
    .unwrap();
    assert!(sys.hinf_norm(1e-6).is_err());
}

fn freq(sys: &StateSpace, w: f64) -> DMatrix<Complex<f64>> {
    sys.eval(Complex::new(0.0, w)).unwrap()
}

#[test]
fn interconnections_match_frequency_response_algebra() {
    let mut rng = StdRng::seed_from_u64(11);
    let g = random_stable(&mut rng, 3, 2, 2, 0.5);
    let k = random_stable(&mut rng, 2, 2, 2, 0.5);
    let h = random_stable(&mut rng, 2, 2, 2, 0.5);
    let eye = DMatrix::<Complex<f64>>::identity(2, 2);
    for &w in &[0.0, 0.3, 1.0, 7.0] {
        let (gw, kw, hw) = (freq(&g, w), freq(&k, w), freq(&h, w));
        // series: k after g
        let s = freq(&g.series(&k).unwrap(), w);
        assert!((&s - &kw * &gw).norm() < 1e-10 * (1.0 + s.norm()));
        let p = freq(&g.parallel(&h).unwrap(), w);
        assert!((&p - (&gw + &hw)).norm() < 1e-10 * (1.0 + p.norm()));
        // negative feedback: (I + G K)^-1 G
        let f = freq(&g.feedback(&k).unwrap(), w);
        let expect = (&eye + &gw * &kw).try_inverse().unwrap() * &gw;
        assert!((&f - &expect).norm() < 1e-9 * (1.0 + f.norm()));
    }
    // Lower LFT of P = [[P11 P12],[P21 P22]] (each 2x2 block) with K: P11 + P12 K (I - P22 K)^-1 P21
    let pl = random_stable(&mut rng, 4, 4, 4, 0.5);
    let mut pl = pl;
    pl.d.view_mut((2, 2), (2, 2)).fill(0.1);
    let cl = pl.lft_lower(&k).unwrap();
    for &w in &[0.0, 0.5, 3.0] {
        let pw = freq(&pl, w);
        let kw = freq(&k, w);
        let p11 = pw.view((0, 0), (2, 2)).into_owned();
        let p12 = pw.view((0, 2), (2, 2)).into_owned();
        let p21 = pw.view((2, 0), (2, 2)).into_owned();
        let p22 = pw.view((2, 2), (2, 2)).into_owned();
        let expect = &p11 + &p12 * &kw * (&eye - &p22 * &kw).try_inverse().unwrap() * &p21;
        let got = freq(&cl, w);
        assert!(
            (&got - &expect).norm() < 1e-9 * (1.0 + got.norm()),
            "w = {w}"
        );
    }
}

#[test]
fn balancing_preserves_the_transfer_function_and_evens_out_scales() {
    // A badly scaled companion-like realisation: entries spanning 1e-4..1e6.
    let a = DMatrix::from_row_slice(
        3,
        3,
        &[0.0, 1e4, 0.0, 0.0, 0.0, 1e3, -6e-1, -1.1e3 * 1e-4, -6.0],
    );
    let sys = StateSpace::new(
        a,
        DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1e2]),
        DMatrix::from_row_slice(1, 3, &[1e-3, 0.0, 0.0]),
        DMatrix::zeros(1, 1),
    )
    .unwrap();
    let (bal, t) = sys.balance();
    assert!(
        t.iter().all(|v| v.log2().fract() == 0.0),
        "powers of two: {t:?}"
    );
    for &w in &[0.0, 0.1, 1.0, 10.0, 100.0] {
        let d = (freq(&sys, w) - freq(&bal, w)).norm();
        assert!(d < 1e-9 * (1.0 + freq(&sys, w).norm()));
    }
    let spread = |m: &DMatrix<f64>| {
        let nz: Vec<f64> = m.iter().filter(|v| **v != 0.0).map(|v| v.abs()).collect();
        nz.iter().cloned().fold(0.0, f64::max) / nz.iter().cloned().fold(f64::INFINITY, f64::min)
    };
    assert!(
        spread(&bal.a) < spread(&sys.a) / 100.0,
        "{} vs {}",
        spread(&bal.a),
        spread(&sys.a)
    );
}

#[test]
fn eigenvalues_of_known_spectra() {
    // Similarity transforms of a known block-diagonal spectrum with a wide dynamic range (the
    // closed loops of the inner loop have poles from -0.1 to -2e5).
    let mut rng = StdRng::seed_from_u64(3);
    let spec: Vec<(f64, f64)> = vec![
        (-2.3e5, 0.0),
        (-1e4, 0.0),
        (-1e4, 0.0),
        (-90.0, 69.0),
        (-16.0, 27.0),
        (-0.1, 0.0),
        (-0.1, 0.0),
        (0.0, 3.0),
        (2.0, 0.0),
    ];
    let n: usize = spec
        .iter()
        .map(|&(_, im)| if im != 0.0 { 2 } else { 1 })
        .sum();
    let mut d = DMatrix::zeros(n, n);
    let mut k = 0;
    for &(re, im) in &spec {
        if im != 0.0 {
            d[(k, k)] = re;
            d[(k + 1, k + 1)] = re;
            d[(k, k + 1)] = im;
            d[(k + 1, k)] = -im;
            k += 2;
        } else {
            d[(k, k)] = re;
            k += 1;
        }
    }
    for _ in 0..20 {
        let t = DMatrix::from_fn(n, n, |i, j| {
            rng.random_range(-1.0..1.0) + if i == j { 3.0 } else { 0.0 }
        });
        let m = &t * &d * t.clone().try_inverse().unwrap();
        let mut got = eigenvalues(&m).unwrap();
        assert_eq!(got.len(), n);
        for &(re, im) in &spec {
            for sgn in if im != 0.0 {
                vec![1.0, -1.0]
            } else {
                vec![1.0]
            } {
                let target = Complex::new(re, sgn * im);
                let (pos, dist) = got
                    .iter()
                    .enumerate()
                    .map(|(i, l)| (i, (l - target).norm()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap();
                // Repeated eigenvalues are sensitive; relative 1e-6 of the largest is ample.
                assert!(
                    dist < 1e-6 * 2.3e5 + 1e-6 * target.norm(),
                    "{target} missing, nearest at {dist}"
                );
                got.remove(pos);
            }
        }
    }
}
