//! The runtime through its safe API, on a small test model with every variable type: the state
//! machine, dispatch, argument checks, snapshots and their byte format, and the generated XML.

use fmu_core::{
    Context, Decl, Enum, ExportConfig, Func, Instance, Level, Lifecycle, Model, ModelInfo, Status,
    Table, Values, Var, describe, guid::guid, model_description, table::Storage,
};
use serde::{Deserialize, Serialize};

fmu_core::enumeration! {
    /// The sign of the gain.
    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Mode = "Mode", "gain sign" {
        Plus = "plus": "+k",
        Minus = "minus": "-k",
    }
}

/// y' = k u (integrator), with a gain-kind enumeration, a label string and a flag.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Integrator {
    u: Var<f64>,
    y: Var<f64>,
    k: Var<f64>,
    y0: Var<f64>,
    mode: Var<Enum<Mode>>,
    label: Var<String>,
    flag: Var<bool>,
    count: Var<i32>,
    state: f64,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct Cfg {
    n: usize,
}

impl Model for Integrator {
    type Config = Cfg;
    type Error = String;
    const INFO: ModelInfo = ModelInfo {
        name: "test.integrator",
        identifier: "integrator",
        description: "y' = k u",
        default_experiment: (0.0, 10.0, 0.1),
    };

    fn declare(_: &Cfg, t: &mut Table) -> Self {
        let u = t.add(Decl::real("u").input().unit("m/s").start(0.0).doc("rate"));
        let y = t.add(Decl::real("y").output().unit("m").doc("integral"));
        let k = t.add(
            Decl::real("k")
                .tunable()
                .unit("1")
                .start(1.0)
                .min(0.0)
                .max(10.0),
        );
        let y0 = t.add(Decl::real("y0").parameter().unit("m").start(2.0));
        let mode = t.add(Decl::enumeration("mode").parameter().start(Mode::Plus));
        let label = t.add(Decl::string("label").parameter().start("hello"));
        let flag = t.add(Decl::boolean("flag").input().start(false));
        let count = t.add(Decl::integer("count").output().doc("steps taken"));
        Integrator {
            u,
            y,
            k,
            y0,
            mode,
            label,
            flag,
            count,
            state: 0.0,
        }
    }

    fn initialize(&mut self, v: &mut Values, _: &mut Context) -> Result<(), String> {
        self.state = self.y0.get(v);
        self.count.set(v, 0);
        Ok(())
    }

    fn outputs(&mut self, v: &mut Values, _: &mut Context) -> Result<(), String> {
        self.y.set(v, self.state);
        Ok(())
    }

    fn step(&mut self, v: &mut Values, h: f64, ctx: &mut Context) -> Result<(), String> {
        let sign = if self.mode.get(v) == Mode::Minus {
            -1.0
        } else {
            1.0
        };
        self.state += sign * self.k.get(v) * self.u.get(v) * h;
        let c = self.count.get(v) + 1;
        self.count.set(v, c);
        if self.flag.get(v) {
            ctx.warn(format!("flag set at t = {}", ctx.time));
        }
        if self.label.get(v) == "fail" {
            return Err("label says fail".into());
        }
        Ok(())
    }
}

const U: u32 = 0;
const Y: u32 = 1;
const K: u32 = 2;
const Y0: u32 = 3;
const MODE: u32 = 4;
const LABEL: u32 = 5;
const FLAG: u32 = 6;
const COUNT: u32 = 7;

fn the_guid() -> String {
    let cfg = ExportConfig::<Integrator>::default();
    let (table, _) = cfg.declare().unwrap();
    guid::<Integrator>(&cfg, &table)
}

fn new() -> Instance<Integrator> {
    Instance::new("i", &the_guid(), None, true).unwrap()
}

fn running() -> Instance<Integrator> {
    let mut i = new();
    i.setup_experiment(0.0, Some(10.0), None).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    i
}

fn get_y(i: &mut Instance<Integrator>) -> f64 {
    let mut out = [0.0];
    i.get(Func::GetReal, Storage::Real, &[Y], &mut out).unwrap();
    out[0]
}

fn last_error(i: &mut Instance<Integrator>) -> String {
    let log = i.drain_log();
    let line = log.iter().rev().find(|(l, _)| *l == Level::Error).cloned();
    line.map(|(_, m)| m).unwrap_or_default()
}

