//! flock.fmu: the filter network of N agents with the docs/design.md §3 interface.
//!
//! * Inputs (held over a communication step): `agent[i].x[1..3]`, `agent[i].v[1..3]` (measured
//!   vehicle states), `agent[i].grad[1..3]`, `agent[i].hess[1..6]` (field at x; xx, xy, xz, yy,
//!   yz, zz), and one extension, `agent[i].F` (the field value, only used for the `energy`
//!   output; field.fmu provides it; when left unconnected at 0 the energy lacks its field term).
//! * Outputs: `agent[i].q_ref[1..3]`, `agent[i].p_ref[1..3]` (the filter state), `lambda2`
//!   (algebraic connectivity of the *weighted* proximity graph, a_ij = rho_h(||.||_sigma /
//!   r_alpha)), `links`, `energy` (`E = V + k2 sum F + |p|^2/2`), `min_distance`. The graph
//!   and energy figures are those of the states the coupling flocks with
//!   ([`Network::flocking_states`]): the measured x, v held over the last step (`measured`), or
//!   the filter's own q, p (`reference`); both are FMU state, so the graph outputs depend on the
//!   state only (`dependencies=""`). The energy's field term reads `agent[i].F` (carried to q
//!   with the held x, gradient and Hessian in `reference`): the energy depends on those inputs
//!   of every agent. At initialisation `q_ref`, `p_ref` are agent i's `q0`, `p0`.
//! * `coupling` (Enumeration, [`Coupling::ITEMS`]) and `delta`: see [`crate::network`].
//! * `fmi2DoStep` integrates exactly under the held inputs (see [`crate::network`]), so any
//!   communication step works and no sub-step parameter is needed: a `substep` variable would
//!   change nothing and is therefore not declared.
//! * Fixed at export ([`FlockConfig`]): the number of agents, the dimension, and the number of
//!   sphere and plane obstacles (beta-agents; none by default).
//! * Theorem 2: its margin (with `theorem2.c_F` and `theorem2.gamma_out`) is logged at
//!   initialisation, including when the condition fails (as it does for any gamma_out >= 1).

use fmu_core::{Context, Decl, Enum, Item, Model, ModelInfo, Table, TooMuchWork, Values, Var};
use serde::{Deserialize, Serialize};

use crate::FlockError;
use crate::energy::energy;
use crate::graph::Graph;
use crate::neighbors::{CellGrid, min_distance};
use crate::network::{BetaParams, Coupling, Measured, Network, Obstacle, Params};
use crate::sensing::{FIT_EXACT, Memory, Sensing, fit_output};
use crate::theorem2::theorem2;

/// `min_distance` of a single agent (m): no pair, as the largest double; an output is finite.
const NO_PAIR: f64 = f64::MAX;

/// What an export fixes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlockConfig {
    /// Number of agents N.
    pub agents: usize,
    /// 3, or 2 for the planar mode (z ignored and kept at its start value).
    pub dim: usize,
    /// Number of sphere obstacles.
    pub spheres: usize,
    /// Number of plane obstacles (e.g. the seafloor).
    pub planes: usize,
}

impl Default for FlockConfig {
    fn default() -> Self {
        FlockConfig {
            agents: 20,
            dim: 3,
            spheres: 0,
            planes: 0,
        }
    }
}

/// Default start positions: a square (planar) or cubic lattice of spacing d = 7 m, so that an
/// FMU whose start values are not overridden begins as a valid alpha-lattice at rest.
fn lattice_start(n: usize, dim: usize) -> Vec<f64> {
    let side = if dim == 2 {
        (n as f64).sqrt().ceil() as usize
    } else {
        (n as f64).cbrt().ceil() as usize
    }
    .max(1);
    (0..n)
        .flat_map(|i| {
            let (a, b, c) = (i % side, (i / side) % side, i / (side * side));
            [
                7.0 * a as f64,
                7.0 * b as f64,
                if dim == 2 { 0.0 } else { 7.0 * c as f64 },
            ]
        })
        .collect()
}

