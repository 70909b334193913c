//! What a loaded scenario hands the models' wiring (src/models.rs): the connection helper,
//! `[TABLE.set]` parameters, the start values and sources its export fixes, the coupling, the
//! field as fmu-field models it, and the helix.

use std::collections::BTreeMap;

use fmu_core::names::VarName;

use crate::master::{Connection, Coupling, InitialInputs, ParamValue, VarRef};

use super::schema::Packaging;
use super::{HelixCfg, Loaded, param, vehicle_name};

/// swarm.fmu's identifier: the one component that holds every vehicle of a swarm packaging.
pub const SWARM_ID: &str = <fmu_swarm::SwarmFmu as fmu_core::Model>::INFO.identifier;

/// A connection from `a.av` to `b.bv`.
pub fn connect(a: &str, av: String, b: &str, bv: String) -> Connection {
    Connection {
        from: VarRef::new(a, &av),
        to: VarRef::new(b, &bv),
    }
}

impl Loaded {
    /// The scenario's coupling.
    pub fn coupling(&self) -> Coupling {
        self.scenario.experiment.coupling
    }

    /// The scenario's initial inputs.
    pub fn initial_inputs(&self) -> InitialInputs {
        self.scenario.experiment.initial_inputs
    }

    /// Start values an export for this scenario fixes: the flock's coupling, so that tools
    /// that ignore Enumeration parameters in an SSP (libcosim) still run the scenario's.
    pub fn export_starts(&self) -> BTreeMap<String, BTreeMap<String, serde_json::Value>> {
        let mut starts = BTreeMap::new();
        if let Some(c) = self
            .scenario
            .flock
            .as_ref()
            .and_then(|f| f.coupling.as_ref())
        {
            let coupling = fmu_flock::fmu::VarNames::declared().coupling.scalar();
            starts.insert(
                <fmu_flock::FlockFmu as fmu_core::Model>::INFO
                    .identifier
                    .to_string(),
                BTreeMap::from([(coupling.to_string(), serde_json::Value::String(c.clone()))]),
            );
        }
        starts
    }

    /// Number of Gaussian sources field.fmu must be exported with.
    pub fn field_sources(&self) -> usize {
        self.scenario
            .field
            .as_ref()
            .map(|f| f.sources.len().max(1))
            .unwrap_or(1)
    }

    /// The vehicles' instance names (`auv01`..).
    pub fn vehicle_names(&self) -> Vec<String> {
        let n = self.scenario.agents;
        (0..n).map(|i| vehicle_name(i, n)).collect()
    }

    /// Where vehicle `i`'s (0-based) variable `name` at `index` lives, as (component,
    /// variable): `auv03` and `x[1]` when the vehicles are separate FMUs, `swarm` and
    /// `vehicle[3].x[1]` in one swarm.fmu. Every connection to a vehicle and every vehicle
    /// column is named through here, so the two packagings differ in nothing else.
    pub fn vehicle_var(&self, i: usize, name: VarName, index: &[usize]) -> (String, String) {
        match self.scenario.vehicles.packaging {
            Packaging::Separate => (vehicle_name(i, self.scenario.agents), name.at(index)),
            Packaging::Swarm => (
                SWARM_ID.to_owned(),
                name.in_group(fmu_auv::fmu::VEHICLE_GROUP, i + 1, index),
            ),
        }
    }

    /// [`Self::vehicle_var`] as a results column, `component.variable`.
    pub fn vehicle_column(&self, i: usize, name: VarName, index: &[usize]) -> String {
        let (component, var) = self.vehicle_var(i, name, index);
        format!("{component}.{var}")
    }

    /// `[TABLE.set]`'s parameters, appended to `params` (after the named keys, so they win).
    pub fn set_params(
        &self,
        set: &BTreeMap<String, toml::Value>,
        table: &str,
        params: &mut Vec<(String, ParamValue)>,
    ) -> Result<(), super::ScenarioError> {
        for (k, v) in set {
            params.push((
                k.clone(),
                param(v, &self.path, &format!("{table}.set.{k}"))?,
            ));
        }
        Ok(())
    }

    /// The scenario's field as fmu-field models it (what field.fmu computes with these
    /// parameters; absent ones keep fmu-field's defaults, the paper's 3D field); None without a
    /// `[field]`.
    pub fn field(&self) -> Option<fmu_field::Field> {
        let f = self.scenario.field.as_ref()?;
        let paper = fmu_field::Field::paper_3d();
        Some(fmu_field::Field {
            kind: f.kind,
            quadratic: fmu_field::Quadratic::new(
                f.centre.unwrap_or(paper.quadratic.centre),
                f.weight.unwrap_or([
                    paper.quadratic.p[0][0],
                    paper.quadratic.p[1][1],
                    paper.quadratic.p[2][2],
                ]),
                [0.0; 3],
            ),
            sources: f
                .sources
                .iter()
                .map(|s| fmu_field::Source {
                    amplitude: s.amplitude,
                    centre: s.centre,
                    width: s.width,
                    velocity: s.velocity,
                    amplitude_rate: 0.0,
                })
                .collect(),
        })
    }

    /// The helix reference at t: (q, p), as reference.fmu computes it.
    pub fn helix_at(h: &HelixCfg, t: f64) -> ([f64; 3], [f64; 3]) {
        h.helix().at(t)
    }
}
