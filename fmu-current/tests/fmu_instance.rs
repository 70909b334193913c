//! current.fmu's model through the runtime's safe API: outputs equal the current's formulas
//! (uniform, sheared, tidal) at each query point and time, parameters override and tune, and
//! misuse (non-finite inputs, a bad period, overflow) fails with an error status and a log line.

use std::collections::BTreeMap;
use std::f64::consts::{PI, TAU};

use fmu_core::table::Storage;
use fmu_core::table::{check_integer, check_real};
use fmu_core::{ExportConfig, Func, Instance, Level, Table, guid::guid};
use fmu_current::{CurrentConfig, CurrentFmu};
use serde_json::json;

/// An instance of `agents` query points with these start values, instantiated from a resources
/// folder holding its config.json (kept alive by the returned guard).
fn instance(
    agents: usize,
    start: &[(&str, serde_json::Value)],
) -> (Instance<CurrentFmu>, Table, tempfile::TempDir) {
    let cfg = ExportConfig::<CurrentFmu> {
        model: CurrentConfig { agents },
        start: start
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect::<BTreeMap<_, _>>(),
    };
    let (table, _) = cfg.declare().unwrap();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("config.json"),
        serde_json::to_vec(&cfg).unwrap(),
    )
    .unwrap();
    let uri = format!("file://{}", dir.path().display());
    let i = Instance::new("c", &guid::<CurrentFmu>(&cfg, &table), Some(&uri), true).unwrap();
    (i, table, dir)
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

