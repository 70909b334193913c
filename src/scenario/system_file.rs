//! The generic system file: any FMUs, connected by name (`[[component]]`, `[[connection]]`),
//! read into a master [`System`] without a scenario's knowledge of field, flock and vehicles.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::master::{ComponentSpec, Connection, Coupling, InitialInputs, System, VarRef};
use crate::toml_lines::TomlLines;

use super::{
    ExperimentCfg, Rule, RunLimits, ScenarioError, check_experiment, check_finite, param, read,
};

/// Components a system file may make, copies included: as many as the vehicles of the largest
/// flock shoal exports ([`crate::export_options::MAX_AGENTS`]) and a few more. Counted before any is
/// built: `copies = 1000000000` built component records until the memory ran out.
pub const MAX_COMPONENTS: usize = crate::export_options::MAX_AGENTS + 100;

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

fn split_ref(s: &str, file: &Path, key: &'static str) -> Result<VarRef, ScenarioError> {
    s.split_once('.')
        .map(|(c, v)| VarRef::new(c, v))
        .ok_or_else(|| ScenarioError::Reference {
            file: file.to_owned(),
            key,
            value: s.to_owned(),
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
pub fn load_system(path: &Path) -> Result<LoadedSystem, ScenarioError> {
    load_system_with(path, &RunLimits::default())
}

/// [`load_system`] with the command line's stop time and step limit.
pub fn load_system_with(path: &Path, limits: &RunLimits) -> Result<LoadedSystem, ScenarioError> {
    let text = read(path)?;
    let mut f: SystemFile = toml::from_str(&text).map_err(|source| ScenarioError::Parse {
        file: path.to_owned(),
        source,
    })?;
    let lines = TomlLines::new(&text);
    check_finite(path, &lines)?;
    check_experiment(path, &lines, &mut f.experiment, limits)?;
    let base = path.parent().unwrap_or(Path::new("."));
    let mut total = 0usize;
    for (i, c) in f.component.iter().enumerate() {
        let key = format!("component[{}].copies", i + 1);
        let copies = match c.copies {
            Some(0) => {
                return Err(ScenarioError::Invalid {
                    file: path.to_owned(),
                    at: lines.key_at(&key),
                    rule: Box::new(Rule::NoCopies {
                        component: c.name.clone(),
                    }),
                });
            }
            Some(k) => k,
            None => 1,
        };
        total = total.saturating_add(copies);
        if total > MAX_COMPONENTS {
            let at = match c.copies {
                Some(_) => lines.key_at(&key),
                None => lines.key_at(&format!("component[{}].name", i + 1)),
            };
            return Err(ScenarioError::Invalid {
                file: path.to_owned(),
                at,
                rule: Box::new(Rule::TooManyComponents {
                    copies,
                    component: c.name.clone(),
                    total,
                }),
            });
        }
    }
    let mut components = Vec::with_capacity(total);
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
            // At least one (refused above otherwise).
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
        .collect::<Result<Vec<_>, ScenarioError>>()?;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn system(dir: &Path, copies: &str) -> PathBuf {
        let p = dir.join("s.toml");
        let text = format!(
            "name = \"s\"\n[experiment]\nstop = 1.0\nstep = 0.1\n\n[[component]]\nname = \"a\"\n\
             fmu = \"a.fmu\"\n\n[[component]]\nname = \"c\"\nfmu = \"c.fmu\"\ncopies = {copies}\n"
        );
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn copies_are_bounded_before_any_component_is_made() {
        let d = tempfile::tempdir().unwrap();
        // 1e9 copies built component records until the memory ran out.
        let t = std::time::Instant::now();
        let e = load_system(&system(d.path(), "1000000000")).unwrap_err();
        assert!(t.elapsed().as_secs_f64() < 1.0, "{:?}", t.elapsed());
        assert!(matches!(
            &e,
            ScenarioError::Invalid { rule, .. }
                if matches!(**rule, Rule::TooManyComponents { copies: 1_000_000_000, .. })
        ));
        let e = e.to_string();
        assert!(
            e.contains("s.toml: line 13: component[2].copies: 1000000000 (component c) makes 1000000001 components")
                && e.contains(&format!("more than the {MAX_COMPONENTS}")),
            "{e}"
        );
        let e = load_system(&system(d.path(), "0")).unwrap_err().to_string();
        assert!(
            e.contains("line 13: component[2].copies: 0 (component c)"),
            "{e}"
        );
        // Up to the bound, every copy is made.
        let max = (MAX_COMPONENTS - 1).to_string();
        let l = load_system(&system(d.path(), &max)).unwrap();
        assert_eq!(l.system.components.len(), MAX_COMPONENTS);
        assert_eq!(
            l.system.components[MAX_COMPONENTS - 1].name,
            format!("c{max}")
        );
        assert!(load_system(&system(d.path(), &MAX_COMPONENTS.to_string())).is_err());
    }
}
