//! `shoal simulate SCENARIO --out DIR`: exports the scenario's FMUs (unless given), runs the
//! master, and writes `results.csv`, `summary.json`, the plots and (`--animate`) flock.gif into
//! DIR.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use crate::digest::Digest;
use crate::error::{CliError, CliResult};
use crate::interrupt;
use crate::master::{self, Coupling, InitialInputs, Observer, Options, Outcome, Status};
use crate::models::FmuPaths;
use crate::results::{Recorder, Summary, SummaryFile};
use crate::scenario::{self, Loaded};
use crate::swarm_geometry::groups;

/// What `shoal simulate` was asked.
#[derive(Debug, Clone)]
pub struct SimulateArgs {
    /// The scenario or system file.
    pub scenario: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Folder with field.fmu, flock.fmu (and auv.fmu): used instead of exporting.
    pub fmus: Option<PathBuf>,
    /// Folder holding the FMU shared libraries (for the export).
    pub binaries: Option<PathBuf>,
    /// Overrides the scenario's `vehicles.controller`.
    pub controller: Option<PathBuf>,
    /// Overrides the scenario's `vehicles.packaging`.
    pub packaging: Option<scenario::Packaging>,
    /// Threads stepping the vehicles.
    pub threads: usize,
    /// Overrides the scenario's coupling.
    pub coupling: Option<Coupling>,
    /// Overrides the scenario's initial inputs.
    pub initial: Option<InitialInputs>,
    /// Overrides the scenario's stop time.
    pub stop: Option<f64>,
    /// Overrides the scenario's `[export] fmi` (the standard of the FMUs it exports).
    pub fmi: Option<crate::export::FmiVersion>,
    /// Most steps the run may take (`--max-steps`).
    pub max_steps: u64,
    /// Show a progress bar.
    pub progress: bool,
    /// Write the PNG plots.
    pub plots: bool,
    /// Writes flock.gif (src/animate.rs).
    pub animate: bool,
}

impl SimulateArgs {
    fn limits(&self) -> scenario::RunLimits {
        scenario::RunLimits {
            stop: self.stop,
            max_steps: Some(self.max_steps),
        }
    }
}

/// Exports the FMUs a scenario needs into `dir` (field and flock; auv.fmu as the export
/// writes it) as FMI 2.0, whatever the scenario's `[export] fmi`: `shoal ssp` packs these, and
/// an SSP 1.0 system's connectors name the FMI 2.0 scalars.
pub fn export_for(loaded: &Loaded, dir: &Path, binaries: Option<&Path>) -> CliResult<()> {
    let mut opts = loaded.export_options(dir, binaries);
    opts.fmi = crate::export::FmiVersion::Fmi2;
    crate::export::export(&opts)?;
    Ok(())
}

/// Exports the FMUs a scenario needs into `dir` in the standard of its `[export] fmi` (after
/// `simulate --fmi`).
fn export_scenario_fmus(loaded: &Loaded, dir: &Path, binaries: Option<&Path>) -> CliResult<()> {
    crate::export::export(&loaded.export_options(dir, binaries))?;
    Ok(())
}

fn theorem2(loaded: &Loaded) -> Option<fmu_flock::theorem2::Theorem2> {
    let (Some(field), Some(f)) = (&loaded.scenario.field, &loaded.scenario.flock) else {
        return None;
    };
    let p = fmu_flock::Params::default();
    let kernel = fmu_flock::sigma::AlphaKernel::new(
        f.d.unwrap_or(p.d),
        f.r.unwrap_or(p.r),
        f.epsilon.unwrap_or(p.epsilon),
        f.a.unwrap_or(p.a),
        f.b.unwrap_or(p.b),
        f.h.unwrap_or(p.h),
    );
    Some(fmu_flock::theorem2::theorem2(
        &kernel,
        f.c.unwrap_or(p.c),
        f.k1.unwrap_or(p.k1),
        f.k2.unwrap_or(p.k2),
        field.c_f,
        f.gamma_out.unwrap_or(4.06),
        loaded.scenario.dim,
    ))
}

/// What a run is, for its summary.
enum What {
    Scenario(Box<Loaded>),
    /// A generic system file: its name and number of components.
    System {
        name: String,
        components: usize,
    },
}

