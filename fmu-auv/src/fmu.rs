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

use std::path::PathBuf;
use std::sync::Arc;

use fmu_core::{Context, Decl, Enum, Model, ModelInfo, Resources, Table, Values, Var};
use serde::{Deserialize, Serialize};

use crate::FmuError;
use crate::params::{HippoParams, HippoVars, MAX_SUBSTEP, MIN_PERIOD};
use crate::unicycle::Unicycle;
use crate::vehicle::{
    ControlMode, ControllerSet, Inputs, ModelKind, Vehicle, VehicleConfig, VehicleState,
};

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
    fn declare(t);
    {
        q_ref: Var<f64> = Decl::real("q_ref[{}]")
            .shape(&[3])
            .input()
            .unit("m")
            .start(0.0)
            .doc("position reference (N, E, D) sampled at the communication point; tracked as q_ref + p_ref (t - t_c) within the step"),
        p_ref: Var<f64> = Decl::real("p_ref[{}]")
            .shape(&[3])
            .input()
            .unit("m/s")
            .start(0.0)
            .doc("reference velocity (NED), integrated from q_ref within a communication step"),
        current: Var<f64> = Decl::real("current[{}]")
            .shape(&[3])
            .input()
            .unit("m/s")
            .start(0.0)
            .doc("ocean current (NED); added mass and damping act on the velocity relative to the water"),
        f_cmd: Var<f64> = Decl::real("f_cmd")
            .input()
            .unit("N")
            .start(0.0)
            .doc("thrust command (control = external)"),
        tau_cmd: Var<f64> = Decl::real("tau_cmd[{}]")
            .shape(&[3])
            .input()
            .unit("N.m")
            .start(0.0)
            .doc("roll, pitch, yaw torque commands (control = external)"),
        x: Var<f64> = Decl::real("x[{}]")
            .shape(&[3])
            .output()
            .unit("m")
            .doc("position (N, E, D); unicycle: handle point"),
        v: Var<f64> = Decl::real("v[{}]")
            .shape(&[3])
            .output()
            .unit("m/s")
            .doc("inertial velocity (NED) = R(euler) nu[1..3]"),
        euler: Var<f64> = Decl::real("euler[{}]")
            .shape(&[3])
            .output()
            .unit("rad")
            .doc("roll, pitch, yaw (ZYX Euler angles; yaw not wrapped)"),
        nu: Var<f64> = Decl::real("nu[{}]")
            .shape(&[6])
            .output()
            .doc("body velocity u, v, w [m/s] and rates p, q, r [rad/s]"),
        f: Var<f64> = Decl::real("f")
            .output()
            .unit("N")
            .doc("thrust applied after allocation and rotor saturation"),
        tau: Var<f64> = Decl::real("tau[{}]")
            .shape(&[3])
            .output()
            .unit("N.m")
            .doc("torques applied after allocation and rotor saturation"),
        track_error: Var<f64> = Decl::real("track_error")
            .output()
            .unit("m")
            .doc("|q_ref + p_ref (t - t_c) - x| at the end of the step"),
        saturated_time: Var<f64> = Decl::real("saturated_time")
            .output()
            .unit("s")
            .doc("time so far during which at least one rotor was at its thrust limit"),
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
            .doc("initial position (the vehicle starts at rest)"),
        euler0: Var<f64> = Decl::real("euler0[{}]")
            .shape(&[3])
            .parameter()
            .unit("rad")
            .start(0.0)
            .doc("initial roll, pitch, yaw"),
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

/// auv.fmu: the variable handles, the controller resource and the vehicle.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AuvFmu {
    v: Vars,
    #[serde(skip)]
    resource_dir: Option<PathBuf>,
    /// The validated controller file, discretised for (inner_period, outer_period).
    #[serde(skip)]
    ctrl: Option<(f64, f64, ControllerSet)>,
    #[serde(skip)]
    ctrl_text: Option<Arc<String>>,
    #[serde(skip)]
    vehicle: Option<Vehicle>,
    /// The vehicle's dynamic state as of the last step (what a serialised FMU state carries).
    state: Option<VehicleState>,
}

