//! One vehicle: a plant (Hippocampus 6-DOF or planar unicycle), a control mode, and the loops,
//! advanced over communication steps. This is the object the FMU wraps, one per instance.
//!
//! # Time
//! Controller updates happen at absolute instants `t0 + k T` (integer k per loop), independent of
//! the communication step, so any communication step gives the same trajectory as long as the
//! inputs are the same. Between updates the plant is integrated with RK4 in sub-steps of at most
//! `substep`, the last one shortened so that each segment ends exactly on the next controller
//! update or on the communication point. An update falling on the end of a step happens at the
//! start of the next one, with the inputs of that new communication point.
//!
//! # References: how q_ref and p_ref are combined
//! The paper's Fig. 3: a position-tracking vehicle tracks the integral of the reference velocity.
//! The inputs are sampled at communication points; within a step starting at `t_c` the position
//! reference is extrapolated with the reference velocity,
//! `q_eff(t) = q_ref(t_c) + p_ref(t_c) (t - t_c)`,
//! i.e. q_ref plus the integral of p_ref since the last q_ref sample. With (q_ref, p_ref) from the
//! flocking filter (q' = p) this is the first-order hold of the filter's own trajectory: exact for
//! straight segments and O(h^2) otherwise, instead of a staircase lagging by up to one step. With
//! p_ref = 0 it is plain q_ref. `track_error` = |q_eff(t) - x(t)| at the end of the step.

use std::sync::Arc;

use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::AuvError;
use crate::body_limits::BodyLimits;
use crate::cascade::{BodyAux, Cascade, OuterFrame};
use crate::controller::{AffineLpv, DiscreteLpv, GriddedLpv, LANES, LaneScratch};
use crate::params::HippoParams;
use crate::plant::{Hippocampus, State, rotation, state, substeps};
use crate::unicycle::{UniState, Unicycle, guide_towards};

/// The vehicle model (the FMU's `model` parameter).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum ModelKind {
    /// The Hippocampus 6-DOF plant with four saturating rotors ([`crate::plant`]).
    #[default]
    Hippocampus,
    /// The planar dynamic unicycle ([`crate::unicycle`]), in the plane D = x0[3].
    Unicycle,
}

/// What drives the actuators (the FMU's `control` parameter).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum ControlMode {
    /// The cascaded LPV loops (or the planar LPV controller for the unicycle).
    #[default]
    Internal,
    /// `f_cmd` and `tau_cmd` drive the rotors (unicycle: u1 = f_cmd, u2 = tau_cmd[3]).
    External,
}

/// The controllers of a controller file, discretised for their loops. Keys: `inner`, `outer`
/// (gridded, continuous time) and `planar_unicycle` (affine, discrete); each is optional, the
/// vehicle refuses a configuration that needs a missing one.
#[derive(Debug, Clone, Default)]
pub struct ControllerSet {
    /// The inner (attitude) controller, discretised at the inner period.
    pub inner: Option<Arc<DiscreteLpv>>,
    /// The outer (position) controller, discretised at the outer period (with anti-windup gains
    /// in the body frame).
    pub outer: Option<Arc<DiscreteLpv>>,
    /// The outer controller's frame: `"frame": "body"` with `"handle": l` in its JSON object,
    /// world (the reference layout) when absent.
    pub outer_frame: OuterFrame,
    /// The planar unicycle's controller, already discrete (it runs at its own `ts`).
    pub planar: Option<Arc<AffineLpv>>,
}

impl ControllerSet {
    /// Parses a controller file and discretises it at auv.fmu's default loop periods
    /// ([`VehicleConfig::default`]): what an export or an instantiation checks before any step.
    pub fn at_default_periods(text: &str) -> Result<Self, AuvError> {
        let d = VehicleConfig::default();
        Self::from_json_str(text, d.inner_period, d.outer_period)
    }

