//! `shoal export`: writes the FMUs of docs/design.md §3 into a folder.

use std::path::{Path, PathBuf};

use crate::error::{CliError, CliResult};
pub use crate::export_options::{ExportOptions, MAX_AGENTS};
pub use crate::fmi_version::FmiVersion;
use crate::models;
pub use crate::models::{auv_config, default_controllers, field_config, flock_config};
use crate::package::{binary_dirs, write_fmu};

/// field.fmu's kind: its item names are written once, in fmu-field's enumeration.
pub use fmu_field::FieldKind;

/// Parses a field kind by its item name (`--field gaussian`).
pub fn parse_field_kind(name: &str) -> Result<FieldKind, crate::package::UnknownFieldKind> {
    use fmu_core::Item as _;
    FieldKind::from_name(name).ok_or_else(|| crate::package::UnknownFieldKind { name: name.into() })
}

/// `--only`'s identifiers as the registry spells them (`None`: every model); an identifier
/// the registry does not have is refused, naming it and the ones there are.
pub fn parse_only(only: &[String]) -> CliResult<Option<Vec<&'static str>>> {
    if only.is_empty() {
        return Ok(None);
    }
    only.iter()
        .map(|id| {
            crate::models::find(id)
                .map(|m| m.identifier())
                .ok_or_else(|| {
                    CliError::option(
                        "--only",
                        format!("{id:?}"),
                        format!(
                            "not a model; the models are {}",
                            crate::models::identifiers().join(", ")
                        ),
                    )
                })
        })
        .collect::<CliResult<Vec<_>>>()
        .map(Some)
}

/// Parses `fmu:name=value` (value as JSON, or as a plain string when it is not JSON).
pub fn parse_set(text: &str) -> CliResult<(String, String, serde_json::Value)> {
    let bad = || {
        CliError::option(
            "--set",
            format!("{text:?}"),
            "expected FMU:NAME=VALUE, e.g. field:quadratic.centre[1]=2.5",
        )
    };
    let (fmu, rest) = text.split_once(':').ok_or_else(bad)?;
    let (name, value) = rest.split_once('=').ok_or_else(bad)?;
    let value =
        serde_json::from_str(value).unwrap_or_else(|_| serde_json::Value::String(value.into()));
    Ok((fmu.to_owned(), name.to_owned(), value))
}

fn check_out_dir(out: &Path) -> CliResult<()> {
    std::fs::create_dir_all(out)
        .map_err(|e| CliError::io(out, "cannot create the output folder", e))?;
    let probe = tempfile::tempfile_in(out);
    probe
        .map(drop)
        .map_err(|e| CliError::io(out, "the output folder is not writable", e))
}

/// Writes field.fmu (and the other FMUs as they exist) into `opts.out`; returns the paths.
pub fn export(opts: &ExportOptions) -> CliResult<Vec<PathBuf>> {
    if opts.agents == 0 || opts.agents > MAX_AGENTS {
        return Err(CliError::option(
            "--agents",
            opts.agents,
            format!("must be between 1 and {MAX_AGENTS}"),
        ));
    }
    if opts.dim != 2 && opts.dim != 3 {
        return Err(CliError::option("--dim", opts.dim, "must be 2 or 3"));
    }
    if opts.sources == 0 || opts.sources > 1000 {
        return Err(CliError::option(
            "--sources",
            opts.sources,
            "must be between 1 and 1000",
        ));
    }
    for fmu in opts.starts.keys() {
        if models::find(fmu).is_none() {
            return Err(CliError::option(
                "--set",
                format!("{fmu}:..."),
                format!(
                    "unknown FMU {fmu:?} (one of {})",
                    models::identifiers().join(", ")
                ),
            ));
        }
    }
    check_out_dir(&opts.out)?;
    let dirs = binary_dirs(opts.binaries.as_deref());

    // Every FMU is prepared (start values checked, binaries found) before any is written, so a
    // bad argument leaves the folder as it was. field.fmu and flock.fmu grow with the agents
    // (about 1 GB of XML and documentation each at 100,000): the models are built side by side.
    let prepared: Vec<CliResult<crate::package::FmuFiles>> = std::thread::scope(|s| {
        let builders: Vec<_> = models::MODELS
            .iter()
            .filter(|m| {
                opts.models
                    .as_ref()
                    .is_none_or(|ms| ms.contains(&m.identifier()))
            })
            .map(|m| s.spawn(|| m.prepare(opts, &dirs)))
            .collect();
        builders.into_iter().map(joined).collect()
    });
    let packages = prepared.into_iter().collect::<CliResult<Vec<_>>>()?;
    std::thread::scope(|s| {
        let writers: Vec<_> = packages
            .iter()
            .map(|p| s.spawn(|| write_fmu(&opts.out, p)))
            .collect();
        writers.into_iter().map(joined).collect()
    })
}

/// The result of a scoped thread; a panic in it is re-raised here, as if it ran inline.
fn joined<T>(handle: std::thread::ScopedJoinHandle<'_, T>) -> T {
    handle
        .join()
        .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
}