#[test]
fn integrates_and_reads_every_type() {
    let mut i = running();
    assert_eq!(get_y(&mut i), 2.0, "y starts at y0");
    i.set(
        Func::SetReal,
        Storage::Real,
        &[U],
        &[0.5],
        fmu_core::table::check_real,
    )
    .unwrap();
    for n in 0..10 {
        i.do_step(n as f64 * 0.1, 0.1).unwrap();
    }
    assert!((get_y(&mut i) - 2.5).abs() < 1e-12);
    let mut ints = [0; 2];
    i.get(
        Func::GetInteger,
        Storage::Integer,
        &[MODE, COUNT],
        &mut ints,
    )
    .unwrap();
    assert_eq!(ints, [1, 10]);
    let mut s = [String::new()];
    i.get(Func::GetString, Storage::String, &[LABEL], &mut s)
        .unwrap();
    assert_eq!(s[0], "hello");
}

#[test]
fn every_function_is_refused_where_the_state_table_forbids_it() {
    // Drive an instance into each state and check the table (and that refusing moves it to Error).
    let reach = |state: Lifecycle| -> Instance<Integrator> {
        let mut i = new();
        match state {
            Lifecycle::Instantiated => {}
            Lifecycle::InitializationMode => {
                i.enter_initialization_mode().unwrap();
            }
            Lifecycle::StepComplete => i = running(),
            Lifecycle::Terminated => {
                i = running();
                i.terminate().unwrap();
            }
            Lifecycle::Error => {
                let _ = i.do_step(0.0, 0.1);
            }
            Lifecycle::Fatal => {
                i.fatal(Func::DoStep, "test");
            }
        }
        assert_eq!(i.lifecycle(), state);
        i
    };
    let states = [
        Lifecycle::Instantiated,
        Lifecycle::InitializationMode,
        Lifecycle::StepComplete,
        Lifecycle::Terminated,
        Lifecycle::Error,
        Lifecycle::Fatal,
    ];
    let mut refused = 0;
    for f in Func::ALL {
        for s in states {
            if f.allowed_in(s) {
                continue;
            }
            let mut i = reach(s);
            i.drain_log();
            assert_eq!(i.enter(f), Err(Status::Error), "{f:?} in {s:?}");
            let line = last_error(&mut i);
            assert!(
                line.contains(&f.c_name()) && line.contains(&format!("{s:?}")),
                "{line}"
            );
            if s != Lifecycle::Fatal {
                assert_eq!(i.lifecycle(), Lifecycle::Error);
            }
            refused += 1;
        }
    }
    assert!(refused > 100, "only {refused} illegal combinations checked");
    // From Error, Reset leads out.
    let mut i = reach(Lifecycle::Error);
    i.reset().unwrap();
    assert_eq!(i.lifecycle(), Lifecycle::Instantiated);
}

#[test]
fn bad_arguments_name_the_variable() {
    let mut i = running();
    let check = fmu_core::table::check_real;
    assert!(
        i.set(Func::SetReal, Storage::Real, &[U], &[f64::NAN], check)
            .is_err()
    );
    assert!(last_error(&mut i).contains("\"u\""));

    let mut i = running();
    assert!(
        i.set(Func::SetReal, Storage::Real, &[K], &[11.0], check)
            .is_err()
    );
    assert!(last_error(&mut i).contains("above the maximum 10"));

    let mut i = running();
    assert!(
        i.set(Func::SetReal, Storage::Real, &[Y0], &[1.0], check)
            .is_err()
    );
    assert!(last_error(&mut i).contains("fixed parameter"));

    let mut i = running();
    assert!(
        i.set(Func::SetReal, Storage::Real, &[Y], &[1.0], check)
            .is_err()
    );
    assert!(last_error(&mut i).contains("causality output"));

    let mut i = running();
    let mut out = [0.0];
    assert!(
        i.get(Func::GetReal, Storage::Real, &[999], &mut out)
            .is_err()
    );
    assert!(last_error(&mut i).contains("unknown value reference 999"));

    let mut i = running();
    assert!(
        i.get(Func::GetReal, Storage::Real, &[MODE], &mut out)
            .is_err()
    );
    assert!(last_error(&mut i).contains("Enumeration variable \"mode\""));

    let mut i = new();
    let r = i.set(
        Func::SetInteger,
        Storage::Integer,
        &[MODE],
        &[3],
        fmu_core::table::check_integer,
    );
    assert!(r.is_err());
    assert!(last_error(&mut i).contains("1 = plus, 2 = minus"));

    for (t, h, what) in [
        (0.0, 0.0, "must be positive"),
        (0.0, -1.0, "must be positive"),
        (0.0, f64::NAN, "must be positive"),
        (0.5, 0.1, "does not match"),
        (0.0, 20.0, "stopTime"),
    ] {
        let mut i = running();
        assert_eq!(i.do_step(t, h), Err(Status::Error));
        assert!(last_error(&mut i).contains(what), "{t} {h}");
    }
    // A parameter set during initialisation is applied.
    let mut i = new();
    i.set(Func::SetReal, Storage::Real, &[Y0], &[-4.0], check)
        .unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    assert_eq!(get_y(&mut i), -4.0);
}

