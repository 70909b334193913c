//! `shoal simulate SCENARIO --out DIR`: exports the scenario's FMUs (unless given), runs the
//! master, and writes `results.csv`, `summary.json` and the plots into DIR.

use std::path::{Path, PathBuf};

use crate::error::{CliError, CliResult};
use crate::master::{self, Coupling, InitialInputs, Options, Status};
use crate::results::{Recorder, Summary, groups, min_pairwise};
use crate::scenario::{self, FieldKind, FmuPaths, Loaded, VehicleModel};

/// What `shoal simulate` was asked.
#[derive(Debug, Clone)]
pub struct SimulateArgs {
    pub scenario: PathBuf,
    pub out: PathBuf,
    /// Folder with field.fmu, flock.fmu (and auv.fmu): used instead of exporting.
    pub fmus: Option<PathBuf>,
    pub binaries: Option<PathBuf>,
    /// Overrides the scenario's `vehicles.controller`.
    pub controller: Option<PathBuf>,
    pub threads: usize,
    pub coupling: Option<Coupling>,
    pub initial: Option<InitialInputs>,
    /// Overrides the scenario's stop time.
    pub stop: Option<f64>,
    /// Most steps the run may take (`--max-steps`).
    pub max_steps: u64,
    pub progress: bool,
    pub plots: bool,
}

impl SimulateArgs {
    fn limits(&self) -> scenario::RunLimits {
        scenario::RunLimits {
            stop: self.stop,
            max_steps: self.max_steps,
        }
    }
}

/// Exports the FMUs a scenario needs into `dir` (field and flock; auv.fmu as the export
/// writes it).
pub fn export_for(loaded: &Loaded, dir: &Path, binaries: Option<&Path>) -> CliResult<()> {
    crate::export::export(&loaded.export_options(dir, binaries))?;
    Ok(())
}

/// The sources at time t (the drifting ones moved).
pub fn sources_at(loaded: &Loaded, t: f64) -> Vec<[f64; 3]> {
    let Some(f) = &loaded.scenario.field else {
        return Vec::new();
    };
    match f.kind {
        FieldKind::Quadratic => vec![f.centre.unwrap_or([1.0, 8.0, 5.0])],
        FieldKind::Gaussian => f.sources.iter().map(|s| s.centre).collect(),
        FieldKind::TimeVarying => f
            .sources
            .iter()
            .map(|s| {
                [
                    s.centre[0] + s.velocity[0] * t,
                    s.centre[1] + s.velocity[1] * t,
                    s.centre[2] + s.velocity[2] * t,
                ]
            })
            .collect(),
    }
}

/// Column names of agent i's position.
pub fn position_columns(loaded: &Loaded) -> Vec<[String; 3]> {
    let names = loaded.vehicle_names();
    (0..loaded.scenario.agents)
        .map(|i| {
            let col = |k: usize| {
                if loaded.scenario.vehicles.model == VehicleModel::Perfect {
                    format!("flock.agent[{}].q_ref[{k}]", i + 1)
                } else {
                    format!("{}.x[{k}]", names[i])
                }
            };
            [col(1), col(2), col(3)]
        })
        .collect()
}