/// The end of a run: results.csv, the plots and summary.json. Shared with the action of a
/// second Ctrl-C, which ends a run whose FMU call hangs the same way.
struct RunEnd {
    out: PathBuf,
    rec: Mutex<Recorder>,
    summary: Mutex<SummaryFile>,
    what: What,
    opts: Options,
    start: f64,
    wall: Instant,
    plots: bool,
    animate: bool,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Summary bytes reserved per agent (final positions and distances, pretty-printed) on top
/// of a fixed 64 KiB.
const SUMMARY_BYTES_PER_AGENT: u64 = 256;

impl RunEnd {
    fn new(
        args: &SimulateArgs,
        what: What,
        opts: Options,
        experiment: master::Experiment,
        digest: Option<Digest>,
    ) -> CliResult<Arc<Self>> {
        // Summary space grows with the agents (final positions); a system file's summary has
        // none, one per component at most.
        let agents = match &what {
            What::Scenario(l) => l.scenario.agents,
            What::System { components, .. } => *components,
        };
        let rec = Recorder::new(
            Some(&args.out.join("results.csv")),
            args.progress,
            experiment.stop,
            digest,
        )
        .map_err(|e| CliError::io(args.out.join("results.csv"), "cannot create", e))?;
        let reserve = (1 << 16) + SUMMARY_BYTES_PER_AGENT * agents as u64;
        Ok(Arc::new(RunEnd {
            out: args.out.clone(),
            rec: Mutex::new(rec),
            summary: Mutex::new(SummaryFile::reserve(&args.out, reserve)),
            what,
            opts,
            start: experiment.start,
            wall: Instant::now(),
            plots: args.plots,
            animate: args.animate,
        }))
    }

    /// From now until [`finish`](Self::finish), a second Ctrl-C ends the run here: results
    /// flushed, summary written ("interrupted", naming the call that hung), unpacked FMUs
    /// removed, exit status 1.
    fn arm(self: &Arc<Self>) {
        // Weak: a run that unwinds (a panic) drops the last strong reference, and the
        // recorder's Drop flushes the CSV.
        let end = Arc::downgrade(self);
        interrupt::on_give_up(move |why| {
            let Some(end) = end.upgrade() else {
                interrupt::say_err(&format!("shoal: {why}"));
                std::process::exit(1);
            };
            let outcome = end.outcome_now(Status::GaveUp(why.clone()));
            let msg = match end.write(&outcome, false) {
                Err(e) => e.to_string(),
                Ok(_) => why,
            };
            master::fmu::remove_unpacked();
            interrupt::say_err(&format!("shoal: {msg}"));
            std::process::exit(1);
        });
    }

    /// An outcome from what was recorded (for an end the master did not report).
    fn outcome_now(&self, status: Status) -> Outcome {
        let rec = lock(&self.rec);
        Outcome {
            status,
            time: rec.last_time().unwrap_or(self.start),
            steps: rec.rows().saturating_sub(1),
            wall_s: self.wall.elapsed().as_secs_f64(),
            setup_s: f64::NAN,
        }
    }

    /// Ends the run the master reported (with the plots and animation asked for, if
    /// `pictures`).
    fn finish(&self, outcome: &Outcome, pictures: bool) -> CliResult<Summary> {
        interrupt::disarm();
        self.write(outcome, pictures)
    }

