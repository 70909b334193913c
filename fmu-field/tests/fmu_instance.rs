//! field.fmu's model through the runtime's safe API: outputs equal the field formulas, the kind
//! enumeration switches the field, parameters override, instances are independent.

use fmu_core::table::Storage;
use fmu_core::table::{check_integer, check_real};
use fmu_core::{ExportConfig, Func, Instance, guid::guid};
use fmu_field::{Field, FieldConfig, FieldFmu};

fn instance(agents: usize) -> (Instance<FieldFmu>, fmu_core::Table) {
    let cfg = ExportConfig::<FieldFmu> {
        model: FieldConfig { agents, sources: 2 },
        start: Default::default(),
    };
    let (table, _) = cfg.declare().unwrap();
    // With a NULL resource location the instance uses the default configuration (1 agent).
    assert_eq!(agents, 1, "this helper instantiates without resources");
    let i = Instance::new("f", &guid::<FieldFmu>(&cfg, &table), None, false).unwrap();
    (i, table)
}

fn vr(table: &fmu_core::Table, name: &str) -> u32 {
    for b in &table.blocks {
        for j in 0..b.len() {
            if b.name(j) == name {
                return b.first_vr + j as u32;
            }
        }
    }
    panic!("no {name}")
}

#[test]
fn outputs_are_the_formulas_for_each_kind() {
    let (mut i, t) = instance(1);
    let xs = [
        vr(&t, "agent[1].x[1]"),
        vr(&t, "agent[1].x[2]"),
        vr(&t, "agent[1].x[3]"),
    ];
    let outs: Vec<u32> = std::iter::once(vr(&t, "agent[1].F"))
        .chain((1..=3).map(|k| vr(&t, &format!("agent[1].grad[{k}]"))))
        .chain((1..=6).map(|k| vr(&t, &format!("agent[1].hess[{k}]"))))
        .collect();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    for (kind, field) in [(1, Field::paper_3d()), (2, Field::paper_planar())] {
        if kind == 2 {
            // kind is a fixed parameter: switch it through Reset and initialisation.
            i.reset().unwrap();
            i.set(
                Func::SetInteger,
                Storage::Integer,
                &[vr(&t, "kind")],
                &[2],
                check_integer,
            )
            .unwrap();
            i.enter_initialization_mode().unwrap();
            i.exit_initialization_mode().unwrap();
        }
        for x in [[0.0, 0.0, 0.0], [1.5, -2.0, 7.0], [-3.0, 11.0, 0.5]] {
            i.set(Func::SetReal, Storage::Real, &xs, &x, check_real)
                .unwrap();
            let mut out = vec![0.0; outs.len()];
            i.get(Func::GetReal, Storage::Real, &outs, &mut out)
                .unwrap();
            let e = field.eval(x, 0.0);
            let expected: Vec<f64> = std::iter::once(e.f).chain(e.grad).chain(e.hess).collect();
            assert_eq!(out, expected, "kind {kind} at {x:?}");
        }
    }
}

#[test]
fn kind_rejects_unknown_items_and_fixed_parameters_stay_fixed() {
    let (mut i, t) = instance(1);
    assert!(
        i.set(
            Func::SetInteger,
            Storage::Integer,
            &[vr(&t, "kind")],
            &[4],
            check_integer
        )
        .is_err()
    );
    let (mut i, t) = instance(1);
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    assert!(
        i.set(
            Func::SetInteger,
            Storage::Integer,
            &[vr(&t, "kind")],
            &[2],
            check_integer
        )
        .is_err()
    );
    // Tunable parameters may change while stepping: move the source.
    let (mut i, t) = instance(1);
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    i.do_step(0.0, 0.1).unwrap();
    i.set(
        Func::SetReal,
        Storage::Real,
        &[vr(&t, "quadratic.centre[1]")],
        &[0.0],
        check_real,
    )
    .unwrap();
    let mut f = [0.0];
    i.get(
        Func::GetReal,
        Storage::Real,
        &[vr(&t, "agent[1].F")],
        &mut f,
    )
    .unwrap();
    assert_eq!(f[0], 2.0 * 64.0 + 0.5 * 25.0);
}