fmu_core::variables! {
    /// Handles on every variable of flock.fmu, each declared here once.
    #[derive(Debug, Clone, Serialize, Deserialize)]
    struct Vars;
    names VarNames;
    fn declare(t, n: usize, start: &[f64], dp: &Params, bp: &BetaParams, ns: usize, np: usize);
    {
        x: Var<f64> = Decl::real("agent[{}].x[{}]")
            .shape(&[n, 3])
            .input()
            .unit("m")
            .starts(start.to_vec())
            .doc("measured position of vehicle i (N, E, D)"),
        v: Var<f64> = Decl::real("agent[{}].v[{}]")
            .shape(&[n, 3])
            .input()
            .unit("m/s")
            .start(0.0)
            .doc("measured inertial velocity of vehicle i"),
        grad: Var<f64> = Decl::real("agent[{}].grad[{}]")
            .shape(&[n, 3])
            .input()
            .unit("1/m")
            .start(0.0)
            .doc("gradient of F at x_i"),
        hess: Var<f64> = Decl::real("agent[{}].hess[{}]")
            .shape(&[n, 6])
            .input()
            .unit("1/m2")
            .start(0.0)
            .doc("Hessian of F at x_i: xx, xy, xz, yy, yz, zz"),
        f: Var<f64> = Decl::real("agent[{}].F")
            .shape(&[n])
            .input()
            .unit("1")
            .start(0.0)
            .doc("F at x_i; used only for the energy output (extension of docs/design.md §3; 0 when unconnected)"),
        sensor: Var<f64> = Decl::real("agent[{}].sensor")
            .shape(&[n])
            .input()
            .unit("1")
            .start(0.0)
            .doc("concentration reading at x_i (field.fmu's agent[i].sensor: F plus noise); read only with sensing = estimated"),
        q_ref: Var<f64> = Decl::real("agent[{}].q_ref[{}]")
            .shape(&[n, 3])
            .output()
            .unit("m")
            .doc("reference position q_i for vehicle i to track"),
        p_ref: Var<f64> = Decl::real("agent[{}].p_ref[{}]")
            .shape(&[n, 3])
            .output()
            .unit("m/s")
            .doc("reference velocity p_i for vehicle i to track"),
        grad_used: Var<f64> = Decl::real("agent[{}].grad_used[{}]")
            .shape(&[n, 3])
            .output()
            .unit("1/m")
            .doc("the gradient of F at x_i that the last step used: the input agent[i].grad (sensing = exact) or the estimate (estimated); 0 before the first step"),
        fit: Var<i32> = Decl::integer("agent[{}].fit")
            .shape(&[n])
            .output()
            .doc("what the gradient and Hessian of the last step were: 3 the inputs (sensing = exact), or the estimate's model: 2 quadratic, 1 linear (Hessian 0), 0 none (gradient 0; also before the first step)"),
        lambda2: Var<f64> = Decl::real("lambda2")
            .output()
            .unit("1")
            .doc("algebraic connectivity of the weighted proximity graph of the flocking states (measured: the held x; reference: q) (a_ij = rho_h(||q_j - q_i||_sigma / r_alpha)); 0 when disconnected; exact up to 300 agents, Lanczos beyond"),
        links: Var<i32> = Decl::integer("links")
            .output()
            .doc("number of pairs of the flocking states (measured: the held x; reference: q) closer than r"),
        // The field term reads the held F (and, in `reference`, carries it to q with the held
        // x, gradient and Hessian): direct feed-through from those inputs of every agent.
        energy: Var<f64> = Decl::real("energy")
            .output()
            .unit("m2/s2")
            .depends_on(&[f, x, grad, hess])
            .doc("E = V + k2 sum_i F_i + |p|^2/2 of the flocking states (measured: the held x, v; reference: q, p, F carried to q) with psi_alpha normalised to 0 beyond r (non-increasing under perfect tracking in a convex field)"),
        // With one agent there is no pair: the largest double says so, a finite number, since
        // importers refuse non-finite outputs (OMSimulator did +inf) as the runtime does.
        min_distance: Var<f64> = Decl::real("min_distance")
            .output()
            .unit("m")
            .doc(&format!("smallest pairwise distance of the flocking states (measured: the held x; reference: q) (x, y only in planar mode); {NO_PAIR:e} (the largest double: no pair) for a single agent")),
        d: Var<f64> = param("d", "m", dp.d, "lattice distance d (paper: 7 m)"),
        r: Var<f64> = param("r", "m", dp.r, "interaction range r > d (paper: 1.2 d)"),
        epsilon: Var<f64> = param("epsilon", "1/m2", dp.epsilon, "sigma-norm parameter (paper: 0.1); d_alpha = ||d||_sigma, r_alpha = ||r||_sigma"),
        a: Var<f64> = param("a", "1", dp.a, "action-function constant a, 0 < a <= b (paper: 5)"),
        b: Var<f64> = param("b", "1", dp.b, "action-function constant b (paper: 5)"),
        h: Var<f64> = param("h", "1", dp.h, "bump-function parameter h in (0, 1) (paper: 0.2)"),
        c: Var<f64> = param("c", "1/s", dp.c, "friction c"),
        k1: Var<f64> = param("k1", "1", dp.k1, "Newton (Hessian) gain of the gamma-agent"),
        k2: Var<f64> = param("k2", "1", dp.k2, "gradient gain of the gamma-agent (0.1 for the paper's 3D field; about 30 for its planar field)"),
        v_max: Var<f64> = param("v_max", "m/s", dp.v_max, "speed limit of the reference |p_ref|, for vehicles that cannot follow the paper's filter; 0 = none (the paper)"),
        vz_max: Var<f64> = param("vz_max", "m/s", dp.vz_max, "limit of the vertical reference speed |p_ref[3]| (3D), for vehicles that climb slowly; 0 = none (the paper)"),
        tether_q: Var<f64> = param("tether_q", "1/s", dp.tether_q, "tether of q_ref to the measured x: q_ref' = p_ref - tether_q (q_ref - x); zero under perfect tracking; 0 = none (the paper)"),
        tether_p: Var<f64> = param("tether_p", "1/s", dp.tether_p, "tether of p_ref to the measured v: p_ref' = ... - tether_p (p_ref - v); zero under perfect tracking; 0 = none (the paper)"),
        coupling: Var<Enum<Coupling>> = Decl::enumeration("coupling")
            .parameter()
            .start(dp.coupling)
            .doc("reference (the default: the filter on its own q, p; stable with vehicles slower than the filter) or measured (the paper's eq. 9); both identical under perfect tracking; see the crate docs"),
        delta: Var<f64> = param("delta", "m", dp.delta, "reference coupling: dead-zone radius of the tethers, which act on q_ref - x (m) and p_ref - v (m/s) only beyond it; unused by measured"),
        d_safe: Var<f64> = param("d_safe", "m", dp.d_safe, "safety distance the vehicles' short-range repulsion keeps, on their measured x, v in both couplings (acts within 2 d_safe; default 2.5 Hippocampus lengths); 0 = none (the paper)"),
        k_safe: Var<f64> = param("k_safe", "1/s2", dp.k_safe, "stiffness k of that repulsion: k d_safe at d_safe, 4 k d_safe at coincidence, approach damped at 2 sqrt(k); a push below k d_safe per agent cannot hold a pair closer than d_safe"),
        reach: Var<f64> = param("reach", "m", dp.reach, "lag |q_ref - x| beyond which a reference slows down to wait for its vehicle (the part of p_ref leading away from the vehicle scaled by sigma, falling from 1 at reach to 0 at 2 reach); 0 = never (the paper)"),
        q0: Var<f64> = Decl::real("agent[{}].q0[{}]")
            .shape(&[n, 3])
            .parameter()
            .unit("m")
            .starts(start.to_vec())
            .doc("initial reference position (set it to the vehicle's start position)"),
        p0: Var<f64> = Decl::real("agent[{}].p0[{}]")
            .shape(&[n, 3])
            .parameter()
            .unit("m/s")
            .start(0.0)
            .doc("initial reference velocity"),
        sensing: Var<Enum<Sensing>> = Decl::enumeration("sensing")
            .parameter()
            .start(Sensing::Exact)
            .doc("exact (the default: the inputs grad and hess, the paper) or estimated (a quadratic fitted to the agent's own recent readings and its neighbours' within r; docs/design.md §8)"),
        memory: Var<f64> = Decl::real("estimator.memory")
            .parameter()
            .unit("s")
            .min(0.0)
            .start(2.0)
            .doc("sensing = estimated: time constant of the weight exp(-age / memory) of an agent's own past readings (at most 16 of them); 0 = only the readings of now"),
        c_f: Var<f64> = param("theorem2.c_F", "1/m2", 4.0, "Lipschitz constant of grad F for the Theorem 2 margin (4 for the paper's 3D field)"),
        gamma_out: Var<f64> = param("theorem2.gamma_out", "1", 4.06, "tracking performance of the vehicles for the Theorem 2 margin (paper: 4.06)"),
        beta_d: Var<f64> = param("beta.d", "m", bp.d_beta, "distance kept from obstacles d' (Olfati-Saber: 0.6 d)"),
        beta_r: Var<f64> = param("beta.r", "m", bp.r_beta, "obstacle sensing range r' (1.2 d')"),
        beta_h: Var<f64> = param("beta.h", "1", bp.h_beta, "bump parameter of the obstacle terms"),
        beta_c1: Var<f64> = param("beta.c1", "1", bp.c1, "gain of the obstacle repulsion"),
        beta_c2: Var<f64> = param("beta.c2", "1/s", bp.c2, "gain of the obstacle velocity matching"),
        sphere_centre: Var<f64> = Decl::real("sphere[{}].centre[{}]")
            .shape(&[ns, 3])
            .parameter()
            .unit("m")
            .start(0.0)
            .doc("centre of sphere obstacle j"),
        sphere_radius: Var<f64> = Decl::real("sphere[{}].radius")
            .shape(&[ns])
            .parameter()
            .unit("m")
            .start(1.0)
            .min(0.0)
            .doc("radius of sphere obstacle j"),
        plane_point: Var<f64> = Decl::real("plane[{}].point[{}]")
            .shape(&[np, 3])
            .parameter()
            .unit("m")
            .start(0.0)
            .doc("a point of plane obstacle j"),
        plane_normal: Var<f64> = Decl::real("plane[{}].normal[{}]")
            .shape(&[np, 3])
            .parameter()
            .unit("1")
            .starts((0..np).flat_map(|_| [0.0, 0.0, 1.0]).collect())
            .doc("normal of plane obstacle j (any length > 0)"),
    }
}

