//! `shoal`: exports the swarm's FMUs, checks FMUs, and (as later parts land) synthesises
//! controllers and runs co-simulations.

mod check;
mod error;
mod export;
mod package;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::error::{CliError, CliResult};

#[derive(Parser)]
#[command(
    name = "shoal",
    version,
    about = "Source-seeking swarm of Hippocampus AUVs as FMI 2.0 Co-Simulation FMUs"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Write the FMUs (FMI 2.0 CS, linux64) into a folder.
    Export {
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Number of agents N: query points of field.fmu, agents of flock.fmu.
        #[arg(long, default_value_t = 20)]
        agents: usize,
        /// Default kind of field.fmu: quadratic (the paper's 3D field), gaussian (its planar
        /// field) or time_varying.
        #[arg(long)]
        field: Option<String>,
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
        /// Folder holding the FMU shared libraries (default: target/fmu/release beside shoal).
        #[arg(long)]
        binaries: Option<PathBuf>,
        /// Gridded LPV controllers for auv.fmu (JSON in the layout of the reference file);
        /// without it auv.fmu is not written.
        #[arg(long)]
        controller: Option<PathBuf>,
    },
    /// Validate an FMI 2.0 CS FMU: archive, modelDescription.xml, symbols, and a short run.
    Check {
        /// The .fmu file.
        fmu: PathBuf,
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
        } => {
            let mut starts: BTreeMap<String, BTreeMap<String, serde_json::Value>> = BTreeMap::new();
            for s in &set {
                let (fmu, name, value) = export::parse_set(s)?;
                starts.entry(fmu).or_default().insert(name, value);
            }
            let written = export::export(&export::ExportOptions {
                out,
                agents,
                field_kind: field,
                sources,
                dim,
                starts,
                binaries,
                controller,
            })?;
            for path in written {
                println!("wrote {}", path.display());
            }
            Ok(())
        }
        Command::Check { fmu } => {
            let report = check::check(&fmu)?;
            for n in &report.notes {
                println!("{}: {n}", fmu.display());
            }
            if report.problems.is_empty() {
                println!("{}: no problems found", fmu.display());
                Ok(())
            } else {
                for p in &report.problems {
                    eprintln!("{}: {p}", fmu.display());
                }
                Err(CliError::Failed(format!(
                    "{}: {} problem(s)",
                    fmu.display(),
                    report.problems.len()
                )))
            }
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("shoal: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