impl AuvFmu {
    fn config(&self, values: &Values) -> VehicleConfig {
        let v = &self.v;
        let three = |var: &Var<f64>| -> [f64; 3] {
            let s = var.of(values);
            [s[0], s[1], s[2]]
        };
        VehicleConfig {
            model: v.model.get(values),
            control: v.control.get(values),
            params: v.params.get(values),
            unicycle: Unicycle {
                d: v.uni_d.get(values),
                m: v.uni_m.get(values),
                iz: v.uni_iz.get(values),
            },
            x0: three(&v.x0),
            euler0: three(&v.euler0),
            substep: v.substep.get(values),
            inner_period: v.inner_period.get(values),
            outer_period: v.outer_period.get(values),
        }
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

    /// A vehicle at rest at its initial pose. Its clock starts at 0 whatever the experiment's
    /// start time: the dynamics do not depend on absolute time, and the controller instants
    /// t0 + k T computed near t = 1e9 s would round to 1e-7 s, so a start at 1e9 s would compute
    /// something else than a start at 0.
    fn build(&mut self, values: &Values) -> Result<Vehicle, FmuError> {
        let cfg = self.config(values);
        let set = self.controllers(cfg.inner_period, cfg.outer_period)?;
        Vehicle::new(cfg, &set, 0.0).map_err(|e| {
            if self.resource_dir.is_none() && cfg.control == ControlMode::Internal {
                FmuError::NoResources(e)
            } else {
                FmuError::Vehicle(e)
            }
        })
    }

    /// The live vehicle; rebuilt from the parameters and the serialised state after
    /// `fmi2DeSerializeFMUstate`.
    fn vehicle(&mut self, values: &Values) -> Result<&mut Vehicle, FmuError> {
        if self.vehicle.is_none() {
            let mut veh = self.build(values)?;
            if let Some(s) = &self.state {
                veh.restore(s)?;
            }
            self.vehicle = Some(veh);
        }
        Ok(self.vehicle.as_mut().expect("built above"))
    }
}

impl AuvFmu {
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
                    .ctrl
                    .as_ref()
                    .and_then(|c| c.2.planar.as_ref())
                    .map(|p| vec![(p.ts, "the planar_unicycle controller's ts")])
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
}

impl Model for AuvFmu {
    type Config = AuvConfig;
    type Error = FmuError;

    const INFO: ModelInfo = ModelInfo {
        name: "shoal.auv",
        identifier: "auv",
        description: "Hippocampus micro-AUV: Fossen 6-DOF plant with ocean current and four saturating rotors, cascaded gridded LPV tracking loops (or external control), or the planar dynamic unicycle",
        default_experiment: (0.0, 60.0, 0.01),
    };

    fn declare(_config: &AuvConfig, t: &mut Table) -> Self {
        AuvFmu {
            v: Vars::declare(t),
            resource_dir: None,
            ctrl: None,
            ctrl_text: None,
            vehicle: None,
            state: None,
        }
    }

