//! `shoal synthesize`: one loop's gridded LPV H-infinity synthesis (the loops of
//! hippocampus-design, solved by lpv-synth), with progress,
//! the figures a designer checks, and the controller JSON auv.fmu reads.

use std::path::Path;

use hippocampus_design::{Config, Loop};
use indicatif::{ProgressBar, ProgressStyle};
use lpv_synth::{Progress, SynthError};

use crate::error::{CliError, CliResult};

/// `shoal synthesize`: designs `loop_name` (inner, outer or planar) from `config` (default: the paper's bandwidths) and writes the controller JSON to `out`.
pub fn synthesize(loop_name: &str, config: Option<&Path>, out: &Path) -> CliResult<()> {
    let lp: Loop = loop_name
        .parse()
        .map_err(|e: SynthError| CliError::option("--loop", loop_name, e.to_string()))?;
    let config: Config = match config {
        None => Config::default(),
        Some(path) => {
            let text = crate::regular_file::read_to_string(path).map_err(|source| {
                CliError::OptionFile {
                    option: "--config",
                    path: path.to_owned(),
                    source,
                }
            })?;
            serde_json::from_str(&text).map_err(|source| CliError::OptionJson {
                option: "--config",
                path: path.to_owned(),
                source,
            })?
        }
    };
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{prefix:>14} [{bar:30}] {pos}/{len} grid points {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut progress = |p: Progress| {
        bar.set_prefix(format!("{:?}", p.stage));
        bar.set_length(p.total as u64);
        bar.set_position(p.done as u64);
    };
    let result = hippocampus_design::synthesize(lp, &config, &mut progress);
    bar.finish_and_clear();
    let report = result.map_err(|source| CliError::Synthesis {
        loop_name: loop_name.to_owned(),
        source,
    })?;
    let json =
        serde_json::to_string_pretty(&report.controller).map_err(|source| CliError::Json {
            what: "controller JSON".into(),
            source,
        })?;
    crate::package::write_atomic(out, json.as_bytes())?;
    say!(
        "{} loop: gamma {:.4} (minimised {:.4}, backed off for a well-conditioned coupling, min eig {:.2e}); solver {}, {} iterations, solve {:.2} s, wall {:.2} s",
        report.loop_name,
        report.gamma,
        report.gamma_opt,
        report.coupling_min_eig,
        report.solver_status,
        report.iterations,
        report.solve_time_s,
        report.wall_time_s
    );
    say!(
        "{} grid points, controller order {}; worst grid point {:?} (rho = {:?}): closed-loop H-infinity norm {:.4}",
        report.grid_points,
        report.controller_order,
        report.worst_point.index,
        report.worst_point.rho,
        report.worst_point.norm
    );
    // The planar loop also reports the sampled-data checks of its discrete affine law.
    if let Some(worst) = report
        .sampled
        .iter()
        .max_by(|a, b| a.radius.total_cmp(&b.radius))
    {
        say!(
            "discrete K0 + rho K1 at Ts = {} s (ZOH endpoints, affine between): sampled-data loop stable at {} values of rho, largest spectral radius {:.6} (rho = {})",
            config.planar.ts,
            report.sampled.len(),
            worst.radius,
            worst.rho
        );
    }
    say!("wrote {}", out.display());
    Ok(())
}
