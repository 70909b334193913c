//! The cascaded tracking loop of the paper's Fig. 2.
//!
//! - Outer (position) controller, every `outer_period` (33 ms by default, the reference file's
//!   `loop_rates`): input `e = q_eff - [N E D]`, scheduling `(theta, psi, u, v, w)`, output
//!   `(f, theta_d, psi_d)`, held until its next update.
//! - Inner (attitude) controller, every `inner_period` (1 ms): input
//!   `e = (0, theta_d, psi_d) - (phi, theta, psi)` (phi_ref = 0), scheduling `(theta, p, q, r)`,
//!   output `(tau_phi, tau_theta, tau_psi)`, held until its next update.
//!
//! Sign: `tau = K_in (att_ref - att)` and `(f, ...) = K_out (q_ref - pos)`, the documented
//! convention of the reference file (with which the published 6-DOF pair is *not* stabilising,
//! docs/design.md §5: this runtime runs a controller as given, it does not repair one). Measured with
//! this runtime on the helix: the roll error grows by ~10x every 0.25 s from t ~ 1.5 s until the
//! roll torque saturates at 4 Cd rotor_max = 0.0226 N m (t ~ 3.5 s); with the rotor saturation of
//! docs/design.md §4 the roll then stays in a bang-bang limit cycle of about +-0.14 rad instead of
//! passing pi/2, and the thrust, ~1e-7 N, is lost to the saturated roll allocation.
//!
//! # Two outer frames
//! - [`OuterFrame::World`], the paper's (and the reference file's) layout above.
//! - [`OuterFrame::Body`], shoal's own loop (`"frame": "body"` in the controller file, with the
//!   `"handle"` distance l): input = the body-axes error of the handle point H = x + l R e1,
//!   `e_b = R^T (H_ref - H)` with `H_ref = q_eff + l t`, scheduling `(u)`, output
//!   `(f, q_d, r_d)`, the thrust and the pitch and yaw rates (model: `lpv_model::body_plant_with`).
//!   The rates are integrated at the inner rate into the attitude references,
//!   `theta_d' = q_d`, `psi_d' = r_d / cos(theta_d)` (phi = 0), which the inner loop tracks.
//!   The loop tracks a *guide* point (`crate::guide`): the reference itself while it is within
//!   reach, otherwise a point closing on it at 0.2 m/s, so a reference metres away is reached
//!   driving instead of at full thrust (which overshot it and circled it for good).
//!   The direction `t` of the handle's reference is a trailer pulled by the guide's velocity
//!   through the water `w` (the guide's less the current's, `trailer_direction`):
//!   `t' = (I - t t^T) w / l_t`, l_t = 0.4 m >= l. It turns no faster than `|w| / l_t`, so a
//!   slow reference cannot swing the handle reference round (the direction used to be faded onto
//!   the unit reference velocity at every update, so 0.02 m/s snapped it round within 0.1 s and
//!   the vehicle orbited slow references), and it settles on the direction the vehicle travels
//!   through the water: after a straight approach, or facing a current, the axis R e1 is `t`
//!   and the centre of gravity on the reference. A vehicle at rest keeps its direction.
//!   Integral action on the centre of gravity's error (the error `track_error` measures), in
//!   body axes, is added to the handle error the loop sees: the LPV loop's gain is finite at low
//!   frequency, which left the helix a steady 5 cm off. It runs only while the guide is on the
//!   reference, the loop in its linear region, nothing saturated, the pitch away from its limit,
//!   the axis within 26 degrees of `t` and the vehicle moving through the water at 0.07 m/s or
//!   more, and is bounded at 0.2 m.
//!   Below `STATION_ENTER` of reference speed (until above `STATION_LEAVE`), counting of a climb
//!   steeper than `pitch_max` only what the vehicle can fly (`flyable_speed`), the loop keeps
//!   station instead ([`crate::station`]): outputs from the centre of gravity's error directly,
//!   driving both ways, which the handle point cannot do at rest, and on a still reference in
//!   still water settling by a plan of turns made at rest and straight legs, which comes to
//!   rest on it.
//!   The guide's rate of turn is estimated from its velocity through the water (`turn_rate`)
//!   and fed forward: the trailer turns with it, the rates get it, the handle reference points
//!   where the axis points in that steady turn (into it by the sideslip angle, `steady_turn`)
//!   and the thrust gets the sideslip's Coriolis force. A turn tighter than `CURVE_ENTER` of
//!   radius (until wider than `CURVE_LEAVE`) is out of the handle point's reach: the loop
//!   tracks the curve with the centre of gravity instead ([`crate::curve`]).
//!   The thrust gets a feedforward `d_u |u_r| u_r` of the surge drag at the guide's speed
//!   through the water along the body axis, `u_r = w . R e1`.
//!   Guidance around the linear loop (`shaped_error`): small errors reach it unchanged; a large
//!   one is capped at 1 m and, when it points behind, turned onto a cone around the body axis,
//!   so the vehicle turns round in yaw instead of backing up (the handle dynamics are unstable
//!   in reverse); the thrust feedforward acts forwards only.
//!   Limits: the commanded rates are clamped to 1 rad/s (the edge of the inner loop's grid), the
//!   attitude references stay within 0.5 rad of the measured attitude, and |theta_d| stays
//!   below the pitch the vehicle can hold against its restoring moment with 65 % of its pitch
//!   torque (0.43 rad for the Hippocampus, `BodyLimits`; beyond it every rotor saturates and
//!   nothing is left for thrust), |f| <= 4.7 N. While the rates or the thrust saturate, the
//!   outer controller runs with observer-form anti-windup ([`crate::anti_windup`]): its default
//!   design is not itself stable, and simply holding its state was tried first and made
//!   90-degree turns worse. (Feeding the attitude limits' cuts back as well was tried and lost
//!   references leaving astern and 20 degrees up: 0.28 m instead of 0.04 m.)
//!
//! Angles: the yaw error and the yaw used for scheduling are wrapped to (-pi, pi], because the
//! plant's attitude is periodic in psi while the integrated Euler state is not (a vehicle that has
//! turned once has psi = 2 pi and the same heading as at psi = 0).

