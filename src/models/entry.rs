//! A registry entry: what the registry's users call on every model ([`Registered`]), and the
//! generic entry of one model type ([`Entry`]) that provides it.

#[cfg(feature = "simulate")]
use std::collections::BTreeMap;
use std::path::PathBuf;

use fmu_core::{ExportConfig, Model};

use crate::error::{CliError, CliResult};
use crate::export_options::ExportOptions;
#[cfg(feature = "simulate")]
use crate::master::System;
use crate::package::FmuFiles;
#[cfg(feature = "simulate")]
use crate::scenario::{Loaded, ScenarioError};

/// Files packed into an FMU's `resources/` besides config.json: (name, bytes).
pub type Resources = Vec<(String, Vec<u8>)>;

/// What the fit check compares for one model of a scenario.
#[cfg(feature = "simulate")]
pub struct Fit {
    /// The component of the scenario's system that runs the FMU (its parameters set there are
    /// not required to match the FMU's start values).
    pub component: String,
    /// Keys of the export configuration's `model` that this scenario does not depend on.
    pub ignore: &'static [&'static str],
}

/// One model, whatever its Rust type: what the registry's users call.
pub trait Registered: Sync {
    /// The model identifier (`field`): the FMU's file stem, its component's name in a scenario
    /// and the FMU of `--set field:NAME=VALUE`.
    fn identifier(&self) -> &'static str;
    /// The crate (`fmu-field`).
    fn crate_name(&self) -> &'static str;
    /// The shared library's stem (`fmu_field`: `libfmu_field.so`).
    fn library(&self) -> String {
        self.crate_name().replace('-', "_")
    }
    /// What the FMU's `resources/config.json` holds for `opts`, as JSON.
    fn config_json(&self, opts: &ExportOptions) -> CliResult<serde_json::Value>;
    /// The FMU's files for `opts`, checked (start values, binary, resources) but not written.
    fn prepare(&self, opts: &ExportOptions, dirs: &[PathBuf]) -> CliResult<FmuFiles>;
    /// Appends the model's section of the interface page (`shoal docs`).
    fn interface_section(&self, out: &mut String, opts: &ExportOptions) -> CliResult<()>;
    /// What the fit check compares, when the scenario uses this model.
    #[cfg(feature = "simulate")]
    fn fit(&self, loaded: &Loaded) -> Option<Fit>;
    /// Adds the model's components, connections and recorded outputs to the scenario's system
    /// (the components in registry order, so a later model may connect to an earlier one).
    #[cfg(feature = "simulate")]
    fn wire(
        &self,
        loaded: &Loaded,
        fmus: &FmuPaths,
        system: &mut System,
    ) -> Result<(), ScenarioError>;
}

/// A registry entry for the model type `M`: its crate and the functions that differ between
/// models.
pub struct Entry<M: Model> {
    /// The crate's name (each model crate's `CRATE`).
    pub crate_name: &'static str,
    /// The export configuration for the options.
    pub config: fn(&ExportOptions) -> ExportConfig<M>,
    /// Files packed into `resources/` besides config.json (auv.fmu's controllers).
    pub resources: fn(&ExportOptions) -> CliResult<Resources>,
    /// See [`Registered::fit`].
    #[cfg(feature = "simulate")]
    pub fit: fn(&Loaded) -> Option<Fit>,
    /// See [`Registered::wire`].
    #[cfg(feature = "simulate")]
    pub wire: fn(&Loaded, &FmuPaths, &mut System) -> Result<(), ScenarioError>,
}

impl<M: Model> Registered for Entry<M> {
    fn identifier(&self) -> &'static str {
        M::INFO.identifier
    }

    fn crate_name(&self) -> &'static str {
        self.crate_name
    }

    fn config_json(&self, opts: &ExportOptions) -> CliResult<serde_json::Value> {
        serde_json::to_value((self.config)(opts)).map_err(|source| CliError::Json {
            what: format!("{}.fmu: export configuration", self.identifier()),
            source,
        })
    }

    fn prepare(&self, opts: &ExportOptions, dirs: &[PathBuf]) -> CliResult<FmuFiles> {
        let resources = (self.resources)(opts)?;
        crate::package::prepare(
            &(self.config)(opts),
            &self.library(),
            dirs,
            resources,
            opts.fmi,
        )
    }

    fn interface_section(&self, out: &mut String, opts: &ExportOptions) -> CliResult<()> {
        crate::interface_section::section(out, &(self.config)(opts))
    }

    #[cfg(feature = "simulate")]
    fn fit(&self, loaded: &Loaded) -> Option<Fit> {
        (self.fit)(loaded)
    }

    #[cfg(feature = "simulate")]
    fn wire(
        &self,
        loaded: &Loaded,
        fmus: &FmuPaths,
        system: &mut System,
    ) -> Result<(), ScenarioError> {
        (self.wire)(loaded, fmus, system)
    }
}

/// No resources besides config.json.
pub(super) fn no_resources(_: &ExportOptions) -> CliResult<Resources> {
    Ok(Vec::new())
}

/// Where the FMUs of a system are, by model identifier.
#[cfg(feature = "simulate")]
#[derive(Debug, Clone, Default)]
pub struct FmuPaths(pub(crate) BTreeMap<String, PathBuf>);

#[cfg(feature = "simulate")]
impl FmuPaths {
    /// The same, with the FMU of `identifier` at `path` instead.
    pub fn with(mut self, identifier: &str, path: PathBuf) -> Self {
        self.0.insert(identifier.to_owned(), path);
        self
    }

    /// The FMU of the model `identifier` (a relative `identifier.fmu` for a model it was not
    /// given).
    pub fn get(&self, identifier: &str) -> PathBuf {
        self.0
            .get(identifier)
            .cloned()
            .unwrap_or_else(|| PathBuf::from(format!("{identifier}.fmu")))
    }
}
