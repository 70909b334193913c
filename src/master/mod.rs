//! The co-simulation master: loads FMI 2.0 CS FMUs with rust-fmi, connects outputs to inputs by
//! name and steps them with a fixed macro step, by Jacobi or Gauss-Seidel coupling.
//!
//! * **Stages.** Components step in the order they are listed; consecutive components of the
//!   same FMU file form one *stage* (the N vehicles). A stage's members are independent of each
//!   other within a step (each reads the bus as it was before the stage), so they may step on
//!   several threads; the results do not depend on the number of threads.
//! * **Threads in safe code only.** rust-fmi's instances hold the C component pointer and are
//!   therefore not `Send`. Instead of asserting otherwise, every instance is created, used and
//!   freed on one thread: a worker thread owns a fixed slice of each parallel stage and gets its
//!   inputs and returns its outputs through channels. (So rayon's work stealing, which moves
//!   tasks between threads, is not used.)
//! * **Jacobi**: all components step from t with inputs from the outputs at t, then all outputs
//!   are exchanged. Every worker gets its step first, so the workers (the vehicles) step while
//!   the calling thread steps its own components (field, flock). **Gauss-Seidel**: stage by
//!   stage, each stage reads the freshest outputs.
//! * **Initial inputs**: [`InitialInputs::Outputs`] exchanges outputs during initialisation
//!   (iterated once per stage, so feed-through chains settle, as OSP libcosim does);
//!   [`InitialInputs::Zero`] feeds 0.0 to every connected input in the first step, as fmpy's
//!   `simulate_ssp` does (and advances time by repeated addition, like fmpy).
//! * **Failure**: a component returning fmi2Error/fmi2Fatal (or fmi2Discard, which a fixed-step
//!   master cannot honour) stops the run; the [`Failure`] names the instance, the function, the
//!   time and the FMU's last log lines. The observer has been given every completed step.

pub mod fmu;
pub mod interrupt;
pub mod logs;

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Instant;

use fmu::{FmuFile, Kind, Unit, UnitPlan};
use model_description::Causality;

/// A parameter value as a scenario or the command line gives it.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Real(f64),
    Integer(i64),
    Boolean(bool),
    String(String),
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamValue::Real(x) => write!(f, "{x}"),
            ParamValue::Integer(i) => write!(f, "{i}"),
            ParamValue::Boolean(b) => write!(f, "{b}"),
            ParamValue::String(s) => write!(f, "{s:?}"),
        }
    }
}

/// One component: an FMU file, an instance name, parameter values (applied in this order).
#[derive(Debug, Clone)]
pub struct ComponentSpec {
    pub name: String,
    pub fmu: PathBuf,
    pub params: Vec<(String, ParamValue)>,
}

/// `component.variable`, split.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VarRef {
    pub component: String,
    pub variable: String,
}

impl VarRef {
    pub fn new(component: &str, variable: &str) -> Self {
        VarRef {
            component: component.into(),
            variable: variable.into(),
        }
    }
}

impl fmt::Display for VarRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}", self.component, self.variable)
    }
}

/// An output feeding an input.
#[derive(Debug, Clone, PartialEq)]
pub struct Connection {
    pub from: VarRef,
    pub to: VarRef,
}

/// Start, stop and macro step (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Experiment {
    pub start: f64,
    pub stop: f64,
    pub step: f64,
}

/// A system of FMUs.
#[derive(Debug, Clone)]
pub struct System {
    pub components: Vec<ComponentSpec>,
    pub connections: Vec<Connection>,
    pub experiment: Experiment,
    /// Outputs recorded besides the connected ones (e.g. `flock.lambda2`).
    pub record: Vec<VarRef>,
    /// Inputs the master drives with a function of time (held over each step, like any
    /// input), e.g. the helix reference of a single vehicle.
    pub signals: Vec<Signal>,
}

/// A function of time (s) that the master writes into an input before every step.
pub type SignalFn = std::sync::Arc<dyn Fn(f64) -> f64 + Send + Sync>;

/// A master-driven input: the master knows no particular signal, the layer that builds the
/// system (a scenario's helix reference, a test's ramp) supplies the function.
#[derive(Clone)]
pub struct Signal {
    /// The Real input it drives.
    pub to: VarRef,
    /// Its value at time t (s).
    pub at: SignalFn,
}