use std::sync::Arc;

use crate::AuvError;
use crate::body_limits::BodyLimits;
use crate::controller::{DiscreteLpv, LANES, LaneScratch, LpvInstance};
use crate::lpv_model::{BODY_SCHEDULING, INNER_SCHEDULING, OUTER_SCHEDULING};
use crate::plant::{State, rotation, wrap_angle};
use crate::station::Station;

/// The frame the outer controller works in (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum OuterFrame {
    /// The paper's layout: error `q_eff - [N E D]` in world axes [m], scheduling
    /// (theta, psi, u, v, w), outputs (f [N], theta_d, psi_d [rad]).
    #[default]
    World,
    /// shoal's body loop: the body-axes error [m] of the handle point l ahead of the centre of
    /// gravity, scheduling (u), outputs (f [N], q_d, r_d [rad/s]).
    Body {
        /// Handle distance l ahead of the centre of gravity [m].
        handle: f64,
    },
}

/// Speed [m/s] at which the guide closes on a reference out of the loop's reach (beyond what
/// the reference moves at): below the 0.3 m/s the loop follows from rest in any direction.
const GUIDE_SPEED: f64 = 0.2;
/// Bar length l_t [m] of the handle direction's trailer (`trailer_direction`), at least the
/// handle distance l.
const TRAILER_LENGTH: f64 = 0.4;
/// Time constant [s] of the estimate of the guide's rate of turn (`turn_rate`): long against
/// the communication steps the reference is held over (its velocity changes only at them),
/// short against the turns it is to follow.
const TURN_FILTER: f64 = 1.0;
/// Largest turn [rad] of the guide's velocity one update contributes to that estimate: a
/// reference that reverses (a flock's turn back) jumps, it does not turn at a rate, and the
/// trailer alone turns the handle round (`trailer_direction`). It bounds the rates seen at
/// 0.15 rad per communication step (1.5 rad/s at the scenarios' 0.1 s). (0.5 let the
/// reversing reference of tests/cascade.rs run 1.98 m off; 0.15: 0.71 m, 1.57 m without
/// the feedforward.)
const TURN_JUMP: f64 = 0.15;
/// Speed through the water [m/s] below which the guide's direction, and so its turn, means
/// nothing.
const TURN_MIN_SPEED: f64 = 0.02;
/// Radii [m] of the guide's turn below which the body loop tracks the curve
/// (`crate::curve`) and above which it returns to the linear loop: the handle point is 0.2 m
/// ahead, and the linear loop followed the helix's 3 m well.
const CURVE_ENTER: f64 = 0.3;
const CURVE_LEAVE: f64 = 0.6;
/// Rate [1/s] of the integral action on the centre of gravity's error (measured on the helix
/// before the turn feedforward, RMS after 10 s / after 100 s: 0.05: 15 / 0.2 mm, 0.1: 12 /
/// 0.1 mm, 0.2: 14 / 3.5 mm; and the 0.3 m/s references leaving in 35 directions: 17, 24,
/// 36 mm after 120 s; with it, 0.1: 6.4 / 0.1 mm).
const INTEGRAL_RATE: f64 = 0.1;
/// Largest integral action [m] (the helix needs about 0.1).
const INTEGRAL_MAX: f64 = 0.2;
/// Speed through the water [m/s] below which the integral action holds. At rest the centre of
/// gravity cannot be moved sideways (no sway thrust): integrating its error there winds the
/// integral up while the vehicle yaws in place (measured: it spun). 0.05 m/s currents are held
/// within 1 cm without it.
const INTEGRAL_MIN_SPEED: f64 = 0.07;
/// Smallest cosine between the body axis and the handle direction at which the integral action
/// runs: further apart the vehicle is turning, and the body-axes error is the turn's transient,
/// not a steady offset (integrating it too, the 0.3 m/s reference leaving at -135 degrees
/// azimuth was 0.11 m off after 120 s instead of 0.02 m).
const INTEGRAL_ALIGNMENT: f64 = 0.9;
/// Share of `BodyLimits::pitch_max` beyond which the integral action holds: the attitude
/// references' limits are not in the anti-windup's view.
const INTEGRAL_PITCH_SHARE: f64 = 0.8;
/// Reference speeds [m/s] below which the body loop keeps station (`crate::station`) and above
/// which it returns to the linear loop.
const STATION_ENTER: f64 = 0.02;
const STATION_LEAVE: f64 = 0.04;
/// Largest change [rad/s^2] of the rates station keeping commands.
const STATION_RATE_SLEW: f64 = 0.5;
/// Largest distance [rad] of an integrated attitude reference from the measured attitude.
const ATTITUDE_LEAD_MAX: f64 = 0.5;
/// Largest body rate [rad/s] the body loop commands: the edge of the inner loop's grid (its
/// controller is scheduled over |q|, |r| <= 1 rad/s and clamps outside).
const RATE_MAX: f64 = 1.0;
/// Half-angle [rad] of the cone around the body axis that a large error is turned into.
const ERROR_CONE: f64 = 80.0 * std::f64::consts::PI / 180.0;
/// Largest error [m] the body loop sees: beyond it the loop would only saturate the rotors.
const ERROR_MAX: f64 = 1.0;
/// Error [m] up to which the linear loop sees the error as it is; the cone fades in up to twice
/// this. (0.15 m let a reference dead astern drag the vehicle backwards into the unstable
/// reversed handle dynamics; 0.4 m let it back up for too long before turning.)
const ERROR_LINEAR: f64 = 0.3;

/// Refuses a controller whose interface does not fit the loop it is plugged into, naming it.
fn check(c: &DiscreteLpv, scheduling: &[&str], role: &str) -> Result<(), AuvError> {
    let err = |message: String| AuvError::Grid {
        controller: c.name.clone(),
        message,
    };
    if c.grid.names != scheduling {
        return Err(err(format!(
            "the {role} loop is scheduled on {scheduling:?}, the controller on {:?}",
            c.grid.names
        )));
    }
    if c.m != 3 || c.p != 3 {
        return Err(err(format!(
            "the {role} loop needs 3 inputs and 3 outputs, the controller has {} and {}",
            c.m, c.p
        )));
    }
    Ok(())
}

