//! The registry of shoal's FMUs: one entry per model crate says everything the command line
//! needs of it — identifier, crate and library, the export configuration and resources, the
//! fit check of `simulate --fmus`, its section of the interface page, and its wiring into a
//! scenario's system. `shoal export`, `docs`, `simulate`, `ssp` and the fit check read the
//! list; the Makefile and scripts/light-build.sh read the same crates from the root Cargo.toml's
//! `fmu-crates` (a test here keeps the two equal). ARCHITECTURE.md has the recipe for a new
//! model.

use std::path::PathBuf;

use fmu_core::{ExportConfig, Model};

use crate::error::{CliError, CliResult};
use crate::export::ExportOptions;
#[cfg(feature = "simulate")]
use crate::master::System;
use crate::package::FmuFiles;
#[cfg(feature = "simulate")]
use crate::scenario::{FmuPaths, Loaded};

mod auv;
mod current;
mod field;
mod flock;
mod reference;

pub use auv::{AUV, AUV_ID, auv_config, default_controllers};
#[cfg(feature = "simulate")]
pub use current::CurrentCfg;
pub use current::{CURRENT, CURRENT_ID};
pub use field::{FIELD, FIELD_ID, field_config};
pub use flock::{FLOCK, FLOCK_ID, flock_config};
pub use reference::{REFERENCE, REFERENCE_ID};

/// Every model shoal exports, in the order of the Cargo.toml list (and of an export folder's
/// FMUs, a system's components and the interface page's sections).
pub static MODELS: [&dyn Registered; 5] = [&FIELD, &FLOCK, &AUV, &REFERENCE, &CURRENT];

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
    fn wire(&self, loaded: &Loaded, fmus: &FmuPaths, system: &mut System) -> Result<(), String>;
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
    pub wire: fn(&Loaded, &FmuPaths, &mut System) -> Result<(), String>,
}

impl<M: Model> Registered for Entry<M> {
    fn identifier(&self) -> &'static str {
        M::INFO.identifier
    }

    fn crate_name(&self) -> &'static str {
        self.crate_name
    }

    fn config_json(&self, opts: &ExportOptions) -> CliResult<serde_json::Value> {
        serde_json::to_value((self.config)(opts)).map_err(|e| {
            CliError::Failed(format!(
                "{}.fmu: export configuration: {e}",
                self.identifier()
            ))
        })
    }

    fn prepare(&self, opts: &ExportOptions, dirs: &[PathBuf]) -> CliResult<FmuFiles> {
        let resources = (self.resources)(opts)?;
        crate::export::prepare(
            &(self.config)(opts),
            &self.library(),
            dirs,
            resources,
            opts.fmi,
        )
    }

    fn interface_section(&self, out: &mut String, opts: &ExportOptions) -> CliResult<()> {
        crate::interface::section(out, &(self.config)(opts))
    }

    #[cfg(feature = "simulate")]
    fn fit(&self, loaded: &Loaded) -> Option<Fit> {
        (self.fit)(loaded)
    }

    #[cfg(feature = "simulate")]
    fn wire(&self, loaded: &Loaded, fmus: &FmuPaths, system: &mut System) -> Result<(), String> {
        (self.wire)(loaded, fmus, system)
    }
}

/// The model of identifier `id`.
pub fn find(id: &str) -> Option<&'static dyn Registered> {
    MODELS.iter().copied().find(|m| m.identifier() == id)
}

/// The identifiers, in registry order (`field, flock, auv`).
pub fn identifiers() -> Vec<&'static str> {
    MODELS.iter().map(|m| m.identifier()).collect()
}

/// No resources besides config.json.
fn no_resources(_: &ExportOptions) -> CliResult<Resources> {
    Ok(Vec::new())
}

#[cfg(test)]
mod tests {
    use super::MODELS;

    /// The Makefile builds the crates of the root Cargo.toml's `fmu-crates`; shoal exports
    /// the registry's: they are the same list, in the same order.
    #[test]
    fn the_registry_is_the_cargo_toml_list() {
        let toml = include_str!("../Cargo.toml");
        let line = toml
            .lines()
            .find_map(|l| l.trim().strip_prefix("fmu-crates = ["))
            .expect("a one-line `fmu-crates = [...]` in the root Cargo.toml");
        let listed: Vec<&str> = line
            .trim_end_matches(']')
            .split(',')
            .map(|c| c.trim().trim_matches('"'))
            .filter(|c| !c.is_empty())
            .collect();
        let registered: Vec<&str> = MODELS.iter().map(|m| m.crate_name()).collect();
        assert_eq!(listed, registered);
    }

    #[test]
    fn identifiers_and_libraries_are_distinct() {
        let mut ids: Vec<&str> = MODELS.iter().map(|m| m.identifier()).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), MODELS.len());
        for m in MODELS {
            assert_eq!(m.library(), m.crate_name().replace('-', "_"));
        }
    }
}
