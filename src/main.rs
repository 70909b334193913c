//! `shoal`: the command-line front end of the shoal library. It exports the swarm's FMUs,
//! checks FMUs, synthesises controllers, runs co-simulations and writes SSP archives; each
//! command is a function of the library, this file only parses the arguments.
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// A build without some features leaves helpers of the commands it omits unused.
#![cfg_attr(
    not(all(feature = "simulate", feature = "synthesize")),
    allow(dead_code)
)]

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use shoal::error::{CliError, CliResult};
#[cfg(feature = "synthesize")]
use shoal::synthesize;
use shoal::{check, export, interface, say};
#[cfg(feature = "simulate")]
use shoal::{master, scenario, simulate, ssp};

#[derive(Parser)]
#[command(
    name = "shoal",
    version,
    about = "Source-seeking swarm of Hippocampus AUVs as FMI 2.0 and FMI 3.0 Co-Simulation FMUs"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Write the FMUs (FMI 2.0 CS, linux64; or FMI 3.0 CS, x86_64-linux) into a folder.
    Export {
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Number of agents N: query points of field.fmu, agents of flock.fmu.
        #[arg(long, default_value_t = 20)]
        agents: usize,
        /// Default kind of field.fmu: quadratic (the paper's 3D field), gaussian (its planar
        /// field) or time_varying.
        #[arg(long, value_parser = export::parse_field_kind)]
        field: Option<export::FieldKind>,
        /// Number of Gaussian sources in field.fmu.
        #[arg(long, default_value_t = 2)]
        sources: usize,
        /// Space dimension of the flock: 3, or 2 for the planar scenario.
        #[arg(long, default_value_t = 3)]
        dim: usize,
        /// Default value of a parameter: FMU:NAME=VALUE, e.g. field:quadratic.centre[1]=2.5
        /// (repeatable).
        #[arg(long = "set", value_name = "FMU:NAME=VALUE")]
        set: Vec<String>,
        /// Folder holding the FMU shared libraries (default: target/fmu/release beside shoal, or
        /// share/shoal/fmu beside the bin folder of a pip-installed shoal).
        #[arg(long)]
        binaries: Option<PathBuf>,
        /// Gridded LPV controllers for auv.fmu (JSON in the layout of the reference file);
        /// without it auv.fmu ships shoal's own (controllers/, built in).
        #[arg(long)]
        controller: Option<PathBuf>,
        /// The FMI standard of the FMUs: 2 (FMI 2.0, scalar variables) or 3 (FMI 3.0, array
        /// variables); the same binaries either way.
        #[arg(long, default_value = "2", value_parser = export::FmiVersion::parse)]
        fmi: export::FmiVersion,
        /// Export what this scenario needs, as `shoal simulate` exports it into OUT/fmu (its
        /// agents, field, sources, dimension, start values, controller and standard), instead
        /// of the options above.
        #[arg(long = "for", value_name = "SCENARIO",
              conflicts_with_all = ["agents", "field", "sources", "dim", "set", "controller", "fmi"])]
        for_scenario: Option<PathBuf>,
        /// Export only these models (identifiers, comma-separated, e.g. field,flock; `shoal docs
        /// --models` lists them); default every model of the registry.
        #[arg(
            long,
            value_delimiter = ',',
            value_name = "MODEL,...",
            conflicts_with = "for_scenario"
        )]
        only: Vec<String>,
        /// With --for: print that export as JSON (what makes two exports the same) and write
        /// nothing.
        #[arg(long, requires = "for_scenario")]
        describe: bool,
    },
    /// Synthesise one loop's gridded LPV H-infinity controller (LMIs, clarabel) and write it as
    /// controller JSON (the layout auv.fmu reads).
    Synthesize {
        /// inner (attitude, 100 rad/s), outer (position, 1 rad/s) or planar (the unicycle's
        /// discrete affine controller, written in the `planar_unicycle` layout).
        #[arg(long = "loop")]
        loop_name: String,
        /// JSON configuration (weights, grids, solver options) in lpv-synth's Config layout;
        /// default: the paper's bandwidths.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output controller JSON.
        #[arg(short = 'o', long = "out")]
        out: PathBuf,
    },
    /// Validate an FMI 2.0 or 3.0 CS FMU: archive, modelDescription.xml, symbols, and a short
    /// run.
    Check {
        /// The .fmu file.
        fmu: PathBuf,
        /// Seconds the FMU's calls (loading, instantiating, 10 steps) may take in all before
        /// the check reports them as hung.
        #[arg(long, default_value_t = 60.0)]
        timeout: f64,
    },
    /// Run a scenario (examples/scenarios/*.toml) with shoal's co-simulation master; writes
    /// results.csv, summary.json and PNG plots into --out.
    #[cfg(feature = "simulate")]
    Simulate {
        /// The scenario file.
        scenario: PathBuf,
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Folder holding field.fmu, flock.fmu (and auv.fmu); default: export them into OUT/fmu.
        #[arg(long)]
        fmus: Option<PathBuf>,
        /// Folder holding the FMU shared libraries (for the export).
        #[arg(long)]
        binaries: Option<PathBuf>,
        /// Controller file for auv.fmu (instead of the scenario's `vehicles.controller`).
        #[arg(long)]
        controller: Option<PathBuf>,
        /// The vehicles as separate auv.fmu instances or one swarm.fmu (instead of the
        /// scenario's `vehicles.packaging`; the same results).
        #[arg(long, value_enum)]
        packaging: Option<scenario::Packaging>,
        /// Threads stepping the vehicles (results do not depend on it).
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Coupling: jacobi, gauss-seidel or step-then-propagate (OMSimulator's order; default:
        /// the scenario's).
        #[arg(long, value_enum)]
        coupling: Option<master::Coupling>,
        /// Initial connected inputs: outputs (libcosim's convention) or zero (fmpy's).
        #[arg(long, value_enum)]
        initial_inputs: Option<master::InitialInputs>,
        /// Stop time instead of the scenario's.
        #[arg(long)]
        stop: Option<f64>,
        /// Most communication steps the run may take (a bound against `stop = 1e12`).
        #[arg(long, default_value_t = scenario::MAX_STEPS)]
        max_steps: u64,
        /// The FMI standard of the FMUs exported for a scenario: 2 or 3 (default: the
        /// scenario's `[export] fmi`, else 2). Not with --fmus or a system file, whose FMUs
        /// run as they are.
        #[arg(long, value_parser = export::FmiVersion::parse)]
        fmi: Option<export::FmiVersion>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// No PNG plots.
        #[arg(long)]
        no_plots: bool,
        /// Also write flock.gif (scenarios): the run as 150 frames at 10 fps (15 s, whatever
        /// the run's length: the rows sampled at evenly spaced times, positions linear between
        /// rows), showing the agents, their links (pairs closer than the flock's r), the
        /// sources and the simulated time; planar runs over the field's shading and contours
        /// (900x680 px), 3D runs as a top and a side view at one scale (1160x600 px).
        #[arg(long)]
        animate: bool,
    },
    /// Write the interface contract of every FMU (every variable, from the same tables as
    /// their modelDescription.xml) as Markdown: docs/interface.md.
    Docs {
        /// The Markdown file to write.
        #[arg(long, required_unless_present = "models")]
        out: Option<PathBuf>,
        /// Print the registry of models instead, one per line: identifier, crate, library
        /// (what scripts and tests read rather than a list of their own).
        #[arg(long, conflicts_with = "out")]
        models: bool,
    },
    /// Write a scenario as an SSP 1.0 archive (SystemStructure.ssd + resources/*.fmu) for
    /// fmpy, OSP libcosim or OMSimulator.
    #[cfg(feature = "simulate")]
    Ssp {
        /// The scenario file.
        scenario: PathBuf,
        /// The .ssp file to write.
        #[arg(short = 'o', long = "out")]
        out: PathBuf,
        /// Folder holding the FMUs to pack; default: export them.
        #[arg(long)]
        fmus: Option<PathBuf>,
        /// Folder holding the FMU shared libraries (for the export).
        #[arg(long)]
        binaries: Option<PathBuf>,
        /// Stop time (s) instead of the scenario's: the SSD's DefaultExperiment.
        #[arg(long)]
        stop: Option<f64>,
    },
    /// Run a scenario (not in this build: it needs the `simulate` feature).
    #[cfg(not(feature = "simulate"))]
    Simulate {
        /// The command line, refused.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
        args: Vec<String>,
    },
    /// Write a scenario as an SSP archive (not in this build: it needs the `simulate` feature).
    #[cfg(not(feature = "simulate"))]
    Ssp {
        /// The command line, refused.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
        args: Vec<String>,
    },
}

