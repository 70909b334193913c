//! `shoal ssp SCENARIO -o FILE.ssp`: the scenario's system as an SSP 1.0 archive
//! (`SystemStructure.ssd` + `resources/*.fmu`) that fmpy, OSP libcosim and OMSimulator load.
//!
//! The SSD holds one component per master component, a connector for every connected input
//! and output and for every output the master records (`record`: fmpy's `simulate_ssp`
//! returns connectors only), the parameter values inline (`ssv:ParameterSet`; an enumeration
//! as its integer item value, since fmpy and libcosim set enumerations as integers), the
//! connections, the default experiment with `osp:FixedStepAlgorithm` (libcosim), and the
//! system's `oms:FixedStepMaster` annotation (OMSimulator).
//!
//! OMSimulator takes the SSD's, the system's and the components' names as identifiers
//! (`[A-Za-z][A-Za-z0-9_]*`) and fails on others, so they are written through
//! [`model_description::ssp::identifiers`] (`source-seeking-3d` -> `source_seeking_3d`), with
//! the original name as the `description` where it differs.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::{Path, PathBuf};

use model_description::VariableKind;
use model_description::ssp::{
    Component, Connection, Connections, Connector, ConnectorKind, Connectors, Elements,
    FMU_COMPONENT, Parameter, ParameterBinding, ParameterBindings, ParameterSet, ParameterValue,
    ParameterValues, Parameters, System, SystemStructureDescription, identifiers,
};

use crate::error::{CliError, CliResult};
use crate::interrupt;
use crate::master::fmu::{FmuFile, SetOp};
use crate::models::FmuPaths;
use crate::scenario;
pub use crate::ssp_error::SspError;

/// Each FMU file's name in the archive, `resources/` and its file name; of two files that
/// share a file name (`a/field.fmu`, `b/field.fmu`) the later, in the order the components
/// name them, gets a number (`resources/field-2.fmu`): the zip refused the duplicate entry and
/// the error blamed the output file. One file named by two paths is packed once.
fn archive_names<'a>(fmus: impl IntoIterator<Item = &'a Path>) -> BTreeMap<PathBuf, String> {
    let mut by_file: BTreeMap<PathBuf, String> = BTreeMap::new();
    let mut taken: BTreeSet<String> = BTreeSet::new();
    let mut names = BTreeMap::new();
    for path in fmus {
        let file = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_owned());
        let name = by_file.entry(file).or_insert_with(|| {
            let stem = path
                .file_stem()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
            let ext = path
                .extension()
                .map_or_else(String::new, |e| format!(".{}", e.to_string_lossy()));
            let name = (1..)
                .map(|k| match k {
                    1 => format!("resources/{stem}{ext}"),
                    k => format!("resources/{stem}-{k}{ext}"),
                })
                .find(|n| !taken.contains(n))
                .expect("some numbered name is free");
            taken.insert(name.clone());
            name
        });
        names.insert(path.to_owned(), name.clone());
    }
    names
}

