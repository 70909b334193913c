//! field.fmu: the field evaluated at N query points (one per agent), as docs/design.md §3 fixes it.

use std::convert::Infallible;

use fmu_core::{Context, Decl, Enum, Model, ModelInfo, Table, Values, Var};
use serde::{Deserialize, Serialize};

use crate::field::{Field, FieldKind, Quadratic, Source, paper_planar_sources};

/// Fixed at export: the number of query points and of Gaussian sources.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FieldConfig {
    /// Number of query points N (one per agent).
    pub agents: usize,
    /// Number of Gaussian sources.
    pub sources: usize,
}

impl Default for FieldConfig {
    fn default() -> Self {
        FieldConfig {
            agents: 1,
            sources: 2,
        }
    }
}

fmu_core::variables! {
    /// Handles on every variable of field.fmu, each declared here once.
    #[derive(Debug, Clone, Serialize, Deserialize)]
    struct Vars;
    names VarNames;
    fn declare(t, n: usize, k: usize, defaults: &[Source]);
    {
        x: Var<f64> = Decl::real("agent[{}].x[{}]")
            .shape(&[n, 3])
            .input()
            .unit("m")
            .start(0.0)
            .doc("query point of agent i (N, E, D)"),
        f: Var<f64> = Decl::real("agent[{}].F")
            .shape(&[n])
            .output()
            .unit("1")
            .depends_on_row(&[x])
            .doc("F at agent i's query point (negative concentration)"),
        grad: Var<f64> = Decl::real("agent[{}].grad[{}]")
            .shape(&[n, 3])
            .output()
            .unit("1/m")
            .depends_on_row(&[x])
            .doc("gradient of F at agent i's query point"),
        hess: Var<f64> = Decl::real("agent[{}].hess[{}]")
            .shape(&[n, 6])
            .output()
            .unit("1/m2")
            .depends_on_row(&[x])
            .doc("Hessian of F at agent i's query point: xx, xy, xz, yy, yz, zz"),
        sensor: Var<f64> = Decl::real("agent[{}].sensor")
            .shape(&[n])
            .output()
            .unit("1")
            .depends_on_row(&[x])
            .doc("what agent i's concentration sensor reads at its query point: F plus Gaussian noise of standard deviation sensor_noise, drawn from sensor_seed, the agent and the time alone (the same at the same time in every run)"),
        sensor_noise: Var<f64> = Decl::real("sensor_noise")
            .tunable()
            .unit("1")
            .min(0.0)
            .start(0.0)
            .doc("standard deviation of the sensor's noise, in F's unit (0: the sensor reads F)"),
        sensor_seed: Var<i32> = Decl::integer("sensor_seed")
            .parameter()
            .start(1)
            .doc("seed of the sensor's noise"),
        kind: Var<Enum<FieldKind>> = Decl::enumeration("kind")
            .parameter()
            .start(FieldKind::Quadratic)
            .doc("field kind: quadratic (default: the paper's 3D field), gaussian (default: the paper's planar field), time_varying"),
        q_centre: Var<f64> = Decl::real("quadratic.centre[{}]")
            .shape(&[3])
            .tunable()
            .unit("m")
            .starts(vec![1.0, 8.0, 5.0])
            .doc("source s of the quadratic field"),
        q_weight: Var<f64> = Decl::real("quadratic.weight[{}]")
            .shape(&[3])
            .tunable()
            .unit("1/m2")
            .starts(vec![1.0, 2.0, 0.5])
            .doc("diagonal of P: F = sum_k w_k (x_k - s_k)^2 when the couplings are 0"),
        q_coupling: Var<f64> = Decl::real("quadratic.coupling[{}]")
            .shape(&[3])
            .tunable()
            .unit("1/m2")
            .start(0.0)
            .doc("off-diagonal entries of the symmetric P: P_xy, P_xz, P_yz"),
        amplitude: Var<f64> = Decl::real("source[{}].amplitude")
            .shape(&[k])
            .tunable()
            .unit("1")
            .starts(per_source(defaults, k, |s| vec![s.amplitude]))
            .doc("peak concentration A_j of Gaussian source j"),
        centre: Var<f64> = Decl::real("source[{}].centre[{}]")
            .shape(&[k, 3])
            .tunable()
            .unit("m")
            .starts(per_source(defaults, k, |s| s.centre.to_vec()))
            .doc("centre s_j of Gaussian source j at t = 0"),
        width: Var<f64> = Decl::real("source[{}].width[{}]")
            .shape(&[k, 3])
            .tunable()
            .unit("1/m2")
            .min(0.0)
            .starts(per_source(defaults, k, |s| s.width.to_vec()))
            .doc("inverse squared width c_jk of Gaussian source j along axis k (0: independent of that axis)"),
        velocity: Var<f64> = Decl::real("source[{}].velocity[{}]")
            .shape(&[k, 3])
            .tunable()
            .unit("m/s")
            .start(0.0)
            .doc("drift of source j's centre (time_varying kind)"),
        amplitude_rate: Var<f64> = Decl::real("source[{}].amplitude_rate")
            .shape(&[k])
            .tunable()
            .unit("1/s")
            .start(0.0)
            .doc("rate of change of source j's amplitude (time_varying kind)"),
    }
}

