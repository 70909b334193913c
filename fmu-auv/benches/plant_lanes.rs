//! Cost of one simulated second of four Hippocampus plants (RK4 at 1 ms, held forces and
//! currents, 100 communication steps of 10 ms as auv.fmu takes them): four scalar
//! `Hippocampus::integrate` calls per step against one `integrate_lanes` call, which gives the
//! same bits, and the sines and cosines that both call one by one. Results in BENCH_NOTES.md.

use criterion::{Criterion, criterion_group, criterion_main};
use fmu_auv::params::HippoParams;
use fmu_auv::plant::{Hippocampus, State, state};
use fmu_auv::plant_lanes::{LANES, Row, integrate_lanes, lane, set_lane};
use nalgebra::{Vector3, Vector6};
use std::hint::black_box;

/// Four different vehicles in motion, each with its own thrust, torques and current.
fn vehicles() -> [(State, Vector6<f64>, Vector3<f64>); LANES] {
    std::array::from_fn(|l| {
        let a = l as f64;
        (
            state(
                [a, -2.0 * a, 1.0 + a],
                [0.1 * a, -0.2 + 0.1 * a, 0.7 * a - 1.0],
                [
                    0.5 + 0.1 * a,
                    0.05,
                    -0.02 * a,
                    0.3 - 0.1 * a,
                    0.2,
                    -0.4 + 0.2 * a,
                ],
            ),
            Vector6::new(1.0 + a, 0.0, 0.0, 0.01 * a, -0.02, 0.03),
            Vector3::new(0.1 * a, -0.2, 0.05),
        )
    })
}

fn bench(c: &mut Criterion) {
    let p = Hippocampus::new(HippoParams::default()).unwrap();
    let (h, sub) = (0.01, 1e-3);
    let v = vehicles();
    let mut x0 = [[0.0; LANES]; 12];
    let mut tau = [[0.0; LANES]; 6];
    let mut vc = [[0.0; LANES]; 3];
    for (l, (x, t, c)) in v.iter().enumerate() {
        set_lane(&mut x0, l, &std::array::from_fn(|k| x[k]));
        set_lane(&mut tau, l, &std::array::from_fn(|k| t[k]));
        set_lane(&mut vc, l, &std::array::from_fn(|k| c[k]));
    }
    // The two sides must compute the same thing, or the comparison says nothing.
    let mut check = x0;
    integrate_lanes(&p, &mut check, h, sub, &tau, &vc);
    for (l, (x, t, c)) in v.iter().enumerate() {
        let s = p.integrate(x, h, sub, t, c);
        assert_eq!(
            lane(&check, l).map(f64::to_bits),
            std::array::from_fn(|k| s[k].to_bits())
        );
    }

    let mut g = c.benchmark_group("one simulated second of 4 Hippocampus plants (1 ms RK4)");
    g.bench_function("4 x Hippocampus::integrate", |b| {
        b.iter(|| {
            let mut x = v.map(|(x, _, _)| x);
            for _ in 0..100 {
                for (x, (_, t, c)) in x.iter_mut().zip(&v) {
                    *x = p.integrate(black_box(x), h, sub, t, c);
                }
            }
            black_box(x)
        })
    });
    g.bench_function("integrate_lanes", |b| {
        b.iter(|| {
            let mut x: [Row; 12] = x0;
            for _ in 0..100 {
                integrate_lanes(&p, black_box(&mut x), h, sub, &tau, &vc);
            }
            black_box(x)
        })
    });
    // The floor of both: the 4 vehicles x 1000 sub-steps x 4 stages x 3 angles of `sin_cos`
    // that each side calls one at a time (vectorising them would need a sine with glibc's bits).
    g.bench_function("the 48 000 sin_cos calls of both", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for i in 0..48_000 {
                let (s, c) = black_box(0.3 + i as f64 * 1e-5).sin_cos();
                acc += s + c;
            }
            black_box(acc)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
