//! The threaded executor: lanes of units (one per thread, each instance created, used and freed
//! on its own thread), the commands they take, and the stepping loop for Jacobi, Gauss-Seidel
//! and step-then-propagate coupling.

use std::collections::HashMap;
use std::sync::mpsc;
use std::time::Instant;

use super::fmu::{FmuFile, Unit, UnitPlan};
use super::plan::{Plan, open_files, plan};
use super::{
    Coupling, Experiment, Failure, InitialInputs, Observer, Options, Outcome, SetupError, Status,
    System,
};
use crate::stop::StopToken;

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
    token: &'a StopToken,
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
                self.units.push(Unit::start(
                    p,
                    &self.files[p.file],
                    self.start,
                    self.stop,
                    self.token,
                )?);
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
            token: &opts.stop,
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

/// How the communication points advance.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Clock {
    /// shoal's (and libcosim's, in nanoseconds): t_k = start + k h, the last step ending exactly
    /// at stop.
    Grid,
    /// fmpy's (`--initial-inputs zero`): `while time < stop: step(time, h); time += h`.
    Added,
    /// OMSimulator's (step-then-propagate; SystemWC::doStep): t_k+1 = min(t_k + h, stop), each
    /// step t_k+1 - t_k (which differs from h in its last bits), while t_k < stop. Its rounding
    /// moves the vehicles of the 3D scenario by 2e-8 m in 20 s against the grid's: reproducing
    /// OMSimulator's run bit for bit needs its clock too.
    AddedClipped,
}

impl Clock {
    fn of(opts: &Options) -> Clock {
        match (opts.initial, opts.coupling) {
            (InitialInputs::Zero, _) => Clock::Added,
            (InitialInputs::Outputs, Coupling::StepThenPropagate) => Clock::AddedClipped,
            (InitialInputs::Outputs, _) => Clock::Grid,
        }
    }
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
            let propagating = opts.coupling == Coupling::StepThenPropagate;
            if opts.initial == InitialInputs::Outputs {
                if propagating {
                    // OMSimulator's initialisation update: every feed-through chain settles.
                    if let Err(f) = self.propagate(plan, time) {
                        return Status::Failed(f);
                    }
                } else {
                    // One pass per stage: a feed-through chain through every stage settles.
                    for _ in 0..plan.stages.len() {
                        if let Err(f) = self.all(Op::SetGet) {
                            return Status::Failed(f);
                        }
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
            // OMSimulator updates the inputs once more before its first step
            // (SystemWC::stepUntil), from the outputs initialisation ended with.
            if propagating && let Err(f) = self.propagate(plan, time) {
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
            let clock = Clock::of(opts);
            loop {
                let t = time;
                let more = match clock {
                    Clock::Grid => steps < n,
                    Clock::Added | Clock::AddedClipped => t < e.stop,
                };
                if !more {
                    return Status::Completed;
                }
                if opts.stop.is_stopped() {
                    return Status::Interrupted;
                }
                let h = match clock {
                    // The last step ends exactly at stop.
                    Clock::Grid if steps + 1 == n => e.stop - t,
                    Clock::Grid | Clock::Added => e.step,
                    Clock::AddedClipped => (t + e.step).min(e.stop) - t,
                };
                self.drive(plan, t);
                self.pending.clear();
                let step = Op::Step(t, h);
                let stepped = match opts.coupling {
                    // Every stage reads the bus as it was at t: the workers' stages (the
                    // vehicles) run while this thread steps its own (field, flock).
                    // (Step-then-propagate steps so too; its update follows below.)
                    Coupling::Jacobi | Coupling::StepThenPropagate => (0..self.routes.len())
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
                let next = match clock {
                    Clock::Grid if steps + 1 == n => e.stop,
                    Clock::Grid => e.start + (steps + 1) as f64 * e.step,
                    Clock::Added => t + h,
                    Clock::AddedClipped => (t + e.step).min(e.stop),
                };
                // The row shows the signals at its own time (the next step starts from them).
                self.drive(plan, next);
                // The inputs of the next step, from the outputs at `next` (the row then shows
                // the feed-through outputs the next step reads).
                if propagating && let Err(f) = self.propagate(plan, next) {
                    return Status::Failed(f);
                }
                steps += 1;
                time = next;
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

    /// Step-then-propagate's update: passes of set-inputs-and-read-outputs, stage by stage, until
    /// no output on the bus changes (bit for bit), so that every feed-through output holds the
    /// value of the inputs it is fed. A chain through every unit settles within one pass per
    /// unit, so a bus still changing after one pass more is an algebraic loop, which this
    /// coupling does not solve (OMSimulator solves it iteratively): a failure naming an output
    /// still changing.
    fn propagate(&mut self, plan: &Plan, time: f64) -> Result<(), Failure> {
        let passes = plan.units.len() + 1;
        let mut before = Vec::with_capacity(self.bus.len());
        for _ in 0..passes {
            before.clear();
            before.extend_from_slice(&self.bus);
            self.all(Op::SetGet)?;
            if self
                .bus
                .iter()
                .zip(&before)
                .all(|(a, b)| a.to_bits() == b.to_bits())
            {
                return Ok(());
            }
        }
        let slot = (0..self.bus.len())
            .find(|&s| self.bus[s].to_bits() != before[s].to_bits())
            .expect("the last pass changed a slot");
        let column = &plan.columns[slot];
        Err(Failure {
            instance: column.split('.').next().unwrap_or(column).to_owned(),
            function: "the step-then-propagate update".into(),
            time,
            status: format!(
                "{column} still changes after {passes} passes of setting inputs and reading \
                 outputs: an algebraic loop through the connections, which this coupling does not \
                 solve; use jacobi or gauss-seidel"
            ),
            log: Vec::new(),
        })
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
