//! current.fmu: the ocean current at N query points (one per vehicle), NED, m/s.

use fmu_core::{Context, Decl, Enum, Model, ModelInfo, Table, Values, Var};
use serde::{Deserialize, Serialize};

use crate::current::{Current, CurrentError, CurrentKind, M2_PERIOD, Tide};

/// Fixed at export: the number of query points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CurrentConfig {
    /// Number of query points N (one per vehicle).
    pub agents: usize,
}

impl Default for CurrentConfig {
    fn default() -> Self {
        CurrentConfig { agents: 1 }
    }
}

fmu_core::variables! {
    /// Handles on every variable of current.fmu, each declared here once.
    #[derive(Debug, Clone, Serialize, Deserialize)]
    struct Vars;
    names VarNames;
    fn declare(t, n: usize);
    {
        x: Var<f64> = Decl::real("agent[{}].x[{}]")
            .shape(&[n, 3])
            .input()
            .unit("m")
            .start(0.0)
            .doc("query point of agent i (N, E, D; m): where the current is wanted"),
        current: Var<f64> = Decl::real("agent[{}].current[{}]")
            .shape(&[n, 3])
            .output()
            .unit("m/s")
            .depends_on_row(&[x])
            .doc("ocean current at agent i's query point (N, E, D; m/s): connect to auv.fmu's current[1..3]"),
        kind: Var<Enum<CurrentKind>> = Decl::enumeration("kind")
            .parameter()
            .start(CurrentKind::Uniform)
            .doc("current kind: uniform (steady, velocity + shear * x_D), tidal (plus tide.amplitude * sin(2 pi t / tide.period + tide.phase))"),
        velocity: Var<f64> = Decl::real("velocity[{}]")
            .shape(&[3])
            .tunable()
            .unit("m/s")
            .start(0.0)
            .doc("mean current at depth 0 (N, E, D; m/s)"),
        shear: Var<f64> = Decl::real("shear[{}]")
            .shape(&[3])
            .tunable()
            .unit("1/s")
            .start(0.0)
            .doc("vertical shear: growth of each current component per metre of depth x_D (N, E, D; (m/s)/m = 1/s)"),
        amplitude: Var<f64> = Decl::real("tide.amplitude[{}]")
            .shape(&[3])
            .tunable()
            .unit("m/s")
            .start(0.0)
            .doc("amplitude of the tidal current (N, E, D; m/s; kind tidal)"),
        period: Var<f64> = Decl::real("tide.period")
            .parameter()
            .unit("s")
            // > 0 as FMI's inclusive min says it: an export or a setter refuses 0 and below.
            .min(f64::MIN_POSITIVE)
            .nominal(M2_PERIOD)
            .start(M2_PERIOD)
            .doc("period of the tide (s, > 0; kind tidal); default 44712 s = 12.42 h, the M2 semidiurnal tide"),
        phase: Var<f64> = Decl::real("tide.phase")
            .parameter()
            .unit("rad")
            .start(0.0)
            .doc("phase of the tide at t = 0 (rad; kind tidal)"),
    }
}

/// current.fmu: the variable handles; the current has no state beyond its variables.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CurrentFmu {
    agents: usize,
    v: Vars,
}

impl CurrentFmu {
    /// The current the parameters describe now, refused if they are not admissible.
    pub fn current(&self, values: &Values) -> Result<Current, CurrentError> {
        let v = &self.v;
        let three = |var: &Var<f64>| -> [f64; 3] {
            let s = var.of(values);
            [s[0], s[1], s[2]]
        };
        let c = Current {
            kind: v.kind.get(values),
            velocity: three(&v.velocity),
            shear: three(&v.shear),
            tide: Tide {
                amplitude: three(&v.amplitude),
                period: v.period.get(values),
                phase: v.phase.get(values),
            },
        };
        c.validate()?;
        Ok(c)
    }
}

impl Model for CurrentFmu {
    type Config = CurrentConfig;
    type Error = CurrentError;

    const INFO: ModelInfo = ModelInfo {
        name: "shoal.current",
        identifier: "current",
        description: "Ocean current (NED, m/s; uniform or tidal, with vertical shear) at N query points, for auv.fmu's current input",
        default_experiment: (0.0, 200.0, 0.1),
    };

    fn declare(config: &CurrentConfig, t: &mut Table) -> Self {
        CurrentFmu {
            agents: config.agents,
            v: Vars::declare(t, config.agents),
        }
    }

    fn rebind(&mut self, live: &Self) {
        // The number of query points and the variable handles are this instance's
        // configuration, not the stored state's.
        self.agents = live.agents;
        self.v.clone_from(&live.v);
    }

    fn check_state(&self, values: &Values) -> Result<(), CurrentError> {
        // A stored state with, say, tide.period = 0 would fail at the next read of the outputs.
        self.current(values).map(|_| ())
    }

    fn initialize(&mut self, values: &mut Values, _ctx: &mut Context) -> Result<(), CurrentError> {
        self.current(values).map(|_| ())
    }

    fn outputs(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), CurrentError> {
        let current = self.current(values)?;
        for i in 0..self.agents {
            let xs = self.v.x.of(values);
            let v = current.at([xs[3 * i], xs[3 * i + 1], xs[3 * i + 2]], ctx.time);
            self.v.current.of_mut(values)[3 * i..3 * i + 3].copy_from_slice(&v);
        }
        Ok(())
    }

    fn step(&mut self, values: &mut Values, h: f64, ctx: &mut Context) -> Result<(), CurrentError> {
        // No state: the outputs follow the new time and the inputs when next read.
        let _ = (values, h, ctx);
        Ok(())
    }
}