/// The body loop's own states beside the controllers': the integrated attitude references, the
/// handle direction, the guide point and the integral of the centre of gravity's error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyAux {
    /// (theta_d, psi_d) [rad].
    pub attitude_ref: [f64; 2],
    /// Unit direction t of the handle reference.
    pub direction: [f64; 3],
    /// The guide point [m] (NED) the loop tracks (`crate::guide`).
    pub guide: [f64; 3],
    /// Integral action [m], body axes: added to the handle error the loop sees.
    pub integral: [f64; 3],
    /// Station keeping (`crate::station`), the mode for still and slow references.
    pub station: Station,
    /// The guide's velocity through the water [m/s] (NED) at the last update.
    pub water_prev: [f64; 3],
    /// Estimate of the rate [rad/s] (NED) at which that velocity turns (`turn_rate`).
    pub turn: [f64; 3],
    /// Curve tracking (`crate::curve`), the mode for tightly turning references.
    pub curve: bool,
}

impl BodyAux {
    /// At rest at `position` with attitude `euler`: references on the attitude, direction along
    /// the body axis, the guide on the vehicle, no integral action yet.
    pub fn at_rest(position: [f64; 3], euler: [f64; 3]) -> Self {
        let axis = rotation(euler[0], euler[1], euler[2])
            .column(0)
            .into_owned();
        Self {
            attitude_ref: [euler[1], euler[2]],
            direction: axis.into(),
            guide: position,
            integral: [0.0; 3],
            station: Station::default(),
            water_prev: [0.0; 3],
            turn: [0.0; 3],
            curve: false,
        }
    }

    /// The layout of `to_vec`: the numbers of its parts.
    pub const LEN: usize = 2 + 3 + 3 + 3 + Station::LEN + 3 + 3 + 1;

    /// The state as [`Self::LEN`] numbers for an FMU state snapshot: attitude_ref, direction,
    /// guide, integral, the station's (`Station::to_array`), water_prev, turn, curve as 0/1.
    pub fn to_vec(self) -> Vec<f64> {
        let mut v = Vec::with_capacity(Self::LEN);
        v.extend_from_slice(&self.attitude_ref);
        v.extend_from_slice(&self.direction);
        v.extend_from_slice(&self.guide);
        v.extend_from_slice(&self.integral);
        v.extend_from_slice(&self.station.to_array());
        v.extend_from_slice(&self.water_prev);
        v.extend_from_slice(&self.turn);
        v.push(if self.curve { 1.0 } else { 0.0 });
        v
    }

    /// The inverse of [`Self::to_vec`]; `None` unless `v` holds exactly [`Self::LEN`] numbers.
    pub fn from_slice(v: &[f64]) -> Option<Self> {
        if v.len() != Self::LEN {
            return None;
        }
        let three = |i: usize| [v[i], v[i + 1], v[i + 2]];
        let s = 11 + Station::LEN;
        Some(Self {
            attitude_ref: [v[0], v[1]],
            direction: three(2),
            guide: three(5),
            integral: three(8),
            station: Station::from_array(v[11..s].try_into().ok()?),
            water_prev: three(s),
            turn: three(s + 3),
            curve: v[s + 6] != 0.0,
        })
    }
}

/// The two loops' controllers and their held outputs.
#[derive(Debug, Clone)]
pub struct Cascade {
    /// Outer (position) controller and its state, updated every outer period.
    pub outer: LpvInstance,
    /// Inner (attitude) controller and its state, updated every inner period.
    pub inner: LpvInstance,
    /// The outer controller's frame, world or body (with its handle distance).
    pub frame: OuterFrame,
    /// Held outer output: (f, theta_d, psi_d) in the world frame, (f, q_d, r_d) in the body frame.
    pub outer_out: [f64; 3],
    /// Held inner output (tau_phi, tau_theta, tau_psi).
    pub inner_out: [f64; 3],
    /// Body frame only (unused in the world frame).
    pub aux: BodyAux,
    /// What the body frame knows of the vehicle.
    limits: BodyLimits,
}

impl Cascade {
    /// Both loops at rest at position `x0` [m] (NED) with attitude `euler0` [rad], outputs zero.
    /// Refuses a controller whose scheduling names or sizes (3 inputs, 3 outputs) do not fit its
    /// loop; that the periods match is the caller's check (`Vehicle::new`).
    pub fn new(
        outer: Arc<DiscreteLpv>,
        inner: Arc<DiscreteLpv>,
        frame: OuterFrame,
        x0: [f64; 3],
        euler0: [f64; 3],
        limits: BodyLimits,
    ) -> Result<Self, AuvError> {
        match frame {
            OuterFrame::World => check(&outer, &OUTER_SCHEDULING, "outer")?,
            OuterFrame::Body { .. } => check(&outer, &BODY_SCHEDULING, "outer (body frame)")?,
        }
        check(&inner, &INNER_SCHEDULING, "inner")?;
        Ok(Self {
            outer: LpvInstance::new(outer),
            inner: LpvInstance::new(inner),
            frame,
            outer_out: [0.0; 3],
            inner_out: [0.0; 3],
            aux: BodyAux::at_rest(x0, euler0),
            limits,
        })
    }

    /// The world-frame outer loop's error and scheduling for state `x` and position reference `q`.
    pub fn outer_signals(x: &State, q: &[f64; 3]) -> ([f64; 3], [f64; 5]) {
        let e = [q[0] - x[0], q[1] - x[1], q[2] - x[2]];
        let rho = [x[4], wrap_angle(x[5]), x[6], x[7], x[8]];
        (e, rho)
    }

    /// The body-frame outer loop's error `R^T (q + l t - x - l R e1)` and scheduling (u).
    pub fn body_signals(
        x: &State,
        q: &[f64; 3],
        handle: f64,
        t: &[f64; 3],
    ) -> ([f64; 3], [f64; 1]) {
        let r = rotation(x[3], x[4], x[5]);
        let axis = r.column(0);
        let ew = nalgebra::Vector3::from_fn(|i, _| q[i] + handle * (t[i] - axis[i]) - x[i]);
        ((r.transpose() * ew).into(), [x[6]])
    }