impl fmt::Debug for Signal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Signal -> {}", self.to)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Coupling {
    #[default]
    Jacobi,
    GaussSeidel,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InitialInputs {
    /// Connected inputs start at the outputs' initial values (exchanged during initialisation).
    #[default]
    Outputs,
    /// Connected inputs are 0.0 in the first step: fmpy's `simulate_ssp` convention.
    Zero,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Options {
    pub coupling: Coupling,
    pub initial: InitialInputs,
    /// Threads stepping the parallel stages (1: everything on the calling thread).
    pub threads: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            coupling: Coupling::Jacobi,
            initial: InitialInputs::Outputs,
            threads: 1,
        }
    }
}

/// A system that cannot be set up (bad file, name, type, value): nothing was run.
#[derive(Debug, Clone, PartialEq)]
pub struct SetupError(pub String);

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SetupError {}

/// A component call that failed during the run.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    pub instance: String,
    pub function: String,
    pub time: f64,
    pub status: String,
    pub log: Vec<String>,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} failed in {} at t = {} s ({})",
            self.instance, self.function, self.time, self.status
        )?;
        if self.log.is_empty() {
            write!(f, "; the FMU logged nothing")
        } else {
            write!(f, "; its last log lines:")?;
            for l in &self.log {
                write!(f, "\n    {l}")?;
            }
            Ok(())
        }
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    Completed,
    Failed(Failure),
    /// Stopped by Ctrl-C (or [`interrupt::request_stop`]).
    Interrupted,
    /// The observer could not take a sample (e.g. the disk is full).
    ObserverFailed(String),
    /// A second Ctrl-C gave up waiting for an FMU call that did not return (the reason).
    GaveUp(String),
}

impl Status {
    pub fn word(&self) -> &'static str {
        match self {
            Status::Completed => "completed",
            Status::Failed(_) => "failed",
            Status::Interrupted => "interrupted",
            Status::ObserverFailed(_) => "failed",
            Status::GaveUp(_) => "interrupted",
        }
    }
}

/// The end of a run.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub status: Status,
    /// Time of the last completed communication point.
    pub time: f64,
    pub steps: u64,
    pub wall_s: f64,
    /// Part of `wall_s` spent loading, instantiating and initialising the FMUs.
    pub setup_s: f64,
}

/// Receives the recorded values (column order of [`Observer::columns`]).
pub trait Observer {
    fn columns(&mut self, names: &[String]);
    /// One row: the time and the values at that time.
    fn sample(&mut self, time: f64, values: &[f64]) -> std::io::Result<()>;
    /// Called after every macro step (for a progress bar).
    fn progress(&mut self, _time: f64, _wall_s: f64) {}
}

/// The plan: which unit exchanges which bus slots.
struct Plan {
    units: Vec<UnitPlan>,
    /// Bus slot of each unit's inputs / outputs, in the unit's order.
    in_slots: Vec<Vec<usize>>,
    out_slots: Vec<Vec<usize>>,
    columns: Vec<String>,
    /// Ranges of unit indices forming the stages.
    stages: Vec<std::ops::Range<usize>>,
    /// Bus slots the master writes itself.
    signals: Vec<(usize, SignalFn)>,
}