fn set(i: &mut Instance<CurrentFmu>, t: &Table, name: &str, value: f64) -> Result<(), String> {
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

fn set_x(i: &mut Instance<CurrentFmu>, t: &Table, agent: usize, x: [f64; 3]) {
    let vrs: Vec<u32> = (1..=3)
        .map(|k| vr(t, &format!("agent[{agent}].x[{k}]")))
        .collect();
    i.set(Func::SetReal, Storage::Real, &vrs, &x, check_real)
        .unwrap();
}

fn current(i: &mut Instance<CurrentFmu>, t: &Table, agent: usize) -> Result<[f64; 3], String> {
    let vrs: Vec<u32> = (1..=3)
        .map(|k| vr(t, &format!("agent[{agent}].current[{k}]")))
        .collect();
    let mut out = [0.0; 3];
    match i.get(Func::GetReal, Storage::Real, &vrs, &mut out) {
        Ok(_) => Ok(out),
        Err(_) => Err(last_error(i)),
    }
}

/// The last error line logged (the runtime logs one per failed call).
fn last_error(i: &mut Instance<CurrentFmu>) -> String {
    i.drain_log()
        .into_iter()
        .rev()
        .find(|(l, _)| *l == Level::Error)
        .map(|(_, m)| m)
        .expect("a failed call logs an error line")
}

fn initialise(i: &mut Instance<CurrentFmu>) {
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
}

#[test]
fn the_default_is_no_current_anywhere() {
    let (mut i, t, _dir) = instance(2, &[]);
    set_x(&mut i, &t, 2, [5.0, -3.0, 40.0]);
    initialise(&mut i);
    assert_eq!(current(&mut i, &t, 1).unwrap(), [0.0; 3]);
    assert_eq!(current(&mut i, &t, 2).unwrap(), [0.0; 3]);
}

#[test]
fn a_uniform_current_without_shear_is_the_same_everywhere_and_always() {
    let v = [0.3, -0.2, 0.05];
    let (mut i, t, _dir) = instance(
        3,
        &[
            ("velocity[1]", json!(v[0])),
            ("velocity[2]", json!(v[1])),
            ("velocity[3]", json!(v[2])),
            // A tide that the uniform kind must ignore.
            ("tide.amplitude[1]", json!(1.0)),
            ("tide.period", json!(100.0)),
        ],
    );
    initialise(&mut i);
    let mut time = 0.0;
    for step in 0..50 {
        for (agent, x) in [
            (1, [0.0; 3]),
            (2, [12.0, -7.0, 3.0]),
            (3, [-1e3, 2e3, 80.0]),
        ] {
            set_x(&mut i, &t, agent, x);
            assert_eq!(current(&mut i, &t, agent).unwrap(), v, "step {step}");
        }
        i.do_step(time, 7.5).unwrap();
        time += 7.5;
    }
}

#[test]
fn shear_grows_the_current_with_the_query_depth() {
    let (v, s) = ([0.2, 0.1, 0.0], [0.01, -0.004, 0.002]);
    let (mut i, t, _dir) = instance(
        2,
        &[
            ("velocity[1]", json!(v[0])),
            ("velocity[2]", json!(v[1])),
            ("shear[1]", json!(s[0])),
            ("shear[2]", json!(s[1])),
            ("shear[3]", json!(s[2])),
        ],
    );
    initialise(&mut i);
    for depth in [0.0, 1.0, 2.5, 10.0, -3.0] {
        // Same depth, other N and E: the same current; agent 2 stays at the surface.
        set_x(&mut i, &t, 1, [depth * 3.0, -depth, depth]);
        set_x(&mut i, &t, 2, [depth, 1.0, 0.0]);
        let deep = current(&mut i, &t, 1).unwrap();
        let expected: [f64; 3] = std::array::from_fn(|k| v[k] + s[k] * depth);
        assert_eq!(deep, expected, "depth {depth} m");
        assert_eq!(current(&mut i, &t, 2).unwrap(), v, "agent 2 at depth 0");
    }
    // At 10 m: 0.2 + 0.1 = 0.3 m/s north, 0.1 - 0.04 = 0.06 m/s east, 0.02 m/s down.
    set_x(&mut i, &t, 1, [0.0, 0.0, 10.0]);
    let c = current(&mut i, &t, 1).unwrap();
    for (got, want) in c.iter().zip([0.3, 0.06, 0.02]) {
        assert!((got - want).abs() < 1e-15, "{c:?}");
    }
    // shear is tunable: change it between steps.
    i.do_step(0.0, 1.0).unwrap();
    set(&mut i, &t, "shear[1]", 0.0).unwrap();
    assert_eq!(current(&mut i, &t, 1).unwrap()[0], v[0]);
}

#[test]
fn the_tidal_current_follows_its_formula_over_a_period() {
    let (v, a, s) = ([0.1, -0.05, 0.0], [0.4, 0.25, 0.01], [0.0, 0.003, 0.0]);
    let (period, phase) = (600.0, 0.3);
    let (mut i, t, _dir) = instance(
        2,
        &[
            ("kind", json!("tidal")),
            ("velocity[1]", json!(v[0])),
            ("velocity[2]", json!(v[1])),
            ("tide.amplitude[1]", json!(a[0])),
            ("tide.amplitude[2]", json!(a[1])),
            ("tide.amplitude[3]", json!(a[2])),
            ("shear[2]", json!(s[1])),
            ("tide.period", json!(period)),
            ("tide.phase", json!(phase)),
        ],
    );
    let x = [4.0, 5.0, 6.0];
    set_x(&mut i, &t, 2, x);
    initialise(&mut i);
    let h = 10.0;
    let mut time = 0.0;
    for step in 0..=70 {
        let tide = (TAU * time / period + phase).sin();
        let expected: [f64; 3] = std::array::from_fn(|k| v[k] + s[k] * x[2] + a[k] * tide);
        assert_eq!(current(&mut i, &t, 2).unwrap(), expected, "t = {time} s");
        let at_surface: [f64; 3] = std::array::from_fn(|k| v[k] + a[k] * tide);
        assert_eq!(current(&mut i, &t, 1).unwrap(), at_surface, "t = {time} s");
        assert_eq!(i.time(), time, "step {step}");
        i.do_step(time, h).unwrap();
        time += h;
    }
    // The same run without the formula: at t = (pi/2 - phase) period / (2 pi) the tide peaks,
    // half a period later it is at its trough, and a period later the current repeats.
    let peak = (PI / 2.0 - phase) * period / TAU;
    for (tq, sign) in [(peak, 1.0), (peak + period / 2.0, -1.0)] {
        let (mut j, tj, _d) = instance(
            1,
            &[
                ("kind", json!("tidal")),
                ("tide.amplitude[1]", json!(a[0])),
                ("tide.period", json!(period)),
                ("tide.phase", json!(phase)),
            ],
        );
        j.setup_experiment(tq, None, None).unwrap();
        initialise(&mut j);
        let c = current(&mut j, &tj, 1).unwrap();
        assert!((c[0] - sign * a[0]).abs() < 1e-12, "t = {tq} s: {c:?}");
    }
}

#[test]
fn the_default_tide_is_m2() {
    let (mut i, t, _dir) = instance(
        1,
        &[("kind", json!("tidal")), ("tide.amplitude[2]", json!(1.0))],
    );
    // 12.42 h: a quarter period after t = 0 the tide peaks.
    i.setup_experiment(12.42 * 3600.0 / 4.0, None, None)
        .unwrap();
    initialise(&mut i);
    let c = current(&mut i, &t, 1).unwrap();
    assert!((c[1] - 1.0).abs() < 1e-12, "{c:?}");
}

#[test]
fn a_bad_period_is_an_error_naming_it() {
    // tide.period declares min = the smallest positive double: the setter refuses 0 and
    // below, naming the variable.
    for bad in [0.0, -44712.0] {
        let (mut i, t, _dir) = instance(1, &[("kind", json!("tidal"))]);
        i.enter_initialization_mode().unwrap();
        let line = set(&mut i, &t, "tide.period", bad).unwrap_err();
        assert!(line.contains("tide.period"), "period {bad}: {line}");
    }
    // A start value at export is refused when the export declares its table.
    let cfg = ExportConfig::<CurrentFmu> {
        model: CurrentConfig { agents: 1 },
        start: BTreeMap::from([("tide.period".to_owned(), json!(0.0))]),
    };
    let e = cfg.declare().unwrap_err().to_string();
    assert!(e.contains("tide.period"), "{e}");
    // The model's own rule, for what reaches it without those (a stored state): named.
    let bad = fmu_current::Current {
        tide: fmu_current::Tide {
            period: 0.0,
            ..fmu_current::Current::default().tide
        },
        ..fmu_current::Current::default()
    };
    let e = bad.validate().unwrap_err().to_string();
    assert!(
        e.contains("tide.period = 0.0 s") && e.contains("> 0"),
        "{e}"
    );
    // Non-finite values never reach the model: fmi2SetReal refuses them.
    let (mut i, t, _dir) = instance(1, &[]);
    i.enter_initialization_mode().unwrap();
    for name in ["tide.period", "velocity[2]", "shear[3]"] {
        let line = set(&mut i, &t, name, f64::NAN).unwrap_err();
        assert!(line.contains(name), "{line}");
        i.reset().unwrap();
        i.enter_initialization_mode().unwrap();
    }
    // tide.period is fixed: it cannot change once initialised.
    let (mut i, t, _dir) = instance(1, &[]);
    initialise(&mut i);
    assert!(set(&mut i, &t, "tide.period", 100.0).is_err());
}

#[test]
fn bad_inputs_are_errors_not_crashes() {
    let (mut i, t, _dir) = instance(2, &[("shear[1]", json!(10.0))]);
    initialise(&mut i);
    let line = i
        .set(
            Func::SetReal,
            Storage::Real,
            &[vr(&t, "agent[2].x[3]")],
            &[f64::NAN],
            check_real,
        )
        .map(|_| ())
        .map_err(|_| last_error(&mut i))
        .unwrap_err();
    assert!(
        line.contains("agent[2].x[3]") && line.contains("NaN"),
        "{line}"
    );
    // A finite depth whose current overflows: the output is refused, named.
    let (mut i, t, _dir) = instance(2, &[("shear[1]", json!(10.0))]);
    initialise(&mut i);
    set_x(&mut i, &t, 2, [0.0, 0.0, f64::MAX]);
    let line = current(&mut i, &t, 2).unwrap_err();
    assert!(line.contains("agent[2].current[1]"), "{line}");
    // An unknown kind item is refused.
    let (mut i, t, _dir) = instance(1, &[]);
    assert!(
        i.set(
            Func::SetInteger,
            Storage::Integer,
            &[vr(&t, "kind")],
            &[3],
            check_integer
        )
        .is_err()
    );
}

#[test]
fn the_descriptions_of_20_agents_are_valid_with_row_dependencies() {
    let cfg = ExportConfig::<CurrentFmu> {
        model: CurrentConfig { agents: 20 },
        start: [("kind".to_owned(), json!("tidal"))].into(),
    };
    let (md, table) = fmu_core::model_description::<CurrentFmu>(&cfg).unwrap();
    assert_eq!(fmu_core::md::validate(&md), vec![]);
    assert_eq!(table.start_values().integer, vec![2]);
    let names: Vec<&str> = md
        .model_variables
        .variables
        .iter()
        .map(|v| v.name.as_str())
        .collect();
    let index = |n: &str| names.iter().position(|m| *m == n).unwrap() as u32 + 1;
    for n in [
        "agent[20].x[3]",
        "agent[20].current[3]",
        "kind",
        "velocity[3]",
        "shear[3]",
        "tide.amplitude[3]",
        "tide.period",
        "tide.phase",
    ] {
        assert!(names.contains(&n), "{n} missing");
    }
    for v in &md.model_variables.variables {
        assert!(
            !v.description.as_deref().unwrap_or("").is_empty(),
            "{} has no description",
            v.name
        );
    }
    // agent[i].current[k] depends exactly on agent[i].x[1..3].
    let outputs = &md.model_structure.outputs.as_ref().unwrap().unknowns;
    for (agent, k) in [(1, 1), (7, 2), (20, 3)] {
        let x: Vec<u32> = (1..=3)
            .map(|j| index(&format!("agent[{agent}].x[{j}]")))
            .collect();
        let out = index(&format!("agent[{agent}].current[{k}]"));
        let u = outputs.iter().find(|u| u.index == out).unwrap();
        assert_eq!(u.dependencies.as_deref(), Some(&x[..]));
    }
    let (md3, _) = fmu_core::model_description3::<CurrentFmu>(&cfg).unwrap();
    assert_eq!(fmu_core::md::validate3(&md3), vec![]);
}
