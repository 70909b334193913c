//! reference.fmu: the reference trajectory (q_ref, p_ref) of one vehicle at the FMU's time.

use fmu_core::{Context, Decl, Enum, Model, ModelInfo, Table, Values, Var};
use serde::{Deserialize, Serialize};

use crate::trajectory::{Helix, ReferenceError, ReferenceKind};

/// Fixed at export: nothing yet (one vehicle, whose trajectory the parameters describe); a
/// struct so that `resources/config.json` has the shape of the other FMUs' (`{"model": {}}`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceConfig {}

fmu_core::variables! {
    /// Handles on every variable of reference.fmu, each declared here once.
    #[derive(Debug, Clone, Serialize, Deserialize)]
    struct Vars;
    names VarNames;
    fn declare(t, helix: Helix);
    {
        q_ref: Var<f64> = Decl::real("q_ref[{}]")
            .shape(&[3])
            .output()
            .unit("m")
            .doc("reference position at the FMU's time (N, E, D; m): connect to auv.fmu's q_ref[1..3]"),
        p_ref: Var<f64> = Decl::real("p_ref[{}]")
            .shape(&[3])
            .output()
            .unit("m/s")
            .doc("reference velocity at the FMU's time, the time derivative of q_ref (N, E, D; m/s): connect to auv.fmu's p_ref[1..3]"),
        kind: Var<Enum<ReferenceKind>> = Decl::enumeration("kind")
            .parameter()
            .start(ReferenceKind::Helix)
            .doc("trajectory shape: helix (from helix.*)"),
        centre: Var<f64> = Decl::real("helix.centre[{}]")
            .shape(&[3])
            .tunable()
            .unit("m")
            .starts(helix.centre.to_vec())
            .doc("centre of the helix at t = 0 (N, E, D; m); tunable: moving it between steps moves the whole trajectory (a supervisor's new waypoint)"),
        radius: Var<f64> = Decl::real("helix.radius")
            .parameter()
            .unit("m")
            .min(0.0)
            .start(helix.radius)
            .doc("radius R of the helix (m, >= 0)"),
        omega: Var<f64> = Decl::real("helix.omega")
            .parameter()
            .unit("rad/s")
            .start(helix.omega)
            .doc("angular rate w of the helix (rad/s): q_N = c_N + R cos(w t + phase), q_E = c_E + R sin(w t + phase)"),
        phase: Var<f64> = Decl::real("helix.phase")
            .parameter()
            .unit("rad")
            .start(helix.phase)
            .doc("phase of the helix at t = 0 (rad)"),
        climb: Var<f64> = Decl::real("helix.climb")
            .parameter()
            .unit("m/s")
            .start(helix.climb)
            .doc("climb rate along D (m/s; positive goes down): q_D = c_D + climb t"),
    }
}

/// reference.fmu: the variable handles; the trajectory is a function of time, so the model has
/// no state beyond its variables and the time the runtime keeps.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReferenceFmu {
    v: Vars,
}

impl ReferenceFmu {
    /// The helix the parameters describe, refused if they are not admissible.
    pub fn helix(&self, values: &Values) -> Result<Helix, ReferenceError> {
        let v = &self.v;
        let c = v.centre.of(values);
        let helix = Helix {
            centre: [c[0], c[1], c[2]],
            radius: v.radius.get(values),
            omega: v.omega.get(values),
            phase: v.phase.get(values),
            climb: v.climb.get(values),
        };
        helix.validate()?;
        Ok(helix)
    }

    /// The reference (q, p) the parameters give at time `t` (s).
    pub fn at(&self, values: &Values, t: f64) -> Result<([f64; 3], [f64; 3]), ReferenceError> {
        match self.v.kind.get(values) {
            ReferenceKind::Helix => Ok(self.helix(values)?.at(t)),
        }
    }
}

impl Model for ReferenceFmu {
    type Config = ReferenceConfig;
    type Error = ReferenceError;

    const INFO: ModelInfo = ModelInfo {
        name: "shoal.reference",
        identifier: "reference",
        description: "Reference trajectory (q_ref in m, p_ref in m/s, NED) of one vehicle: a helix, for auv.fmu's q_ref and p_ref inputs",
        default_experiment: (0.0, 200.0, 0.1),
    };

    fn declare(_config: &ReferenceConfig, t: &mut Table) -> Self {
        ReferenceFmu {
            v: Vars::declare(t, Helix::default()),
        }
    }

    fn rebind(&mut self, live: &Self) {
        // The variable handles are this instance's configuration, not the stored state's.
        self.v.clone_from(&live.v);
    }

    fn check_state(&self, values: &Values) -> Result<(), ReferenceError> {
        // A stored state with a non-finite parameter would fail at the next read of the outputs.
        self.at(values, 0.0).map(|_| ())
    }

    fn initialize(
        &mut self,
        values: &mut Values,
        _ctx: &mut Context,
    ) -> Result<(), ReferenceError> {
        self.at(values, 0.0).map(|_| ())
    }

    fn outputs(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), ReferenceError> {
        let (q, p) = self.at(values, ctx.time)?;
        self.v.q_ref.of_mut(values).copy_from_slice(&q);
        self.v.p_ref.of_mut(values).copy_from_slice(&p);
        Ok(())
    }

    fn step(
        &mut self,
        values: &mut Values,
        h: f64,
        ctx: &mut Context,
    ) -> Result<(), ReferenceError> {
        // No state: the outputs follow the new time when next read.
        let _ = (values, h, ctx);
        Ok(())
    }
}