    /// The inner loop's error and scheduling for state `x` and attitude reference (theta_d, psi_d).
    pub fn inner_signals(x: &State, theta_d: f64, psi_d: f64) -> ([f64; 3], [f64; 4]) {
        let e = [-x[3], theta_d - x[4], wrap_angle(psi_d - x[5])];
        let rho = [x[4], x[9], x[10], x[11]];
        (e, rho)
    }

    /// Outer update with position reference `q`, reference velocity `p` and ocean current `c`
    /// [m/s] at the update time.
    pub fn update_outer(&mut self, x: &State, q: &[f64; 3], p: &[f64; 3], c: &[f64; 3]) {
        match self.frame {
            OuterFrame::World => {
                let (e, rho) = Self::outer_signals(x, q);
                self.outer.step(&rho, &e, &mut self.outer_out);
            }
            OuterFrame::Body { handle } => {
                if self.station_keeps(x, p) {
                    let station = &mut self.aux.station;
                    station.tick(self.outer.model.period);
                    let y = station.command(x, q, p, c, self.aux.attitude_ref, &self.limits);
                    // The rates change by at most `STATION_RATE_SLEW`: a yaw rate reversed at
                    // once saturated the rotors for a moment (measured: 0.05 s after 30 s).
                    let slew = STATION_RATE_SLEW * self.outer.model.period;
                    let prev = self.outer_out;
                    self.outer_out = [
                        y[0],
                        y[1].clamp(prev[1] - slew, prev[1] + slew),
                        y[2].clamp(prev[2] - slew, prev[2] + slew),
                    ];
                    return;
                }
                let dt = self.outer.model.period;
                let (g, pg, on) = guide_step(&self.aux.guide, q, p, dt);
                self.aux.guide = g;
                // What the vehicle must do through the water: the guide's velocity less the
                // current's, which carries the vehicle along.
                let w: [f64; 3] = std::array::from_fn(|i| pg[i] - c[i]);
                let turn = turn_rate(&self.aux.turn, &self.aux.water_prev, &w, dt);
                self.aux.turn = turn;
                self.aux.water_prev = w;
                self.aux.direction =
                    trailer_direction(&self.aux.direction, &w, &turn, dt, self.limits.pitch_max);
                // The handle reference points where the axis points in the turn the guide
                // makes, which is not where the vehicle travels (`steady_turn`).
                if self.curve_tracks(x, &w, &turn) {
                    let target = crate::curve::Target {
                        point: g,
                        water_velocity: w,
                        turn,
                    };
                    self.outer_out = crate::curve::command(
                        x,
                        &target,
                        c,
                        self.aux.attitude_ref,
                        &self.limits,
                        RATE_MAX,
                    );
                    return;
                }
                let (heading, sideslip) = steady_turn(&self.aux.direction, &w, &turn, &self.limits);
                let (e, rho) = Self::body_signals(x, &g, handle, &heading);
                let z = self.aux.integral;
                let mut y = [0.0; 3];
                self.outer.step(
                    &rho,
                    &shaped_error(std::array::from_fn(|i| e[i] + z[i])),
                    &mut y,
                );
                // Thrust feedforward: the drag at the reference speed along the body axis. The
                // controller's low-frequency gain is finite (its weight's DC bound), so without it
                // a steady speed costs a steady lag (0.34 m at 0.3 m/s after 600 s, still growing).
                // Forward only: a reference moving backwards along the axis is to be turned to,
                // not backed after (see `shaped_error`).
                // Turn feedforward: the guide's rate of turn as body rates, and the thrust that
                // holds the surge against the sideslip's Coriolis force, m22 |omega| |v| (the
                // linear loop, designed on a straight path, would otherwise take it from an
                // error: a 0.1 m circle at 0.05 m/s needs 0.09 N of it and 0.5 rad/s, and
                // without it the vehicle orbited at 2.5 times the reference's speed).
                let r = rotation(x[3], x[4], x[5]);
                let axis = r.column(0).into_owned();
                let along = (axis[0] * w[0] + axis[1] * w[1] + axis[2] * w[2]).max(0.0);
                let rates = r.transpose() * nalgebra::Vector3::from(turn);
                let turning = norm3(&turn) * sideslip * self.limits.sway_mass;
                let feedforward = [
                    self.limits.surge_drag * along * along + turning,
                    rates[1],
                    rates[2],
                ];
                let f_max = self.limits.thrust_max;
                let wanted: [f64; 3] = std::array::from_fn(|i| y[i] + feedforward[i]);
                self.outer_out = [
                    wanted[0].clamp(-f_max, f_max),
                    wanted[1].clamp(-RATE_MAX, RATE_MAX),
                    wanted[2].clamp(-RATE_MAX, RATE_MAX),
                ];
                let dy: [f64; 3] =
                    std::array::from_fn(|i| self.outer_out[i] - feedforward[i] - y[i]);
                self.outer.correct(&dy);
                // (Not `dy != 0`: `(y + feedforward) - feedforward` rounds.)
                let saturated = wanted[0].abs() > f_max
                    || wanted[1].abs() > RATE_MAX
                    || wanted[2].abs() > RATE_MAX;
                // Integral action on the centre of gravity's error (what `track_error`
                // measures), in body axes, where a steady offset along a path is constant.
                // Anti-windup: it integrates only while the guide is on the reference, the loop
                // is in its linear region (no cap, no cone) and nothing saturated, and it is
                // bounded.
                let linear = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt() <= ERROR_LINEAR;
                let water_speed = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
                let moving = water_speed >= INTEGRAL_MIN_SPEED;
                let pitch_free =
                    self.aux.attitude_ref[0].abs() < INTEGRAL_PITCH_SHARE * self.limits.pitch_max;
                let t = heading;
                let aligned = axis[0] * t[0] + axis[1] * t[1] + axis[2] * t[2] > INTEGRAL_ALIGNMENT;
                if on && linear && moving && pitch_free && aligned && !saturated {
                    let ew = nalgebra::Vector3::from_fn(|i, _| g[i] - x[i]);
                    let eb = r.transpose() * ew;
                    let next: [f64; 3] = std::array::from_fn(|i| z[i] + dt * INTEGRAL_RATE * eb[i]);
                    let len = (next[0] * next[0] + next[1] * next[1] + next[2] * next[2]).sqrt();
                    self.aux.integral = if len > INTEGRAL_MAX {
                        next.map(|c| c * INTEGRAL_MAX / len)
                    } else {
                        next
                    };
                }
            }
        }
    }

