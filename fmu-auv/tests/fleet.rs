//! A fleet steps its vehicles in lockstep, four at a time through one batched inner
//! controller blend (`Fleet::step`): every vehicle must give, bit for bit, what the same
//! vehicle gives stepped alone (`Vehicle::step`), in every mode, over many steps, across a
//! snapshot and restore.

use fmu_auv::fleet::{Fleet, Pose};
use fmu_auv::vehicle::{
    ControlMode, ControllerSet, Inputs, ModelKind, Outputs, Vehicle, VehicleConfig, VehicleState,
};

const REFERENCE: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../controllers/reference/hippocampus-lpvtools-controllers.json"
));

/// shoal's controllers (body-frame outer loop) and the planar unicycle's.
fn shipped() -> ControllerSet {
    ControllerSet::at_default_periods(&fmu_auv::shipped::controller_file(true)).unwrap()
}

/// The published controllers: the paper's world-frame outer loop over a grid of many cells.
fn world() -> ControllerSet {
    ControllerSet::from_json_str(REFERENCE, 1e-3, 0.033).unwrap()
}

/// Start poses spread out, each with its own heading and attitude.
fn poses(n: usize) -> Vec<Pose> {
    (0..n)
        .map(|i| {
            let a = i as f64 * 0.7;
            Pose {
                x0: [2.0 * a.cos(), 2.0 * a.sin(), 0.3 * (i % 3) as f64],
                euler0: [
                    0.01 * (i % 2) as f64,
                    -0.05 + 0.02 * (i % 5) as f64,
                    a - 3.0,
                ],
            }
        })
        .collect()
}

/// Vehicle `i`'s inputs at time `t` [s]: its own reference (some still, some moving at
/// different speeds and directions, some turning), its own current, external commands.
fn inputs(i: usize, t: f64) -> Inputs {
    let k = i as f64;
    let speed = [0.0, 0.05, 0.3, 0.15][i % 4];
    let (s, c) = (0.2 * t + k).sin_cos();
    let p = if i % 3 == 2 {
        [speed * c, speed * s, 0.01]
    } else {
        [
            speed * (k * 0.9).cos(),
            speed * (k * 0.9).sin(),
            -0.005 * (i % 2) as f64,
        ]
    };
    Inputs {
        q_ref: [
            1.0 + 0.3 * k + p[0] * t,
            -0.5 * k + p[1] * t,
            0.2 + p[2] * t,
        ],
        p_ref: p,
        current: [0.02 * (k * 1.3).cos(), 0.03 * (0.1 * t).sin(), 0.0],
        f_cmd: 0.2 + 0.05 * (t + k).sin(),
        tau_cmd: [0.0, 0.001 * (k + t).cos(), 0.002 * (0.5 * t - k).sin()],
    }
}

fn output_bits(o: &Outputs) -> Vec<u64> {
    o.x.iter()
        .chain(&o.v)
        .chain(&o.euler)
        .chain(&o.nu)
        .chain([&o.f])
        .chain(&o.tau)
        .chain([&o.track_error, &o.saturated_time])
        .map(|v| v.to_bits())
        .collect()
}

fn state_bits(s: &VehicleState) -> Vec<u64> {
    let mut b: Vec<u64> = s.reals().map(|v| v.to_bits()).collect();
    b.extend([s.saturated as u64, s.k_outer, s.k_inner]);
    b
}

/// Steps a fleet and the same vehicles alone over `steps` (a communication step each) and
/// compares every vehicle's outputs and snapshot bit for bit after every step.
fn same_as_alone(config: VehicleConfig, ctrl: &ControllerSet, n: usize, steps: &[f64]) {
    same_as_alone_on(config, ctrl, n, steps, 1);
}