fn plan(system: &System, files: &[FmuFile], file_of: &[usize]) -> Result<Plan, SetupError> {
    let index: HashMap<&str, usize> = system
        .components
        .iter()
        .enumerate()
        .map(|(i, c)| (c.name.as_str(), i))
        .collect();
    let comp = |r: &VarRef| -> Result<usize, SetupError> {
        index.get(r.component.as_str()).copied().ok_or_else(|| {
            SetupError(format!(
                "{r}: no component named {:?} (components: {})",
                r.component,
                system
                    .components
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })
    };
    // Outputs on the bus: connected ones and recorded ones, in component order, then
    // model-description order.
    let mut outputs: Vec<BTreeMap<usize, (String, Kind)>> =
        vec![BTreeMap::new(); system.components.len()];
    let mut want_output = |r: &VarRef, why: &str| -> Result<(), SetupError> {
        let c = comp(r)?;
        let f = &files[file_of[c]];
        let v = f.variable(&r.component, &r.variable)?;
        if v.causality != Some(Causality::Output) {
            return Err(SetupError(format!(
                "{r} ({why}): is not an output (causality {:?})",
                v.causality
            )));
        }
        let kind = fmu::kind_of(v);
        let ok = match why {
            "connection source" => kind == Kind::Real,
            _ => matches!(kind, Kind::Real | Kind::Integer | Kind::Enumeration),
        };
        if !ok {
            return Err(SetupError(format!(
                "{r} ({why}): type {kind:?} is not supported (connections are Real; records Real or Integer)"
            )));
        }
        let i = f.index_of(&r.variable).expect("variable looked up above");
        outputs[c].insert(i, (r.variable.clone(), kind));
        Ok(())
    };
    for c in &system.connections {
        want_output(&c.from, "connection source")?;
    }
    for r in &system.record {
        want_output(r, "recorded")?;
    }
    let mut slot_of: HashMap<VarRef, usize> = HashMap::new();
    let mut columns = Vec::new();
    let mut units = Vec::new();
    let mut out_slots = Vec::new();
    for (c, spec) in system.components.iter().enumerate() {
        let f = &files[file_of[c]];
        let (mut out_real, mut out_int, mut slots_r, mut slots_i) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (name, kind) in outputs[c].values() {
            let vr = f.variable(&spec.name, name)?.value_reference;
            let slot = columns.len();
            columns.push(format!("{}.{name}", spec.name));
            slot_of.insert(VarRef::new(&spec.name, name), slot);
            if *kind == Kind::Real {
                out_real.push(vr);
                slots_r.push(slot);
            } else {
                out_int.push(vr);
                slots_i.push(slot);
            }
        }
        slots_r.extend(slots_i);
        out_slots.push(slots_r);
        let params = spec
            .params
            .iter()
            .map(|(n, v)| f.compile(&spec.name, n, v))
            .collect::<Result<Vec<_>, _>>()?;
        units.push(UnitPlan {
            name: spec.name.clone(),
            file: file_of[c],
            params,
            in_vrs: Vec::new(),
            out_real,
            out_int,
        });
    }
    let mut in_slots = vec![Vec::new(); units.len()];
    let mut fed: HashSet<VarRef> = HashSet::new();
    let mut signal_slots = Vec::new();
    for sig in &system.signals {
        let c = comp(&sig.to)?;
        let f = &files[file_of[c]];
        let v = f.variable(&sig.to.component, &sig.to.variable)?;
        if v.causality != Some(Causality::Input) || fmu::kind_of(v) != Kind::Real {
            return Err(SetupError(format!(
                "signal -> {}: not a Real input",
                sig.to
            )));
        }
        if !fed.insert(sig.to.clone()) {
            return Err(SetupError(format!("signal -> {}: driven twice", sig.to)));
        }
        let slot = columns.len();
        columns.push(sig.to.to_string());
        signal_slots.push((slot, sig.at.clone()));
        units[c].in_vrs.push(v.value_reference);
        in_slots[c].push(slot);
    }
    for conn in &system.connections {
        let c = comp(&conn.to)?;
        let f = &files[file_of[c]];
        let v = f.variable(&conn.to.component, &conn.to.variable)?;
        if v.causality != Some(Causality::Input) || fmu::kind_of(v) != Kind::Real {
            return Err(SetupError(format!(
                "connection {} -> {}: the target is not a Real input",
                conn.from, conn.to
            )));
        }
        if !fed.insert(conn.to.clone()) {
            return Err(SetupError(format!(
                "connection {} -> {}: {} is already connected",
                conn.from, conn.to, conn.to
            )));
        }
        units[c].in_vrs.push(v.value_reference);
        in_slots[c].push(slot_of[&conn.from]);
    }
    // Which component owns each bus slot, to keep connected components out of one stage: in
    // Gauss-Seidel a component must see the outputs of those before it.
    // Signal slots keep owner 0: no component produces them, so they never split a stage
    // (a signal feeding component 0 itself is harmless: stages start at it).
    let mut owner = vec![usize::MAX; columns.len()];
    for (c, slots) in out_slots.iter().enumerate() {
        for &s in slots {
            owner[s] = c;
        }
    }
    let mut stages: Vec<std::ops::Range<usize>> = Vec::new();
    for c in 0..units.len() {
        match stages.last_mut() {
            Some(s)
                if file_of[s.start] == file_of[c]
                    && !in_slots[c]
                        .iter()
                        .any(|&x| owner[x] != usize::MAX && s.contains(&owner[x])) =>
            {
                s.end = c + 1
            }
            _ => stages.push(c..c + 1),
        }
    }
    Ok(Plan {
        units,
        in_slots,
        out_slots,
        columns,
        stages,
        signals: signal_slots,
    })
}

/// Opens the FMU files of a system (each distinct path once); also used by `shoal ssp`.
fn open_files(system: &System) -> Result<(Vec<FmuFile>, Vec<usize>), SetupError> {
    let mut seen: HashMap<PathBuf, usize> = HashMap::new();
    let mut files = Vec::new();
    let mut file_of = Vec::new();
    let mut names = HashSet::new();
    // Names first: a clash is reported before any file is opened.
    for c in &system.components {
        if c.name.is_empty() || c.name.contains('.') {
            return Err(SetupError(format!(
                "component name {:?}: must be non-empty and contain no '.'",
                c.name
            )));
        }
        if !names.insert(c.name.as_str()) {
            return Err(SetupError(format!(
                "component name {:?} is used twice",
                c.name
            )));
        }
    }
    for c in &system.components {
        let i = match seen.get(&c.fmu) {
            Some(&i) => i,
            None => {
                files.push(FmuFile::open(&c.fmu)?);
                seen.insert(c.fmu.clone(), files.len() - 1);
                files.len() - 1
            }
        };
        file_of.push(i);
    }
    Ok((files, file_of))
}

/// An operation on the units of one stage held by one lane.
#[derive(Debug, Clone, Copy)]
enum Op {
    /// Instantiate, set up, set parameters, enter initialisation (all stages at once).
    Start,
    /// Read outputs only.
    Get,
    /// Set inputs, read outputs (initialisation exchange).
    SetGet,
    ExitInit,
    Step(f64, f64),
    Terminate,
}

/// The units one thread owns, grouped by stage.
struct Lane<'a> {
    files: &'a [FmuFile],
    plans: Vec<UnitPlan>,
    /// Stage -> range into `units`/`plans`.
    stage_units: HashMap<usize, std::ops::Range<usize>>,
    units: Vec<Unit>,
    start: f64,
    stop: Option<f64>,
}

impl Lane<'_> {
    fn run(
        &mut self,
        op: Op,
        stage: usize,
        inputs: &[f64],
        out: &mut Vec<f64>,
    ) -> Result<(), Failure> {
        out.clear();
        if let Op::Start = op {
            for p in &self.plans {
                self.units
                    .push(Unit::start(p, &self.files[p.file], self.start, self.stop)?);
            }
            return Ok(());
        }
        let range = match op {
            Op::Terminate => 0..self.units.len(),
            _ => self.stage_units.get(&stage).cloned().unwrap_or(0..0),
        };
        let mut at = 0;
        for i in range {
            let unit = &mut self.units[i];
            let n_in = self.plans[i].n_in();
            match op {
                Op::Start => unreachable!("handled above"),
                Op::Get => unit.get_outputs(out)?,
                Op::SetGet => {
                    unit.set_inputs(&inputs[at..at + n_in])?;
                    unit.get_outputs(out)?;
                }
                Op::ExitInit => unit.exit_init()?,
                Op::Step(t, h) => {
                    unit.set_inputs(&inputs[at..at + n_in])?;
                    unit.do_step(t, h)?;
                    unit.get_outputs(out)?;
                }
                Op::Terminate => unit.terminate()?,
            }
            at += n_in;
        }
        Ok(())
    }
}

