//! auv.fmu: one vehicle with the interface of docs/design.md §3.
//!
//! Resources: `resources/controller.json` holds the controllers (keys `inner`, `outer`,
//! `planar_unicycle`, layout in [`crate::controller`]). It is validated at instantiation, so a
//! controller with wrong dimensions or non-finite entries makes `fmi2Instantiate` fail with a log
//! line naming the matrix and the grid point. It is needed only for `control = internal`.
//!
//! State: the [`VehicleState`] (plant, controller states, held commands, update counters) is the
//! serialised FMU state. The discretised controllers are not serialised (they are derived from
//! the resource and the parameters); after `fmi2DeSerializeFMUstate` they are rebuilt from the
//! resources directory recorded at instantiation.

use std::marker::PhantomData;
use std::path::PathBuf;
use std::sync::Arc;

use fmu_core::{Context, Decl, Enum, Model, ModelInfo, Resources, Table, Values, Var};
use serde::{Deserialize, Serialize};

use crate::FmuError;
use crate::fleet::{Fleet, Pose};
use crate::params::{HippoParams, HippoVars, MAX_SUBSTEP, MIN_PERIOD};
use crate::unicycle::Unicycle;
use crate::vehicle::{ControlMode, ControllerSet, Inputs, ModelKind, VehicleConfig, VehicleState};

/// The largest magnitude a stored vehicle state may hold (positions in m, angles in rad, rates,
/// times in s): far beyond anything a vehicle reaches, and far enough below overflow that one
/// step from it cannot turn into inf - inf = NaN inside the controllers.
pub const STATE_BOUND: f64 = 1e12;

/// The controller resource's file name inside `resources/`.
pub const CONTROLLER_FILE: &str = "controller.json";

/// Nothing about auv.fmu is fixed at export beyond the controller resource: one vehicle per
/// instance, every physical quantity a parameter.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AuvConfig {}

fmu_core::items!(ModelKind = "AuvModel", "Vehicle model" {
    Hippocampus = "hippocampus": "Fossen 6-DOF Hippocampus (paper §3.1, Table 1)",
    Unicycle = "unicycle": "planar dynamic unicycle, handle point d ahead of the axle (paper §5.3), in the plane D = x0[3]",
});

fmu_core::items!(ControlMode = "AuvControl", "Who drives the rotors" {
    Internal = "internal": "the cascaded LPV loops of resources/controller.json (unicycle: its planar LPV controller)",
    External = "external": "f_cmd and tau_cmd through the allocation and rotor saturation (unicycle: u1 = f_cmd, u2 = tau_cmd[3])",
});

