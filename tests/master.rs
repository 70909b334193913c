//! The co-simulation master through the library, on the real FMUs (field.fmu, flock.fmu,
//! auv.fmu exported into a temporary folder from the FMU binaries of `make fmus`):
//! the coupling orders against their closed-form outcome, thread counts giving the same bits,
//! and a failing component named in the failure.

mod common;

use std::path::Path;
use std::sync::Arc;

use common::export_fmus_as;
use shoal::export::FmiVersion;
use shoal::master::{
    self, ComponentSpec, Connection, Coupling, Experiment, InitialInputs, Observer, Options,
    Signal, Status, StopToken, System, VarRef,
};
use shoal::models::FmuPaths;
use shoal::scenario;
use shoal::ssp::SspError;

/// Exports field.fmu, flock.fmu and auv.fmu for `agents` agents into `dir`.
fn export_fmus(dir: &Path, agents: usize) -> FmuPaths {
    export_fmus_as(dir, agents, FmiVersion::Fmi2)
}

/// Keeps every row.
#[derive(Default)]
struct Rows {
    columns: Vec<String>,
    times: Vec<f64>,
    values: Vec<Vec<f64>>,
}

impl Observer for Rows {
    fn columns(&mut self, names: &[String]) {
        self.columns = names.to_vec();
    }
    fn sample(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        self.times.push(time);
        self.values.push(values.to_vec());
        Ok(())
    }
}

impl Rows {
    fn column(&self, name: &str) -> Vec<f64> {
        let i = self
            .columns
            .iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.columns));
        self.values.iter().map(|r| r[i]).collect()
    }
}

fn field(name: &str, fmu: &Path) -> ComponentSpec {
    ComponentSpec {
        name: name.into(),
        fmu: fmu.to_owned(),
        params: Vec::new(),
    }
}

/// Two quadratic fields (field.fmu's default: F = (x-1)^2 + 2(y-8)^2 + 0.5(z-5)^2, so
/// dF/dx = 2 (x - 1)), chained: the master drives a's x with x(t) = `ramp(t)`, and a's
/// dF/dx feeds b's x.
fn chain(fmus: &FmuPaths, ramp: impl Fn(f64) -> f64 + Send + Sync + 'static) -> System {
    System {
        components: vec![
            field("a", &fmus.get("field")),
            field("b", &fmus.get("field")),
        ],
        connections: vec![Connection {
            from: VarRef::new("a", "agent[1].grad[1]"),
            to: VarRef::new("b", "agent[1].x[1]"),
        }],
        experiment: Experiment {
            start: 0.0,
            stop: 2.0,
            step: 0.25,
        },
        record: vec![VarRef::new("b", "agent[1].grad[1]")],
        signals: vec![Signal {
            to: VarRef::new("a", "agent[1].x[1]"),
            at: Arc::new(ramp),
        }],
    }
}

#[test]
fn jacobi_and_gauss_seidel_follow_their_exchange_order() {
    let dir = tempfile::tempdir().unwrap();
    let fmus = export_fmus(dir.path(), 1);
    let g = |x: f64| 2.0 * (x - 1.0);
    for coupling in [
        Coupling::Jacobi,
        Coupling::GaussSeidel,
        Coupling::StepThenPropagate,
    ] {
        let mut rows = Rows::default();
        let opts = Options {
            coupling,
            initial: InitialInputs::Outputs,
            threads: 1,
            ..Options::default()
        };
        let out = master::run(&chain(&fmus, |t| t), &opts, &mut rows).unwrap();
        assert_eq!(out.status, Status::Completed, "{coupling:?}");
        assert_eq!(out.steps, 8);
        let (a, b) = (
            rows.column("a.agent[1].grad[1]"),
            rows.column("b.agent[1].grad[1]"),
        );
        let t = &rows.times;
        // The row at t_k+1 holds the outputs of the step from t_k, whose inputs were held over
        // it: a saw x = t_k. Jacobi hands b the a of the row before (t_k-1), Gauss-Seidel the a
        // of the same step (t_k). Step-then-propagate sets a's x to t_k+1 after the step and
        // reads a's gradient again (a feed-through output), then b's likewise: every row holds
        // the gradients of its own time, from the first row on.
        let first = match coupling {
            Coupling::StepThenPropagate => 0,
            _ => 2,
        };
        for k in first..t.len() {
            let (seen_a, seen_b) = match coupling {
                Coupling::Jacobi => (t[k - 1], g(t[k - 2])),
                Coupling::GaussSeidel => (t[k - 1], g(t[k - 1])),
                Coupling::StepThenPropagate => (t[k], g(t[k])),
            };
            assert_eq!(a[k], g(seen_a), "{coupling:?}: a at t = {}", t[k]);
            assert_eq!(b[k], g(seen_b), "{coupling:?}: b at t = {}", t[k]);
        }
    }
}