    fn check_state(&self, values: &Values) -> Result<(), FmuError> {
        let Some(s) = &self.state else {
            return Ok(());
        };
        let scalars = [s.t0, s.t, s.t_ref, s.saturated_time];
        let absurd = scalars
            .iter()
            .chain(&s.q_ref)
            .chain(&s.p_ref)
            .chain(&s.current)
            .chain(&s.plant)
            .chain(&s.outer_x)
            .chain(&s.outer_aux)
            .chain(&s.inner_x)
            .chain(&s.planar_x)
            .chain(&s.outer_out)
            .chain(&s.inner_out)
            .chain(&s.applied)
            .find(|x| !x.is_finite() || x.abs() > STATE_BOUND);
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
        let cfg = self.config(values);
        let mut loops = Vec::new();
        if cfg.control == ControlMode::Internal {
            match cfg.model {
                ModelKind::Hippocampus => {
                    loops.push(("outer_period", s.k_outer, cfg.outer_period));
                    loops.push(("inner_period", s.k_inner, cfg.inner_period));
                }
                ModelKind::Unicycle => {
                    if let Some(p) = self.ctrl.as_ref().and_then(|c| c.2.planar.as_ref()) {
                        loops.push(("planar_unicycle ts", s.k_inner, p.ts));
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

    fn rebind(&mut self, live: &Self) {
        // The variable handles are fixed by this instance's configuration, not by the state.
        self.v.clone_from(&live.v);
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
        let veh = self.build(values)?;
        if let Some(c) = &self.ctrl
            && let Some(inner) = &c.2.inner
            && inner.spectral_radius_at_cell_centres() > 1.0 + 1e-6
        {
            ctx.warn(format!(
                "inner controller: the blended discrete system at a cell centre has spectral radius {:.6} (> 1)",
                inner.spectral_radius_at_cell_centres()
            ));
        }
        self.state = Some(veh.snapshot());
        self.vehicle = Some(veh);
        Ok(())
    }

    fn outputs(&mut self, values: &mut Values, _ctx: &mut Context) -> Result<(), FmuError> {
        let o = self.vehicle(values)?.outputs();
        let v = self.v.clone();
        v.x.of_mut(values).copy_from_slice(&o.x);
        v.v.of_mut(values).copy_from_slice(&o.v);
        v.euler.of_mut(values).copy_from_slice(&o.euler);
        v.nu.of_mut(values).copy_from_slice(&o.nu);
        v.f.set(values, o.f);
        v.tau.of_mut(values).copy_from_slice(&o.tau);
        v.track_error.set(values, o.track_error);
        v.saturated_time.set(values, o.saturated_time);
        Ok(())
    }

    fn step(&mut self, values: &mut Values, h: f64, ctx: &mut Context) -> Result<(), FmuError> {
        let v = self.v.clone();
        let three = |var: &Var<f64>| -> [f64; 3] {
            let s = var.of(values);
            [s[0], s[1], s[2]]
        };
        let inp = Inputs {
            q_ref: three(&v.q_ref),
            p_ref: three(&v.p_ref),
            current: three(&v.current),
            f_cmd: v.f_cmd.get(values),
            tau_cmd: three(&v.tau_cmd),
        };
        if let Some((i, x)) = [inp.q_ref, inp.p_ref, inp.current, inp.tau_cmd]
            .iter()
            .flatten()
            .chain(std::iter::once(&inp.f_cmd))
            .enumerate()
            .find(|(_, x)| !x.is_finite())
        {
            return Err(FmuError::Input { i, x: *x });
        }
        let cfg = self.config(values);
        let (finest, what) = self.finest_period(&cfg);
        fmu_core::check_step_work(h, finest, what)?;
        let veh = self.vehicle(values)?;
        // A plant that overflows within the step (parameters or inputs far outside the vehicle's
        // envelope, e.g. a current of 1e300 m/s) hands NaN to the controllers, whose f64::clamp
        // then panics. That is a failed step, not an unusable instance: the vehicle is rebuilt
        // from the state of the communication point on the next call.
        if let Err(panic) = fmu_core::catch_panic(|| veh.step(h, &inp)) {
            self.vehicle = None;
            return Err(FmuError::Diverged { t: ctx.time, panic });
        }
        let veh = self.vehicle(values)?;
        let out = veh.outputs();
        self.state = Some(veh.snapshot());
        if !out.x.iter().chain(&out.euler).all(|x| x.is_finite()) {
            return Err(FmuError::NotFinite { t: ctx.time + h });
        }
        Ok(())
    }
}
