//! auv.fmu through fmu-core's safe instance API (the same code paths as the C ABI).

use fmu_auv::fmu::{AuvConfig, AuvFmu, CONTROLLER_FILE};
use fmu_auv::params::HippoParams;
use fmu_auv::plant::wrap_angle;
use fmu_auv::plant::{Hippocampus, state};
use fmu_auv::vehicle::{ControllerSet, Inputs, Vehicle, VehicleConfig};
use fmu_core::table::Storage;
use fmu_core::table::{check_integer, check_real};
use fmu_core::{ExportConfig, Func, Instance, Table, guid::guid};
use nalgebra::Vector3;
use serde_json::json;

const REF: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../controllers/reference/hippocampus-lpvtools-controllers.json"
);

/// A resources directory with config.json and the given controller file.
fn resources(tag: &str, controller: &str) -> String {
    let dir = std::env::temp_dir().join(format!("fmu-auv-test-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("config.json"), r#"{"model": {}, "start": {}}"#).unwrap();
    std::fs::write(dir.join(CONTROLLER_FILE), controller).unwrap();
    format!("file://{}", dir.display())
}

fn table() -> (Table, String) {
    let cfg = ExportConfig::<AuvFmu> {
        model: AuvConfig {},
        start: Default::default(),
    };
    let (table, _) = cfg.declare().unwrap();
    let g = guid::<AuvFmu>(&cfg, &table);
    (table, g)
}

fn vr(t: &Table, name: &str) -> u32 {
    for b in &t.blocks {
        for j in 0..b.len() {
            if b.name(j) == name {
                return b.first_vr + j as u32;
            }
        }
    }
    panic!("no variable {name}")
}

fn vrs(t: &Table, base: &str, n: usize) -> Vec<u32> {
    (1..=n).map(|k| vr(t, &format!("{base}[{k}]"))).collect()
}

struct Fmu {
    i: Instance<AuvFmu>,
    t: Table,
}

impl Fmu {
    fn new(tag: &str, controller: &str) -> Result<Self, fmu_core::instance::InstanceError> {
        let (t, g) = table();
        let uri = resources(tag, controller);
        Ok(Fmu {
            i: Instance::new(tag, &g, Some(&uri), false)?,
            t,
        })
    }
    fn set(&mut self, names: &[u32], values: &[f64]) {
        self.i
            .set(Func::SetReal, Storage::Real, names, values, check_real)
            .unwrap();
    }
    fn set_enum(&mut self, name: &str, value: i32) {
        let v = vr(&self.t, name);
        self.i
            .set(
                Func::SetInteger,
                Storage::Integer,
                &[v],
                &[value],
                check_integer,
            )
            .unwrap();
    }
    fn get(&mut self, names: &[u32]) -> Vec<f64> {
        let mut out = vec![0.0; names.len()];
        self.i
            .get(Func::GetReal, Storage::Real, names, &mut out)
            .unwrap();
        out
    }
    fn init(&mut self) {
        self.i.setup_experiment(0.0, None, None).unwrap();
        self.i.enter_initialization_mode().unwrap();
        self.i.exit_initialization_mode().unwrap();
    }
}

fn helix(t: f64) -> ([f64; 3], [f64; 3]) {
    let w = 2.0 * std::f64::consts::PI / 200.0;
    (
        [3.0 * (w * t).sin(), 3.0 * (w * t).cos(), t / 100.0],
        [3.0 * w * (w * t).cos(), -3.0 * w * (w * t).sin(), 0.01],
    )
}

#[test]
fn internal_mode_through_the_fmu_equals_the_library() {
    let text = std::fs::read_to_string(REF).unwrap();
    let mut f = Fmu::new("internal", &text).unwrap();
    let x0 = vrs(&f.t, "x0", 3);
    f.set(&x0, &[0.0, 3.0, 0.0]);
    f.init();
    let set = ControllerSet::from_json_str(&text, 1e-3, 0.033).unwrap();
    let cfg = VehicleConfig {
        x0: [0.0, 3.0, 0.0],
        ..Default::default()
    };
    let mut veh = Vehicle::new(cfg, &set, 0.0).unwrap();
    let (q_ref, p_ref) = (vrs(&f.t, "q_ref", 3), vrs(&f.t, "p_ref", 3));
    let outs: Vec<u32> = [
        vrs(&f.t, "x", 3),
        vrs(&f.t, "euler", 3),
        vrs(&f.t, "tau", 3),
    ]
    .concat();
    let h = 0.01;
    for k in 0..100 {
        let t = k as f64 * h;
        let (q, p) = helix(t);
        f.set(&q_ref, &q);
        f.set(&p_ref, &p);
        f.i.do_step(t, h).unwrap();
        veh.step(
            h,
            &Inputs {
                q_ref: q,
                p_ref: p,
                ..Default::default()
            },
        );
        let o = veh.outputs();
        let want: Vec<f64> = [o.x, o.euler, o.tau].concat();
        assert_eq!(f.get(&outs), want, "t = {}", t + h);
    }
}

/// One grid point over the loop's scheduling names, continuous time.
fn point(sched: &[&str], a: f64, b: f64, c: f64, d: f64, states: bool) -> serde_json::Value {
    let n = if states { 3 } else { 0 };
    let diag = |v: f64, r: usize, cc: usize| -> Vec<Vec<f64>> {
        (0..r)
            .map(|i| (0..cc).map(|j| if i == j { v } else { 0.0 }).collect())
            .collect()
    };
    json!({"scheduling": sched, "grid": vec![vec![0.0]; sched.len()],
           "inputs": ["e1", "e2", "e3"], "outputs": ["y1", "y2", "y3"], "time": "continuous",
           "points": [{"index": vec![0; sched.len()], "A": diag(-a, n, n), "B": diag(b, n, 3),
                       "C": diag(c, 3, n), "D": diag(d, 3, 3)}]})
}

#[test]
fn hand_made_first_order_inner_controller_gives_the_expected_torques() {
    // Outer: zero (f = 0, theta_d = psi_d = 0). Inner: per axis K(s) = c b / (s + a) + d.
    let (a, b, c, d) = (40.0, 2.0, 0.1, 0.02);
    let file = json!({
        "outer": point(&["theta", "psi", "u", "v", "w"], 0.0, 0.0, 0.0, 0.0, false),
        "inner": point(&["theta", "p", "q", "r"], a, b, c, d, true),
    });
    let mut f = Fmu::new("lag", &file.to_string()).unwrap();
    let e0 = vrs(&f.t, "euler0", 3);
    f.set(&e0, &[0.1, -0.05, 0.2]);
    f.init();
    let (euler, tau) = (vrs(&f.t, "euler", 3), vrs(&f.t, "tau", 3));
    let h = 1e-3;
    let ad = (-a * h).exp();
    let bd = b / a * (1.0 - ad);
    let mut x = [0.0; 3];
    let mut att = f.get(&euler);
    let mut worst: f64 = 0.0;
    for k in 0..500 {
        // The controller's update at t_k from the attitude at t_k; its output is held over
        // [t_k, t_k + h] and reported as the applied torque after the step.
        let err = [-att[0], -att[1], wrap_angle(-att[2])];
        let want: [f64; 3] = std::array::from_fn(|i| c * x[i] + d * err[i]);
        for i in 0..3 {
            x[i] = ad * x[i] + bd * err[i];
        }
        f.i.do_step(k as f64 * h, h).unwrap();
        let got = f.get(&tau);
        for i in 0..3 {
            worst = worst.max((got[i] - want[i]).abs());
        }
        att = f.get(&euler);
    }
    eprintln!("first-order inner controller through the FMU: max torque deviation {worst:.2e} N m");
    assert!(worst < 1e-12, "{worst}");
    // And it acted: the attitude moved away from the initial one.
    assert!((att[2] - 0.2).abs() > 1e-2, "{att:?}");
}

#[test]
fn external_mode_through_the_fmu_equals_the_plant_api() {
    let mut f = Fmu::new("external", "{}").unwrap();
    f.set_enum("control", 2);
    let e0 = vrs(&f.t, "euler0", 3);
    f.set(&e0, &[0.05, -0.1, 0.3]);
    f.init();
    let plant = Hippocampus::new(HippoParams::default()).unwrap();
    let mut x = state([0.0; 3], [0.05, -0.1, 0.3], [0.0; 6]);
    let (fc, tc) = (vr(&f.t, "f_cmd"), vrs(&f.t, "tau_cmd", 3));
    for k in 0..5000 {
        let t = k as f64 * 1e-3;
        let fv = 1.5 + (0.3 * t).sin();
        let tv = [
            0.002 * (0.7 * t).sin(),
            0.02 * (0.2 * t).cos(),
            0.01 * (0.1 * t + 0.5).sin(),
        ];
        f.set(&[fc], &[fv]);
        f.set(&tc, &tv);
        f.i.do_step(t, 1e-3).unwrap();
        let (u, _) = plant.actuate(fv, &tv);
        x = plant.rk4(&x, 1e-3, &u, &Vector3::zeros());
    }
    let got = f.get(&[vrs(&f.t, "x", 3), vrs(&f.t, "euler", 3)].concat());
    let want = [x[0], x[1], x[2], x[3], x[4], x[5]];
    assert_eq!(got, want);
}

#[test]
fn malformed_controller_fails_instantiation_naming_matrix_and_point() {
    let text = std::fs::read_to_string(REF).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    doc["outer"]["points"][17]["C"][1] = json!([1.0, 2.0]);
    let err = Fmu::new("bad", &doc.to_string())
        .err()
        .expect("must be refused");
    // The model's own refusal of its controllers, with the key and the value.
    assert!(
        matches!(err, fmu_core::instance::InstanceError::Load { .. }),
        "{err:?}"
    );
    let err = err.to_string();
    assert!(
        err.contains("outer.points[17].C[1]: has 2 entries") && err.contains("#17"),
        "{err}"
    );
    let mut doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    doc["inner"]["points"][3]["A"][2][5] = json!("Infinity");
    let err = Fmu::new("bad2", &doc.to_string())
        .err()
        .expect("must be refused");
    // The model's own refusal of its controllers, with the key and the value.
    assert!(
        matches!(err, fmu_core::instance::InstanceError::Load { .. }),
        "{err:?}"
    );
    let err = err.to_string();
    assert!(
        err.contains("inner.points[3].A[2][5]: ") && err.contains("\"Infinity\""),
        "{err}"
    );
}

#[test]
fn state_round_trip_and_serialisation_resume_identically() {
    let text = std::fs::read_to_string(REF).unwrap();
    let mut f = Fmu::new("state", &text).unwrap();
    f.set_enum("model", 2);
    f.init();
    let (q_ref, p_ref) = (vrs(&f.t, "q_ref", 3), vrs(&f.t, "p_ref", 3));
    let x = vrs(&f.t, "x", 3);
    let run = |f: &mut Fmu, from: usize, to: usize| {
        for k in from..to {
            let t = k as f64 * 0.02;
            let w = 0.1;
            f.set(
                &q_ref,
                &[5.0 * (w * t).sin(), 5.0 * (1.0 - (w * t).cos()), 0.0],
            );
            f.set(&p_ref, &[0.5 * (w * t).cos(), 0.5 * (w * t).sin(), 0.0]);
            f.i.do_step(t, 0.02).unwrap();
        }
        f.get(&x)
    };
    run(&mut f, 0, 100);
    let snap = f.i.snapshot(Func::GetFMUstate).unwrap();
    let bytes = f.i.serialize(Func::SerializeFMUstate, &snap).unwrap();
    let reference = run(&mut f, 100, 300);
    f.i.restore(&snap).unwrap();
    assert_eq!(run(&mut f, 100, 300), reference, "get/set state");
    let back = f.i.deserialize(&bytes).unwrap();
    f.i.restore(&back).unwrap();
    assert_eq!(run(&mut f, 100, 300), reference, "serialised state");
}

#[test]
fn model_description_has_the_design_interface_and_is_valid() {
    let cfg = ExportConfig::<AuvFmu>::default();
    let (md, _) = fmu_core::model_description::<AuvFmu>(&cfg).unwrap();
    assert_eq!(fmu_core::md::validate(&md), vec![]);
    let names: Vec<&str> = md
        .model_variables
        .variables
        .iter()
        .map(|v| v.name.as_str())
        .collect();
    // docs/design.md §3: the contract other tools connect by.
    let mut wanted: Vec<String> = Vec::new();
    for (base, n) in [
        ("q_ref", 3),
        ("p_ref", 3),
        ("current", 3),
        ("tau_cmd", 3),
        ("x", 3),
        ("v", 3),
        ("euler", 3),
        ("nu", 6),
        ("tau", 3),
        ("x0", 3),
        ("euler0", 3),
    ] {
        wanted.extend((1..=n).map(|k| format!("{base}[{k}]")));
    }
    for s in [
        "f_cmd",
        "f",
        "track_error",
        "model",
        "control",
        "m",
        "Ix",
        "X_udot",
        "N_rr",
        "substep",
        "outer_period",
    ] {
        wanted.push(s.to_string());
    }
    for w in &wanted {
        assert!(names.contains(&w.as_str()), "{w} missing");
    }
}