#[test]
fn model_errors_and_warnings_reach_the_log() {
    let mut i = running();
    i.set(
        Func::SetBoolean,
        Storage::Boolean,
        &[FLAG],
        &[true],
        fmu_core::table::check_nothing,
    )
    .unwrap();
    assert_eq!(i.do_step(0.0, 0.1), Ok(Status::Warning));
    let log = i.drain_log();
    assert!(
        log.iter()
            .any(|(l, m)| *l == Level::Warning && m.contains("flag set"))
    );
    // Debug logging off: warnings are filtered, errors are not.
    i.set_debug_logging(false, &[]).unwrap();
    i.do_step(0.1, 0.1).unwrap();
    assert!(i.drain_log().is_empty());
    assert!(i.set_debug_logging(true, &["logNothing"]).is_err());
    assert!(last_error(&mut i).contains("unknown log category \"logNothing\""));
}

#[test]
fn a_failing_step_moves_to_error_and_a_snapshot_leads_back() {
    let mut i = new();
    i.set(
        Func::SetString,
        Storage::String,
        &[LABEL],
        &["fail".to_string()],
        fmu_core::table::check_nothing,
    )
    .unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    let snap = i.snapshot(Func::GetFMUstate).unwrap();
    assert_eq!(i.do_step(0.0, 0.1), Err(Status::Error));
    assert!(last_error(&mut i).contains("label says fail"));
    assert_eq!(i.lifecycle(), Lifecycle::Error);
    let mut out = [0.0];
    assert!(i.get(Func::GetReal, Storage::Real, &[Y], &mut out).is_err());
    i.restore(&snap).unwrap();
    assert_eq!(i.lifecycle(), Lifecycle::StepComplete);
}

#[test]
fn snapshots_replay_bit_identically_and_serialize() {
    let mut i = running();
    let input = |n: usize| (n as f64 * 0.37).sin();
    let run = |i: &mut Instance<Integrator>, from: usize| -> Vec<f64> {
        (from..from + 50)
            .map(|n| {
                i.set(
                    Func::SetReal,
                    Storage::Real,
                    &[U],
                    &[input(n)],
                    fmu_core::table::check_real,
                )
                .unwrap();
                i.do_step(n as f64 * 0.1, 0.1).unwrap();
                get_y(i)
            })
            .collect()
    };
    let snap = i.snapshot(Func::GetFMUstate).unwrap();
    let first = run(&mut i, 0);
    i.restore(&snap).unwrap();
    let again = run(&mut i, 0);
    assert_eq!(
        first.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        again.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );

    // Serialise mid-run, continue elsewhere.
    i.restore(&snap).unwrap();
    let _ = run(&mut i, 0);
    let mid = i.snapshot(Func::GetFMUstate).unwrap();
    let bytes = i.serialize(Func::SerializeFMUstate, &mid).unwrap();
    let tail = run(&mut i, 50);
    let mut j = new();
    let restored = j.deserialize(&bytes).unwrap();
    j.restore(&restored).unwrap();
    assert_eq!(run(&mut j, 50), tail);

    // Truncated, corrupted and foreign buffers are refused.
    for bad in [&bytes[..bytes.len() - 1], &bytes[..10], &[][..]] {
        let mut k = new();
        assert!(k.deserialize(bad).is_err());
        assert!(last_error(&mut k).contains("truncated") || bad.len() < 8);
    }
    let mut corrupt = bytes.clone();
    let n = corrupt.len();
    corrupt[n / 2] ^= 1;
    let mut k = new();
    assert!(k.deserialize(&corrupt).is_err());
    assert!(last_error(&mut k).contains("checksum"));
    let mut foreign = bytes.clone();
    foreign[0] = b'X';
    assert!(new().deserialize(&foreign).is_err());
}

