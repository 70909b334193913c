//! The vehicles' short-range repulsion and the references that wait for their vehicles
//! (issue 20 items 1 and 2; fmu_flock::safety, fmu_flock::network::progress).

use fmu_flock::network::{Coupling, FieldSample, Measured, Network, Params, progress};
use fmu_flock::safety::Repulsion;

const R: Repulsion = Repulsion {
    d_safe: 1.0,
    gain: 1.0,
};

fn norm(a: &[f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// A small deterministic generator (xorshift), so the sampled points are the same everywhere.
struct Points(u64);

impl Points {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn within(&mut self, r: f64) -> [f64; 3] {
        [0, 1, 2].map(|_| r * (2.0 * self.unit() - 1.0))
    }
}

#[test]
fn the_pair_force_is_finite_and_continuous_everywhere() {
    // Points all over the range and beyond, plus the special ones: coincidence, the one zero
    // (epsilon along the tie-break direction), the edge of the range.
    let eps = 1e-3 * R.d_safe;
    let mut pts = Points(7);
    let mut zs: Vec<[f64; 3]> = (0..20_000).map(|_| pts.within(2.5 * R.d_safe)).collect();
    zs.extend([
        [0.0; 3],
        [0.6 * eps, 0.8 * eps, 0.0],
        [-0.6 * eps, -0.8 * eps, 0.0],
        [2.0 * R.d_safe, 0.0, 0.0],
        [0.0, 0.0, R.d_safe],
    ]);
    let dvs = [[0.0; 3], [0.3, -0.2, 0.1], [-0.6, 0.0, 0.0]];
    let mut worst_ratio = 0.0f64;
    for z in &zs {
        for dv in &dvs {
            for lower in [true, false] {
                let f = R.pair(z, dv, lower);
                assert!(f.iter().all(|c| c.is_finite()), "{z:?} {dv:?}: {f:?}");
                // Bounded: at most w^2 (k d + 2 sqrt(k) |dv|) with w <= 2.
                assert!(
                    norm(&f) <= 4.0 * (1.0 + 2.0 * norm(dv)) + 1e-12,
                    "{z:?}: {f:?}"
                );
                // Continuous: the change over a step of 1e-9 m shrinks with the step (no jump),
                // also at coincidence and at the zero.
                for delta in [1e-6, 1e-9] {
                    let mut worst = 0.0f64;
                    for k in 0..3 {
                        let mut y = *z;
                        y[k] += delta;
                        worst = worst.max(norm(&sub(&R.pair(&y, dv, lower), &f)));
                    }
                    // The direction turns fastest within epsilon: |df| <= |f| delta / epsilon
                    // there, and much less elsewhere.
                    worst_ratio = worst_ratio.max(worst / delta);
                    assert!(
                        worst <= 20.0 * delta / eps,
                        "{z:?} {dv:?}: a jump of {worst} over {delta} m"
                    );
                }
            }
        }
    }
    eprintln!("largest |df| / |dz| over the samples: {worst_ratio:.1} 1/s^2");
}

#[test]
fn the_push_grows_as_a_pair_approaches_and_acts_only_within_twice_d_safe() {
    let still = [0.0; 3];
    let mut last = 0.0;
    for k in (1..=400).rev() {
        let s = 2.2 * R.d_safe * k as f64 / 400.0;
        let f = R.pair(&[s, 0.0, 0.0], &still, true);
        // Away from the other vehicle (which is at +x).
        let m = norm(&f);
        // (Off the axis by the tie-break's epsilon = 1e-3 d_safe only.)
        assert!(
            f[0] <= 0.0 && f[1].abs() <= 1e-3 * m * R.d_safe / s,
            "{s}: {f:?}"
        );
        if s >= 2.0 * R.d_safe {
            assert_eq!(m, 0.0, "{s}");
        } else {
            assert!(m > last, "at {s} m the push {m} is not above {last}");
        }
        last = m;
    }
    let at = |s: f64| norm(&R.pair(&[0.0, s, 0.0], &still, false));
    assert!((at(R.d_safe) - R.gain * R.d_safe).abs() < 1e-12);
    // Coincident: 4 k d_safe along the tie-break direction, each vehicle the other way.
    let (a, b) = (R.pair(&still, &still, true), R.pair(&still, &still, false));
    assert!((norm(&a) - 4.0 * R.gain * R.d_safe).abs() < 1e-12, "{a:?}");
    assert_eq!(a.map(|c| -c), b);
    // Damping acts on the approach only (along n, which is off the axis by epsilon).
    let closing = norm(&R.pair(&[1.0, 0.0, 0.0], &[0.3, 0.0, 0.0], true));
    let opening = norm(&R.pair(&[1.0, 0.0, 0.0], &[-0.3, 0.0, 0.0], true));
    assert!((closing - (1.0 + 2.0 * 0.3)).abs() < 1e-6, "{closing}");
    assert!((opening - 1.0).abs() < 1e-6, "{opening}");
}

fn flat(_: &[f64; 3]) -> FieldSample {
    FieldSample::default()
}

/// The paper's quadratic field with its minimum at `c`: F = |x - c|^2.
fn bowl(c: [f64; 3]) -> impl Fn(&[f64; 3]) -> FieldSample {
    move |x| FieldSample {
        f: norm(&sub(x, &c)).powi(2),
        grad: [0, 1, 2].map(|k| 2.0 * (x[k] - c[k])),
        hess: [2.0, 0.0, 0.0, 2.0, 0.0, 2.0],
    }
}

/// Flies `net` for `seconds` at h = 0.1 s with vehicles that follow their references through
/// a first-order lag of `tau` [s] (0: perfect tracking, x = q, v = p), in the field `f`; the
/// smallest vehicle distance over the run.
fn fly(net: &mut Network, seconds: f64, tau: f64, f: &dyn Fn(&[f64; 3]) -> FieldSample) -> f64 {
    let h = 0.1;
    let n = net.len();
    let mut x: Vec<[f64; 3]> = net.q().to_vec();
    let mut v: Vec<[f64; 3]> = net.p().to_vec();
    let mut closest = f64::INFINITY;
    for _ in 0..(seconds / h).round() as usize {
        if tau == 0.0 {
            x = net.q().to_vec();
            v = net.p().to_vec();
        }
        for i in 0..n {
            for j in i + 1..n {
                closest = closest.min(norm(&sub(&x[i], &x[j])));
            }
        }
        let (grad, hess): (Vec<_>, Vec<_>) = x.iter().map(|x| (f(x).grad, f(x).hess)).unzip();
        let m = Measured {
            x: &x,
            v: &v,
            grad: &grad,
            hess: &hess,
        };
        net.step_measured(h, &m).unwrap();
        if tau > 0.0 {
            // The vehicle closes on its reference at rate 1/tau, substepped at 1 ms.
            for _ in 0..100 {
                for i in 0..n {
                    for k in 0..3 {
                        let vel = net.p()[i][k] + (net.q()[i][k] - x[i][k]) / tau;
                        v[i][k] = vel;
                        x[i][k] += 1e-3 * vel;
                    }
                }
            }
        }
    }
    closest
}

#[test]
fn two_agents_started_at_the_same_point_separate() {
    for coupling in [Coupling::Measured, Coupling::Reference] {
        for dim in [2, 3] {
            let run = |d_safe: f64| {
                let params = Params {
                    coupling,
                    dim,
                    d_safe,
                    ..Params::default()
                };
                let start = vec![[3.0, -2.0, 1.0]; 2];
                let mut net = Network::new(params, start, vec![[0.0; 3]; 2]).unwrap();
                fly(&mut net, 30.0, 0.0, &flat);
                norm(&sub(&net.q()[0], &net.q()[1]))
            };
            let (with, without) = (run(1.0), run(0.0));
            eprintln!(
                "{coupling:?}, {dim}D: coincident agents {with:.3} m apart after 30 s \
                 ({without} m without the repulsion)"
            );
            // The lattice takes over once they are apart: they end at its distance d = 7 m.
            assert!(with > 6.0, "{coupling:?} {dim}D: {with}");
            assert_eq!(without, 0.0, "the lattice alone cannot separate them");
        }
    }
    // The ideal flock's own integrator too.
    let mut net = Network::new(Params::default(), vec![[0.0; 3]; 2], vec![[0.0; 3]; 2]).unwrap();
    for _ in 0..300 {
        net.step_closed_loop(0.1, &mut flat);
    }
    assert!(norm(&sub(&net.q()[0], &net.q()[1])) > 6.0);
}

#[test]
fn two_agents_driven_head_on_at_the_largest_reference_speed_never_come_closer_than_d_safe() {
    // The scenarios' reference speed limit, 0.3 m/s; each agent starts at it towards the other
    // and a source between them pulls both on (k2 = 0.5: the field alone would merge them; at
    // d_safe the pull is 0.5 m/s^2, half the k d_safe = 1 m/s^2 the repulsion holds against).
    // The lattice is made too short to help (d = 0.5 m), so the repulsion does the work.
    let v = 0.3;
    let mut closest_all = f64::INFINITY;
    for (dim, dir) in [
        (3, [0.0, 0.0, 1.0]),
        (3, [0.48, 0.6, 0.64]),
        (2, [0.6, -0.8, 0.0]),
    ] {
        for coupling in [Coupling::Measured, Coupling::Reference] {
            for tau in [0.0, 1.0] {
                let params = Params {
                    d: 0.5,
                    r: 0.6,
                    k2: 0.5,
                    c: 0.5,
                    v_max: v,
                    dim,
                    coupling,
                    ..Params::default()
                };
                let d_safe = params.d_safe;
                let at = |s: f64| dir.map(|c| s * c);
                let q0 = vec![at(-10.0), at(10.0)];
                let p0 = vec![at(v), at(-v)];
                let mut net = Network::new(params, q0, p0).unwrap();
                let closest = fly(&mut net, 200.0, tau, &bowl([0.0; 3]));
                eprintln!(
                    "head-on along {dir:?} ({dim}D, {coupling:?}, vehicle lag {tau} s): \
                     closest {closest:.3} m"
                );
                assert!(closest >= d_safe, "{dir:?} {coupling:?} {tau}: {closest} m");
                closest_all = closest_all.min(closest);
            }
        }
    }
    // Without the repulsion the same pairs meet.
    let params = Params {
        d: 0.5,
        r: 0.6,
        k2: 0.5,
        c: 0.5,
        v_max: v,
        d_safe: 0.0,
        ..Params::default()
    };
    let mut net = Network::new(
        params,
        vec![[0.0, 0.0, -10.0], [0.0, 0.0, 10.0]],
        vec![[0.0, 0.0, v], [0.0, 0.0, -v]],
    )
    .unwrap();
    let closest = fly(&mut net, 200.0, 0.0, &bowl([0.0; 3]));
    assert!(closest < 0.5, "without the repulsion: {closest} m");
    eprintln!(
        "closest of all head-on runs {closest_all:.3} m; without the repulsion {closest:.3} m"
    );
}

#[test]
fn a_reference_waits_for_its_vehicle() {
    assert_eq!(progress(0.9, 1.0), 1.0);
    assert_eq!(progress(1.5, 1.0), 0.5);
    assert_eq!(progress(2.5, 1.0), 0.0);
    assert_eq!(progress(50.0, 0.0), 1.0);
    // A vehicle stuck at the origin under a constant pull of 0.5 m/s^2 (no friction, no
    // tethers): without waiting its reference runs away (p = a t, 2500 m after 100 s); with
    // `reach` it stays within 2 reach of the vehicle and comes to rest there, in both couplings.
    let m = Measured {
        x: &[[0.0; 3]],
        v: &[[0.0; 3]],
        grad: &[[-0.5, 0.0, 0.0]],
        hess: &[[0.0; 6]],
    };
    for coupling in [Coupling::Measured, Coupling::Reference] {
        let params = Params {
            k2: 1.0,
            c: 0.0,
            coupling,
            reach: 1.0,
            ..Params::default()
        };
        let mut net = Network::new(params, vec![[0.0; 3]], vec![[0.0; 3]]).unwrap();
        let mut farthest = 0.0f64;
        for _ in 0..1000 {
            net.step_measured(0.1, &m).unwrap();
            farthest = farthest.max(norm(&net.q()[0]));
        }
        let (q, p) = (net.q()[0], net.p()[0]);
        eprintln!(
            "{coupling:?}: waiting reference at {q:?} m, p_ref {p:?} m/s, farthest {farthest:.4} m"
        );
        assert!(farthest <= 2.0 + 0.01, "{coupling:?}: {farthest}");
        assert!(norm(&p) <= 0.05 + 1e-12, "{coupling:?}: p_ref {p:?}");
        // The reference still moves freely towards its vehicle and sideways: a pull back
        // towards the vehicle brings it in.
        let back = Measured {
            grad: &[[0.5, 0.0, 0.0]],
            ..m
        };
        for _ in 0..100 {
            net.step_measured(0.1, &back).unwrap();
        }
        assert!(net.q()[0][0] < 1.0, "{coupling:?}: {:?}", net.q()[0]);
    }
}
