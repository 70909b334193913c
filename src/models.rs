//! The registry of shoal's FMUs: one entry per model crate says everything the command line
//! needs of it — identifier, crate and library, the export configuration and resources, the
//! fit check of `simulate --fmus`, its section of the interface page, and its wiring into a
//! scenario's system. `shoal export`, `docs`, `simulate`, `ssp` and the fit check read the
//! list; the Makefile and scripts/light-build.sh read the same crates from the root Cargo.toml's
//! `fmu-crates` (a test here keeps the two equal). ARCHITECTURE.md has the recipe for a new
//! model.

#[cfg(feature = "simulate")]
use std::path::Path;

#[cfg(feature = "simulate")]
use crate::export_options::ExportOptions;

#[cfg(feature = "simulate")]
use crate::master::System;
#[cfg(feature = "simulate")]
use crate::scenario::{Loaded, ScenarioError, VehicleModel};

mod auv;
mod current;
mod entry;
mod field;
mod flock;
mod reference;
mod swarm;

pub use auv::{AUV, AUV_ID, auv_config, default_controllers};
pub use current::{CURRENT, CURRENT_ID};
pub use entry::{Entry, Registered, Resources};
#[cfg(feature = "simulate")]
pub use entry::{Fit, FmuPaths};
pub use field::{FIELD, FIELD_ID, field_config};
pub use flock::{FLOCK, FLOCK_ID, flock_config};
pub use reference::{REFERENCE, REFERENCE_ID};
#[cfg(feature = "simulate")]
pub use swarm::share_threads;
pub use swarm::{SWARM, SWARM_ID, swarm_config};

/// Every model shoal exports, in the order of the Cargo.toml list (and of an export folder's
/// FMUs, a system's components and the interface page's sections).
pub static MODELS: [&dyn Registered; 6] = [&FIELD, &FLOCK, &AUV, &REFERENCE, &CURRENT, &SWARM];

#[cfg(feature = "simulate")]
impl FmuPaths {
    /// Every model's FMU as `shoal export` writes them into `dir` (`dir/field.fmu`, ...).
    pub fn in_dir(dir: &Path) -> Self {
        FmuPaths(
            MODELS
                .iter()
                .map(|m| {
                    (
                        m.identifier().to_owned(),
                        dir.join(format!("{}.fmu", m.identifier())),
                    )
                })
                .collect(),
        )
    }
}

#[cfg(feature = "simulate")]
impl Loaded {
    /// The export this scenario needs: the models it uses (what `shoal simulate` writes into
    /// OUT/fmu, and what `--fmus DIR` must match).
    pub fn export_options(&self, out: &Path, binaries: Option<&Path>) -> ExportOptions {
        let s = &self.scenario;
        ExportOptions {
            out: out.to_owned(),
            models: Some(
                MODELS
                    .iter()
                    .filter(|m| m.fit(self).is_some())
                    .map(|m| m.identifier())
                    .collect(),
            ),
            agents: s.agents,
            field_kind: s.field.as_ref().map(|f| f.kind),
            sources: self.field_sources(),
            dim: s.dim,
            starts: self.export_starts(),
            binaries: binaries.map(Path::to_owned),
            // Perfect tracking has no vehicles: no controller to validate and pack.
            controller: if s.vehicles.model == VehicleModel::Perfect {
                None
            } else {
                s.vehicles.controller.clone()
            },
            fmi: s.export.fmi,
        }
    }

    /// The FMU of the first model this scenario uses that is not in `fmus`, if one is missing.
    pub fn missing_fmu(&self, fmus: &FmuPaths) -> Option<std::path::PathBuf> {
        MODELS
            .iter()
            .filter(|m| m.fit(self).is_some())
            .map(|m| fmus.get(m.identifier()))
            .find(|p| !p.is_file())
    }

    /// The components, connections and experiment of the scenario: each model of the
    /// registry wires its own part, in registry order.
    pub fn system(&self, fmus: &FmuPaths) -> Result<System, ScenarioError> {
        let s = &self.scenario;
        let mut system = System {
            components: Vec::new(),
            connections: Vec::new(),
            experiment: s.experiment.experiment(),
            record: Vec::new(),
            signals: Vec::new(),
        };
        for model in &MODELS {
            model.wire(self, fmus, &mut system)?;
        }
        Ok(system)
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

#[cfg(test)]
mod tests {
    use super::MODELS;

    #[test]
    fn perfect_tracking_system_connects_flock_to_itself_and_the_field() {
        use super::FmuPaths;
        use crate::master::ParamValue;
        use crate::scenario::tests::{MINIMAL, write};
        let d = tempfile::tempdir().unwrap();
        let p = write(d.path(), "s.toml", MINIMAL);
        let l = crate::scenario::load(&p).unwrap();
        let sys = l.system(&FmuPaths::in_dir(d.path())).unwrap();
        assert_eq!(sys.components.len(), 2);
        // Per agent: field -> flock 10, flock -> field x 3, flock -> flock x 3 and v 3.
        assert_eq!(sys.connections.len(), 4 * 19);
        let q0 = sys.components[1]
            .params
            .iter()
            .find(|(n, _)| n == "agent[4].q0[3]")
            .unwrap();
        assert_eq!(q0.1, ParamValue::Real(l.positions[3][2]));
    }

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
