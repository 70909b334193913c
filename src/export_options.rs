//! What an export writes (`shoal export`'s options, a scenario's export): the input of every
//! model's export configuration in the registry (src/models.rs).

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::fmi_version::FmiVersion;
use fmu_field::FieldKind;

/// Most agents an export accepts (each agent adds tens of variables to every FMU).
pub const MAX_AGENTS: usize = 100_000;

/// What to export. As JSON (`shoal export --for SCENARIO --describe`) without the folders:
/// what makes two exports the same.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExportOptions {
    /// Output folder (created if missing).
    #[serde(skip)]
    pub out: PathBuf,
    /// The FMUs to write, by model identifier (a scenario's export: the models it uses); None:
    /// every model of the registry (`shoal export`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub models: Option<Vec<&'static str>>,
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

impl ExportOptions {
    /// The start overrides of the model `identifier` (none: its declared starts).
    pub fn starts_of(&self, identifier: &str) -> BTreeMap<String, serde_json::Value> {
        self.starts.get(identifier).cloned().unwrap_or_default()
    }
}
