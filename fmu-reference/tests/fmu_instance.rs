//! reference.fmu's model through the runtime's safe API: the outputs are the helix at the FMU's
//! time, bit for bit the master's `[helix]` signal; p_ref is q_ref's time derivative; bad
//! parameters fail with an error status and a log line naming them.

use std::collections::BTreeMap;

use fmu_core::table::{Storage, check_real};
use fmu_core::{ExportConfig, Func, Instance, Level, Table, guid::guid};
use fmu_reference::{Helix, ReferenceError, ReferenceFmu};
use serde_json::json;

/// The helix scenario's reference (examples/scenarios/helix.toml), centre moved off the origin.
const SCENARIO: [(&str, f64); 7] = [
    ("helix.radius", 3.0),
    ("helix.omega", -0.031415926535897934),
    // The file spells pi/2 as 1.5707963267948966, the same double.
    ("helix.phase", std::f64::consts::FRAC_PI_2),
    ("helix.climb", 0.01),
    ("helix.centre[1]", 0.5),
    ("helix.centre[2]", -1.25),
    ("helix.centre[3]", 2.0),
];

/// The helix as the master signal wrote it before reference.fmu (the closed form, written out
/// here independently of fmu-reference), with the scenario's parameters in the order of
/// SCENARIO.
fn master_helix_at(p: &[f64; 7], t: f64) -> ([f64; 3], [f64; 3]) {
    let (radius, omega, phase, climb) = (p[0], p[1], p[2], p[3]);
    let centre = [p[4], p[5], p[6]];
    let (s, c) = (omega * t + phase).sin_cos();
    (
        [
            centre[0] + radius * c,
            centre[1] + radius * s,
            centre[2] + climb * t,
        ],
        [-radius * omega * s, radius * omega * c, climb],
    )
}

/// An instance with the default configuration (no resources needed).
fn instance() -> (Instance<ReferenceFmu>, Table) {
    let cfg = ExportConfig::<ReferenceFmu>::default();
    let (table, _) = cfg.declare().unwrap();
    let i = Instance::new("r", &guid::<ReferenceFmu>(&cfg, &table), None, true).unwrap();
    (i, table)
}

fn vr(table: &Table, name: &str) -> u32 {
    for b in &table.blocks {
        for j in 0..b.len() {
            if b.name(j) == name {
                return b.first_vr + j as u32;
            }
        }
    }
    panic!("no {name}")
}

fn last_error(i: &mut Instance<ReferenceFmu>) -> String {
    i.drain_log()
        .into_iter()
        .rev()
        .find(|(l, _)| *l == Level::Error)
        .map(|(_, m)| m)
        .expect("a failed call logs an error line")
}

fn set(i: &mut Instance<ReferenceFmu>, t: &Table, name: &str, value: f64) -> Result<(), String> {
    i.set(
        Func::SetReal,
        Storage::Real,
        &[vr(t, name)],
        &[value],
        check_real,
    )
    .map(|_| ())
    .map_err(|_| last_error(i))
}

/// (q_ref, p_ref) as the FMU outputs them now.
fn outputs(i: &mut Instance<ReferenceFmu>, t: &Table) -> Result<([f64; 3], [f64; 3]), String> {
    let vrs: Vec<u32> = ["q_ref", "p_ref"]
        .iter()
        .flat_map(|n| (1..=3).map(move |k| format!("{n}[{k}]")))
        .map(|n| vr(t, &n))
        .collect();
    let mut out = [0.0; 6];
    match i.get(Func::GetReal, Storage::Real, &vrs, &mut out) {
        Ok(_) => Ok(([out[0], out[1], out[2]], [out[3], out[4], out[5]])),
        Err(_) => Err(last_error(i)),
    }
}

/// An instance set to the scenario's helix, initialised at `start` (s).
fn scenario_instance(start: f64) -> (Instance<ReferenceFmu>, Table) {
    let (mut i, t) = instance();
    i.setup_experiment(start, None, None).unwrap();
    i.enter_initialization_mode().unwrap();
    for (name, value) in SCENARIO {
        set(&mut i, &t, name, value).unwrap();
    }
    i.exit_initialization_mode().unwrap();
    (i, t)
}

fn bits(x: ([f64; 3], [f64; 3])) -> Vec<u64> {
    x.0.iter().chain(&x.1).map(|v| v.to_bits()).collect()
}