#[test]
fn step_then_propagate_refuses_an_algebraic_loop() {
    // a's dF/dx feeds b's x and b's feeds a's: x = g(g(x)) = 4 x - 6, a loop that set-and-read
    // passes never settle (they diverge); Jacobi and Gauss-Seidel step it with their lag.
    let dir = tempfile::tempdir().unwrap();
    let fmus = export_fmus(dir.path(), 1);
    let mut system = chain(&fmus, |t| t);
    system.signals.clear();
    system.connections.push(Connection {
        from: VarRef::new("b", "agent[1].grad[1]"),
        to: VarRef::new("a", "agent[1].x[1]"),
    });
    for coupling in [Coupling::Jacobi, Coupling::GaussSeidel] {
        let opts = Options {
            coupling,
            ..Options::default()
        };
        let out = master::run(&system, &opts, &mut Rows::default()).unwrap();
        assert_eq!(out.status, Status::Completed, "{coupling:?}");
    }
    let opts = Options {
        coupling: Coupling::StepThenPropagate,
        ..Options::default()
    };
    let mut rows = Rows::default();
    let out = master::run(&system, &opts, &mut rows).unwrap();
    let Status::Failed(f) = out.status else {
        panic!("an algebraic loop ran: {:?}", out.status)
    };
    // Found in initialisation (the gradients depend on x there too): nothing was stepped.
    assert_eq!((f.time, out.steps, rows.times.len()), (0.0, 0, 0), "{f}");
    assert_eq!(f.function, "the step-then-propagate update", "{f}");
    assert!(
        f.status.contains("3 passes") && f.status.contains("algebraic loop"),
        "{f}"
    );
    assert!(["a", "b"].contains(&f.instance.as_str()), "{f}");
}

/// Stops its run's token once `after` rows have come, from the observer's thread.
struct StopAfter {
    rows: Rows,
    after: usize,
    token: StopToken,
}

impl Observer for StopAfter {
    fn columns(&mut self, names: &[String]) {
        self.rows.columns(names);
    }
    fn sample(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        self.rows.sample(time, values)?;
        if self.rows.times.len() == self.after {
            self.token.stop();
        }
        Ok(())
    }
}

#[test]
fn an_embedding_application_stops_a_run_with_its_token_and_reads_what_ran() {
    // The master as a library, as an application embeds it: a system of two FMUs, run on the
    // calling thread or on worker threads, stopped by its token mid-run (from the observer,
    // then from another thread), with no signal handler and no process exit involved; the
    // rows up to the stop are the completed run's rows, bit for bit.
    let dir = tempfile::tempdir().unwrap();
    let fmus = export_fmus(dir.path(), 1);
    let system = chain(&fmus, |t| t);
    let mut whole = Rows::default();
    let done = master::run(&system, &Options::default(), &mut whole).unwrap();
    assert_eq!(done.status, Status::Completed);
    assert_eq!(whole.times.len(), 9, "the initial row and 8 steps");
    for threads in [1, 2] {
        let token = StopToken::new();
        let opts = Options {
            threads,
            stop: token.clone(),
            ..Options::default()
        };
        let mut obs = StopAfter {
            rows: Rows::default(),
            after: 4,
            token,
        };
        let out = master::run(&system, &opts, &mut obs).unwrap();
        assert_eq!(out.status, Status::Interrupted, "threads = {threads}");
        assert_eq!(out.steps, 3, "the initial row and 3 steps were observed");
        assert_eq!(obs.rows.times, whole.times[..4]);
        assert_eq!(obs.rows.values, whole.values[..4]);
        assert!(
            opts.stop.hung_calls().is_empty(),
            "no FMU call left in progress"
        );
    }
    // Stopped before the run starts (from another thread that got there first): no step.
    let token = StopToken::new();
    std::thread::scope(|s| {
        s.spawn(|| token.stop());
    });
    let opts = Options {
        stop: token,
        ..Options::default()
    };
    let mut rows = Rows::default();
    let out = master::run(&system, &opts, &mut rows).unwrap();
    assert_eq!(out.status, Status::Interrupted);
    assert_eq!(out.steps, 0);
}

