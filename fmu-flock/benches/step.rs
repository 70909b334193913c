//! Cost of one flock step per agent at realistic density (about 6–12 neighbours each).
//!
//! * `do_step`: one `fmi2DoStep` equivalent — a communication step of 0.1 s with the inputs
//!   (x, v, grad, hess) held: one neighbour search + force evaluation and the exact update.
//! * `rk4_substep`: one 10 ms RK4 sub-step of the ideal closed loop (four force evaluations and
//!   four field samples of a quadratic field).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use fmu_flock::graph::Graph;
use fmu_flock::neighbors::CellGrid;
use fmu_flock::{FieldSample, Measured, Network, Params};
use rand::{Rng, SeedableRng, rngs::StdRng};
use std::hint::black_box;

/// Uniform random agents in a cube sized for 9 expected neighbours within r = 8.4 m
/// (boundary agents have fewer): volume per agent 4/3 pi r^3 / 9.
fn swarm(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let r: f64 = 8.4;
    let side = (n as f64 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) / 9.0).cbrt();
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| std::array::from_fn(|_| rng.random_range(0.0..side)))
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("flock");
    for n in [10usize, 100, 1000, 10_000] {
        let x = swarm(n, 1);
        let mut rng = StdRng::seed_from_u64(2);
        let v: Vec<[f64; 3]> = (0..n)
            .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
            .collect();
        let grad: Vec<[f64; 3]> = x
            .iter()
            .map(|q| [2.0 * (q[0] - 1.0), 4.0 * (q[1] - 8.0), q[2] - 5.0])
            .collect();
        let hess = vec![[2.0, 0.0, 0.0, 4.0, 0.0, 1.0]; n];
        let params = Params::default();
        let links =
            Graph::proximity(&params.kernel(), &mut CellGrid::new(), &x, false, false).links();
        eprintln!(
            "N = {n}: mean neighbours {:.2}",
            2.0 * links as f64 / n as f64
        );
        let mut net = Network::new(params, x.clone(), v.clone()).unwrap();
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::new("do_step", n), &n, |b, _| {
            let m = Measured {
                x: &x,
                v: &v,
                grad: &grad,
                hess: &hess,
            };
            b.iter(|| net.step_measured(black_box(0.1), black_box(&m)).unwrap())
        });
        let mut net = Network::new(Params::default(), x.clone(), v.clone()).unwrap();
        group.bench_with_input(BenchmarkId::new("rk4_substep", n), &n, |b, _| {
            b.iter(|| {
                // Keep the swarm where it is so every iteration measures the same density.
                net.set_state(x.clone(), v.clone(), 0.0).unwrap();
                net.step_closed_loop(black_box(0.01), &mut |q| FieldSample {
                    f: 0.0,
                    grad: [2.0 * (q[0] - 1.0), 4.0 * (q[1] - 8.0), q[2] - 5.0],
                    hess: [2.0, 0.0, 0.0, 4.0, 0.0, 1.0],
                })
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
