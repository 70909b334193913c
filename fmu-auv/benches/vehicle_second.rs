//! Cost of one simulated second of one vehicle: 1 ms inner loop, 33 ms outer loop, RK4 at 1 ms,
//! communication step 10 ms (goal: <= 1 ms wall). Results in BENCH_NOTES.md.

use criterion::{Criterion, criterion_group, criterion_main};
use fmu_auv::vehicle::{ControlMode, ControllerSet, Inputs, ModelKind, Vehicle, VehicleConfig};
use std::hint::black_box;

const REF: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../controllers/reference/hippocampus-lpvtools-controllers.json"
);

fn one_second(v: &mut Vehicle, inp: &Inputs) {
    for _ in 0..100 {
        v.step(0.01, inp);
    }
    black_box(v.outputs());
}

fn bench(c: &mut Criterion) {
    let set =
        ControllerSet::from_json_str(&std::fs::read_to_string(REF).unwrap(), 1e-3, 0.033).unwrap();
    // The published controllers diverge after ~3.5 s; restarting every simulated second from the
    // same initial state keeps the benchmark on finite, representative numbers.
    let inp = Inputs {
        q_ref: [0.5, 3.0, 0.1],
        p_ref: [0.09, 0.0, 0.01],
        ..Default::default()
    };
    for (name, cfg) in [
        (
            "hippocampus internal (cascade)",
            VehicleConfig {
                x0: [0.0, 3.0, 0.0],
                ..Default::default()
            },
        ),
        (
            "hippocampus external",
            VehicleConfig {
                control: ControlMode::External,
                ..Default::default()
            },
        ),
        (
            "unicycle internal",
            VehicleConfig {
                model: ModelKind::Unicycle,
                ..Default::default()
            },
        ),
    ] {
        let fresh = Vehicle::new(cfg, &set, 0.0).unwrap();
        c.bench_function(&format!("one simulated second: {name}"), |b| {
            b.iter_batched_ref(
                || fresh.clone(),
                |v| one_second(v, &inp),
                criterion::BatchSize::SmallInput,
            )
        });
    }
    // What the scenarios fly: shoal's own controllers (body-frame outer loop), a vehicle
    // starting at rest behind a reference that moves at 0.3 m/s.
    let set = ControllerSet::at_default_periods(&fmu_auv::shipped::controller_file(false)).unwrap();
    let inp = Inputs {
        q_ref: [1.0, 0.2, 0.1],
        p_ref: [0.3, 0.0, 0.0],
        ..Default::default()
    };
    let fresh = Vehicle::new(VehicleConfig::default(), &set, 0.0).unwrap();
    c.bench_function(
        "one simulated second: hippocampus internal (shoal's controllers)",
        |b| {
            b.iter_batched_ref(
                || fresh.clone(),
                |v| one_second(v, &inp),
                criterion::BatchSize::SmallInput,
            )
        },
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