#[test]
fn the_outputs_are_the_masters_helix_signal_bit_for_bit_at_the_fmus_time() {
    let p = SCENARIO.map(|(_, v)| v);
    let (mut i, t) = scenario_instance(0.0);
    // The master's communication points of the helix scenario: start + k step, 200 s.
    let h = 0.1;
    for k in 0..2000u32 {
        let now = i.time();
        assert_eq!(
            bits(outputs(&mut i, &t).unwrap()),
            bits(master_helix_at(&p, now)),
            "t = {now} s"
        );
        let point = f64::from(k) * h;
        i.do_step(point, h).unwrap();
        assert_eq!(i.time(), point + h);
    }
    // And the library's own function is the same expression.
    let helix = Helix {
        centre: [p[4], p[5], p[6]],
        radius: p[0],
        omega: p[1],
        phase: p[2],
        climb: p[3],
    };
    for t in [0.0, 0.1, 33.3, 199.9, 200.0, 1e6] {
        assert_eq!(bits(helix.at(t)), bits(master_helix_at(&p, t)), "t = {t} s");
    }
}

#[test]
fn at_initialisation_the_outputs_are_at_the_start_time() {
    let p = SCENARIO.map(|(_, v)| v);
    for start in [0.0, 12.5, 1e4] {
        let (mut i, t) = scenario_instance(start);
        assert_eq!(
            bits(outputs(&mut i, &t).unwrap()),
            bits(master_helix_at(&p, start))
        );
    }
    // The scenario's helix starts at N = 0.5 + 3 cos(pi/2), E = -1.25 + 3, D = 2.
    let (mut i, t) = scenario_instance(0.0);
    let (q, v) = outputs(&mut i, &t).unwrap();
    assert!(
        (q[0] - 0.5).abs() < 1e-15 && q[1] == 1.75 && q[2] == 2.0,
        "{q:?}"
    );
    // Velocity at t = 0: R w (-sin, cos)(pi/2) = (-3 w, 0), w < 0: northwards, 0.094 m/s.
    assert!(
        (v[0] - 0.094_247_779_607_693_8).abs() < 1e-15 && v[1].abs() < 1e-16,
        "{v:?}"
    );
    assert_eq!(v[2], 0.01);
}

#[test]
fn p_ref_is_the_time_derivative_of_q_ref() {
    // A fast helix, so that the check is not swamped by rounding: one turn in 4 pi s.
    let (mut i, t) = instance();
    i.enter_initialization_mode().unwrap();
    for (name, value) in [
        ("helix.radius", 2.0),
        ("helix.omega", 0.5),
        ("helix.phase", -0.7),
        ("helix.climb", -0.2),
        ("helix.centre[1]", 4.0),
    ] {
        set(&mut i, &t, name, value).unwrap();
    }
    i.exit_initialization_mode().unwrap();
    let h = 0.01;
    let mut samples = Vec::new();
    for k in 0..1500u32 {
        samples.push(outputs(&mut i, &t).unwrap());
        i.do_step(f64::from(k) * h, h).unwrap();
    }
    let mut worst: f64 = 0.0;
    for k in 1..samples.len() - 1 {
        let (qm, qp, p) = (samples[k - 1].0, samples[k + 1].0, samples[k].1);
        for a in 0..3 {
            worst = worst.max(((qp[a] - qm[a]) / (2.0 * h) - p[a]).abs());
        }
    }
    // Central differences are off by h^2/6 R w^3 = 4.2e-6 m/s at most.
    assert!(worst < 5e-6, "worst |dq/dt - p_ref| = {worst:e} m/s");
    assert!(worst > 0.0, "the finite differences are not exact");
}

