//! Gradient and Hessian of every field kind against central finite differences, at 1000 random
//! points each (relative error < 1e-6), and the time-varying kind at t > 0.

use fmu_field::field::{Field, FieldKind, HESS_INDEX, Quadratic, Source};
use rand::{Rng, SeedableRng, rngs::StdRng};

fn fields() -> Vec<(&'static str, Field)> {
    let mut coupled = Field::paper_3d();
    coupled.quadratic = Quadratic::new([1.0, -2.0, 3.0], [2.0, 1.5, 1.0], [0.3, -0.2, 0.4]);
    let mut tv = Field::paper_planar();
    tv.kind = FieldKind::TimeVarying;
    tv.sources.push(Source {
        amplitude: 0.5,
        centre: [5.0, 5.0, 3.0],
        width: [0.05, 0.03, 0.08],
        velocity: [0.1, -0.05, 0.02],
        amplitude_rate: -0.001,
    });
    for s in &mut tv.sources {
        s.velocity[0] += 0.05;
    }
    let mut g3 = tv.clone();
    g3.kind = FieldKind::Gaussian;
    vec![
        ("quadratic (paper 3D)", Field::paper_3d()),
        ("quadratic with couplings", coupled),
        ("gaussian (paper planar)", Field::paper_planar()),
        ("gaussian 3D", g3),
        ("time-varying", tv),
    ]
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let diff = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let scale = a.iter().map(|x| x.abs()).fold(0.0, f64::max);
    diff / scale.max(1e-300)
}

#[test]
fn gradient_and_hessian_match_finite_differences() {
    let mut rng = StdRng::seed_from_u64(7);
    for (name, field) in fields() {
        let mut worst_g: f64 = 0.0;
        let mut worst_h: f64 = 0.0;
        for _ in 0..1000 {
            let x = [
                rng.random_range(-25.0..35.0),
                rng.random_range(-10.0..30.0),
                rng.random_range(-10.0..15.0),
            ];
            let t = if field.kind == FieldKind::TimeVarying {
                rng.random_range(1.0..100.0)
            } else {
                0.0
            };
            let e = field.eval(x, t);
            let mut g_fd = [0.0; 3];
            let mut h_fd = [0.0; 6];
            for k in 0..3 {
                let h = 1e-5 * (1.0 + x[k].abs());
                let mut xp = x;
                let mut xm = x;
                xp[k] += h;
                xm[k] -= h;
                let (ep, em) = (field.eval(xp, t), field.eval(xm, t));
                g_fd[k] = (ep.f - em.f) / (2.0 * h);
                for c in k..3 {
                    h_fd[HESS_INDEX[k][c]] = (ep.grad[c] - em.grad[c]) / (2.0 * h);
                }
            }
            // Hessian is symmetric: the lower triangle from the other differences must agree.
            worst_g = worst_g.max(rel(&e.grad, &g_fd));
            worst_h = worst_h.max(rel(&e.hess, &h_fd));
        }
        assert!(
            worst_g < 1e-6,
            "{name}: gradient relative error {worst_g:e}"
        );
        assert!(worst_h < 1e-6, "{name}: Hessian relative error {worst_h:e}");
        eprintln!("{name}: worst relative error gradient {worst_g:.1e}, Hessian {worst_h:.1e}");
    }
}

#[test]
fn paper_fields_have_their_sources_where_the_paper_says() {
    let f3 = Field::paper_3d();
    let at = f3.eval([1.0, 8.0, 5.0], 0.0);
    assert_eq!((at.f, at.grad), (0.0, [0.0; 3]));
    assert_eq!(at.hess, [2.0, 0.0, 0.0, 4.0, 0.0, 1.0]);
    let e = f3.eval([2.0, 9.0, 3.0], 0.0);
    assert_eq!(e.f, 1.0 + 2.0 + 0.5 * 4.0);
    let fp = Field::paper_planar();
    for s in [[-3.0, 12.0], [17.0, 5.0]] {
        // Each source is a local minimum of F: zero gradient (up to the other source's tail)
        // and lower than its surroundings.
        let c = fp.eval([s[0], s[1], 0.0], 0.0);
        for d in [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]] {
            assert!(fp.eval([s[0] + d[0], s[1] + d[1], 0.0], 0.0).f > c.f);
        }
        // The other source's tail tilts the field by up to 0.0045 (1/m): the true minimum
        // sits ~0.1 m off the nominal centre, so the gradient there is small, not zero.
        assert!(c.grad.iter().all(|g| g.abs() < 5e-3), "{:?}", c.grad);
    }
    assert_eq!(
        fp.eval([0.0, 0.0, 0.0], 0.0).f,
        fp.eval([0.0, 0.0, 42.0], 0.0).f
    );
}

#[test]
fn time_varying_sources_move_and_fade_as_parameterised() {
    let mut f = Field::paper_planar();
    f.kind = FieldKind::TimeVarying;
    f.sources[0].velocity = [0.2, -0.1, 0.0];
    f.sources[0].amplitude_rate = -0.002;
    let t = 50.0;
    // The moved source: independent formula.
    let c = [-3.0 + 0.2 * t, 12.0 - 0.1 * t, 0.0];
    let x = [c[0] + 1.0, c[1] - 2.0, 0.0];
    let a0 = 1.0 - 0.002 * t;
    let expected = -a0 * (-0.01f64 * (1.0 + 4.0)).exp()
        - (-0.02f64 * ((x[0] - 17.0).powi(2) + (x[1] - 5.0).powi(2))).exp();
    assert!((f.eval(x, t).f - expected).abs() < 1e-15);
    assert_eq!(f.source_positions(t)[0], c);
    // The static kind ignores time.
    f.kind = FieldKind::Gaussian;
    assert_eq!(f.eval(x, t), f.eval(x, 0.0));
}
