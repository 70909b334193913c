//! reference.fmu in the registry: a reference trajectory for one vehicle (the helix scenario's),
//! so that a scenario needs no master signal and every scenario can be written as SSP.

use fmu_core::ExportConfig;
use fmu_reference::{ReferenceConfig, ReferenceFmu};

use super::entry::{Entry, no_resources};
use crate::export_options::ExportOptions;

/// reference.fmu.
pub static REFERENCE: Entry<ReferenceFmu> = Entry {
    crate_name: fmu_reference::CRATE,
    config: reference_config,
    resources: no_resources,
    #[cfg(feature = "simulate")]
    fit: scenario::fit,
    #[cfg(feature = "simulate")]
    wire: scenario::wire,
};

/// The model identifier, also the name of its one component in a scenario's system.
pub const REFERENCE_ID: &str = <ReferenceFmu as fmu_core::Model>::INFO.identifier;

/// What reference.fmu's `resources/config.json` holds for `opts` (the trajectory is all
/// parameters: nothing is fixed at export).
fn reference_config(opts: &ExportOptions) -> ExportConfig<ReferenceFmu> {
    ExportConfig::<ReferenceFmu> {
        model: ReferenceConfig {},
        start: opts.starts_of(REFERENCE_ID),
    }
}

/// The scenario side: the fit check and the wiring.
#[cfg(feature = "simulate")]
mod scenario {
    use super::*;
    use crate::master::{ComponentSpec, ParamValue, System, VarRef};
    use crate::models::entry::{Fit, FmuPaths};
    use crate::scenario::{Loaded, ScenarioError, connect};
    use fmu_reference::fmu::VarNames;

    pub(super) fn fit(loaded: &Loaded) -> Option<Fit> {
        loaded.scenario.helix.as_ref().map(|_| Fit {
            component: REFERENCE_ID.into(),
            ignore: &[],
        })
    }

    /// A `[helix]` scenario's reference component, driving the one vehicle's q_ref and p_ref
    /// (whose position is recorded beside it).
    pub(super) fn wire(
        loaded: &Loaded,
        fmus: &FmuPaths,
        system: &mut System,
    ) -> Result<(), ScenarioError> {
        let Some(h) = &loaded.scenario.helix else {
            return Ok(());
        };
        let helix = h.helix();
        helix.validate().map_err(|source| ScenarioError::Helix {
            file: loaded.path.clone(),
            source,
        })?;
        let r = VarNames::declared();
        let mut params = Vec::new();
        for (k, c) in helix.centre.iter().enumerate() {
            params.push((r.centre.at(&[k + 1]), ParamValue::Real(*c)));
        }
        for (name, value) in [
            (r.radius, helix.radius),
            (r.omega, helix.omega),
            (r.phase, helix.phase),
            (r.climb, helix.climb),
        ] {
            params.push((name.scalar().to_string(), ParamValue::Real(value)));
        }
        system.components.push(ComponentSpec {
            name: REFERENCE_ID.into(),
            fmu: fmus.get(REFERENCE_ID),
            params,
        });
        if loaded.scenario.agents == 0 {
            return Err(ScenarioError::HelixVehicle {
                file: loaded.path.clone(),
            });
        }
        let v = fmu_auv::fmu::VarNames::declared();
        for k in 1..=3 {
            let (vehicle, x) = loaded.vehicle_var(0, v.x, &[k]);
            system.record.push(VarRef::new(&vehicle, &x));
            let c = &mut system.connections;
            let (vehicle, q) = loaded.vehicle_var(0, v.q_ref, &[k]);
            c.push(connect(REFERENCE_ID, r.q_ref.at(&[k]), &vehicle, q));
            let (vehicle, p) = loaded.vehicle_var(0, v.p_ref, &[k]);
            c.push(connect(REFERENCE_ID, r.p_ref.at(&[k]), &vehicle, p));
        }
        Ok(())
    }
}
