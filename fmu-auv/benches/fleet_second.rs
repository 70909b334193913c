//! Cost per vehicle-second of a fleet stepped in lockstep (`Fleet::step`: the inner
//! controller's blend four vehicles at a time) against the same vehicles stepped one by one
//! (`Vehicle::step`), with shoal's controllers as the scenarios fly them: one simulated second,
//! communication step 10 ms; and the inner controller's update alone, four instances one after
//! the other (`LpvInstance::step`) against the four at once (`LpvInstance::step_lanes`).
//! Results in BENCH_NOTES.md.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use fmu_auv::controller::{LANES, LaneScratch, LpvInstance};
use fmu_auv::fleet::{Fleet, Pose};
use fmu_auv::vehicle::{ControllerSet, Inputs, Vehicle, VehicleConfig};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let set = ControllerSet::at_default_periods(&fmu_auv::shipped::controller_file(false)).unwrap();
    let mut group = c.benchmark_group("one simulated second per vehicle");
    for n in [4, 20, 100] {
        // Vehicles on a ring, each behind its own reference moving at 0.3 m/s.
        let poses: Vec<Pose> = (0..n)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / n as f64;
                Pose {
                    x0: [3.0 * a.cos(), 3.0 * a.sin(), 0.0],
                    euler0: [0.0, 0.0, a],
                }
            })
            .collect();
        let inputs: Vec<Inputs> = poses
            .iter()
            .map(|p| Inputs {
                q_ref: [p.x0[0] + 1.0, p.x0[1] + 0.2, 0.1],
                p_ref: [0.3, 0.0, 0.0],
                ..Default::default()
            })
            .collect();
        let fleet = Fleet::new(VehicleConfig::default(), &poses, &set, 0.0).unwrap();
        let alone: Vec<Vehicle> = (0..n).map(|i| fleet.vehicle(i).clone()).collect();
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(BenchmarkId::new("lockstep fleet", n), |b| {
            b.iter_batched_ref(
                || fleet.clone(),
                |f| {
                    for _ in 0..100 {
                        f.step(0.01, &inputs);
                    }
                    black_box(f.outputs(n - 1));
                },
                criterion::BatchSize::LargeInput,
            )
        });
        group.bench_function(BenchmarkId::new("separate vehicles", n), |b| {
            b.iter_batched_ref(
                || alone.clone(),
                |vs| {
                    for _ in 0..100 {
                        for (v, inp) in vs.iter_mut().zip(&inputs) {
                            v.step(0.01, inp);
                        }
                    }
                    black_box(vs[n - 1].outputs());
                },
                criterion::BatchSize::LargeInput,
            )
        });
    }
    group.finish();

    // The inner update alone (16 corners of 15 x 15): four vehicles' worth, inside the cell.
    let model = set.inner.clone().unwrap();
    let rho: [[f64; 4]; LANES] = std::array::from_fn(|l| {
        let d = 0.1 * l as f64;
        [0.05 + d, -0.2 + d, 0.1 - d, 0.3 * d]
    });
    let e: [[f64; 3]; LANES] = std::array::from_fn(|l| [0.01 * l as f64, -0.02, 0.03]);
    let mut lanes: [LpvInstance; LANES] = std::array::from_fn(|_| LpvInstance::new(model.clone()));
    let mut y = [[0.0; 3]; LANES];
    let mut group = c.benchmark_group("inner update of 4 instances");
    group.bench_function("one after the other (step)", |b| {
        b.iter(|| {
            for ((i, (r, e)), y) in lanes.iter_mut().zip(rho.iter().zip(&e)).zip(&mut y) {
                i.step(r, e, y);
            }
            black_box(&y);
        })
    });
    let mut scratch = LaneScratch::default();
    group.bench_function("at once (step_lanes)", |b| {
        b.iter(|| {
            let [y0, y1, y2, y3] = &mut y;
            LpvInstance::step_lanes(
                lanes.each_mut(),
                rho.each_ref().map(|r| &r[..]),
                e.each_ref().map(|e| &e[..]),
                [y0, y1, y2, y3],
                &mut scratch,
            );
            black_box(&y);
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
