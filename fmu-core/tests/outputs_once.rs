//! The runtime computes a model's outputs once per change, on the first read: a model whose
//! `outputs` counts its calls, stepped as an importer steps it (set the inputs, doStep, get the
//! outputs, get them again), through the FMI 2.0 scalar and the FMI 3.0 array paths, with the
//! values checked against the closed form; a set input, a tunable parameter, an FMU state taken
//! before a read and restored (or deserialised), and a reset each lead to one fresh evaluation,
//! never to a stale read.

use std::cell::Cell;

use fmu_core::{
    Context, Decl, ExportConfig, Fmi3Func, Func, Instance, Model, ModelInfo, Table, Values, Var,
    fmi3::Fmi3Type,
    guid::guid,
    table::{Storage, check_real},
};
use serde::{Deserialize, Serialize};

thread_local! {
    /// Calls of `Counted::outputs` on this test's thread (each test runs on its own).
    static EVALUATIONS: Cell<u32> = const { Cell::new(0) };
}

fn evaluations() -> u32 {
    EVALUATIONS.with(Cell::get)
}

/// s' = k u for a pair; y = s + u (direct feedthrough), z = s1 + s2 (the state only).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Counted {
    u: Var<f64>,
    k: Var<f64>,
    y: Var<f64>,
    z: Var<f64>,
    s: [f64; 2],
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct Cfg;

impl Model for Counted {
    type Config = Cfg;
    type Error = String;
    const INFO: ModelInfo = ModelInfo {
        name: "test.counted",
        identifier: "counted",
        description: "s' = k u, y = s + u, z = s1 + s2",
        default_experiment: (0.0, 10.0, 0.1),
    };

    fn declare(_: &Cfg, t: &mut Table) -> Self {
        let u = t.add(
            Decl::real("u[{}]")
                .shape(&[2])
                .input()
                .unit("m/s")
                .start(0.0),
        );
        let k = t.add(Decl::real("k").tunable().unit("1").start(1.0));
        let y = t.add(Decl::real("y[{}]").shape(&[2]).output().unit("m"));
        let z = t.add(Decl::real("z").output().unit("m"));
        Counted {
            u,
            k,
            y,
            z,
            s: [0.0; 2],
        }
    }

    fn initialize(&mut self, _: &mut Values, _: &mut Context) -> Result<(), String> {
        self.s = [1.0, 2.0];
        Ok(())
    }

    fn outputs(&mut self, v: &mut Values, _: &mut Context) -> Result<(), String> {
        EVALUATIONS.with(|n| n.set(n.get() + 1));
        let u = [self.u.of(v)[0], self.u.of(v)[1]];
        let y = self.y.of_mut(v);
        y[0] = self.s[0] + u[0];
        y[1] = self.s[1] + u[1];
        self.z.set(v, self.s[0] + self.s[1]);
        Ok(())
    }

    fn step(&mut self, v: &mut Values, h: f64, _: &mut Context) -> Result<(), String> {
        let k = self.k.get(v);
        for (s, u) in self.s.iter_mut().zip(self.u.of(v)) {
            *s += k * u * h;
        }
        Ok(())
    }
}

const H: f64 = 0.125;

/// The value references: FMI 2.0 numbers every element, FMI 3.0 uses the block's first.
struct Refs {
    u: [u32; 2],
    k: u32,
    y: [u32; 2],
    z: u32,
}

fn setup() -> (String, Refs) {
    let cfg = ExportConfig::<Counted>::default();
    let (table, m) = cfg.declare().unwrap();
    let vr = |var: &Var<f64>| table.blocks[var.block()].first_vr;
    let refs = Refs {
        u: [vr(&m.u), vr(&m.u) + 1],
        k: vr(&m.k),
        y: [vr(&m.y), vr(&m.y) + 1],
        z: vr(&m.z),
    };
    (guid::<Counted>(&cfg, &table), refs)
}

/// An importer's view of one instance, whichever standard it came through.
trait Importer {
    fn set_u(&mut self, u: [f64; 2]);
    fn set_k(&mut self, k: f64);
    /// y1, y2, z.
    fn get(&mut self) -> [f64; 3];
    fn instance(&mut self) -> &mut Instance<Counted>;
}

struct Fmi2(Instance<Counted>, Refs);