    /// Parses a controller file's text and discretises `inner` at `inner_period` and `outer` at
    /// `outer_period` [s]; a body-frame outer controller gets its anti-windup gains.
    pub fn from_json_str(
        text: &str,
        inner_period: f64,
        outer_period: f64,
    ) -> Result<Self, AuvError> {
        let doc: Value = serde_json::from_str(text).map_err(|e| AuvError::Json {
            context: "<controller file>".into(),
            message: e.to_string(),
        })?;
        let gridded = |key: &str, period: f64| -> Result<Option<Arc<DiscreteLpv>>, AuvError> {
            doc.get(key)
                .map(|v| {
                    GriddedLpv::from_json(key, v)
                        .map_err(AuvError::from)
                        .and_then(|c| DiscreteLpv::new(&c, period))
                        .map(Arc::new)
                })
                .transpose()
        };
        let outer_frame = doc
            .get("outer")
            .map_or(Ok(OuterFrame::World), outer_frame)?;
        let mut outer = gridded("outer", outer_period)?;
        // shoal's body loop saturates its rates and thrust by design (cascade::shaped_error):
        // it runs with anti-windup. A world-frame file runs exactly as given.
        if let OuterFrame::Body { .. } = outer_frame {
            outer = outer
                .map(|c| Arc::unwrap_or_clone(c).with_anti_windup().map(Arc::new))
                .transpose()?;
        }
        Ok(Self {
            inner: gridded("inner", inner_period)?,
            outer,
            outer_frame,
            planar: doc
                .get("planar_unicycle")
                .map(|v| AffineLpv::from_json("planar_unicycle", v).map(Arc::new))
                .transpose()?,
        })
    }
}

/// The `frame` (and `handle`) of an outer controller object, the error naming the field.
fn outer_frame(v: &Value) -> Result<OuterFrame, AuvError> {
    let err = |message: String| AuvError::Json {
        context: "outer".into(),
        message,
    };
    match v.get("frame").map(|f| f.as_str()) {
        None | Some(Some("world")) => Ok(OuterFrame::World),
        Some(Some("body")) => match v.get("handle").and_then(Value::as_f64) {
            Some(handle) if handle > 0.0 && handle.is_finite() => Ok(OuterFrame::Body { handle }),
            _ => Err(err(format!(
                "\"frame\": \"body\" needs \"handle\" = the handle distance in metres (> 0), got {}",
                v.get("handle")
                    .map_or("nothing".to_string(), |h| h.to_string())
            ))),
        },
        Some(_) => Err(err(format!(
            "\"frame\" must be \"world\" or \"body\", got {}",
            v["frame"]
        ))),
    }
}

/// Parameters of a vehicle (the FMU's parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleConfig {
    /// The plant: Hippocampus or unicycle.
    pub model: ModelKind,
    /// Internal loops or external commands.
    pub control: ControlMode,
    /// The Hippocampus parameters (Table 1), validated whatever the model.
    pub params: HippoParams,
    /// The unicycle's parameters (used for `ModelKind::Unicycle`).
    pub unicycle: Unicycle,
    /// Initial position [m] (NED; the unicycle moves in the plane D = x0[3]); the vehicle starts
    /// at rest.
    pub x0: [f64; 3],
    /// Initial roll, pitch, yaw [rad] (ZYX; the unicycle's heading is the yaw).
    pub euler0: [f64; 3],
    /// Largest RK4 sub-step [s], at most 1 ms.
    pub substep: f64,
    /// Update period [s] of the Hippocampus inner (attitude) loop; its controller must have
    /// been discretised at it.
    pub inner_period: f64,
    /// Update period [s] of the Hippocampus outer (position) loop; its controller must have
    /// been discretised at it.
    pub outer_period: f64,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        Self {
            model: ModelKind::Hippocampus,
            control: ControlMode::Internal,
            params: HippoParams::default(),
            unicycle: Unicycle {
                d: 0.2,
                m: 1.0,
                iz: 1.0,
            },
            x0: [0.0; 3],
            euler0: [0.0; 3],
            substep: 1e-3,
            inner_period: 1e-3,
            outer_period: 0.033,
        }
    }
}

/// Inputs at a communication point (held over the step).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inputs {
    /// Position reference [m] (NED) at the communication point (unicycle: N, E).
    pub q_ref: [f64; 3],
    /// Reference velocity [m/s] (NED), integrated from `q_ref` within the step.
    pub p_ref: [f64; 3],
    /// Ocean current [m/s] (NED; the unicycle drifts with N, E).
    pub current: [f64; 3],
    /// Thrust command [N] (control = external; unicycle: the forward force u1).
    pub f_cmd: f64,
    /// Roll, pitch, yaw torque commands [N m] (control = external; unicycle: the yaw torque
    /// u2 = `tau_cmd[2]`).
    pub tau_cmd: [f64; 3],
}