#[test]
fn the_description_of_20_agents_is_valid() {
    let cfg = ExportConfig::<FieldFmu> {
        model: FieldConfig {
            agents: 20,
            sources: 3,
        },
        start: [("kind".to_owned(), serde_json::json!("time_varying"))].into(),
    };
    let (md, table) = fmu_core::model_description::<FieldFmu>(&cfg).unwrap();
    assert_eq!(fmu_core::md::validate(&md), vec![]);
    // sensor_seed's 1, then kind's item 3 (time_varying).
    assert_eq!(table.start_values().integer, vec![1, 3]);
    let names: Vec<&str> = md
        .model_variables
        .variables
        .iter()
        .map(|v| v.name.as_str())
        .collect();
    for n in [
        "agent[20].x[3]",
        "agent[20].F",
        "agent[20].grad[3]",
        "agent[20].hess[6]",
        "agent[20].sensor",
        "sensor_noise",
        "source[3].centre[3]",
    ] {
        assert!(names.contains(&n), "{n} missing");
    }
    // agent[i].F depends exactly on agent[i].x[1..3].
    let f20 = names.iter().position(|n| *n == "agent[20].F").unwrap() as u32 + 1;
    let x20: Vec<u32> = (1..=3)
        .map(|k| {
            names
                .iter()
                .position(|n| *n == format!("agent[20].x[{k}]"))
                .unwrap() as u32
                + 1
        })
        .collect();
    let outputs = &md.model_structure.outputs.as_ref().unwrap().unknowns;
    let u = outputs.iter().find(|u| u.index == f20).unwrap();
    assert_eq!(u.dependencies.as_deref(), Some(&x20[..]));
}

/// The sensor's reading minus F at one point over `steps` steps of 0.1 s, with the given
/// noise and seed (set before initialisation).
fn sensor_errors(noise: f64, seed: i32, steps: usize) -> Vec<f64> {
    let (mut i, t) = instance(1);
    i.set(
        Func::SetReal,
        Storage::Real,
        &[vr(&t, "sensor_noise")],
        &[noise],
        check_real,
    )
    .unwrap();
    i.set(
        Func::SetInteger,
        Storage::Integer,
        &[vr(&t, "sensor_seed")],
        &[seed],
        check_integer,
    )
    .unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    let (xs, f, sensor) = (
        [1, 2, 3].map(|k| vr(&t, &format!("agent[1].x[{k}]"))),
        vr(&t, "agent[1].F"),
        vr(&t, "agent[1].sensor"),
    );
    i.set(
        Func::SetReal,
        Storage::Real,
        &xs,
        &[3.0, -2.0, 4.0],
        check_real,
    )
    .unwrap();
    (0..steps)
        .map(|n| {
            let mut out = [0.0; 2];
            i.get(Func::GetReal, Storage::Real, &[f, sensor], &mut out)
                .unwrap();
            i.do_step(n as f64 * 0.1, 0.1).unwrap();
            out[1] - out[0]
        })
        .collect()
}

#[test]
fn the_sensor_reads_f_plus_seeded_gaussian_noise_of_the_given_deviation() {
    // Without noise the sensor reads F bit for bit.
    assert!(sensor_errors(0.0, 1, 50).iter().all(|e| e.to_bits() == 0));
    let sigma = 0.25;
    let e = sensor_errors(sigma, 7, 4000);
    let mean = e.iter().sum::<f64>() / e.len() as f64;
    let sd = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / e.len() as f64).sqrt();
    // Standard errors over 4000 draws: sigma / 63 for the mean, sigma / 89 for the deviation.
    assert!(mean.abs() < 4.0 * sigma / 63.0, "mean {mean}");
    assert!((sd / sigma - 1.0).abs() < 4.0 / 89.0, "deviation {sd}");
    // Its draws are the seed's: the same again, others under another seed.
    let bits = |v: Vec<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(sensor_errors(sigma, 7, 100)), bits(e[..100].to_vec()));
    assert_ne!(bits(sensor_errors(sigma, 8, 100)), bits(e[..100].to_vec()));
}