    /// Flushes results.csv, writes summary.json, then the plots and the animation asked for
    /// (if `pictures`; and the summary again if they failed): every error is in the summary,
    /// the first one first, and in the result. A Ctrl-C while this runs stops what is left
    /// (the sampled-loop check, the plots, flock.gif: none is left half-written), and the
    /// summary and the result say so.
    fn write(&self, outcome: &Outcome, pictures: bool) -> CliResult<Summary> {
        // The SIGINT that stopped the run, if one did, is behind us; one more stops the rest.
        let mark = usize::from(outcome.status == Status::Interrupted);
        let stopped = || interrupt::signals() > mark;
        let mut errors: Vec<String> = run_error(outcome).into_iter().collect();
        let mut rec = lock(&self.rec);
        if let Err(e) = rec.finish().map_err(|e| e.to_string())
            && !errors.iter().any(|x| x.contains(&e))
        {
            errors.push(e);
        }
        let sampled_loop = match &self.what {
            What::Scenario(loaded) => crate::stability::after_run(
                loaded,
                self.opts.coupling,
                &outcome.status,
                crate::stability::BUDGET,
                &stopped,
            ),
            What::System { .. } => None,
        };
        // What a Ctrl-C after the run left out.
        let mut cut = Vec::new();
        if crate::stability::was_interrupted(&sampled_loop) {
            cut.push("the sampled-loop check");
        }
        let mut summary = self.summary(&rec, outcome, &errors, &sampled_loop, !cut.is_empty());
        let mut file = lock(&self.summary);
        let mut written = file.write(&summary);
        let written_with = errors.len();
        if let (true, What::Scenario(loaded), Some(d)) = (pictures, &self.what, rec.digest())
            && !d.history.is_empty()
        {
            let mut failed = Vec::new();
            if self.plots {
                if stopped() {
                    cut.push("the plots");
                } else if let Err(e) = crate::plots::write_all(&self.out, loaded, d) {
                    failed.push(format!("plots: {e}"));
                }
            }
            if self.animate {
                if stopped() {
                    cut.push("flock.gif");
                } else if let Err(e) = crate::animate::write(&self.out, loaded, d, &stopped) {
                    if stopped() {
                        cut.push("flock.gif");
                    } else {
                        failed.push(format!("animation: {e}"));
                    }
                }
            }
            errors.extend(failed);
        }
        if !cut.is_empty() {
            errors.push(format!(
                "interrupted (Ctrl-C) after the run: {} not made (no partial file is left); the results are in {}",
                cut.join(", "),
                self.out.display()
            ));
        }
        if errors.len() > written_with {
            summary = self.summary(&rec, outcome, &errors, &sampled_loop, !cut.is_empty());
            written = file.write(&summary);
        }
        let mut msg = match &outcome.status {
            Status::Interrupted => Some(format!(
                "interrupted at t = {} s; results up to then are in {}",
                outcome.time,
                self.out.display()
            )),
            Status::Failed(_) | Status::GaveUp(_) => Some(format!(
                "{}\nresults up to t = {} s are in {}",
                errors[0],
                outcome.time,
                self.out.display()
            )),
            Status::ObserverFailed(_) | Status::Completed => errors.first().cloned(),
        };
        for e in errors.iter().skip(1) {
            let m = msg.get_or_insert_with(String::new);
            m.push_str(&format!("\nalso: {e}"));
        }
        if let Err(e) = written {
            match &mut msg {
                Some(m) => m.push_str(&format!("\nand no summary: {e}")),
                None => msg = Some(e.to_string()),
            }
        }
        match msg {
            None => Ok(summary),
            Some(m) => Err(CliError::Failed(m)),
        }
    }

    /// The summary of the run so far, with `errors`, the `sampled_loop` check and whether a
    /// Ctrl-C after the run `cut` what followed it short.
    fn summary(
        &self,
        rec: &Recorder,
        outcome: &Outcome,
        errors: &[String],
        sampled_loop: &Option<serde_json::Value>,
        cut: bool,
    ) -> Summary {
        let simulated = outcome.time - self.start;
        let status = match (&outcome.status, cut, errors.is_empty()) {
            (Status::Completed, true, _) => "interrupted",
            (Status::Completed, false, false) => "failed",
            (s, ..) => s.word(),
        };
        let (name, description, agents, components) = match &self.what {
            What::Scenario(l) => (
                l.scenario.name.clone(),
                l.scenario.description.clone(),
                Some(l.scenario.agents),
                None,
            ),
            What::System { name, components } => {
                (name.clone(), String::new(), None, Some(*components))
            }
        };
        let mut s = Summary {
            scenario: name,
            description,
            agents,
            components,
            status: status.into(),
            failure: errors.first().cloned(),
            errors: errors.to_vec(),
            coupling: coupling_word(self.opts.coupling).into(),
            initial_inputs: initial_word(self.opts.initial).into(),
            threads: self.opts.threads,
            vehicles: String::new(),
            final_positions: Vec::new(),
            sources: Vec::new(),
            distance_to_nearest_source: Vec::new(),
            centroid_distance_to_source: Vec::new(),
            centroid_distance_max_second_half: Vec::new(),
            group_sizes: Vec::new(),
            min_pairwise_distance: f64::NAN,
            min_pairwise_distance_after_5s: f64::NAN,
            min_pairwise_distance_after_20s: f64::NAN,
            d_safe: f64::NAN,
            time_below_d_safe_s: f64::NAN,
            max_reference_lag_after_20s: f64::NAN,
            time_to_0_5m_s: None,
            median_rms_p_ref_second_half: None,
            median_rms_speed_second_half: None,
            speed_limit_fraction: None,
            components_final: 0,
            groups: Vec::new(),
            lambda2_final: None,
            lambda2_min: None,
            links_final: None,
            theorem2_margin: None,
            theorem2: None,
            sampled_loop: None,
            rms_tracking_error_after_10s: None,
            steps: outcome.steps,
            simulated_time_s: simulated,
            wall_time_s: outcome.wall_s,
            setup_time_s: outcome.setup_s,
            real_time_factor: if outcome.wall_s > 0.0 {
                simulated / outcome.wall_s
            } else {
                0.0
            },
        };
        if let (What::Scenario(loaded), Some(d)) = (&self.what, rec.digest()) {
            scenario_summary(&mut s, loaded, d, outcome.time);
            s.sampled_loop = sampled_loop.clone();
        }
        s
    }
}

/// The master's side of the recorder shared with the give-up action.
struct Shared<'a>(&'a Mutex<Recorder>);