fn run(cli: Cli) -> CliResult<()> {
    match cli.command {
        Command::Export {
            out,
            agents,
            field,
            sources,
            dim,
            set,
            binaries,
            controller,
            fmi,
            for_scenario,
            only,
            describe,
        } => {
            if let Some(scenario) = for_scenario {
                return export_for(&scenario, out, binaries, describe);
            }
            let models = export::parse_only(&only)?;
            let mut starts: BTreeMap<String, BTreeMap<String, serde_json::Value>> = BTreeMap::new();
            for s in &set {
                let (fmu, name, value) = export::parse_set(s)?;
                starts.entry(fmu).or_default().insert(name, value);
            }
            let written = export::export(&export::ExportOptions {
                models,
                out,
                agents,
                field_kind: field,
                sources,
                dim,
                starts,
                binaries,
                controller,
                fmi,
            })?;
            for path in written {
                say!("wrote {}", path.display());
            }
            Ok(())
        }
        #[cfg(feature = "synthesize")]
        Command::Synthesize {
            loop_name,
            config,
            out,
        } => synthesize::synthesize(&loop_name, config.as_deref(), &out),
        #[cfg(not(feature = "synthesize"))]
        Command::Synthesize { .. } => Err(not_built("synthesize", "synthesize")),
        Command::Check { fmu, timeout } => {
            let timeout = std::time::Duration::try_from_secs_f64(timeout)
                .map_err(|_| CliError::option("--timeout", timeout, "seconds, a number > 0"))?;
            let report = check::check(&fmu, timeout)?;
            for n in &report.notes {
                say!("{}: {n}", fmu.display());
            }
            for w in &report.warnings {
                eprintln!("{}: {w}", fmu.display());
            }
            if report.problems.is_empty() {
                match report.warnings.len() {
                    0 => say!("{}: no problems found", fmu.display()),
                    n => say!("{}: no problems found ({n} warning(s))", fmu.display()),
                }
                Ok(())
            } else {
                for p in &report.problems {
                    eprintln!("{}: {p}", fmu.display());
                }
                Err(CliError::Problems {
                    fmu: fmu.clone(),
                    problems: report.problems.len(),
                })
            }
        }
        #[cfg(feature = "simulate")]
        Command::Simulate {
            scenario,
            out,
            fmus,
            binaries,
            controller,
            packaging,
            threads,
            coupling,
            initial_inputs,
            stop,
            max_steps,
            fmi,
            quiet,
            no_plots,
            animate,
        } => {
            let summary = simulate::simulate(&simulate::SimulateArgs {
                scenario,
                out: out.clone(),
                fmus,
                binaries,
                controller,
                packaging,
                threads,
                coupling,
                initial: initial_inputs,
                stop,
                max_steps,
                fmi,
                progress: !quiet,
                plots: !no_plots,
                animate,
            })?;
            // A scenario has agents; a generic system file has components (which need not be
            // vehicles at all).
            let size = match (summary.agents, summary.components) {
                (Some(n), _) => format!("{n} agents"),
                (None, Some(n)) => format!("{n} components"),
                (None, None) => "no components".into(),
            };
            say!(
                "{}: {size}, {} s simulated in {:.2} s ({:.1}x real time)",
                summary.scenario,
                summary.simulated_time_s,
                summary.wall_time_s,
                summary.real_time_factor,
            );
            for (j, (src, d)) in summary
                .sources
                .iter()
                .zip(&summary.centroid_distance_to_source)
                .enumerate()
            {
                say!(
                    "  source {} at ({:.2}, {:.2}, {:.2}): centroid of its {} agents {:.3} m away",
                    j + 1,
                    src[0],
                    src[1],
                    src[2],
                    summary.group_sizes.get(j).copied().unwrap_or(0),
                    d
                );
            }
            if let Some(l) = summary.lambda2_final {
                say!(
                    "  lambda2 = {l:.4} at the end (minimum {:.4}); closest pair over the run {:.3} m",
                    summary.lambda2_min.unwrap_or(f64::NAN),
                    summary.min_pairwise_distance
                );
            }
            if let Some(e) = summary.rms_tracking_error_after_10s {
                say!("  RMS tracking error after 10 s: {e:.4} m");
            }
            say!("  wrote {}", out.display());
            Ok(())
        }
        Command::Docs { models: true, .. } => {
            for m in &shoal::models::MODELS {
                println!("{} {} {}", m.identifier(), m.crate_name(), m.library());
            }
            Ok(())
        }
        Command::Docs { out, .. } => {
            // clap requires --out without --models.
            let out = out.unwrap_or_else(|| PathBuf::from("interface.md"));
            interface::write(&out)?;
            say!("wrote {}", out.display());
            Ok(())
        }
        #[cfg(not(feature = "simulate"))]
        Command::Simulate { .. } => Err(not_built("simulate", "simulate")),
        #[cfg(not(feature = "simulate"))]
        Command::Ssp { .. } => Err(not_built("ssp", "simulate")),
        #[cfg(feature = "simulate")]
        Command::Ssp {
            scenario,
            out,
            fmus,
            binaries,
            stop,
        } => {
            ssp::write_ssp(&scenario, &out, fmus.as_deref(), binaries.as_deref(), stop)?;
            say!("wrote {}", out.display());
            Ok(())
        }
    }
}