    /// Switches the body loop between station keeping and the linear loop on the reference's
    /// speed |p| [m/s] (hysteresis between `STATION_ENTER` and `STATION_LEAVE`) and says
    /// whether it keeps station. Leaving, the linear loop starts as from rest where the vehicle
    /// is: guide on the centre of gravity, direction on the axis, no integral action,
    /// controller state zero.
    fn station_keeps(&mut self, x: &State, p: &[f64; 3]) -> bool {
        let speed = flyable_speed(p, self.limits.pitch_max);
        let station = &mut self.aux.station;
        if !station.engaged && speed < STATION_ENTER {
            station.engage();
        } else if station.engaged && speed > STATION_LEAVE {
            let [theta_d, psi_d] = self.aux.attitude_ref;
            self.aux = BodyAux {
                attitude_ref: [theta_d, psi_d],
                ..BodyAux::at_rest([x[0], x[1], x[2]], [x[3], x[4], x[5]])
            };
            self.outer.reset();
        }
        self.aux.station.engaged
    }

    /// Switches the body loop between curve tracking and the linear loop on the radius
    /// `|w| / |omega|` [m] of the guide's turn (hysteresis between `CURVE_ENTER` and
    /// `CURVE_LEAVE`, horizontal turns only) and says whether it tracks the curve. Leaving, the
    /// linear loop starts as from rest, as it does leaving station keeping.
    fn curve_tracks(&mut self, x: &State, w: &[f64; 3], turn: &[f64; 3]) -> bool {
        let (speed, rate) = (w[0].hypot(w[1]), turn[2].abs());
        if !self.aux.curve && speed < CURVE_ENTER * rate {
            self.aux.curve = true;
        } else if self.aux.curve && speed > CURVE_LEAVE * rate {
            let keep = self.aux;
            self.aux = BodyAux {
                attitude_ref: keep.attitude_ref,
                guide: keep.guide,
                water_prev: keep.water_prev,
                turn: keep.turn,
                ..BodyAux::at_rest([x[0], x[1], x[2]], [x[3], x[4], x[5]])
            };
            self.outer.reset();
        }
        self.aux.curve
    }

    /// Inner update for state `x`: tracks (theta_d, psi_d), the world loop's held outputs, or in
    /// the body frame the attitude references integrated from the commanded rates (q_d, r_d) over
    /// this inner period.
    pub fn update_inner(&mut self, x: &State) {
        let (e, rho) = self.inner_input(x);
        self.inner.step(&rho, &e, &mut self.inner_out);
    }

    /// [`update_inner`](Self::update_inner) of [`LANES`] cascades of one inner controller at
    /// once, cascade `l` for state `x[l]`: each cascade's error, scheduling and attitude
    /// references as its own, then one batched blend ([`LpvInstance::step_lanes`]), so each
    /// cascade gets the bits of its own `update_inner`.
    pub fn update_inner_lanes(
        lanes: [&mut Cascade; LANES],
        x: [&State; LANES],
        scratch: &mut LaneScratch,
    ) {
        let mut lanes = lanes;
        let mut input = [([0.0; 3], [0.0; 4]); LANES];
        for ((c, x), input) in lanes.iter_mut().zip(x).zip(&mut input) {
            *input = c.inner_input(x);
        }
        let [a, b, c, d] = lanes;
        LpvInstance::step_lanes(
            [&mut a.inner, &mut b.inner, &mut c.inner, &mut d.inner],
            input.each_ref().map(|(_, rho)| &rho[..]),
            input.each_ref().map(|(e, _)| &e[..]),
            [
                &mut a.inner_out[..],
                &mut b.inner_out[..],
                &mut c.inner_out[..],
                &mut d.inner_out[..],
            ],
            scratch,
        );
    }

    /// The inner update's error and scheduling for state `x`: towards (theta_d, psi_d), the
    /// world loop's held outputs or the body loop's references, advanced here over this inner
    /// period (so once per update).
    fn inner_input(&mut self, x: &State) -> ([f64; 3], [f64; 4]) {
        let (theta_d, psi_d) = match self.frame {
            OuterFrame::World => (self.outer_out[1], self.outer_out[2]),
            OuterFrame::Body { .. } => self.advance_attitude_ref(x),
        };
        Self::inner_signals(x, theta_d, psi_d)
    }

    /// Integrates the commanded body rates over one inner period into (theta_d, psi_d).
    fn advance_attitude_ref(&mut self, x: &State) -> (f64, f64) {
        let dt = self.inner.model.period;
        let [theta_d, psi_d] = self.aux.attitude_ref;
        let (q_d, r_d) = (self.outer_out[1], self.outer_out[2]);
        let theta = (theta_d + q_d * dt)
            .clamp(x[4] - ATTITUDE_LEAD_MAX, x[4] + ATTITUDE_LEAD_MAX)
            .clamp(-self.limits.pitch_max, self.limits.pitch_max);
        // Keep psi_d next to the measured (unwrapped) yaw so the wrapped error stays small.
        let lead = wrap_angle(psi_d + r_d * dt / theta_d.cos() - x[5]);
        let psi = x[5] + lead.clamp(-ATTITUDE_LEAD_MAX, ATTITUDE_LEAD_MAX);
        self.aux.attitude_ref = [theta, psi];
        (theta, psi)
    }
}