/// Outputs at the current time.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outputs {
    /// Position [m] (NED); unicycle: the handle point, at D = x0[3].
    pub x: [f64; 3],
    /// Velocity [m/s] (NED), R(euler) times the body velocity (drift with the current included);
    /// unicycle: the handle point's.
    pub v: [f64; 3],
    /// Roll, pitch, yaw [rad], the yaw not wrapped; unicycle: (0, 0, phi).
    pub euler: [f64; 3],
    /// Body velocity (u, v, w) [m/s] and rates (p, q, r) [rad/s]; unicycle: (v, 0, 0, 0, 0, omega).
    pub nu: [f64; 6],
    /// Thrust [N] applied after allocation and rotor saturation (unicycle: u1).
    pub f: f64,
    /// Torques [N m] applied after allocation and rotor saturation (unicycle: (0, 0, u2)).
    pub tau: [f64; 3],
    /// |q_eff(t) - x(t)| [m] (module docs); horizontal only for the unicycle.
    pub track_error: f64,
    /// Time so far with at least one rotor at its limit [s].
    pub saturated_time: f64,
}

/// Everything that evolves in time: what an FMU state snapshot must hold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleState {
    /// Start time: controller updates happen at t0 + k T.
    pub t0: f64,
    /// Current time [s].
    pub t: f64,
    /// The communication point t_c [s] at which `q_ref` and `p_ref` were sampled.
    pub t_ref: f64,
    /// Position reference [m] (NED) sampled at `t_ref`.
    pub q_ref: [f64; 3],
    /// Reference velocity [m/s] (NED) sampled at `t_ref`.
    pub p_ref: [f64; 3],
    /// Ocean current [m/s] (NED) held over the step.
    pub current: [f64; 3],
    /// 12 entries (eta, nu) for the Hippocampus, 5 (qx, qy, phi, v, omega) for the unicycle.
    pub plant: Vec<f64>,
    /// The outer controller's state (Hippocampus in internal mode, empty otherwise).
    pub outer_x: Vec<f64>,
    /// The body loop's attitude references and handle direction (`BodyAux`), empty otherwise.
    pub outer_aux: Vec<f64>,
    /// The inner controller's state (Hippocampus in internal mode, empty otherwise).
    pub inner_x: Vec<f64>,
    /// The planar controller's state (unicycle in internal mode, empty otherwise).
    pub planar_x: Vec<f64>,
    /// The planar loop's guide point (`unicycle::guide_towards`), empty for the Hippocampus.
    pub planar_guide: Vec<f64>,
    /// The cascade's held outer output (`Cascade::outer_out`), zero without a cascade.
    pub outer_out: [f64; 3],
    /// The cascade's held inner output (tau_phi, tau_theta, tau_psi) [N m], zero without one.
    pub inner_out: [f64; 3],
    /// Applied generalised force: [f, tau_phi, tau_theta, tau_psi] (unicycle: [u1, 0, 0, u2]).
    pub applied: [f64; 4],
    /// Whether `applied` came out of a saturated allocation.
    pub saturated: bool,
    /// Time [s] spent so far with `saturated` set.
    pub saturated_time: f64,
    /// Outer updates done: the next is at t0 + k_outer outer_period.
    pub k_outer: u64,
    /// Inner updates done: the next is at t0 + k_inner inner_period (unicycle: the planar
    /// controller's, at its `ts`).
    pub k_inner: u64,
}

impl VehicleState {
    /// Every real number of the state: the one list that a restored state's check and the
    /// tests' bit comparisons walk.
    pub fn reals(&self) -> impl Iterator<Item = &f64> {
        [&self.t0, &self.t, &self.t_ref, &self.saturated_time]
            .into_iter()
            .chain(&self.q_ref)
            .chain(&self.p_ref)
            .chain(&self.current)
            .chain(&self.plant)
            .chain(&self.outer_x)
            .chain(&self.outer_aux)
            .chain(&self.inner_x)
            .chain(&self.planar_x)
            .chain(&self.planar_guide)
            .chain(&self.outer_out)
            .chain(&self.inner_out)
            .chain(&self.applied)
    }
}

/// One vehicle: configuration, plant, loops and the state that evolves ([`VehicleState`]).
#[derive(Debug, Clone)]
pub struct Vehicle {
    /// The parameters it was built with.
    pub config: VehicleConfig,
    hippo: Hippocampus,
    cascade: Option<Cascade>,
    planar: Option<Arc<AffineLpv>>,
    s: VehicleState,
}

