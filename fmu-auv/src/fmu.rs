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

use fmu_core::{Context, Decl, Model, ModelInfo, Resources, Table, Values, Var};
use serde::{Deserialize, Serialize};

use crate::params::{HippoParams, MAX_SUBSTEP, MIN_PERIOD};
use crate::unicycle::Unicycle;
use crate::vehicle::{
    ControlMode, ControllerSet, Inputs, ModelKind, Vehicle, VehicleConfig, VehicleState,
};

/// The largest magnitude a stored vehicle state may hold (positions in m, angles in rad, rates,
/// times in s): far beyond anything a vehicle reaches, and far enough below overflow that one
/// step from it cannot turn into inf - inf = NaN inside the controllers.
const STATE_BOUND: f64 = 1e12;

/// The controller resource's file name inside `resources/`.
pub const CONTROLLER_FILE: &str = "controller.json";

/// Nothing about auv.fmu is fixed at export beyond the controller resource: one vehicle per
/// instance, every physical quantity a parameter.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AuvConfig {}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Vars {
    q_ref: Var<f64>,
    p_ref: Var<f64>,
    current: Var<f64>,
    f_cmd: Var<f64>,
    tau_cmd: Var<f64>,
    x: Var<f64>,
    v: Var<f64>,
    euler: Var<f64>,
    nu: Var<f64>,
    f: Var<f64>,
    tau: Var<f64>,
    track_error: Var<f64>,
    saturated_time: Var<f64>,
    model: Var<i32>,
    control: Var<i32>,
    x0: Var<f64>,
    euler0: Var<f64>,
    /// Table 1 and docs/design.md §4 parameters, in the order of [`PARAMS`].
    params: Vec<Var<f64>>,
    uni: [Var<f64>; 3],
    substep: Var<f64>,
    inner_period: Var<f64>,
    outer_period: Var<f64>,
}

/// (name, unit, description, getter/setter index into HippoParams).
const PARAMS: [(&str, &str, &str); 21] = [
    ("m", "kg", "mass"),
    (
        "Ix",
        "kg.m2",
        "rigid-body roll inertia (Table 1 prints it negative: a typo)",
    ),
    ("Iy", "kg.m2", "rigid-body pitch inertia"),
    ("Iz", "kg.m2", "rigid-body yaw inertia"),
    (
        "X_udot",
        "kg",
        "added mass in surge (negative, M_A = -diag(...))",
    ),
    ("Y_vdot", "kg", "added mass in sway"),
    ("Z_wdot", "kg", "added mass in heave"),
    ("K_pdot", "kg.m2", "added inertia in roll"),
    ("M_qdot", "kg.m2", "added inertia in pitch"),
    ("N_rdot", "kg.m2", "added inertia in yaw"),
    ("X_uu", "kg/m", "quadratic surge damping X_|u| (negative)"),
    ("Y_vv", "kg/m", "quadratic sway damping Y_|v|"),
    ("Z_ww", "kg/m", "quadratic heave damping Z_|w|"),
    ("K_pp", "kg.m2", "quadratic roll damping K_|p|"),
    ("M_qq", "kg.m2", "quadratic pitch damping M_|q|"),
    ("N_rr", "kg.m2", "quadratic yaw damping N_|r|"),
    (
        "z_g",
        "m",
        "centre of buoyancy above the centre of gravity (W = B)",
    ),
    ("g", "m/s2", "gravitational acceleration"),
    ("h", "m", "rotor lever arm of the allocation u = Q w"),
    ("Cd", "m", "rotor drag-torque coefficient of the allocation"),
    (
        "rotor_max",
        "N",
        "thrust limit of each of the four rotors (|f| <= 4 rotor_max)",
    ),
];

fn params_to_vec(p: &HippoParams) -> [f64; 21] {
    [
        p.m,
        p.ix,
        p.iy,
        p.iz,
        p.x_udot,
        p.y_vdot,
        p.z_wdot,
        p.k_pdot,
        p.m_qdot,
        p.n_rdot,
        p.x_uu,
        p.y_vv,
        p.z_ww,
        p.k_pp,
        p.m_qq,
        p.n_rr,
        p.z_g,
        p.g,
        p.arm,
        p.c_d,
        p.rotor_max,
    ]
}