/// The body-axes error as the body loop sees it (guidance around the linear loop):
/// - up to `ERROR_LINEAR` it is untouched: the LPV loop's own region;
/// - beyond, its horizontal part (body x, y) is turned onto the edge of a cone of half-angle
///   `ERROR_CONE` around the body axis when it points outside (fading in up to twice
///   `ERROR_LINEAR`). A reference far behind would otherwise make the vehicle back up, where
///   the handle point's dynamics are unstable; on the cone's edge the same error turns it round
///   in yaw (to starboard when dead astern) while it keeps moving on. The vertical part stays:
///   the vehicle turns in yaw, not by looping in pitch, which its restoring moment forbids;
/// - the result is at most `ERROR_MAX` long.
fn shaped_error(e: [f64; 3]) -> [f64; 3] {
    let r0 = ERROR_LINEAR;
    let norm = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
    if !norm.is_finite() || norm == 0.0 {
        return e;
    }
    let cone = ERROR_CONE;
    let n = e[0].hypot(e[1]);
    let coned = if e[1].abs().atan2(e[0]) <= cone {
        e
    } else {
        let side = if e[1] < 0.0 { -1.0 } else { 1.0 };
        [n * cone.cos(), side * n * cone.sin(), e[2]]
    };
    let w = ((norm - r0) / r0).clamp(0.0, 1.0);
    let w = w * w * (3.0 - 2.0 * w);
    let mixed: [f64; 3] = std::array::from_fn(|i| (1.0 - w) * e[i] + w * coned[i]);
    let len = (mixed[0] * mixed[0] + mixed[1] * mixed[1] + mixed[2] * mixed[2]).sqrt();
    if len > ERROR_MAX {
        mixed.map(|c| c * ERROR_MAX / len)
    } else {
        mixed
    }
}

/// One guide update (`crate::guide`) over the outer period `dt` towards the position reference
/// `q` moving at `p`: the new guide, its velocity (`p` on the reference, `p` plus
/// `GUIDE_SPEED` towards it otherwise) and whether it is on the reference.
fn guide_step(prev: &[f64; 3], q: &[f64; 3], p: &[f64; 3], dt: f64) -> ([f64; 3], [f64; 3], bool) {
    let speed = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    let (g, on) = crate::guide::approach(prev, q, (GUIDE_SPEED + speed) * dt);
    if on {
        return (g, *p, true);
    }
    let d: [f64; 3] = std::array::from_fn(|i| q[i] - prev[i]);
    let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    (
        g,
        std::array::from_fn(|i| p[i] + GUIDE_SPEED * d[i] / dist),
        false,
    )
}

/// The part of a reference velocity `p` [m/s] the linear loop can fly: all of it up to a climb
/// of `pitch_max` [rad], and of a steeper one only the speed along the steepest climb that has
/// its horizontal part (`|p_h| / cos(pitch_max)`): a reference moving straight up or down has
/// none. The linear loop cannot follow a climb steeper than the vehicle can pitch to: a vehicle
/// whose reference sank straight below it at 0.07 m/s sat still beneath it for 200 s (a 3D
/// swarm run, `source-seeking-3d` seed 23); station keeping flies such a climb in legs.
fn flyable_speed(p: &[f64; 3], pitch_max: f64) -> f64 {
    let horizontal = p[0].hypot(p[1]);
    let speed = horizontal.hypot(p[2]);
    speed.min(horizontal / pitch_max.cos())
}

/// The handle direction after one outer period `dt` of the guide moving at `w`: a trailer of
/// bar length `TRAILER_LENGTH` pulled by the guide, `t' = (I - t t^T) w / l_t`. It turns no
/// faster than `|w| / l_t`, so the handle reference `q + l t` moves no faster than
/// `|w| (1 + l / l_t)` and a slow reference cannot swing it round; it settles on the direction
/// the guide travels, so a vehicle that reached its reference driving has its axis on `t` and
/// its centre of gravity on the reference. Pulled backwards (`t . w < 0`), where the trailer's
/// equilibrium is unstable, it also turns to starboard at `-t . w / l_t` (the way
/// `shaped_error` turns the vehicle). Its elevation stays within the pitch the vehicle holds,
/// `pitch_max` [rad]: a steeper `t` would put the handle reference where the vehicle's axis
/// cannot point. It also turns with the guide's estimated rate of turn `turn` [rad/s]
/// (`turn_rate`): on a curved path the trailer alone lags, and behind a reference turning
/// faster than `|w| / l_t` (a 0.1 m circle at 0.05 m/s turns at 0.5 rad/s, the bar at most
/// 0.125) it ends up inside the circle; with the turn it stays on the path's tangent.
fn trailer_direction(
    t: &[f64; 3],
    w: &[f64; 3],
    turn: &[f64; 3],
    dt: f64,
    pitch_max: f64,
) -> [f64; 3] {
    let along = t[0] * w[0] + t[1] * w[1] + t[2] * w[2];
    if !along.is_finite() {
        return *t;
    }
    let horizontal = t[0].hypot(t[1]);
    let starboard = if horizontal > 0.0 {
        [-t[1] / horizontal, t[0] / horizontal, 0.0]
    } else {
        [0.0; 3]
    };
    let back = (-along).max(0.0);
    let k = dt / TRAILER_LENGTH;
    let spun = cross(turn, t);
    let moved: [f64; 3] = std::array::from_fn(|i| {
        t[i] + k * (w[i] - along * t[i] + back * starboard[i]) + dt * spun[i]
    });
    let norm = (moved[0] * moved[0] + moved[1] * moved[1] + moved[2] * moved[2]).sqrt();
    if norm.is_nan() || norm <= 1e-9 {
        return *t;
    }
    let u = moved.map(|c| c / norm);
    let (sin_max, h) = (pitch_max.sin(), u[0].hypot(u[1]));
    if u[2].abs() <= sin_max || h == 0.0 {
        return u;
    }
    let scale = pitch_max.cos() / h;
    [u[0] * scale, u[1] * scale, sin_max.copysign(u[2])]
}