/// A 3-agent scenario of the quadratic field, flock and Hippocampus vehicles.
const THREE_AGENTS: &str = r#"
name = "threads"
agents = 3
[experiment]
stop = 2.0
step = 0.1
coupling = "jacobi"
[field]
kind = "quadratic"
c_f = 4.0
[flock]
[vehicles]
model = "hippocampus"
[initial]
seed = 2
min = [0.0, 0.0, 0.0]
max = [20.0, 20.0, 10.0]
min_separation = 4.0
"#;

#[test]
fn thread_counts_give_the_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let fmus = export_fmus(&dir.path().join("fmu"), 3);
    let file = dir.path().join("s.toml");
    std::fs::write(&file, THREE_AGENTS).unwrap();
    let loaded = scenario::load(&file).unwrap();
    let system = loaded.system(&fmus).unwrap();
    // The scenario's coupling, and step-then-propagate, whose update runs on the lanes too.
    for coupling in [loaded.coupling(), Coupling::StepThenPropagate] {
        let run = |threads| {
            let mut rows = Rows::default();
            let opts = Options {
                coupling,
                initial: loaded.initial_inputs(),
                threads,
                ..Options::default()
            };
            let out = master::run(&system, &opts, &mut rows).unwrap();
            assert_eq!(
                out.status,
                Status::Completed,
                "{coupling:?}, {threads} threads"
            );
            rows
        };
        let one = run(1);
        assert_eq!(one.times.len(), 21);
        // The vehicles moved: the comparison is of a run that did something.
        let x = one.column("auv1.x[1]");
        assert_ne!(x[0], x[20]);
        for threads in [2, 3, 8] {
            let many = run(threads);
            assert_eq!(many.columns, one.columns);
            assert_eq!(many.times, one.times);
            for (k, (r1, rn)) in one.values.iter().zip(&many.values).enumerate() {
                let same = r1.iter().zip(rn).all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "{coupling:?}, {threads} threads: row {k} differs");
            }
        }
    }
}

#[test]
fn a_failing_component_is_named_with_its_function_time_and_log() {
    let dir = tempfile::tempdir().unwrap();
    let fmus = export_fmus(dir.path(), 1);
    // From t = 1 s on, a's x is NaN: fmi2SetReal refuses it, and the run stops there.
    let system = chain(&fmus, |t| if t < 1.0 { t } else { f64::NAN });
    for threads in [1, 2] {
        let mut rows = Rows::default();
        let opts = Options {
            threads,
            ..Options::default()
        };
        let out = master::run(&system, &opts, &mut rows).unwrap();
        let Status::Failed(f) = &out.status else {
            panic!("{threads} threads: {:?}", out.status)
        };
        assert_eq!(f.instance, "a");
        assert_eq!(f.function, "fmi2SetReal");
        assert_eq!(f.time, 1.0);
        assert!(
            f.log.iter().any(|l| l.contains("agent[1].x[1]")),
            "the log names the variable: {:?}",
            f.log
        );
        let text = f.to_string();
        assert!(
            text.starts_with("a failed in fmi2SetReal at t = 1 s"),
            "{text}"
        );
        // Every completed step was observed: the initial row and the steps to t = 1 s.
        assert_eq!(out.steps, 4);
        assert_eq!(rows.times, [0.0, 0.25, 0.5, 0.75, 1.0]);
    }
}

