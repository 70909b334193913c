//! Writing an FMU archive: modelDescription.xml, the binary, resources and documentation, all
//! generated from the model's table, written atomically (temporary file, then rename).

use std::io::Write;
use std::path::{Path, PathBuf};

use fmu_core::{ExportConfig, Model};

use crate::error::{CliError, CliResult, WriteFailure};
use crate::fmi_version::{FMI3_PLATFORM, FmiVersion};

/// A `--field` value that names no kind of field.fmu.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{name:?}: one of {}", field_kinds())]
pub struct UnknownFieldKind {
    /// The value given.
    pub name: String,
}

/// field.fmu's kinds, comma-separated.
fn field_kinds() -> String {
    use fmu_core::Item as _;
    let items: Vec<&str> = fmu_field::FieldKind::ITEMS
        .iter()
        .map(|(n, _)| *n)
        .collect();
    items.join(", ")
}

/// The files of one FMU, by their path inside the archive.
pub struct FmuFiles {
    pub identifier: &'static str,
    pub files: Vec<(String, Vec<u8>)>,
}

/// Where the FMU shared libraries are looked for, in order.
pub fn binary_dirs(explicit: Option<&Path>) -> Vec<PathBuf> {
    if let Some(d) = explicit {
        return vec![d.to_path_buf()];
    }
    let mut dirs = Vec::new();
    if let Some(env) = std::env::var_os("SHOAL_FMU_BINARIES") {
        dirs.push(PathBuf::from(env));
    }
    if let Some(exe_dir) = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
    {
        // `make fmus` builds the cdylibs into target/fmu/<profile>, beside target/<profile>.
        if let (Some(target), Some(profile)) = (exe_dir.parent(), exe_dir.file_name()) {
            dirs.push(target.join("fmu").join(profile));
            dirs.push(target.join("fmu").join("release"));
        }
        // The wheel (pyproject.toml) installs shoal into <prefix>/bin and the binaries into
        // <prefix>/share/shoal/fmu, in a venv, a `--user` install or a system prefix alike.
        if let Some(prefix) = exe_dir.parent() {
            dirs.push(prefix.join("share").join("shoal").join("fmu"));
        }
        dirs.push(exe_dir);
    }
    dirs
}

/// Finds `lib<crate>.so` and checks, without loading it, that it exports every function of
/// the standard `fmi` (FMI 2.0: 34; FMI 3.0: 75, see [`fmu_core::Fmi3Func`]).
pub fn find_binary(crate_lib: &str, dirs: &[PathBuf], fmi: FmiVersion) -> CliResult<Vec<u8>> {
    let file = format!("lib{crate_lib}.so");
    let Some(path) = dirs.iter().map(|d| d.join(&file)).find(|p| p.is_file()) else {
        return Err(CliError::NoBinary {
            file,
            searched: dirs.to_vec(),
        });
    };
    let bytes = crate::regular_file::read(&path).map_err(|source| CliError::BinaryRead {
        path: path.clone(),
        source,
    })?;
    let (missing, all) = match fmi {
        FmiVersion::Fmi2 => (crate::symbols::missing_fmi2_functions(&bytes), 34),
        FmiVersion::Fmi3 => (
            crate::symbols::missing_fmi3_functions(&bytes),
            fmu_core::Fmi3Func::ALL.len(),
        ),
    };
    let missing = missing.map_err(|source| CliError::Binary {
        path: path.clone(),
        source,
    })?;
    if !missing.is_empty() {
        return Err(CliError::BinaryIncomplete {
            path,
            all,
            fmi,
            missing,
        });
    }
    Ok(bytes)
}