/// The estimate of the rate [rad/s] (NED) at which the guide's velocity through the water
/// turns, after one update of period `dt` from `w_prev` to `w` [m/s]: the turn of the update,
/// at most `TURN_JUMP`, as a rate, filtered over `TURN_FILTER`. The reference's velocity is
/// held over each communication step and changes only at the next: the filter makes those
/// steps a rate. Slower than `TURN_MIN_SPEED` the direction means nothing and the estimate
/// decays.
fn turn_rate(prev: &[f64; 3], w_prev: &[f64; 3], w: &[f64; 3], dt: f64) -> [f64; 3] {
    let (a, b) = (norm3(w_prev), norm3(w));
    let mut raw = [0.0; 3];
    if a >= TURN_MIN_SPEED && b >= TURN_MIN_SPEED {
        let c = cross(w_prev, w);
        let sin = norm3(&c);
        let angle = sin.atan2(dot3(w_prev, w)).min(TURN_JUMP);
        if sin > 0.0 && sin.is_finite() && angle.is_finite() {
            raw = c.map(|ci| ci / sin * angle / dt);
        }
    }
    let alpha = dt / (TURN_FILTER + dt);
    let next: [f64; 3] = std::array::from_fn(|i| prev[i] + alpha * (raw[i] - prev[i]));
    let len = norm3(&next);
    if len > RATE_MAX {
        next.map(|c| c * RATE_MAX / len)
    } else {
        next
    }
}

/// Where the axis points, and the sideslip [m/s] it makes, in the steady turn at `turn`
/// [rad/s] of a vehicle travelling through the water at `w` [m/s] along the path's tangent
/// `t`. Without sway thrust the centripetal force is the sway's damping: in body axes
/// `m11 u r = -d_v |v| v` (Table 1's sway equation, steady), so a turn slides the vehicle
/// outwards at `|v| = sqrt(m11 |u r| / d_v)` with `u^2 + v^2 = |w|^2`, and its axis points into
/// the turn by the sideslip angle `atan(|v| / u)`. A 0.1 m circle at 0.05 m/s: u = 0.025 m/s,
/// |v| = 0.043 m/s, 60 degrees; the helix (3 m, 0.094 m/s): 13 degrees. Regulating the handle
/// point along the tangent instead, the loop fought the slide. (Heave takes the sway's
/// figures: the Hippocampus is symmetric about its axis, Table 1.)
fn steady_turn(
    t: &[f64; 3],
    w: &[f64; 3],
    turn: &[f64; 3],
    limits: &BodyLimits,
) -> ([f64; 3], f64) {
    let speed = norm3(w);
    // Only the part of the turn that turns the tangent.
    let along = dot3(turn, t);
    let omega: [f64; 3] = std::array::from_fn(|i| turn[i] - along * t[i]);
    let rate = norm3(&omega);
    let inward = cross(&omega, t);
    let inward_len = norm3(&inward);
    if !(speed > 0.0 && rate > 0.0 && inward_len > 0.0) || limits.sway_drag <= 0.0 {
        return (*t, 0.0);
    }
    let k = limits.surge_mass * rate / limits.sway_drag;
    let u = 0.5 * ((k * k + 4.0 * speed * speed).sqrt() - k);
    let slide = (speed * speed - u * u).max(0.0).sqrt();
    let beta = slide.atan2(u);
    let (sb, cb) = beta.sin_cos();
    let axis: [f64; 3] = std::array::from_fn(|i| cb * t[i] + sb * inward[i] / inward_len);
    if axis.iter().all(|c| c.is_finite()) {
        (axis, slide)
    } else {
        (*t, 0.0)
    }
}

fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm3(a: &[f64; 3]) -> f64 {
    dot3(a, a).sqrt()
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body_limits::PITCH_TORQUE_SHARE;
    use crate::params::HippoParams;

    fn norm(e: [f64; 3]) -> f64 {
        (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
    }

    #[test]
    fn the_flyable_speed_is_all_of_a_climb_the_vehicle_can_pitch_to_and_none_of_a_vertical_one() {
        let max = 0.43f64;
        assert_eq!(flyable_speed(&[0.0, 0.0, 0.07], max), 0.0);
        assert_eq!(flyable_speed(&[0.0, 0.0, -0.3], max), 0.0);
        let (s, c) = (0.4f64).sin_cos();
        let shallow = [0.1 * c, 0.0, 0.1 * s];
        assert!((flyable_speed(&shallow, max) - 0.1).abs() < 1e-15);
        // Continuous at the limit: just steeper, the speed along the limit climb.
        let (s, c) = (max + 1e-9).sin_cos();
        assert!((flyable_speed(&[0.06 * c, 0.08 * c, 0.1 * s], max) - 0.1).abs() < 1e-9);
        let (s, c) = (1.2f64).sin_cos();
        let steep = flyable_speed(&[0.1 * c, 0.0, -0.1 * s], max);
        assert!((steep - 0.1 * c / max.cos()).abs() < 1e-15, "{steep}");
    }

    #[test]
    fn small_errors_are_the_linear_loops_own() {
        for e in [[0.1, -0.2, 0.05], [-0.25, 0.0, 0.1], [0.0, 0.0, -0.3]] {
            assert_eq!(shaped_error(e), e);
        }
    }

    #[test]
    fn a_far_error_astern_turns_to_starboard_on_the_cone_and_is_capped() {
        let s = shaped_error([-5.0, 0.0, 0.0]);
        assert!((norm(s) - ERROR_MAX).abs() < 1e-12, "{s:?}");
        assert!((s[1].atan2(s[0]) - ERROR_CONE).abs() < 1e-12, "{s:?}");
        let port = shaped_error([-5.0, -1e-3, 0.0]);
        assert!(port[1] < 0.0 && port[0] > 0.0, "{port:?}");
    }

    #[test]
    fn the_vertical_part_is_kept_and_errors_inside_the_cone_only_capped() {
        let s = shaped_error([-2.0, 1.0, -0.8]);
        let a = [
            ERROR_CONE.cos() * 5f64.sqrt(),
            ERROR_CONE.sin() * 5f64.sqrt(),
            -0.8,
        ];
        let k = ERROR_MAX / norm(a);
        for i in 0..3 {
            assert!((s[i] - k * a[i]).abs() < 1e-12, "{s:?}");
        }
        let ahead = shaped_error([3.0, 1.0, 0.5]);
        let k = ERROR_MAX / norm([3.0, 1.0, 0.5]);
        assert_eq!(ahead, [3.0 * k, 1.0 * k, 0.5 * k]);
    }

    #[test]
    fn the_pitch_limit_spends_a_fixed_share_of_the_pitch_torque_on_the_restoring_moment() {
        let p = HippoParams::default();
        let limits = BodyLimits::of(&p);
        let restoring = p.z_g_weight() * limits.pitch_max.sin();
        let capacity = 4.0 * p.arm * p.rotor_max;
        assert!((restoring / capacity - PITCH_TORQUE_SHARE).abs() < 1e-12);
        assert!(
            limits.pitch_max > 0.4 && limits.pitch_max < 0.45,
            "{}",
            limits.pitch_max
        );
    }

    #[test]
    fn the_trailer_turns_no_faster_than_the_guide_pulls_it_and_settles_on_its_velocity() {
        let dt = 0.033;
        let mut t = [1.0, 0.0, 0.0];
        let w = [0.0, 0.02, 0.0];
        for _ in 0..100_000 {
            let next = trailer_direction(&t, &w, &[0.0; 3], dt, 0.43);
            let turn = (next[0] * t[0] + next[1] * t[1] + next[2] * t[2])
                .min(1.0)
                .acos();
            assert!(turn <= 0.02 * dt / TRAILER_LENGTH * (1.0 + 1e-9), "{turn}");
            t = next;
        }
        assert!((t[1] - 1.0).abs() < 1e-9, "{t:?}");
        // Still: it keeps its direction.
        assert_eq!(trailer_direction(&t, &[0.0; 3], &[0.0; 3], dt, 0.43), t);
    }

    #[test]
    fn pulled_dead_astern_the_trailer_turns_to_starboard_and_keeps_within_the_pitch_limit() {
        let t = trailer_direction(&[1.0, 0.0, 0.0], &[-0.2, 0.0, 0.0], &[0.0; 3], 0.033, 0.43);
        assert!(t[1] > 0.0, "{t:?}");
        // Pulled straight down it pitches down to the limit, no further.
        let mut t = [1.0, 0.0, 0.0];
        for _ in 0..10_000 {
            t = trailer_direction(&t, &[0.0, 0.0, 0.2], &[0.0; 3], 0.033, 0.43);
        }
        assert!((t[2] - 0.43f64.sin()).abs() < 1e-12 && t[0] > 0.0, "{t:?}");
    }

    #[test]
    fn the_turn_estimate_makes_held_steps_a_rate_and_a_reversal_at_most_a_jump() {
        // A velocity turning at 0.5 rad/s, held over 0.1 s communication steps, seen every
        // 33 ms: after 10 s the estimate is the rate within 5 % (the held steps ripple it).
        let (dt, rate, speed) = (0.033, 0.5, 0.05);
        let at = |t: f64| {
            let a = rate * (t / 0.1).floor() * 0.1;
            [speed * a.cos(), speed * a.sin(), 0.0]
        };
        let (mut turn, mut prev) = ([0.0; 3], at(0.0));
        for k in 1..=300 {
            let w = at(k as f64 * dt);
            turn = turn_rate(&turn, &prev, &w, dt);
            prev = w;
        }
        assert!(turn[0] == 0.0 && turn[1] == 0.0, "{turn:?}");
        assert!((turn[2] - rate).abs() < 0.05 * rate, "{turn:?}");
        // A reference that reverses: the estimate turns the direction by at most `TURN_JUMP`
        // in all (the filter's integral is the update's clamped angle).
        let (mut turn, mut total) = ([0.0; 3], 0.0);
        let (before, after) = ([0.2, 0.05, 0.0], [-0.2, 0.05, 0.0]);
        turn = turn_rate(&turn, &before, &after, dt);
        total += turn[2].abs() * dt;
        for _ in 0..10_000 {
            turn = turn_rate(&turn, &after, &after, dt);
            total += turn[2].abs() * dt;
        }
        assert!(total <= TURN_JUMP * (1.0 + 1e-9), "{total}");
        // Too slow to have a direction: nothing.
        let slow = turn_rate(&[0.0; 3], &[0.01, 0.0, 0.0], &[0.0, 0.01, 0.0], dt);
        assert_eq!(slow, [0.0; 3]);
    }

    #[test]
    fn the_steady_turn_is_the_plants_own() {
        // Independent truth: the 6-DOF plant itself, driven open loop with a constant thrust
        // and yaw torque until it turns steadily. Given its speed through the water and its
        // turn rate, `steady_turn` must predict its sideslip and where its axis points.
        use crate::plant::{Hippocampus, state};
        let p = HippoParams::default();
        let plant = Hippocampus::new(p).unwrap();
        let limits = BodyLimits::of(&p);
        let mut x = state([0.0; 3], [0.0; 3], [0.0; 6]);
        let (u_cmd, _) = plant.actuate(0.1, &[0.0, 0.0, 0.01]);
        for _ in 0..300_000 {
            x = plant.rk4(&x, 1e-3, &u_cmd, &nalgebra::Vector3::zeros());
        }
        let (u, v, r) = (x[6], x[7], x[11]);
        let speed = u.hypot(v);
        assert!(
            r > 0.2 && speed > 0.02,
            "not a tight turn: u {u} v {v} r {r}"
        );
        // In the turn's own frame: the path's tangent north, turning to starboard.
        let (axis, slide) = steady_turn(
            &[1.0, 0.0, 0.0],
            &[speed, 0.0, 0.0],
            &[0.0, 0.0, r],
            &limits,
        );
        assert!((slide - v.abs()).abs() < 0.02 * v.abs(), "{slide} vs {v}");
        let beta = (-v).atan2(u);
        assert!(
            (axis[1].atan2(axis[0]) - beta).abs() < 0.01,
            "{axis:?} vs {beta}"
        );
        // Straight on, nothing changes.
        let t = [0.6, 0.0, 0.8];
        assert_eq!(
            steady_turn(&t, &[0.1, 0.0, 0.0], &[0.0; 3], &limits),
            (t, 0.0)
        );
    }
}
