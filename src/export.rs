//! `shoal export`: writes the FMUs of docs/design.md §3 into a folder.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use fmu_auv::fmu::{AuvConfig, AuvFmu, CONTROLLER_FILE};
use fmu_core::ExportConfig;
use fmu_field::{FieldConfig, FieldFmu};
use fmu_flock::{FlockConfig, FlockFmu};

use crate::error::{CliError, CliResult};
pub use crate::package::FmiVersion;
use crate::package::{binary_dirs, check_interrupt, find_binary, fmu_files, write_fmu};

/// field.fmu's kind: its item names are written once, in fmu-field's enumeration.
pub use fmu_field::FieldKind;

/// Parses a field kind by its item name (`--field gaussian`).
pub fn parse_field_kind(name: &str) -> Result<FieldKind, crate::package::UnknownFieldKind> {
    use fmu_core::Item as _;
    FieldKind::from_name(name).ok_or_else(|| crate::package::UnknownFieldKind { name: name.into() })
}

/// The FMUs an export writes, by model identifier.
pub const FMUS: [&str; 3] = ["field", "flock", "auv"];

/// Most agents an export accepts (each agent adds tens of variables to every FMU).
pub const MAX_AGENTS: usize = 100_000;

/// What to export. As JSON (`shoal export --for SCENARIO --describe`) without the folders:
/// what makes two exports the same.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExportOptions {
    /// Output folder (created if missing).
    #[serde(skip)]
    pub out: PathBuf,
    /// Number of agents N: query points of field.fmu, agents of flock.fmu.
    pub agents: usize,
    /// Default kind of field.fmu (its `kind` start value); None keeps the FMU's (quadratic).
    pub field_kind: Option<FieldKind>,
    /// Number of Gaussian sources in field.fmu.
    pub sources: usize,
    /// 3, or 2 for the planar scenario (flock.fmu ignores z).
    pub dim: usize,
    /// Start overrides per FMU identifier: `field` -> name -> value.
    pub starts: BTreeMap<String, BTreeMap<String, serde_json::Value>>,
    /// Folder holding the FMU shared libraries; None: the default folders beside shoal.
    #[serde(skip)]
    pub binaries: Option<PathBuf>,
    /// Gridded LPV controller file for auv.fmu (the reference file's JSON layout).
    pub controller: Option<PathBuf>,
    /// The standard of the FMUs (`--fmi 2|3`).
    pub fmi: FmiVersion,
}

/// Reads and validates a controller file; the error names the file and what is wrong in it.
fn read_controller(path: &Path) -> CliResult<Vec<u8>> {
    let bad = |e: &dyn std::fmt::Display| CliError::Input {
        file: path.to_owned(),
        message: format!("--controller {}: {e}", path.display()),
    };
    let bytes = crate::regular_file::read(path).map_err(|e| bad(&e))?;
    let text = std::str::from_utf8(&bytes).map_err(|_| bad(&"not UTF-8 text"))?;
    fmu_auv::vehicle::ControllerSet::at_default_periods(text).map_err(|e| bad(&e))?;
    Ok(bytes)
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
        if !FMUS.contains(&fmu.as_str()) {
            return Err(CliError::option(
                "--set",
                format!("{fmu}:..."),
                format!("unknown FMU {fmu:?} (one of {})", FMUS.join(", ")),
            ));
        }
    }
    check_out_dir(&opts.out)?;
    let dirs = binary_dirs(opts.binaries.as_deref());

    let field = field_config(opts);
    let flock = flock_config(opts);
    // Every FMU is prepared (start values checked, binaries found) before any is written, so a
    // bad argument leaves the folder as it was. field.fmu and flock.fmu grow with the agents
    // (about 1 GB of XML and documentation each at 100,000): they are built side by side.
    let (field_files, flock_files) = std::thread::scope(|s| {
        let field = s.spawn(|| prepare(&field, "fmu_field", &dirs, vec![], opts.fmi));
        let flock = prepare(&flock, "fmu_flock", &dirs, vec![], opts.fmi);
        (joined(field), flock)
    });
    let mut packages = vec![field_files?, flock_files?];
    let controller = match &opts.controller {
        Some(path) => read_controller(path)?,
        None => default_controllers()?,
    };
    let auv = auv_config(opts);
    packages.push(prepare(
        &auv,
        "fmu_auv",
        &dirs,
        vec![(CONTROLLER_FILE.to_owned(), controller)],
        opts.fmi,
    )?);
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

/// What field.fmu's `resources/config.json` holds for `opts`.
pub fn field_config(opts: &ExportOptions) -> ExportConfig<FieldFmu> {
    let mut field = ExportConfig::<FieldFmu> {
        model: FieldConfig {
            agents: opts.agents,
            sources: opts.sources,
        },
        start: opts.starts.get("field").cloned().unwrap_or_default(),
    };
    if let Some(kind) = &opts.field_kind {
        field.start.insert(
            "kind".into(),
            serde_json::Value::String(fmu_core::Item::name(*kind).into()),
        );
    }
    field
}

/// What flock.fmu's `resources/config.json` holds for `opts`.
pub fn flock_config(opts: &ExportOptions) -> ExportConfig<FlockFmu> {
    ExportConfig::<FlockFmu> {
        model: FlockConfig {
            agents: opts.agents,
            dim: opts.dim,
            ..FlockConfig::default()
        },
        start: opts.starts.get("flock").cloned().unwrap_or_default(),
    }
}

/// What auv.fmu's `resources/config.json` holds for `opts`.
pub fn auv_config(opts: &ExportOptions) -> ExportConfig<AuvFmu> {
    ExportConfig::<AuvFmu> {
        model: AuvConfig {},
        start: opts.starts.get("auv").cloned().unwrap_or_default(),
    }
}

/// shoal's own controllers, the output of `shoal synthesize --loop inner|outer|planar` with the
/// defaults as committed in `controllers/` (tests/python/test_controller_behaviour.py synthesises
/// them again and compares what they do), in the layout of the reference file.
pub fn default_controllers() -> CliResult<Vec<u8>> {
    let part = |name: &str, text: &str| -> CliResult<serde_json::Value> {
        serde_json::from_str(text).map_err(|source| CliError::BuiltInJson {
            name: name.into(),
            source,
        })
    };
    let doc = serde_json::json!({
        "about": "shoal's own controllers (lpv-synth, `shoal synthesize` with the default configuration): inner = gridded LPV attitude loop over theta, p, q, r; outer = body-axes handle-point position loop (frame body); planar_unicycle = affine discrete LPV K0 + rho K1",
        "inner": part("inner", fmu_auv::shipped::INNER)?,
        "outer": part("outer", fmu_auv::shipped::OUTER)?,
        "planar_unicycle": part("planar", fmu_auv::shipped::PLANAR)?,
    });
    let text = serde_json::to_string_pretty(&doc).map_err(|source| CliError::Json {
        what: "controller JSON".into(),
        source,
    })?;
    fmu_auv::vehicle::ControllerSet::at_default_periods(&text).map_err(CliError::BuiltIn)?;
    Ok(text.into_bytes())
}

fn prepare<M: fmu_core::Model>(
    config: &ExportConfig<M>,
    library: &str,
    dirs: &[PathBuf],
    resources: Vec<(String, Vec<u8>)>,
    fmi: FmiVersion,
) -> CliResult<crate::package::FmuFiles> {
    let id = M::INFO.identifier;
    check_interrupt()?;
    config
        .declare()
        .map_err(|source| CliError::Declaration { fmu: id, source })?;
    fmu_files(config, find_binary(library, dirs, fmi)?, resources, fmi)
}