/// The environment variable that makes `fmi2DoStep` panic in a binary built with the
/// `test-hooks` feature (only the tests' build of field.fmu), to exercise the fmi2Fatal path.
/// The product's binary has no such hook, and neither has its interface.
#[cfg(feature = "test-hooks")]
pub const PANIC_ON_STEP: &str = "SHOAL_TEST_PANIC_ON_STEP";

/// field.fmu: the variable handles; the field has no state beyond its variables.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FieldFmu {
    agents: usize,
    v: Vars,
}

impl FieldFmu {
    /// The field the parameters describe now.
    pub fn field(&self, values: &Values) -> Field {
        let v = &self.v;
        let kind = v.kind.get(values);
        let three = |var: &Var<f64>, j: usize| -> [f64; 3] {
            let s = var.of(values);
            [s[3 * j], s[3 * j + 1], s[3 * j + 2]]
        };
        Field {
            kind,
            quadratic: Quadratic::new(
                three(&v.q_centre, 0),
                three(&v.q_weight, 0),
                three(&v.q_coupling, 0),
            ),
            sources: (0..v.amplitude.len())
                .map(|j| Source {
                    amplitude: v.amplitude.of(values)[j],
                    centre: three(&v.centre, j),
                    width: three(&v.width, j),
                    velocity: three(&v.velocity, j),
                    amplitude_rate: v.amplitude_rate.of(values)[j],
                })
                .collect(),
        }
    }
}

fn per_source(defaults: &[Source], k: usize, f: impl Fn(&Source) -> Vec<f64>) -> Vec<f64> {
    (0..k)
        .flat_map(|j| f(defaults.get(j).unwrap_or(&defaults[defaults.len() - 1])))
        .collect()
}

impl Model for FieldFmu {
    type Config = FieldConfig;
    type Error = Infallible;

    const INFO: ModelInfo = ModelInfo {
        name: "shoal.field",
        identifier: "field",
        description: "Scalar pollutant field F (the cost the swarm minimises: negative concentration) with its exact gradient and Hessian at N query points",
        default_experiment: (0.0, 200.0, 0.1),
    };

    fn declare(config: &FieldConfig, t: &mut Table) -> Self {
        FieldFmu {
            agents: config.agents,
            v: Vars::declare(t, config.agents, config.sources, &paper_planar_sources()),
        }
    }

    fn rebind(&mut self, live: &Self) {
        // The number of query points and the variable handles are this instance's
        // configuration, not the stored state's.
        self.agents = live.agents;
        self.v.clone_from(&live.v);
    }

    fn initialize(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), Infallible> {
        let field = self.field(values);
        if field.kind == FieldKind::Quadratic && !field.quadratic.is_positive_definite() {
            ctx.warn(format!(
                "quadratic.weight/coupling give a P that is not positive definite ({:?}): F is not convex, Theorem 2 of the paper does not apply",
                field.quadratic.p
            ));
        }
        Ok(())
    }

    fn outputs(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), Infallible> {
        let field = self.field(values);
        let noise = self.v.sensor_noise.get(values);
        // The seed's bits as given (a negative seed is a seed too).
        let seed = u64::from(self.v.sensor_seed.get(values) as u32);
        for i in 0..self.agents {
            let xs = self.v.x.of(values);
            let e = field.eval([xs[3 * i], xs[3 * i + 1], xs[3 * i + 2]], ctx.time);
            self.v.f.of_mut(values)[i] = e.f;
            // No draw without noise: the sensor then reads F bit for bit.
            self.v.sensor.of_mut(values)[i] = if noise > 0.0 {
                let mut draw = fmu_core::seeded::draw(seed, i as u64, ctx.time.to_bits());
                e.f + noise * draw.next_normal()
            } else {
                e.f
            };
            self.v.grad.of_mut(values)[3 * i..3 * i + 3].copy_from_slice(&e.grad);
            self.v.hess.of_mut(values)[6 * i..6 * i + 6].copy_from_slice(&e.hess);
        }
        Ok(())
    }

    fn step(&mut self, values: &mut Values, h: f64, ctx: &mut Context) -> Result<(), Infallible> {
        // The field has no state: outputs follow the new time and the inputs when next read.
        #[cfg(feature = "test-hooks")]
        assert!(
            std::env::var_os(PANIC_ON_STEP).is_none(),
            "{PANIC_ON_STEP} is set (t = {} s, h = {h} s)",
            ctx.time
        );
        let _ = (values, h, ctx);
        Ok(())
    }
}
