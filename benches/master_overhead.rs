//! The master's overhead per FMU-step: K unconnected (or each fed by one connection) instances
//! of field.fmu with one query point, stepped for two lengths; the difference of the two runs,
//! divided by the extra FMU-steps, leaves out loading and instantiation, as
//! benches/master_overhead.py does for the cross-tool comparison.
//!
//!     make fmus && cargo bench -p shoal --bench master_overhead
//!
//! field.fmu's own step (one quadratic evaluation) is part of what is measured: a few tens of
//! nanoseconds next to the exchange through the bus and the FMI calls. Each case runs on the
//! FMI 2.0 and on the FMI 3.0 export of the same binary (`fmi2/...`, `fmi3/...`), side by side.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use shoal::export::{ExportOptions, FmiVersion, export};
use shoal::master::{
    self, ComponentSpec, Connection, Experiment, Observer, Options, Status, System, VarRef,
};

/// Instances of field.fmu in the system.
const K: usize = 200;
/// The two lengths (communication steps).
const N1: u64 = 20;
const N2: u64 = 220;

struct Null;

impl Observer for Null {
    fn columns(&mut self, _: &[String]) {}
    fn sample(&mut self, _: f64, _: &[f64]) -> std::io::Result<()> {
        Ok(())
    }
}

fn binaries() -> PathBuf {
    std::env::var_os("SHOAL_FMU_BINARIES")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target/fmu/release"))
}

fn system(fmu: &Path, steps: u64, connected: bool) -> System {
    let spec = |name: String| ComponentSpec {
        name,
        fmu: fmu.to_owned(),
        params: Vec::new(),
    };
    let w = K.to_string().len();
    let names: Vec<String> = (1..=K).map(|i| format!("c{i:0w$}")).collect();
    let mut components: Vec<ComponentSpec> = Vec::new();
    let mut connections = Vec::new();
    if connected {
        components.push(spec("src".into()));
        for n in &names {
            connections.push(Connection {
                from: VarRef::new("src", "agent[1].F"),
                to: VarRef::new(n, "agent[1].x[1]"),
            });
        }
    }
    components.extend(names.into_iter().map(spec));
    System {
        components,
        connections,
        experiment: Experiment {
            start: 0.0,
            stop: steps as f64 * 0.001,
            step: 0.001,
        },
        record: Vec::new(),
        signals: Vec::new(),
    }
}

/// Seconds of one run.
fn run(system: &System) -> f64 {
    let t = Instant::now();
    let out = master::run(system, &Options::default(), &mut Null).expect("set up");
    assert_eq!(out.status, Status::Completed);
    t.elapsed().as_secs_f64()
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temporary folder");
    let mut g = c.benchmark_group("master_overhead");
    g.sample_size(10);
    for (fmi, tag) in [(FmiVersion::Fmi2, "fmi2"), (FmiVersion::Fmi3, "fmi3")] {
        let out = dir.path().join(tag);
        export(&ExportOptions {
            models: None,
            out: out.clone(),
            agents: 1,
            field_kind: None,
            sources: 1,
            dim: 3,
            starts: Default::default(),
            binaries: Some(binaries()),
            controller: None,
            fmi,
        })
        .expect("export field.fmu (build the FMU binaries first: make fmus)");
        let fmu = out.join("field.fmu");
        for connected in [false, true] {
            let (short, long) = (system(&fmu, N1, connected), system(&fmu, N2, connected));
            let fmu_steps = (K + usize::from(connected)) as u64 * (N2 - N1);
            // One "element" is one FMU-step: criterion's time per element is the overhead.
            g.throughput(Throughput::Elements(fmu_steps));
            let name = if connected {
                format!("{tag}/fmu_step_connected")
            } else {
                format!("{tag}/fmu_step")
            };
            g.bench_function(name, |b| {
                b.iter_custom(|iters| {
                    let mut total = 0.0;
                    for _ in 0..iters {
                        total += (run(&long) - run(&short)).max(0.0);
                    }
                    Duration::from_secs_f64(total)
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