fn param_err(name: &str, value: f64, message: &str) -> AuvError {
    AuvError::Parameter {
        name: name.into(),
        value,
        message: message.into(),
    }
}

impl Vehicle {
    /// A vehicle at rest at `config.x0`, `config.euler0` at time `t0` [s], its reference on
    /// itself. Refuses invalid Hippocampus parameters, a substep outside (0, 1 ms], periods or
    /// unicycle parameters not > 0 and finite, a non-finite initial pose, and in internal mode a
    /// missing controller or one that does not fit its loop or was discretised at another period.
    pub fn new(config: VehicleConfig, ctrl: &ControllerSet, t0: f64) -> Result<Self, AuvError> {
        let hippo = Hippocampus::new(config.params)?;
        if !(config.substep > 0.0 && config.substep <= 1e-3) {
            return Err(param_err("substep", config.substep, "must be in (0, 1 ms]"));
        }
        for (name, v) in [
            ("inner_period", config.inner_period),
            ("outer_period", config.outer_period),
            ("d", config.unicycle.d),
            ("unicycle m", config.unicycle.m),
            ("unicycle Iz", config.unicycle.iz),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(param_err(name, v, "must be > 0 and finite"));
            }
        }
        for (i, v) in config.x0.iter().chain(&config.euler0).enumerate() {
            if !v.is_finite() {
                return Err(param_err(
                    &format!("x0/euler0[{}]", i + 1),
                    *v,
                    "must be finite",
                ));
            }
        }
        let internal = config.control == ControlMode::Internal;
        let missing = |what: &str| AuvError::Json {
            context: what.into(),
            message: "control = internal needs this controller in the controller file".into(),
        };
        let mut cascade = None;
        let mut planar = None;
        if internal {
            match config.model {
                ModelKind::Hippocampus => {
                    let outer = ctrl.outer.clone().ok_or_else(|| missing("outer"))?;
                    let inner = ctrl.inner.clone().ok_or_else(|| missing("inner"))?;
                    // Interface first (a controller on the wrong loop is the likelier mistake),
                    // then the period: the controllers were discretised for one, the loop must
                    // run at it.
                    let built = Cascade::new(
                        outer.clone(),
                        inner.clone(),
                        ctrl.outer_frame,
                        config.x0,
                        config.euler0,
                        BodyLimits::of(&config.params),
                    )?;
                    for (c, p, name) in [
                        (&outer, config.outer_period, "outer_period"),
                        (&inner, config.inner_period, "inner_period"),
                    ] {
                        if (c.period - p).abs() > 1e-12 * p {
                            return Err(param_err(
                                name,
                                p,
                                &format!("controller `{}` was discretised at {}", c.name, c.period),
                            ));
                        }
                    }
                    cascade = Some(built);
                }
                ModelKind::Unicycle => {
                    planar = Some(
                        ctrl.planar
                            .clone()
                            .ok_or_else(|| missing("planar_unicycle"))?,
                    );
                }
            }
        }
        let plant = match config.model {
            ModelKind::Hippocampus => state(config.x0, config.euler0, [0.0; 6])
                .as_slice()
                .to_vec(),
            ModelKind::Unicycle => vec![config.x0[0], config.x0[1], config.euler0[2], 0.0, 0.0],
        };
        let s = VehicleState {
            t0,
            t: t0,
            t_ref: t0,
            q_ref: config.x0,
            p_ref: [0.0; 3],
            current: [0.0; 3],
            plant,
            outer_x: cascade.as_ref().map_or(vec![], |c| c.outer.x.clone()),
            outer_aux: cascade.as_ref().map_or(vec![], |c| c.aux.to_vec()),
            inner_x: cascade.as_ref().map_or(vec![], |c| c.inner.x.clone()),
            planar_x: planar.as_ref().map_or(vec![], |p| vec![0.0; p.n]),
            planar_guide: planar
                .as_ref()
                .map_or(vec![], |_| vec![config.x0[0], config.x0[1]]),
            outer_out: [0.0; 3],
            inner_out: [0.0; 3],
            applied: [0.0; 4],
            saturated: false,
            saturated_time: 0.0,
            k_outer: 0,
            k_inner: 0,
        };
        Ok(Self {
            config,
            hippo,
            cascade,
            planar,
            s,
        })
    }

    /// Current time [s].
    pub fn time(&self) -> f64 {
        self.s.t
    }

    /// The Hippocampus plant (built from `config.params` whatever the model).
    pub fn plant(&self) -> &Hippocampus {
        &self.hippo
    }

    /// The dynamic state, for FMU get/set state. Controller states are copied in.
    pub fn snapshot(&self) -> VehicleState {
        let mut s = self.s.clone();
        if let Some(c) = &self.cascade {
            s.outer_x = c.outer.x.clone();
            s.outer_aux = c.aux.to_vec();
            s.inner_x = c.inner.x.clone();
            s.outer_out = c.outer_out;
            s.inner_out = c.inner_out;
        }
        s
    }

    /// Restores a snapshot taken from a vehicle of the same configuration.
    pub fn restore(&mut self, s: &VehicleState) -> Result<(), AuvError> {
        let bad = |what: &str| AuvError::Json {
            context: "FMU state".into(),
            message: format!("{what} does not match this vehicle's configuration"),
        };
        if s.plant.len() != self.s.plant.len() {
            return Err(bad("plant state length"));
        }
        if s.planar_x.len() != self.s.planar_x.len()
            || s.planar_guide.len() != self.s.planar_guide.len()
        {
            return Err(bad("planar controller state length"));
        }
        if let Some(c) = &mut self.cascade {
            if s.outer_x.len() != c.outer.x.len() || s.inner_x.len() != c.inner.x.len() {
                return Err(bad("cascade controller state length"));
            }
            c.aux =
                BodyAux::from_slice(&s.outer_aux).ok_or_else(|| bad("body loop state length"))?;
            c.outer.x.copy_from_slice(&s.outer_x);
            c.inner.x.copy_from_slice(&s.inner_x);
            c.outer_out = s.outer_out;
            c.inner_out = s.inner_out;
        }
        self.s = s.clone();
        Ok(())
    }

    /// The position reference at time t (see the module docs).
    pub fn reference_at(&self, t: f64) -> [f64; 3] {
        let dt = t - self.s.t_ref;
        std::array::from_fn(|i| self.s.q_ref[i] + self.s.p_ref[i] * dt)
    }

    fn hippo_state(&self) -> State {
        State::from_column_slice(&self.s.plant)
    }

    fn uni_state(&self) -> UniState {
        UniState::from_column_slice(&self.s.plant)
    }

    /// Advances from the current time t by h with the inputs of the communication point t.
    pub fn step(&mut self, h: f64, inp: &Inputs) {
        let mut clock = self.begin_step(h, inp);
        let tol = self.segment_tol();
        loop {
            let next = self.fire_due_events(clock.t);
            let (len, last) = clock.segment(next, tol);
            self.integrate(len);
            if last {
                break;
            }
        }
        self.s.t = clock.t_end;
    }

    /// Takes the inputs of the communication point at the current time (external commands
    /// act at once) and starts the step's clock.
    fn begin_step(&mut self, h: f64, inp: &Inputs) -> StepClock {
        let t_start = self.s.t;
        self.s.q_ref = inp.q_ref;
        self.s.p_ref = inp.p_ref;
        self.s.current = inp.current;
        self.s.t_ref = t_start;
        if self.config.control != ControlMode::Internal {
            self.apply_external(inp);
        }
        let h = h.max(0.0);
        StepClock {
            t_start,
            t_end: t_start + h,
            h,
            t: t_start,
        }
    }

    /// Time [s] within which an update counts as due, and the next update as on the end of
    /// the step.
    fn segment_tol(&self) -> f64 {
        1e-9 * self.config.inner_period.min(self.config.outer_period)
    }

    /// [`step`](Self::step) of [`LANES`] vehicles of one configuration at once, vehicle `l`
    /// with `inputs[l]`, each with the bits of its own `step`: at each controller instant
    /// every vehicle's outer updates (its own), then the inner update of all of them with one
    /// batched blend ([`Cascade::update_inner_lanes`]), then each one's actuation; then every
    /// plant over the segment ([`integrate_lanes`]). Only Hippocampus vehicles in internal
    /// mode whose updates fall on the same instants (same start time, time, updates done and
    /// periods: a fleet's, unless restored otherwise) run so; others run their own `step`.
    pub(crate) fn step_lanes(
        group: &mut [Vehicle; LANES],
        h: f64,
        inputs: &[Inputs; LANES],
        scratch: &mut LaneScratch,
    ) {
        if !Self::in_lockstep(group) {
            for (v, inp) in group.iter_mut().zip(inputs) {
                v.step(h, inp);
            }
            return;
        }
        let mut clocks = [StepClock::default(); LANES];
        for ((c, v), inp) in clocks.iter_mut().zip(group.iter_mut()).zip(inputs) {
            *c = v.begin_step(h, inp);
        }
        let tol = group[0].segment_tol();
        loop {
            let next = Self::fire_due_events_lanes(group, &clocks, scratch);
            let mut len = [0.0; LANES];
            let mut last = [false; LANES];
            for l in 0..LANES {
                (len[l], last[l]) = clocks[l].segment(next[l], tol);
            }
            integrate_lanes(group, &len);
            // The same clocks and update instants (`in_lockstep`) end the same segments.
            debug_assert!(last.iter().all(|&b| b == last[0]), "{last:?}");
            if last[0] {
                break;
            }
        }
        for (v, c) in group.iter_mut().zip(&clocks) {
            v.s.t = c.t_end;
        }
    }

    /// Whether the vehicles of `group` can run in lockstep ([`Self::step_lanes`]).
    fn in_lockstep(group: &[Vehicle; LANES]) -> bool {
        let key = |v: &Vehicle| {
            (
                [
                    v.s.t0,
                    v.s.t,
                    v.config.inner_period,
                    v.config.outer_period,
                    v.config.substep,
                ]
                .map(f64::to_bits),
                v.s.k_outer,
                v.s.k_inner,
            )
        };
        let first = &group[0];
        first.config.model == ModelKind::Hippocampus
            && first.config.control == ControlMode::Internal
            && group.iter().all(|v| {
                v.config.model == first.config.model
                    && v.config.control == first.config.control
                    && key(v) == key(first)
            })
    }

    fn apply_external(&mut self, inp: &Inputs) {
        match self.config.model {
            ModelKind::Hippocampus => {
                let (_, a) = self.hippo.actuate(inp.f_cmd, &inp.tau_cmd);
                self.s.applied = a.applied.into();
                self.s.saturated = a.saturated;
            }
            ModelKind::Unicycle => self.s.applied = [inp.f_cmd, 0.0, 0.0, inp.tau_cmd[2]],
        }
    }

    /// Runs every controller update due at time t (outer before inner at a common instant, so the
    /// inner loop uses the fresh attitude reference) and returns the time of the next update
    /// (none in external mode).
    fn fire_due_events(&mut self, t: f64) -> f64 {
        if self.config.control != ControlMode::Internal {
            return f64::INFINITY;
        }
        match self.config.model {
            ModelKind::Hippocampus => {
                let x = self.hippo_state();
                let mut fired = self.fire_outer(&x, t);
                while self.inner_due(t) {
                    self.cascade
                        .as_mut()
                        .expect("internal mode has a cascade")
                        .update_inner(&x);
                    self.s.k_inner += 1;
                    fired = true;
                }
                self.actuate_cascade(fired)
            }
            ModelKind::Unicycle => {
                let planar = self
                    .planar
                    .as_ref()
                    .expect("internal mode has a planar controller");
                let ts = planar.ts;
                let tol = 1e-9 * ts;
                while self.s.t0 + self.s.k_inner as f64 * ts <= t + tol {
                    let x = self.uni_state();
                    let q = self.reference_at(t);
                    let prev = [self.s.planar_guide[0], self.s.planar_guide[1]];
                    let p = [self.s.p_ref[0], self.s.p_ref[1]];
                    let g = guide_towards(&prev, &[q[0], q[1]], &p, ts);
                    self.s.planar_guide.copy_from_slice(&g);
                    let e = Unicycle::body_error(&x, &g);
                    let rho = self.config.unicycle.scheduling(&x);
                    let y = planar.step(&mut self.s.planar_x, rho, &e);
                    self.s.applied = [y[0], 0.0, 0.0, y[1]];
                    self.s.k_inner += 1;
                }
                self.s.t0 + self.s.k_inner as f64 * ts
            }
        }
    }

    /// [`fire_due_events`](Self::fire_due_events) of a lockstep group: each vehicle's outer
    /// updates, the inner updates batched while all are due (all or none, in lockstep), each
    /// vehicle's actuation; the time of each one's next update.
    fn fire_due_events_lanes(
        group: &mut [Vehicle; LANES],
        clocks: &[StepClock; LANES],
        scratch: &mut LaneScratch,
    ) -> [f64; LANES] {
        let x: [State; LANES] = std::array::from_fn(|l| group[l].hippo_state());
        let mut fired = [false; LANES];
        for l in 0..LANES {
            fired[l] = group[l].fire_outer(&x[l], clocks[l].t);
        }
        loop {
            let due: [bool; LANES] = std::array::from_fn(|l| group[l].inner_due(clocks[l].t));
            if due == [true; LANES] {
                let cascades = group
                    .each_mut()
                    .map(|v| v.cascade.as_mut().expect("internal mode has a cascade"));
                Cascade::update_inner_lanes(cascades, x.each_ref(), scratch);
            } else if due == [false; LANES] {
                break;
            } else {
                for l in (0..LANES).filter(|&l| due[l]) {
                    let c = group[l]
                        .cascade
                        .as_mut()
                        .expect("internal mode has a cascade");
                    c.update_inner(&x[l]);
                }
            }
            for l in (0..LANES).filter(|&l| due[l]) {
                group[l].s.k_inner += 1;
                fired[l] = true;
            }
        }
        std::array::from_fn(|l| group[l].actuate_cascade(fired[l]))
    }

    /// The Hippocampus's outer updates due at time t; whether there was one.
    fn fire_outer(&mut self, x: &State, t: f64) -> bool {
        let to = self.config.outer_period;
        let tol = self.segment_tol();
        let q = self.reference_at(t);
        let p = self.s.p_ref;
        let c = self.s.current;
        let cascade = self.cascade.as_mut().expect("internal mode has a cascade");
        let mut fired = false;
        while self.s.t0 + self.s.k_outer as f64 * to <= t + tol {
            cascade.update_outer(x, &q, &p, &c);
            self.s.k_outer += 1;
            fired = true;
        }
        fired
    }

    /// Whether the Hippocampus's next inner update is due at time t.
    fn inner_due(&self, t: f64) -> bool {
        self.s.t0 + self.s.k_inner as f64 * self.config.inner_period <= t + self.segment_tol()
    }

    /// After the updates at an instant (`fired`: there was one): the cascade's held outputs
    /// through the allocation; the time of the next update.
    fn actuate_cascade(&mut self, fired: bool) -> f64 {
        let (ti, to) = (self.config.inner_period, self.config.outer_period);
        if fired {
            let cascade = self.cascade.as_ref().expect("internal mode has a cascade");
            let (_, a) = self.hippo.actuate(cascade.outer_out[0], &cascade.inner_out);
            self.s.applied = a.applied.into();
            self.s.saturated = a.saturated;
        }
        let next_o = self.s.t0 + self.s.k_outer as f64 * to;
        let next_i = self.s.t0 + self.s.k_inner as f64 * ti;
        next_o.min(next_i)
    }

    fn integrate(&mut self, h: f64) {
        if h <= 0.0 {
            return;
        }
        let sub = self.config.substep;
        if self.s.saturated {
            self.s.saturated_time += h;
        }
        match self.config.model {
            ModelKind::Hippocampus => {
                let a = self.s.applied;
                let tau = Vector6::new(a[0], 0.0, 0.0, a[1], a[2], a[3]);
                let vc = Vector3::from(self.s.current);
                let x = self.hippo.integrate(&self.hippo_state(), h, sub, &tau, &vc);
                self.s.plant.copy_from_slice(x.as_slice());
            }
            ModelKind::Unicycle => {
                let u = [self.s.applied[0], self.s.applied[3]];
                let c = [self.s.current[0], self.s.current[1]];
                let mut x = self.uni_state();
                for dt in substeps(h, sub) {
                    x = self.config.unicycle.rk4(&x, dt, &u, &c);
                }
                self.s.plant.copy_from_slice(x.as_slice());
            }
        }
    }

    /// The outputs at the current time, against the position reference at that time.
    pub fn outputs(&self) -> Outputs {
        let q = self.reference_at(self.s.t);
        let a = self.s.applied;
        match self.config.model {
            ModelKind::Hippocampus => {
                let x = self.hippo_state();
                let v = rotation(x[3], x[4], x[5]) * Vector3::new(x[6], x[7], x[8]);
                let pos = [x[0], x[1], x[2]];
                Outputs {
                    x: pos,
                    v: v.into(),
                    euler: [x[3], x[4], x[5]],
                    nu: std::array::from_fn(|i| x[6 + i]),
                    f: a[0],
                    tau: [a[1], a[2], a[3]],
                    track_error: dist(&q, &pos),
                    saturated_time: self.s.saturated_time,
                }
            }
            ModelKind::Unicycle => {
                let x = self.uni_state();
                let u = [a[0], a[3]];
                let c = [self.s.current[0], self.s.current[1]];
                let xd = self.config.unicycle.derivative(&x, &u, &c);
                let pos = [x[0], x[1], self.config.x0[2]];
                Outputs {
                    x: pos,
                    v: [xd[0], xd[1], 0.0],
                    euler: [0.0, 0.0, x[2]],
                    nu: [x[3], 0.0, 0.0, 0.0, 0.0, x[4]],
                    f: a[0],
                    tau: [0.0, 0.0, a[3]],
                    track_error: ((q[0] - pos[0]).powi(2) + (q[1] - pos[1]).powi(2)).sqrt(),
                    saturated_time: self.s.saturated_time,
                }
            }
        }
    }
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Where a communication step stands: what [`Vehicle::step`] carries from one segment to the
/// next.
#[derive(Debug, Clone, Copy, Default)]
struct StepClock {
    t_start: f64,
    t_end: f64,
    /// The step's length [s], >= 0.
    h: f64,
    /// Where the next segment starts [s].
    t: f64,
}