fmu_core::variables! {
    /// Handles on every variable of auv.fmu, each declared here once (the physical parameters in
    /// [`HippoParams`]).
    #[derive(Debug, Clone, Serialize, Deserialize)]
    struct Vars;
    names VarNames;
    fn declare(t, fleet: Option<usize>);
    {
        q_ref: Var<f64> = Decl::real("q_ref[{}]")
            .shape(&[3])
            .input()
            .unit("m")
            .start(0.0)
            .doc("position reference (N, E, D) sampled at the communication point; tracked as q_ref + p_ref (t - t_c) within the step")
            .repeated(per_vehicle(fleet)),
        p_ref: Var<f64> = Decl::real("p_ref[{}]")
            .shape(&[3])
            .input()
            .unit("m/s")
            .start(0.0)
            .doc("reference velocity (NED), integrated from q_ref within a communication step")
            .repeated(per_vehicle(fleet)),
        current: Var<f64> = Decl::real("current[{}]")
            .shape(&[3])
            .input()
            .unit("m/s")
            .start(0.0)
            .doc("ocean current (NED); added mass and damping act on the velocity relative to the water")
            .repeated(per_vehicle(fleet)),
        f_cmd: Var<f64> = Decl::real("f_cmd")
            .input()
            .unit("N")
            .start(0.0)
            .doc("thrust command (control = external)")
            .repeated(per_vehicle(fleet)),
        tau_cmd: Var<f64> = Decl::real("tau_cmd[{}]")
            .shape(&[3])
            .input()
            .unit("N.m")
            .start(0.0)
            .doc("roll, pitch, yaw torque commands (control = external)")
            .repeated(per_vehicle(fleet)),
        x: Var<f64> = Decl::real("x[{}]")
            .shape(&[3])
            .output()
            .unit("m")
            .doc("position (N, E, D); unicycle: handle point")
            .repeated(per_vehicle(fleet)),
        v: Var<f64> = Decl::real("v[{}]")
            .shape(&[3])
            .output()
            .unit("m/s")
            .doc("inertial velocity (NED) = R(euler) nu[1..3]")
            .repeated(per_vehicle(fleet)),
        euler: Var<f64> = Decl::real("euler[{}]")
            .shape(&[3])
            .output()
            .unit("rad")
            .doc("roll, pitch, yaw (ZYX Euler angles; yaw not wrapped)")
            .repeated(per_vehicle(fleet)),
        nu: Var<f64> = Decl::real("nu[{}]")
            .shape(&[6])
            .output()
            .doc("body velocity u, v, w [m/s] and rates p, q, r [rad/s]")
            .repeated(per_vehicle(fleet)),
        f: Var<f64> = Decl::real("f")
            .output()
            .unit("N")
            .doc("thrust applied after allocation and rotor saturation")
            .repeated(per_vehicle(fleet)),
        tau: Var<f64> = Decl::real("tau[{}]")
            .shape(&[3])
            .output()
            .unit("N.m")
            .doc("torques applied after allocation and rotor saturation")
            .repeated(per_vehicle(fleet)),
        track_error: Var<f64> = Decl::real("track_error")
            .output()
            .unit("m")
            .doc("|q_ref + p_ref (t - t_c) - x| at the end of the step")
            .repeated(per_vehicle(fleet)),
        saturated_time: Var<f64> = Decl::real("saturated_time")
            .output()
            .unit("s")
            .doc("time so far during which at least one rotor was at its thrust limit")
            .repeated(per_vehicle(fleet)),
        model: Var<Enum<ModelKind>> = Decl::enumeration("model")
            .parameter()
            .start(ModelKind::Hippocampus)
            .doc("vehicle model: hippocampus or unicycle"),
        control: Var<Enum<ControlMode>> = Decl::enumeration("control")
            .parameter()
            .start(ControlMode::Internal)
            .doc("internal (LPV loops) or external (f_cmd, tau_cmd)"),
        x0: Var<f64> = Decl::real("x0[{}]")
            .shape(&[3])
            .parameter()
            .unit("m")
            .start(0.0)
            .doc("initial position (the vehicle starts at rest)")
            .repeated(per_vehicle(fleet)),
        euler0: Var<f64> = Decl::real("euler0[{}]")
            .shape(&[3])
            .parameter()
            .unit("rad")
            .start(0.0)
            .doc("initial roll, pitch, yaw")
            .repeated(per_vehicle(fleet)),
        params: HippoVars = HippoParams::default(),
        uni_d: Var<f64> = Decl::real("unicycle.d")
            .parameter()
            .unit("m")
            .start(0.2)
            .doc("unicycle handle-point distance ahead of the axle"),
        uni_m: Var<f64> = Decl::real("unicycle.m")
            .parameter()
            .unit("kg")
            .start(1.0)
            .doc("unicycle mass"),
        uni_iz: Var<f64> = Decl::real("unicycle.Iz")
            .parameter()
            .unit("kg.m2")
            .start(1.0)
            .doc("unicycle yaw inertia"),
        substep: Var<f64> = Decl::real("substep")
            .parameter()
            .unit("s")
            .start(1e-3)
            .min(MIN_PERIOD)
            .max(MAX_SUBSTEP)
            .doc("largest RK4 sub-step, at most 1 ms; sub-steps end exactly on communication points"),
        inner_period: Var<f64> = Decl::real("inner_period")
            .parameter()
            .unit("s")
            .start(1e-3)
            .min(MIN_PERIOD)
            .doc("attitude controller update period (exact ZOH discretisation at this period)"),
        outer_period: Var<f64> = Decl::real("outer_period")
            .parameter()
            .unit("s")
            .start(0.033)
            .min(MIN_PERIOD)
            .doc("position controller update period"),
    }
}

/// The group a swarm's per-vehicle variables are repeated over ([`Decl::repeated`]): `x[{}]` of
/// auv.fmu is `vehicle[{}].x[{}]` of swarm.fmu (FMI 3.0: the array `vehicle.x`, N x 3).
pub const VEHICLE_GROUP: &str = "vehicle";

fn per_vehicle(fleet: Option<usize>) -> Option<(&'static str, usize)> {
    fleet.map(|n| (VEHICLE_GROUP, n))
}

