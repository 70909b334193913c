//! swarm.fmu in the registry: every vehicle of a scenario in one instance (`packaging =
//! "swarm"`), with auv.fmu's controllers and parameters.

use fmu_auv::fmu::{SwarmConfig, SwarmFmu};
use fmu_core::ExportConfig;

use super::auv::controllers;
use super::entry::Entry;
use crate::export_options::ExportOptions;

/// swarm.fmu.
pub static SWARM: Entry<SwarmFmu> = Entry {
    crate_name: fmu_swarm::CRATE,
    config: swarm_config,
    resources: controllers,
    #[cfg(feature = "simulate")]
    fit: scenario::fit,
    #[cfg(feature = "simulate")]
    wire: scenario::wire,
};

/// The model identifier (one component, `swarm`).
pub const SWARM_ID: &str = <SwarmFmu as fmu_core::Model>::INFO.identifier;

/// What swarm.fmu's `resources/config.json` holds for `opts`: one vehicle per agent.
pub fn swarm_config(opts: &ExportOptions) -> ExportConfig<SwarmFmu> {
    ExportConfig::<SwarmFmu> {
        model: SwarmConfig {
            vehicles: opts.agents,
        },
        start: opts.starts_of(SWARM_ID),
    }
}

/// Has the system's swarm.fmu, if it has one, divide its vehicles between `threads` threads
/// (`shoal simulate --threads`): one component cannot be spread over the master's threads, so
/// the FMU spreads its own vehicles. The results do not depend on it.
#[cfg(feature = "simulate")]
pub fn share_threads(system: &mut crate::master::System, threads: usize) {
    let name = fmu_auv::fmu::SwarmVarNames::declared().threads.scalar();
    let threads = threads.clamp(1, fmu_auv::fmu::MAX_THREADS as usize) as i64;
    for c in system.components.iter_mut().filter(|c| c.name == SWARM_ID) {
        c.params
            .push((name.into(), crate::master::ParamValue::Integer(threads)));
    }
}

/// The scenario side: the fit check and the wiring.
#[cfg(feature = "simulate")]
mod scenario {
    use super::*;
    use crate::master::{ComponentSpec, ParamValue, System, VarRef};
    use crate::models::auv::scenario::{vehicle_model, wire_to_flock};
    use crate::models::entry::{Fit, FmuPaths};
    use crate::scenario::{Loaded, Packaging, ScenarioError, VehicleModel};
    use fmu_auv::fmu::VarNames;

    fn used(loaded: &Loaded) -> bool {
        let v = &loaded.scenario.vehicles;
        v.packaging == Packaging::Swarm && v.model != VehicleModel::Perfect
    }

    pub(super) fn fit(loaded: &Loaded) -> Option<Fit> {
        used(loaded).then(|| Fit {
            component: SWARM_ID.into(),
            ignore: &[],
        })
    }

    /// One component holding every vehicle. A `[vehicles.set]` key that names a per-vehicle
    /// variable of auv.fmu (`euler0[3]`) is set for every vehicle (`vehicle[i].euler0[3]`);
    /// the others are the parameters all vehicles share.
    pub(super) fn wire(
        loaded: &Loaded,
        fmus: &FmuPaths,
        system: &mut System,
    ) -> Result<(), ScenarioError> {
        if !used(loaded) {
            return Ok(());
        }
        let s = &loaded.scenario;
        let v = VarNames::declared();
        let mut params = vec![vehicle_model(loaded, v)];
        for i in 0..s.agents {
            for k in 0..3 {
                let (_, x0) = loaded.vehicle_var(i, v.x0, &[k + 1]);
                params.push((x0, ParamValue::Real(loaded.positions[i][k])));
            }
        }
        let mut set = Vec::new();
        loaded.set_params(&s.vehicles.set, "vehicles", &mut set)?;
        let per_vehicle = per_vehicle_names(s.agents);
        for (name, value) in set {
            if per_vehicle.contains(&name) {
                params.extend((0..s.agents).map(|i| {
                    let var = format!("{}[{}].{name}", fmu_auv::fmu::VEHICLE_GROUP, i + 1);
                    (var, value.clone())
                }));
            } else {
                params.push((name, value));
            }
        }
        system.components.push(ComponentSpec {
            name: SWARM_ID.into(),
            fmu: fmus.get(SWARM_ID),
            params,
        });
        for i in 0..s.agents {
            let (swarm, track) = loaded.vehicle_var(i, v.track_error, &[]);
            system.record.push(VarRef::new(&swarm, &track));
        }
        wire_to_flock(loaded, system);
        Ok(())
    }

    /// auv.fmu's names of the variables swarm.fmu repeats per vehicle (`x0[1]`, `f_cmd`, ...):
    /// those of swarm.fmu's declaration that begin with `vehicle[1].`.
    fn per_vehicle_names(agents: usize) -> Vec<String> {
        let mut table = fmu_core::Table::new();
        let config = SwarmConfig {
            vehicles: agents.max(1),
        };
        <SwarmFmu as fmu_core::Model>::declare(&config, &mut table);
        let first = format!("{}[1].", fmu_auv::fmu::VEHICLE_GROUP);
        table
            .blocks
            .iter()
            .flat_map(|b| (0..b.len()).map(|j| b.name(j)))
            .filter_map(|n| n.strip_prefix(&first).map(str::to_owned))
            .collect()
    }
}