#[test]
fn bad_parameters_are_errors_naming_them() {
    // fmi2SetReal refuses a negative radius (its minimum) and non-finite values.
    let (mut i, t) = instance();
    i.enter_initialization_mode().unwrap();
    let line = set(&mut i, &t, "helix.radius", -1.0).unwrap_err();
    assert!(
        line.contains("helix.radius") && line.contains("minimum"),
        "{line}"
    );
    i.reset().unwrap();
    for name in [
        "helix.omega",
        "helix.phase",
        "helix.climb",
        "helix.centre[2]",
    ] {
        let line = set(&mut i, &t, name, f64::NAN).unwrap_err();
        assert!(line.contains(name), "{line}");
        i.reset().unwrap();
    }
    // An export cannot start at a negative radius either.
    let cfg = ExportConfig::<ReferenceFmu> {
        model: Default::default(),
        start: BTreeMap::from([("helix.radius".to_owned(), json!(-3.0))]),
    };
    let e = cfg.declare().unwrap_err();
    assert!(e.to_string().contains("helix.radius"), "{e}");
    // The model's own check, for what reaches it without those (a stored state): names and values.
    let bad = Helix {
        radius: -0.5,
        ..Helix::default()
    };
    assert_eq!(
        bad.validate().unwrap_err().to_string(),
        "parameter helix.radius = -0.5 m: must be finite and >= 0"
    );
    let bad = Helix {
        centre: [0.0, f64::INFINITY, 0.0],
        ..Helix::default()
    };
    assert!(matches!(
        bad.validate(),
        Err(ReferenceError::InvalidParameter { ref name, .. }) if name == "helix.centre[2]"
    ));
    // The parameters are fixed: they cannot change once initialised.
    let (mut i, t) = scenario_instance(0.0);
    assert!(set(&mut i, &t, "helix.radius", 1.0).is_err());
    // A time so far out that the climb overflows is refused, named, not returned as inf.
    let (mut i, t) = instance();
    i.enter_initialization_mode().unwrap();
    set(&mut i, &t, "helix.climb", 1e300).unwrap();
    i.exit_initialization_mode().unwrap();
    i.do_step(0.0, 1e10).unwrap();
    let line = outputs(&mut i, &t).unwrap_err();
    assert!(line.contains("q_ref[3]"), "{line}");
}

#[test]
fn the_descriptions_are_valid_and_the_outputs_depend_on_no_input() {
    let cfg = ExportConfig::<ReferenceFmu>::default();
    let (md, _) = fmu_core::model_description::<ReferenceFmu>(&cfg).unwrap();
    assert_eq!(fmu_core::md::validate(&md), vec![]);
    let names: Vec<&str> = md
        .model_variables
        .variables
        .iter()
        .map(|v| v.name.as_str())
        .collect();
    assert_eq!(
        names,
        [
            "q_ref[1]",
            "q_ref[2]",
            "q_ref[3]",
            "p_ref[1]",
            "p_ref[2]",
            "p_ref[3]",
            "kind",
            "helix.centre[1]",
            "helix.centre[2]",
            "helix.centre[3]",
            "helix.radius",
            "helix.omega",
            "helix.phase",
            "helix.climb",
        ]
    );
    for v in &md.model_variables.variables {
        let doc = v.description.as_deref().unwrap_or("");
        assert!(!doc.is_empty(), "{} has no description", v.name);
    }
    // A function of time only: dependencies="" on every output.
    let outputs = &md.model_structure.outputs.as_ref().unwrap().unknowns;
    assert_eq!(outputs.len(), 6);
    for u in outputs {
        assert_eq!(u.dependencies.as_deref(), Some(&[][..]), "{u:?}");
    }
    let (md3, _) = fmu_core::model_description3::<ReferenceFmu>(&cfg).unwrap();
    assert_eq!(fmu_core::md::validate3(&md3), vec![]);
}

/// The centre is tunable: moved between steps, the whole trajectory moves with it, its
/// velocity unchanged (the radius, rate, phase and climb stay fixed).
#[test]
fn moving_the_centre_between_steps_moves_the_trajectory() {
    let (mut a, t) = scenario_instance(0.0);
    let (mut b, _) = scenario_instance(0.0);
    for i in [&mut a, &mut b] {
        i.do_step(0.0, 0.5).unwrap();
    }
    let (q0, _) = outputs(&mut a, &t).unwrap();
    set(&mut b, &t, "helix.centre[2]", -1.25 + 3.0).unwrap();
    for i in [&mut a, &mut b] {
        i.do_step(0.5, 0.5).unwrap();
    }
    let ((qa, pa), (qb, pb)) = (outputs(&mut a, &t).unwrap(), outputs(&mut b, &t).unwrap());
    assert_ne!(qa, q0);
    assert_eq!(pa, pb);
    assert_eq!((qa[0], qa[2]), (qb[0], qb[2]));
    assert!((qb[1] - qa[1] - 3.0).abs() < 1e-12, "{qa:?} {qb:?}");
}
