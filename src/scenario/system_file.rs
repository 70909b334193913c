//! The generic system file: any FMUs, connected by name (`[[component]]`, `[[connection]]`),
//! read into a master [`System`] without a scenario's knowledge of field, flock and vehicles.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::master::{ComponentSpec, Connection, Coupling, InitialInputs, System, VarRef};
use crate::toml_lines::TomlLines;

use super::{ExperimentCfg, RunLimits, check_experiment, check_finite, param};

/// A generic system file: any FMUs, connected by name (`[[component]]`, `[[connection]]`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemFile {
    /// Name (results carry it).
    pub name: String,
    /// Start, stop, step and coupling.
    pub experiment: ExperimentCfg,
    /// The components, in stepping order.
    pub component: Vec<ComponentCfg>,
    #[serde(default)]
    /// Output-to-input connections.
    pub connection: Vec<ConnectionCfg>,
    /// Outputs to record besides the connected ones, as `component.variable`.
    #[serde(default)]
    pub record: Vec<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// A `[[component]]`.
pub struct ComponentCfg {
    /// Instance name (or name prefix of its copies).
    pub name: String,
    /// The FMU, relative to the system file's folder.
    pub fmu: PathBuf,
    /// Copies of this component (`name1`..`nameK`, zero-padded): e.g. many vehicles.
    pub copies: Option<usize>,
    #[serde(default)]
    /// Parameter values by modelDescription name.
    pub params: BTreeMap<String, toml::Value>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// A `[[connection]]`.
pub struct ConnectionCfg {
    /// The output, `component.variable`.
    pub from: String,
    /// The input, `component.variable`.
    pub to: String,
}

/// True when the TOML text is a generic system file (it has `[[component]]` tables).
pub fn is_system_file(text: &str) -> bool {
    text.parse::<toml::Table>()
        .map(|t| t.contains_key("component"))
        .unwrap_or(false)
}

fn split_ref(s: &str, file: &Path, key: &str) -> Result<VarRef, String> {
    s.split_once('.')
        .map(|(c, v)| VarRef::new(c, v))
        .ok_or_else(|| {
            format!(
                "{}: {key} = {s:?}: expected component.variable",
                file.display()
            )
        })
}

/// A loaded system file.
#[derive(Debug, Clone)]
pub struct LoadedSystem {
    /// The system's name.
    pub name: String,
    /// The master's system.
    pub system: System,
    /// Its coupling.
    pub coupling: Coupling,
    /// Its initial inputs.
    pub initial: InitialInputs,
}

/// Reads a generic system file; errors name the file, the line and the key.
pub fn load_system(path: &Path) -> Result<LoadedSystem, String> {
    load_system_with(path, &RunLimits::default())
}

/// [`load_system`] with the command line's stop time and step limit.
pub fn load_system_with(path: &Path, limits: &RunLimits) -> Result<LoadedSystem, String> {
    let text = crate::regular_file::read_to_string(path)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let mut f: SystemFile =
        toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let lines = TomlLines::new(&text);
    check_finite(path, &lines)?;
    check_experiment(path, &lines, &mut f.experiment, limits)?;
    let base = path.parent().unwrap_or(Path::new("."));
    let mut components = Vec::new();
    for c in &f.component {
        let mut params = Vec::new();
        for (k, v) in &c.params {
            params.push((
                k.clone(),
                param(v, path, &format!("component {}.params.{k}", c.name))?,
            ));
        }
        let fmu = base.join(&c.fmu);
        match c.copies {
            None => components.push(ComponentSpec {
                name: c.name.clone(),
                fmu,
                params,
            }),
            Some(0) => {
                return Err(format!(
                    "{}: component {}: copies = 0",
                    path.display(),
                    c.name
                ));
            }
            Some(k) => {
                let width = k.to_string().len();
                for i in 1..=k {
                    components.push(ComponentSpec {
                        name: format!("{}{i:0width$}", c.name),
                        fmu: fmu.clone(),
                        params: params.clone(),
                    });
                }
            }
        }
    }
    let connections = f
        .connection
        .iter()
        .map(|c| {
            Ok(Connection {
                from: split_ref(&c.from, path, "connection.from")?,
                to: split_ref(&c.to, path, "connection.to")?,
            })
        })
        .collect::<Result<Vec<_>, String>>()?;
    let record = f
        .record
        .iter()
        .map(|r| split_ref(r, path, "record"))
        .collect::<Result<Vec<_>, _>>()?;
    let e = &f.experiment;
    Ok(LoadedSystem {
        name: f.name.clone(),
        system: System {
            components,
            connections,
            experiment: e.experiment(),
            record,
            signals: Vec::new(),
        },
        coupling: e.coupling,
        initial: e.initial_inputs,
    })
}