fn params_from_vec(v: &[f64; 21]) -> HippoParams {
    HippoParams {
        m: v[0],
        ix: v[1],
        iy: v[2],
        iz: v[3],
        x_udot: v[4],
        y_vdot: v[5],
        z_wdot: v[6],
        k_pdot: v[7],
        m_qdot: v[8],
        n_rdot: v[9],
        x_uu: v[10],
        y_vv: v[11],
        z_ww: v[12],
        k_pp: v[13],
        m_qq: v[14],
        n_rr: v[15],
        z_g: v[16],
        g: v[17],
        arm: v[18],
        c_d: v[19],
        rotor_max: v[20],
    }
}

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
        let p: [f64; 21] = std::array::from_fn(|i| v.params[i].get(values));
        VehicleConfig {
            model: if v.model.get(values) == 2 {
                ModelKind::Unicycle
            } else {
                ModelKind::Hippocampus
            },
            control: if v.control.get(values) == 2 {
                ControlMode::External
            } else {
                ControlMode::Internal
            },
            params: params_from_vec(&p),
            unicycle: Unicycle {
                d: v.uni[0].get(values),
                m: v.uni[1].get(values),
                iz: v.uni[2].get(values),
            },
            x0: three(&v.x0),
            euler0: three(&v.euler0),
            substep: v.substep.get(values),
            inner_period: v.inner_period.get(values),
            outer_period: v.outer_period.get(values),
        }
    }

    fn text(&mut self) -> Result<Option<Arc<String>>, String> {
        if self.ctrl_text.is_none()
            && let Some(dir) = &self.resource_dir
        {
            let path = dir.join(CONTROLLER_FILE);
            if path.exists() {
                let text = std::fs::read_to_string(&path)
                    .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
                self.ctrl_text = Some(Arc::new(text));
            }
        }
        Ok(self.ctrl_text.clone())
    }

    fn controllers(&mut self, inner: f64, outer: f64) -> Result<ControllerSet, String> {
        if let Some((i, o, set)) = &self.ctrl
            && *i == inner
            && *o == outer
        {
            return Ok(set.clone());
        }
        let set = match self.text()? {
            Some(text) => ControllerSet::from_json_str(&text, inner, outer)
                .map_err(|e| format!("resources/{CONTROLLER_FILE}: {e}"))?,
            None => ControllerSet::default(),
        };
        self.ctrl = Some((inner, outer, set.clone()));
        Ok(set)
    }

    /// A vehicle at rest at its initial pose. Its clock starts at 0 whatever the experiment's
    /// start time: the dynamics do not depend on absolute time, and the controller instants
    /// t0 + k T computed near t = 1e9 s would round to 1e-7 s, so a start at 1e9 s would compute
    /// something else than a start at 0.
    fn build(&mut self, values: &Values) -> Result<Vehicle, String> {
        let cfg = self.config(values);
        let set = self.controllers(cfg.inner_period, cfg.outer_period)?;
        Vehicle::new(cfg, &set, 0.0).map_err(|e| {
            if self.resource_dir.is_none() && cfg.control == ControlMode::Internal {
                format!("{e} (no resources location was given, so there is no {CONTROLLER_FILE})")
            } else {
                e.to_string()
            }
        })
    }

    /// The live vehicle; rebuilt from the parameters and the serialised state after
    /// `fmi2DeSerializeFMUstate`.
    fn vehicle(&mut self, values: &Values) -> Result<&mut Vehicle, String> {
        if self.vehicle.is_none() {
            let mut veh = self.build(values)?;
            if let Some(s) = &self.state {
                veh.restore(s).map_err(|e| e.to_string())?;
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

    const INFO: ModelInfo = ModelInfo {
        name: "shoal.auv",
        identifier: "auv",
        description: "Hippocampus micro-AUV: Fossen 6-DOF plant with ocean current and four saturating rotors, cascaded gridded LPV tracking loops (or external control), or the planar dynamic unicycle",
        default_experiment: (0.0, 60.0, 0.01),
    };

    fn declare(_config: &AuvConfig, t: &mut Table) -> Self {
        let model_type = t.enumeration(
            "AuvModel",
            "Vehicle model",
            &[
                ("hippocampus", "Fossen 6-DOF Hippocampus (paper §3.1, Table 1)"),
                ("unicycle", "planar dynamic unicycle, handle point d ahead of the axle (paper §5.3), in the plane D = x0[3]"),
            ],
        );
        let control_type = t.enumeration(
            "AuvControl",
            "Who drives the rotors",
            &[
                ("internal", "the cascaded LPV loops of resources/controller.json (unicycle: its planar LPV controller)"),
                ("external", "f_cmd and tau_cmd through the allocation and rotor saturation (unicycle: u1 = f_cmd, u2 = tau_cmd[3])"),
            ],
        );
        let q_ref = t.add(
            Decl::real("q_ref[{}]")
                .shape(&[3])
                .input()
                .unit("m")
                .start(0.0)
                .doc("position reference (N, E, D) sampled at the communication point; tracked as q_ref + p_ref (t - t_c) within the step"),
        );
        let p_ref = t.add(
            Decl::real("p_ref[{}]")
                .shape(&[3])
                .input()
                .unit("m/s")
                .start(0.0)
                .doc("reference velocity (NED), integrated from q_ref within a communication step"),
        );
        let current = t.add(
            Decl::real("current[{}]")
                .shape(&[3])
                .input()
                .unit("m/s")
                .start(0.0)
                .doc("ocean current (NED); added mass and damping act on the velocity relative to the water"),
        );
        let f_cmd = t.add(
            Decl::real("f_cmd")
                .input()
                .unit("N")
                .start(0.0)
                .doc("thrust command (control = external)"),
        );
        let tau_cmd = t.add(
            Decl::real("tau_cmd[{}]")
                .shape(&[3])
                .input()
                .unit("N.m")
                .start(0.0)
                .doc("roll, pitch, yaw torque commands (control = external)"),
        );
        let x = t.add(
            Decl::real("x[{}]")
                .shape(&[3])
                .output()
                .unit("m")
                .doc("position (N, E, D); unicycle: handle point"),
        );
        let v = t.add(
            Decl::real("v[{}]")
                .shape(&[3])
                .output()
                .unit("m/s")
                .doc("inertial velocity (NED) = R(euler) nu[1..3]"),
        );
        let euler = t.add(
            Decl::real("euler[{}]")
                .shape(&[3])
                .output()
                .unit("rad")
                .doc("roll, pitch, yaw (ZYX Euler angles; yaw not wrapped)"),
        );
        let nu = t.add(
            Decl::real("nu[{}]")
                .shape(&[6])
                .output()
                .doc("body velocity u, v, w [m/s] and rates p, q, r [rad/s]"),
        );
        let f = t.add(
            Decl::real("f")
                .output()
                .unit("N")
                .doc("thrust applied after allocation and rotor saturation"),
        );
        let tau = t.add(
            Decl::real("tau[{}]")
                .shape(&[3])
                .output()
                .unit("N.m")
                .doc("torques applied after allocation and rotor saturation"),
        );
        let track_error = t.add(
            Decl::real("track_error")
                .output()
                .unit("m")
                .doc("|q_ref + p_ref (t - t_c) - x| at the end of the step"),
        );
        let saturated_time = t.add(
            Decl::real("saturated_time")
                .output()
                .unit("s")
                .doc("time so far during which at least one rotor was at its thrust limit"),
        );
        let model = t.add(
            Decl::enumeration("model", model_type)
                .parameter()
                .start(1)
                .doc("vehicle model: hippocampus or unicycle"),
        );
        let control = t.add(
            Decl::enumeration("control", control_type)
                .parameter()
                .start(1)
                .doc("internal (LPV loops) or external (f_cmd, tau_cmd)"),
        );
        let x0 = t.add(
            Decl::real("x0[{}]")
                .shape(&[3])
                .parameter()
                .unit("m")
                .start(0.0)
                .doc("initial position (the vehicle starts at rest)"),
        );
        let euler0 = t.add(
            Decl::real("euler0[{}]")
                .shape(&[3])
                .parameter()
                .unit("rad")
                .start(0.0)
                .doc("initial roll, pitch, yaw"),
        );
        let defaults = params_to_vec(&HippoParams::default());
        let params = PARAMS
            .iter()
            .zip(defaults)
            .map(|(&(name, unit, doc), start)| {
                t.add(
                    Decl::real(name)
                        .parameter()
                        .unit(unit)
                        .start(start)
                        .doc(doc),
                )
            })
            .collect();
        let uni = [
            t.add(
                Decl::real("unicycle.d")
                    .parameter()
                    .unit("m")
                    .start(0.2)
                    .doc("unicycle handle-point distance ahead of the axle"),
            ),
            t.add(
                Decl::real("unicycle.m")
                    .parameter()
                    .unit("kg")
                    .start(1.0)
                    .doc("unicycle mass"),
            ),
            t.add(
                Decl::real("unicycle.Iz")
                    .parameter()
                    .unit("kg.m2")
                    .start(1.0)
                    .doc("unicycle yaw inertia"),
            ),
        ];
        let substep = t.add(
            Decl::real("substep")
                .parameter()
                .unit("s")
                .start(1e-3)
                .min(MIN_PERIOD)
                .max(MAX_SUBSTEP)
                .doc("largest RK4 sub-step, at most 1 ms; sub-steps end exactly on communication points"),
        );
        let inner_period = t.add(
            Decl::real("inner_period")
                .parameter()
                .unit("s")
                .start(1e-3)
                .min(MIN_PERIOD)
                .doc("attitude controller update period (exact ZOH discretisation at this period)"),
        );
        let outer_period = t.add(
            Decl::real("outer_period")
                .parameter()
                .unit("s")
                .start(0.033)
                .min(MIN_PERIOD)
                .doc("position controller update period"),
        );
        AuvFmu {
            v: Vars {
                q_ref,
                p_ref,
                current,
                f_cmd,
                tau_cmd,
                x,
                v,
                euler,
                nu,
                f,
                tau,
                track_error,
                saturated_time,
                model,
                control,
                x0,
                euler0,
                params,
                uni,
                substep,
                inner_period,
                outer_period,
            },
            resource_dir: None,
            ctrl: None,
            ctrl_text: None,
            vehicle: None,
            state: None,
        }
    }

    fn check_state(&self, values: &Values) -> Result<(), String> {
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
            return Err(format!(
                "the FMU state's vehicle state holds {x:?}, beyond the {STATE_BOUND:e} (in m, rad, s and their rates) any vehicle reaches"
            ));
        }
        if !(s.t0 <= s.t_ref && s.t_ref <= s.t) {
            return Err(format!(
                "the FMU state's vehicle times are out of order: start {} s, reference {} s, now {} s",
                s.t0, s.t_ref, s.t
            ));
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
                return Err(format!(
                    "the FMU state's update counter of {name} = {period} s is {k}, but {due:.0} updates are due by t = {} s",
                    s.t
                ));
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

    fn load(&mut self, resources: &Resources) -> Result<(), String> {
        self.resource_dir = resources.dir().map(PathBuf::from);
        // Validate the controller file now, at the default periods, so that a malformed
        // controller fails fmi2Instantiate (naming matrix and point), not a later step.
        let d = VehicleConfig::default();
        self.controllers(d.inner_period, d.outer_period)?;
        Ok(())
    }

    fn initialize(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), String> {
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

    fn outputs(&mut self, values: &mut Values, _ctx: &mut Context) -> Result<(), String> {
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

    fn step(&mut self, values: &mut Values, h: f64, ctx: &mut Context) -> Result<(), String> {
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
            return Err(format!(
                "input {i} (q_ref, p_ref, current, tau_cmd, f_cmd order) is {x}"
            ));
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
            return Err(format!(
                "the vehicle state stopped being finite within the step at t = {} s ({panic}); the state of t = {} s is kept",
                ctx.time, ctx.time
            ));
        }
        let veh = self.vehicle(values)?;
        let out = veh.outputs();
        self.state = Some(veh.snapshot());
        if !out.x.iter().chain(&out.euler).all(|x| x.is_finite()) {
            return Err(format!(
                "the vehicle state is no longer finite at t = {} s (a diverging controller?)",
                ctx.time + h
            ));
        }
        Ok(())
    }
}