/// What tells auv.fmu and swarm.fmu apart: their identity and how many vehicles they hold. Both
/// are the one [`VehiclesFmu`]; everything else (variables, checks, stepping) is shared.
pub trait Packaging: std::fmt::Debug + Clone + Send + 'static {
    /// The FMU's identity.
    const INFO: ModelInfo;
    /// What is fixed at export.
    type Config: Serialize
        + serde::de::DeserializeOwned
        + Default
        + Clone
        + std::fmt::Debug
        + PartialEq;
    /// `None`: one vehicle whose variables are not grouped (auv.fmu); `Some(n)`: n vehicles,
    /// each variable repeated over `vehicle[i]` (swarm.fmu).
    fn fleet(config: &Self::Config) -> Option<usize>;
}

/// auv.fmu: one vehicle per instance.
#[derive(Debug, Clone)]
pub struct One;

impl Packaging for One {
    const INFO: ModelInfo = ModelInfo {
        name: "shoal.auv",
        identifier: "auv",
        description: "Hippocampus micro-AUV: Fossen 6-DOF plant with ocean current and four saturating rotors, cascaded gridded LPV tracking loops (or external control), or the planar dynamic unicycle",
        default_experiment: (0.0, 60.0, 0.01),
    };
    type Config = AuvConfig;
    fn fleet(_: &AuvConfig) -> Option<usize> {
        None
    }
}

/// What is fixed when swarm.fmu is exported: the number of vehicles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SwarmConfig {
    /// Number of vehicles N (at least 1).
    pub vehicles: usize,
}

impl Default for SwarmConfig {
    fn default() -> Self {
        SwarmConfig { vehicles: 20 }
    }
}

/// swarm.fmu: N vehicles in one instance, stepped together ([`Fleet`]).
#[derive(Debug, Clone)]
pub struct Swarm;

impl Packaging for Swarm {
    const INFO: ModelInfo = ModelInfo {
        name: "shoal.swarm",
        identifier: "swarm",
        description: "N Hippocampus micro-AUVs in one FMU, stepped together with each vehicle's controller updates computed across vehicles: per vehicle the plant, loops, parameters and outputs of auv.fmu, with the same results",
        default_experiment: (0.0, 60.0, 0.01),
    };
    type Config = SwarmConfig;
    fn fleet(config: &SwarmConfig) -> Option<usize> {
        // shoal exports 1 vehicle or more (`--agents`); a configuration edited to 0 gets one
        // vehicle rather than an FMU without a vehicle's variables.
        Some(config.vehicles.max(1))
    }
}

/// auv.fmu.
pub type AuvFmu = VehiclesFmu<One>;
/// swarm.fmu.
pub type SwarmFmu = VehiclesFmu<Swarm>;

fmu_core::variables! {
    /// The variables only swarm.fmu has (declared after [`Vars`], so auv.fmu's value
    /// references are the same in both).
    #[derive(Debug, Clone, Serialize, Deserialize)]
    struct SwarmVars;
    names SwarmVarNames;
    fn declare(t);
    {
        threads: Var<i32> = Decl::integer("threads")
            .parameter()
            .range(1, MAX_THREADS)
            .start(1)
            .doc("threads a step divides the vehicles between, in whole groups of four (the results do not depend on it)"),
    }
}

/// The most threads swarm.fmu's `threads` accepts.
pub const MAX_THREADS: i32 = 256;

/// auv.fmu and swarm.fmu: the variable handles, the controller resource and the vehicles.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct VehiclesFmu<P: Packaging> {
    v: Vars,
    /// swarm.fmu's own variables (none for auv.fmu).
    swarm: Option<SwarmVars>,
    /// `None` for auv.fmu, `Some(n)` for a swarm of n ([`Packaging::fleet`]).
    fleet: Option<usize>,
    #[serde(skip)]
    resource_dir: Option<PathBuf>,
    /// The validated controller file, discretised for (inner_period, outer_period).
    #[serde(skip)]
    ctrl: Option<(f64, f64, ControllerSet)>,
    #[serde(skip)]
    ctrl_text: Option<Arc<String>>,
    #[serde(skip)]
    vehicles: Option<Fleet>,
    /// The vehicles' dynamic states as of the last step (what a serialised FMU state carries).
    state: Option<Vec<VehicleState>>,
    #[serde(skip)]
    packaging: PhantomData<P>,
}

