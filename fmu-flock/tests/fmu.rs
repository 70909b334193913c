//! flock.fmu through fmu-core's safe instance API: interface, perfect-tracking co-simulation of
//! the 3D scenario with the inputs held over 0.1 s steps, state round trip, parameter errors.

mod common;

use common::{SOURCE_3D, centroid, dist, edge_lengths, min_pair, minmax, quadratic_3d};
use fmu_core::table::Storage;
use fmu_core::{
    ExportConfig, Func, Instance, Level, Table, guid::guid, model_description, table::check_real,
};
use fmu_flock::FlockFmu;

fn the_guid() -> String {
    let cfg = ExportConfig::<FlockFmu>::default();
    let (table, _) = cfg.declare().unwrap();
    guid::<FlockFmu>(&cfg, &table)
}

fn new() -> Instance<FlockFmu> {
    Instance::new("flock", &the_guid(), None, true).unwrap()
}

/// Value references of a block by its pattern, in row-major order.
fn vrs(table: &Table, pattern: &str) -> Vec<u32> {
    let b = table
        .blocks
        .iter()
        .find(|b| b.pattern == pattern)
        .unwrap_or_else(|| panic!("no block {pattern}"));
    (0..b.len() as u32).map(|j| b.first_vr + j).collect()
}

fn get(i: &mut Instance<FlockFmu>, vr: &[u32]) -> Vec<f64> {
    let mut out = vec![0.0; vr.len()];
    if i.get(Func::GetReal, Storage::Real, vr, &mut out).is_err() {
        panic!("get: {:?}", i.drain_log());
    }
    out
}

fn set(i: &mut Instance<FlockFmu>, vr: &[u32], values: &[f64]) {
    i.set(Func::SetReal, Storage::Real, vr, values, check_real)
        .unwrap();
}