impl Importer for Fmi2 {
    fn set_u(&mut self, u: [f64; 2]) {
        let r = &self.1;
        self.0
            .set(Func::SetReal, Storage::Real, &r.u, &u, check_real)
            .unwrap();
    }
    fn set_k(&mut self, k: f64) {
        let r = &self.1;
        self.0
            .set(Func::SetReal, Storage::Real, &[r.k], &[k], check_real)
            .unwrap();
    }
    fn get(&mut self) -> [f64; 3] {
        let r = &self.1;
        let mut out = [0.0; 3];
        self.0
            .get(
                Func::GetReal,
                Storage::Real,
                &[r.y[0], r.y[1], r.z],
                &mut out,
            )
            .unwrap();
        out
    }
    fn instance(&mut self) -> &mut Instance<Counted> {
        &mut self.0
    }
}

struct Fmi3(Instance<Counted>, Refs);

impl Importer for Fmi3 {
    fn set_u(&mut self, u: [f64; 2]) {
        let f = Func::Fmi3(Fmi3Func::SetFloat64);
        let r = &self.1;
        self.0
            .set_arrays(f, Fmi3Type::Float64, &[r.u[0]], &u, check_real)
            .unwrap();
    }
    fn set_k(&mut self, k: f64) {
        let f = Func::Fmi3(Fmi3Func::SetFloat64);
        let r = &self.1;
        self.0
            .set_arrays(f, Fmi3Type::Float64, &[r.k], &[k], check_real)
            .unwrap();
    }
    fn get(&mut self) -> [f64; 3] {
        let f = Func::Fmi3(Fmi3Func::GetFloat64);
        let r = &self.1;
        let mut out = [0.0; 3];
        self.0
            .get_arrays(f, Fmi3Type::Float64, &[r.y[0], r.z], &mut out)
            .unwrap();
        out
    }
    fn instance(&mut self) -> &mut Instance<Counted> {
        &mut self.0
    }
}

fn fmi2() -> Fmi2 {
    let (guid, refs) = setup();
    let mut i = Instance::new("fmi2", &guid, None, false).unwrap();
    i.setup_experiment(0.0, None, None).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    Fmi2(i, refs)
}

fn fmi3() -> Fmi3 {
    let (guid, refs) = setup();
    let mut i = Instance::new_fmi3("fmi3", &guid, None, false).unwrap();
    i.enter_initialization_mode_at(0.0, None, None).unwrap();
    i.exit_initialization_mode().unwrap();
    Fmi3(i, refs)
}

/// The input of step n.
fn input(n: usize) -> [f64; 2] {
    [(n as f64 * 0.7).sin(), 0.5 - n as f64 * 0.25]
}

/// Steps as an importer does and checks one evaluation per step, the values those of the
/// closed form s(t + h) = s(t) + k u h (exact in binary: h = 1/8, k = 1 or 2).
fn importer_steps_once_per_step(f: &mut dyn Importer) {
    // ExitInitializationMode computed the initial outputs: y = s0 + u0 = (1, 2), z = 3.
    assert_eq!(evaluations(), 1);
    assert_eq!(f.get(), [1.0, 2.0, 3.0]);
    assert_eq!(
        evaluations(),
        1,
        "a read after initialisation computes nothing more"
    );

    let mut s = [1.0, 2.0];
    for n in 0..10 {
        let before = evaluations();
        let u = input(n);
        f.set_u(u);
        let t = f.instance().time();
        f.instance().do_step(t, H).unwrap();
        s = [s[0] + u[0] * H, s[1] + u[1] * H];
        let want = [s[0] + u[0], s[1] + u[1], s[0] + s[1]];
        assert_eq!(f.get(), want, "step {n}: the step's outputs");
        assert_eq!(f.get(), want, "step {n}: read again");
        assert_eq!(
            evaluations() - before,
            1,
            "step {n}: set, doStep and two reads evaluate the outputs once"
        );
    }

    // A set input is seen by the next read (y feeds through), in one fresh evaluation.
    let before = evaluations();
    f.set_u([4.0, -4.0]);
    assert_eq!(f.get(), [s[0] + 4.0, s[1] - 4.0, s[0] + s[1]]);
    assert_eq!(f.get(), [s[0] + 4.0, s[1] - 4.0, s[0] + s[1]]);
    assert_eq!(
        evaluations() - before,
        1,
        "a set input: one fresh evaluation"
    );

    // The step after reads with new inputs evaluates nothing itself; the read after it does.
    let before = evaluations();
    let t = f.instance().time();
    f.instance().do_step(t, H).unwrap();
    assert_eq!(evaluations() - before, 0, "doStep computes no outputs");
    s = [s[0] + 4.0 * H, s[1] - 4.0 * H];
    assert_eq!(f.get(), [s[0] + 4.0, s[1] - 4.0, s[0] + s[1]]);
    assert_eq!(evaluations() - before, 1);

    // A tunable parameter set counts as a change too; the next step uses it.
    let before = evaluations();
    f.set_k(2.0);
    assert_eq!(f.get(), [s[0] + 4.0, s[1] - 4.0, s[0] + s[1]]);
    assert_eq!(
        evaluations() - before,
        1,
        "a set parameter: one fresh evaluation"
    );
    let t = f.instance().time();
    f.instance().do_step(t, H).unwrap();
    s = [s[0] + 2.0 * 4.0 * H, s[1] - 2.0 * 4.0 * H];
    assert_eq!(f.get(), [s[0] + 4.0, s[1] - 4.0, s[0] + s[1]]);
    assert_eq!(evaluations() - before, 2);
}