/// The files of `M`'s FMU for `config` in the standard `fmi`, with the binary and any extra
/// resources. Both standards pack the same binary, resources and documentation (the FMI 2.0
/// tables, whose scalars are the FMI 3.0 arrays' elements in order); they differ in
/// modelDescription.xml and the binary's folder.
pub fn fmu_files<M: Model>(
    config: &ExportConfig<M>,
    binary: Vec<u8>,
    extra_resources: Vec<(String, Vec<u8>)>,
    fmi: FmiVersion,
) -> CliResult<FmuFiles> {
    let id = M::INFO.identifier;
    let refused = |source| CliError::Declaration { fmu: id, source };
    let (md, table) = fmu_core::model_description::<M>(config).map_err(refused)?;
    let invalid = |problems: Vec<model_description::Problem>| CliError::InvalidDescription {
        fmu: id,
        fmi,
        problems,
    };
    let (xml, binary_path) = match fmi {
        FmiVersion::Fmi2 => {
            let problems = model_description::validate(&md);
            if !problems.is_empty() {
                return Err(invalid(problems));
            }
            let xml = md.to_xml();
            (xml, format!("binaries/linux64/{id}.so"))
        }
        FmiVersion::Fmi3 => {
            let md3 = fmu_core::describe3::<M>(config, &table).map_err(refused)?;
            let problems = model_description::validate3(&md3);
            if !problems.is_empty() {
                return Err(invalid(problems));
            }
            let xml = md3.to_xml();
            (xml, format!("binaries/{FMI3_PLATFORM}/{id}.so"))
        }
    };
    let xml = xml.map_err(|source| CliError::Xml {
        what: format!("{id}.fmu"),
        source,
    })?;
    let config_json = serde_json::to_vec_pretty(config).map_err(|source| CliError::Json {
        what: format!("{id}.fmu: config"),
        source,
    })?;
    let mut files = vec![
        ("modelDescription.xml".to_owned(), xml.into_bytes()),
        (binary_path, binary),
        (
            format!("resources/{}", fmu_core::resources::CONFIG_FILE),
            config_json,
        ),
        (
            "documentation/index.html".to_owned(),
            fmu_core::docs::html(&md, &table, "").into_bytes(),
        ),
    ];
    files.extend(
        extra_resources
            .into_iter()
            .map(|(name, bytes)| (format!("resources/{name}"), bytes)),
    );
    Ok(FmuFiles {
        identifier: id,
        files,
    })
}

/// Writes `bytes` to `path` atomically (temporary file in the same folder, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> CliResult<()> {
    let fail = |e: std::io::Error| CliError::unwritable(path)(e.into());
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(fail)?;
    tmp.write_all(bytes).map_err(fail)?;
    tmp.persist(path).map_err(|e| fail(e.error))?;
    Ok(())
}

/// Err after a Ctrl-C: an export stops before its next step, leaving no partial file.
pub fn check_interrupt() -> CliResult<()> {
    if crate::interrupt::stop_requested() {
        return Err(CliError::InterruptedExport);
    }
    Ok(())
}

/// Entries larger than this [bytes] are deflated at the fastest level.
const FAST_DEFLATE_ABOVE: usize = 8 << 20;

/// Writes the archive to `dir/<identifier>.fmu` atomically: an error leaves no partial file.
pub fn write_fmu(dir: &Path, fmu: &FmuFiles) -> CliResult<PathBuf> {
    let target = dir.join(format!("{}.fmu", fmu.identifier));
    let unwritable = |e: WriteFailure| CliError::unwritable(&target)(e);
    let tmp = tempfile::Builder::new()
        .prefix(&format!(".{}.fmu.", fmu.identifier))
        .tempfile_in(dir)
        .map_err(|e| unwritable(e.into()))?;
    let mut zip = zip::ZipWriter::new(tmp);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    for (name, bytes) in &fmu.files {
        // Ctrl-C: returning drops `tmp`, which removes the partial file.
        check_interrupt()?;
        let opts = if name.starts_with("binaries/") {
            options.unix_permissions(0o755)
        } else {
            options
        };
        // The XML and documentation of a large swarm run to hundreds of MB of repetitive text:
        // the fastest level deflates them about three times faster, for a few per cent of size.
        let opts = if bytes.len() > FAST_DEFLATE_ABOVE {
            opts.compression_level(Some(1))
        } else {
            opts
        };
        zip.start_file(name.as_str(), opts)
            .map_err(|e| unwritable(e.into()))?;
        zip.write_all(bytes).map_err(|e| unwritable(e.into()))?;
    }
    let tmp = zip.finish().map_err(|e| unwritable(e.into()))?;
    tmp.as_file().sync_all().map_err(|e| unwritable(e.into()))?;
    tmp.persist(&target)
        .map_err(|e| unwritable(e.error.into()))?;
    // tempfile creates 0600; an FMU is an ordinary file others may read.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o644));
    }
    Ok(target)
}

/// One FMU's files for `config`, checked but not written.
pub(crate) fn prepare<M: Model>(
    config: &ExportConfig<M>,
    library: &str,
    dirs: &[PathBuf],
    resources: Vec<(String, Vec<u8>)>,
    fmi: FmiVersion,
) -> CliResult<FmuFiles> {
    let id = M::INFO.identifier;
    check_interrupt()?;
    config
        .declare()
        .map_err(|source| CliError::Declaration { fmu: id, source })?;
    fmu_files(config, find_binary(library, dirs, fmi)?, resources, fmi)
}