/// Positions of every agent at every row.
pub fn positions(loaded: &Loaded, rec: &Recorder) -> Vec<Vec<[f64; 3]>> {
    let cols: Vec<[Option<usize>; 3]> = position_columns(loaded)
        .iter()
        .map(|c| [rec.column(&c[0]), rec.column(&c[1]), rec.column(&c[2])])
        .collect();
    rec.rows
        .iter()
        .map(|r| {
            cols.iter()
                .map(|c| {
                    let g = |k: usize| c[k].map_or(f64::NAN, |i| r[i]);
                    [g(0), g(1), g(2)]
                })
                .collect()
        })
        .collect()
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

/// Interaction range r of the scenario's flock (links are pairs closer than r).
pub fn flock_range(loaded: &Loaded) -> f64 {
    loaded
        .scenario
        .flock
        .as_ref()
        .and_then(|f| f.r)
        .unwrap_or(fmu_flock::Params::default().r)
}

/// The summary of a finished (or stopped) run.
pub fn summarize(
    loaded: &Loaded,
    rec: &Recorder,
    outcome: &master::Outcome,
    opts: &Options,
) -> Summary {
    let s = &loaded.scenario;
    let dim = s.dim;
    let pos = positions(loaded, rec);
    let last = pos.last().cloned().unwrap_or_default();
    let sources = sources_at(loaded, outcome.time);
    let (sizes, centroid, nearest) = groups(&last, &sources, dim);
    let group_reports = crate::results::group_reports(&last, &sources, flock_range(loaded), dim);
    let min_pair = pos
        .iter()
        .map(|p| min_pairwise(p, dim))
        .fold(f64::INFINITY, f64::min);
    let lambda2 = rec.series("flock.lambda2");
    let t2 = theorem2(loaded);
    let rms = s.helix.as_ref().and_then(|_| {
        let e = rec.series(&format!("{}.track_error", loaded.vehicle_names()[0]))?;
        let tail: Vec<f64> = rec
            .times
            .iter()
            .zip(&e)
            .filter(|(t, _)| **t >= 10.0)
            .map(|(_, e)| *e)
            .collect();
        (!tail.is_empty())
            .then(|| (tail.iter().map(|e| e * e).sum::<f64>() / tail.len() as f64).sqrt())
    });
    let (failure, status) = outcome_words(outcome);
    Summary {
        scenario: s.name.clone(),
        description: s.description.clone(),
        agents: s.agents,
        status: status.into(),
        failure,
        coupling: coupling_word(opts.coupling).into(),
        initial_inputs: initial_word(opts.initial).into(),
        threads: opts.threads,
        vehicles: format!("{:?}", s.vehicles.model).to_lowercase(),
        final_positions: last,
        sources: sources.clone(),
        distance_to_nearest_source: nearest,
        centroid_distance_to_source: centroid,
        centroid_distance_max_second_half: {
            let t_half = (s.experiment.start + outcome.time) / 2.0;
            let mut worst = vec![0.0f64; sources.len()];
            for (t, p) in rec.times.iter().zip(&pos) {
                if *t >= t_half {
                    let (_, c, _) = groups(p, &sources_at(loaded, *t), dim);
                    for (w, c) in worst.iter_mut().zip(c) {
                        *w = w.max(c);
                    }
                }
            }
            worst
        },
        group_sizes: sizes,
        min_pairwise_distance: min_pair,
        min_pairwise_distance_after_20s: pos
            .iter()
            .zip(&rec.times)
            .filter(|(_, t)| **t >= s.experiment.start + 20.0)
            .map(|(p, _)| min_pairwise(p, dim))
            .fold(f64::INFINITY, f64::min),
        groups: group_reports,
        lambda2_final: lambda2.as_ref().and_then(|l| l.last().copied()),
        lambda2_min: lambda2
            .as_ref()
            .map(|l| l.iter().copied().fold(f64::INFINITY, f64::min)),
        links_final: rec.series("flock.links").and_then(|l| l.last().copied()),
        theorem2_margin: t2.map(|t| t.margin_gains),
        theorem2: t2.and_then(|t| serde_json::to_value(t).ok()),
        rms_tracking_error_after_10s: rms,
        steps: outcome.steps,
        simulated_time_s: outcome.time - s.experiment.start,
        wall_time_s: outcome.wall_s,
        setup_time_s: outcome.setup_s,
        real_time_factor: if outcome.wall_s > 0.0 {
            (outcome.time - s.experiment.start) / outcome.wall_s
        } else {
            0.0
        },
    }
}

fn outcome_words(outcome: &master::Outcome) -> (Option<String>, &'static str) {
    match &outcome.status {
        Status::Failed(f) => (Some(f.to_string()), "failed"),
        Status::ObserverFailed(m) => (Some(format!("writing results failed: {m}")), "failed"),
        other => (None, other.word()),
    }
}

fn finish_run(
    args: &SimulateArgs,
    summary: Summary,
    outcome: &master::Outcome,
    flushed: std::io::Result<()>,
) -> CliResult<Summary> {
    let json = serde_json::to_string_pretty(&summary).expect("the summary serialises");
    std::fs::write(args.out.join("summary.json"), json + "\n")
        .map_err(|e| CliError::Failed(format!("cannot write summary.json: {e}")))?;
    flushed.map_err(|e| CliError::Failed(format!("cannot write results.csv: {e}")))?;
    match &outcome.status {
        Status::Completed => Ok(summary),
        Status::Interrupted => Err(CliError::Failed(format!(
            "interrupted at t = {} s; results up to then are in {}",
            outcome.time,
            args.out.display()
        ))),
        Status::Failed(f) => Err(CliError::Failed(format!(
            "{f}\nresults up to t = {} s are in {}",
            outcome.time,
            args.out.display()
        ))),
        Status::ObserverFailed(m) => Err(CliError::Failed(format!("writing results: {m}"))),
    }
}

/// Runs a generic system file (`[[component]]`, `[[connection]]`): CSV and summary only.
fn simulate_system(args: &SimulateArgs) -> CliResult<Summary> {
    let ls = scenario::load_system_with(&args.scenario, &args.limits()).map_err(CliError::Usage)?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::Usage(format!("cannot create {}: {e}", args.out.display())))?;
    let opts = Options {
        coupling: args.coupling.unwrap_or(ls.coupling),
        initial: args.initial.unwrap_or(ls.initial),
        threads: args.threads,
    };
    master::logs::install(true);
    master::install_ctrlc();
    let mut rec = Recorder::new(
        Some(&args.out.join("results.csv")),
        args.progress,
        ls.system.experiment.stop,
    )
    .map_err(|e| CliError::Usage(format!("{}: {e}", args.out.display())))?;
    let outcome = master::run(&ls.system, &opts, &mut rec)
        .map_err(|e| CliError::Usage(format!("{}: {e}", args.scenario.display())))?;
    let flushed = rec.finish();
    let (failure, status) = outcome_words(&outcome);
    let simulated = outcome.time - ls.system.experiment.start;
    let summary = Summary {
        scenario: ls.name.clone(),
        description: String::new(),
        agents: ls.system.components.len(),
        status: status.into(),
        failure,
        coupling: coupling_word(opts.coupling).into(),
        initial_inputs: initial_word(opts.initial).into(),
        threads: opts.threads,
        vehicles: String::new(),
        final_positions: Vec::new(),
        sources: Vec::new(),
        distance_to_nearest_source: Vec::new(),
        centroid_distance_to_source: Vec::new(),
        centroid_distance_max_second_half: Vec::new(),
        group_sizes: Vec::new(),
        min_pairwise_distance: f64::NAN,
        min_pairwise_distance_after_20s: f64::NAN,
        groups: Vec::new(),
        lambda2_final: None,
        lambda2_min: None,
        links_final: None,
        theorem2_margin: None,
        theorem2: None,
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
    finish_run(args, summary, &outcome, flushed)
}

fn coupling_word(c: Coupling) -> &'static str {
    match c {
        Coupling::Jacobi => "jacobi",
        Coupling::GaussSeidel => "gauss-seidel",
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
    let text = std::fs::read_to_string(&args.scenario)
        .map_err(|e| CliError::Usage(format!("{}: cannot read: {e}", args.scenario.display())))?;
    if scenario::is_system_file(&text) {
        return simulate_system(args);
    }
    let mut loaded =
        scenario::load_with(&args.scenario, &args.limits()).map_err(CliError::Usage)?;
    if let Some(c) = &args.controller {
        loaded.scenario.vehicles.controller = Some(c.clone());
    }
    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::Usage(format!("cannot create {}: {e}", args.out.display())))?;
    let fmu_dir = match &args.fmus {
        Some(d) => d.clone(),
        None => {
            let d = args.out.join("fmu");
            export_for(&loaded, &d, args.binaries.as_deref())?;
            d
        }
    };
    let paths = FmuPaths::in_dir(&fmu_dir);
    if loaded.scenario.vehicles.model != VehicleModel::Perfect && !paths.auv.is_file() {
        return Err(CliError::Usage(format!(
            "{}: vehicles.model = {:?} needs {} (not exported yet?); vehicles.model = \"perfect\" runs the flock with perfect tracking",
            args.scenario.display(),
            loaded.scenario.vehicles.model,
            paths.auv.display()
        )));
    }
    let system = loaded.system(&paths).map_err(CliError::Usage)?;
    if args.fmus.is_some() {
        crate::fit::check(&loaded, &system, &paths)?;
    }
    let opts = Options {
        coupling: args.coupling.unwrap_or(loaded.coupling()),
        initial: args.initial.unwrap_or(loaded.initial_inputs()),
        threads: args.threads,
    };
    master::logs::install(true);
    master::install_ctrlc();
    let mut rec = Recorder::new(
        Some(&args.out.join("results.csv")),
        args.progress,
        system.experiment.stop,
    )
    .map_err(|e| CliError::Usage(format!("{}: {e}", args.out.display())))?;
    let outcome = master::run(&system, &opts, &mut rec)
        .map_err(|e| CliError::Usage(format!("{}: {e}", args.scenario.display())))?;
    let flushed = rec.finish();
    let summary = summarize(&loaded, &rec, &outcome, &opts);
    if args.plots && !rec.rows.is_empty() {
        crate::plots::write_all(&args.out, &loaded, &rec)
            .map_err(|e| CliError::Failed(format!("plots: {e}")))?;
    }
    finish_run(args, summary, &outcome, flushed)
}