/// [`same_as_alone`] with the fleet's vehicles divided between `threads` threads.
fn same_as_alone_on(
    config: VehicleConfig,
    ctrl: &ControllerSet,
    n: usize,
    steps: &[f64],
    threads: usize,
) {
    let poses = poses(n);
    let mut fleet = Fleet::new(config, &poses, ctrl, 0.25).unwrap();
    fleet.set_threads(threads);
    let mut alone: Vec<Vehicle> = poses
        .iter()
        .map(|p| {
            let cfg = VehicleConfig {
                x0: p.x0,
                euler0: p.euler0,
                ..config
            };
            Vehicle::new(cfg, ctrl, 0.25).unwrap()
        })
        .collect();
    let mut t = 0.25;
    for (k, &h) in steps.iter().enumerate() {
        let inp: Vec<Inputs> = (0..n).map(|i| inputs(i, t)).collect();
        fleet.step(h, &inp);
        for (v, i) in alone.iter_mut().zip(&inp) {
            v.step(h, i);
        }
        t += h;
        let snap = fleet.snapshot();
        for (i, v) in alone.iter().enumerate() {
            assert_eq!(
                output_bits(&fleet.outputs(i)),
                output_bits(&v.outputs()),
                "{config:?} N = {n}: vehicle {i} outputs after step {k}"
            );
            assert_eq!(
                state_bits(&snap[i]),
                state_bits(&v.snapshot()),
                "N = {n}: vehicle {i} state after step {k}"
            );
        }
    }
}

/// 20 s at 10 ms.
fn even_steps() -> Vec<f64> {
    vec![0.01; 2000]
}

/// Steps that are not multiples of the periods (1 ms inner, 33 ms outer), some shorter than
/// one, some spanning several, a zero step: about 20 s.
fn uneven_steps() -> Vec<f64> {
    [0.0137, 0.0004, 0.1, 0.033, 0.0, 0.0071, 0.25]
        .iter()
        .copied()
        .cycle()
        .take(7 * 50)
        .collect()
}

const SIZES: [usize; 7] = [1, 3, 4, 5, 8, 9, 20];

#[test]
fn a_fleet_with_shoals_controllers_gives_each_vehicle_its_own_bits() {
    let ctrl = shipped();
    for n in SIZES {
        same_as_alone(VehicleConfig::default(), &ctrl, n, &even_steps());
    }
    same_as_alone(VehicleConfig::default(), &ctrl, 9, &uneven_steps());
}

#[test]
fn a_fleet_with_the_world_frame_controllers_gives_each_vehicle_its_own_bits() {
    // The published pair is not stabilising (cascade.rs): the vehicles end in the rotors'
    // limit cycle, which exercises clamped scheduling and saturation too.
    let ctrl = world();
    for n in [4, 5, 9] {
        same_as_alone(VehicleConfig::default(), &ctrl, n, &even_steps());
    }
    same_as_alone(VehicleConfig::default(), &ctrl, 8, &uneven_steps());
}

#[test]
fn external_and_unicycle_fleets_give_each_vehicle_its_own_bits() {
    let ctrl = shipped();
    let external = VehicleConfig {
        control: ControlMode::External,
        ..Default::default()
    };
    let unicycle = VehicleConfig {
        model: ModelKind::Unicycle,
        ..Default::default()
    };
    let unicycle_external = VehicleConfig {
        control: ControlMode::External,
        ..unicycle
    };
    for config in [external, unicycle, unicycle_external] {
        for n in [1, 4, 9] {
            same_as_alone(config, &ctrl, n, &even_steps());
        }
        same_as_alone(config, &ctrl, 5, &uneven_steps());
    }
}