struct Cmd {
    op: Op,
    stage: usize,
    inputs: Vec<f64>,
    out: Vec<f64>,
}

type Reply = Result<(Vec<f64>, Vec<f64>), Failure>;

/// A lane on another thread.
struct Worker {
    tx: mpsc::Sender<Cmd>,
    rx: mpsc::Receiver<Reply>,
    name: String,
    /// Input and output buffers between commands (one pair per command in flight).
    bufs: Vec<(Vec<f64>, Vec<f64>)>,
}

/// Where a stage's units live: for each lane (0 = the calling thread, 1.. = workers), the
/// unit indices it owns, with their bus slots flattened.
struct Route {
    lanes: Vec<(usize, Vec<usize>, Vec<usize>)>,
}

/// Runs the system to its stop time (or failure, or Ctrl-C), feeding the observer.
pub fn run(
    system: &System,
    opts: &Options,
    observer: &mut dyn Observer,
) -> Result<Outcome, SetupError> {
    let e = system.experiment;
    if !(e.step > 0.0 && e.step.is_finite() && e.start.is_finite() && e.stop > e.start) {
        return Err(SetupError(format!(
            "experiment start = {}, stop = {}, step = {}: need step > 0 and stop > start",
            e.start, e.stop, e.step
        )));
    }
    if opts.threads == 0 {
        return Err(SetupError("threads = 0: need at least 1".into()));
    }
    let (files, file_of) = open_files(system)?;
    let plan = plan(system, &files, &file_of)?;
    // A stop asked for before this point (Ctrl-C while the FMUs were being opened) stands:
    // the loop below sees it before the first step.
    observer.columns(&plan.columns);
    let wall = Instant::now();

    // Distribute each multi-member stage over the workers in contiguous slices.
    let widest = plan.stages.iter().map(|s| s.len()).max().unwrap_or(1);
    // No stage to share out: everything stays on the calling thread.
    let n_workers = if opts.threads > 1 && widest > 1 {
        widest.min(opts.threads)
    } else {
        0
    };
    let mut lane_units: Vec<Vec<usize>> = vec![Vec::new(); n_workers + 1];
    let mut routes = Vec::new();
    for s in &plan.stages {
        let mut route = Route { lanes: Vec::new() };
        if n_workers > 0 && s.len() > 1 {
            let k = n_workers.min(s.len());
            for w in 0..k {
                let lo = s.start + s.len() * w / k;
                let hi = s.start + s.len() * (w + 1) / k;
                let ids: Vec<usize> = (lo..hi).collect();
                lane_units[w + 1].extend(&ids);
                route.lanes.push((
                    w + 1,
                    ids.iter().flat_map(|&u| plan.in_slots[u].clone()).collect(),
                    ids.iter()
                        .flat_map(|&u| plan.out_slots[u].clone())
                        .collect(),
                ));
            }
        } else {
            let ids: Vec<usize> = s.clone().collect();
            lane_units[0].extend(&ids);
            route.lanes.push((
                0,
                ids.iter().flat_map(|&u| plan.in_slots[u].clone()).collect(),
                ids.iter()
                    .flat_map(|&u| plan.out_slots[u].clone())
                    .collect(),
            ));
        }
        routes.push(route);
    }
    let make_lane = |ids: &[usize]| {
        let mut stage_units = HashMap::new();
        for (si, s) in plan.stages.iter().enumerate() {
            let local: Vec<usize> = ids
                .iter()
                .enumerate()
                .filter(|(_, u)| s.contains(u))
                .map(|(i, _)| i)
                .collect();
            if let (Some(&a), Some(&b)) = (local.first(), local.last()) {
                stage_units.insert(si, a..b + 1);
            }
        }
        Lane {
            files: &files,
            plans: ids.iter().map(|&u| plan.units[u].clone()).collect(),
            stage_units,
            units: Vec::new(),
            start: e.start,
            stop: match opts.initial {
                // fmpy does not pass a stop time to fmi2SetupExperiment.
                InitialInputs::Zero => None,
                InitialInputs::Outputs => Some(e.stop),
            },
        }
    };

    let outcome = std::thread::scope(|scope| {
        let mut workers = Vec::new();
        for (w, ids) in lane_units.iter().enumerate().skip(1) {
            let (tx, rx_cmd) = mpsc::channel::<Cmd>();
            let (tx_reply, rx) = mpsc::channel::<Reply>();
            let name = format!("shoal-lane-{w}");
            let make_lane = &make_lane;
            let spawned =
                std::thread::Builder::new()
                    .name(name.clone())
                    .spawn_scoped(scope, move || {
                        // Built here: the instances are created on, and never leave, this thread.
                        let mut lane = make_lane(ids);
                        for mut cmd in rx_cmd {
                            let r = lane.run(cmd.op, cmd.stage, &cmd.inputs, &mut cmd.out);
                            let last = matches!(cmd.op, Op::Terminate) || r.is_err();
                            if tx_reply.send(r.map(|()| (cmd.inputs, cmd.out))).is_err() || last {
                                break;
                            }
                        }
                        // Instances are freed here, on the thread that created them.
                    });
            if let Err(err) = spawned {
                return Err(SetupError(format!("cannot start a worker thread: {err}")));
            }
            workers.push(Worker {
                tx,
                rx,
                name,
                bufs: Vec::new(),
            });
        }
        let mut main_lane = make_lane(&lane_units[0]);
        let mut exec = Exec {
            routes: &routes,
            workers,
            main: &mut main_lane,
            bus: vec![0.0; plan.columns.len()],
            pending: Vec::new(),
            scratch_in: Vec::new(),
            scratch_out: Vec::new(),
        };
        Ok(exec.simulate(&plan, e, opts, observer, wall))
    })?;
    Ok(outcome)
}