/// What a call of flock.fmu can fail with (the log line's text).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FmuError {
    /// A stored FMU state of another number of agents.
    #[error("the FMU state's network has {state} agents, this FMU {fmu}")]
    StateAgents {
        /// Agents in the stored state.
        state: usize,
        /// Agents of this FMU.
        fmu: usize,
    },
    /// A stored FMU state with non-finite reference states.
    #[error("the FMU state's reference positions or velocities are not finite")]
    StateNotFinite,
    /// A non-finite `agent[i].q0` or `agent[i].p0`.
    #[error("agent[i].q0 / p0 must be finite, got {0}")]
    InitialNotFinite(f64),
    /// The network refused its parameters or inputs.
    #[error(transparent)]
    Flock(#[from] FlockError),
    /// Outputs or a step asked for before initialisation.
    #[error("{0}")]
    NotInitialised(&'static str),
    /// A step of unbounded work.
    #[error(transparent)]
    Work(#[from] TooMuchWork),
    /// The reference state of an agent stopped being finite within a step.
    #[error("reference state of agent {0} is no longer finite (non-finite inputs?)")]
    Diverged(usize),
}

/// A fixed Real parameter of flock.fmu.
fn param(name: &str, unit: &'static str, start: f64, doc: &str) -> Decl<f64> {
    Decl::real(name)
        .parameter()
        .unit(unit)
        .start(start)
        .doc(doc)
}

// flock.fmu's `coupling` enumeration: the items and their names are [`Coupling::ITEMS`], in
// crate::network beside the coupling they name.
impl Item for Coupling {
    const TYPE_NAME: &'static str = "FlockCoupling";
    const DESCRIPTION: &'static str = "What the filter's forces are evaluated on";
    const ITEMS: &'static [(&'static str, &'static str)] = &Coupling::ITEMS;
    fn from_item(value: i32) -> Option<Self> {
        Coupling::from_item(value)
    }
    fn item(self) -> i32 {
        Coupling::item(self)
    }
}

/// The flock FMU: variable handles plus the network (the FMU state).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FlockFmu {
    config: FlockConfig,
    v: Vars,
    /// None until initialised.
    net: Option<Network>,
    /// The agents' past readings (sensing = estimated).
    memory: Memory,
    /// The gradient each agent's last step used (the output `grad_used`).
    used: Vec<[f64; 3]>,
    /// Where it came from (the output `fit`).
    fits: Vec<i32>,
    #[serde(skip)]
    grid: CellGrid,
}

fn rows3(s: &[f64]) -> Vec<[f64; 3]> {
    s.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

fn rows6(s: &[f64]) -> Vec<[f64; 6]> {
    s.chunks_exact(6)
        .map(|c| [c[0], c[1], c[2], c[3], c[4], c[5]])
        .collect()
}

impl FlockFmu {
    /// The parameters the variable values describe.
    pub fn params(&self, values: &Values) -> Params {
        let v = &self.v;
        let mut obstacles = Vec::new();
        let (sc, sr) = (v.sphere_centre.of(values), v.sphere_radius.of(values));
        for j in 0..self.config.spheres {
            obstacles.push(Obstacle::Sphere {
                centre: [sc[3 * j], sc[3 * j + 1], sc[3 * j + 2]],
                radius: sr[j],
            });
        }
        let (pp, pn) = (v.plane_point.of(values), v.plane_normal.of(values));
        for j in 0..self.config.planes {
            obstacles.push(Obstacle::Plane {
                point: [pp[3 * j], pp[3 * j + 1], pp[3 * j + 2]],
                normal: [pn[3 * j], pn[3 * j + 1], pn[3 * j + 2]],
            });
        }
        Params {
            d: v.d.get(values),
            r: v.r.get(values),
            epsilon: v.epsilon.get(values),
            a: v.a.get(values),
            b: v.b.get(values),
            h: v.h.get(values),
            c: v.c.get(values),
            k1: v.k1.get(values),
            k2: v.k2.get(values),
            v_max: v.v_max.get(values),
            vz_max: v.vz_max.get(values),
            tether_q: v.tether_q.get(values),
            tether_p: v.tether_p.get(values),
            coupling: v.coupling.get(values),
            delta: v.delta.get(values),
            d_safe: v.d_safe.get(values),
            k_safe: v.k_safe.get(values),
            reach: v.reach.get(values),
            substep: Params::default().substep,
            dim: self.config.dim,
            obstacles,
            beta: BetaParams {
                d_beta: v.beta_d.get(values),
                r_beta: v.beta_r.get(values),
                h_beta: v.beta_h.get(values),
                c1: v.beta_c1.get(values),
                c2: v.beta_c2.get(values),
            },
        }
    }

    /// The network (after initialisation).
    pub fn network(&self) -> Option<&Network> {
        self.net.as_ref()
    }
}

impl Model for FlockFmu {
    type Config = FlockConfig;
    type Error = FmuError;

    const INFO: ModelInfo = ModelInfo {
        name: "shoal.flock",
        identifier: "flock",
        description: "Flocking-filter network of N agents (Olfati-Saber alpha-lattice + Newton-type gamma-agent, on its own reference states (coupling = reference, the default) or at the vehicles' measured states (measured, the paper's eq. 9)): reference positions and velocities for the vehicles to track, with lambda2, links, energy and minimum distance",
        default_experiment: (0.0, 200.0, 0.1),
    };

    fn declare(config: &FlockConfig, t: &mut Table) -> Self {
        let start = lattice_start(config.agents, config.dim);
        let v = Vars::declare(
            t,
            config.agents,
            &start,
            &Params::default(),
            &BetaParams::default(),
            config.spheres,
            config.planes,
        );
        // At initialisation the filter state is (q0, p0) as given (Network::new): agent i's
        // references are its own start values, not every parameter.
        t.initially_on_row(&v.q_ref, &[&v.q0]);
        t.initially_on_row(&v.p_ref, &[&v.p0]);
        // What the last step used: 0 before the first.
        t.initially_constant(&v.grad_used);
        t.initially_constant(&v.fit);
        FlockFmu {
            config: config.clone(),
            v,
            net: None,
            memory: Memory::new(config.agents),
            used: vec![[0.0; 3]; config.agents],
            fits: vec![0; config.agents],
            grid: CellGrid::new(),
        }
    }

    fn rebind(&mut self, live: &Self) {
        // The configuration and the variable handles are this instance's, not the state's.
        self.config.clone_from(&live.config);
        self.v.clone_from(&live.v);
    }

    fn check_state(&self, _values: &Values) -> Result<(), FmuError> {
        let Some(net) = &self.net else {
            return Ok(());
        };
        if net.len() != self.config.agents {
            return Err(FmuError::StateAgents {
                state: net.len(),
                fmu: self.config.agents,
            });
        }
        let kept = [self.memory.len(), self.used.len(), self.fits.len()];
        if kept.iter().any(|&k| k != net.len()) {
            return Err(FmuError::StateAgents {
                state: kept.into_iter().min().unwrap_or(0),
                fmu: self.config.agents,
            });
        }
        if !net
            .q()
            .iter()
            .chain(net.p())
            .chain(&self.used)
            .flatten()
            .all(|x| x.is_finite())
            || !self.memory.is_finite()
        {
            return Err(FmuError::StateNotFinite);
        }
        Ok(())
    }

    fn initialize(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), FmuError> {
        let params = self.params(values);
        let q0 = rows3(self.v.q0.of(values));
        let p0 = rows3(self.v.p0.of(values));
        if let Some(bad) = q0.iter().chain(&p0).flatten().find(|x| !x.is_finite()) {
            return Err(FmuError::InitialNotFinite(*bad));
        }
        let net = Network::new(params, q0, p0)?;
        let p = &net.dynamics().params;
        let t2 = theorem2(
            &net.dynamics().kernel,
            p.c,
            p.k1,
            p.k2,
            self.v.c_f.get(values),
            self.v.gamma_out.get(values),
            p.dim,
        );
        ctx.info(t2.summary());
        self.net = Some(net);
        self.memory = Memory::new(self.config.agents);
        self.used = vec![[0.0; 3]; self.config.agents];
        self.fits = vec![0; self.config.agents];
        Ok(())
    }

    fn outputs(&mut self, values: &mut Values, _ctx: &mut Context) -> Result<(), FmuError> {
        let net = self.net.as_ref().ok_or(FmuError::NotInitialised(
            "flock outputs read before initialisation",
        ))?;
        let (q, p) = (net.q(), net.p());
        for (dst, src) in [
            (self.v.q_ref, q),
            (self.v.p_ref, p),
            (self.v.grad_used, &self.used),
        ] {
            for (o, s) in dst.of_mut(values).chunks_exact_mut(3).zip(src) {
                o.copy_from_slice(s);
            }
        }
        let dy = net.dynamics();
        let planar = dy.params.planar();
        let (fq, fp) = net.flocking_states();
        let g = Graph::proximity(&dy.kernel, &mut self.grid, fq, planar, true);
        self.v
            .links
            .set(values, i32::try_from(g.links()).unwrap_or(i32::MAX));
        self.v.fit.of_mut(values).copy_from_slice(&self.fits);
        self.v.lambda2.set(values, g.lambda2().value);
        let md = min_distance(&mut self.grid, fq, dy.params.r, planar).unwrap_or(NO_PAIR);
        self.v.min_distance.set(values, md);
        let (x, grad, hess) = (
            rows3(self.v.x.of(values)),
            rows3(self.v.grad.of(values)),
            rows6(self.v.hess.of(values)),
        );
        let m = Measured {
            x: &x,
            v: &[],
            grad: &grad,
            hess: &hess,
        };
        let f = net.flocking_field_values(&m, self.v.f.of(values));
        let e = energy(
            &dy.kernel,
            &mut self.grid,
            fq,
            fp,
            Some(&f),
            dy.params.k2,
            planar,
        );
        self.v.energy.set(values, e.total);
        Ok(())
    }

    fn step(&mut self, values: &mut Values, h: f64, ctx: &mut Context) -> Result<(), FmuError> {
        let net = self
            .net
            .as_mut()
            .ok_or(FmuError::NotInitialised("doStep before initialisation"))?;
        fmu_core::check_step_work(h, net.dynamics().params.substep, "the filter's sub-step")?;
        let (x, v) = (rows3(self.v.x.of(values)), rows3(self.v.v.of(values)));
        let (grad, hess) = match self.v.sensing.get(values) {
            Sensing::Exact => {
                self.fits.fill(FIT_EXACT);
                (rows3(self.v.grad.of(values)), rows6(self.v.hess.of(values)))
            }
            Sensing::Estimated => {
                let sensor = self.v.sensor.of(values);
                let p = &net.dynamics().params;
                let estimates = self.memory.estimates(
                    &mut self.grid,
                    ctx.time,
                    &x,
                    sensor,
                    p.r,
                    self.v.memory.get(values),
                    p.planar(),
                );
                self.memory.record(ctx.time, &x, sensor);
                for (f, e) in self.fits.iter_mut().zip(&estimates) {
                    *f = fit_output(e.fit);
                }
                estimates.iter().map(|e| (e.grad, e.hess)).unzip()
            }
        };
        self.used.clone_from(&grad);
        net.step_measured(
            h,
            &Measured {
                x: &x,
                v: &v,
                grad: &grad,
                hess: &hess,
            },
        )?;
        if let Some(i) = net
            .q()
            .iter()
            .chain(net.p())
            .position(|s| !s.iter().all(|c| c.is_finite()))
        {
            return Err(FmuError::Diverged(i % net.len() + 1));
        }
        Ok(())
    }
}