impl<P: Packaging> VehiclesFmu<P> {
    fn count(&self) -> usize {
        self.fleet.unwrap_or(1)
    }

    /// `e` as the FMU reports it for vehicle `i` (0-based): named by its 1-based index in a
    /// swarm, as it is for auv.fmu.
    fn of_vehicle(&self, i: usize, e: FmuError) -> FmuError {
        match self.fleet {
            None => e,
            Some(_) => FmuError::InVehicle {
                index: i + 1,
                source: Box::new(e),
            },
        }
    }

    /// The parameters every vehicle shares; the start pose is the first vehicle's
    /// ([`Self::poses`] has each one's).
    fn config(&self, values: &Values) -> VehicleConfig {
        let v = &self.v;
        let pose = self.poses(values)[0];
        VehicleConfig {
            model: v.model.get(values),
            control: v.control.get(values),
            params: v.params.get(values),
            unicycle: Unicycle {
                d: v.uni_d.get(values),
                m: v.uni_m.get(values),
                iz: v.uni_iz.get(values),
            },
            x0: pose.x0,
            euler0: pose.euler0,
            substep: v.substep.get(values),
            inner_period: v.inner_period.get(values),
            outer_period: v.outer_period.get(values),
        }
    }

    fn poses(&self, values: &Values) -> Vec<Pose> {
        let (x0, euler0) = (self.v.x0.of(values), self.v.euler0.of(values));
        (0..self.count())
            .map(|i| Pose {
                x0: three(x0, i),
                euler0: three(euler0, i),
            })
            .collect()
    }

    /// Every vehicle's inputs, refusing a non-finite one (named by its vehicle).
    fn inputs(&self, values: &Values) -> Result<Vec<Inputs>, FmuError> {
        let v = &self.v;
        let (q, p, c) = (v.q_ref.of(values), v.p_ref.of(values), v.current.of(values));
        let (f, tau) = (v.f_cmd.of(values), v.tau_cmd.of(values));
        (0..self.count())
            .map(|k| {
                let inp = Inputs {
                    q_ref: three(q, k),
                    p_ref: three(p, k),
                    current: three(c, k),
                    f_cmd: f[k],
                    tau_cmd: three(tau, k),
                };
                match [inp.q_ref, inp.p_ref, inp.current, inp.tau_cmd]
                    .iter()
                    .flatten()
                    .chain(std::iter::once(&inp.f_cmd))
                    .enumerate()
                    .find(|(_, x)| !x.is_finite())
                {
                    Some((i, x)) => Err(self.of_vehicle(k, FmuError::Input { i, x: *x })),
                    None => Ok(inp),
                }
            })
            .collect()
    }

    fn text(&mut self) -> Result<Option<Arc<String>>, FmuError> {
        if self.ctrl_text.is_none()
            && let Some(dir) = &self.resource_dir
        {
            let path = dir.join(CONTROLLER_FILE);
            if path.exists() {
                let text = std::fs::read_to_string(&path).map_err(|source| FmuError::Read {
                    path: path.clone(),
                    source,
                })?;
                self.ctrl_text = Some(Arc::new(text));
            }
        }
        Ok(self.ctrl_text.clone())
    }

    fn controllers(&mut self, inner: f64, outer: f64) -> Result<ControllerSet, FmuError> {
        if let Some((i, o, set)) = &self.ctrl
            && *i == inner
            && *o == outer
        {
            return Ok(set.clone());
        }
        let set = match self.text()? {
            Some(text) => {
                ControllerSet::from_json_str(&text, inner, outer).map_err(FmuError::Controller)?
            }
            None => ControllerSet::default(),
        };
        self.ctrl = Some((inner, outer, set.clone()));
        Ok(set)
    }

    /// The vehicles at rest at their initial poses. Their clock starts at 0 whatever the
    /// experiment's start time: the dynamics do not depend on absolute time, and the controller
    /// instants t0 + k T computed near t = 1e9 s would round to 1e-7 s, so a start at 1e9 s
    /// would compute something else than a start at 0.
    fn build(&mut self, values: &Values) -> Result<Fleet, FmuError> {
        let cfg = self.config(values);
        let poses = self.poses(values);
        let set = self.controllers(cfg.inner_period, cfg.outer_period)?;
        let mut fleet = Fleet::new(cfg, &poses, &set, 0.0).map_err(|e| {
            let err = if self.resource_dir.is_none() && cfg.control == ControlMode::Internal {
                FmuError::NoResources(e.source)
            } else {
                FmuError::Vehicle(e.source)
            };
            self.of_vehicle(e.index - 1, err)
        })?;
        if let Some(s) = &self.swarm {
            // The range is declared, so the value is 1..=MAX_THREADS.
            fleet.set_threads(usize::try_from(s.threads.get(values)).unwrap_or(1));
        }
        Ok(fleet)
    }