struct Exec<'r, 'l, 'f> {
    routes: &'r [Route],
    workers: Vec<Worker>,
    main: &'l mut Lane<'f>,
    bus: Vec<f64>,
    /// Jacobi: outputs (slot, value) waiting for the end of the step.
    pending: Vec<(usize, f64)>,
    scratch_in: Vec<f64>,
    scratch_out: Vec<f64>,
}

impl Exec<'_, '_, '_> {
    /// Runs `op` on every lane of `stage`; outputs go to the bus now (`defer` = false) or to
    /// `pending`.
    fn stage(&mut self, op: Op, stage: usize, defer: bool) -> Result<(), Failure> {
        self.send(op, stage)?;
        self.collect(op, stage, defer, true)
    }

    /// Hands `stage`'s worker lanes their inputs from the bus: they run `op` from now on.
    fn send(&mut self, op: Op, stage: usize) -> Result<(), Failure> {
        for (lane, ins, _) in &self.routes[stage].lanes {
            if *lane == 0 {
                continue;
            }
            let w = &mut self.workers[lane - 1];
            let (mut inputs, out) = w.bufs.pop().unwrap_or_default();
            inputs.clear();
            inputs.extend(ins.iter().map(|&s| self.bus[s]));
            if w.tx
                .send(Cmd {
                    op,
                    stage,
                    inputs,
                    out,
                })
                .is_err()
            {
                return Err(lost(&w.name));
            }
        }
        Ok(())
    }

    /// Runs `stage`'s own lane on the calling thread (unless `own` is false) and takes the
    /// workers' replies, after [`send`](Self::send); outputs go to the bus now (`defer` = false)
    /// or to `pending`.
    fn collect(&mut self, op: Op, stage: usize, defer: bool, own: bool) -> Result<(), Failure> {
        let routes = self.routes;
        let route = &routes[stage];
        let mut first_err = None;
        for (lane, ins, outs) in &route.lanes {
            if *lane == 0 && !own {
                continue;
            }
            let out = if *lane == 0 {
                self.scratch_in.clear();
                self.scratch_in.extend(ins.iter().map(|&s| self.bus[s]));
                let r = self
                    .main
                    .run(op, stage, &self.scratch_in, &mut self.scratch_out);
                if let Err(f) = r {
                    first_err.get_or_insert(f);
                    continue;
                }
                &self.scratch_out
            } else {
                let w = &mut self.workers[lane - 1];
                match w.rx.recv() {
                    Ok(Ok(bufs)) => {
                        w.bufs.push(bufs);
                    }
                    Ok(Err(f)) => {
                        first_err.get_or_insert(f);
                        continue;
                    }
                    Err(_) => {
                        first_err.get_or_insert(lost(&w.name));
                        continue;
                    }
                }
                &w.bufs.last().expect("just stored").1
            };
            if matches!(op, Op::Get | Op::SetGet | Op::Step(..)) {
                if defer {
                    self.pending
                        .extend(outs.iter().copied().zip(out.iter().copied()));
                } else {
                    for (&s, &v) in outs.iter().zip(out) {
                        self.bus[s] = v;
                    }
                }
            }
        }
        match first_err {
            Some(f) => Err(f),
            None => Ok(()),
        }
    }

    fn all(&mut self, op: Op) -> Result<(), Failure> {
        for s in 0..self.routes.len() {
            self.stage(op, s, false)?;
        }
        Ok(())
    }

    fn start(&mut self) -> Result<(), Failure> {
        // Start is per lane, not per stage: run it once on every lane.
        for w in &mut self.workers {
            if w.tx
                .send(Cmd {
                    op: Op::Start,
                    stage: 0,
                    inputs: Vec::new(),
                    out: Vec::new(),
                })
                .is_err()
            {
                return Err(lost(&w.name));
            }
        }
        let mut first = self
            .main
            .run(Op::Start, 0, &[], &mut self.scratch_out)
            .err();
        for w in &mut self.workers {
            match w.rx.recv() {
                Ok(Ok(_)) => {}
                Ok(Err(f)) => {
                    first.get_or_insert(f);
                }
                Err(_) => {
                    first.get_or_insert(lost(&w.name));
                }
            }
        }
        first.map_or(Ok(()), Err)
    }

    fn simulate(
        &mut self,
        plan: &Plan,
        e: Experiment,
        opts: &Options,
        observer: &mut dyn Observer,
        wall: Instant,
    ) -> Outcome {
        let mut steps = 0u64;
        let mut time = e.start;
        let mut setup_s = f64::NAN;
        let status = (|| -> Status {
            if let Err(f) = self.start() {
                return Status::Failed(f);
            }
            self.drive(plan, time);
            if let Err(f) = self.all(Op::Get) {
                return Status::Failed(f);
            }
            if opts.initial == InitialInputs::Outputs {
                // One pass per stage: a feed-through chain through every stage settles.
                for _ in 0..plan.stages.len() {
                    if let Err(f) = self.all(Op::SetGet) {
                        return Status::Failed(f);
                    }
                }
            }
            if let Err(f) = self.all(Op::ExitInit) {
                return Status::Failed(f);
            }
            // Outputs may change when initialisation ends (parameters are final then).
            if let Err(f) = self.all(Op::Get) {
                return Status::Failed(f);
            }
            setup_s = wall.elapsed().as_secs_f64();
            if let Err(err) = observer.sample(time, &self.bus) {
                return Status::ObserverFailed(err.to_string());
            }
            if opts.initial == InitialInputs::Zero {
                self.bus.iter_mut().for_each(|v| *v = 0.0);
            }
            // (Signals are functions of time, not connections: driven in every mode.)
            let n = ((e.stop - e.start) / e.step - 1e-9).ceil().max(0.0) as u64;
            loop {
                let h = e.step;
                let t = time;
                let more = match opts.initial {
                    // fmpy: `while time < stop_time: ...; time += step_size`
                    InitialInputs::Zero => t < e.stop,
                    InitialInputs::Outputs => steps < n,
                };
                if !more {
                    return Status::Completed;
                }
                if interrupt::stop_requested() {
                    return Status::Interrupted;
                }
                let h = if opts.initial == InitialInputs::Outputs && steps + 1 == n {
                    // The last step ends exactly at stop.
                    e.stop - t
                } else {
                    h
                };
                self.drive(plan, t);
                self.pending.clear();
                let step = Op::Step(t, h);
                let stepped = match opts.coupling {
                    // Every stage reads the bus as it was at t: the workers' stages (the
                    // vehicles) run while this thread steps its own (field, flock).
                    Coupling::Jacobi => (0..self.routes.len())
                        .try_for_each(|s| self.send(step, s))
                        .and_then(|()| {
                            // After a failure the calling thread steps nothing more, but every
                            // worker's reply is still taken, so that none is left in a channel
                            // for a later command to take.
                            let mut first = None;
                            for s in 0..self.routes.len() {
                                let own = first.is_none();
                                if let Err(f) = self.collect(step, s, true, own) {
                                    first.get_or_insert(f);
                                }
                            }
                            first.map_or(Ok(()), Err)
                        }),
                    Coupling::GaussSeidel => {
                        (0..self.routes.len()).try_for_each(|s| self.stage(step, s, false))
                    }
                };
                if let Err(f) = stepped {
                    return Status::Failed(f);
                }
                for &(s, v) in &self.pending {
                    self.bus[s] = v;
                }
                steps += 1;
                time = match opts.initial {
                    InitialInputs::Zero => t + h,
                    InitialInputs::Outputs => e.start + steps as f64 * e.step,
                };
                if steps == n && opts.initial == InitialInputs::Outputs {
                    time = e.stop;
                }
                // The row shows the signals at its own time (the next step starts from them).
                self.drive(plan, time);
                if let Err(err) = observer.sample(time, &self.bus) {
                    return Status::ObserverFailed(err.to_string());
                }
                observer.progress(time, wall.elapsed().as_secs_f64());
            }
        })();
        // Terminate whatever was started, also after a failure (the failed instance may refuse;
        // that second failure is not what the user needs to see).
        let ended = self.finish();
        let status = match (status, ended) {
            (Status::Completed, Err(f)) => Status::Failed(f),
            (s, _) => s,
        };
        Outcome {
            status,
            time,
            steps,
            wall_s: wall.elapsed().as_secs_f64(),
            setup_s,
        }
    }

    /// Writes the master-driven inputs for time t.
    fn drive(&mut self, plan: &Plan, t: f64) {
        for (slot, at) in &plan.signals {
            self.bus[*slot] = at(t);
        }
    }

    fn finish(&mut self) -> Result<(), Failure> {
        let mut first = None;
        for w in &mut self.workers {
            let _ = w.tx.send(Cmd {
                op: Op::Terminate,
                stage: 0,
                inputs: Vec::new(),
                out: Vec::new(),
            });
        }
        if let Err(f) = self.main.run(Op::Terminate, 0, &[], &mut self.scratch_out) {
            first.get_or_insert(f);
        }
        for w in &mut self.workers {
            if let Ok(Err(f)) = w.rx.recv() {
                first.get_or_insert(f);
            }
        }
        // Dropping the senders ends the worker loops (those that stopped on an error already).
        self.workers.clear();
        first.map_or(Ok(()), Err)
    }
}