#[test]
fn a_restored_fleet_repeats_its_steps_bit_for_bit() {
    let ctrl = shipped();
    let n = 9;
    let mut fleet = Fleet::new(VehicleConfig::default(), &poses(n), &ctrl, 0.0).unwrap();
    let run = |fleet: &mut Fleet, from: usize, to: usize| -> Vec<Vec<u64>> {
        (from..to)
            .flat_map(|k| {
                let t = k as f64 * 0.01;
                let inp: Vec<Inputs> = (0..n).map(|i| inputs(i, t)).collect();
                fleet.step(0.01, &inp);
                (0..n)
                    .map(|i| output_bits(&fleet.outputs(i)))
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    run(&mut fleet, 0, 500);
    let snap = fleet.snapshot();
    let first = run(&mut fleet, 500, 1000);
    fleet.restore(&snap).unwrap();
    assert_eq!(run(&mut fleet, 500, 1000), first);
    // Into a fresh fleet of the same configuration (other start poses: the snapshot carries
    // everything that evolves).
    let mut other = Fleet::new(VehicleConfig::default(), &poses(n + 3)[3..], &ctrl, 0.0).unwrap();
    other.restore(&snap).unwrap();
    assert_eq!(run(&mut other, 500, 1000), first);
}

#[test]
fn vehicles_restored_out_of_step_still_give_their_own_bits() {
    // A snapshot whose vehicles stand at different times (not what a fleet writes, but what
    // FMU set-state may hand over): the fleet must not run them in lockstep.
    let ctrl = shipped();
    let n = 8;
    let mut donors: Vec<Vehicle> = poses(n)
        .iter()
        .map(|p| {
            let cfg = VehicleConfig {
                x0: p.x0,
                euler0: p.euler0,
                ..Default::default()
            };
            Vehicle::new(cfg, &ctrl, 0.0).unwrap()
        })
        .collect();
    for (i, v) in donors.iter_mut().enumerate() {
        for _ in 0..(10 + 37 * i) {
            v.step(0.0013, &inputs(i, v.time()));
        }
    }
    let mut fleet = Fleet::new(VehicleConfig::default(), &poses(n), &ctrl, 0.0).unwrap();
    fleet
        .restore(&donors.iter().map(Vehicle::snapshot).collect::<Vec<_>>())
        .unwrap();
    for k in 0..300 {
        let inp: Vec<Inputs> = (0..n).map(|i| inputs(i, k as f64 * 0.01)).collect();
        fleet.step(0.01, &inp);
        for (i, (v, inp)) in donors.iter_mut().zip(&inp).enumerate() {
            v.step(0.01, inp);
            assert_eq!(
                output_bits(&fleet.outputs(i)),
                output_bits(&v.outputs()),
                "vehicle {i} after step {k}"
            );
        }
    }
}

#[test]
fn a_fleet_on_several_threads_gives_each_vehicle_its_own_bits() {
    let ctrl = shipped();
    let steps: Vec<f64> = even_steps().into_iter().take(300).collect();
    // 2 and 3 threads over 5 groups of four (the last part shorter), 7 threads over 2 groups
    // and a remainder of 1 (more threads than groups), and a fleet smaller than one group.
    for (n, threads) in [(20, 2), (20, 3), (9, 7), (3, 2)] {
        same_as_alone_on(VehicleConfig::default(), &ctrl, n, &steps, threads);
    }
}

#[test]
fn a_panic_on_a_worker_thread_reaches_the_caller_with_its_message() {
    // Vehicle 19 runs on the last of 3 threads; a current of 1e150 m/s overflows its plant.
    let ctrl = shipped();
    let n = 20;
    let mut fleet = Fleet::new(VehicleConfig::default(), &poses(n), &ctrl, 0.25).unwrap();
    fleet.set_threads(3);
    let mut inp: Vec<Inputs> = (0..n).map(|i| inputs(i, 0.25)).collect();
    inp[n - 1].current = [1e150, 0.0, 0.0];
    let mut alone = Vehicle::new(
        VehicleConfig {
            x0: poses(n)[n - 1].x0,
            euler0: poses(n)[n - 1].euler0,
            ..VehicleConfig::default()
        },
        &ctrl,
        0.25,
    )
    .unwrap();
    let on_worker = fmu_core::catch_panic(|| fleet.step(0.1, &inp)).unwrap_err();
    let on_caller = fmu_core::catch_panic(|| alone.step(0.1, &inp[n - 1])).unwrap_err();
    // The same message as the vehicle stepped on the caller's own thread, and the place.
    assert!(
        on_worker.message.starts_with(&on_caller.message),
        "{on_worker} against {on_caller}"
    );
    assert!(on_worker.message.contains(" (at "), "{on_worker}");
}

#[test]
fn a_states_reals_are_every_real_it_holds() {
    // VehicleState::reals() is the list a restored state's check walks: a field left out of
    // it (planar_guide once was) would pass unchecked. Its serialised form names every field.
    let ctrl = shipped();
    for model in [ModelKind::Hippocampus, ModelKind::Unicycle] {
        let config = VehicleConfig {
            model,
            ..VehicleConfig::default()
        };
        let mut v = Vehicle::new(config, &ctrl, 0.25).unwrap();
        v.step(0.1, &inputs(1, 0.25));
        let s = v.snapshot();
        let json = serde_json::to_value(&s).unwrap();
        let serde_json::Value::Object(fields) = json else {
            panic!("a state serialises as an object")
        };
        let reals: usize = fields
            .iter()
            .filter(|(name, _)| !matches!(name.as_str(), "saturated" | "k_outer" | "k_inner"))
            .map(|(_, value)| match value {
                serde_json::Value::Number(_) => 1,
                serde_json::Value::Array(a) => a.len(),
                other => panic!("{other:?}"),
            })
            .sum();
        assert_eq!(s.reals().count(), reals, "{model:?}");
    }
}