impl StepClock {
    /// The next segment, up to the next controller update at `next` or the end of the step:
    /// its length and whether it is the step's last; the clock moves to its end.
    fn segment(&mut self, next: f64, tol: f64) -> (f64, bool) {
        // Snap to t_end when the next update is within rounding of it, so no sliver remains.
        let seg_end = if next < self.t_end - tol {
            next
        } else {
            self.t_end
        };
        let last = seg_end == self.t_end;
        // The last segment's length is taken from h itself, not from (t_start + h) - t, so a
        // step without an update inside integrates exactly h (time stamps round, h does not).
        let len = if last {
            self.h - (self.t - self.t_start)
        } else {
            seg_end - self.t
        };
        self.t = seg_end;
        (len, last)
    }
}

/// The plants of a lockstep group over one segment, vehicle `l` for `len[l]` [s] with its own
/// held force and current: one RK4 across the lanes ([`crate::plant_lanes`], each lane the
/// bits of [`Hippocampus::integrate`]) when the segments and the plants' parameters are the
/// same, as in a fleet; each vehicle's own integration otherwise.
fn integrate_lanes(group: &mut [Vehicle; LANES], len: &[f64; LANES]) {
    use crate::plant_lanes::{Row, integrate_lanes, lane, set_lane};
    let (h, first) = (len[0], &group[0]);
    let shared = group.iter().zip(len).all(|(v, &l)| {
        l.to_bits() == h.to_bits()
            && v.config.params == first.config.params
            && v.config.substep.to_bits() == first.config.substep.to_bits()
    });
    if !shared || h <= 0.0 {
        for (v, &h) in group.iter_mut().zip(len) {
            v.integrate(h);
        }
        return;
    }
    let mut x: [Row; 12] = [[0.0; LANES]; 12];
    let mut tau: [Row; 6] = [[0.0; LANES]; 6];
    let mut vc: [Row; 3] = [[0.0; LANES]; 3];
    for (l, v) in group.iter_mut().enumerate() {
        if v.s.saturated {
            v.s.saturated_time += h;
        }
        let plant: [f64; 12] = v.s.plant[..].try_into().expect("a Hippocampus state");
        set_lane(&mut x, l, &plant);
        let a = v.s.applied;
        set_lane(&mut tau, l, &[a[0], 0.0, 0.0, a[1], a[2], a[3]]);
        set_lane(&mut vc, l, &v.s.current);
    }
    let sub = group[0].config.substep;
    integrate_lanes(&group[0].hippo, &mut x, h, sub, &tau, &vc);
    for (l, v) in group.iter_mut().enumerate() {
        v.s.plant.copy_from_slice(&lane(&x, l));
    }
}