fn lost(worker: &str) -> Failure {
    Failure {
        instance: worker.to_owned(),
        function: "worker thread".into(),
        time: f64::NAN,
        status: "the thread stopped (panicked)".into(),
        log: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failure_report_quotes_the_log() {
        let f = Failure {
            instance: "auv03".into(),
            function: "fmi2DoStep".into(),
            time: 1.5,
            status: "fmi2Error".into(),
            log: vec!["[ERROR] diverged".into()],
        };
        let s = f.to_string();
        assert!(s.starts_with("auv03 failed in fmi2DoStep at t = 1.5 s (fmi2Error)"));
        assert!(s.ends_with("\n    [ERROR] diverged"));
    }

    #[test]
    fn bad_experiments_and_missing_files_are_setup_errors() {
        struct Null;
        impl Observer for Null {
            fn columns(&mut self, _: &[String]) {}
            fn sample(&mut self, _: f64, _: &[f64]) -> std::io::Result<()> {
                Ok(())
            }
        }
        let mut sys = System {
            components: vec![ComponentSpec {
                name: "a".into(),
                fmu: "/nonexistent/a.fmu".into(),
                params: vec![],
            }],
            connections: vec![],
            experiment: Experiment {
                start: 0.0,
                stop: 1.0,
                step: 0.0,
            },
            record: vec![],
            signals: vec![],
        };
        let e = run(&sys, &Options::default(), &mut Null).unwrap_err();
        assert!(e.0.contains("step = 0"), "{e}");
        sys.experiment.step = 0.1;
        let e = run(&sys, &Options::default(), &mut Null).unwrap_err();
        assert!(e.0.contains("/nonexistent/a.fmu"), "{e}");
        sys.components.push(sys.components[0].clone());
        let e = run(&sys, &Options::default(), &mut Null).unwrap_err();
        assert!(e.0.contains("used twice"), "{e}");
    }
}
