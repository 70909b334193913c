//! Cost of one flock step per agent at realistic density (9 neighbours each on average, the
//! same at every N; see [`swarm`]).
//!
//! * `do_step`: one `fmi2DoStep` equivalent — a communication step of 0.1 s with the inputs
//!   (x, v, grad, hess) held: one neighbour search + force evaluation and the exact update.
//! * `rk4_substep`: one 10 ms RK4 sub-step of the ideal closed loop (four force evaluations and
//!   four field samples of a quadratic field).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use fmu_flock::graph::Graph;
use fmu_flock::neighbors::CellGrid;
use fmu_flock::{Coupling, FieldSample, Measured, Network, Params};
use rand::{Rng, SeedableRng, rngs::StdRng};
use std::hint::black_box;

/// Target mean number of neighbours within r = 8.4 m.
const NEIGHBOURS: f64 = 9.0;

/// Uniform random agents in a cube whose side is calibrated so that the *measured* mean
/// neighbour count is [`NEIGHBOURS`] at every N. A cube sized for 9 expected neighbours in the
/// bulk (volume per agent 4/3 pi r^3 / 9) gives fewer at small N, where most agents sit near a
/// face (6.2 at N = 100 against 8.5 at N = 10 000), which made per-agent costs incomparable
/// across N. The same points are rescaled (fixed seed), the side found by fixed-point iteration.
fn swarm(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let r: f64 = 8.4;
    let mut rng = StdRng::seed_from_u64(seed);
    let unit: Vec<[f64; 3]> = (0..n)
        .map(|_| std::array::from_fn(|_| rng.random_range(0.0..1.0)))
        .collect();
    let scaled = |side: f64| -> Vec<[f64; 3]> {
        unit.iter()
            .map(|u| [u[0] * side, u[1] * side, u[2] * side])
            .collect()
    };
    let mut side = (n as f64 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) / NEIGHBOURS).cbrt();
    if n <= 10 {
        // Fewer than 10 agents cannot average 9 neighbours; keep the bulk-density cube.
        return scaled(side);
    }
    for _ in 0..30 {
        let mean = mean_neighbours(&scaled(side));
        if (mean - NEIGHBOURS).abs() < 0.02 {
            break;
        }
        side *= (mean / NEIGHBOURS).powf(1.0 / 3.0);
    }
    scaled(side)
}

fn mean_neighbours(x: &[[f64; 3]]) -> f64 {
    let params = Params::default();
    let links = Graph::proximity(&params.kernel(), &mut CellGrid::new(), x, false, false).links();
    2.0 * links as f64 / x.len() as f64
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
        // Eq. (9), the coupling the benchmark history measured.
        let params = Params {
            coupling: Coupling::Measured,
            ..Params::default()
        };
        eprintln!("N = {n}: mean neighbours {:.2}", mean_neighbours(&x));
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
    // What an output refresh costs on top of the step (fmu.rs `outputs`): proximity graph and
    // lambda2 (dense eigensolver up to 300 agents, Lanczos beyond).
    let mut group = c.benchmark_group("flock_outputs");
    group.sample_size(10);
    for n in [100usize, 1000, 10_000] {
        let x = swarm(n, 1);
        let kernel = Params::default().kernel();
        let mut grid = CellGrid::new();
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::new("lambda2", n), &n, |b, _| {
            b.iter(|| Graph::proximity(&kernel, &mut grid, black_box(&x), false, true).lambda2())
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