fn rows(v: &[f64]) -> Vec<[f64; 3]> {
    v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

#[test]
fn interface_is_the_design_contract() {
    let (md, table) = model_description::<FlockFmu>(&ExportConfig::default()).unwrap();
    let xml = format!("{md:?}");
    for name in [
        "agent[20].x[3]",
        "agent[20].v[3]",
        "agent[20].grad[3]",
        "agent[20].hess[6]",
        "agent[20].q_ref[3]",
        "agent[20].p_ref[3]",
        "lambda2",
        "links",
        "energy",
        "min_distance",
        "agent[20].q0[3]",
        "agent[20].p0[3]",
        "epsilon",
        "k2",
    ] {
        assert!(xml.contains(&format!("\"{name}\"")), "missing {name}");
    }
    assert!(vrs(&table, "agent[{}].hess[{}]").len() == 120);
}

#[test]
fn initialisation_logs_theorem2_and_outputs_start_lattice() {
    let mut i = new();
    i.setup_experiment(0.0, None, None).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    let log = i.drain_log();
    let t2 = log
        .iter()
        .find(|(l, m)| *l == Level::Info && m.contains("Theorem 2"))
        .expect("Theorem 2 logged");
    assert!(t2.1.contains("FAILS"), "{}", t2.1);
    let table = i.table().clone();
    let q = rows(&get(&mut i, &vrs(&table, "agent[{}].q_ref[{}]")));
    // Default start: cubic lattice of spacing d, so min distance d and one connected graph.
    let md = get(&mut i, &vrs(&table, "min_distance"))[0];
    assert!((md - 7.0).abs() < 1e-12 && (min_pair(&q, false) - 7.0).abs() < 1e-12);
    assert!(get(&mut i, &vrs(&table, "lambda2"))[0] > 0.0);
    let mut links = [0];
    i.get(
        Func::GetInteger,
        Storage::Integer,
        &vrs(&table, "links"),
        &mut links,
    )
    .unwrap();
    assert_eq!(links[0] as usize, edge_lengths(&q, 8.4, false).len());
}

/// One perfect-tracking co-simulation step: x = q_ref, v = p_ref, field at x.
fn track(i: &mut Instance<FlockFmu>, table: &Table, t: f64, h: f64) {
    let q = get(i, &vrs(table, "agent[{}].q_ref[{}]"));
    let p = get(i, &vrs(table, "agent[{}].p_ref[{}]"));
    let s: Vec<_> = rows(&q).iter().map(quadratic_3d).collect();
    set(i, &vrs(table, "agent[{}].x[{}]"), &q);
    set(i, &vrs(table, "agent[{}].v[{}]"), &p);
    set(
        i,
        &vrs(table, "agent[{}].grad[{}]"),
        &s.iter().flat_map(|s| s.grad).collect::<Vec<_>>(),
    );
    set(
        i,
        &vrs(table, "agent[{}].hess[{}]"),
        &s.iter().flat_map(|s| s.hess).collect::<Vec<_>>(),
    );
    let f: Vec<f64> = s.iter().map(|s| s.f).collect();
    set(i, &vrs(table, "agent[{}].F"), &f);
    // A sensor without noise reads F (what sensing = estimated reads).
    set(i, &vrs(table, "agent[{}].sensor"), &f);
    i.do_step(t, h).unwrap();
}

/// Sets flock.fmu's `sensing` (1 exact, 2 estimated) before initialisation.
fn set_sensing(i: &mut Instance<FlockFmu>, table: &Table, item: i32) {
    i.set(
        Func::SetInteger,
        Storage::Integer,
        &vrs(table, "sensing"),
        &[item],
        fmu_core::table::check_integer,
    )
    .unwrap();
}

#[test]
fn estimated_sensing_on_a_quadratic_field_flies_as_exact_sensing_does() {
    // Readings without noise, from a cubic lattice 31 m off the source.
    // The cubic lattice of spacing d = 7 m of 3 x 3 x 3 places, the first 20, moved.
    let start: Vec<f64> = (0..20)
        .flat_map(|i| [i % 3, (i / 3) % 3, i / 9].map(|c| 7.0 * c as f64))
        .enumerate()
        .map(|(k, q)| q + [20.0, 15.0, -10.0][k % 3])
        .collect();
    let run = |item: i32| {
        let mut i = new();
        let table = i.table().clone();
        i.setup_experiment(0.0, None, None).unwrap();
        i.enter_initialization_mode().unwrap();
        set_sensing(&mut i, &table, item);
        set(&mut i, &vrs(&table, "agent[{}].q0[{}]"), &start);
        i.exit_initialization_mode().unwrap();
        let (mut qs, mut used, mut exact, mut fits) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for n in 0..1000 {
            let x = get(&mut i, &vrs(&table, "agent[{}].q_ref[{}]"));
            track(&mut i, &table, n as f64 * 0.1, 0.1);
            exact.push(
                rows(&x)
                    .iter()
                    .flat_map(|x| quadratic_3d(x).grad)
                    .collect::<Vec<_>>(),
            );
            used.push(get(&mut i, &vrs(&table, "agent[{}].grad_used[{}]")));
            let mut fit = vec![0; 20];
            i.get(
                Func::GetInteger,
                Storage::Integer,
                &vrs(&table, "agent[{}].fit"),
                &mut fit,
            )
            .unwrap();
            fits.push(fit);
            qs.push(get(&mut i, &vrs(&table, "agent[{}].q_ref[{}]")));
        }
        (qs, used, exact, fits)
    };
    let (q_exact, used_exact, grad, fit_exact) = run(1);
    let (q_est, used_est, truth, fit_est) = run(2);
    // Exact sensing reports its inputs, bit for bit, as fit 3.
    assert_eq!(used_exact, grad);
    assert!(fit_exact.iter().flatten().all(|&f| f == 3));
    // Where the samples determined the quadratic model, it is the field's own to rounding.
    let mut quadratic = 0;
    for ((fit, est), g) in fit_est.iter().zip(&used_est).zip(&truth) {
        for (i, _) in fit.iter().enumerate().filter(|(_, f)| **f == 2) {
            quadratic += 1;
            for k in 3 * i..3 * i + 3 {
                assert!(
                    (est[k] - g[k]).abs() <= 1e-9 * g[k].abs().max(1.0),
                    "agent {i}, axis {k}: {} against {}",
                    est[k],
                    g[k]
                );
            }
        }
    }
    assert!(quadratic > 0);
    // Elsewhere (neighbours on the lattice's axes only, or on one side) the linear fit's
    // gradient is biased by the curvature, and the flock still finds the source about as
    // fast: the first time its centroid is within 0.5 m.
    let arrival = |qs: &[Vec<f64>]| {
        qs.iter()
            .position(|q| dist(&centroid(&rows(q)), &SOURCE_3D, false) <= 0.5)
            .map(|n| (n + 1) as f64 * 0.1)
    };
    let (exact_at, estimated_at) = (arrival(&q_exact).unwrap(), arrival(&q_est).unwrap());
    eprintln!("within 0.5 m: exact sensing at {exact_at:.1} s, estimated at {estimated_at:.1} s");
    assert!(estimated_at <= 1.5 * exact_at, "{exact_at} {estimated_at}");
}

#[test]
fn cosimulated_3d_scenario_with_held_inputs_reaches_the_lattice() {
    let mut rng = common::rng(42);
    let q0 = common::uniform_box(&mut rng, 20, [6.0, 13.0, 10.0], [46.0, 53.0, 50.0]);
    let mut i = new();
    let table = i.table().clone();
    i.setup_experiment(0.0, Some(200.0), None).unwrap();
    i.enter_initialization_mode().unwrap();
    set(&mut i, &vrs(&table, "agent[{}].q0[{}]"), &q0.concat());
    i.exit_initialization_mode().unwrap();
    let e0 = {
        // Energy needs F at the start positions.
        let f: Vec<f64> = q0.iter().map(|x| quadratic_3d(x).f).collect();
        set(&mut i, &vrs(&table, "agent[{}].F"), &f);
        get(&mut i, &vrs(&table, "energy"))[0]
    };
    let h = 0.1;
    let mut min_after_20 = f64::INFINITY;
    let mut worst_centroid = 0.0f64;
    for n in 0..2000 {
        track(&mut i, &table, n as f64 * h, h);
        let t = (n + 1) as f64 * h;
        if t >= 20.0 - 1e-9 {
            min_after_20 = min_after_20.min(get(&mut i, &vrs(&table, "min_distance"))[0]);
        }
        if t >= 150.0 - 1e-9 {
            let q = rows(&get(&mut i, &vrs(&table, "agent[{}].q_ref[{}]")));
            worst_centroid = worst_centroid.max(dist(&centroid(&q), &SOURCE_3D, false));
        }
    }
    let q = rows(&get(&mut i, &vrs(&table, "agent[{}].q_ref[{}]")));
    let (lo, hi) = minmax(&edge_lengths(&q, 8.4, false));
    let lambda2 = get(&mut i, &vrs(&table, "lambda2"))[0];
    let e = get(&mut i, &vrs(&table, "energy"))[0];
    eprintln!(
        "fmu, h = 0.1 s: centroid error (t >= 150 s) {worst_centroid:.2e} m, min distance after 20 s {:.3} d, edges [{:.3} d, {:.3} d], lambda2 {lambda2:.4}, energy {e0:.1} -> {e:.3}",
        min_after_20 / 7.0,
        lo / 7.0,
        hi / 7.0
    );
    assert!(worst_centroid < 0.5);
    assert!(min_after_20 > 0.7 * 7.0);
    assert!(lo >= 0.8 * 7.0 && hi <= 1.2 * 7.0);
    assert!(lambda2 > 0.0);
    assert!(e < 0.1 * e0);
}

#[test]
fn state_round_trip_replays_bit_identically() {
    // Under estimated sensing the state holds the agents' past readings too.
    for sensing in [1, 2] {
        state_round_trip(sensing);
    }
}

fn state_round_trip(sensing: i32) {
    let mut i = new();
    let table = i.table().clone();
    i.setup_experiment(0.0, None, None).unwrap();
    i.enter_initialization_mode().unwrap();
    set_sensing(&mut i, &table, sensing);
    let mut rng = common::rng(5);
    let q0 = common::uniform_box(&mut rng, 20, [0.0; 3], [25.0; 3]);
    set(&mut i, &vrs(&table, "agent[{}].q0[{}]"), &q0.concat());
    i.exit_initialization_mode().unwrap();
    for n in 0..10 {
        track(&mut i, &table, n as f64 * 0.1, 0.1);
    }
    let snap = i.snapshot(Func::GetFMUstate).unwrap();
    let bytes = i.serialize(Func::SerializeFMUstate, &snap).unwrap();
    let run = |i: &mut Instance<FlockFmu>| -> Vec<u64> {
        for n in 10..30 {
            track(i, &table, n as f64 * 0.1, 0.1);
        }
        let mut out = get(i, &vrs(&table, "agent[{}].q_ref[{}]"));
        out.extend(get(i, &vrs(&table, "energy")));
        out.extend(get(i, &vrs(&table, "lambda2")));
        out.extend(get(i, &vrs(&table, "agent[{}].grad_used[{}]")));
        out.iter().map(|x| x.to_bits()).collect()
    };
    let first = run(&mut i);
    i.restore(&snap).unwrap();
    assert_eq!(run(&mut i), first);
    let mut j = new();
    let restored = j.deserialize(&bytes).unwrap();
    j.restore(&restored).unwrap();
    assert_eq!(run(&mut j), first);
}

#[test]
fn bad_parameters_fail_initialisation_with_the_name() {
    let mut i = new();
    let table = i.table().clone();
    i.enter_initialization_mode().unwrap();
    set(&mut i, &vrs(&table, "r"), &[5.0]); // r < d
    assert!(i.exit_initialization_mode().is_err());
    let log = i.drain_log();
    assert!(
        log.iter()
            .any(|(l, m)| *l == Level::Error && m.contains("`r`")),
        "{log:?}"
    );
}

#[test]
fn coupling_is_an_enumeration_that_refuses_other_items_and_delta_is_checked() {
    let (md, table) = model_description::<FlockFmu>(&ExportConfig::default()).unwrap();
    let xml = format!("{md:?}");
    for needle in ["\"coupling\"", "\"measured\"", "\"reference\"", "\"delta\""] {
        assert!(xml.contains(needle), "missing {needle}");
    }
    let e = table
        .enumerations
        .iter()
        .find(|e| e.name == "FlockCoupling")
        .expect("the coupling type");
    assert_eq!(e.value_of("reference"), Some(2));
    let mut i = new();
    i.enter_initialization_mode().unwrap();
    let vr = vrs(&table, "coupling");
    let set_int = |i: &mut Instance<FlockFmu>, v: i32| {
        i.set(
            Func::SetInteger,
            Storage::Integer,
            &vr,
            &[v],
            fmu_core::table::check_integer,
        )
    };
    for bad in [3, 0] {
        let mut fresh = new();
        fresh.enter_initialization_mode().unwrap();
        assert!(set_int(&mut fresh, bad).is_err(), "coupling {bad} accepted");
    }
    set_int(&mut i, 2).unwrap();
    set(&mut i, &vrs(&table, "delta"), &[-0.5]);
    assert!(i.exit_initialization_mode().is_err());
    let log = i.drain_log();
    assert!(
        log.iter()
            .any(|(l, m)| *l == Level::Error && m.contains("`delta` = -0.5")),
        "{log:?}"
    );
}
