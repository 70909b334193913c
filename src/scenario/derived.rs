//! What follows from a loaded scenario without running it, for the summary, the plots and the
//! animation alike: where the sources are at time t, which results columns hold each agent's
//! position, and the flock's parameters as the scenario sets them.

use super::{FlockCfg, Loaded, VehicleModel};

/// flock.fmu's identifier, the prefix of its columns.
const FLOCK_ID: &str = <fmu_flock::FlockFmu as fmu_core::Model>::INFO.identifier;

impl Loaded {
    /// The sources at time t (the drifting ones moved), as fmu-field places them.
    pub fn sources_at(&self, t: f64) -> Vec<[f64; 3]> {
        self.field()
            .map(|f| f.source_positions(t))
            .unwrap_or_default()
    }

    /// Column names of agent i's position.
    pub fn position_columns(&self) -> Vec<[String; 3]> {
        let q = fmu_flock::fmu::VarNames::declared();
        let v = fmu_auv::fmu::VarNames::declared();
        (0..self.scenario.agents)
            .map(|i| {
                let col = |k: usize| {
                    if self.scenario.vehicles.model == VehicleModel::Perfect {
                        format!("{}.{}", FLOCK_ID, q.q_ref.at(&[i + 1, k]))
                    } else {
                        self.vehicle_column(i, v.x, &[k])
                    }
                };
                [col(1), col(2), col(3)]
            })
            .collect()
    }

    /// Interaction range r of the scenario's flock (links are pairs closer than r).
    pub fn flock_range(&self) -> f64 {
        self.flock_value("r", |f| f.r, |p| p.r)
    }

    /// A real parameter of flock.fmu as the scenario sets it: `[flock.set] NAME`, else the named
    /// key `named` picks, else flock.fmu's default (`default` picks it from `fmu_flock::Params`).
    pub fn flock_value(
        &self,
        name: &str,
        named: impl Fn(&FlockCfg) -> Option<f64>,
        default: impl Fn(&fmu_flock::Params) -> f64,
    ) -> f64 {
        let flock = self.scenario.flock.as_ref();
        let set = flock.and_then(|f| match f.set.get(name) {
            Some(toml::Value::Float(x)) => Some(*x),
            Some(toml::Value::Integer(i)) => Some(*i as f64),
            _ => None,
        });
        set.or_else(|| flock.and_then(named))
            .unwrap_or_else(|| default(&fmu_flock::Params::default()))
    }
}