/// Builds the SSD of a system whose FMU files are opened; `source` maps an FMU path to its
/// name inside the archive.
pub fn ssd_of(
    name: &str,
    system: &crate::master::System,
    open: &dyn Fn(&Path) -> Result<std::sync::Arc<FmuFile>, SspError>,
    source: &dyn Fn(&Path) -> String,
) -> Result<SystemStructureDescription, SspError> {
    if let Some(sig) = system.signals.first() {
        return Err(SspError::Signal {
            input: sig.to.to_string(),
        });
    }
    // Connectors: per component, its connected inputs and outputs and its recorded outputs,
    // in model-description order.
    let mut used: BTreeMap<&str, BTreeSet<(&str, ConnectorKind)>> = BTreeMap::new();
    for c in &system.connections {
        used.entry(&c.from.component)
            .or_default()
            .insert((&c.from.variable, ConnectorKind::Output));
        used.entry(&c.to.component)
            .or_default()
            .insert((&c.to.variable, ConnectorKind::Input));
    }
    for r in &system.record {
        used.entry(&r.component)
            .or_default()
            .insert((&r.variable, ConnectorKind::Output));
    }
    let originals: Vec<&str> = system.components.iter().map(|c| c.name.as_str()).collect();
    let ids = identifiers(&originals);
    let id_of: BTreeMap<&str, &str> = originals
        .iter()
        .copied()
        .zip(ids.iter().map(String::as_str))
        .collect();
    let id = |component: &str| -> Result<String, SspError> {
        id_of
            .get(component)
            .map(|s| (*s).to_owned())
            .ok_or_else(|| SspError::NoComponent {
                component: component.to_owned(),
            })
    };
    let mut components = Vec::new();
    for (spec, id) in system.components.iter().zip(&ids) {
        let file = open(&spec.fmu)?;
        let mut connectors: Vec<(usize, Connector)> = Vec::new();
        for (var, kind) in used.get(spec.name.as_str()).into_iter().flatten() {
            let v = file.variable(&spec.name, var)?;
            let connector = match v.kind {
                VariableKind::Real(_) => Connector::real(var, *kind),
                VariableKind::Integer(_) => Connector::integer(var, *kind),
                _ => {
                    return Err(SspError::ConnectorType {
                        component: spec.name.clone(),
                        variable: (*var).to_owned(),
                    });
                }
            };
            connectors.push((file.index_of(var).unwrap_or(usize::MAX), connector));
        }
        connectors.sort_by_key(|(i, _)| *i);
        let mut parameters = Vec::new();
        for (pname, value) in &spec.params {
            let op = file.compile(&spec.name, pname, value)?;
            // libcosim ignores FMI 2.0 Enumeration variables (with a warning); where the value is
            // the FMU's start value anyway (shoal exports the scenario's field kind as the start),
            // leaving it out keeps every tool on the same, explicit footing.
            if let (VariableKind::Enumeration(e), SetOp::Integer(_, i)) =
                (&file.variable(&spec.name, pname)?.kind, &op)
                && e.start == Some(*i)
            {
                continue;
            }
            parameters.push(Parameter {
                name: pname.clone(),
                value: match op {
                    SetOp::Real(_, x) => ParameterValue::Real { value: x },
                    SetOp::Integer(_, i) => ParameterValue::Integer {
                        value: i64::from(i),
                    },
                    SetOp::Boolean(_, b) => ParameterValue::Boolean { value: b },
                    SetOp::String(_, s) => ParameterValue::String {
                        value: s.to_string_lossy().into_owned(),
                    },
                },
            });
        }
        components.push(Component {
            name: id.clone(),
            description: (*id != spec.name).then(|| spec.name.clone()),
            kind: FMU_COMPONENT.into(),
            source: source(&spec.fmu),
            connectors: (!connectors.is_empty()).then(|| Connectors {
                connectors: connectors.into_iter().map(|(_, c)| c).collect(),
            }),
            parameter_bindings: (!parameters.is_empty()).then(|| ParameterBindings {
                bindings: vec![ParameterBinding {
                    values: ParameterValues {
                        set: ParameterSet {
                            version: "1.0".into(),
                            name: format!("{id}-parameters"),
                            parameters: Parameters { parameters },
                        },
                    },
                }],
            }),
        });
    }
    let connections = system
        .connections
        .iter()
        .map(|c| {
            Ok(Connection {
                start_element: id(&c.from.component)?,
                start_connector: c.from.variable.clone(),
                end_element: id(&c.to.component)?,
                end_connector: c.to.variable.clone(),
            })
        })
        .collect::<Result<Vec<_>, SspError>>()?;
    let e = system.experiment;
    let system_id = identifiers(&[name]).remove(0);
    let description = (system_id != name).then(|| name.to_owned());
    let mut ssd = SystemStructureDescription::new(
        &system_id,
        System {
            name: system_id.clone(),
            description: description.clone(),
            elements: Elements { components },
            connections: (!connections.is_empty()).then_some(Connections { connections }),
            annotations: None,
        },
    )
    .with_experiment(e.start, e.stop, e.step);
    ssd.description = description;
    Ok(ssd)
}