/// `shoal export --for SCENARIO [--describe]`.
#[cfg(feature = "simulate")]
fn export_for(
    scenario: &std::path::Path,
    out: PathBuf,
    binaries: Option<PathBuf>,
    describe: bool,
) -> CliResult<()> {
    let loaded = scenario::load(scenario).map_err(CliError::from)?;
    let opts = loaded.export_options(&out, binaries.as_deref());
    if describe {
        let text = serde_json::to_string(&opts).map_err(|source| CliError::Json {
            what: "export options as JSON".into(),
            source,
        })?;
        say!("{text}");
        return Ok(());
    }
    for path in export::export(&opts)? {
        say!("wrote {}", path.display());
    }
    Ok(())
}

#[cfg(not(feature = "simulate"))]
fn export_for(_: &std::path::Path, _: PathBuf, _: Option<PathBuf>, _: bool) -> CliResult<()> {
    Err(CliError::NoScenarios)
}

/// The error of a command whose cargo feature this build left out.
#[cfg(not(all(feature = "simulate", feature = "synthesize")))]
fn not_built(command: &'static str, feature: &'static str) -> CliError {
    CliError::NotBuilt { command, feature }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Before anything else runs (no thread, no unpacked FMU): a pythonfmu FMU needs libpython
    // loaded, which shoal gets by running itself again with LD_PRELOAD (python_host).
    // (A build without the master runs no FMU code in `check`: nothing to load.)
    #[cfg(feature = "simulate")]
    let python_fmus = match &cli.command {
        Command::Simulate { scenario, .. } => shoal::python_host::system_file_fmus(scenario),
        Command::Check { fmu, .. } => vec![fmu.clone()],
        _ => Vec::new(),
    };
    #[cfg(feature = "simulate")]
    if let Err(e) = shoal::python_host::ensure_libpython(&python_fmus) {
        shoal::interrupt::say_err(&format!("shoal: {e}"));
        // `check` goes on and reports the loader's own message; a run cannot.
        if !matches!(cli.command, Command::Check { .. }) {
            return ExitCode::from(CliError::from(e).exit_code());
        }
    }
    // Ctrl-C is honoured from here on by the commands that write results or FMUs: they stop
    // at their next safe point and clean up (a second Ctrl-C gives up on a hung FMU call).
    // The others keep the default: Ctrl-C ends them at once.
    if matches!(
        cli.command,
        Command::Export { .. } | Command::Simulate { .. } | Command::Ssp { .. }
    ) {
        shoal::interrupt::install();
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Not `eprintln!`: a full or closed stderr must not turn the error into a panic.
            shoal::interrupt::say_err(&format!("shoal: {e}"));
            ExitCode::from(e.exit_code())
        }
    }
}