#[test]
fn guid_is_checked_and_depends_on_the_configuration() {
    let e = Instance::<Integrator>::new("i", "{wrong}", None, true)
        .err()
        .unwrap();
    assert!(
        matches!(&e, fmu_core::instance::InstanceError::DefaultGuid { passed, .. } if passed == "{wrong}"),
        "{e:?}"
    );
    assert!(e.to_string().contains("GUID mismatch"), "{e}");
    let a = ExportConfig::<Integrator>::default();
    let mut b = a.clone();
    b.model.n = 3;
    let ga = guid::<Integrator>(&a, &a.declare().unwrap().0);
    let gb = guid::<Integrator>(&b, &b.declare().unwrap().0);
    assert_ne!(ga, gb);
    assert_eq!(ga, the_guid(), "the GUID is deterministic");
}

#[test]
fn the_generated_description_is_valid_and_matches_the_table() {
    let cfg = ExportConfig::<Integrator>::default();
    let (md, table) = model_description::<Integrator>(&cfg).unwrap();
    assert_eq!(model_description::validate(&md), vec![]);
    assert_eq!(
        md.model_variables.variables.len() as u32,
        table.variable_count()
    );
    for (k, v) in md.model_variables.variables.iter().enumerate() {
        assert_eq!(v.value_reference as usize, k, "vr = position");
    }
    let xml = md.to_xml().unwrap();
    let back = model_description::ModelDescription::from_xml(&xml).unwrap();
    assert_eq!(back, md);
    assert_eq!(describe::<Integrator>(&cfg, &table).unwrap(), md);
    // Start overrides reach XML and binary alike.
    let mut cfg = ExportConfig::<Integrator>::default();
    cfg.start.insert("y0".into(), serde_json::json!(7.5));
    cfg.start.insert("mode".into(), serde_json::json!("minus"));
    let (md, table) = model_description::<Integrator>(&cfg).unwrap();
    let y0 = &md.model_variables.variables[Y0 as usize];
    assert!(matches!(&y0.kind, model_description::VariableKind::Real(r) if r.start == Some(7.5)));
    assert_eq!(table.start_values().integer[0], 2);
    let mut bad = ExportConfig::<Integrator>::default();
    bad.start.insert("y".into(), serde_json::json!(1.0));
    let e = bad.declare().err().unwrap();
    assert!(e.to_string().contains("causality output"), "{e}");
    assert!(matches!(&e, fmu_core::table::TableError::NoStart { name, .. } if name == "y"));
    bad.start.clear();
    bad.start.insert("k".into(), serde_json::json!(99.0));
    let e = bad.declare().err().unwrap();
    assert!(
        e.to_string()
            .contains("k: 99.0 1 is above the maximum 10.0 1"),
        "{e}"
    );
    assert!(matches!(
        e,
        fmu_core::table::TableError::Start {
            source: fmu_core::table::ValueError::Above { max: 10.0, .. },
            ..
        }
    ));
}

#[test]
fn every_value_reference_finds_its_block_and_element() {
    // Blocks of several shapes; each vr must land on the element whose name the XML gives it.
    let mut t = Table::default();
    t.add(Decl::real("s").output());
    t.add(Decl::real("a[{}]").shape(&[3]).input().start(0.0));
    t.add(Decl::real("m[{}].x[{}]").shape(&[2, 3]).output());
    t.add(Decl::integer("i").output());
    let n = t.variable_count();
    assert_eq!(n, 1 + 3 + 6 + 1);
    let mut names = Vec::new();
    for vr in 0..n {
        let (b, j) = t.lookup(vr).expect("declared");
        assert_eq!(t.blocks[b].first_vr + j as u32, vr);
        names.push(t.blocks[b].name(j));
    }
    assert_eq!(names[0], "s");
    assert_eq!(names[3], "a[3]");
    assert_eq!(names[4], "m[1].x[1]");
    assert_eq!(names[9], "m[2].x[3]");
    assert_eq!(names[10], "i");
    assert_eq!(t.lookup(n), None);
    assert_eq!(t.lookup(u32::MAX), None);
}