#[test]
fn a_bad_system_is_a_setup_error_naming_the_variable() {
    let dir = tempfile::tempdir().unwrap();
    let fmus = export_fmus(dir.path(), 1);
    let mut system = chain(&fmus, |t| t);
    system.connections[0].to = VarRef::new("b", "agent[1].grad[1]");
    let e = master::run(&system, &Options::default(), &mut Rows::default()).unwrap_err();
    assert!(e.to_string().contains("b.agent[1].grad[1]"), "{e}");
    assert!(e.to_string().contains("not a Real input"), "{e}");
}

/// The same system on FMI 3.0 exports, and with FMI 2.0 and FMI 3.0 FMUs mixed (each of the
/// three FMUs in the other standard), gives the FMI 2.0 run's columns and bits: the FMI 3.0
/// arrays carry the FMI 2.0 scalars in their order, to the same runtime.
#[test]
fn fmi3_and_mixed_fmi2_fmi3_systems_give_the_fmi2_bits() {
    let dir = tempfile::tempdir().unwrap();
    let v2 = export_fmus_as(&dir.path().join("fmi2"), 3, FmiVersion::Fmi2);
    let v3 = export_fmus_as(&dir.path().join("fmi3"), 3, FmiVersion::Fmi3);
    let file = dir.path().join("s.toml");
    std::fs::write(&file, THREE_AGENTS).unwrap();
    let loaded = scenario::load(&file).unwrap();
    let run = |fmus: &FmuPaths, threads| {
        let system = loaded.system(fmus).unwrap();
        let mut rows = Rows::default();
        let opts = Options {
            coupling: loaded.coupling(),
            initial: loaded.initial_inputs(),
            threads,
            ..Options::default()
        };
        let out = master::run(&system, &opts, &mut rows).unwrap();
        assert_eq!(out.status, Status::Completed);
        rows
    };
    let base = run(&v2, 1);
    let x = base.column("auv1.x[1]");
    assert_ne!(x[0], x[20]);
    let mixes = [
        (
            "all FMI 3.0",
            v3.get("field"),
            v3.get("flock"),
            v3.get("auv"),
        ),
        (
            "field FMI 3.0",
            v3.get("field"),
            v2.get("flock"),
            v2.get("auv"),
        ),
        (
            "flock FMI 3.0",
            v2.get("field"),
            v3.get("flock"),
            v2.get("auv"),
        ),
        (
            "vehicles FMI 3.0",
            v2.get("field"),
            v2.get("flock"),
            v3.get("auv"),
        ),
    ];
    for (what, field, flock, auv) in mixes {
        for threads in [1, 2] {
            let rows = run(
                &FmuPaths::default()
                    .with("field", field.clone())
                    .with("flock", flock.clone())
                    .with("auv", auv.clone()),
                threads,
            );
            assert_eq!(rows.columns, base.columns, "{what}");
            assert_eq!(rows.times, base.times, "{what}");
            for (k, (a, b)) in base.values.iter().zip(&rows.values).enumerate() {
                let same = a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "{what}, {threads} threads: row {k} differs");
            }
        }
    }
}

/// A master signal (what an embedding application may drive an input with) has no SSP 1.0
/// form: the SSD writer refuses the system, naming the input. No shipped scenario has one
/// (the helix is reference.fmu): tests/python/test_models.py writes each of them as SSP.
#[test]
fn a_system_driven_by_a_master_signal_is_refused_by_ssp() {
    let dir = tempfile::tempdir().unwrap();
    let fmus = export_fmus(dir.path(), 1);
    let system = chain(&fmus, |t| t);
    // The signal is refused before any FMU is opened.
    let open = |p: &Path| -> Result<Arc<shoal::master::fmu::FmuFile>, SspError> {
        panic!("{} opened", p.display())
    };
    let source = |p: &Path| p.display().to_string();
    let err = shoal::ssp::ssd_of("chain", &system, &open, &source).unwrap_err();
    assert!(
        matches!(&err, SspError::Signal { input } if input == "a.agent[1].x[1]"),
        "{err}"
    );
}