/// Writes the scenario's SSP archive atomically; `stop` (s, `--stop`) replaces the scenario's
/// stop time, checked as `shoal simulate` checks it.
pub fn write_ssp(
    scenario_path: &Path,
    out: &Path,
    fmus: Option<&Path>,
    binaries: Option<&Path>,
    stop: Option<f64>,
) -> CliResult<()> {
    let text = crate::regular_file::read_to_string(scenario_path)
        .map_err(|e| CliError::io(scenario_path, "cannot read", e))?;
    // shoal runs none of the steps: another tool does, with its own bounds.
    let limits = scenario::RunLimits::written(stop);
    let tmp_fmus;
    let (name, system) = if scenario::is_system_file(&text) {
        let ls = scenario::load_system_with(scenario_path, &limits).map_err(CliError::from)?;
        (ls.name, ls.system)
    } else {
        let loaded = scenario::load_with(scenario_path, &limits).map_err(CliError::from)?;
        let dir = match fmus {
            Some(d) => d.to_owned(),
            None => {
                tmp_fmus = tempfile::tempdir().map_err(|e| {
                    CliError::io(
                        std::env::temp_dir(),
                        "cannot create a temporary folder in",
                        e,
                    )
                })?;
                crate::simulate::export_for(&loaded, tmp_fmus.path(), binaries)?;
                tmp_fmus.path().to_owned()
            }
        };
        let paths = FmuPaths::in_dir(&dir);
        if let Some(missing) = loaded.missing_fmu(&paths) {
            return Err(CliError::Input {
                file: scenario_path.to_owned(),
                message: format!("{}: needs {}", scenario_path.display(), missing.display()),
            });
        }
        let system = loaded.system(&paths).map_err(CliError::from)?;
        (loaded.scenario.name.clone(), system)
    };
    let cache: std::cell::RefCell<BTreeMap<std::path::PathBuf, std::sync::Arc<FmuFile>>> =
        Default::default();
    let open = |p: &Path| -> Result<std::sync::Arc<FmuFile>, SspError> {
        if let Some(f) = cache.borrow().get(p) {
            return Ok(f.clone());
        }
        let f = std::sync::Arc::new(FmuFile::open(p)?);
        if f.is_fmi3() {
            // The SSD's connectors name scalars (`agent[1].x[1]`), which an FMI 3.0 FMU's
            // array variables do not have: another tool would not find them.
            return Err(SspError::Fmi3 { fmu: p.to_owned() });
        }
        cache.borrow_mut().insert(p.to_owned(), f.clone());
        Ok(f)
    };
    let names = archive_names(system.components.iter().map(|c| c.fmu.as_path()));
    let source = |p: &Path| names.get(p).cloned().unwrap_or_default();
    let ssd = ssd_of(&name, &system, &open, &source).map_err(|source| CliError::Ssp {
        file: scenario_path.to_owned(),
        source,
    })?;
    let xml = ssd.to_xml().map_err(|source| CliError::Xml {
        what: "SystemStructure.ssd".into(),
        source,
    })?;
    // Each archive entry once, from the first path that names it.
    let mut files: BTreeMap<&str, &Path> = BTreeMap::new();
    for (path, name) in &names {
        files.entry(name.as_str()).or_insert(path.as_path());
    }
    let unwritable = |e: &dyn std::fmt::Display| {
        CliError::io(out, "cannot write", std::io::Error::other(e.to_string()))
    };
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(|e| unwritable(&e))?;
    let tmp = tempfile::Builder::new()
        .prefix(".shoal-ssp.")
        .tempfile_in(parent)
        .map_err(|e| unwritable(&e))?;
    let _partial = interrupt::Partial::new(tmp.path());
    // Ctrl-C stops the writing before the next entry and before the rename: returning drops
    // `tmp`, which removes the partial archive.
    let interrupted = || CliError::InterruptedWriting {
        path: out.to_owned(),
    };
    let mut zip = zip::ZipWriter::new(tmp);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    zip.start_file("SystemStructure.ssd", options)
        .map_err(|e| unwritable(&e))?;
    zip.write_all(xml.as_bytes()).map_err(|e| unwritable(&e))?;
    for (name, f) in files {
        if interrupt::stop_requested() {
            return Err(interrupted());
        }
        let bytes = std::fs::read(f).map_err(|e| CliError::io(f, "cannot read", e))?;
        // FMUs are zip archives already: stored, not deflated again.
        let stored = options.compression_method(zip::CompressionMethod::Stored);
        zip.start_file(name, stored).map_err(|e| unwritable(&e))?;
        zip.write_all(&bytes).map_err(|e| unwritable(&e))?;
    }
    let tmp = zip.finish().map_err(|e| unwritable(&e))?;
    if interrupt::stop_requested() {
        return Err(interrupted());
    }
    tmp.persist(out).map_err(|e| unwritable(&e.error))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(out, std::fs::Permissions::from_mode(0o644));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fmus_of_one_file_name_get_distinct_archive_names() {
        let d = tempfile::tempdir().unwrap();
        for sub in ["a", "b", "c"] {
            std::fs::create_dir(d.path().join(sub)).unwrap();
        }
        let file = |p: &str| {
            let p = d.path().join(p);
            std::fs::write(&p, b"x").unwrap();
            p
        };
        let (a, b, c2) = (
            file("a/field.fmu"),
            file("b/field.fmu"),
            file("c/field-2.fmu"),
        );
        let again = d.path().join("b/../a/field.fmu");
        let auv = file("a/auv.fmu");
        let names = archive_names([&a, &b, &again, &c2, &auv].map(PathBuf::as_path));
        assert_eq!(names[&a], "resources/field.fmu");
        assert_eq!(names[&b], "resources/field-2.fmu");
        // The same file by another path: packed once.
        assert_eq!(names[&again], "resources/field.fmu");
        // A file named like a numbered one gets a name of its own.
        assert_eq!(names[&c2], "resources/field-2-2.fmu");
        assert_eq!(names[&auv], "resources/auv.fmu");
    }
}