    /// The live vehicles; rebuilt from the parameters and the serialised state after
    /// `fmi2DeSerializeFMUstate`.
    fn vehicles(&mut self, values: &Values) -> Result<&mut Fleet, FmuError> {
        if self.vehicles.is_none() {
            let mut fleet = self.build(values)?;
            if let Some(s) = &self.state {
                fleet
                    .restore(s)
                    .map_err(|e| self.of_vehicle(e.index - 1, FmuError::Vehicle(e.source)))?;
            }
            self.vehicles = Some(fleet);
        }
        Ok(self.vehicles.as_mut().expect("built above"))
    }

    /// The shortest interval a step is cut into (RK4 sub-step or controller period), and the
    /// variable that sets it.
    fn finest_period(&self, cfg: &VehicleConfig) -> (f64, &'static str) {
        let mut finest = (cfg.substep, "substep");
        if cfg.control == ControlMode::Internal {
            let periods = match cfg.model {
                ModelKind::Hippocampus => vec![
                    (cfg.inner_period, "inner_period"),
                    (cfg.outer_period, "outer_period"),
                ],
                ModelKind::Unicycle => self
                    .planar_period()
                    .map(|ts| vec![(ts, "the planar_unicycle controller's ts")])
                    .unwrap_or_default(),
            };
            for p in periods {
                if p.0 < finest.0 {
                    finest = p;
                }
            }
        }
        finest
    }

    fn planar_period(&self) -> Option<f64> {
        self.ctrl
            .as_ref()
            .and_then(|c| c.2.planar.as_ref())
            .map(|p| p.ts)
    }

    /// A stored vehicle state's values, clocks and update counters against `cfg`.
    fn check_vehicle_state(&self, s: &VehicleState, cfg: &VehicleConfig) -> Result<(), FmuError> {
        // Every real, planar_guide included (the list this check kept by hand had left it out).
        let absurd = s.reals().find(|x| !x.is_finite() || x.abs() > STATE_BOUND);
        if let Some(x) = absurd {
            return Err(FmuError::StateBound(*x));
        }
        if !(s.t0 <= s.t_ref && s.t_ref <= s.t) {
            return Err(FmuError::TimesOutOfOrder {
                t0: s.t0,
                t_ref: s.t_ref,
                t: s.t,
            });
        }
        // The next step fires every update due since the last one: a counter far behind its
        // clock would fire (t - t0) / T updates in one step.
        let mut loops = Vec::new();
        if cfg.control == ControlMode::Internal {
            match cfg.model {
                ModelKind::Hippocampus => {
                    loops.push(("outer_period", s.k_outer, cfg.outer_period));
                    loops.push(("inner_period", s.k_inner, cfg.inner_period));
                }
                ModelKind::Unicycle => {
                    if let Some(ts) = self.planar_period() {
                        loops.push(("planar_unicycle ts", s.k_inner, ts));
                    }
                }
            }
        }
        for (name, k, period) in loops {
            let due = (s.t - s.t0) / period;
            if (k as f64 - due).abs() > 2.0 {
                return Err(FmuError::Counter {
                    name,
                    period,
                    k,
                    due,
                    t: s.t,
                });
            }
        }
        Ok(())
    }
}

/// Entries `3 i .. 3 i + 3` of `s`: vehicle i's triple.
fn three(s: &[f64], i: usize) -> [f64; 3] {
    [s[3 * i], s[3 * i + 1], s[3 * i + 2]]
}

impl<P: Packaging> Model for VehiclesFmu<P> {
    type Config = P::Config;
    type Error = FmuError;

    const INFO: ModelInfo = P::INFO;

    fn declare(config: &P::Config, t: &mut Table) -> Self {
        let fleet = P::fleet(config);
        VehiclesFmu {
            v: Vars::declare(t, fleet),
            swarm: fleet.map(|_| SwarmVars::declare(t)),
            fleet,
            resource_dir: None,
            ctrl: None,
            ctrl_text: None,
            vehicles: None,
            state: None,
            packaging: PhantomData,
        }
    }