impl Observer for Shared<'_> {
    fn columns(&mut self, names: &[String]) {
        lock(self.0).columns(names);
    }

    fn sample(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        lock(self.0).sample(time, values)
    }

    fn progress(&mut self, time: f64, wall_s: f64) {
        lock(self.0).progress(time, wall_s);
    }
}

/// The scenario's part of the summary: where the agents ended, the groups, the flock's
/// connectivity and the tracking error, from the digest of the rows.
fn scenario_summary(s: &mut Summary, loaded: &Loaded, d: &Digest, end: f64) {
    let sc = &loaded.scenario;
    let dim = sc.dim;
    let last = d.last.clone();
    let sources = loaded.sources_at(end);
    let (sizes, centroid, nearest) = groups(&last, &sources, dim);
    let t2 = theorem2(loaded);
    s.vehicles = format!("{:?}", sc.vehicles.model).to_lowercase();
    s.groups = crate::swarm_geometry::group_reports(&last, &sources, loaded.flock_range(), dim);
    s.final_positions = last;
    s.sources = sources;
    s.distance_to_nearest_source = nearest;
    s.centroid_distance_to_source = centroid;
    s.centroid_distance_max_second_half = d.worst_second_half.clone();
    s.group_sizes = sizes;
    s.min_pairwise_distance = d.min_pair;
    s.min_pairwise_distance_after_5s = d.min_pair_after_5s;
    s.min_pairwise_distance_after_20s = d.min_pair_after_20s;
    s.d_safe = loaded.flock_value("d_safe", |f| f.d_safe, |p| p.d_safe);
    s.time_below_d_safe_s = d.below_d_safe_s;
    s.max_reference_lag_after_20s = d.max_lag_after_20s;
    s.time_to_0_5m_s = d.near_since;
    (
        s.median_rms_p_ref_second_half,
        s.median_rms_speed_second_half,
    ) = d.median_rms_speeds_second_half();
    s.speed_limit_fraction = d.speed_limit_fraction();
    s.components_final =
        crate::swarm_geometry::components(&s.final_positions, loaded.flock_range(), dim);
    s.lambda2_final = d.lambda2_last;
    s.lambda2_min = d.lambda2_min;
    s.links_final = d.links_last;
    s.theorem2_margin = t2.map(|t| t.margin_gains);
    s.theorem2 = t2.and_then(|t| serde_json::to_value(t).ok());
    s.rms_tracking_error_after_10s = d.rms_tracking_error_after_10s();
}

/// The run's own error, if it failed (the first error of its summary).
fn run_error(outcome: &Outcome) -> Option<String> {
    match &outcome.status {
        Status::Failed(f) => Some(f.to_string()),
        Status::ObserverFailed(m) => Some(format!("writing results failed: {m}")),
        Status::GaveUp(why) => Some(why.clone()),
        Status::Completed | Status::Interrupted => None,
    }
}

/// Runs a generic system file (`[[component]]`, `[[connection]]`): CSV and summary only.
fn simulate_system(args: &SimulateArgs) -> CliResult<Summary> {
    let ls = scenario::load_system_with(&args.scenario, &args.limits()).map_err(CliError::from)?;
    std::fs::create_dir_all(&args.out).map_err(|e| CliError::io(&args.out, "cannot create", e))?;
    let opts = Options {
        coupling: args.coupling.unwrap_or(ls.coupling),
        initial: args.initial.unwrap_or(ls.initial),
        threads: args.threads,
        stop: interrupt::token().clone(),
    };
    let what = What::System {
        name: ls.name.clone(),
        components: ls.system.components.len(),
    };
    run_to_end(args, &ls.system, what, opts, None)
}

/// Runs `system` with the master and ends it (results, summary, plots).
fn run_to_end(
    args: &SimulateArgs,
    system: &master::System,
    what: What,
    opts: Options,
    digest: Option<Digest>,
) -> CliResult<Summary> {
    crate::logs::install(true);
    let end = RunEnd::new(args, what, opts.clone(), system.experiment, digest)?;
    end.arm();
    let outcome = master::run(system, &opts, &mut Shared(&end.rec)).map_err(|e| {
        interrupt::disarm();
        CliError::Setup {
            file: args.scenario.clone(),
            source: e,
        }
    })?;
    end.finish(&outcome, true)
}