#[test]
fn fmi2_importer_steps_evaluate_the_outputs_once_per_step() {
    importer_steps_once_per_step(&mut fmi2());
}

#[test]
fn fmi3_importer_steps_evaluate_the_outputs_once_per_step() {
    importer_steps_once_per_step(&mut fmi3());
}

/// An FMU state restored brings back its values; a read after it never sees the outputs of the
/// state it replaced.
fn states_and_reset(f: &mut dyn Importer, get_state: Func, serialize: Func) {
    f.set_u([1.0, 1.0]);
    let at_snapshot = f.get();
    let snap = f.instance().snapshot(get_state).unwrap();
    let bytes = f.instance().serialize(serialize, &snap).unwrap();
    let t = f.instance().time();
    f.instance().do_step(t, H).unwrap();
    let stepped = f.get();
    assert_ne!(stepped, at_snapshot);

    // The state carried its outputs, computed for its own inputs: restored, they are read as
    // they were, with no evaluation (they are the ones the model would compute).
    let before = evaluations();
    f.instance().restore(&snap).unwrap();
    assert_eq!(f.get(), at_snapshot);
    assert_eq!(evaluations() - before, 0);

    // A state taken after a set and before any read: restored, the read evaluates for it.
    f.set_u([3.0, 0.0]);
    let pending = f.instance().snapshot(get_state).unwrap();
    f.instance().restore(&snap).unwrap();
    let before = evaluations();
    f.instance().restore(&pending).unwrap();
    let s = [at_snapshot[0] - 1.0, at_snapshot[1] - 1.0];
    assert_eq!(f.get(), [s[0] + 3.0, s[1], s[0] + s[1]]);
    assert_eq!(evaluations() - before, 1);

    // Deserialised bytes are the same state, up-to-date outputs included (serialising it again
    // gives the same bytes): read as they were.
    let restored = f.instance().deserialize(&bytes).unwrap();
    let before = evaluations();
    f.instance().restore(&restored).unwrap();
    assert_eq!(f.get(), at_snapshot);
    assert_eq!(evaluations() - before, 0);
    // The same bytes of the pending state: its read evaluates, once.
    let bytes = f.instance().serialize(serialize, &pending).unwrap();
    let restored = f.instance().deserialize(&bytes).unwrap();
    f.instance().restore(&restored).unwrap();
    assert_eq!(f.get(), [s[0] + 3.0, s[1], s[0] + s[1]]);
    assert_eq!(f.get(), [s[0] + 3.0, s[1], s[0] + s[1]]);
    assert_eq!(evaluations() - before, 1);

    // Reset: back to before initialisation, where the model does not run; initialised again,
    // the first outputs come from ExitInitializationMode alone.
    f.instance().reset().unwrap();
    let before = evaluations();
    let t0 = 0.0;
    match get_state {
        Func::GetFMUstate => {
            f.instance().setup_experiment(t0, None, None).unwrap();
            f.instance().enter_initialization_mode().unwrap();
        }
        _ => f
            .instance()
            .enter_initialization_mode_at(t0, None, None)
            .map(|_| ())
            .unwrap(),
    }
    f.instance().exit_initialization_mode().unwrap();
    assert_eq!(f.get(), [1.0, 2.0, 3.0]);
    assert_eq!(evaluations() - before, 1);
}

#[test]
fn fmi2_states_and_reset_lead_to_one_fresh_evaluation() {
    states_and_reset(&mut fmi2(), Func::GetFMUstate, Func::SerializeFMUstate);
}

#[test]
fn fmi3_states_and_reset_lead_to_one_fresh_evaluation() {
    states_and_reset(
        &mut fmi3(),
        Func::Fmi3(Fmi3Func::GetFMUState),
        Func::Fmi3(Fmi3Func::SerializeFMUState),
    );
}