    fn check_state(&self, values: &Values) -> Result<(), FmuError> {
        let Some(states) = &self.state else {
            return Ok(());
        };
        if states.len() != self.count() {
            return Err(FmuError::StateVehicles {
                state: states.len(),
                fmu: self.count(),
            });
        }
        let cfg = self.config(values);
        for (i, s) in states.iter().enumerate() {
            self.check_vehicle_state(s, &cfg)
                .map_err(|e| self.of_vehicle(i, e))?;
        }
        Ok(())
    }

    fn rebind(&mut self, live: &Self) {
        // The variable handles are fixed by this instance's configuration, not by the state.
        self.v.clone_from(&live.v);
        self.swarm.clone_from(&live.swarm);
        self.fleet = live.fleet;
        // The controller comes from this instance's resources, not from where the state was
        // taken (possibly another process, whose unpacked FMU is gone).
        self.resource_dir.clone_from(&live.resource_dir);
        self.ctrl_text.clone_from(&live.ctrl_text);
        self.ctrl.clone_from(&live.ctrl);
    }

    fn load(&mut self, resources: &Resources) -> Result<(), FmuError> {
        self.resource_dir = resources.dir().map(PathBuf::from);
        // Validate the controller file now, at the default periods, so that a malformed
        // controller fails fmi2Instantiate (naming matrix and point), not a later step.
        let d = VehicleConfig::default();
        self.controllers(d.inner_period, d.outer_period)?;
        Ok(())
    }

    fn initialize(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), FmuError> {
        let fleet = self.build(values)?;
        if let Some(c) = &self.ctrl
            && let Some(inner) = &c.2.inner
            && inner.spectral_radius_at_cell_centres() > 1.0 + 1e-6
        {
            ctx.warn(format!(
                "inner controller: the blended discrete system at a cell centre has spectral radius {:.6} (> 1)",
                inner.spectral_radius_at_cell_centres()
            ));
        }
        self.state = Some(fleet.snapshot());
        self.vehicles = Some(fleet);
        Ok(())
    }

    fn outputs(&mut self, values: &mut Values, _ctx: &mut Context) -> Result<(), FmuError> {
        let v = self.v.clone();
        let fleet = self.vehicles(values)?;
        for i in 0..fleet.len() {
            let o = fleet.outputs(i);
            let triple = |k: usize| 3 * k..3 * k + 3;
            v.x.of_mut(values)[triple(i)].copy_from_slice(&o.x);
            v.v.of_mut(values)[triple(i)].copy_from_slice(&o.v);
            v.euler.of_mut(values)[triple(i)].copy_from_slice(&o.euler);
            v.nu.of_mut(values)[6 * i..6 * i + 6].copy_from_slice(&o.nu);
            v.f.of_mut(values)[i] = o.f;
            v.tau.of_mut(values)[triple(i)].copy_from_slice(&o.tau);
            v.track_error.of_mut(values)[i] = o.track_error;
            v.saturated_time.of_mut(values)[i] = o.saturated_time;
        }
        Ok(())
    }

    fn step(&mut self, values: &mut Values, h: f64, ctx: &mut Context) -> Result<(), FmuError> {
        let inputs = self.inputs(values)?;
        let cfg = self.config(values);
        let (finest, what) = self.finest_period(&cfg);
        fmu_core::check_step_work(h, finest, what)?;
        let fleet = self.vehicles(values)?;
        // A plant that overflows within the step (parameters or inputs far outside the vehicle's
        // envelope, e.g. a current of 1e300 m/s) hands NaN to the controllers, whose f64::clamp
        // then panics. That is a failed step, not an unusable instance: the vehicles are rebuilt
        // from the state of the communication point on the next call.
        if let Err(panic) = fmu_core::catch_panic(|| fleet.step(h, &inputs)) {
            self.vehicles = None;
            return Err(FmuError::Diverged { t: ctx.time, panic });
        }
        let fleet = self.vehicles(values)?;
        let snapshot = fleet.snapshot();
        let diverged = (0..fleet.len()).find(|&i| {
            let out = fleet.outputs(i);
            !out.x.iter().chain(&out.euler).all(|x| x.is_finite())
        });
        self.state = Some(snapshot);
        if let Some(i) = diverged {
            return Err(self.of_vehicle(i, FmuError::NotFinite { t: ctx.time + h }));
        }
        Ok(())
    }
}