fn coupling_word(c: Coupling) -> &'static str {
    match c {
        Coupling::Jacobi => "jacobi",
        Coupling::GaussSeidel => "gauss-seidel",
        Coupling::StepThenPropagate => "step-then-propagate",
    }
}

fn initial_word(i: InitialInputs) -> &'static str {
    match i {
        InitialInputs::Outputs => "outputs",
        InitialInputs::Zero => "zero",
    }
}

/// Runs a scenario (or a generic system file); returns the summary (also written to
/// DIR/summary.json).
pub fn simulate(args: &SimulateArgs) -> CliResult<Summary> {
    let text = crate::regular_file::read_to_string(&args.scenario)
        .map_err(|e| CliError::io(&args.scenario, "cannot read", e))?;
    if scenario::is_system_file(&text) {
        if let Some(v) = args.fmi {
            return Err(CliError::Input {
                file: args.scenario.clone(),
                message: format!(
                    "{}: --fmi {} chooses the standard of a scenario's exported FMUs; a system file names its FMU files, which run as they are (FMI 2.0 and 3.0 alike)",
                    args.scenario.display(),
                    if v == crate::export::FmiVersion::Fmi3 {
                        3
                    } else {
                        2
                    }
                ),
            });
        }
        if args.animate {
            // Refused before the run: writing no flock.gif and saying nothing looked like success.
            return Err(CliError::Input {
                file: args.scenario.clone(),
                message: format!(
                    "{}: --animate draws a scenario's flock (its agents' positions, links and sources); a system file's components have no positions shoal knows, so it has no flock.gif (run without --animate)",
                    args.scenario.display()
                ),
            });
        }
        return simulate_system(args);
    }
    let mut loaded = scenario::load_with(&args.scenario, &args.limits()).map_err(CliError::from)?;
    if let Some(c) = &args.controller {
        loaded.scenario.vehicles.controller = Some(c.clone());
    }
    if let Some(p) = args.packaging {
        loaded.scenario.vehicles.packaging = p;
    }
    if let Some(v) = args.fmi {
        if args.fmus.is_some() {
            return Err(CliError::Input {
                file: args.scenario.clone(),
                message: format!(
                    "{}: --fmi chooses the standard of the FMUs simulate exports; the FMUs of --fmus run as they are (FMI 2.0 and 3.0 alike)",
                    args.scenario.display()
                ),
            });
        }
        loaded.scenario.export.fmi = v;
    }
    // The models' wiring checks what they take from the scenario (a `[current]` or `[helix]`
    // the FMU would refuse) before anything is written: the paths do not matter for that.
    loaded.system(&FmuPaths::in_dir(&args.out.join("fmu")))?;
    std::fs::create_dir_all(&args.out).map_err(|e| CliError::io(&args.out, "cannot create", e))?;
    let opts = Options {
        coupling: args.coupling.unwrap_or(loaded.coupling()),
        initial: args.initial.unwrap_or(loaded.initial_inputs()),
        threads: args.threads,
        stop: interrupt::token().clone(),
    };
    let fmu_dir = match &args.fmus {
        Some(d) => d.clone(),
        None => {
            let d = args.out.join("fmu");
            if let Err(e) = export_scenario_fmus(&loaded, &d, args.binaries.as_deref()) {
                if !interrupt::stop_requested() {
                    return Err(e);
                }
                // Ctrl-C during the export (which removed its partial file): the summary
                // says so.
                let x = &loaded.scenario.experiment;
                let experiment = master::Experiment {
                    start: x.start,
                    stop: x.stop,
                    step: x.step,
                };
                let end = RunEnd::new(
                    args,
                    What::Scenario(Box::new(loaded)),
                    opts,
                    experiment,
                    None,
                )?;
                return end.finish(&end.outcome_now(Status::Interrupted), false);
            }
            d
        }
    };
    let paths = FmuPaths::in_dir(&fmu_dir);
    if let Some(missing) = loaded.missing_fmu(&paths) {
        return Err(CliError::Input {
            file: args.scenario.clone(),
            message: format!(
                "{}: vehicles.model = {:?} needs {} (not exported yet?); vehicles.model = \"perfect\" runs the flock with perfect tracking",
                args.scenario.display(),
                loaded.scenario.vehicles.model,
                missing.display()
            ),
        });
    }
    let mut system = loaded.system(&paths).map_err(CliError::from)?;
    if args.fmus.is_some() {
        crate::fit::check(&loaded, &system, &paths)?;
    }
    crate::models::share_threads(&mut system, args.threads);
    let digest = Digest::new(&loaded, system.experiment.start, system.experiment.stop);
    run_to_end(
        args,
        &system,
        What::Scenario(Box::new(loaded)),
        opts,
        Some(digest),
    )
}
