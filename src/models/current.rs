//! current.fmu in the registry: the ocean current at each vehicle, from a scenario's
//! `[current]` table into the vehicles' `current` inputs.

use fmu_core::ExportConfig;
use fmu_current::{CurrentConfig, CurrentFmu};

use super::entry::{Entry, no_resources};
use crate::export_options::ExportOptions;

/// current.fmu.
pub static CURRENT: Entry<CurrentFmu> = Entry {
    crate_name: fmu_current::CRATE,
    config: current_config,
    resources: no_resources,
    #[cfg(feature = "simulate")]
    fit: scenario::fit,
    #[cfg(feature = "simulate")]
    wire: scenario::wire,
};

/// The model identifier, also the name of its one component in a scenario's system.
pub const CURRENT_ID: &str = <CurrentFmu as fmu_core::Model>::INFO.identifier;

/// What current.fmu's `resources/config.json` holds for `opts`: one query point per agent.
fn current_config(opts: &ExportOptions) -> ExportConfig<CurrentFmu> {
    ExportConfig::<CurrentFmu> {
        model: CurrentConfig {
            agents: opts.agents,
        },
        start: opts.starts_of(CURRENT_ID),
    }
}

/// The scenario side: the fit check and the wiring of a scenario's `[current]`.
#[cfg(feature = "simulate")]
mod scenario {
    use fmu_current::fmu::VarNames;

    use super::*;
    use crate::master::{ComponentSpec, ParamValue, System};
    use crate::models::entry::{Fit, FmuPaths};
    use crate::scenario::{Loaded, ScenarioError, VehicleModel, connect};

    pub(super) fn fit(loaded: &Loaded) -> Option<Fit> {
        loaded.scenario.current.as_ref().map(|_| Fit {
            component: CURRENT_ID.into(),
            ignore: &[],
        })
    }

    /// The current component, its query points the vehicles' positions, its outputs their
    /// `current` inputs.
    pub(super) fn wire(
        loaded: &Loaded,
        fmus: &FmuPaths,
        system: &mut System,
    ) -> Result<(), ScenarioError> {
        let Some(cfg) = &loaded.scenario.current else {
            return Ok(());
        };
        let file = || loaded.path.clone();
        if loaded.scenario.vehicles.model == VehicleModel::Perfect {
            return Err(ScenarioError::CurrentWithoutVehicles { file: file() });
        }
        let current = cfg.current();
        current
            .validate()
            .map_err(|source| ScenarioError::Current {
                file: file(),
                source,
            })?;
        let c = VarNames::declared();
        let mut params = vec![(
            c.kind.scalar().to_string(),
            ParamValue::String(fmu_core::Item::name(current.kind).into()),
        )];
        for k in 0..3 {
            params.push((
                c.velocity.at(&[k + 1]),
                ParamValue::Real(current.velocity[k]),
            ));
            params.push((c.shear.at(&[k + 1]), ParamValue::Real(current.shear[k])));
            let amplitude = current.tide.amplitude[k];
            params.push((c.amplitude.at(&[k + 1]), ParamValue::Real(amplitude)));
        }
        params.push((
            c.period.scalar().into(),
            ParamValue::Real(current.tide.period),
        ));
        params.push((
            c.phase.scalar().into(),
            ParamValue::Real(current.tide.phase),
        ));
        loaded.set_params(&cfg.set, "current", &mut params)?;
        system.components.push(ComponentSpec {
            name: CURRENT_ID.into(),
            fmu: fmus.get(CURRENT_ID),
            params,
        });
        let v = fmu_auv::fmu::VarNames::declared();
        for i in 0..loaded.scenario.agents {
            let a = i + 1;
            for k in 1..=3 {
                let conns = &mut system.connections;
                let (vehicle, x) = loaded.vehicle_var(i, v.x, &[k]);
                conns.push(connect(&vehicle, x, CURRENT_ID, c.x.at(&[a, k])));
                let (vehicle, water) = loaded.vehicle_var(i, v.current, &[k]);
                conns.push(connect(CURRENT_ID, c.current.at(&[a, k]), &vehicle, water));
            }
        }
        Ok(())
    }
}
